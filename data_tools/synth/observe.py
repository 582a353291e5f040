"""Ground-truth surfaces made to look like reconstructions, to test a tracker on known defects.

A visual-hull-based reconstruction differs from the true surface in the ways docs/method.md
describes:

- **phantom volume**: space outside the body that lies inside every silhouette stays filled.
  Its outer boundary becomes surface that no camera pair sees (ZNCC -1), and the true surface
  under it is hidden;
- **contact**: where two parts touch, the narrow gap between them is not carved: the true surface
  in the gap is missing, and the hull bridges the gap with surface that is not the body's. Its
  ZNCC is uncertain (cameras see it, against the textures of both parts), so it gets a middling
  value;
- the rest is true surface with noise and a ZNCC that is high but not perfect.

:func:`degrade` builds such a mesh for one frame from the true surface, the body (analytic
distances) and the silhouettes.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from data_tools.synth.body import CapsuleBody, Pose
from data_tools.synth.measure import body_grid, inside_silhouettes
from recon.camera import Camera
from recon.mesh import Mesh

_NEIGHBOURS = np.array(
    [[1, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0], [0, 0, 1], [0, 0, -1]], dtype=np.float64
)


@dataclass(frozen=True)
class Degradation:
    """What :func:`degrade` does to a true surface.

    Attributes:
        phantom: add the visual hull's phantom surface (ZNCC -1) and hide the surface under it.
        contact_cut: cut away the true surface closer than this (metres) to a part it is not
            joined to; 0 keeps it.
        bridge: fill the space closer than this (metres) to two parts that are not joined (the
            uncarved gap) and add its boundary as surface; 0 adds none.
        bridge_zncc: mean and standard deviation of the ZNCC of that bridge surface.
        noise: standard deviation (metres) of the Gaussian noise on vertex positions.
        zncc: mean and standard deviation of the ZNCC of true surface (clipped to [-1, 1]).
        step: grid step (metres) on which the phantom is found.
        margin: space nearer than this (metres) to the body is not phantom (as in
            :func:`data_tools.synth.measure.phantom_volume`).
    """

    phantom: bool = True
    contact_cut: float = 0.02
    bridge: float = 0.03
    bridge_zncc: tuple[float, float] = (0.4, 0.2)
    noise: float = 0.002
    zncc: tuple[float, float] = (0.8, 0.1)
    step: float = 0.01
    margin: float = 0.02


def degrade(
    surface: Mesh,
    body: CapsuleBody,
    pose: Pose,
    cameras: list[Camera],
    masks: list[np.ndarray],
    degradation: Degradation,
    rng: np.random.Generator,
) -> Mesh:
    """The true ``surface`` of ``body`` at ``pose`` as a reconstruction would see it.

    Returns a mesh with a ``zncc`` attribute and ``part`` (the true bone, -1 on phantom
    surface); phantom vertices belong to no face.
    """
    keep = np.ones(surface.n_vertices, dtype=bool)
    if degradation.contact_cut > 0:
        keep &= _contact_distance(body, pose, surface) >= degradation.contact_cut
    extra = [(np.zeros((0, 3)), np.zeros((0, 3)), np.zeros(0))]
    if degradation.phantom:
        points, normals = phantom_surface(body, pose, cameras, masks, degradation)
        extra.append((points, normals, np.full(len(points), -1.0)))
        keep &= ~_hidden(surface, body, pose, cameras, masks, degradation)
    if degradation.bridge > 0:
        points, normals = bridge_surface(body, pose, degradation)
        extra.append((points, normals, _zncc(rng, degradation.bridge_zncc, len(points))))
    true = surface.submesh(keep[surface.faces].all(axis=1))
    noisy = true.vertices + rng.normal(scale=degradation.noise, size=true.vertices.shape)
    points, normals, zncc = (np.concatenate(column) for column in zip(*extra))
    return Mesh(
        np.vstack([noisy, points]),
        true.faces,
        np.vstack([true.normals, normals]),
        {
            "zncc": np.concatenate([_zncc(rng, degradation.zncc, true.n_vertices), zncc]).astype(
                np.float32
            ),
            "part": np.concatenate([true.attributes["part"], np.full(len(points), -1)]).astype(
                np.int32
            ),
        },
    )


def _zncc(rng: np.random.Generator, distribution: tuple[float, float], n: int) -> np.ndarray:
    mean, sd = distribution
    return np.clip(rng.normal(mean, sd, n), -1.0, 1.0)


def phantom_surface(
    body: CapsuleBody,
    pose: Pose,
    cameras: list[Camera],
    masks: list[np.ndarray],
    degradation: Degradation,
) -> tuple[np.ndarray, np.ndarray]:
    """Points ``(P, 3)`` and outward normals ``(P, 3)`` on the visual hull's phantom volume.

    On a grid of ``step``: the phantom cells (inside every silhouette, farther than ``margin``
    from the body) that have a neighbour outside the visual hull; the normal points to those
    neighbours.
    """
    step, margin = degradation.step, degradation.margin
    points = body_grid(body, pose, step)
    points = points[inside_silhouettes(points, cameras, masks)]
    points = points[body.signed_distance(points, pose) > margin]
    if len(points) == 0:
        return np.zeros((0, 3)), np.zeros((0, 3))
    outward = np.zeros_like(points)
    for offset in _NEIGHBOURS:
        outside = ~inside_silhouettes(points + step * offset, cameras, masks)
        outward[outside] += offset
    length = np.linalg.norm(outward, axis=1)
    on_surface = length > 0
    return points[on_surface], outward[on_surface] / length[on_surface, None]


def bridge_surface(
    body: CapsuleBody, pose: Pose, degradation: Degradation
) -> tuple[np.ndarray, np.ndarray]:
    """Points ``(P, 3)`` and normals on the boundary of the uncarved gaps between parts.

    On a grid of ``step`` around each pair of parts that are not joined: the cells outside the
    body within ``bridge`` of both parts, that have a neighbour outside that set and outside
    the body.
    """
    step, width = degradation.step, degradation.bridge
    joined = _joined(body)
    found = [(np.zeros((0, 3)), np.zeros((0, 3)))]
    segments = body.posed_segments(pose)
    for a, b in zip(*np.nonzero(np.triu(~joined))):
        reach = body.radii[[a, b]] + width
        lo = np.maximum(segments[a].min(axis=0) - reach[0], segments[b].min(axis=0) - reach[1])
        hi = np.minimum(segments[a].max(axis=0) + reach[0], segments[b].max(axis=0) + reach[1])
        if np.any(hi <= lo):
            continue
        axes = [np.arange(x, y, step) for x, y in zip(lo, hi)]
        grid = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)

        def in_gap(points, a=a, b=b):
            d = body.part_distances(points, pose)
            return (d[:, a] < width) & (d[:, b] < width) & (d.min(axis=1) > 0)

        cells = grid[in_gap(grid)]
        outward = np.zeros_like(cells)
        for offset in _NEIGHBOURS:
            probe = cells + step * offset
            open_air = ~in_gap(probe) & (body.signed_distance(probe, pose) > 0)
            outward[open_air] += offset
        length = np.linalg.norm(outward, axis=1)
        edge = length > 0
        found.append((cells[edge], outward[edge] / length[edge, None]))
    points, normals = zip(*found)
    return np.vstack(points), np.vstack(normals)


def _joined(body: CapsuleBody) -> np.ndarray:
    """``(B, B) bool``: bones that share a joint (each bone with itself included)."""
    bones = body.skeleton.bones
    return (bones[:, None, :, None] == bones[None, :, None, :]).any(axis=(2, 3))


def _contact_distance(body: CapsuleBody, pose: Pose, surface: Mesh) -> np.ndarray:
    """``(N,)`` distance (metres) from each vertex to the nearest part not joined to its own."""
    distances = body.part_distances(surface.vertices, pose)
    return np.where(_joined(body)[surface.attributes["part"]], np.inf, distances).min(axis=1)


def _hidden(
    surface: Mesh,
    body: CapsuleBody,
    pose: Pose,
    cameras: list[Camera],
    masks: list[np.ndarray],
    degradation: Degradation,
) -> np.ndarray:
    """``(N,) bool``: vertices whose outside, just beyond ``margin``, is phantom volume."""
    probe = surface.vertices + (degradation.margin + degradation.step) * surface.normals
    inside = inside_silhouettes(probe, cameras, masks)
    return inside & (body.signed_distance(probe, pose) > degradation.margin)
