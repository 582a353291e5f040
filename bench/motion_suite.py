"""Real human motion: the CMU clips of ``../shared/data/cmu-mocap`` driving the capsule human,
reconstructed, then tracked with the four methods (docs/tracking.md)::

    python -m bench motion_suite [--mode quick|full] [--clips 002_05,...] [--start window|touch]
                                 [--methods icp,rho_c,rho_p,full] [--frames 60]

Per clip: a window of arm motion near the body (``window``) or one that starts with the hands
already on the body (``touch``), 60 frames at 20 fps (every 3rd clip frame). ``quick``: 12
cameras at 640x480; ``full``: 15 cameras at XGA; both at 1 cm voxels (the paper's). The
captures and meshes are kept in out/bench/motion_suite/ and reused (delete to redo). Per clip
and method: mean / worst-frame mean joint error, the worst joint, suspect frames, iterations
and seconds per frame.
"""

from __future__ import annotations

import argparse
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
from data_tools.synth.bvh_scene import HEAD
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
MODES = {
    "quick": {"cameras": 12, "resolution": "640x480", "voxel": 0.01},
    "full": {"cameras": 15, "resolution": "1024x768", "voxel": 0.01},
}


def prepared(clip: str, start: int, frames: int, mode: str) -> Path:
    """The folder holding ``capture/`` and ``out/meshes`` of a clip's window (made if needed)."""
    setting = MODES[mode]
    folder = RESULTS / "motion_suite" / mode / f"{clip}-{start}"
    capture = folder / "capture"
    if not _holds(capture, frames):
        argv = ["synth", "bvh", str(CLIPS / f"{clip}.bvh"), str(capture), "--force", "--quiet"]
        argv += ["--start", str(start), "--stop", str(start + STEP * frames), "--step", str(STEP)]
        argv += ["--cameras", str(setting["cameras"]), "--resolution", setting["resolution"]]
        assert mvcap(argv) == 0, f"synth {clip} failed"
    options = ReconOptions(hull=HullOptions(voxel=setting["voxel"]))
    reconstruct_capture(capture, folder / "out", None, options, Execution(workers=1))
    return folder


def _holds(capture: Path, frames: int) -> bool:
    """Whether ``capture`` is a finished synth of ``frames`` frames with the head the synth
    gives now (a cached window made with another ``--frames``, or before the head had a face,
    is made again)."""
    truth, scene = capture / "ground_truth" / "joints.json", capture / "ground_truth" / "scene.json"
    if not (truth.is_file() and scene.is_file()):
        return False
    notes = read_json(scene).get("notes", {})
    return len(read_track(truth).frames) == frames and notes.get("head") == HEAD


def tracked(folder: Path, options: TrackOptions) -> dict:
    """Track the window's meshes; errors (cm) against the truth, status, effort."""
    capture = load_capture(folder / "capture")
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
    """Markdown rows: clip, start, method and the figures of :func:`tracked`."""
    head = (
        "| clip | start | method | mean (cm) | worst frame (cm) | worst joint (cm) | suspect "
        "| iterations | s/frame |\n|---|---|---|---|---|---|---|---|---|"
    )
    lines = [
        f"| {r['clip']} | {r['start']} | {r['method']} | {r['mean_cm']:.2f} | "
        f"{r['worst_frame_cm']:.2f} | {r['worst_joint']} {r['worst_joint_cm']:.1f} | "
        f"{r['suspect']} | {r['iterations']:.0f} | {r['seconds']:.2f} |"
        for r in rows
    ]
    return "\n".join([head, *lines])


def kept_rows(path: Path, rows: list[dict]) -> list[dict]:
    """The rows of an earlier run in ``path`` that this run did not measure again (another clip
    or method), so that runs over some clips add to the results instead of replacing them."""
    if not path.is_file():
        return []
    fresh = {(r["clip"], r["start"], r["method"]) for r in rows}
    earlier = read_json(path).get("rows", [])
    return [r for r in earlier if (r["clip"], r["start"], r["method"]) not in fresh]


def main(argv: list[str]) -> None:
    p = argparse.ArgumentParser(prog="python -m bench motion_suite", description=__doc__)
    p.add_argument("--mode", choices=list(MODES), default="quick")
    p.add_argument("--clips", default=",".join(WINDOWS), help="comma-separated clip names")
    p.add_argument("--start", choices=["window", "touch"], default="window")
    p.add_argument("--methods", default=",".join(METHODS), help="comma-separated")
    p.add_argument("--frames", type=int, default=60, help="frames per clip (60)")
    args = p.parse_args(argv)
    rows = []
    for clip in args.clips.split(","):
        start = WINDOWS[clip][0 if args.start == "window" else 1]
        folder = prepared(clip, start, args.frames, args.mode)
        gaps = uncovered_hands(folder)
        print(f"{clip} ({start}): the mesh lacks a hand at {', '.join(gaps) or 'no frame'}")
        for method in args.methods.split(","):
            row = {"clip": clip, "start": start, "method": method, "uncovered_hands": gaps}
            rows.append(row | tracked(folder, TrackOptions(method=method)))
            print(table(rows[-1:]).splitlines()[-1], flush=True)
    print(table(rows))
    name = f"motion_suite_{args.mode}_{args.start}"
    rows = kept_rows(RESULTS / f"{name}.json", rows) + rows
    path = save(name, {"mode": args.mode, "settings": MODES[args.mode], "rows": rows})
    print(f"saved {path}")
