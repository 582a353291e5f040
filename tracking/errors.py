"""Errors raised by :mod:`tracking` for bad input."""


class TrackingError(ValueError):
    """Bad input to the tracker; the message is one line meant for the user."""


class SkeletonError(TrackingError):
    """A skeleton that is not a usable joint tree."""
