"""`his study`: design maps, Monte Carlo and campaign studies over config keys, on Dask or in-process."""
