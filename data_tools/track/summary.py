"""What the tracking step prints: one line per frame and a summary."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from data_tools.track.keypoints import TrackedKeypoints
from tracking.tracker import METHODS, TrackedFrame, Tracker


def progress_line(frame: str, result: TrackedFrame) -> str:
    if result.status == "missing":
        return f"tracked frame {frame}: missing ({result.reason}), previous pose carried forward"
    return (
        f"tracked frame {frame}: rms {1000 * result.rms:.1f} mm, {result.iterations} iterations, "
        f"{result.seconds:.2f} s, {result.status}"
    )


def track_summary(
    tracker: Tracker,
    frames: list[str],
    out: Path,
    keypoints: TrackedKeypoints | None = None,
    why: str = "",
) -> str:
    """The summary: frames, model, the keypoints used (or why none), time, suspect, missing,
    files; ``why``: why there are no ``keypoints``."""
    results = tracker.results
    suspect = [f for f, r in zip(frames, results) if r.status == "suspect"]
    missing = [f"{f} ({r.reason})" for f, r in zip(frames, results) if r.status == "missing"]
    reseated = [f"{f}:{r.reseated}" for f, r in zip(frames, results) if r.reseated]
    note = " (not fitted: pose interpolated or carried)"
    carried = _listed(missing, "; ") + note if missing else "none"
    seconds = [r.seconds for r in results[1:] if r.status != "missing"] or [0.0]
    lines = [
        f"tracked      {len(frames)} frames ({frames[0]} .. {frames[-1]}), method "
        f"{tracker.options.method}, model {len(tracker.model.vertices)} vertices "
        f"(edge {100 * tracker.model.edge:.1f} cm)",
        *_reliability_line(tracker),
        _keypoint_line(tracker, keypoints, why),
        f"time         median {np.median(seconds):.2f} s per frame",
        f"suspect      {_suspect(tracker, suspect, len(frames))}",
        f"re-seated    {_listed(reseated) or 'none'}",
        f"missing      {carried}",
        f"written      {out / 'track.json'}, {out / 'model'}/",
        f"motion       {out / 'motion.bvh'}, {out / 'motion.glb'}, {out / 'joints.c3d'}",
    ]
    return "\n".join(lines)


def _keypoint_line(tracker: Tracker, keypoints: TrackedKeypoints | None, why: str) -> str:
    if keypoints is None:
        return f"keypoints    not used: {why or 'none given'}; the meshes alone"
    pixels = [r.keypoint_px for r in tracker.results[1:] if r.keypoint_px is not None]
    pixels = [p for p in pixels if np.isfinite(p)]
    median = f", median residual {np.median(pixels):.1f} px" if pixels else ""
    frames = sum(f is not None for f in keypoints.frames.values())
    return (
        f"keypoints    {len(keypoints.markers.joints)} joints in {len(keypoints.cameras)} "
        f"cameras ({', '.join(keypoints.cameras)}), {frames} frames{median}"
    )


def _reliability_line(tracker: Tracker) -> list[str]:
    """Say so when the method's rho_p is left out because the first mesh's ZNCC is uninformative."""
    if not METHODS[tracker.options.method][1] or tracker.model.zncc_informative:
        return []
    model = tracker.options.model
    return [
        f"rho_p        not used: fewer than {100 * model.informative_share:.0f} % of the first "
        f"mesh's vertices reach ZNCC {model.min_zncc} (the cameras, few or far apart, do not "
        "agree on this capture's surface), so nothing tells phantom volume from the body and "
        "every vertex counts: the track is rho_c's; more cameras, closer together, let "
        "rho_p work"
    ]


def _suspect(tracker: Tracker, suspect: list[str], frames: int) -> str:
    """The suspect frames, what that means and what to check."""
    if not suspect:
        return "none"
    said = (
        f"{_listed(suspect)} (the fit did not converge, or lies more than "
        f"{tracker.options.suspect.jump:g} times farther from the mesh than the frames "
        "before: check them with `mvcap view OUT` or `mvcap report OUT`"
    )
    if len(suspect) > frames / 3:
        said += (
            "; this many mean the model fits the meshes poorly: check the skeleton "
            "(CAPTURE/skeleton.png) and the meshes (`mvcap report`)"
        )
    return said + ")"


def _listed(items: list[str], separator: str = ", ", most: int = 10) -> str:
    """The items, the first ``most`` and a count of the others for long runs; ``none``."""
    if not items:
        return "none"
    shown = separator.join(items[:most])
    return shown if len(items) <= most else f"{len(items)}: {shown} and {len(items) - most} more"
