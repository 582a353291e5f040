"""A frame's reconstruction, this tree against a baseline tree, in the same run: seconds per stage
and accuracy against ground truth.

    python -m bench recon_speedup [--baseline DIR] [--capture NAME=DIR ...] [--frames SLICE]
                                  [--voxel 0.01] [--repeat 3]

``--baseline`` is a source tree of the version to compare with (any tree with
``data_tools.reconstruction.frame.reconstruct_frame``; by default commit :data:`BASELINE`, the
code before issue 15, exported with ``git archive`` into a temporary folder). ``--capture``
defaults to paper-cg frames 6-8 and humanoid frames 0, 10 and 20 at 1024x768 with 15 cameras,
rendered into a temporary folder. Every frame of every capture (synthetic, with
``ground_truth/meshes``) is reconstructed by both trees ``--repeat`` times, each run in its
own process, interleaved baseline, this tree, baseline, this tree, ... so that other load on a
shared machine hits both alike; the seconds reported are the medians of each. Both versions'
meshes are scored with this tree's `mvcap eval` measures (accuracy mean and 90th percentile,
completeness within 1 cm, ROC AUC of -ZNCC for vertices farther than 2 cm); the ratios are
baseline over this tree. Writes ``out/bench/recon_speedup.json``.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

from bench.common import save
from data_tools.capture.load import load_capture
from data_tools.capture.selection import select
from data_tools.evaluation.measures import SurfaceOptions, surface_scores, zncc_scores
from recon.mesh import Mesh
from recon.mesh_io import read_ply

TREE = Path(__file__).resolve().parents[1]
WORKER = Path(__file__).with_name("_recon_frame.py")
VERSIONS = ("baseline", "new")
STAGES = ("load", "hull", "refine", "photo_consistency")
BASELINE = "f3cb920"  # the commit before issue 15's changes
SCENES = {"paper-cg": "6:9", "humanoid": "0:30:10"}  # the default captures' frames


def main(argv: list[str]) -> None:
    parser = argparse.ArgumentParser(prog="python -m bench recon_speedup")
    parser.add_argument("--baseline", type=Path, help=f"source tree to compare ({BASELINE})")
    parser.add_argument("--capture", action="append", help="NAME=DIR, a synthetic capture")
    parser.add_argument("--frames", default=":", help="each capture's frames by number, A:B[:S]")
    parser.add_argument("--voxel", type=float, default=0.01, help="metres (default 0.01)")
    parser.add_argument("--repeat", type=int, default=3, help="runs of each version (3)")
    args = parser.parse_args(argv)
    with tempfile.TemporaryDirectory(prefix="bench-speedup-inputs-") as tmp:
        baseline = args.baseline or _exported(BASELINE, Path(tmp) / "baseline")
        captures = args.capture or [_rendered(n, f, Path(tmp) / n) for n, f in SCENES.items()]
        results = compare({"baseline": baseline.resolve(), "new": TREE}, captures, args)
    print(json.dumps(results["summary"], indent=1))
    print(f"saved {save('recon_speedup', results)}")


def compare(trees: dict, captures: list[str], args) -> dict:
    """Every frame of every ``NAME=DIR`` capture by both trees; rows and a summary."""
    results = {"voxel": args.voxel, "repeat": args.repeat, "baseline": str(trees["baseline"])}
    results["load_average_start"] = [round(x, 2) for x in os.getloadavg()]
    rows = []
    for spec in captures:
        name, _, folder = spec.partition("=")
        capture = load_capture(Path(folder))
        for frame in select(capture.frames, args.frames):
            rows.append(_frame(name, capture.root, frame, trees, args.voxel, args.repeat))
            _print_row(rows[-1])
    results["frames"] = rows
    results["summary"] = _summary(rows)
    results["load_average_end"] = [round(x, 2) for x in os.getloadavg()]
    return results


def _exported(commit: str, folder: Path) -> Path:
    """This repository's ``commit`` as a source tree in ``folder``."""
    folder.mkdir(parents=True)
    archive = subprocess.run(
        ["git", "-C", str(TREE), "archive", commit], check=True, capture_output=True
    ).stdout
    subprocess.run(["tar", "-x", "-C", str(folder)], input=archive, check=True)
    return folder


def _rendered(scene: str, frames: str, folder: Path) -> str:
    """``NAME=DIR`` of ``scene``'s ``frames`` rendered at 1024x768 with 15 cameras."""
    command = [sys.executable, "-m", "data_tools.cli", "synth", scene, str(folder)]
    subprocess.run([*command, "--frames", frames, "--quiet"], check=True, cwd=TREE)
    return f"{scene}={folder}"


def _frame(scene: str, root: Path, frame: str, trees: dict, voxel: float, repeat: int) -> dict:
    """Both versions on one frame: median seconds per stage, peak memory and the scores."""
    runs = {version: [] for version in VERSIONS}
    meshes = {}
    with tempfile.TemporaryDirectory(prefix="bench-speedup-") as tmp:
        for i in range(repeat):
            for version in VERSIONS:
                out = Path(tmp) / f"{version}-{i}.npz"
                _run(trees[version], root, frame, voxel, out)
                with np.load(out, allow_pickle=False) as data:
                    runs[version].append(json.loads(str(data["record"])))
                    if version not in meshes:
                        meshes[version] = {key: data[key] for key in data.files if key != "record"}
    truth = read_ply(root / "ground_truth" / "meshes" / f"{frame}.ply")
    row = {"scene": scene, "frame": frame}
    for version in VERSIONS:
        seconds = {s: float(np.median([r["seconds"][s] for r in runs[version]])) for s in STAGES}
        seconds["frame"] = float(np.median([sum(r["seconds"].values()) for r in runs[version]]))
        row[version] = {
            "seconds": {k: round(v, 3) for k, v in seconds.items()},
            "all_frame_seconds": [round(sum(r["seconds"].values()), 3) for r in runs[version]],
            "peak_rss_mib": round(max(r["peak_rss_mib"] for r in runs[version])),
            **_scores(meshes[version], truth),
        }
    return row


def _run(tree: Path, root: Path, frame: str, voxel: float, out: Path) -> None:
    command = [sys.executable, str(WORKER), str(tree), str(root), frame, str(voxel), str(out)]
    subprocess.run(command, check=True, env={**os.environ, "PYTHONPATH": str(tree)})


def _scores(arrays: dict, truth: Mesh) -> dict:
    mesh = Mesh(arrays["vertices"], arrays["faces"])
    options = SurfaceOptions()
    surface = surface_scores(mesh, truth, options)
    zncc = zncc_scores(arrays["zncc"], arrays["n_views"], surface.distances, options.wrong_beyond)
    return {
        "vertices": len(arrays["vertices"]),
        "mean_cm": round(100 * surface.accuracy_mean, 4),
        "p90_cm": round(100 * surface.accuracy_p90, 4),
        "complete": round(surface.completeness, 5),
        "auc": None if zncc.auc is None else round(zncc.auc, 4),
    }


def _summary(rows: list[dict]) -> dict:
    """Per scene: median seconds of each version, their ratios, and the mean of each score."""
    summary = {}
    for scene in dict.fromkeys(r["scene"] for r in rows):
        mine = [r for r in rows if r["scene"] == scene]
        entry = {"frames": len(mine)}
        for key in ("refine", "frame", "photo_consistency", "hull"):
            old = float(np.median([r["baseline"]["seconds"][key] for r in mine]))
            new = float(np.median([r["new"]["seconds"][key] for r in mine]))
            entry[key] = {"baseline_s": round(old, 2), "new_s": round(new, 2)}
            entry[key]["ratio"] = round(old / new, 2)
        for score in ("mean_cm", "p90_cm", "complete", "auc"):
            for version in VERSIONS:
                values = [r[version][score] for r in mine if r[version][score] is not None]
                entry[f"{score}_{version}"] = round(float(np.mean(values)), 4) if values else None
        summary[scene] = entry
    return summary


def _print_row(row: dict) -> None:
    cells = [f"{row['scene']} {row['frame']}"]
    for version in VERSIONS:
        r = row[version]
        s = r["seconds"]
        auc = "-" if r["auc"] is None else f"{r['auc']:.3f}"
        cells.append(
            f"{version}: refine {s['refine']:.2f} s, frame {s['frame']:.2f} s, "
            f"{r['mean_cm']:.2f}/{r['p90_cm']:.2f} cm {r['complete']:.3f} AUC {auc}"
        )
    print(" | ".join(cells), flush=True)
