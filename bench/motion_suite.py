"""Real human motion: the CMU clips of ``../shared/data/cmu-mocap`` driving the capsule human,
reconstructed, then tracked with the four methods (docs/tracking.md)::

    python -m bench motion_suite [--mode quick|full] [--clips 002_05,...] [--start window|touch]
                                 [--methods icp,rho_c,rho_p,full] [--frames 60]
                                 [--bodies clip,long-arms,...] [--skeletons true,hull,keypoints]

Per clip: a window of arm motion near the body (``window``) or one that starts with the hands
already on the body (``touch``), 60 frames at 20 fps (every 3rd clip frame). ``quick``: 12
cameras at 640x480; ``full``: 15 cameras at XGA; both at 1 cm voxels (the paper's).

Bodies (``BODIES``): the clip's own (``clip``) and variants the human template was not made
from (:class:`data_tools.synth.proportions.Proportions`). Skeletons: ``true`` (the synth's), or
fitted by ``mvcap skeleton`` at the window's first frame with the ``hull`` or the ``keypoints``
method (the detections simulated from the truth with MediaPipe's noise,
:func:`data_tools.synth.keypoints.simulate_keypoints`), as a user without the truth starts.
The captures, meshes and fitted skeletons are kept in out/bench/motion_suite/ and reused
(delete to redo). Per window, body, skeleton and method: mean / worst-frame mean joint error,
the worst joint, suspect frames, iterations and seconds per frame.
"""

from __future__ import annotations

import argparse
import shutil
import time
from pathlib import Path

import numpy as np

from bench.common import RESULTS, save
from data_tools.capture.load import load_capture
from data_tools.cli import main as mvcap
from data_tools.evaluation.measures import joint_errors
from data_tools.files.jsonio import read_json
from data_tools.files.track import read_track
from data_tools.pipeline.config import Execution
from data_tools.pipeline.run import reconstruct_capture
from data_tools.reconstruction.options import ReconOptions
from data_tools.skeleton.write import SkeletonOptions, make_skeleton
from data_tools.synth.bvh_scene import HEAD
from data_tools.synth.keypoints import simulate_keypoints
from data_tools.synth.proportions import Proportions
from data_tools.track.observations import read_mesh, required_skeleton, tracked_frames
from data_tools.track.outputs import joint_track
from data_tools.track.sequence import track_sequence
from data_tools.track.settings import TrackSettings
from recon.visual_hull import HullOptions
from tracking.gaps import fill_gaps
from tracking.neighbours import KnnIndex
from tracking.tracker import METHODS, TrackOptions

HANDS = ("l_hand", "r_hand")
CLIPS = Path(__file__).resolve().parents[2] / "shared" / "data" / "cmu-mocap"
STEP = 3
# clip: (first frame of a window with the arms moving near the body, a frame where the hands
# already touch the body); measured on the clips (contacts within 1 cm of torso, pelvis, thighs).
WINDOWS = {
    "002_05": (331, 394),
    "002_06": (403, 403),
    "002_07": (36, 3),
    "005_02": (48, 102),
    "005_12": (489, 480),
    "006_14": (12, 59),
}
BODIES = {  # name: mvcap synth bvh --proportions
    "clip": "",
    "long-arms": "arms=1.2,legs=0.85",
    "hands": "arms=0.9,arms_radii=0.8,legs_radii=1.15,hands=0.08",
    "stocky": "legs=0.9,torso=1.1,radii=1.15,torso_radii=1.2",
}
SKELETONS = ("true", "hull", "keypoints")
MODES = {
    "quick": {"cameras": 12, "resolution": "640x480", "voxel": 0.01},
    "full": {"cameras": 15, "resolution": "1024x768", "voxel": 0.01},
}


def prepared(clip: str, start: int, frames: int, mode: str, body: str = "clip") -> Path:
    """The folder holding ``capture/`` and ``out/meshes`` of a clip's window with ``body``
    (made if needed)."""
    setting = MODES[mode]
    folder = RESULTS / "motion_suite" / (mode if body == "clip" else f"{mode}-{body}")
    folder /= f"{clip}-{start}"
    capture = folder / "capture"
    if not _holds(capture, frames, Proportions.parse(BODIES[body])):
        argv = ["synth", "bvh", str(CLIPS / f"{clip}.bvh"), str(capture), "--force", "--quiet"]
        argv += ["--start", str(start), "--stop", str(start + STEP * frames), "--step", str(STEP)]
        argv += ["--cameras", str(setting["cameras"]), "--resolution", setting["resolution"]]
        argv += ["--workers", "2"]
        argv += ["--proportions", BODIES[body]] if BODIES[body] else []
        assert mvcap(argv) == 0, f"synth {clip} failed"
        shutil.rmtree(folder / "fit", ignore_errors=True)
    options = ReconOptions(hull=HullOptions(voxel=setting["voxel"]))
    reconstruct_capture(capture, folder / "out", None, options, Execution(workers=2))
    return folder


def _holds(capture: Path, frames: int, body: Proportions) -> bool:
    """Whether ``capture`` is a finished synth of ``frames`` frames with ``body`` and the head
    the synth gives now (a cached window made with another ``--frames``, another body or before
    the head had a face, is made again)."""
    truth, scene = capture / "ground_truth" / "joints.json", capture / "ground_truth" / "scene.json"
    if not (truth.is_file() and scene.is_file()):
        return False
    notes = read_json(scene).get("notes", {})
    made = Proportions(**notes.get("proportions", {}))
    return len(read_track(truth).frames) == frames and notes.get("head") == HEAD and made == body


def fitted_skeleton(folder: Path, method: str) -> Path:
    """A capture folder beside the window's holding the skeleton ``mvcap skeleton`` fits with
    ``method`` at its first frame (``true``: the window's own capture, the synth's skeleton).

    The folder links the capture's images, masks, calibration and truth; the keypoints method
    reads detections simulated from the truth there.
    """
    capture = folder / "capture"
    if method == "true":
        return capture
    fit = folder / "fit" / method
    if not (fit / "skeleton.json").is_file():
        fit.mkdir(parents=True, exist_ok=True)
        for name in ("calibration", "capture.json", "images", "masks", "ground_truth"):
            if not (fit / name).exists():
                (fit / name).symlink_to(capture.resolve() / name)
        if method == "keypoints" and not (fit / "keypoints").is_dir():
            simulate_keypoints(fit)
        make_skeleton(fit, SkeletonOptions(method=method), force=True)
    return fit


def skeleton_error(folder: Path, fit: Path) -> tuple[float, float]:
    """Mean and worst joint distance (cm) of the skeleton in ``fit`` from the truth at the
    window's first frame."""
    truth = read_track(folder / "capture" / "ground_truth" / "joints.json")
    skeleton = load_capture(fit).skeleton
    off = 100 * np.linalg.norm(skeleton.positions - truth.positions[0], axis=1)
    return float(off.mean()), float(off.max())


def tracked(folder: Path, options: TrackOptions, skeleton: str = "true") -> dict:
    """Track the window's meshes from the ``skeleton`` of :func:`fitted_skeleton`; errors (cm)
    against the truth, status, effort."""
    capture = load_capture(fitted_skeleton(folder, skeleton))
    meshes = folder / "out" / "meshes"
    frames = tracked_frames(meshes, capture.frames)
    start = time.perf_counter()
    tracker = track_sequence(
        required_skeleton(capture), meshes, frames, TrackSettings(tracker=options)
    )
    seconds = time.perf_counter() - start
    estimate = joint_track(tracker, frames, fill_gaps(tracker.space, tracker.results))
    errors = joint_errors(estimate, read_track(folder / "capture" / "ground_truth" / "joints.json"))
    per_frame = 100 * errors.per_frame
    worst_joint = int(np.argmax(errors.errors.max(axis=0)))
    fitted = tracker.results[1:]
    return {
        "mean_cm": float(per_frame.mean()),
        "worst_frame_cm": float(per_frame.max()),
        "worst_frame": frames[int(np.argmax(per_frame))],
        "worst_joint": errors.joints[worst_joint],
        "worst_joint_cm": float(100 * errors.errors[:, worst_joint].max()),
        "per_joint_mean_cm": dict(zip(errors.joints, (100 * errors.per_joint).round(2).tolist())),
        "per_frame_cm": per_frame.round(3).tolist(),
        "suspect": sum(r.status == "suspect" for r in fitted),
        "iterations": float(np.median([r.iterations for r in fitted])),
        "seconds": float(np.median([r.seconds for r in fitted])),
        "total_seconds": seconds,
    }


def uncovered_hands(folder: Path, reach: float = 0.07, near: float = 0.015) -> list[str]:
    """``frame:hand`` where the reconstruction covers under half of a hand's true surface.

    A hand's true surface: the ground-truth mesh's vertices within ``reach`` (metres) of its
    joint; covered: a reconstructed vertex within ``near``. A hand the mesh lacks is one that
    no tracker can follow, whatever it does.
    """
    truth = read_track(folder / "capture" / "ground_truth" / "joints.json")
    hands = [truth.joints.index(name) for name in HANDS]
    gaps = []
    for frame in truth.frames:
        true = read_mesh(folder / "capture" / "ground_truth" / "meshes" / f"{frame}.ply").vertices
        observed = read_mesh(folder / "out" / "meshes" / f"{frame}.ply").vertices
        index = KnnIndex(observed)
        for name, joint in zip(HANDS, hands):
            surface = true[np.linalg.norm(true - truth.positions_of(frame)[joint], axis=1) < reach]
            _, distance = index.nearest(surface)
            if np.mean(distance < near) < 0.5:
                gaps.append(f"{frame}:{name}")
    return gaps


def table(rows: list[dict]) -> str:
    """Markdown rows: clip, start, body, skeleton, method and the figures of :func:`tracked`."""
    head = (
        "| clip | start | body | skeleton | method | mean (cm) | worst frame (cm) "
        "| worst joint (cm) | suspect | iterations | s/frame |\n" + "|---" * 11 + "|"
    )
    lines = [
        f"| {r['clip']} | {r['start']} | {r.get('body', 'clip')} | {r.get('skeleton', '-')} "
        f"| {r['method']} | {r['mean_cm']:.2f} | "
        f"{r['worst_frame_cm']:.2f} | {r['worst_joint']} {r['worst_joint_cm']:.1f} | "
        f"{r['suspect']} | {r['iterations']:.0f} | {r['seconds']:.2f} |"
        for r in rows
    ]
    return "\n".join([head, *lines])


def kept_rows(path: Path, rows: list[dict]) -> list[dict]:
    """The rows of an earlier run in ``path`` that this run did not measure again (another clip,
    body, skeleton or method), so that runs over some clips add to the results instead of
    replacing them."""
    if not path.is_file():
        return []
    fresh = {_key(r) for r in rows}
    return [r for r in read_json(path).get("rows", []) if _key(r) not in fresh]


def _key(row: dict) -> tuple:
    body, skeleton = row.get("body", "clip"), row.get("skeleton", "true")
    return row["clip"], row["start"], body, skeleton, row["method"]


def _window(clip: str, start: int, body: str, args: argparse.Namespace) -> list[dict]:
    folder = prepared(clip, start, args.frames, args.mode, body)
    gaps = uncovered_hands(folder)
    print(f"{clip} ({start}, {body}): the mesh lacks a hand at {', '.join(gaps) or 'no frame'}")
    rows = []
    for skeleton in args.skeletons.split(","):
        mean, worst = skeleton_error(folder, fitted_skeleton(folder, skeleton))
        print(f"  skeleton {skeleton}: {mean:.2f} cm mean, worst {worst:.1f} cm at the first frame")
        for method in args.methods.split(","):
            row = {"clip": clip, "start": start, "body": body, "skeleton": skeleton}
            row |= {"method": method, "uncovered_hands": gaps}
            row |= {"skeleton_t0_cm": mean, "skeleton_t0_worst_cm": worst}
            rows.append(row | tracked(folder, TrackOptions(method=method), skeleton))
            print(table(rows[-1:]).splitlines()[-1], flush=True)
    return rows


def main(argv: list[str]) -> None:
    p = argparse.ArgumentParser(prog="python -m bench motion_suite", description=__doc__)
    p.add_argument("--mode", choices=list(MODES), default="quick")
    p.add_argument("--clips", default=",".join(WINDOWS), help="comma-separated clip names")
    p.add_argument("--start", choices=["window", "touch"], default="window")
    p.add_argument("--methods", default=",".join(METHODS), help="comma-separated")
    p.add_argument("--frames", type=int, default=60, help="frames per clip (60)")
    p.add_argument("--bodies", default=",".join(BODIES), help="comma-separated")
    p.add_argument("--skeletons", default="hull,keypoints", help="true, hull, keypoints")
    args = p.parse_args(argv)
    rows = []
    for body in args.bodies.split(","):
        for clip in args.clips.split(","):
            rows += _window(clip, WINDOWS[clip][0 if args.start == "window" else 1], body, args)
    print(table(rows))
    name = f"motion_suite_{args.mode}_{args.start}"
    rows = kept_rows(RESULTS / f"{name}.json", rows) + rows
    path = save(name, {"mode": args.mode, "settings": MODES[args.mode], "rows": rows})
    print(f"saved {path}")
