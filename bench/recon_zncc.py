"""Visibility and per-vertex ZNCC on a paper-cg frame: seconds per part, and two occlusion tests.

The true paper-cg surface at 1 cm edges (about 22k vertices) seen by the 15 XGA cameras, one
frame rendered in-process or read from a paper-cg capture (``--capture``, made with the default
seed). Occlusion is tested two ways in the same run:

* shadow rays (what ``recon.visibility`` does): one ``test_occlusions`` ray per (vertex, camera)
  pair that is in the image and facing the camera;
* depth maps: one ray per pixel per camera (``cast_rays``), then a vertex is seen where its
  distance to the camera is at most the depth map's at its pixel plus the same tolerance.

Both are scored against the analytic visibility of the capsules (a segment from the vertex to
the camera centre that passes within a radius of another capsule's axis is occluded), over the
candidate pairs. Times are also given as ratios to the depth maps, a baseline that every
ray-casting visibility pays at least once per camera.

    .venv/bin/python -m bench recon_zncc [--frame 7] [--edge 0.01] [--resolution 1024x768]
                                         [--capture DIR]
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np
import open3d as o3d

from bench.common import max_rss_mib, measured, save
from data_tools.capture.load import load_capture
from data_tools.capture.selection import parse_resolution
from data_tools.synth.paper_cg import make_paper_cg
from data_tools.synth.render import BodyRenderer, Lighting
from recon.photo_consistency import ZnccOptions, prepare_views, views_zncc
from recon.visibility import Occluder, VisibilityOptions, in_view

# The parts that recon.visibility and recon.photo_consistency run; the rest are alternatives.
_PIPELINE = (
    "occluder (RaycastingScene)",
    "in image and facing",
    "occlusion: shadow rays",
    "zncc: prepare views",
    "zncc: patches and pairs",
)


def main(argv: list[str]) -> None:
    args = _parse(argv)
    scene = make_paper_cg(resolution=args.resolution)
    pose = scene.poses[args.frame]
    mesh = scene.body.surface_mesh(pose, args.edge)
    cameras, images = _frame_views(scene, args)
    options = VisibilityOptions()
    record: dict = {}
    with measured(record, "occluder (RaycastingScene)"):
        occluder = Occluder.from_mesh(mesh)
    with measured(record, "in image and facing"):
        candidates = np.stack(
            [in_view(mesh.vertices, mesh.normals, cam, options) for cam in cameras], axis=1
        )
    index, cam_index = np.nonzero(candidates)
    offset = options.offset_edges * occluder.edge_length
    with measured(record, "occlusion: shadow rays"):
        origins = mesh.vertices[index] + offset * mesh.normals[index]
        centres = np.stack([cam.centre for cam in cameras])[cam_index]
        shadow_seen = ~occluder.blocked(origins, centres)
    with measured(record, "occlusion: shadow rays, offset to camera"):
        towards = centres - mesh.vertices[index]
        towards /= np.linalg.norm(towards, axis=1, keepdims=True)
        towards_seen = ~occluder.blocked(mesh.vertices[index] + offset * towards, centres)
    with measured(record, "occlusion: depth maps (baseline)"):
        depth_seen = _depth_map_visibility(mesh, cameras, index, cam_index, offset)
    vis = candidates.copy()
    vis[index, cam_index] = shadow_seen
    with measured(record, "zncc: prepare views"):
        views = prepare_views(cameras, images)
    with measured(record, "zncc: patches and pairs"):
        zncc = views_zncc(mesh.vertices, mesh.normals, vis, views, ZnccOptions())
    clearance = _analytic_clearance(scene.body, pose, mesh, cameras, index, cam_index)
    seen = {"shadow rays": shadow_seen, "offset to camera": towards_seen, "depth maps": depth_seen}
    results = _summary(args, mesh, record, clearance, offset, seen, vis, zncc)
    path = save("recon_zncc", results)
    print(f"results in {path}")


def _parse(argv: list[str]) -> argparse.Namespace:
    parser = argparse.ArgumentParser(prog="python -m bench recon_zncc")
    parser.add_argument("--frame", type=int, default=7, help="paper-cg frame (default 7)")
    parser.add_argument("--edge", type=float, default=0.01, help="mesh edge, metres")
    parser.add_argument("--resolution", type=parse_resolution, default=(1024, 768))
    parser.add_argument("--capture", type=Path, help="read the frame's images from this capture")
    return parser.parse_args(argv)


def _frame_views(scene, args: argparse.Namespace) -> tuple[list, list[np.ndarray]]:
    """Cameras and ``(H, W, 3) uint8`` RGB images of the frame: the capture's, or rendered."""
    if args.capture is not None:
        capture = load_capture(args.capture)
        frame = capture.frames[args.frame]
        cameras = list(capture.cameras)
        return cameras, [capture.image(cam.name, frame) for cam in cameras]
    rng = np.random.default_rng(0)
    views = BodyRenderer(scene.body).render(scene.poses[args.frame], scene.cameras, Lighting(), rng)
    return scene.cameras, [rgb for rgb, _ in views]


def _depth_map_visibility(mesh, cameras, index, cam_index, tolerance) -> np.ndarray:
    """Candidate pairs seen according to one ray-cast distance map per camera (nearest pixel)."""
    scene = o3d.t.geometry.RaycastingScene()
    scene.add_triangles(
        o3d.core.Tensor(mesh.vertices.astype(np.float32)),
        o3d.core.Tensor(mesh.faces.astype(np.uint32)),
    )
    seen = np.zeros(len(index), dtype=bool)
    for c, cam in enumerate(cameras):
        v, u = np.mgrid[0 : cam.height, 0 : cam.width]
        directions = cam.pixel_rays(np.stack([u.ravel(), v.ravel()], 1).astype(np.float64))
        rays = np.hstack([np.broadcast_to(cam.centre, directions.shape), directions])
        hit = scene.cast_rays(o3d.core.Tensor(rays.astype(np.float32)))["t_hit"].numpy()
        distance_map = hit.reshape(cam.height, cam.width)
        pairs = np.flatnonzero(cam_index == c)
        points = mesh.vertices[index[pairs]]
        uv, _ = cam.project(points)
        pixel = np.clip(np.rint(uv).astype(np.int64), 0, [cam.width - 1, cam.height - 1])
        distance = np.linalg.norm(points - cam.centre, axis=1)
        seen[pairs] = distance <= distance_map[pixel[:, 1], pixel[:, 0]] + tolerance
    return seen


def _analytic_clearance(body, pose, mesh, cameras, index, cam_index) -> np.ndarray:
    """``(M,)`` metres by which each candidate pair's segment to the camera clears the capsules
    other than the vertex's own (negative: it passes through one, so the vertex is occluded)."""
    segments = body.posed_segments(pose)
    points = mesh.vertices[index]
    centres = np.stack([cam.centre for cam in cameras])[cam_index]
    part = mesh.attributes["part"][index]
    clearance = np.full(len(index), np.inf)
    for bone, ((a, b), radius) in enumerate(zip(segments, body.radii)):
        other = np.flatnonzero(part != bone)
        gap = _segment_distances(points[other], centres[other], a, b) - radius
        clearance[other] = np.minimum(clearance[other], gap)
    return clearance


def _segment_distances(p0, p1, q0, q1) -> np.ndarray:
    """``(M,)`` distances between segments ``p0``-``p1`` ``(M, 3)`` and ``q0``-``q1`` ``(3,)``.

    The clamped closest-point solution of Ericson, Real-Time Collision Detection, 5.1.9.
    """
    d1, d2, r = p1 - p0, q1 - q0, p0 - q0
    a, e = np.einsum("ij,ij->i", d1, d1), float(d2 @ d2)
    b, c, f = d1 @ d2, np.einsum("ij,ij->i", d1, r), r @ d2
    denom = a * e - b * b
    s = np.where(denom > 1e-12, np.clip((b * f - c * e) / np.maximum(denom, 1e-300), 0, 1), 0.0)
    t = (b * s + f) / e
    s = np.where(t < 0, np.clip(-c / a, 0, 1), np.where(t > 1, np.clip((b - c) / a, 0, 1), s))
    t = np.clip(t, 0, 1)
    return np.linalg.norm(p0 + s[:, None] * d1 - q0 - t[:, None] * d2, axis=1)


def _summary(args, mesh, record, clearance, offset, methods, vis, zncc) -> dict:
    baseline = record["occlusion: depth maps (baseline)"]["seconds"]
    chosen = [key for key in record if key in _PIPELINE]
    total = sum(record[k]["seconds"] for k in chosen)
    print(
        f"paper-cg t{args.frame}: {mesh.n_vertices} vertices ({args.edge * 100:g} cm edges), "
        f"15 cameras at {args.resolution[0]}x{args.resolution[1]}"
    )
    for key, value in record.items():
        share = f"{100 * value['seconds'] / total:5.1f}% of total" if key in chosen else ""
        print(
            f"  {key:42s} {value['seconds']:7.3f} s  x{value['seconds'] / baseline:5.2f} "
            f"of depth maps  {share}  peak {value['peak_mib']} MiB"
        )
    # The end caps of joined capsules coincide: their vertices lie on both (clearance ~0).
    truth = clearance > -1e-3
    clear = np.abs(clearance) > offset
    errors = {
        f"{name}{where}": float(np.mean(seen[keep] != truth[keep]))
        for name, seen in methods.items()
        for where, keep in (("", slice(None)), (" (clearance > offset)", clear))
    }
    label = "visibility + zncc total"
    print(f"  {label:42s} {total:7.3f} s  (max RSS {max_rss_mib():.0f} MiB)")
    print(
        f"  disagreement with the analytic occlusion over {len(truth)} candidate pairs, "
        f"{clear.sum()} of them clear of tangency by more than the {offset * 1000:.1f} mm offset:"
    )
    for key, value in errors.items():
        print(f"    {key:44s} {100 * value:5.2f}%")
    seen = vis.sum(axis=1) >= 2
    print(
        f"  seen by >= 2 cameras {seen.mean():.3f}, median ZNCC there {np.median(zncc[seen]):.3f}"
    )
    return {
        "frame": args.frame,
        "vertices": mesh.n_vertices,
        "candidate_pairs": len(truth),
        "timings": record,
        "total_seconds": round(total, 4),
        "ratio_to_depth_maps": {k: round(v["seconds"] / baseline, 3) for k, v in record.items()},
        "disagreement_with_analytic": errors,
        "median_zncc_seen": float(np.median(zncc[seen])),
        "max_rss_mib": round(max_rss_mib(), 1),
        "time": time.strftime("%Y-%m-%d %H:%M:%S"),
    }
