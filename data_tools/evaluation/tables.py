"""eval.json's content as tables: the CSV files beside it, the paper's comparison of the
trackers, and the lines `mvcap eval` prints."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from data_tools.files.csvio import write_csv


def write_tables(out: Path, result: dict) -> None:
    """OUT/eval_frames.csv, eval_joints.csv and eval_methods.csv."""
    write_csv(out / "eval_frames.csv", frame_rows(result))
    write_csv(out / "eval_joints.csv", joint_rows(result))
    write_csv(out / "eval_methods.csv", comparison_rows(result))


def frame_rows(result: dict) -> list[dict]:
    """One row per frame: reconstruction scores, seconds per stage, joint errors per track."""
    recon = {r["frame"]: r for r in result["reconstruction"]}
    rows = []
    for frame in result["frames"]:
        row = {"frame": frame, **{k: v for k, v in recon.get(frame, {}).items() if k != "frame"}}
        for stage, seconds in result["recon_seconds"].get(frame, {}).items():
            row[f"recon_{stage}_s"] = seconds
        for label, track in result["tracks"].items():
            row[f"track_{label}_s"] = track["seconds"].get(frame)
            errors = track.get("errors")
            if errors and frame in errors["frames"]:
                row[f"joint_error_{label}_cm"] = errors["mean_cm"][errors["frames"].index(frame)]
        rows.append(row)
    return rows


def joint_rows(result: dict) -> list[dict]:
    """One row per track, frame and joint: the joint error (cm)."""
    return [
        {"track": label, "frame": frame, "joint": joint, "error_cm": error}
        for label, track in result["tracks"].items()
        if "errors" in track
        for frame, row in zip(track["errors"]["frames"], track["errors"]["per_joint_cm"])
        for joint, error in zip(track["errors"]["joints"], row)
    ]


def comparison_rows(result: dict) -> list[dict]:
    """The paper's comparison from eval.json's content: per track with errors, the summary of
    its per-frame mean joint error (cm), its mean over each noted set of frames (phantom,
    contact) and its median seconds per tracked frame (the model's own frame left out)."""
    rows = []
    for label, track in result["tracks"].items():
        if "errors" not in track:
            continue
        errors = track["errors"]
        row = {"track": label, "method": track["method"]}
        row.update({f"{k}_cm": v for k, v in errors["summary_cm"].items() if k != "worst_frame"})
        row["worst_frame"] = errors["summary_cm"]["worst_frame"]
        for note, note_frames in result["scene"].items():
            values = [e for f, e in zip(errors["frames"], errors["mean_cm"]) if f in note_frames]
            row[f"{note}_mean_cm"] = float(np.mean(values)) if values else None
        seconds = list(track["seconds"].values())[1:]
        row["median_seconds"] = float(np.median(seconds)) if seconds else None
        rows.append(row)
    return rows


def describe(result: dict, out: Path) -> str:
    """A few lines for the terminal."""
    lines = []
    for row in comparison_rows(result):
        lines.append(
            f"joint error  {row['track']:<6} mean {row['mean_cm']:.2f} cm, worst "
            f"{row['worst_cm']:.2f} cm at {row['worst_frame']}"
        )
    recon = result["reconstruction"]
    if recon:
        accuracy = np.mean([r["accuracy_mean_cm"] for r in recon])
        complete = np.mean([r["completeness_pct"] for r in recon])
        lines.append(
            f"surface      mean accuracy {accuracy:.2f} cm, completeness {complete:.1f} % "
            f"over {len(recon)} frames"
        )
    for part, reason in result["skipped"].items():
        lines.append(f"skipped      {part}: {reason}")
    lines.append(f"written      {out / 'eval.json'}, {out}/eval_*.csv")
    return "\n".join(lines)
