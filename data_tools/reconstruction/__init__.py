"""Reconstruction of a capture's frames: the options (``options``), one frame through the hull,
the refinement and ZNCC (``frame``), the files each frame leaves in ``OUT/meshes`` (``files``),
and many frames in this process or on a Dask cluster (``frames``)."""
