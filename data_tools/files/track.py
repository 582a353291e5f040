"""``track.json``, shared by the tracker, the evaluator and ground truth.

``{"joints": [names], "parents": [parent index, -1 for the root],
"frames": [{"frame": "000000", "positions": [[x, y, z] per joint, metres], ...}, ...]}``;
frames may carry more keys (pose, energy, status, ...), kept as they are.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from data_tools.errors import CaptureError
from data_tools.files.jsonio import read_json, write_json


@dataclass
class Track:
    """Joint positions over frames.

    Attributes:
        joints: ``J`` joint names; ``parents``: ``J`` parent indices (-1 for the root).
        frames: frame ids; ``positions``: ``(T, J, 3) float64`` metres.
        extras: per frame, the other keys of that frame's record.
    """

    joints: list[str]
    parents: list[int]
    frames: list[str]
    positions: np.ndarray
    extras: list[dict] = field(default_factory=list)

    def __post_init__(self):
        self.positions = np.asarray(self.positions, dtype=np.float64).reshape(
            len(self.frames), len(self.joints), 3
        )
        if not self.extras:
            self.extras = [{} for _ in self.frames]

    def to_dict(self) -> dict:
        records = [
            {"frame": frame, "positions": pos.tolist(), **extra}
            for frame, pos, extra in zip(self.frames, self.positions, self.extras)
        ]
        return {
            "joints": list(self.joints),
            "parents": [int(p) for p in self.parents],
            "frames": records,
        }

    def positions_of(self, frame: str) -> np.ndarray:
        return self.positions[self.frames.index(frame)]


def write_track(path: Path, track: Track) -> None:
    write_json(path, track.to_dict(), rows="frames")


def read_track(path: Path) -> Track:
    data = read_json(path)
    try:
        return _track_from_dict(data)
    except (TypeError, ValueError, KeyError) as exc:
        raise CaptureError(f"{path}: not a track file ({exc})") from None


def _track_from_dict(data) -> Track:
    joints, parents, records = data["joints"], data["parents"], data["frames"]
    if not (isinstance(joints, list) and isinstance(parents, list) and len(joints) == len(parents)):
        raise ValueError("'joints' and 'parents' must be lists of the same length")
    frames, positions, extras = [], [], []
    for record in records:
        pos = np.asarray(record["positions"], dtype=np.float64)
        if pos.shape != (len(joints), 3) or not np.isfinite(pos).all():
            raise ValueError(f"frame {record.get('frame')!r}: positions must be finite, J x 3")
        frames.append(str(record["frame"]))
        positions.append(pos)
        extras.append({k: v for k, v in record.items() if k not in ("frame", "positions")})
    stacked = np.stack(positions) if positions else np.zeros((0, len(joints), 3))
    return Track(list(joints), [int(p) for p in parents], frames, stacked, extras)
