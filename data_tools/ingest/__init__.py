"""Raw recordings to a capture: video decoding (``video``), background plates (``background``),
foreground masks (``masks``) made consistent across views (``consistency``), the capture's
sources (``sources``) and the ingest step (``frames``); importers of other layouts
(``import_opencv``, ``middlebury``)."""

import os

# FFmpeg's own messages about a damaged stream would fill stderr, where mvcap reports the damage
# in one line (sources.check_in_step). OpenCV reads this once, when it first opens or writes a
# video, so it is set as soon as the command line (which imports this package) is loaded.
os.environ.setdefault("OPENCV_FFMPEG_LOGLEVEL", "-8")
