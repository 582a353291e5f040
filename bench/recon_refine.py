"""Graph-cut refinement: quality on paper-cg and Middlebury, speed and memory per voxel size.

    python -m bench recon_refine [speed] [--capture DIR] [--frame 7]
    python -m bench recon_refine quality --capture DIR [--voxel 0.01] [--frames 0:19] [--render]
    python -m bench recon_refine middlebury [--data ../shared/data/middlebury]
    python -m bench recon_refine sweep --capture DIR [--frames 5,7,8]
    python -m bench recon_refine zncc-options --capture DIR [--frames 6,7,8]

``quality`` measures, per paper-cg frame, the hull, the refined mesh and the paper's model
(Vogiatzis et al. with the voxel's own cost on the hull surface, ``cut_band`` without
``surface_cost``, on the same band and costs): accuracy (distance from the vertices to the
analytic surface), completeness (share of the true surface within 1 cm of the mesh) and ZNCC as
a detector of bad surface (ROC AUC of -ZNCC for "vertex farther than 2 cm", median ZNCC of the
other vertices); ``--render`` saves frame t7 of hull and refined mesh coloured by ZNCC into
docs/img/. ``middlebury``: re-projection IoU and mean ZNCC of hull and refined mesh, and
renderings coloured by ZNCC into docs/img/. ``sweep``: accuracy and completeness of the refined
mesh with each option moved away from its default (``VARIANTS``), on a few frames.
``zncc-options``: the detector's AUC and median with our pair weights, with the paper's plain
mean over all pairs and with the plain mean at our visibility (``ZNCC_VARIANTS``), with the
share of vertices that fewer than two cameras see among the reliable and the unreliable ones,
and the AUC among the others. ``speed``
times each stage (hull, refinement, visibility and ZNCC of the refined mesh) at 2, 1 and 0.5 cm
on one frame (rendered at 1024x768 unless ``--capture`` names a paper-cg capture), after the plain
dense-grid hull in the same run: every voxel centre of a 3 x 3 x 2.2 m box at 1 cm projected into
every mask.
"""

from __future__ import annotations

import argparse
import os
from contextlib import contextmanager
from pathlib import Path

import cv2
import numpy as np
import open3d as o3d
from scipy.stats import rankdata

from bench.common import measured, save
from data_tools.capture.load import load_capture
from data_tools.capture.selection import select
from data_tools.ingest.middlebury import load_middlebury
from data_tools.synth.cameras import look_at
from data_tools.synth.paper_cg import make_paper_cg
from data_tools.synth.render import BodyRenderer, Lighting
from recon.band import BandOptions, inner_band
from recon.band_cost import CostOptions, band_costs
from recon.graphcut import RefineOptions, ballooning, cut_band, refine, refined_field
from recon.mesh import Mesh
from recon.mesh_io import read_ply
from recon.metrics import distance_to_mesh, raycasting_scene, reprojection_iou, sample_surface
from recon.photo_consistency import ZnccOptions, mesh_photo_consistency
from recon.visibility import VisibilityOptions
from recon.visual_hull import HullOptions, visual_hull
from recon.volume import Volume

ROOT = Path(__file__).resolve().parents[1]
IMAGES = ROOT / "docs" / "img"
VOXELS = (0.02, 0.01, 0.005)
COMPLETE_WITHIN = 0.01  # metres
UNRELIABLE = 0.02  # metres from the true surface
RINGS = ("dinoSparseRing", "templeSparseRing")
BASELINE_BOX = (np.array([-1.5, -1.5, 0.0]), np.array([1.5, 1.5, 2.2]))  # metres
BASELINE = "dense grid hull, 1 cm (baseline)"
COSTS = "refine: visibility + zncc + costs"
MESHING = "refine: field + marching cubes"
ZNCC = "visibility + zncc of the refined mesh"
VARIANTS = {
    "default": RefineOptions(),
    "balloon 0.5": RefineOptions(balloon=0.5),
    "balloon 1.5": RefineOptions(balloon=1.5),
    "sigma 0.1": RefineOptions(cost=CostOptions(sigma=0.1)),
    "sigma 0.4": RefineOptions(cost=CostOptions(sigma=0.4)),
    "band share 0.25": RefineOptions(band=BandOptions(share=0.25)),
    "smoothing 0.7": RefineOptions(smoothing=0.7),
    "thin parts": RefineOptions(thin_parts=True),
}
ZNCC_VARIANTS = {  # (visibility, ZNCC) options of the per-vertex ZNCC
    "default": (VisibilityOptions(), ZnccOptions()),
    "paper's plain mean": (
        VisibilityOptions(max_angle_deg=75),
        ZnccOptions(max_pair_angle_deg=180, foreshortening_power=0),
    ),
    "plain mean, 85 degrees": (
        VisibilityOptions(),
        ZnccOptions(max_pair_angle_deg=180, foreshortening_power=0),
    ),
}


def main(argv: list[str]) -> None:
    parser = argparse.ArgumentParser(prog="python -m bench recon_refine")
    parser.add_argument(
        "mode",
        nargs="?",
        default="speed",
        choices=["speed", "quality", "middlebury", "sweep", "zncc-options"],
    )
    parser.add_argument("--capture", type=Path, help="a rendered paper-cg capture (mvcap synth)")
    parser.add_argument("--frame", type=int, default=7, help="frame index for speed (default 7)")
    parser.add_argument(
        "--frames",
        help="quality: a slice (default all); sweep, zncc-options: indices (default 5,7,8; 6,7,8)",
    )
    parser.add_argument("--voxel", type=float, default=0.01, help="voxel for quality, metres")
    parser.add_argument("--render", action="store_true", help="quality: save the t7 rendering")
    parser.add_argument("--data", type=Path, default=ROOT.parent / "shared" / "data" / "middlebury")
    args = parser.parse_args(argv)
    if args.mode == "speed":
        results = speed(args.capture, args.frame)
    elif args.mode in ("quality", "sweep", "zncc-options"):
        if args.capture is None:
            parser.error(f"{args.mode} needs --capture (render it with `mvcap synth paper-cg DIR`)")
        if args.mode == "quality":
            results = quality(args.capture, args.voxel, args.frames, args.render)
        elif args.mode == "sweep":
            results = sweep(args.capture, args.voxel, _indices(args.frames or "5,7,8"))
        else:
            results = zncc_options(args.capture, args.voxel, _indices(args.frames or "6,7,8"))
    else:
        results = middlebury(args.data)
    name = f"quality_{args.voxel * 100:g}cm" if args.mode == "quality" else args.mode
    print(f"saved {save(f'recon_refine_{name}', results)}")


# ---------------------------------------------------------------------------- speed
def speed(capture: Path | None, frame: int) -> dict:
    """Seconds, peak traced MiB and peak resident MiB of each stage of one frame at each voxel
    size, after the dense-grid hull baseline at 1 cm in the same run."""
    cameras, images, masks = _paper_cg_frame(capture, frame)
    results: dict = {"frame": frame, "cameras": len(cameras), "size": list(images[0].shape[1::-1])}
    results["load_average_start"] = [round(x, 2) for x in os.getloadavg()]
    with peak_rss(results, BASELINE), measured(results, BASELINE):
        inside = dense_grid_hull(cameras, masks, *BASELINE_BOX, 0.01)
    results[BASELINE]["voxels_inside"] = int(inside.sum())
    del inside
    for voxel in VOXELS:
        key = f"{voxel * 100:g}cm"
        results[key] = _frame_stages(cameras, images, masks, voxel)
        _print_stages(key, results[key])
    base, hull = results[BASELINE], results["1cm"]["stages"]["hull"]
    results["hull_speedup_1cm"] = round(base["seconds"] / hull["seconds"], 1)
    results["hull_memory_ratio_1cm"] = round(base["peak_mib"] / hull["peak_mib"], 1)
    results["load_average_end"] = [round(x, 2) for x in os.getloadavg()]
    print(
        f"dense grid at 1 cm: {base['seconds']:.2f} s, {base['peak_mib']:.0f} MiB traced, "
        f"{base['peak_rss_mib']:.0f} MiB resident; the hull is {results['hull_speedup_1cm']}x "
        f"faster and takes {results['hull_memory_ratio_1cm']}x less traced memory; load "
        f"{results['load_average_start']} -> {results['load_average_end']}"
    )
    return results


def _frame_stages(cameras, images, masks, voxel: float) -> dict:
    """One frame at ``voxel``: each stage measured, and the three stages' sums."""
    options = RefineOptions()
    record: dict = {}
    with peak_rss(record, "hull"), measured(record, "hull"):
        hull = visual_hull(cameras, masks, HullOptions(voxel=voxel))
    with peak_rss(record, "refine: band"), measured(record, "refine: band"):
        band = inner_band(hull.volume, options.band)
    with peak_rss(record, COSTS), measured(record, COSTS):
        costs = band_costs(hull, band, cameras, images, options.cost)
    with peak_rss(record, "refine: min cut"), measured(record, "refine: min cut"):
        balloon = ballooning(hull.mesh, band, options.balloon)
        carved = cut_band(band, costs.cost, balloon, costs.surface_cost)
    with peak_rss(record, MESHING), measured(record, MESHING):
        field = refined_field(hull.volume, band, carved, options.smoothing)
        mesh = Volume(band.grid, field).mesh()
    with peak_rss(record, ZNCC), measured(record, ZNCC):
        mesh_photo_consistency(mesh, cameras, images)
    refine = [v for k, v in record.items() if k.startswith("refine")]
    return {
        "stages": record,
        "hull_seconds": record["hull"]["seconds"],
        "refine_seconds": round(sum(v["seconds"] for v in refine), 3),
        "refine_peak_mib": max(v["peak_mib"] for v in refine),
        "zncc_seconds": record[ZNCC]["seconds"],
        "frame_seconds": round(sum(v["seconds"] for v in record.values()), 3),
        "frame_peak_rss_mib": max(v["peak_rss_mib"] for v in record.values()),
        "band_voxels": len(band),
        "grid": list(band.grid.shape),
        "hull_vertices": hull.mesh.n_vertices,
        "hull_voxels_inside": int(hull.volume.inside.sum()),
        "vertices": mesh.n_vertices,
    }


def _print_stages(key: str, result: dict) -> None:
    print(
        f"{key}: band {result['band_voxels']} voxels, grid {result['grid']}, "
        f"{result['vertices']} vertices"
    )
    for name, value in result["stages"].items():
        print(
            f"  {name:36s} {value['seconds']:8.2f} s {value['peak_mib']:8.1f} MiB traced "
            f"{value['peak_rss_mib']:8.0f} MiB resident"
        )
    print(
        f"  hull {result['hull_seconds']:.2f} s, refinement {result['refine_seconds']:.2f} s, "
        f"visibility + ZNCC {result['zncc_seconds']:.2f} s, frame {result['frame_seconds']:.2f} s,"
        f" peak resident {result['frame_peak_rss_mib']:.0f} MiB",
        flush=True,
    )


@contextmanager
def peak_rss(record: dict, key: str):
    """Add ``peak_rss_mib`` to ``record[key]``: the process's peak resident memory (MiB, native
    allocations included) during the block. Linux: resets the high-water mark on entry."""
    Path("/proc/self/clear_refs").write_text("5")
    yield
    status = Path("/proc/self/status").read_text().splitlines()
    kib = next(int(line.split()[1]) for line in status if line.startswith("VmHWM:"))
    record[key]["peak_rss_mib"] = round(kib / 1024)


def dense_grid_hull(cameras, masks, lo: np.ndarray, hi: np.ndarray, voxel: float) -> np.ndarray:
    """The plain baseline: ``(X, Y, Z) bool``, every voxel centre in ``lo..hi`` (metres) tested
    in every mask (nearest pixel); a camera does not carve points outside its image."""
    axes = [np.arange(a + voxel / 2, b, voxel) for a, b in zip(lo, hi)]
    points = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)
    inside = np.ones(len(points), dtype=bool)
    for cam, mask in zip(cameras, masks):
        uv, _ = cam.project(points)
        seen = cam.in_image(uv)
        u = np.clip(np.rint(uv[seen, 0]).astype(np.int64), 0, cam.width - 1)
        v = np.clip(np.rint(uv[seen, 1]).astype(np.int64), 0, cam.height - 1)
        inside[seen] &= mask[v, u]
    return inside.reshape([len(a) for a in axes])


def _paper_cg_frame(capture: Path | None, frame: int):
    if capture is not None:
        cap = load_capture(capture)
        frame_id = cap.frames[frame]
        cameras = list(cap.cameras)
        images = [cap.image(cam.name, frame_id) for cam in cameras]
        return cameras, images, [cap.mask(cam.name, frame_id) for cam in cameras]
    scene = make_paper_cg()
    views = BodyRenderer(scene.body).render(
        scene.poses[frame], scene.cameras, Lighting(), np.random.default_rng(0)
    )
    return scene.cameras, [rgb for rgb, _ in views], [mask for _, mask in views]


# ---------------------------------------------------------------------------- quality
def quality(capture: Path, voxel: float, frames: str, render: bool) -> dict:
    """Per frame: hull, refined mesh and the paper's model against the analytic surface."""
    cap = load_capture(capture)
    scene = make_paper_cg()
    rng = np.random.default_rng(0)
    cameras = list(cap.cameras)
    rows = []
    for frame in select(cap.frames, frames or ":"):
        t = cap.frames.index(frame)
        images = [cap.image(cam.name, frame) for cam in cameras]
        masks = [cap.mask(cam.name, frame) for cam in cameras]
        hull = visual_hull(cameras, masks, HullOptions(voxel=voxel))
        record: dict = {}
        with measured(record, "refine"):
            refined = refine(hull, cameras, images)
        truth = read_ply(capture / "ground_truth" / "meshes" / f"{frame}.ply")
        surface = sample_surface(truth, 0.005, rng)
        meshes = {"hull": hull.mesh, "refined": refined.mesh, "paper": _paper_model(hull, refined)}
        row = {"frame": frame, "refine_seconds": record["refine"]["seconds"]}
        row["carved_voxels"] = int(refined.carved.sum())
        for name, mesh in meshes.items():
            signed = scene.body.signed_distance(mesh.vertices, scene.poses[t])
            zncc = mesh_photo_consistency(mesh, cameras, images).zncc
            row[name] = _scores(mesh, np.abs(signed), zncc, surface)
        rows.append(row)
        _print_row(row)
        if render and t == 7:
            _render_paper_cg(meshes["hull"], meshes["refined"], cameras, images)
    return {"capture": str(capture), "voxel": voxel, "frames": rows}


def sweep(capture: Path, voxel: float, frames: list[int]) -> dict:
    """Accuracy and completeness of the refined mesh per option variant and frame."""
    cap = load_capture(capture)
    scene = make_paper_cg()
    rng = np.random.default_rng(0)
    cameras = list(cap.cameras)
    rows = []
    for t in frames:
        frame = cap.frames[t]
        images = [cap.image(cam.name, frame) for cam in cameras]
        hull = visual_hull(
            cameras, [cap.mask(cam.name, frame) for cam in cameras], HullOptions(voxel=voxel)
        )
        surface = sample_surface(
            read_ply(capture / "ground_truth" / "meshes" / f"{frame}.ply"), 0.005, rng
        )
        for name, options in VARIANTS.items():
            mesh = refine(hull, cameras, images, options).mesh
            error = np.abs(scene.body.signed_distance(mesh.vertices, scene.poses[t]))
            complete = float(np.mean(distance_to_mesh(mesh, surface) < COMPLETE_WITHIN))
            row = {"frame": frame, "variant": name, "mean_cm": round(100 * float(error.mean()), 3)}
            row |= {"p90_cm": round(100 * float(np.percentile(error, 90)), 3)}
            row |= {"complete": round(complete, 4)}
            rows.append(row)
            print(row, flush=True)
    return {"capture": str(capture), "voxel": voxel, "rows": rows}


def zncc_options(capture: Path, voxel: float, frames: list[int]) -> dict:
    """ZNCC as a detector of bad surface on hull and refined mesh, per ``ZNCC_VARIANTS``."""
    cap = load_capture(capture)
    scene = make_paper_cg()
    cameras = list(cap.cameras)
    rows = []
    for t in frames:
        frame = cap.frames[t]
        images = [cap.image(cam.name, frame) for cam in cameras]
        masks = [cap.mask(cam.name, frame) for cam in cameras]
        hull = visual_hull(cameras, masks, HullOptions(voxel=voxel))
        meshes = {"hull": hull.mesh, "refined": refine(hull, cameras, images).mesh}
        for mesh_name, mesh in meshes.items():
            bad = np.abs(scene.body.signed_distance(mesh.vertices, scene.poses[t])) > UNRELIABLE
            for name, (visibility, zncc_options) in ZNCC_VARIANTS.items():
                pc = mesh_photo_consistency(mesh, cameras, images, visibility, zncc_options)
                seen = pc.n_views >= 2
                row = {"frame": frame, "mesh": mesh_name, "variant": name}
                row |= {"auc": round(roc_auc(bad, -pc.zncc), 4)}
                row |= {"median_zncc_reliable": round(float(np.median(pc.zncc[~bad])), 4)}
                row |= {"unseen_reliable": round(float(np.mean(~seen[~bad])), 4)}
                row |= {"unseen_unreliable": round(float(np.mean(~seen[bad])), 4)}
                row |= {"auc_seen": round(roc_auc(bad[seen], -pc.zncc[seen]), 4)}
                rows.append(row)
                print(row, flush=True)
    return {"capture": str(capture), "voxel": voxel, "rows": rows}


def _indices(text: str) -> list[int]:
    return [int(t) for t in text.split(",")]


def _paper_model(hull, refined) -> Mesh:
    """The paper's cut on the same band and costs: the hull surface costs the voxel's rho."""
    carved = cut_band(refined.band, refined.costs.cost, refined.balloon)
    field = refined_field(hull.volume, refined.band, carved, RefineOptions().smoothing)
    return Volume(refined.band.grid, field).mesh()


def _scores(mesh: Mesh, error: np.ndarray, zncc: np.ndarray, surface: np.ndarray) -> dict:
    bad = error > UNRELIABLE
    return {
        "mean_cm": round(100 * float(error.mean()), 3),
        "p90_cm": round(100 * float(np.percentile(error, 90)), 3),
        "complete": round(float(np.mean(distance_to_mesh(mesh, surface) < COMPLETE_WITHIN)), 4),
        "vertices": mesh.n_vertices,
        "unreliable_share": round(float(bad.mean()), 4),
        "auc": round(roc_auc(bad, -zncc), 4) if 0 < bad.sum() < len(bad) else None,
        "median_zncc_reliable": round(float(np.median(zncc[~bad])), 4),
    }


def roc_auc(label: np.ndarray, score: np.ndarray) -> float:
    """Area under the ROC curve of ``score`` for the boolean ``label`` (ties count half)."""
    ranks = rankdata(score)
    positives = int(label.sum())
    negatives = len(label) - positives
    return float((ranks[label].sum() - positives * (positives + 1) / 2) / (positives * negatives))


def _print_row(row: dict) -> None:
    cells = [row["frame"]]
    for name in ("hull", "refined", "paper"):
        r = row[name]
        auc = "-" if r["auc"] is None else f"{r['auc']:.3f}"
        cells += [
            f"{name} {r['mean_cm']:.2f}/{r['p90_cm']:.2f} cm {r['complete']:.3f}",
            f"AUC {auc} med {r['median_zncc_reliable']:.3f}",
        ]
    print(" | ".join(cells) + f" | {row['refine_seconds']:.1f} s", flush=True)


def _render_paper_cg(hull: Mesh, refined: Mesh, cameras, images) -> None:
    centre = hull.vertices.mean(axis=0)
    K = np.array([[850.0, 0, 255.5], [0, 850, 191.5], [0, 0, 1]])
    top = look_at("top", centre + [0.0, -2.0, 3.2], centre, K, 512, 384)
    _save_zncc_renderings("refine-paper-cg-t7.png", [hull, refined], cameras, images, top, 1.0)


# ---------------------------------------------------------------------------- middlebury
def middlebury(data: Path) -> dict:
    """IoU against the silhouettes and mean ZNCC of hull and refined mesh, both rings."""
    results = {}
    for name in RINGS:
        ring = load_middlebury(data / name)
        record: dict = {}
        with measured(record, "hull"):
            hull = visual_hull(ring.cameras, ring.silhouettes)
        with measured(record, "refine"):
            refined = refine(hull, ring.cameras, ring.images)
        thin = refine(hull, ring.cameras, ring.images, RefineOptions(thin_parts=True))
        row = {"voxel_m": hull.volume.grid.voxel, "timings": record}
        row["band_voxels"] = len(refined.band)
        row["carved_voxels"] = int(refined.carved.sum())
        meshes = {"hull": hull.mesh, "refined": refined.mesh, "thin_parts": thin.mesh}
        for label, mesh in meshes.items():
            iou = reprojection_iou(mesh, ring.cameras, ring.silhouettes)
            pc = mesh_photo_consistency(mesh, ring.cameras, ring.images)
            seen = pc.n_views >= 2
            row[label] = {
                "vertices": mesh.n_vertices,
                "iou_mean": round(float(iou.mean()), 4),
                "iou_min": round(float(iou.min()), 4),
                "zncc_mean": round(float(pc.zncc.mean()), 4),
                "zncc_mean_seen": round(float(pc.zncc[seen].mean()), 4),
                "seen_share": round(float(seen.mean()), 4),
            }
        results[name] = row
        print(f"{name}: voxel {1000 * row['voxel_m']:.2f} mm, {record['refine']['seconds']:.1f} s")
        for label in meshes:
            print(f"  {label:10s} {row[label]}", flush=True)
        _save_zncc_renderings(
            f"refine-{name[: -len('SparseRing')]}.png",
            list(meshes.values()),
            ring.cameras,
            ring.images,
            ring.cameras[1],
            0.5,
        )
    return results


# ---------------------------------------------------------------------------- renderings
def _save_zncc_renderings(filename, meshes, cameras, images, view, scale) -> None:
    """Side by side renderings of ``meshes`` from ``view``, coloured by ZNCC, into docs/img/."""
    panels = []
    for mesh in meshes:
        pc = mesh_photo_consistency(mesh, cameras, images)
        panels.append(render_coloured(mesh, zncc_colours(pc.zncc, pc.n_views), view, scale))
    IMAGES.mkdir(parents=True, exist_ok=True)
    path = IMAGES / filename
    cv2.imwrite(str(path), np.hstack(panels)[:, :, ::-1], [cv2.IMWRITE_PNG_COMPRESSION, 9])
    print(f"  rendering {path.relative_to(ROOT)}")


def zncc_colours(zncc: np.ndarray, n_views: np.ndarray) -> np.ndarray:
    """``(N, 3)`` RGB in [0, 1]: red at ZNCC <= 0 to blue at 1; grey where fewer than two
    cameras see the vertex."""
    t = np.clip(zncc, 0, 1)[:, None]
    colours = (1 - t) * np.array([0.85, 0.15, 0.1]) + t * np.array([0.1, 0.3, 0.9])
    colours[n_views < 2] = 0.6
    return colours


def render_coloured(mesh: Mesh, colours: np.ndarray, camera, scale: float = 1.0) -> np.ndarray:
    """``(H, W, 3) uint8``: ``mesh`` ray-cast from ``camera``, vertex colours interpolated and
    shaded by the angle of view, white background; ``scale`` resizes the image."""
    width, height = round(camera.width * scale), round(camera.height * scale)
    v, u = np.mgrid[0:height, 0:width]
    pixels = (np.stack([u.ravel(), v.ravel()], axis=1) + 0.5) / scale - 0.5
    directions = camera.pixel_rays(pixels.astype(np.float64))
    rays = np.hstack([np.broadcast_to(camera.centre, directions.shape), directions])
    answer = raycasting_scene(mesh).cast_rays(o3d.core.Tensor(rays.astype(np.float32)))
    hit = np.isfinite(answer["t_hit"].numpy())
    faces = mesh.faces[answer["primitive_ids"].numpy()[hit]]
    uv = answer["primitive_uvs"].numpy()[hit]
    barycentric = np.stack([1 - uv[:, 0] - uv[:, 1], uv[:, 0], uv[:, 1]], axis=1)
    colour = np.einsum("nk,nkc->nc", barycentric, colours[faces])
    normals = answer["primitive_normals"].numpy()[hit]
    shade = 0.35 + 0.65 * np.abs(np.einsum("ij,ij->i", normals, directions[hit]))
    image = np.ones((height * width, 3))
    image[hit] = colour * shade[:, None]
    return (np.clip(image, 0, 1).reshape(height, width, 3) * 255).astype(np.uint8)
