"""The peer a user would reach for instead of mvcap: a 2D pose detector's keypoints
triangulated per frame (what Pose2Sim and EasyMocap do), against mvcap's tracks, all scored the
same way in a camera held out of everything.

    python -m bench keypoints_baseline --capture CAP --held-out cam03 [--frames ::2]
                                       [--run NAME=OUT ...]

Detections: CAPTURE/keypoints/ (`mvcap keypoints`; made here where missing). Per frame, the
cameras but the held-out ones: each view's left and right resolved against the others, then
each landmark triangulated robustly and weighted by the detector's confidence
(:func:`data_tools.keypoints.views.resolved_landmarks`, :mod:`recon.triangulation`), mapped onto
mvcap's joints; a joint no two views agree on keeps the previous frame's position (as a
peer would interpolate). Each ``--run`` is a mvcap OUT made with ``--exclude`` the same cameras:
its track.json is scored in the same run by the same function
(:func:`data_tools.evaluation.keypoints.held_out_table`): the median over the 12 limb joints of
each joint's median pixel distance, the 90th percentile, the hands, and the frames ``ok``.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from bench.common import save
from data_tools.capture.load import load_capture
from data_tools.capture.selection import select
from data_tools.detect.landmarks import joints_from_landmarks
from data_tools.evaluation.keypoints import LIMBS, held_out_table, summary_line
from data_tools.files.track import read_track
from data_tools.keypoints.step import detect_keypoints
from data_tools.keypoints.views import resolved_landmarks
from tracking.human import NAMES


def triangulated_track(capture, frames: list[str]) -> dict[str, np.ndarray]:
    """``{frame: (16, 3)}`` the peer's joints, metres; a lost joint carried from before."""
    track, previous = {}, np.full((len(NAMES), 3), np.nan)
    for frame in frames:
        found = resolved_landmarks(capture, frame)
        joints = np.full((len(NAMES), 3), np.nan)
        if found is not None:
            joints = joints_from_landmarks(found[2].points)
        lost = ~np.isfinite(joints).all(axis=1)
        joints[lost] = previous[lost]
        track[frame] = previous = joints
    return track


def _limb_values(table: dict) -> dict:
    medians = [table[n]["median_px"] for n in LIMBS if table[n]["median_px"] is not None]
    p90 = [table[n]["p90_px"] for n in LIMBS if table[n]["p90_px"] is not None]
    return {
        "median_px": round(float(np.median(medians)), 1) if medians else None,
        "p90_median_px": round(float(np.median(p90)), 1) if p90 else None,
        "joints": {n: table[n] for n in LIMBS},
    }


def main(argv: list[str]) -> None:
    parser = argparse.ArgumentParser(prog="python -m bench keypoints_baseline")
    parser.add_argument("--capture", type=Path, required=True)
    parser.add_argument("--held-out", required=True, help="camera(s) held out: cam03[,cam04]")
    parser.add_argument("--frames", help="the capture's frames by number, A:B[:S]")
    parser.add_argument("--run", action="append", default=[], metavar="NAME=OUT")
    args = parser.parse_args(argv)
    held_out = tuple(args.held_out.split(","))
    capture = load_capture(args.capture, with_skeleton=False)
    frames = select(capture.frames, args.frames)
    detect_keypoints(capture, frames)
    used = capture.without(held_out)
    peer = triangulated_track(used, frames)
    results = {"capture": str(args.capture), "held_out": list(held_out), "frames": len(frames)}
    for camera in held_out:
        rows = {}
        table = held_out_table(capture, camera, frames, peer.__getitem__, list(NAMES))
        rows["triangulation"] = _limb_values(table) | {"line": summary_line(table)}
        for spec in args.run:
            name, out = spec.split("=", 1)
            track = read_track(Path(out) / "track.json")
            kept = [f for f in frames if f in track.frames]
            table = held_out_table(capture, camera, kept, track.positions_of, track.joints)
            ok = sum(extra.get("status") == "ok" for extra in track.extras)
            rows[name] = _limb_values(table) | {"line": summary_line(table), "frames": len(kept)}
            rows[name]["frames_ok"] = ok
        results[camera] = rows
        for name, row in rows.items():
            ok = f", {row['frames_ok']} of {row['frames']} frames ok" if "frames_ok" in row else ""
            print(f"{camera} {name:>14}: {row['line']} (p90 median {row['p90_median_px']} px){ok}")
    print(f"saved {save('keypoints_baseline', results)}")
