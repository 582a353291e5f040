"""The tracking step's files: OUT/model/, OUT/track.json and OUT/motion.bvh."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from data_tools.files.atomic import replaced_folder
from data_tools.files.bvh import write_bvh
from data_tools.files.jsonio import write_json
from data_tools.files.skeleton import write_skeleton
from data_tools.files.track import Track
from recon.mesh import Mesh
from recon.mesh_io import write_ply
from tracking.gaps import fill_gaps
from tracking.kinematics import local_rotations
from tracking.tracker import TrackedFrame, Tracker

OUTPUTS = ("track.json", "motion.bvh", "model")


def existing_outputs(out: Path) -> list[str]:
    """The names of :data:`OUTPUTS` that ``out`` already holds."""
    return [name for name in OUTPUTS if (Path(out) / name).exists()]


def write_outputs(out: Path, tracker: Tracker, frames: list[str], fps: float) -> None:
    """OUT/model/ (model.ply with a ``part`` property, skeleton.json), track.json, motion.bvh."""
    out.mkdir(parents=True, exist_ok=True)
    model = tracker.model
    with replaced_folder(out / "model", force=True) as tmp:
        mesh = Mesh(
            model.vertices, model.faces, model.normals, {"part": model.parts.astype(np.int32)}
        )
        write_ply(tmp / "model.ply", mesh)
        write_skeleton(tmp / "skeleton.json", model.skeleton)
    results = fill_gaps(tracker.space, tracker.results)
    write_json(out / "track.json", track_record(tracker, frames, results), rows="frames")
    write_bvh(
        out / "motion.bvh",
        model.skeleton,
        np.stack([r.pose.root for r in results]),
        np.stack([local_rotations(model.skeleton, r.pose.rotations) for r in results]),
        1.0 / fps,
    )


def track_record(tracker: Tracker, frames: list[str], results: list[TrackedFrame]) -> dict:
    """track.json: the shared schema, per frame the pose and fit, and the tracker's settings."""
    skeleton = tracker.model.skeleton
    track = Track(
        list(skeleton.names),
        skeleton.parents.tolist(),
        frames,
        np.stack([r.joints for r in results]),
        [_frame_extras(tracker, r) for r in results],
    )
    options = tracker.options
    record = track.to_dict()
    record["skipped"] = [
        {"frame": f, "reason": r.reason} for f, r in zip(frames, results) if r.status == "missing"
    ]
    record["tracker"] = {
        "method": options.method,
        "metric": options.metric,
        "prediction": options.prediction,
        "alpha_c": tracker.contact_options.alpha,
        "tau_c": tracker.contact_options.tau,
        "alpha_p": options.reliability.alpha,
        "tau_p": options.reliability.tau,
        "model_edge_m": tracker.model.edge,
        "model_vertices": len(tracker.model.vertices),
        "pose": "root: root joint position (m); rotations: per joint, rotation vector (rad) "
        "relative to the parent joint's frame (the root's relative to the world), in "
        "skeleton.json's reference pose",
    }
    return record


def _frame_extras(tracker: Tracker, result: TrackedFrame) -> dict:
    extras = {
        "pose": {
            "root": result.pose.root.tolist(),
            "rotations": tracker.space.local_rotvecs(result.pose).tolist(),
        },
        "energy": _finite_or_none(result.energy),
        "rms_m": _finite_or_none(result.rms),
        "iterations": result.iterations,
        "lm_steps": result.lm_steps,
        "converged": result.converged,
        "start": result.start,
        "seconds": round(result.seconds, 4),
        "status": result.status,
    }
    if result.reason:
        extras["reason"] = result.reason
    return extras


def _finite_or_none(value: float) -> float | None:
    return value if np.isfinite(value) else None
