"""The skeleton at a capture's first frame, without hand-work (`mvcap skeleton`): the frame's
views and visual hull (``frame``), a 2D pose detector's keypoints triangulated robustly
(``keypoints``), the human template fitted to the hull by the articulated tracker
(``hull_fit``), the rays through the silhouettes' outlines that the body fit holds the
capsules to (``rims``; the fit itself is :mod:`tracking.body_fit`), the picture of the result
in every camera (``overlay``) and the step that writes skeleton.json (``write``)."""
