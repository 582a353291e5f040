"""Visual hull alone: quality on paper-cg and Middlebury.

    python -m bench recon_hull [middlebury] [--data ../shared/data/middlebury]
    python -m bench recon_hull quality --capture DIR [--voxel 0.01]

``quality`` measures accuracy, how deep the deepest vertex lies inside the object and
completeness of the hull per frame against the true surface; ``middlebury`` the silhouette
re-projection IoU of the dino and temple hulls at the automatic grey threshold and at the data's
README threshold. Speed and memory against the dense-grid baseline: ``bench/recon_refine.py``.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import cv2
import numpy as np

from bench.common import measured, save
from data_tools.capture.load import load_capture
from data_tools.ingest.middlebury import background_threshold, load_middlebury
from data_tools.synth.paper_cg import make_paper_cg
from recon.mesh_io import read_ply
from recon.metrics import distance_to_mesh, reprojection_iou, sample_surface
from recon.visual_hull import HullOptions, visual_hull

ROOT = Path(__file__).resolve().parents[1]
COMPLETE_WITHIN = 0.01  # metres
README_THRESHOLDS = {"dinoSparseRing": 12, "templeSparseRing": 25}  # ../shared/data/README.md


def main(argv: list[str]) -> None:
    parser = argparse.ArgumentParser(prog="python -m bench recon_hull")
    parser.add_argument("mode", nargs="?", default="middlebury", choices=["quality", "middlebury"])
    parser.add_argument("--capture", type=Path, help="a rendered paper-cg capture (mvcap synth)")
    parser.add_argument("--voxel", type=float, default=0.01, help="voxel for quality, metres")
    parser.add_argument("--data", type=Path, default=ROOT.parent / "shared" / "data" / "middlebury")
    args = parser.parse_args(argv)
    if args.mode == "quality":
        if args.capture is None:
            parser.error("quality needs --capture (render it with `mvcap synth paper-cg DIR`)")
        results = quality(args.capture, args.voxel)
    else:
        results = middlebury(args.data)
    print(f"saved {save(f'recon_hull_{args.mode}', results)}")


# ---------------------------------------------------------------------------- quality
def quality(capture: Path, voxel: float) -> dict:
    """Per frame: accuracy (distance from hull vertices to the true surface, and how deep the
    deepest vertex lies inside the object) and completeness (share of the true surface within
    1 cm of the hull)."""
    cap = load_capture(capture)
    scene = make_paper_cg()  # the poses, for the analytic surface
    truth = json.loads((capture / "ground_truth" / "scene.json").read_text())["frames"]
    rng = np.random.default_rng(0)
    rows = []
    print("frame  mean_cm  p90_cm  inside_cm  complete  phantom_L  vertices")
    for index, frame in enumerate(cap.frames):
        masks = [cap.mask(cam.name, frame) for cam in cap.cameras]
        hull = visual_hull(list(cap.cameras), masks, HullOptions(voxel=voxel))
        signed = scene.body.signed_distance(hull.mesh.vertices, scene.poses[index])
        error = np.abs(signed)
        surface = sample_surface(
            read_ply(capture / "ground_truth" / "meshes" / f"{frame}.ply"), 0.005, rng
        )
        complete = float(np.mean(distance_to_mesh(hull.mesh, surface) < COMPLETE_WITHIN))
        row = {
            "frame": frame,
            "accuracy_mean_m": float(error.mean()),
            "accuracy_p90_m": float(np.percentile(error, 90)),
            "deepest_inside_m": float(-signed.min()),
            "completeness": complete,
            "phantom_litres": truth[index]["phantom_litres"],
            "vertices": hull.mesh.n_vertices,
        }
        rows.append(row)
        print(
            f"{frame}  {100 * row['accuracy_mean_m']:7.2f} {100 * row['accuracy_p90_m']:7.2f}"
            f"  {100 * row['deepest_inside_m']:9.2f}"
            f"  {complete:8.4f}  {row['phantom_litres']:9.1f}  {row['vertices']}",
            flush=True,
        )
    return {"capture": str(capture), "voxel": voxel, "frames": rows}


# ---------------------------------------------------------------------------- middlebury
def middlebury(data: Path) -> dict:
    """Re-projection IoU per view of the hull (auto voxel) on both rings, with the threshold
    picked from the images and with the one the data's README suggests."""
    results = {}
    for ring_name, suggested in README_THRESHOLDS.items():
        auto = background_threshold(
            [_grey(image) for image in load_middlebury(data / ring_name).images]
        )
        for label, threshold in (("auto", auto), ("readme", suggested)):
            key = f"{ring_name}_{label}"
            ring = load_middlebury(data / ring_name, threshold)
            with measured(results, key):
                hull = visual_hull(ring.cameras, ring.silhouettes)
            iou = reprojection_iou(hull.mesh, ring.cameras, ring.silhouettes)
            lo, hi = hull.mesh.vertices.min(axis=0), hull.mesh.vertices.max(axis=0)
            results[key] |= {
                "threshold": threshold,
                "voxel_m": hull.volume.grid.voxel,
                "iou_mean": float(iou.mean()),
                "iou_min": float(iou.min()),
                "iou_per_view": [round(float(x), 4) for x in iou],
                "bbox_m": [lo.tolist(), hi.tolist()],
            }
            r = results[key]
            print(
                f"{key}: threshold {threshold:g}, voxel {1000 * r['voxel_m']:.2f} mm, IoU mean "
                f"{r['iou_mean']:.4f} min {r['iou_min']:.4f}, {r['seconds']:.2f} s, box "
                f"{np.round(lo, 4).tolist()} {np.round(hi, 4).tolist()}"
            )
    return results


def _grey(image: np.ndarray) -> np.ndarray:
    return cv2.cvtColor(image, cv2.COLOR_RGB2GRAY)
