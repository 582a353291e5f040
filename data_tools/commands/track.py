"""`mvcap track CAPTURE OUT`: fit the skeleton to every frame's mesh (see docs/tracking.md)."""

from __future__ import annotations

import sys
from collections.abc import Callable
from dataclasses import dataclass, field, replace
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
from tracking.gaps import fill_gaps
from tracking.kinematics import local_rotations
from tracking.model import SkinBoneModel, build_model
from tracking.observation import Observation
from tracking.skeleton import Skeleton
from tracking.solver import ConvergenceCriteria
from tracking.terms.contact import ContactOptions
from tracking.terms.data import METRICS
from tracking.tracker import METHODS, PREDICTIONS, FrameResult, Tracker, TrackOptions

OUTPUTS = ("track.json", "motion.bvh", "model")


def add_parser(subparsers) -> None:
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
    add_options(p)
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
    settings = settings_from_args(args)
    folder = args.meshes or args.out / "meshes"
    frames = mesh_frames(folder, capture.frames)
    _refuse_overwrite(args.out, args.force)
    model = model_from_mesh(capture.skeleton, read_mesh(folder / f"{frames[0]}.ply"))
    options = settings.options_for(model)
    tracker = Tracker(model, options)

    def show(frame: str, result: FrameResult) -> None:
        if not args.quiet:
            print(progress_line(frame, result), file=sys.stderr)

    track_frames(tracker, folder, frames, show)
    write_outputs(args.out, tracker, frames, settings.fps)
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


def track_frames(
    tracker: Tracker,
    folder: Path,
    frames: list[str],
    on_frame: Callable[[str, FrameResult], None],
) -> None:
    """Track each frame's ``folder/<frame>.ply`` in turn, calling ``on_frame`` after each; a
    frame without a usable mesh carries the previous pose forward."""
    for frame in frames:
        observation, reason = load_observation(folder / f"{frame}.ply", tracker.options)
        result = tracker.step(observation) if observation else tracker.carry(reason)
        on_frame(frame, result)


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


@dataclass(frozen=True)
class TrackSettings:
    """Everything the tracking step is told; also the ``[track]`` table of a run's config.toml.

    Attributes:
        tracker: the tracker's options; their ``contact`` stays ``None`` here, rho_c is set by
            ``alpha_c`` and ``tau_c``, and ``criteria`` ``None`` means the metric's defaults.
        alpha_c: rho_c steepness, 1/m (``None``: 4 / tau_c).
        tau_c: rho_c midpoint, metres (``None``: the model mesh's median edge); see
            :meth:`ContactOptions.derived`.
        fps: frame rate written to motion.bvh (default 25).
    """

    tracker: TrackOptions = field(default_factory=TrackOptions)
    alpha_c: float | None = None
    tau_c: float | None = None
    fps: float = 25.0

    def __post_init__(self):
        if not self.fps > 0:
            raise CaptureError(f"fps {self.fps}: must be positive")
        if self.tracker.contact is not None:
            raise CaptureError("rho_c is set by alpha_c and tau_c, not by tracker.contact")

    def options_for(self, model: SkinBoneModel) -> TrackOptions:
        """The tracker's options for ``model``, with rho_c derived from its mesh resolution."""
        contact = ContactOptions.derived(model.edge, alpha=self.alpha_c, tau=self.tau_c)
        return replace(self.tracker, contact=contact)


def add_options(p) -> None:
    """The tracking flags, shared by `mvcap track` and `mvcap run`; each is ``None`` when not
    given, so that :func:`settings_from_args` keeps the base value."""
    defaults = TrackSettings()
    tracker = defaults.tracker
    p.add_argument(
        "--method",
        choices=list(METHODS),
        help="icp: all weights 1; rho_c: contact only; rho_p: reliability only; full: both "
        f"(default {tracker.method})",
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
        metavar="A",
        help=f"rho_p steepness per unit of ZNCC (default {tracker.reliability.alpha:g})",
    )
    p.add_argument(
        "--tau-p",
        type=float,
        metavar="T",
        help=f"rho_p midpoint, a ZNCC value (default {tracker.reliability.tau:g})",
    )
    p.add_argument(
        "--metric",
        choices=METRICS,
        help=f"ICP residual (default {tracker.metric}; point-to-point is the paper's)",
    )
    p.add_argument(
        "--predict",
        choices=PREDICTIONS,
        help="start each frame from a constant-velocity prediction or from the previous pose "
        f"(default {tracker.prediction}; previous is the paper's)",
    )
    p.add_argument(
        "--max-iterations",
        type=int,
        metavar="N",
        help="most correspondence updates per frame and level (default 30 for point-to-plane, "
        "100 for point-to-point)",
    )
    p.add_argument("--fps", type=float, help=f"frame rate in motion.bvh (default {defaults.fps:g})")


def settings_from_args(args, base: TrackSettings | None = None) -> TrackSettings:
    """``base`` (default: the defaults) with the flags of :func:`add_options` that were given
    applied over it."""
    base = base or TrackSettings()
    if args.fps is not None and not args.fps > 0:
        raise CaptureError(f"--fps {args.fps}: must be positive")
    tracker = base.tracker
    given = {"method": args.method, "metric": args.metric, "prediction": args.predict}
    reliability = {"alpha": args.alpha_p, "tau": args.tau_p}
    tracker = replace(
        tracker,
        reliability=replace(tracker.reliability, **_given(reliability)),
        **_given(given),
    )
    if args.max_iterations is not None:
        if args.max_iterations < 1:
            raise CaptureError(f"--max-iterations {args.max_iterations}: must be at least 1")
        criteria = tracker.criteria or ConvergenceCriteria.for_metric(tracker.metric)
        tracker = replace(tracker, criteria=replace(criteria, max_iteration=args.max_iterations))
    own = {"alpha_c": args.alpha_c, "tau_c": args.tau_c, "fps": args.fps}
    return replace(base, tracker=tracker, **_given(own))


def _given(values: dict) -> dict:
    return {key: value for key, value in values.items() if value is not None}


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
    results = fill_gaps(tracker.space, tracker.results)
    write_json(out / "track.json", track_record(tracker, frames, results))
    write_bvh(
        out / "motion.bvh",
        model.skeleton,
        np.stack([r.pose.root for r in results]),
        np.stack([local_rotations(model.skeleton, r.pose.rotations) for r in results]),
        1.0 / fps,
    )


def track_record(tracker: Tracker, frames: list[str], results: list[FrameResult]) -> dict:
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


def progress_line(frame: str, result: FrameResult) -> str:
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
    note = " (not fitted: pose interpolated or carried)"
    carried = "; ".join(missing) + note if missing else "none"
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
