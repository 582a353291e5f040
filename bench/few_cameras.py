"""Real human motion seen by few cameras, with ground truth: the CMU windows of the motion suite
rendered by 4 (or 6) portrait cameras around the subject (a Pose2Sim-like layout), their 2D
detections simulated with the noise, losses, gross errors and left/right mix-ups MediaPipe
shows on the real recordings (:class:`data_tools.synth.keypoints.DetectorModel`), the skeleton
fitted by `mvcap skeleton` (keypoints method, not the true one), then tracked::

    python -m bench few_cameras [--cameras 4] [--resolution 1080x1920] [--frames 30]
                                [--clips 002_05,...] [--methods icp,full,keypoints,hybrid]

Methods: ``icp`` and ``full`` the surface alone (the paper's), ``hybrid`` full with the
keypoints (mvcap's default), ``keypoints`` the keypoints alone (their weight 10^4 times the
balance: the articulated model on the detections), and ``triangulation`` the peer (each frame's
keypoints triangulated, no model). Per window and method: mean and worst-frame mean joint error
against the truth, the worst joint, suspect frames, seconds per frame. Captures, skeletons and
meshes are kept in out/bench/few_cameras/ and reused (delete to redo).
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np

from bench.common import RESULTS, save
from bench.keypoints_baseline import triangulated_track
from bench.motion_suite import CLIPS, STEP, WINDOWS, kept_rows, table
from data_tools.capture.load import load_capture
from data_tools.cli import main as mvcap
from data_tools.evaluation.keypoints import LIMBS
from data_tools.evaluation.measures import joint_errors
from data_tools.files.track import Track, read_track
from data_tools.pipeline.config import Execution
from data_tools.pipeline.plan import keypoint_joints
from data_tools.pipeline.run import reconstruct_capture
from data_tools.reconstruction.options import ReconOptions
from data_tools.skeleton.write import SkeletonOptions, make_skeleton
from data_tools.synth.keypoints import simulate_keypoints
from data_tools.track.keypoints import KeypointSource
from data_tools.track.observations import tracked_frames
from data_tools.track.outputs import joint_track
from data_tools.track.sequence import track_sequence
from data_tools.track.settings import TrackSettings
from tracking.gaps import fill_gaps
from tracking.human import NAMES
from tracking.terms.keypoints import KeypointOptions
from tracking.tracker import TrackOptions

METHODS = {
    "icp": TrackOptions(method="icp", keypoints=KeypointOptions(weight=0.0)),
    "full": TrackOptions(method="full", keypoints=KeypointOptions(weight=0.0)),
    "keypoints": TrackOptions(method="full", keypoints=KeypointOptions(weight=1e4)),
    "hybrid": TrackOptions(method="full"),
}


def prepared(clip: str, start: int, frames: int, cameras: int, resolution: str) -> Path:
    """The folder of a window: ``capture/`` (simulated detections, the fitted skeleton) and
    ``out/meshes`` at the default voxel (each made where missing)."""
    folder = RESULTS / "few_cameras" / f"{cameras}x{resolution}" / f"{clip}-{start}-{frames}"
    capture = folder / "capture"
    if not (capture / "ground_truth" / "joints.json").is_file():
        argv = ["synth", "bvh", str(CLIPS / f"{clip}.bvh"), str(capture), "--force", "--quiet"]
        argv += ["--start", str(start), "--stop", str(start + STEP * frames), "--step", str(STEP)]
        argv += ["--cameras", str(cameras), "--resolution", resolution, "--workers", "2"]
        assert mvcap(argv) == 0, f"synth {clip} failed"
        (capture / "skeleton.json").unlink()
    if not (capture / "keypoints").is_dir():
        simulate_keypoints(capture)
    if not (capture / "skeleton.json").is_file():
        make_skeleton(capture, SkeletonOptions(method="keypoints"))
    reconstruct_capture(capture, folder / "out", None, ReconOptions(), Execution(workers=2))
    return folder


def _scored(estimate: Track, truth: Track) -> dict:
    errors = joint_errors(estimate, truth)
    per_frame = 100 * errors.per_frame
    worst = int(np.argmax(errors.errors.max(axis=0)))
    limbs = [errors.joints.index(n) for n in LIMBS]
    limb = limbs[int(np.argmax(errors.errors[:, limbs].max(axis=0)))]
    return {
        "mean_cm": float(per_frame.mean()),
        "worst_frame_cm": float(per_frame.max()),
        "worst_frame": estimate.frames[int(np.argmax(per_frame))],
        "worst_joint": errors.joints[worst],
        "worst_joint_cm": float(100 * errors.errors[:, worst].max()),
        "worst_limb": errors.joints[limb],
        "worst_limb_cm": float(100 * errors.errors[:, limb].max()),
        "per_joint_mean_cm": dict(zip(errors.joints, (100 * errors.per_joint).round(2).tolist())),
    }


def tracked(folder: Path, options: TrackOptions) -> dict:
    """The window tracked from its fitted skeleton with ``options``, against the truth."""
    capture = load_capture(folder / "capture")
    meshes = folder / "out" / "meshes"
    frames = tracked_frames(meshes, capture.frames)
    settings = TrackSettings(tracker=options)
    on_joints = keypoint_joints(capture, capture.skeleton)
    seen, _ = KeypointSource(capture, capture.skeleton, frames, settings, on_joints).load()
    began = time.perf_counter()
    tracker = track_sequence(capture.skeleton, meshes, frames, settings, keypoints=seen)
    seconds = time.perf_counter() - began
    estimate = joint_track(tracker, frames, fill_gaps(tracker.space, tracker.results))
    fitted = tracker.results[1:]
    return _scored(estimate, read_track(folder / "capture" / "ground_truth" / "joints.json")) | {
        "suspect": sum(r.status == "suspect" for r in fitted),
        "iterations": float(np.median([r.iterations for r in fitted])),
        "seconds": float(np.median([r.seconds for r in fitted])),
        "total_seconds": seconds,
    }


def triangulated(folder: Path) -> dict:
    """The peer: each frame's keypoints triangulated, against the truth."""
    capture = load_capture(folder / "capture")
    frames = list(capture.frames)
    joints = triangulated_track(capture, frames)
    estimate = Track(
        list(NAMES), capture.skeleton.parents.tolist(), frames, [joints[f] for f in frames]
    )
    truth = read_track(folder / "capture" / "ground_truth" / "joints.json")
    scored = _scored(estimate, truth)
    return scored | {"suspect": 0, "iterations": 0.0, "seconds": 0.0, "total_seconds": 0.0}


def _table(rows: list[dict]) -> str:
    """The motion suite's table and the worst of the 12 limb joints (those a detector marks:
    the chest, with no keypoint and inside the torso, is often the worst joint)."""
    lines = table(rows).splitlines()
    lines[0] += " worst limb joint (cm) |"
    lines[1] += "---|"
    for i, r in enumerate(rows):
        lines[i + 2] += f" {r['worst_limb']} {r['worst_limb_cm']:.1f} |"
    return "\n".join(lines)


def main(argv: list[str]) -> None:
    p = argparse.ArgumentParser(prog="python -m bench few_cameras", description=__doc__)
    p.add_argument("--cameras", type=int, default=4)
    p.add_argument("--resolution", default="1080x1920")
    p.add_argument("--frames", type=int, default=30, help="frames per window (30)")
    p.add_argument("--clips", default=",".join(WINDOWS), help="comma-separated clip names")
    p.add_argument("--methods", default=",".join([*METHODS, "triangulation"]))
    args = p.parse_args(argv)
    rows = []
    for clip in args.clips.split(","):
        start = WINDOWS[clip][0]
        folder = prepared(clip, start, args.frames, args.cameras, args.resolution)
        fit = read_track(folder / "capture" / "ground_truth" / "joints.json")
        skeleton = load_capture(folder / "capture").skeleton
        t0 = np.linalg.norm(skeleton.positions - fit.positions[0], axis=1)
        print(f"{clip} ({start}): skeleton {100 * t0.mean():.2f} cm, worst {100 * t0.max():.1f}")
        for method in args.methods.split(","):
            row = {
                "clip": clip,
                "start": start,
                "method": method,
                "skeleton_t0_cm": 100 * t0.mean(),
            }
            measured = (
                triangulated(folder)
                if method == "triangulation"
                else tracked(folder, METHODS[method])
            )
            rows.append(row | measured)
            print(_table(rows[-1:]).splitlines()[-1], flush=True)
    print(_table(rows))
    name = f"few_cameras_{args.cameras}x{args.resolution}"
    setting = {"cameras": args.cameras, "resolution": args.resolution, "frames": args.frames}
    rows = kept_rows(RESULTS / f"{name}.json", rows) + rows
    print(f"saved {save(name, setting | {'rows': rows})}")
