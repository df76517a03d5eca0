"""Parameter studies from a laptop to a dask cluster.

study     grids and Monte Carlo over case parameters
config    study files (TOML/JSON), validated
store     resumable cell store
backends  serial, threads, processes, dask.distributed
"""
