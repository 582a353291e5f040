"""What one frame's reconstruction is made from, as digests its ``<frame>.json`` records.

A frame's meshes hold for the current capture and options only while these digests agree:

* ``inputs``: SHA-256 over the frame's image and mask files in every camera (their bytes),
  the calibration (:func:`~data_tools.files.digest.calibration_digest`) and the ``[recon]`` options;
* ``calibration``: SHA-256 of every camera's name, size, K, distortion, R and t as loaded, so
  the same cameras written as COLMAP or EasyMocap files give the same digest.

Hashing reads each image once more (about 1 ms per frame for 6 cameras at 320x240); see
docs/pipeline.md for the measured overhead.
"""

from __future__ import annotations

import hashlib

from data_tools.capture.load import Capture
from data_tools.files import toml
from data_tools.files.digest import calibration_digest, file_digest, value_digest
from data_tools.reconstruction.options import ReconOptions


def frame_inputs(capture: Capture, frame: str, options: ReconOptions) -> str:
    """Hex SHA-256 of everything the reconstruction of ``frame`` reads (see the module)."""
    digest = hashlib.sha256()
    digest.update(calibration_digest(capture.cameras).encode())
    digest.update(value_digest(toml.to_dict(options)).encode())
    for table in (capture.image_paths, capture.mask_paths or {}):
        for cam in capture.camera_names:
            path = table[cam][frame]
            digest.update(f"{cam}/{path.name}:{file_digest(path)}".encode())
    return digest.hexdigest()
