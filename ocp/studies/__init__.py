"""Runs that combine everything: headscan solve, design sweeps on Dask, benchmarks."""
