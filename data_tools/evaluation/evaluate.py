"""The content of OUT/eval.json: a run's errors against ground truth (joints, surface, ZNCC)
and its timings, every part that cannot be scored listed with why (see docs/reports.md).

Also keeps, in OUT/eval_distances.npz, each scored frame's per-vertex distance to the true
surface (metres, float32, by frame id), which the report colours the meshes with.
"""

from __future__ import annotations

import zipfile
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path

import numpy as np

from data_tools.errors import CaptureError
from data_tools.evaluation.measures import (
    SurfaceOptions,
    joint_errors,
    summarise,
    surface_scores,
    track_seconds,
    views_of,
    zncc_scores,
)
from data_tools.evaluation.methods import METHODS_FOLDER, run_methods
from data_tools.evaluation.tables import describe, write_tables
from data_tools.files.atomic import streamed
from data_tools.files.jsonio import write_json
from data_tools.files.schema import SceneFile, read_validated
from data_tools.files.track import (
    read_track,
    read_track_record,
    track_from_record,
    tracker_method,
)
from data_tools.pipeline.derived import made_from_meshes
from data_tools.pipeline.outdir import locked
from data_tools.reconstruction.files import MESHES, mesh_frames, read_frame_records
from recon.mesh_io import read_ply

EVAL = "eval.json"
MAIN_TRACK = "track"
DISTANCES = "eval_distances.npz"


def score_run(
    out: Path,
    gt: Path | None,
    capture: Path | None,
    methods: list[str],
    options: SurfaceOptions,
    force: bool = False,
    say: Callable[[str], None] = print,
) -> str:
    """`mvcap eval`: run ``methods`` on OUT's meshes (:func:`.methods.run_methods`), score
    everything against ``gt`` and write OUT/eval.json, its CSV tables and the vertex
    distances; returns the lines to print. ``capture`` defaults to the folder holding ``gt``."""
    if not out.is_dir():
        raise CaptureError(f"{out}: output directory not found (run `mvcap recon` first)")
    if gt is not None and not gt.is_dir():
        raise CaptureError(f"--gt {gt}: not a folder (expected CAPTURE/ground_truth)")
    capture = capture or (gt.parent if gt else None)
    if methods and capture is None:
        raise CaptureError("--methods needs the capture: give --capture or --gt")
    with locked(out):
        if methods:
            run_methods(capture, out, methods, force, say)
        with distances_file(out) as keep:
            result = evaluate(out, gt, methods, options, keep)
        result["capture"] = str(capture.resolve()) if capture else None
        write_json(out / EVAL, result)
        write_tables(out, result)
        made_from_meshes(out)
    return describe(result, out)


def evaluate(
    out: Path,
    gt: Path | None,
    methods: list[str],
    options: SurfaceOptions,
    keep: Callable[[str, np.ndarray], None],
) -> dict:
    """The content of eval.json (see docs/reports.md); ``keep(frame, distances)`` is given
    each scored frame's vertex distances to the true surface (``(N,) float64`` metres)."""
    frames = mesh_frames(out / MESHES) if (out / MESHES).is_dir() else []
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
        "reconstruction": evaluate_meshes(out, gt, frames, options, skipped, keep),
    }
    records = read_frame_records(out / MESHES, frames)
    result["recon_seconds"] = {f: r["seconds"] for f, r in records.items()}
    voxels = [r["voxel"] for r in records.values() if isinstance(r.get("voxel"), (int, float))]
    result["voxel_m"] = float(np.median(voxels)) if voxels else None
    if not frames:
        skipped["recon_seconds"] = f"no meshes in {out / MESHES}"
    result["skipped"] = skipped
    return result


@contextmanager
def distances_file(out: Path) -> Iterator[Callable[[str, np.ndarray], None]]:
    """Yield ``keep(frame, distances)``, which adds a frame's ``(N,) float32`` vertex distances
    (metres) to OUT/eval_distances.npz as it comes (the layout of ``np.savez_compressed``), so
    that a long run's distances are never all in memory; the file replaces the old one at the
    end of the block."""
    with (
        streamed(Path(out) / DISTANCES, "wb") as handle,
        zipfile.ZipFile(handle, "w", zipfile.ZIP_DEFLATED) as archive,
    ):

        def keep(frame: str, distances: np.ndarray) -> None:
            with archive.open(f"{frame}.npy", "w", force_zip64=True) as entry:
                np.lib.format.write_array(entry, np.asarray(distances, dtype=np.float32))

        yield keep


def scene_notes(gt: Path | None, frames: list[str], skipped: dict) -> dict:
    """The frame lists of ground_truth/scene.json's notes (e.g. phantom_frames), as frame ids."""
    path = gt / "scene.json" if gt else None
    if path is None or not path.is_file():
        skipped["scene"] = "no ground_truth/scene.json" if gt else "no --gt"
        return {}
    notes = read_validated(SceneFile, path, "a scene file").notes
    lists = {k: set(v) for k, v in notes.items() if k.endswith("_frames") and isinstance(v, list)}
    return {key: [f for f in frames if int(f) in noted] for key, noted in lists.items()}


def evaluate_tracks(out: Path, gt: Path | None, methods: list[str], skipped: dict) -> dict:
    """Per track (OUT/track.json as ``track``, then each method): errors and seconds."""
    paths = {MAIN_TRACK: out / "track.json"}
    paths.update({name: out / METHODS_FOLDER / name / "track.json" for name in methods})
    truth_path = gt / "joints.json" if gt else None
    truth = read_track(truth_path) if truth_path and truth_path.is_file() else None
    if truth is None:
        skipped["joint_errors"] = f"no {truth_path}" if gt else "no --gt"
    tracks = {}
    for label, path in paths.items():
        if not path.is_file():
            skipped[f"track {label}"] = f"no {path}"
            continue
        tracks[label] = track_entry(out, path, truth)
    return tracks


def track_entry(out: Path, path: Path, truth) -> dict:
    """One track's entry in eval.json: its path under ``out``, method, seconds and (with
    ``truth``) errors in cm."""
    header = read_track_record(path)
    track = track_from_record(header)
    record = {
        "path": str(path.relative_to(out)),
        "method": tracker_method(header),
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
            "summary_cm": summarise(errors.frames, per_frame),
        }
    return record


def evaluate_meshes(
    out: Path,
    gt: Path | None,
    frames: list[str],
    options: SurfaceOptions,
    skipped: dict,
    keep: Callable[[str, np.ndarray], None],
) -> list[dict]:
    """Per frame: accuracy, completeness and ZNCC scores against ground_truth/meshes; each
    frame's vertex distances are given to ``keep(frame, distances)``."""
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
        record, distances = frame_scores(out / MESHES / f"{frame}.ply", truth_path, options)
        keep(frame, distances)
        records.append(record)
    if missing:
        skipped["reconstruction frames"] = f"no true mesh for {', '.join(missing)}"
    return records


def frame_scores(
    recon_path: Path, truth_path: Path, options: SurfaceOptions
) -> tuple[dict, np.ndarray]:
    """One frame's row of the reconstruction table, and its vertex distances (metres)."""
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
    return record, scores.distances
