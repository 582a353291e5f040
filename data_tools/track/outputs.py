"""The tracking step's files: OUT/model/, OUT/track.json, and the motion for other tools:
OUT/motion.bvh (animation tools), OUT/motion.glb (glTF 2.0: the model skinned and animated) and
OUT/joints.c3d (biomechanics tools). See docs/tracking.md for how to open each."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from data_tools.files.atomic import replaced_folder
from data_tools.files.bvh import write_bvh
from data_tools.files.c3d import write_c3d
from data_tools.files.digest import folder_digests
from data_tools.files.gltf import SkinnedMesh, write_glb
from data_tools.files.jsonio import write_json
from data_tools.files.motion import Motion, frame_times, in_axes
from data_tools.files.skeleton import write_skeleton
from data_tools.files.track import Track
from data_tools.track.keypoints import TrackedKeypoints
from data_tools.track.observations import read_mesh
from data_tools.track.settings import TrackSettings
from recon.mesh import Mesh
from recon.mesh_io import write_ply
from tracking.gaps import fill_gaps
from tracking.kinematics import local_rotations
from tracking.model import SkinBoneModel
from tracking.tracker import TrackedFrame, Tracker

OUTPUTS = ("track.json", "motion.bvh", "motion.glb", "joints.c3d", "model")
# The files of OUTPUTS whose digests a provenance record holds.
OUTPUT_FILES = (
    "track.json",
    "motion.bvh",
    "motion.glb",
    "joints.c3d",
    "model/model.ply",
    "model/skeleton.json",
)


def existing_outputs(out: Path) -> list[str]:
    """The names of :data:`OUTPUTS` that ``out`` already holds."""
    return [name for name in OUTPUTS if (Path(out) / name).exists()]


def output_digests(out: Path) -> dict[str, str] | None:
    """Digests of :data:`OUTPUT_FILES` in ``out`` (``None`` when one is missing)."""
    return folder_digests(out, OUTPUT_FILES)


def write_outputs(
    out: Path,
    tracker: Tracker,
    frames: list[str],
    settings: TrackSettings,
    fps: float,
    meshes: Path,
    keypoints: TrackedKeypoints | None = None,
) -> None:
    """Every file of :data:`OUTPUTS`; ``fps``: frame numbers per second (the motion's times),
    ``meshes``: the folder of the meshes tracked (the first one's ZNCC colours motion.glb),
    ``keypoints``: those the tracker was given (recorded in track.json)."""
    out.mkdir(parents=True, exist_ok=True)
    model = tracker.model
    with replaced_folder(out / "model", force=True) as tmp:
        mesh = Mesh(
            model.vertices, model.faces, model.normals, {"part": model.parts.astype(np.int32)}
        )
        write_ply(tmp / "model.ply", mesh)
        write_skeleton(tmp / "skeleton.json", model.skeleton)
    results = fill_gaps(tracker.space, tracker.results)
    record = track_record(tracker, frames, results, () if keypoints is None else keypoints.cameras)
    record["fps"] = fps
    if keypoints is not None:
        record["tracker"]["keypoints"] = _keypoint_record(tracker, keypoints)
    write_json(out / "track.json", record, rows="frames")
    motion = Motion(
        model.skeleton,
        np.stack([r.pose.root for r in results]),
        np.stack([local_rotations(model.skeleton, r.pose.rotations) for r in results]),
        frame_times(frames, fps),
    )
    bvh = in_axes(motion, settings.bvh_up, settings.bvh_units)
    write_bvh(out / "motion.bvh", bvh.skeleton, bvh.roots, bvh.local, bvh.frame_time)
    colours = _zncc_colours(model, read_mesh(meshes / f"{frames[0]}.ply"))
    write_glb(out / "motion.glb", motion, _skinned(model, colours if settings.glb_zncc else None))
    write_c3d(
        out / "joints.c3d", list(model.skeleton.names), motion.joints(), 1 / motion.frame_time
    )


def _skinned(model: SkinBoneModel, colours: np.ndarray | None) -> SkinnedMesh:
    """The model as a mesh skinned to the joint that starts each vertex's bone."""
    joints = model.skeleton.bones[model.parts, 0]
    return SkinnedMesh(model.vertices, model.normals, model.faces, joints, colours)


def _zncc_colours(model: SkinBoneModel, first: Mesh) -> np.ndarray | None:
    """``(N, 3)`` colours of the model's vertices from the first mesh's ZNCC (the model is that
    mesh, its vertices reordered): red -1, yellow 0, blue +1 as in the report, grey where it
    is not finite; ``None`` for a mesh without ZNCC."""
    from scipy.spatial import cKDTree

    zncc = first.attributes.get("zncc")
    if zncc is None:
        return None
    _, index = cKDTree(first.vertices).query(model.vertices)
    value = np.asarray(zncc, dtype=np.float64)[index]
    stops = np.array([[0.84, 0.19, 0.15], [1.0, 1.0, 0.75], [0.27, 0.46, 0.71]])
    s = np.clip(np.nan_to_num(value, nan=0.0), -1, 1)[:, None]
    colours = np.where(
        s < 0, stops[1] + s * (stops[1] - stops[0]), stops[1] + s * (stops[2] - stops[1])
    )
    colours[~np.isfinite(value)] = 0.62
    return colours


def joint_track(
    tracker: Tracker,
    frames: list[str],
    results: list[TrackedFrame],
    extras: list[dict] | None = None,
) -> Track:
    """The joints of ``results`` (one per frame) as a :class:`Track`, with each frame's
    ``extras`` if given."""
    skeleton = tracker.model.skeleton
    joints = np.stack([r.joints for r in results])
    return Track(list(skeleton.names), skeleton.parents.tolist(), frames, joints, extras or [])


def track_record(
    tracker: Tracker,
    frames: list[str],
    results: list[TrackedFrame],
    cameras: tuple[str, ...] = (),
) -> dict:
    """track.json: the shared schema, per frame the pose and fit, and the tracker's settings;
    ``cameras``: the keypoints' cameras, which a frame's ``mirrored_views`` name."""
    extras = [_frame_extras(tracker, r, cameras) for r in results]
    track = joint_track(tracker, frames, results, extras)
    options = tracker.options
    record = track.to_dict()
    record["skipped"] = [
        {"frame": f, "reason": r.reason} for f, r in zip(frames, results) if r.status == "missing"
    ]
    record["reseated"] = [
        {"frame": f, "limb": r.reseated} for f, r in zip(frames, results) if r.reseated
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
        "zncc_informative": tracker.model.zncc_informative,
        "pose": "root: root joint position (m); rotations: per joint, rotation vector (rad) "
        "relative to the parent joint's frame (the root's relative to the world), in "
        "skeleton.json's reference pose",
    }
    return record


def _keypoint_record(tracker: Tracker, keypoints: TrackedKeypoints) -> dict:
    """track.json's ``tracker.keypoints``: the cameras, the markers and their offsets from the
    joints at the model's frame and the weight."""
    skeleton = tracker.model.skeleton
    markers = keypoints.markers
    offsets = np.linalg.norm(markers.rest - skeleton.positions[markers.joints], axis=1)
    return {
        "cameras": list(keypoints.cameras),
        "weight": tracker.options.keypoints.weight,
        "marker_offsets_m": {
            skeleton.names[j]: round(float(d), 4) for j, d in zip(markers.joints, offsets)
        },
    }


def _frame_extras(tracker: Tracker, result: TrackedFrame, names: tuple[str, ...]) -> dict:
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
    if result.keypoint_px is not None:
        extras["keypoint_px"] = _finite_or_none(round(result.keypoint_px, 2))
        extras["mirrored_views"] = [names[v] for v in result.mirrored]
    if result.lost:
        extras["lost_limbs"] = list(result.lost)
    if result.reason:
        extras["reason"] = result.reason
    return extras


def _finite_or_none(value: float) -> float | None:
    return value if np.isfinite(value) else None
