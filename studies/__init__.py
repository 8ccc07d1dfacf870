"""Parameter studies of the co-simulation: sweeps and tuning on a Dask cluster, with Optuna (README.md, "Studies")."""
