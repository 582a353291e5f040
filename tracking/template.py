"""A body fitted to the skeleton and the first frame's mesh: a capsule per bone, its radius
measured on the mesh, used to label the mesh's vertices, to find where parts touch, and to fill
in the surface the mesh lacks.

A reconstruction of the first frame is incomplete where parts touch (no camera sees between
them) and holds surface that is not the body's (the uncarved gap, phantom volume). Labelled by
the nearest bone *segment*, a fat torso's surface goes to the thin bones beside it; built as it
is, the model's forearm is a half shell glued to the torso by a bridge. Measured on the CMU
motion suite (docs/tracking.md), that model, not the solver, loses the arms.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from checks.numbers import between, check
from tracking.capsules import capsule_mesh, segment_distances
from tracking.errors import TrackingError
from tracking.neighbours import KnnIndex
from tracking.skeleton import Skeleton

_MIN_RADIUS_SHARE = 0.1  # of its length: a bone no vertex of the mesh measures
_START_QUANTILE = 10  # percent
_REFITS = 2
_OUTSIDE_EDGES = 0.25  # how far a capsule may reach out of the mesh: its sampling, not the body
# No surface of a body lies farther than this share of its stature from every bone (a torso's
# radius is about a tenth); a reconstruction's vertex that does is the phantom volume of few
# views (78 % of the first mesh of a CMU window seen by 4 of its 12 cameras lies there, 0 % of
# one seen by 6 or 12: between 20 cm and the quarter stature there is almost nothing).
FAR_REACH = 0.25


@dataclass(frozen=True)
class TemplateOptions:
    """How the first frame's mesh becomes the model.

    Attributes:
        fit: fit the capsules and use them (``False``: the paper's model, every vertex of the
            mesh labelled by its nearest bone segment, kept as it is).
        min_zncc: vertices with a lower ZNCC (-1: seen by fewer than two cameras) are not
            trusted: they measure no radius and are left out of the model (a mesh without
            ZNCC trusts every vertex).
        contact_edges: vertices closer than this many mesh edges to the capsule of a part
            they are not joined to lie where parts touch: left out (their surface is the
            reconstruction's, not the body's).
        fill_edges: a capsule's surface farther than this many edges from every kept vertex
            of its part is missing from the mesh, and is added from the capsule.
        apart_radii: a vertex farther outside its capsule's surface than this many of the
            capsule's radii, plus ``contact_edges`` edges, is not the subject (a chair, the
            floor): left out of the model, and kept as the surroundings, whose points later
            frames do not fit to. One radius outside is twice the radius from the bone's
            axis, where no body surface is (the fitted radius is the median distance of the
            bone's own surface); the edges add the reconstruction's own noise. The same many
            radii bound the vertices that measure a capsule's radius (:func:`fit_body`).
        informative_share: the mesh's ZNCC is used only when at least this share of its
            vertices reach ``min_zncc``. Below it the photo-consistency says nothing about
            this capture (few cameras, wide baselines: 17-26 % on the real 4-camera
            recordings, 78-99 % on the synthetic ones): every vertex is trusted and the
            tracker leaves rho_p out (``SkinBoneModel.zncc_informative``).
    """

    fit: bool = True
    min_zncc: float = 0.3
    contact_edges: float = 2.0
    fill_edges: float = 0.75
    apart_radii: float = 1.0
    informative_share: float = 0.5

    def __post_init__(self):
        edges = between(0, 100)
        check(
            self,
            TrackingError,
            min_zncc=between(-1, 1),
            contact_edges=edges,
            fill_edges=edges,
            apart_radii=edges,
            informative_share=between(0, 1),
        )


@dataclass(frozen=True, eq=False)
class FittedBody:
    """Capsules around a skeleton's bones.

    Attributes:
        segments: ``(B, 2, 3) float64`` the bones' end points, metres.
        radii: ``(B,) float64`` capsule radii, metres.
        joined: ``(B, B) bool``: bones that share a joint (each with itself).
    """

    segments: np.ndarray
    radii: np.ndarray
    joined: np.ndarray

    def surface_distances(self, distances: np.ndarray) -> np.ndarray:
        """``(N, B)`` signed distance to each capsule's surface, from the ``(N, B)``
        distances to the bone segments (negative inside)."""
        return distances - self.radii

    def labels(self, distances: np.ndarray) -> np.ndarray:
        """``(N,) int64``: the bone whose capsule surface each point is nearest to (or most
        inside of)."""
        return np.argmin(np.abs(self.surface_distances(distances)), axis=1)


def joined_bones(skeleton: Skeleton) -> np.ndarray:
    """``(B, B) bool``: bones that share a joint (each bone with itself included)."""
    bones = skeleton.bones
    return (bones[:, None, :, None] == bones[None, :, None, :]).any(axis=(2, 3))


def away_from_body(skeleton: Skeleton, distances: np.ndarray) -> np.ndarray:
    """``(N,) bool``: points farther than :data:`FAR_REACH` of the skeleton's stature from
    every bone, given their ``(N, B)`` distances (metres) to the bone segments."""
    return distances.min(axis=1) > FAR_REACH * skeleton.stature


def fit_body(
    skeleton: Skeleton,
    vertices: np.ndarray,
    distances: np.ndarray,
    trusted: np.ndarray,
    reach: float = TemplateOptions.apart_radii,
) -> FittedBody:
    """Capsule radii measured on a mesh.

    A bone's radius is the median distance to its segment of the trusted vertices on its
    capsule's surface that project inside the middle of its span (about its end joints the
    neighbouring bones' surfaces meet). Which capsule a vertex lies on depends on the radii:
    they start from a low quantile of the distances of the vertices nearest to each segment
    (a short bone inside a fat part, a clavicle in the torso, has the torso's surface nearest
    to its segment, but none of it nearer than its own radius), and are measured again twice
    on the labels they give, each time by the vertices within ``reach`` radii outside the
    capsule they lie on. A bone that no trusted vertex measures is measured on all of them (a
    reconstruction holds the body: at worst its capsule is too fat, and
    :func:`filled_surface` keeps it inside the mesh). Vertices away from the body
    (:func:`away_from_body`) measure nothing: with four views they are most of the mesh, and
    the capsule nearest to them grew to a metre and took the whole mesh as its part.

    Args:
        vertices: ``(N, 3)`` the mesh's vertices, metres.
        distances: ``(N, B)`` their distances (metres) to the bone segments.
        trusted: ``(N,) bool`` the vertices that measure the body.
    """
    segments = skeleton.positions[skeleton.bones]
    inside = np.stack([_inside_span(vertices, a, c) for a, c in segments], axis=1)
    inside &= ~away_from_body(skeleton, distances)[:, None]
    measured = (inside & trusted[:, None]).any(axis=0)
    inside[:, measured] &= trusted[:, None]
    nearest = np.argmin(distances, axis=1)
    lengths = np.linalg.norm(segments[:, 1] - segments[:, 0], axis=1)
    radii = _per_bone(distances, inside, nearest, lengths, _START_QUANTILE)
    for _ in range(_REFITS):
        labels = FittedBody(segments, radii, joined_bones(skeleton)).labels(distances)
        own = distances[np.arange(len(labels)), labels]
        within = own <= (1 + reach) * radii[labels]
        radii = _per_bone(distances, inside & within[:, None], labels, lengths, 50)
    return FittedBody(segments, radii, joined_bones(skeleton))


def _inside_span(points: np.ndarray, a: np.ndarray, c: np.ndarray) -> np.ndarray:
    axis = c - a
    along = (points - a) @ axis / max(float(axis @ axis), 1e-300)
    return (along > 0.15) & (along < 0.85)


def _per_bone(distances, inside, labels, lengths, quantile: float) -> np.ndarray:
    """Per bone, the ``quantile`` (percent) of the distances of its labelled vertices inside
    its span; a bone none measures gets a tenth of its length."""
    radii = _MIN_RADIUS_SHARE * lengths
    for b in range(len(lengths)):
        values = distances[inside[:, b] & (labels == b), b]
        if values.size:
            radii[b] = float(np.percentile(values, quantile))
    return radii


def apart(body: FittedBody, distances: np.ndarray, labels: np.ndarray, margin: float):
    """``(N,) bool``: points farther outside their own capsule's surface than ``margin``
    (metres, one per point or one for all): not the body's."""
    surface = body.surface_distances(distances)[np.arange(len(labels)), labels]
    return surface > margin


def in_contact(body: FittedBody, distances: np.ndarray, labels: np.ndarray, margin: float):
    """``(N,) bool``: points within ``margin`` (metres) of the capsule of a bone not joined to
    their own (``labels``), or inside it."""
    surface = body.surface_distances(distances)
    surface = np.where(body.joined[labels], np.inf, surface)
    return surface.min(axis=1) < margin


def filled_surface(
    body: FittedBody,
    vertices: np.ndarray,
    normals: np.ndarray,
    kept: np.ndarray,
    edge: float,
    reach: float,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The capsules' surface where the mesh's kept vertices do not cover it.

    Per bone, the capsule meshed at ``edge``, without what lies inside another capsule (the
    body's inside), outside the mesh by more than a quarter edge (a reconstruction holds all of
    the body: a capsule reaching out of it is too fat there), or within ``reach`` (metres) of a
    kept vertex.

    Args:
        vertices, normals: ``(N, 3)`` the mesh's vertices and unit normals.
        kept: ``(N,) bool`` its vertices the model keeps.

    Returns:
        ``vertices (M, 3)``, outward ``normals (M, 3)``, ``faces (F, 3)`` (into the new
        vertices; triangles with a dropped corner are left out) and ``labels (M,)``.
    """
    parts, offset = [], 0
    mesh, near_kept = KnnIndex(vertices), KnnIndex(vertices[kept]) if kept.any() else None
    for b, ((a, c), radius) in enumerate(zip(body.segments, body.radii)):
        points, faces = capsule_mesh(a, c, radius, edge)
        nearest, _ = mesh.nearest(points)
        height = np.einsum("ij,ij->i", points - vertices[nearest], normals[nearest])
        outside = height > _OUTSIDE_EDGES * edge
        keep = ~_inside_others(body, points, b) & ~outside
        if near_kept is not None:
            keep &= near_kept.nearest(points)[1] >= reach
        remap = np.cumsum(keep) - 1
        faces = remap[faces[keep[faces].all(axis=1)]] + offset
        axis = c - a
        along = np.clip((points[keep] - a) @ axis / max(axis @ axis, 1e-300), 0, 1)
        outward = points[keep] - (a + along[:, None] * axis)
        outward /= np.maximum(np.linalg.norm(outward, axis=1, keepdims=True), 1e-12)
        parts.append((points[keep], outward, faces, np.full(int(keep.sum()), b)))
        offset += int(keep.sum())
    points, outward, faces, labels = (np.concatenate(column) for column in zip(*parts))
    return points.reshape(-1, 3), outward.reshape(-1, 3), faces.reshape(-1, 3), labels


def _inside_others(body: FittedBody, points: np.ndarray, bone: int) -> np.ndarray:
    others = [c for c in range(len(body.radii)) if c != bone]
    distances = segment_distances(points, body.segments[others])
    return (distances < body.radii[others]).any(axis=1)
