"""Seconds per frame of ``full`` tracking at 1 cm, and where the time goes.

Both runs track the same frames in the same process: once with the batched Open3D KD-tree search
the tracker uses (``open3d.core.nns.NearestNeighborSearch``, one call per point set), once with a
per-point ``open3d.geometry.KDTreeFlann.search_knn_vector_3d`` loop in Python. Each frame's time is
split into search (KD-tree builds and queries, rho_c included), Jacobian (normal equations) and
solve (damped steps and trial energies)::

    python -m bench track_speed [--scene paper-cg] [--frames 8] [--edge 0.01]
    python -m bench track_speed --capture CAPTURE --meshes OUT/meshes   # recon's meshes
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np
import open3d as o3d

from bench.common import save
from bench.track_accuracy import given_sequence, synthetic_sequence
from data_tools.capture.selection import parse_resolution
from data_tools.synth.observe import Degradation
from data_tools.track.observations import model_from_mesh, observation_from_mesh
from tracking.tracker import Tracker, TrackOptions

STAGES = ("normals", "search", "jacobian", "solve")


class FlannLoopIndex:
    """The baseline: a legacy KD-tree queried one point at a time from Python."""

    def __init__(self, points: np.ndarray):
        cloud = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(points))
        self._tree = o3d.geometry.KDTreeFlann(cloud)
        self._points = np.asarray(points)

    def nearest(self, queries: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        index = np.empty(len(queries), dtype=np.int64)
        for i, q in enumerate(queries):
            _, found, _ = self._tree.search_knn_vector_3d(q, 1)
            index[i] = found[0]
        return index, np.linalg.norm(self._points[index] - queries, axis=1)


def run(skeleton, meshes, truth, index) -> dict:
    options = TrackOptions(method="full")
    tracker = Tracker(model_from_mesh(skeleton, meshes[0]), options, **index)
    frames = []
    for i, mesh in enumerate(meshes):
        observation = observation_from_mesh(mesh, Path(f"frame {i}"), options)
        cpu = time.process_time()
        result = tracker.step(observation)
        frames.append(
            {
                "seconds": result.seconds,
                "cpu_seconds": time.process_time() - cpu,
                "iterations": result.iterations,
                "error_m": float(np.linalg.norm(result.joints - truth[i], axis=1).mean()),
                **{stage: result.timings.get(stage, 0.0) for stage in STAGES},
            }
        )
    tracked = frames[1:]  # frame 0 is the model's own frame
    total = sum(f["seconds"] for f in tracked)
    return {
        "median_seconds": float(np.median([f["seconds"] for f in tracked])),
        "median_cpu_seconds": float(np.median([f["cpu_seconds"] for f in tracked])),
        "median_iterations": float(np.median([f["iterations"] for f in tracked])),
        "max_error_m": max(f["error_m"] for f in frames),
        "shares": {s: sum(f[s] for f in tracked) / total for s in STAGES},
        "model_vertices": len(tracker.model.vertices),
        "observed_vertices": int(np.median([m.n_vertices for m in meshes])),
        "frames": frames,
    }


def main(argv: list[str]) -> None:
    p = argparse.ArgumentParser(prog="python -m bench track_speed", description=__doc__)
    p.add_argument("--scene", choices=["paper-cg", "humanoid"], default="paper-cg")
    p.add_argument("--frames", type=int, default=8, help="first N frames (8)")
    p.add_argument("--edge", type=float, default=0.01, help="mesh edge, metres (0.01)")
    p.add_argument("--clean", action="store_true", help="true surface instead of degraded")
    p.add_argument("--capture", type=Path, help="track given meshes against this capture's truth")
    p.add_argument("--meshes", type=Path, help="with --capture: the folder of <frame>.ply")
    args = p.parse_args(argv)
    if args.capture:
        skeleton, truth, meshes, _, _ = given_sequence(args.capture, args.meshes, False)
        meshes, truth = meshes[: args.frames], truth[: args.frames]
        args.scene = args.capture.name
    else:
        skeleton, truth, meshes, _ = synthetic_sequence(
            args.scene,
            args.edge,
            parse_resolution("160x120"),
            None if args.clean else Degradation(),
            frames=args.frames,
        )
    results = {
        "batched": run(skeleton, meshes, truth, {}),
        "flann_loop": run(skeleton, meshes, truth, {"index": FlannLoopIndex}),
    }
    batched, loop = results["batched"], results["flann_loop"]
    print(
        f"{args.scene}, {len(meshes) - 1} tracked frames, model {batched['model_vertices']} "
        f"vertices, observed ~{batched['observed_vertices']}, method full"
    )
    for name, r in results.items():
        shares = ", ".join(f"{s} {100 * r['shares'][s]:.0f}%" for s in STAGES)
        print(
            f"  {name:<10} median {r['median_seconds']:.3f} s/frame "
            f"(cpu {r['median_cpu_seconds']:.3f} s), {r['median_iterations']:.0f} iterations, "
            "max error "
            f"{100 * r['max_error_m']:.2f} cm; {shares}"
        )
    ratio = loop["median_seconds"] / batched["median_seconds"]
    print(f"  per-point loop / batched: {ratio:.1f}x the time per frame")
    results["ratio_loop_to_batched"] = ratio
    print(f"saved {save(f'track_speed_{args.scene}', results)}")
