"""mvcap tracking: articulated skin-bone model fitted by weighted bidirectional ICP.

Import the modules themselves (``tracking.tracker``, ``tracking.skeleton``, ...): this package
imports nothing, so that a light user (``mvcap --help``, ``tracking.errors``) does not load
Open3D or SciPy.
"""
