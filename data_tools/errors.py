"""Errors raised by :mod:`data_tools` for bad captures, files and options."""


class CaptureError(ValueError):
    """A capture directory or file that breaks the contract; one line naming the file."""
