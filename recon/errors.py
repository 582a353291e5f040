"""Errors raised by :mod:`recon` for bad input (calibration, images, meshes)."""


class ReconError(ValueError):
    """Bad input to a reconstruction stage; the message is one line meant for the user."""


class CalibrationError(ReconError):
    """A calibration file or a camera's parameters are unusable."""
