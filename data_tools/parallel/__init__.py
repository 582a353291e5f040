"""Independent tasks, one per frame, in this process or on a Dask cluster (``runner``)."""
