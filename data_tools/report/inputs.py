"""What the report reads about one run (OUT/meshes, OUT/track.json, OUT/eval.json and its
distances, the capture); each part may be missing, and the run says why."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from checks.files import opened
from data_tools.capture.load import Capture, load_capture
from data_tools.errors import CaptureError
from data_tools.evaluation.evaluate import DISTANCES
from data_tools.files import toml
from data_tools.files.digest import calibration_digest
from data_tools.files.jsonio import read_json
from data_tools.files.schema import EvalFile, validated
from data_tools.files.track import (
    Track,
    read_track,
    read_track_record,
    track_from_record,
    tracker_method,
)
from data_tools.pipeline.config import RunConfig
from data_tools.pipeline.record import CONFIG, STATE, read_state
from data_tools.reconstruction.files import MESHES, frame_record, mesh_frames, read_frame_records
from data_tools.reconstruction.provenance import frame_inputs
from recon.mesh import Mesh
from recon.mesh_io import read_ply


@dataclass
class Run:
    """Everything the report reads about one run; ``None`` or empty where a file is absent.

    Attributes:
        result: OUT/eval.json; ``capture``: the capture; ``frames``: the frames with a mesh;
        recon: their ``<frame>.json`` records; tracks: OUT/track.json as ``"track"`` and the
        methods eval.json lists; truth: the true joints; missing: what could not be had, why;
        distance_file: OUT/eval_distances.npz, if there is one (read a frame at a time);
        track_methods: the method each track file records having been made by.
    """

    out: Path
    result: dict | None
    capture: Capture | None
    frames: list[str]
    recon: dict[str, dict]
    tracks: dict[str, Track]
    truth: Track | None
    missing: list[str]
    distance_file: Path | None = None
    meshes: dict[str, Mesh] = field(default_factory=dict)
    track_methods: dict[str, str | None] = field(default_factory=dict)

    def mesh(self, frame: str) -> Mesh:
        if frame not in self.meshes:
            self.meshes[frame] = read_ply(self.out / MESHES / f"{frame}.ply")
        return self.meshes[frame]

    def distances(self, frame: str) -> np.ndarray | None:
        """``(N,) float32`` distance (metres) of the frame's vertices to the true surface, as
        `mvcap eval` measured it; ``None`` where it did not (or for another mesh)."""
        if self.distance_file is None:
            return None
        values = read_distances(self.distance_file, frame)
        return (
            values
            if values is not None and values.shape == (self.mesh(frame).n_vertices,)
            else None
        )

    def errors(self, label: str | None) -> dict[str, float]:
        """Frame to mean joint error (cm) of a track, from eval.json; empty without."""
        track = self.result["tracks"].get(label, {}) if self.result and label else {}
        errors = track.get("errors")
        return dict(zip(errors["frames"], errors["mean_cm"])) if errors else {}

    def method(self, label: str) -> str | None:
        """The tracker method of a track: from eval.json, else from the track file, else the
        label of a method's own."""
        if self.result and label in self.result["tracks"]:
            return self.result["tracks"][label]["method"]
        return self.track_methods.get(label) or (label if label != "track" else None)

    @property
    def main_track(self) -> str | None:
        """The label of the track drawn and timed: OUT/track.json, else the full method."""
        return next(
            (k for k in ("track", "full") if k in self.tracks), next(iter(self.tracks), None)
        )


def load_run(out: Path, capture: Path | None) -> Run:
    """Read what exists of a run; the capture from ``capture``, else the one eval.json names,
    else the one OUT/run.json records the meshes were made from."""
    out = Path(out)
    missing = []
    result = read_eval(out / "eval.json") if (out / "eval.json").is_file() else None
    if result is None:
        missing.append(
            f"no {out / 'eval.json'}: scores against ground truth need "
            f"`mvcap eval {out} --gt CAPTURE/ground_truth`"
        )
    capture = capture or (Path(result["capture"]) if result and result.get("capture") else None)
    capture = capture or recorded_capture(out, missing)
    if capture is None:
        missing.append("no capture (give --capture): no images, cameras or re-projection")
    frames = mesh_frames(out / MESHES) if (out / MESHES).is_dir() else []
    if not frames:
        missing.append(f"no meshes in {out / MESHES}")
    tracks, methods = {}, {}
    paths = {"track": out / "track.json"}
    if result:
        paths.update({k: out / t["path"] for k, t in result["tracks"].items() if k != "track"})
    for label, path in paths.items():
        if path.is_file():
            record = read_track_record(path)
            tracks[label], methods[label] = track_from_record(record), tracker_method(record)
    if not tracks:
        missing.append(f"no {out / 'track.json'}: run `mvcap track CAPTURE {out}`")
    truth_path = (
        Path(result["ground_truth"]) / "joints.json" if result and result["ground_truth"] else None
    )
    truth = read_track(truth_path) if truth_path and truth_path.is_file() else None
    return Run(
        out,
        result,
        _capture_of(out, capture, frames) if capture else None,
        frames,
        read_frame_records(out / MESHES, frames),
        tracks,
        truth,
        missing,
        out / DISTANCES if (out / DISTANCES).is_file() else None,
        track_methods=methods,
    )


def recorded_capture(out: Path, missing: list[str] | None = None) -> Path | None:
    """The capture OUT/run.json records the meshes were made from, where it still exists
    (else why not, in ``missing`` when given)."""
    capture = read_state(out).get("capture")
    if not isinstance(capture, str):
        return None
    if not Path(capture).is_dir():
        if missing is not None:
            missing.append(f"the capture {out / STATE} names, {capture}, is not there any more")
        return None
    return Path(capture)


def _capture_of(out: Path, root: Path, frames: list[str]) -> Capture:
    """The capture at ``root``, refused when it is not the one OUT's first mesh was made from:
    other cameras than its record names, or (with OUT's [recon] options) other images or masks
    of that frame."""
    capture = load_capture(root)
    record = frame_record(out / MESHES, frames[0]) if frames else None
    if record is None:
        return capture
    mesh = out / MESHES / f"{frames[0]}.ply"
    if record.calibration and record.calibration != calibration_digest(capture.cameras):
        what = "its cameras are not those"
    elif record.inputs and _made_from_other_images(out, capture, frames[0], record.inputs):
        what = f"its images or masks of frame {frames[0]} are not those"
    else:
        return capture
    raise CaptureError(
        f"capture {root}: {what} {mesh} was made from: give this run's capture with --capture"
    )


def _made_from_other_images(out: Path, capture: Capture, frame: str, inputs: str) -> bool:
    """Whether ``frame`` of ``capture``, with OUT's [recon] options, has other inputs than
    ``inputs`` (``False`` where OUT's options cannot be read to tell)."""
    try:
        options = toml.from_dict(RunConfig, toml.read_toml(out / CONFIG)).recon
    except CaptureError:
        return False
    if frame not in capture.frames or not capture.has_masks:
        return True
    return frame_inputs(capture, frame, options) != inputs


def read_eval(path: Path) -> dict:
    """OUT/eval.json, checked against :class:`~data_tools.files.schema.EvalFile`."""
    result = read_json(path)
    validated(EvalFile, result, path, "an eval.json of `mvcap eval`")
    return result


def read_distances(path: Path, frame: str) -> np.ndarray | None:
    """One frame's array of OUT/eval_distances.npz; ``None`` where the file has none."""
    try:
        with opened(path, "arrays", CaptureError) as fh, np.load(fh, allow_pickle=False) as data:
            return data[frame] if frame in data.files else None
    except CaptureError:
        raise
    except (OSError, ValueError) as exc:
        raise CaptureError(f"{path}: not a distances file of `mvcap eval` ({exc})") from None
