"""Learned detectors that ship their models with their library (MediaPipe, the ``pose``
extra): 2D human pose keypoints (``mediapipe_models``) and their meaning on mvcap's human
skeleton (``landmarks``). Nothing here downloads a model."""
