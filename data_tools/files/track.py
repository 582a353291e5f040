"""``track.json``, shared by the tracker, the evaluator and ground truth.

``{"joints": [names], "parents": [parent index, -1 for the root],
"frames": [{"frame": "000000", "positions": [[x, y, z] per joint, metres], ...}, ...]}``;
frames may carry more keys (pose, energy, status, ...), kept as they are.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from data_tools.files.jsonio import write_json
from data_tools.files.schema import TrackFile, read_validated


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
    """A track file, checked against :class:`~data_tools.files.schema.TrackFile`."""
    return track_from_record(read_track_record(path))


def read_track_record(path: Path) -> TrackFile:
    """A track file as its validated record (with the ``tracker`` header, when it has one)."""
    return read_validated(TrackFile, path, "a track file")


def tracker_method(record: TrackFile) -> str | None:
    """The tracker method a track file records (``None``: it records none)."""
    return record.tracker.method if record.tracker else None


def track_from_record(record: TrackFile) -> Track:
    frames = [frame.model_dump(exclude_unset=True) for frame in record.frames]
    extras = [{k: v for k, v in f.items() if k not in ("frame", "positions")} for f in frames]
    positions = np.array([frame.positions for frame in record.frames], dtype=np.float64)
    return Track(
        list(record.joints),
        list(record.parents),
        [frame.frame for frame in record.frames],
        positions.reshape(len(frames), len(record.joints), 3),
        extras,
    )
