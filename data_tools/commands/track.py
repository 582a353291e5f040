"""`mvcap track CAPTURE OUT`: fit the skeleton to every frame's mesh (see docs/tracking.md)."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

from data_tools.bvh import write_bvh
from data_tools.capture import load_capture
from data_tools.errors import CaptureError
from data_tools.jsonio import write_json
from data_tools.outdir import fresh_output
from data_tools.skeleton_io import write_skeleton
from data_tools.track_io import Track
from recon.errors import ReconError
from recon.mesh import Mesh
from recon.mesh_io import read_ply, write_ply
from tracking.errors import TrackingError
from tracking.kinematics import local_rotations
from tracking.model import SkinBoneModel, build_model
from tracking.observation import Observation
from tracking.skeleton import Skeleton
from tracking.solver import ConvergenceCriteria
from tracking.terms.contact import ContactOptions
from tracking.terms.data import METRICS
from tracking.terms.reliability import ReliabilityOptions
from tracking.tracker import METHODS, PREDICTIONS, FrameResult, Tracker, TrackOptions

OUTPUTS = ("track.json", "motion.bvh", "model")


def add_parser(subparsers) -> None:
    defaults = TrackOptions()
    p = subparsers.add_parser(
        "track",
        help="track the skeleton through the reconstructed meshes",
        description="Build the skin-bone model from the first frame's mesh and skeleton.json, "
        "then fit it to each frame in turn (weighted bidirectional ICP, Levenberg-Marquardt). "
        "Writes OUT/track.json, OUT/motion.bvh and OUT/model/.",
    )
    p.add_argument("capture", type=Path, help="capture directory (with skeleton.json)")
    p.add_argument("out", type=Path, help="output directory; meshes are read from OUT/meshes")
    p.add_argument("--meshes", type=Path, help="read <frame>.ply from this folder instead")
    p.add_argument(
        "--method",
        choices=list(METHODS),
        default=defaults.method,
        help="icp: all weights 1; rho_c: contact only; rho_p: reliability only; full: both "
        f"(default {defaults.method})",
    )
    p.add_argument(
        "--alpha-c", type=float, help="rho_c steepness, 1/m (default 4 / tau_c)", metavar="A"
    )
    p.add_argument(
        "--tau-c",
        type=float,
        metavar="T",
        help="rho_c midpoint, metres (default: the model mesh's median edge)",
    )
    p.add_argument(
        "--alpha-p",
        type=float,
        default=defaults.reliability.alpha,
        metavar="A",
        help=f"rho_p steepness per unit of ZNCC (default {defaults.reliability.alpha:g})",
    )
    p.add_argument(
        "--tau-p",
        type=float,
        default=defaults.reliability.tau,
        metavar="T",
        help=f"rho_p midpoint, a ZNCC value (default {defaults.reliability.tau:g})",
    )
    p.add_argument(
        "--metric",
        choices=METRICS,
        default=defaults.metric,
        help=f"ICP residual (default {defaults.metric}; point-to-point is the paper's)",
    )
    p.add_argument(
        "--predict",
        choices=PREDICTIONS,
        default=defaults.prediction,
        help="start each frame from a constant-velocity prediction or from the previous pose "
        f"(default {defaults.prediction}; previous is the paper's)",
    )
    p.add_argument(
        "--max-iterations",
        type=int,
        metavar="N",
        help="most correspondence updates per frame and level (default 30 for point-to-plane, "
        "100 for point-to-point)",
    )
    p.add_argument("--fps", type=float, default=25.0, help="frame rate in motion.bvh (25)")
    p.add_argument("--force", action="store_true", help="replace earlier tracking outputs")
    p.add_argument("--quiet", action="store_true", help="print only the summary")
    p.set_defaults(run=run)


def run(args) -> int:
    capture = load_capture(args.capture)
    if capture.skeleton is None:
        raise CaptureError(
            f"{args.capture / 'skeleton.json'}: file not found (the tracker needs the skeleton "
            "at the first frame)"
        )
    if not args.fps > 0:
        raise CaptureError(f"--fps {args.fps}: must be positive")
    folder = args.meshes or args.out / "meshes"
    frames = mesh_frames(folder, capture.frames)
    _refuse_overwrite(args.out, args.force)
    model = model_from_mesh(capture.skeleton, read_mesh(folder / f"{frames[0]}.ply"))
    options = track_options(args, model)
    tracker = Tracker(model, options)
    for frame in frames:
        observation, reason = load_observation(folder / f"{frame}.ply", options)
        result = tracker.step(observation) if observation else tracker.carry(reason)
        if not args.quiet:
            print(_progress(frame, result), file=sys.stderr)
    write_outputs(args.out, tracker, frames, args.fps)
    print(summary(tracker, frames, args.out))
    return 0


def mesh_frames(folder: Path, capture_frames) -> list[str]:
    """The capture's frames from the first to the last that has a mesh in ``folder``.

    The first frame must have one; frames between without a usable mesh are tracked as
    "missing" (the previous pose carried forward).
    """
    if not folder.is_dir():
        raise CaptureError(
            f"{folder}: no meshes folder (run `mvcap recon CAPTURE OUT` first, or give --meshes)"
        )
    present = [i for i, f in enumerate(capture_frames) if (folder / f"{f}.ply").is_file()]
    if not present or present[0] != 0:
        raise CaptureError(
            f"{folder / (capture_frames[0] + '.ply')}: missing; the model is built from the "
            "capture's first frame, the frame skeleton.json describes"
        )
    return list(capture_frames[: present[-1] + 1])


def load_observation(path: Path, options: TrackOptions) -> tuple[Observation | None, str]:
    """The frame's observation, or ``None`` and why it cannot be used (no file, empty,
    unreadable). A mesh without ``zncc`` for a method that needs it stays an error: it is the
    wrong kind of input for the whole run, not one bad frame."""
    if not path.is_file():
        return None, "no mesh"
    try:
        mesh = read_mesh(path)
    except (CaptureError, ReconError) as exc:
        return None, str(exc).removeprefix(f"{path}: ")
    return observation_from_mesh(mesh, path, options), ""


def read_mesh(path: Path) -> Mesh:
    """A mesh with vertex normals (computed from its faces when the file has none)."""
    mesh = read_ply(path)
    if mesh.n_vertices == 0:
        raise CaptureError(f"{path}: the mesh is empty")
    return mesh if mesh.normals is not None else mesh.with_vertex_normals()


def model_from_mesh(skeleton: Skeleton, mesh: Mesh) -> SkinBoneModel:
    try:
        return build_model(skeleton, mesh.vertices, mesh.normals, mesh.faces)
    except TrackingError as exc:
        raise TrackingError(f"model from the first frame's mesh: {exc}") from None


def observation_from_mesh(mesh: Mesh, path: Path, options: TrackOptions) -> Observation:
    """The tracker's view of one mesh; ``zncc`` is required when the method uses rho_p."""
    zncc = mesh.attributes.get("zncc")
    if zncc is None and METHODS[options.method][1]:
        raise CaptureError(
            f"{path}: no 'zncc' vertex property, which --method {options.method} needs "
            "(meshes from `mvcap recon` have it; or use --method icp or rho_c)"
        )
    try:
        return Observation(mesh.vertices, mesh.normals, zncc)
    except TrackingError as exc:
        raise CaptureError(f"{path}: {exc}") from None


def track_options(args, model: SkinBoneModel) -> TrackOptions:
    """Options from the command line; rho_c's defaults come from the model's resolution."""
    contact = ContactOptions.derived(model.edge, alpha=args.alpha_c, tau=args.tau_c)
    overrides = {}
    if args.max_iterations is not None:
        if args.max_iterations < 1:
            raise CaptureError(f"--max-iterations {args.max_iterations}: must be at least 1")
        overrides["max_iteration"] = args.max_iterations
    return TrackOptions(
        method=args.method,
        contact=contact,
        reliability=ReliabilityOptions(alpha=args.alpha_p, tau=args.tau_p),
        metric=args.metric,
        prediction=args.predict,
        criteria=ConvergenceCriteria.for_metric(args.metric, **overrides),
    )


def _refuse_overwrite(out: Path, force: bool) -> None:
    existing = [name for name in OUTPUTS if (out / name).exists()]
    if existing and not force:
        raise CaptureError(
            f"{out}: already holds {', '.join(existing)} (use --force to replace them)"
        )


def write_outputs(out: Path, tracker: Tracker, frames: list[str], fps: float) -> None:
    """OUT/model/ (model.ply with a ``part`` property, skeleton.json), track.json, motion.bvh."""
    out.mkdir(parents=True, exist_ok=True)
    model = tracker.model
    with fresh_output(out / "model", force=True) as tmp:
        mesh = Mesh(
            model.vertices, model.faces, model.normals, {"part": model.parts.astype(np.int32)}
        )
        write_ply(tmp / "model.ply", mesh)
        write_skeleton(tmp / "skeleton.json", model.skeleton)
    write_json(out / "track.json", track_record(tracker, frames))
    results = tracker.results
    write_bvh(
        out / "motion.bvh",
        model.skeleton,
        np.stack([r.pose.root for r in results]),
        np.stack([local_rotations(model.skeleton, r.pose.rotations) for r in results]),
        1.0 / fps,
    )


def track_record(tracker: Tracker, frames: list[str]) -> dict:
    """track.json: the shared schema, per frame the pose and fit, and the tracker's settings."""
    skeleton = tracker.model.skeleton
    results = tracker.results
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


def _frame_extras(tracker: Tracker, result: FrameResult) -> dict:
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


def _progress(frame: str, result: FrameResult) -> str:
    if result.status == "missing":
        return f"tracked frame {frame}: missing ({result.reason}), previous pose carried forward"
    return (
        f"tracked frame {frame}: rms {1000 * result.rms:.1f} mm, {result.iterations} iterations, "
        f"{result.seconds:.2f} s, {result.status}"
    )


def summary(tracker: Tracker, frames: list[str], out: Path) -> str:
    results = tracker.results
    suspect = [f for f, r in zip(frames, results) if r.status == "suspect"]
    missing = [f"{f} ({r.reason})" for f, r in zip(frames, results) if r.status == "missing"]
    carried = "; ".join(missing) + " (previous pose carried forward)" if missing else "none"
    seconds = [r.seconds for r in results[1:] if r.status != "missing"] or [0.0]
    lines = [
        f"tracked      {len(frames)} frames ({frames[0]} .. {frames[-1]}), method "
        f"{tracker.options.method}, model {len(tracker.model.vertices)} vertices "
        f"(edge {100 * tracker.model.edge:.1f} cm)",
        f"time         median {np.median(seconds):.2f} s per frame",
        f"suspect      {', '.join(suspect) if suspect else 'none'}",
        f"missing      {carried}",
        f"written      {out / 'track.json'}, {out / 'motion.bvh'}, {out / 'model'}/",
    ]
    return "\n".join(lines)
