"""wavetank workflows: case specs to runs, NetCDF gauges, the content-addressed store, campaigns on Dask."""
