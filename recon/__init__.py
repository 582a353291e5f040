"""mvcap reconstruction: cameras, calibration I/O, visual hull, refinement, photo-consistency."""

from recon.camera import Camera
from recon.errors import CalibrationError, ReconError

__all__ = ["CalibrationError", "Camera", "ReconError"]
