"""The keypoint step: a 2D pose detector's landmarks in every camera's image, per frame,
stored in CAPTURE/keypoints/ (:mod:`data_tools.files.keypoints`) for the tracker."""
