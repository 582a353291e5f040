"""mvcap reconstruction: cameras, calibration I/O, visual hull, refinement, photo-consistency.

Import the modules themselves (``recon.camera``, ``recon.visual_hull``, ...): this package
imports nothing, so that a light user (``mvcap --help``, ``recon.errors``) does not load NumPy.
"""
