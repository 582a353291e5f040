"""CAPTURE/keypoints/<frame>.json: a 2D pose detector's landmarks in each camera's image.

    {"cameras": {"cam01": {"detector": "mediapipe-pose-0.10.14-full, any way up",
                           "image": SHA-256 of the image file, "turns": 0,
                           "uv": [[x, y] or null, ... one per landmark], "confidence": [...]}}}

Pixels with centres at integers, in the stored image; ``turns`` the quarter turns of the image
the person was found in (its landmarks are turned back already); ``null`` and confidence 0
where the detector found nobody. Each camera's entry holds while its image has the digest
recorded, whichever detector made it (`mvcap keypoints --force` detects again): `mvcap
keypoints` detects only where it does not.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
from pydantic import Field, model_validator

from data_tools.files.jsonio import write_json
from data_tools.files.schema import Count, Digest, Number, Text, _Schema, read_validated

FOLDER = "keypoints"


class CameraKeypoints(_Schema):
    detector: Text
    image: Digest
    turns: Count = 0
    uv: list[tuple[Number, Number] | None]
    confidence: list[Number]

    @model_validator(mode="after")
    def _one_confidence_per_landmark(self):
        if len(self.uv) != len(self.confidence):
            raise ValueError(f"{len(self.uv)} landmarks but {len(self.confidence)} confidences")
        return self


class KeypointFile(_Schema):
    cameras: dict[Text, CameraKeypoints] = Field(default_factory=dict)


@dataclass(frozen=True, eq=False)
class Detected:
    """One camera's landmarks: ``uv (L, 2)`` pixels (NaN: not found), ``confidence (L,)``,
    the quarter ``turns`` it was found at, the ``image`` digest it was detected in and the
    ``detector`` that found it."""

    uv: np.ndarray
    confidence: np.ndarray
    turns: int
    image: str
    detector: str


def keypoints_path(capture_root: Path, frame: str) -> Path:
    return Path(capture_root) / FOLDER / f"{frame}.json"


def read_keypoints(path: Path) -> dict[str, Detected]:
    """Each camera's landmarks in ``path``."""
    record = read_validated(KeypointFile, path, "a keypoints file")
    cameras = {}
    for name, entry in record.cameras.items():
        uv = np.array([(np.nan, np.nan) if p is None else p for p in entry.uv], dtype=np.float64)
        confidence = np.asarray(entry.confidence, dtype=np.float64)
        uv = uv.reshape(-1, 2)
        cameras[name] = Detected(uv, confidence, entry.turns, entry.image, entry.detector)
    return cameras


def write_keypoints(path: Path, cameras: dict[str, Detected]) -> None:
    """Write one frame's landmarks (atomically)."""
    entries = {}
    for name, found in sorted(cameras.items()):
        uv = [[round(float(v), 2) for v in p] if np.isfinite(p).all() else None for p in found.uv]
        entries[name] = {
            "detector": found.detector,
            "image": found.image,
            "turns": int(found.turns),
            "uv": uv,
            "confidence": [round(float(c), 4) for c in np.nan_to_num(found.confidence)],
        }
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    write_json(path, {"cameras": entries}, indent=None)
