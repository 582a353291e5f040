"""How well ZNCC flags the surplus surface of contact frames, on the motion suite's meshes
(docs/tracking.md)::

    python -m bench contact_zncc [--mode quick|full] [--wrong 0.02]

For every clip window that ``python -m bench motion_suite`` has reconstructed
(out/bench/motion_suite/MODE/CLIP-START/), each recon vertex is *wrong* when it lies farther than
``--wrong`` (metres) from the true surface. Per clip, the frames where the scene notes a contact
(a hand or forearm within 1 cm of the body) and the other frames: the ROC AUC of ``-zncc`` as a
detector of wrong vertices over the pooled vertices of those frames, the share of wrong vertices,
the share of the wrong ones with ZNCC above 0.6, and the median number of cameras seeing them.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from bench.common import RESULTS, save
from data_tools.evaluation.measures import views_of, zncc_scores
from data_tools.files.jsonio import read_json
from recon.mesh_io import read_ply
from recon.metrics import distance_to_mesh


def frame_vertices(folder: Path, frame: str) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(N,) float64`` distance to the truth (metres), ZNCC, and ``(N,) int`` seeing cameras
    of the recon vertices of ``frame``."""
    recon = read_ply(folder / "out" / "meshes" / f"{frame}.ply")
    truth = read_ply(folder / "capture" / "ground_truth" / "meshes" / f"{frame}.ply")
    distances = distance_to_mesh(truth, recon.vertices)
    return distances, np.asarray(recon.attributes["zncc"], np.float64), views_of(recon)


def scores(pooled: list[tuple[np.ndarray, np.ndarray, np.ndarray]], wrong_beyond: float) -> dict:
    """AUC and shares over the pooled vertices of several frames."""
    distances, zncc, views = (np.concatenate(parts) for parts in zip(*pooled))
    detector = zncc_scores(zncc, views, distances, wrong_beyond)  # as `mvcap eval` scores it
    wrong = distances > wrong_beyond
    return {
        "frames": len(pooled),
        "auc": detector.auc,
        "wrong_percent": float(100 * detector.wrong / len(zncc)),
        "wrong_above_0.6_percent": float(100 * np.mean(zncc[wrong] > 0.6)) if wrong.any() else None,
        "wrong_median_views": float(np.median(views[wrong])) if wrong.any() else None,
    }


def clip_scores(folder: Path, wrong_beyond: float) -> dict:
    """Scores of a clip window's contact frames and of its other frames."""
    notes = read_json(folder / "capture" / "ground_truth" / "scene.json")["notes"]
    frames = sorted(p.stem for p in (folder / "out" / "meshes").glob("*.ply"))
    contact = {frame for frame in frames if notes["contacts"].get(frame)}
    per_frame = {frame: frame_vertices(folder, frame) for frame in frames}
    split = {"contact": sorted(contact), "other": sorted(set(frames) - contact)}
    return {
        name: scores([per_frame[f] for f in chosen], wrong_beyond) if chosen else None
        for name, chosen in split.items()
    }


def _cell(value, digits: int) -> str:
    return "-" if value is None else f"{value:.{digits}f}"


def main(argv: list[str]) -> None:
    p = argparse.ArgumentParser(prog="python -m bench contact_zncc", description=__doc__)
    p.add_argument("--mode", choices=["quick", "full"], default="quick")
    p.add_argument("--wrong", type=float, default=0.02, help="metres (0.02)")
    args = p.parse_args(argv)
    rows = {}
    print("| clip window | frames | AUC | wrong % | wrong with ZNCC > 0.6 % | their views |")
    print("|---|---|---|---|---|---|")
    for folder in sorted((RESULTS / "motion_suite" / args.mode).glob("*-*")):
        if not (folder / "out" / "meshes").is_dir():
            continue
        rows[folder.name] = clip_scores(folder, args.wrong)
        for name, s in rows[folder.name].items():
            if s is None:
                continue
            print(
                f"| {folder.name} {name} | {s['frames']} | {_cell(s['auc'], 2)} | "
                f"{s['wrong_percent']:.2f} | {_cell(s['wrong_above_0.6_percent'], 0)} | "
                f"{_cell(s['wrong_median_views'], 0)} |",
                flush=True,
            )
    print(f"saved {save(f'contact_zncc_{args.mode}', {'wrong_m': args.wrong, 'clips': rows})}")
