"""The schemas of the JSON files mvcap reads back, checked in one place.

Every file mvcap reads after writing it (or that a user may have edited) is validated here with
pydantic before any of it is used: types, finite numbers, frame ids of digits, joint indices in
range, lists of matching lengths. A file that breaks its schema is one line naming the file and
the first offending key (``frames.1.frame: ...``), never a crash further on. Keys a schema does
not name are kept as they are (later versions may add some).

    track.json, ground_truth/joints.json   :class:`TrackFile`
    eval.json                              :class:`EvalFile`
    run.json                               :class:`RunState`
    recon.json                             :class:`ReconRecord`
    meshes/<frame>.json                    :class:`FrameRecord`
    methods/<name>/provenance.json         :class:`Provenance`
    CAPTURE/ingest/<frame>.json            :class:`IngestRecord`
    ground_truth/scene.json                :class:`SceneFile`

skeleton.json, a user's input with its own messages, is checked by :mod:`.skeleton`; the options
of config.toml by :func:`data_tools.files.toml.from_dict`.
"""

from __future__ import annotations

from pathlib import PurePosixPath
from typing import Annotated, Literal, TypeVar

from pydantic import (
    AfterValidator,
    BaseModel,
    ConfigDict,
    Field,
    ValidationError,
    field_validator,
)
from pydantic import model_validator as _model_validator

from data_tools.errors import CaptureError
from data_tools.files.jsonio import read_json
from recon.camera import MAX_TRANSLATION

FrameId = Annotated[str, Field(strict=True, pattern=r"^\d+$")]
Text = Annotated[str, Field(strict=True)]
Count = Annotated[int, Field(strict=True, ge=0)]
Number = Annotated[float, Field(strict=True, allow_inf_nan=False)]
Digest = Annotated[str, Field(strict=True, pattern=r"^[0-9a-f]{64}$")]
# a joint's coordinate, metres, as near the origin as a camera may be
Coordinate = Annotated[Number, Field(ge=-MAX_TRANSLATION, le=MAX_TRANSLATION)]
Point = tuple[Coordinate, Coordinate, Coordinate]
M = TypeVar("M", bound=BaseModel)


def _distinct(key: str, frames: list[str]) -> list[str]:
    """Refuse a frame id listed twice: a frame scored or kept twice hides another."""
    seen = set()
    for frame in frames:
        if frame in seen:
            raise ValueError(f"{key}: frame {frame} is listed twice")
        seen.add(frame)
    return frames


FrameIds = Annotated[list[FrameId], AfterValidator(lambda frames: _distinct("frames", frames))]


class _Schema(BaseModel):
    model_config = ConfigDict(extra="allow", frozen=True)


# ---------------------------------------------------------------------------- track.json
class TrackerRecord(_Schema):
    method: Text | None = None


class TrackFrame(_Schema):
    frame: FrameId
    positions: list[Point]
    status: Text | None = None
    rms_m: Number | None = None
    seconds: Number | None = None


class TrackFile(_Schema):
    """``{"joints": [J names], "parents": [J indices, -1 for the root], "frames": [...]}``."""

    joints: list[Text]
    parents: list[Annotated[int, Field(strict=True)]]
    frames: list[TrackFrame]
    tracker: TrackerRecord | None = None

    @_model_validator(mode="after")
    def _consistent(self):
        _distinct("frames", [frame.frame for frame in self.frames])
        count = len(self.joints)
        if len(self.parents) != count:
            raise ValueError(f"{len(self.parents)} parents for {count} joints")
        for i, parent in enumerate(self.parents):
            if not -1 <= parent < count or parent == i:
                raise ValueError(f"parents.{i}: {parent} is not another joint's index")
        for frame in self.frames:
            if len(frame.positions) != count:
                raise ValueError(
                    f"frame {frame.frame}: {len(frame.positions)} positions for {count} joints"
                )
        return self


# ---------------------------------------------------------------------------- eval.json
class Summary(_Schema):
    mean: Number
    median: Number
    worst: Number
    worst_frame: FrameId


class JointErrors(_Schema):
    frames: FrameIds
    joints: list[Text]
    mean_cm: list[Number]
    per_joint_cm: list[list[Number]]
    summary_cm: Summary

    @_model_validator(mode="after")
    def _consistent(self):
        if len(self.mean_cm) != len(self.frames) or len(self.per_joint_cm) != len(self.frames):
            raise ValueError("mean_cm and per_joint_cm need one entry per frame")
        if any(len(row) != len(self.joints) for row in self.per_joint_cm):
            raise ValueError("per_joint_cm needs one value per joint")
        return self


class EvalTrack(_Schema):
    path: Text
    method: Text | None = None
    frames: FrameIds
    seconds: dict[FrameId, Number]
    status: dict[FrameId, Text] = {}
    errors: JointErrors | None = None

    @field_validator("path")
    @classmethod
    def _inside(cls, path: str) -> str:
        parts = PurePosixPath(path).parts
        if not parts or PurePosixPath(path).is_absolute() or ".." in parts:
            raise ValueError(f"{path!r} is not a path inside OUT")
        return path


class FrameScores(_Schema):
    frame: FrameId
    vertices: Count
    accuracy_mean_cm: Number
    accuracy_p90_cm: Number
    completeness_pct: Number
    zncc_auc: Number | None = None
    zncc_median_right: Number | None = None
    wrong_vertices: Count | None = None
    unseen_vertices: Count | None = None


class EvalOptions(_Schema):
    complete_within_m: Number
    wrong_beyond_m: Number


class EvalFile(_Schema):
    frames: FrameIds
    scene: dict[Text, list[FrameId]]
    tracks: dict[Text, EvalTrack]
    reconstruction: list[FrameScores]
    skipped: dict[Text, Text]
    options: EvalOptions
    ground_truth: Text | None
    capture: Text | None = None
    recon_seconds: dict[FrameId, dict[Text, Number]] = {}
    voxel_m: Number | None = None


# ---------------------------------------------------------------------------- OUT's records
class RunState(_Schema):
    capture: Text | None = None
    track_inputs: Digest | None = None
    track_outputs: dict[Text, Digest] | None = None
    derived_from: dict[FrameId, Digest] | None = None
    recon_running: bool | None = None


class ReconEntry(_Schema):
    frame: FrameId
    status: Literal["done", "kept", "skipped"]
    reason: Text = ""
    vertices: Count = 0


class ReconRecord(_Schema):
    frames: list[ReconEntry]

    @_model_validator(mode="after")
    def _consistent(self):
        _distinct("frames", [entry.frame for entry in self.frames])
        return self


class ProcessRecord(_Schema):
    """The process that made a frame: :func:`data_tools.parallel.runner.process_memory`."""

    host: Text
    pid: Count
    rss_mib: Number
    peak_rss_mib: Number


class FrameRecord(_Schema):
    frame: FrameId
    vertices: Count
    seconds: dict[Text, Number]
    voxel: Number | None = None
    mean_zncc: Number | None = None
    cameras_left_out: list[Text] = []
    inputs: Digest | None = None
    calibration: Digest | None = None
    outputs: dict[Text, Digest] = {}
    process: ProcessRecord | None = None


class Provenance(_Schema):
    """What a folder of outputs was made from (``inputs``) and the digests of its files."""

    inputs: Digest
    outputs: dict[Text, Digest]


class IngestRecord(_Schema):
    """How `mvcap ingest` made a frame's files (``made``, its digest ``inputs``) and the
    digests of the files, by path relative to the capture."""

    frame: FrameId
    made: dict[Text, object]
    inputs: Digest
    outputs: dict[Text, Digest]


# ---------------------------------------------------------------------------- ground truth
class SceneFile(_Schema):
    notes: dict[Text, object] = {}

    @field_validator("notes")
    @classmethod
    def _frame_lists(cls, notes: dict) -> dict:
        for key, value in notes.items():
            if key.endswith("_frames") and not (
                isinstance(value, list)
                and all(isinstance(v, int) and not isinstance(v, bool) for v in value)
            ):
                raise ValueError(f"{key}: expected a list of frame numbers")
        return notes


# ---------------------------------------------------------------------------- reading
def validated(model: type[M], data, path, what: str) -> M:
    """``data`` (as read from ``path``) checked against ``model``; a one-line
    :class:`CaptureError` naming the file, ``what`` it should be and the first bad key."""
    try:
        return model.model_validate(data)
    except ValidationError as exc:
        errors = exc.errors()
        first = errors[0]
        where = ".".join(str(part) for part in first["loc"])
        message = first["msg"].removeprefix("Value error, ")
        more = f" and {len(errors) - 1} more" if len(errors) > 1 else ""
        raise CaptureError(
            f"{path}: not {what} ({where + ': ' if where else ''}{message}{more})"
        ) from None


def read_validated(model: type[M], path, what: str) -> M:
    """The JSON file ``path`` read and checked against ``model`` (see :func:`validated`)."""
    return validated(model, read_json(path), path, what)
