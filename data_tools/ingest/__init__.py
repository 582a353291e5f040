"""Raw recordings to a capture: video decoding (``video``), background plates (``background``),
foreground masks (``masks``) made consistent across views (``consistency``), the capture's
sources (``sources``) and the ingest step (``frames``); importers of other layouts
(``import_opencv``, ``middlebury``)."""
