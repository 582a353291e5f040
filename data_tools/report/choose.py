"""Which frames the report shows and what it draws on them: the worst first, each with why."""

from __future__ import annotations

from data_tools.report import skeleton_overlay
from data_tools.report.inputs import Run
from data_tools.report.style import METHOD_COLOURS, TRUTH_COLOUR, track_label

ESTIMATE_COLOUR = "#00d5ff"


def mesh_frames_to_show(run: Run, count: int) -> list[tuple[str, str]]:
    """Frames to render, worst first, each with why it was picked: the worst reconstruction
    (largest 90th-percentile error, or without ground truth the lowest mean ZNCC), the worst
    joint error, then the first frame."""
    picks = []
    rows = run.result["reconstruction"] if run.result else []
    if rows:
        worst = max(rows, key=lambda r: r["accuracy_p90_cm"])
        picks.append(
            (worst["frame"], f"worst reconstruction (90th pct {worst['accuracy_p90_cm']:.1f} cm)")
        )
    else:
        scored = [
            (f, r["mean_zncc"]) for f, r in run.recon.items() if r.get("mean_zncc") is not None
        ]
        if scored:
            frame, value = min(scored, key=lambda fv: fv[1])
            picks.append((frame, f"lowest mean ZNCC ({value:.2f})"))
    errors = run.errors(run.main_track)
    if errors:
        frame = max(errors, key=errors.get)
        picks.append((frame, f"worst joint error ({errors[frame]:.1f} cm)"))
    picks.append((run.frames[0], "first frame"))
    return _unique(picks, set(run.frames), count)


def skeleton_frames_to_show(run: Run, label: str, count: int) -> list[tuple[str, str]]:
    """The worst frames of the track (by joint error; by fit residual without ground truth),
    the worst of each noted set (phantom, contact), then a typical (median) frame."""
    errors = run.errors(label)
    track = run.tracks[label]
    if errors:
        ranked = sorted(errors, key=errors.get, reverse=True)
        picks = [(ranked[0], "worst joint error")]
        for key, frames in run.result["scene"].items():
            inside = [f for f in ranked if f in frames]
            if inside:
                name = key.replace("_frames", "").replace("_", " ")
                picks.append((inside[0], f"worst {name} frame"))
        typical = ranked[len(ranked) // 2]
        picks.append((typical, "typical frame"))
    else:
        rms = {f: e["rms_m"] for f, e in zip(track.frames, track.extras) if "rms_m" in e}
        picks = [
            (f, f"largest fit residual ({100 * rms[f]:.1f} cm)")
            for f in sorted(rms, key=rms.get, reverse=True)
        ]
        picks.append((track.frames[-1], "last frame"))
    return _unique(picks, set(track.frames) & set(run.capture.frames), count)


def skeletons_at(run: Run, label: str, frame: str) -> list[skeleton_overlay.Skeleton2D]:
    """What to draw at ``frame``: the truth (widest, underneath), the track, and ICP dashed on
    top when eval ran it, so that every one stays visible where they agree."""
    skeletons = []
    if run.truth is not None and frame in run.truth.frames:
        skeletons.append(
            skeleton_overlay.Skeleton2D(
                "ground truth",
                "truth",
                run.truth.positions_of(frame),
                run.truth.parents,
                TRUTH_COLOUR,
                width=7,
                truth=True,
            )
        )
    track = run.tracks[label]
    skeletons.append(
        skeleton_overlay.Skeleton2D(
            track_label(label, run.method(label)),
            "track" if label == "track" else label,
            track.positions_of(frame),
            track.parents,
            ESTIMATE_COLOUR,
            width=2.5,
        )
    )
    icp = run.tracks.get("icp")
    if icp is not None and label != "icp" and frame in icp.frames:
        skeletons.append(
            skeleton_overlay.Skeleton2D(
                track_label("icp", "icp"),
                "ICP",
                icp.positions_of(frame),
                icp.parents,
                METHOD_COLOURS["icp"],
                width=2.5,
                dashed=True,
            )
        )
    return skeletons


def error_note(run: Run, label: str, frame: str) -> str:
    """ ", mean joint error: track 0.3 cm, ICP 0.8 cm" for the tracks drawn at ``frame``."""
    drawn = [(label, "track" if label == "track" else label)]
    if label != "icp":
        drawn.append(("icp", "ICP"))
    parts = []
    for name, short in drawn:
        error = run.errors(name).get(frame)
        if error is not None:
            parts.append(f"{short} {error:.1f} cm")
    return f"\nmean joint error: {', '.join(parts)}" if parts else ""


def _unique(picks: list[tuple[str, str]], allowed: set[str], count: int) -> list[tuple[str, str]]:
    """The first ``count`` distinct allowed frames; reasons of a repeated frame are joined."""
    reasons: dict[str, list[str]] = {}
    for frame, reason in picks:
        if frame in allowed:
            reasons.setdefault(frame, []).append(reason)
    return [(frame, "; ".join(why)) for frame, why in list(reasons.items())[:count]]
