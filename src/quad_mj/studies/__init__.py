"""Sweeps and Monte Carlo: the spec, the folder (lock, plan, resume), the results table, execution
on local or Ray executors, and the sweep plots."""
