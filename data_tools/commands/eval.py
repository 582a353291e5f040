"""`mvcap eval OUT --gt CAPTURE/ground_truth`: a run's errors against ground truth, its timings,
and (``--methods``) the paper's comparison of the four trackers on the same meshes.

Writes, each atomically and regenerated on every run (they are a function of OUT and the truth):

    OUT/eval.json          everything below, with what was skipped and why
    OUT/eval_frames.csv    one row per frame: reconstruction scores, seconds, joint errors
    OUT/eval_joints.csv    one row per track, frame and joint: the joint error
    OUT/eval_methods.csv   one row per track: mean, median and worst frame, phantom and contact
"""

from __future__ import annotations

import argparse
import contextlib
import csv
import io
import os
from pathlib import Path

import numpy as np

from data_tools.commands import track as track_command
from data_tools.errors import CaptureError
from data_tools.evaluate import (
    SurfaceOptions,
    comparison_rows,
    joint_errors,
    mesh_frames,
    read_recon_records,
    summary,
    surface_scores,
    track_seconds,
    views_of,
    zncc_scores,
)
from data_tools.jsonio import read_json, write_json
from data_tools.track_io import read_track
from recon.mesh_io import read_ply
from tracking.tracker import METHODS

MAIN_TRACK = "track"


def add_parser(subparsers) -> None:
    defaults = SurfaceOptions()
    p = subparsers.add_parser(
        "eval",
        help="score a run against ground truth; compare the four trackers",
        description="Score OUT (meshes/ from `mvcap recon`, track.json from `mvcap track`) "
        "against CAPTURE/ground_truth: joint errors (cm), reconstruction accuracy and "
        "completeness, ZNCC as a detector of wrong surface, timings. Writes OUT/eval.json and "
        "OUT/eval_*.csv. Parts without ground truth are skipped, and eval.json says why.",
    )
    p.add_argument("out", type=Path, help="output directory of recon/track")
    p.add_argument("--gt", type=Path, help="ground-truth folder (CAPTURE/ground_truth)")
    p.add_argument(
        "--capture",
        type=Path,
        help="the capture (default: the folder holding --gt); --methods tracks with its skeleton",
    )
    p.add_argument(
        "--methods",
        help="comma-separated trackers to run on OUT/meshes into OUT/methods/<name>/ "
        f"({','.join(METHODS)}; existing results are reused unless --force)",
    )
    p.add_argument(
        "--complete-within",
        type=float,
        default=defaults.complete_within,
        metavar="M",
        help="completeness: true surface within M metres of the reconstruction "
        f"(default {defaults.complete_within:g})",
    )
    p.add_argument(
        "--wrong-beyond",
        type=float,
        default=defaults.wrong_beyond,
        metavar="M",
        help="a vertex farther than M metres from the true surface is wrong, for the ZNCC AUC "
        f"(default {defaults.wrong_beyond:g})",
    )
    p.add_argument("--force", action="store_true", help="rerun the --methods trackers")
    p.add_argument("--quiet", action="store_true", help="print only the summary")
    p.set_defaults(run=run)


def run(args) -> int:
    out = args.out
    if not out.is_dir():
        raise CaptureError(f"{out}: output directory not found (run `mvcap recon` first)")
    if args.gt is not None and not args.gt.is_dir():
        raise CaptureError(f"--gt {args.gt}: not a folder (expected CAPTURE/ground_truth)")
    options = _surface_options(args)
    methods = parse_methods(args.methods)
    capture = args.capture or (args.gt.parent if args.gt else None)
    if methods:
        if capture is None:
            raise CaptureError("--methods needs the capture: give --capture or --gt")
        run_methods(capture, out, methods, args.force, args.quiet)
    result = evaluate(out, args.gt, methods, options)
    result["capture"] = str(capture.resolve()) if capture else None
    write_json(out / "eval.json", result)
    write_tables(out, result)
    print(describe(result, out))
    return 0


def parse_methods(text: str | None) -> list[str]:
    """``"icp,full"`` to ``["icp", "full"]``, checked against the tracker's methods."""
    if not text:
        return []
    names = [name.strip() for name in text.split(",") if name.strip()]
    unknown = [name for name in names if name not in METHODS]
    if unknown or not names:
        raise CaptureError(f"--methods {text!r}: expected some of {','.join(METHODS)}")
    return list(dict.fromkeys(names))


def run_methods(capture: Path, out: Path, methods: list[str], force: bool, quiet: bool) -> None:
    """Track OUT/meshes with each method into OUT/methods/<name>/, through `mvcap track`."""
    parser = argparse.ArgumentParser(prog="mvcap")
    track_command.add_parser(parser.add_subparsers())
    for name in methods:
        target = out / "methods" / name
        if (target / "track.json").is_file() and not force:
            if not quiet:
                print(f"eval: method {name}: reusing {target / 'track.json'}")
            continue
        argv = ["track", str(capture), str(target), "--meshes", str(out / "meshes")]
        args = parser.parse_args([*argv, "--method", name, "--quiet", "--force"])
        with contextlib.redirect_stdout(io.StringIO()) as said:
            args.run(args)
        if not quiet:
            print(f"eval: method {name}: {said.getvalue().splitlines()[0].strip()}")


def evaluate(out: Path, gt: Path | None, methods: list[str], options: SurfaceOptions) -> dict:
    """The content of eval.json (see docs/reports.md)."""
    frames = mesh_frames(out / "meshes") if (out / "meshes").is_dir() else []
    skipped = {}
    result = {
        "out": str(out),
        "ground_truth": str(gt.resolve()) if gt else None,
        "options": {
            "complete_within_m": options.complete_within,
            "wrong_beyond_m": options.wrong_beyond,
        },
        "frames": frames,
        "scene": scene_notes(gt, frames, skipped),
        "tracks": evaluate_tracks(out, gt, methods, skipped),
        "reconstruction": evaluate_meshes(out, gt, frames, options, skipped),
    }
    records = read_recon_records(out / "meshes", frames)
    result["recon_seconds"] = {f: r["seconds"] for f, r in records.items()}
    voxels = [r["voxel"] for r in records.values() if isinstance(r.get("voxel"), (int, float))]
    result["voxel_m"] = float(np.median(voxels)) if voxels else None
    if not frames:
        skipped["recon_seconds"] = f"no meshes in {out / 'meshes'}"
    result["skipped"] = skipped
    return result


def scene_notes(gt: Path | None, frames: list[str], skipped: dict) -> dict:
    """The frame lists of ground_truth/scene.json's notes (e.g. phantom_frames), as frame ids."""
    path = gt / "scene.json" if gt else None
    if path is None or not path.is_file():
        skipped["scene"] = "no ground_truth/scene.json" if gt else "no --gt"
        return {}
    notes = read_json(path).get("notes", {})
    return {
        key: [f for f in frames if int(f) in set(value)]
        for key, value in notes.items()
        if key.endswith("_frames") and isinstance(value, list)
    }


def evaluate_tracks(out: Path, gt: Path | None, methods: list[str], skipped: dict) -> dict:
    """Per track (OUT/track.json as ``track``, then each method): errors and seconds."""
    paths = {MAIN_TRACK: out / "track.json"}
    paths.update({name: out / "methods" / name / "track.json" for name in methods})
    truth_path = gt / "joints.json" if gt else None
    truth = read_track(truth_path) if truth_path and truth_path.is_file() else None
    if truth is None:
        skipped["joint_errors"] = f"no {truth_path}" if gt else "no --gt"
    tracks = {}
    for label, path in paths.items():
        if not path.is_file():
            skipped[f"track {label}"] = f"no {path}"
            continue
        tracks[label] = track_record(out, path, truth)
    return tracks


def track_record(out: Path, path: Path, truth) -> dict:
    """One track's entry in eval.json: its path under ``out``, method, seconds and (with
    ``truth``) errors in cm."""
    track = read_track(path)
    tracker = read_json(path).get("tracker", {})
    record = {
        "path": str(path.relative_to(out)),
        "method": tracker.get("method"),
        "frames": track.frames,
        "seconds": track_seconds(track),
        "status": {f: e["status"] for f, e in zip(track.frames, track.extras) if "status" in e},
    }
    if truth is not None:
        try:
            errors = joint_errors(track, truth)
        except CaptureError as exc:
            raise CaptureError(f"{path}: {exc}") from None
        per_frame = 100 * errors.per_frame
        record["errors"] = {
            "frames": errors.frames,
            "joints": errors.joints,
            "mean_cm": per_frame.tolist(),
            "per_joint_cm": (100 * errors.errors).tolist(),
            "summary_cm": summary(errors.frames, per_frame),
        }
    return record


def evaluate_meshes(
    out: Path, gt: Path | None, frames: list[str], options: SurfaceOptions, skipped: dict
) -> list[dict]:
    """Per frame: accuracy, completeness and ZNCC scores against ground_truth/meshes."""
    truth_dir = gt / "meshes" if gt else None
    if truth_dir is None or not truth_dir.is_dir():
        skipped["reconstruction"] = f"no {truth_dir}" if gt else "no --gt"
        return []
    records, missing = [], []
    for frame in frames:
        truth_path = truth_dir / f"{frame}.ply"
        if not truth_path.is_file():
            missing.append(frame)
            continue
        records.append(frame_scores(out / "meshes" / f"{frame}.ply", truth_path, options))
    if missing:
        skipped["reconstruction frames"] = f"no true mesh for {', '.join(missing)}"
    return records


def frame_scores(recon_path: Path, truth_path: Path, options: SurfaceOptions) -> dict:
    """One frame's row of the reconstruction table."""
    recon = read_ply(recon_path)
    scores = surface_scores(recon, read_ply(truth_path), options)
    record = {
        "frame": recon_path.stem,
        "vertices": recon.n_vertices,
        "accuracy_mean_cm": 100 * scores.accuracy_mean,
        "accuracy_p90_cm": 100 * scores.accuracy_p90,
        "completeness_pct": 100 * scores.completeness,
    }
    if "zncc" in recon.attributes:
        zncc = zncc_scores(
            recon.attributes["zncc"], views_of(recon), scores.distances, options.wrong_beyond
        )
        record.update(
            zncc_auc=zncc.auc,
            zncc_median_right=zncc.median_right,
            wrong_vertices=zncc.wrong,
            unseen_vertices=zncc.unseen,
        )
    return record


def write_tables(out: Path, result: dict) -> None:
    """The CSV files beside eval.json."""
    _write_csv(out / "eval_frames.csv", frame_rows(result))
    _write_csv(out / "eval_joints.csv", joint_rows(result))
    _write_csv(out / "eval_methods.csv", comparison_rows(result))


def frame_rows(result: dict) -> list[dict]:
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
    return [
        {"track": label, "frame": frame, "joint": joint, "error_cm": error}
        for label, track in result["tracks"].items()
        if "errors" in track
        for frame, row in zip(track["errors"]["frames"], track["errors"]["per_joint_cm"])
        for joint, error in zip(track["errors"]["joints"], row)
    ]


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


def _surface_options(args) -> SurfaceOptions:
    for flag, value in (
        ("--complete-within", args.complete_within),
        ("--wrong-beyond", args.wrong_beyond),
    ):
        if not 0 < value < 10:
            raise CaptureError(f"{flag} {value}: expected a distance in metres, e.g. 0.01")
    return SurfaceOptions(complete_within=args.complete_within, wrong_beyond=args.wrong_beyond)


def _write_csv(path: Path, rows: list[dict]) -> None:
    """Rows (dicts; the header is the union of their keys, in first-seen order) as CSV."""
    header = list(dict.fromkeys(key for row in rows for key in row))
    buffer = io.StringIO()
    writer = csv.DictWriter(buffer, fieldnames=header, lineterminator="\n")
    writer.writeheader()
    writer.writerows(rows)
    tmp = path.with_name(f".{path.name}.tmp{os.getpid()}")
    tmp.write_text(buffer.getvalue(), encoding="utf-8")
    os.replace(tmp, path)
