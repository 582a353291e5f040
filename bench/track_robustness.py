"""``full`` under degraded observations (docs/robustness.md).

Given a capture with ground truth and its meshes (recon's), four perturbations of the
observations, each tracked from the intact first frame: (a) ``drop``: a share of each frame's
vertices removed at random; (b) ``noise``: Gaussian noise on every observed vertex (normals
recomputed from the noisy faces); (c) ``jump``: the whole subject (meshes and truth) moved by a
fixed offset from one frame on; (d) ``missing``: one frame's mesh absent (the previous pose is
carried forward, so that frame's error is the subject's motion since the previous frame)::

    python -m bench track_robustness --capture CAPTURE --meshes OUT/meshes
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from bench.common import save
from bench.track_accuracy import given_sequence, table, track_errors
from recon.mesh import Mesh
from tracking.tracker import TrackOptions


def dropped(mesh: Mesh, share: float, rng: np.random.Generator) -> Mesh:
    """``mesh`` without a random ``share`` of its vertices (and the faces that used them)."""
    keep = rng.random(mesh.n_vertices) >= share
    remap = np.cumsum(keep) - 1
    faces = remap[mesh.faces[keep[mesh.faces].all(axis=1)]]
    attributes = {key: value[keep] for key, value in mesh.attributes.items()}
    return Mesh(mesh.vertices[keep], faces, mesh.normals[keep], attributes)


def noisy(mesh: Mesh, sigma: float, rng: np.random.Generator) -> Mesh:
    """``mesh`` with ``N(0, sigma^2)`` (metres, per axis) added to each vertex, normals redone."""
    vertices = mesh.vertices + rng.normal(0.0, sigma, mesh.vertices.shape)
    return Mesh(vertices, mesh.faces, None, mesh.attributes).with_vertex_normals()


def shifted(mesh: Mesh, offset: np.ndarray) -> Mesh:
    return Mesh(mesh.vertices + offset, mesh.faces, mesh.normals, mesh.attributes)


def perturbed(
    case: str, meshes: list[Mesh], truth: np.ndarray, args, rng: np.random.Generator
) -> tuple[list[Mesh | None], np.ndarray]:
    """The observations and the truth of one case; frame 0 (the model's) is left intact."""
    at = args.at
    first, rest = meshes[:1], meshes[1:]
    if case == "drop":
        return first + [dropped(m, args.drop, rng) for m in rest], truth
    if case == "noise":
        return first + [noisy(m, args.noise, rng) for m in rest], truth
    if case == "jump":
        offset = np.array([args.jump, 0.0, 0.0])
        moved = [shifted(m, offset) if t >= at else m for t, m in enumerate(meshes)]
        return moved, truth + offset * (np.arange(len(truth)) >= at)[:, None, None]
    if case == "missing":
        return [None if t == at else m for t, m in enumerate(meshes)], truth
    return meshes, truth


CASES = ("none", "drop", "noise", "jump", "missing")


def main(argv: list[str]) -> None:
    p = argparse.ArgumentParser(prog="python -m bench track_robustness", description=__doc__)
    p.add_argument("--capture", type=Path, required=True)
    p.add_argument("--meshes", type=Path, required=True)
    p.add_argument("--method", default="full")
    p.add_argument("--cases", default=",".join(CASES))
    p.add_argument("--drop", type=float, default=0.2, help="share of vertices removed (0.2)")
    p.add_argument("--noise", type=float, default=0.01, help="noise sigma, metres (0.01)")
    p.add_argument("--jump", type=float, default=0.1, help="jump along x, metres (0.1)")
    p.add_argument("--at", type=int, help="frame index of the jump / missing mesh (middle)")
    p.add_argument("--seed", type=int, default=0)
    args = p.parse_args(argv)
    skeleton, truth, meshes, notes, _ = given_sequence(args.capture, args.meshes, False)
    if args.at is None:
        args.at = len(meshes) // 2
    options = TrackOptions(method=args.method)
    results = {}
    for case in args.cases.split(","):
        observed, true = perturbed(case, meshes, truth, args, np.random.default_rng(args.seed))
        results[case] = track_errors(skeleton, observed, true, options)
    at = args.at
    print(
        f"{args.meshes}, method {args.method}: mean joint error per frame (cm); drop "
        f"{args.drop:g}, noise {100 * args.noise:g} cm, jump {100 * args.jump:g} cm and "
        f"missing mesh at t{at}"
    )
    print(table(results, notes))
    settings = vars(args) | {"capture": str(args.capture), "meshes": str(args.meshes)}
    path = save(f"track_robustness_{args.method}", {"args": settings, "results": results})
    print(f"saved {path}")
