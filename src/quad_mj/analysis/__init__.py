"""What a run left: logs (``log.npz``/``log.csv``), metrics, verdicts and figures. Reads logs;
never flies."""
