"""Capsules (a segment swept by a sphere): meshes, distances, and the gap between two of them."""

from __future__ import annotations

import numpy as np


def capsule_mesh(
    a: np.ndarray, b: np.ndarray, radius: float, edge: float
) -> tuple[np.ndarray, np.ndarray]:
    """Watertight triangle mesh of the capsule around segment ``a``-``b``.

    Args:
        a, b: ``(3,)`` segment end points, metres.
        radius: capsule radius, metres.
        edge: target triangle edge length, metres.

    Returns:
        ``vertices`` ``(N, 3) float64`` and ``faces`` ``(F, 3) int64``, counter-clockwise seen
        from outside.
    """
    a, b = np.asarray(a, dtype=np.float64), np.asarray(b, dtype=np.float64)
    length = float(np.linalg.norm(b - a))
    n_around = max(8, int(np.ceil(2 * np.pi * radius / edge)))
    n_cap = max(2, int(np.ceil(0.5 * np.pi * radius / edge)))
    n_side = max(1, int(np.ceil(length / edge)))
    # Profile from the bottom pole to the top pole: (distance from the axis, height).
    cap = np.linspace(0.0, 0.5 * np.pi, n_cap + 1)
    profile = np.concatenate(
        [
            np.stack([radius * np.sin(cap), -radius * np.cos(cap)], axis=1),
            np.stack(
                [np.full(n_side - 1, radius), np.linspace(0, length, n_side + 1)[1:-1]], axis=1
            ),
            np.stack([radius * np.cos(cap), length + radius * np.sin(cap)], axis=1),
        ]
    )
    rings = profile[1:-1]
    phi = 2 * np.pi * np.arange(n_around) / n_around
    ring_pts = np.stack(
        [
            rings[:, None, 0] * np.cos(phi),
            rings[:, None, 0] * np.sin(phi),
            np.broadcast_to(rings[:, None, 1], (len(rings), n_around)),
        ],
        axis=-1,
    ).reshape(-1, 3)
    local = np.vstack([[0, 0, -radius], ring_pts, [0, 0, length + radius]])
    faces = _revolution_faces(len(rings), n_around)
    return local @ _frame(b - a).T + a, faces


def _revolution_faces(n_rings: int, n_around: int) -> np.ndarray:
    top = 1 + n_rings * n_around
    j = np.arange(n_around)
    k = (j + 1) % n_around
    faces = [np.stack([np.zeros(n_around, int), 1 + k, 1 + j], axis=1)]
    for r in range(n_rings - 1):
        lo, hi = 1 + r * n_around, 1 + (r + 1) * n_around
        faces += [
            np.stack([lo + j, lo + k, hi + k], axis=1),
            np.stack([lo + j, hi + k, hi + j], axis=1),
        ]
    last = 1 + (n_rings - 1) * n_around
    faces.append(np.stack([np.full(n_around, top), last + j, last + k], axis=1))
    return np.vstack(faces).astype(np.int64)


def _frame(direction: np.ndarray) -> np.ndarray:
    """A rotation whose third column is the unit ``direction``."""
    z = direction / np.linalg.norm(direction)
    helper = np.array([1.0, 0, 0]) if abs(z[0]) < 0.9 else np.array([0, 1.0, 0])
    x = np.cross(helper, z)
    x /= np.linalg.norm(x)
    return np.stack([x, np.cross(z, x), z], axis=1)


def nearest_on_segment(points: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """The nearest point ``(N, 3)`` of segment ``a``-``b`` to each of ``points`` ``(N, 3)``."""
    ab = b - a
    s = np.clip((points - a) @ ab / max(float(ab @ ab), 1e-300), 0.0, 1.0)
    return a + s[:, None] * ab


def segment_distance(points: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Distance ``(N,)`` from ``points`` ``(N, 3)`` to the segment ``a``-``b``."""
    return np.linalg.norm(points - nearest_on_segment(points, a, b), axis=1)


def segments_distance(a0, a1, b0, b1, samples: int = 4001) -> float:
    """Smallest distance between segments ``a0``-``a1`` and ``b0``-``b1`` (metres).

    Dense sampling of one segment against the exact point-segment distance: error well under a
    micrometre for metre-long segments, and no special cases for parallel segments.
    """
    s = np.linspace(0.0, 1.0, samples)[:, None]
    points = np.asarray(a0) + s * (np.asarray(a1) - np.asarray(a0))
    return float(segment_distance(points, np.asarray(b0), np.asarray(b1)).min())


def segment_distances(points: np.ndarray, segments: np.ndarray) -> np.ndarray:
    """``(N, B)`` Euclidean distance (metres) from points ``(N, 3)`` to segments ``(B, 2, 3)``.

    Expanded into matrix products (``|x - a - s ab|^2`` with ``s`` the clipped projection), so
    that no ``(N, B, 3)`` temporaries are needed.
    """
    a, ab = segments[:, 0], segments[:, 1] - segments[:, 0]
    length2 = np.einsum("bi,bi->b", ab, ab)
    along = points @ ab.T - np.einsum("bi,bi->b", a, ab)  # (x - a) . ab
    s = np.clip(along / length2, 0.0, 1.0)
    to_a = np.einsum("ni,ni->n", points, points)[:, None] - 2 * points @ a.T
    to_a += np.einsum("bi,bi->b", a, a)  # |x - a|^2
    squared = to_a - 2 * s * along + s * s * length2
    return np.sqrt(np.maximum(squared, 0.0))


def line_segment_distances(
    origins: np.ndarray, directions: np.ndarray, a: np.ndarray, b: np.ndarray
) -> np.ndarray:
    """Distance ``(N,)`` (metres) from each line ``origins + t directions`` (``(N, 3)``, unit
    directions) to its segment ``a``-``b`` (``(N, 3)`` each, or ``(3,)``): the point-segment
    distance in the plane normal to the line, where the line is one point."""
    along = np.asarray(directions, dtype=np.float64)

    def flat(v):
        return v - np.einsum("ij,ij->i", v, along)[:, None] * along

    w, u = flat(origins - a), flat(np.broadcast_to(b - a, along.shape))
    s = np.einsum("ij,ij->i", w, u) / np.maximum(np.einsum("ij,ij->i", u, u), 1e-300)
    return np.linalg.norm(w - np.clip(s, 0.0, 1.0)[:, None] * u, axis=1)
