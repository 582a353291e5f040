"""Joint position error per frame of the tracker's four methods (docs/tracking.md).

Synthetic mode (default): the scene's true surface at each frame, re-meshed at about ``--edge``
(a slightly different edge per frame, so that model and observation are sampled differently, as
with real reconstructions) and degraded like a visual-hull reconstruction
(:mod:`data_tools.synth.observe`: phantom volume from the silhouettes with ZNCC -1 and the surface
under it hidden, contact regions cut away, noise, ZNCC ~ N(0.8, 0.1) on true surface)::

    python -m bench track_accuracy --scene paper-cg
    python -m bench track_accuracy --scene humanoid --clean     # no degradation

Given meshes (e.g. recon's), against the capture's ground truth; ``--zncc`` (re)computes each
vertex's ZNCC from the capture's images with recon's photo-consistency (e.g. for the true
meshes)::

    python -m bench track_accuracy --capture CAPTURE --meshes OUT/meshes
    python -m bench track_accuracy --capture CAPTURE --meshes CAPTURE/ground_truth/meshes --zncc
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from bench.common import save
from data_tools.capture.load import load_capture
from data_tools.capture.selection import parse_resolution
from data_tools.files.jsonio import read_json
from data_tools.files.track import read_track
from data_tools.synth.observe import Degradation, degrade
from data_tools.synth.registry import make_scene
from data_tools.synth.render import BodyRenderer, Lighting
from data_tools.track.observations import (
    model_from_mesh,
    observation_from_mesh,
    read_mesh,
    tracked_frames,
)
from recon.mesh import Mesh
from recon.mesh_io import write_ply
from recon.photo_consistency import mesh_photo_consistency
from tracking.gaps import fill_gaps
from tracking.skeleton import Skeleton
from tracking.terms.data import METRICS
from tracking.tracker import METHODS, PREDICTIONS, Tracker, TrackOptions


def synthetic_sequence(
    scene_name: str,
    edge: float,
    resolution,
    degradation: Degradation | None,
    seed: int = 0,
    frames: int | None = None,
) -> tuple[Skeleton, np.ndarray, list[Mesh], dict]:
    """Skeleton at frame 0, true joints ``(T, J, 3)``, one observed mesh per frame, notes
    (the first ``frames`` frames, all by default)."""
    scene = make_scene(scene_name, seed=seed, n_cameras=15, resolution=resolution)
    scene = scene.select(slice(0, frames))
    rng = np.random.default_rng([seed, 7])
    renderer = BodyRenderer(scene.body)
    truth = np.stack([scene.body.joints(pose) for pose in scene.poses])
    meshes = []
    for pose in scene.poses:
        surface = scene.body.surface_mesh(pose, edge * rng.uniform(0.85, 1.0))
        if degradation is None:
            zncc = np.ones(surface.n_vertices, dtype=np.float32)
            meshes.append(Mesh(surface.vertices, surface.faces, surface.normals, {"zncc": zncc}))
            continue
        masks = [mask for _, mask in renderer.render(pose, scene.cameras, Lighting(), rng)]
        meshes.append(degrade(surface, scene.body, pose, scene.cameras, masks, degradation, rng))
    skeleton = scene.body.skeleton
    return Skeleton(skeleton.names, skeleton.parents, truth[0]), truth, meshes, scene.notes


def given_sequence(
    capture_dir: Path, meshes_dir: Path, zncc: bool
) -> tuple[Skeleton, np.ndarray, list[Mesh], dict, list[str]]:
    """A capture's skeleton, true joints ``(T, J, 3)``, the meshes of ``meshes_dir`` (their
    ZNCC recomputed from the images if ``zncc``), the scene's notes and the frame ids."""
    capture = load_capture(capture_dir)
    frames = [
        f for f in tracked_frames(meshes_dir, capture.frames) if (meshes_dir / f"{f}.ply").is_file()
    ]
    meshes = [read_mesh(meshes_dir / f"{f}.ply") for f in frames]
    if zncc:
        meshes = [with_zncc(capture, f, mesh) for f, mesh in zip(frames, meshes)]
    truth_track = read_track(capture_dir / "ground_truth" / "joints.json")
    truth = np.stack([truth_track.positions_of(f) for f in frames])
    return capture.skeleton, truth, meshes, _scene_notes(capture_dir), frames


def with_zncc(capture, frame: str, mesh: Mesh) -> Mesh:
    """``mesh`` with the ZNCC recon computes for its vertices from the frame's images."""
    images = [capture.image(cam.name, frame) for cam in capture.cameras]
    zncc = mesh_photo_consistency(mesh, capture.cameras, images).zncc.astype(np.float32)
    return Mesh(mesh.vertices, mesh.faces, mesh.normals, {**mesh.attributes, "zncc": zncc})


def track_errors(
    skeleton: Skeleton, meshes: list[Mesh | None], truth: np.ndarray, options: TrackOptions
) -> dict:
    """Per frame: mean joint error (metres), status, iterations and seconds. A ``None`` mesh is
    a missing frame (the tracker carries the previous pose forward; it is scored at the pose
    interpolated between its neighbours, as ``mvcap track`` writes it)."""
    tracker = Tracker(model_from_mesh(skeleton, meshes[0]), options)
    for i, mesh in enumerate(meshes):
        if mesh is None:
            tracker.carry("no mesh")
        else:
            tracker.step(observation_from_mesh(mesh, Path(f"frame {i}"), options))
    rows = []
    for result, true in zip(fill_gaps(tracker.space, tracker.results), truth):
        error = float(np.linalg.norm(result.joints - true, axis=1).mean())
        rows.append(
            {
                "error_m": error,
                "status": result.status,
                "iterations": result.iterations,
                "seconds": result.seconds,
            }
        )
    return {"frames": rows, "model_vertices": len(tracker.model.vertices)}


def _scene_notes(capture: Path) -> dict:
    """The synthetic scene's notes (phantom and contact frames), if the capture has them."""
    path = capture / "ground_truth" / "scene.json"
    return read_json(path).get("notes", {}) if path.is_file() else {}


def table(results: dict[str, dict], notes: dict) -> str:
    """Per-frame errors (cm) of each method; ``*`` marks suspect frames, ``-`` missing ones."""
    methods = list(results)
    n = len(next(iter(results.values()))["frames"])
    phantom, contact = set(notes.get("phantom_frames", [])), set(notes.get("contact_frames", []))
    lines = ["frame  " + "".join(f"{m:>10}" for m in methods) + "   notes"]
    for t in range(n):
        cells = []
        for m in methods:
            row = results[m]["frames"][t]
            mark = {"suspect": "*", "missing": "-"}.get(row["status"], " ")
            cells.append(f"{100 * row['error_m']:9.2f}{mark}")
        note = " ".join(x for x, s in (("phantom", phantom), ("contact", contact)) if t in s)
        lines.append(f"t{t:<5} " + "".join(cells) + f"   {note}")
    for label, reduce in (("mean", np.mean), ("max", np.max)):
        cells = [
            f"{100 * reduce([r['error_m'] for r in results[m]['frames']]):9.2f} " for m in methods
        ]
        lines.append(f"{label:<6} " + "".join(cells))
    seconds = [
        f"{np.median([r['seconds'] for r in results[m]['frames'][1:]]):9.2f} " for m in methods
    ]
    lines.append("s/frame" + "".join(seconds) + "   (median wall seconds, shared machine)")
    return "\n".join(lines)


def main(argv: list[str]) -> None:
    p = argparse.ArgumentParser(prog="python -m bench track_accuracy", description=__doc__)
    p.add_argument("--scene", choices=["paper-cg", "humanoid"], default="paper-cg")
    p.add_argument("--edge", type=float, default=0.01, help="mesh edge, metres (0.01)")
    p.add_argument("--mask-resolution", default="160x120", help="silhouettes for the phantom")
    p.add_argument("--clean", action="store_true", help="true surface, ZNCC 1, no defects")
    p.add_argument("--methods", default=",".join(METHODS), help="comma-separated")
    p.add_argument("--metric", choices=METRICS, default=TrackOptions().metric)
    p.add_argument("--predict", choices=PREDICTIONS, default=TrackOptions().prediction)
    p.add_argument("--capture", type=Path, help="track given meshes against this capture's truth")
    p.add_argument("--meshes", type=Path, help="with --capture: the folder of <frame>.ply")
    p.add_argument("--zncc", action="store_true", help="with --capture: ZNCC from the images")
    p.add_argument("--save", type=Path, help="write the synthetic meshes here as <frame>.ply")
    args = p.parse_args(argv)
    if args.capture:
        skeleton, truth, meshes, notes, frames = given_sequence(
            args.capture, args.meshes, args.zncc
        )
        label = f"{args.meshes}{' with ZNCC from images' if args.zncc else ''}"
    else:
        degradation = None if args.clean else Degradation()
        resolution = parse_resolution(args.mask_resolution)
        skeleton, truth, meshes, notes = synthetic_sequence(
            args.scene, args.edge, resolution, degradation
        )
        frames = [f"{t:06d}" for t in range(len(meshes))]
        label = f"{args.scene} {'clean' if args.clean else 'degraded'}, edge {args.edge} m"
    if args.save:
        args.save.mkdir(parents=True, exist_ok=True)
        for frame, mesh in zip(frames, meshes):
            write_ply(args.save / f"{frame}.ply", mesh)
    results = {}
    for method in args.methods.split(","):
        options = TrackOptions(method=method, metric=args.metric, prediction=args.predict)
        results[method] = track_errors(skeleton, meshes, truth, options)
    print(f"{label}: mean joint error per frame (cm), {args.metric}, predict {args.predict}")
    print(table(results, notes))
    if args.capture:
        source = f"{args.capture.name}_{args.meshes.parent.name}{'_zncc' if args.zncc else ''}"
    else:
        source = args.scene + ("_clean" if args.clean else "")
    name = f"track_accuracy_{source}_{args.metric}_{args.predict}"
    path = save(name, {"label": label, "metric": args.metric, "results": results})
    print(f"saved {path}")
