"""The skeleton at a capture's first frame, without hand-work (`mvcap skeleton`): the frame's
views and visual hull (``frame``), a 2D pose detector's keypoints triangulated robustly
(``keypoints``), the human template fitted to the hull by the articulated tracker
(``hull_fit``), joints moved onto the hull's medial axis (``centring``), the picture of the
result in every camera (``overlay``) and the step that writes skeleton.json (``write``)."""
