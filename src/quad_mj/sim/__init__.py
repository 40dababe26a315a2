"""The closed loop: the runner and its lanes, the compiled step (generated per run), the MuJoCo
control callback, plant effects inside the step, batches of runs."""
