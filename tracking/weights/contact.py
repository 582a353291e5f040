"""Model observability rho_c (docs/method.md, Eqs. 1-2): low where a body part touches another.

For a model vertex ``v`` with normal ``n(v)``, ``v'`` is the nearest vertex of any *other* part
at the current pose and ``d(v) = +-||v - v'||``, negative when ``(v - v').n(v) < 0`` (``v'``
lies behind ``v``'s surface: the parts intersect). ``rho_c(v) = 1 / (1 + exp(-alpha (d - tau)))``.

Each part's vertices move rigidly, so one KD-tree per part is built once, in rest coordinates,
and a query point is taken into the part's rest frame instead of rebuilding trees at each pose.
A point is queried against a part only if it lies within the part's radius (the farthest of its
vertices from its bone segment) plus :attr:`ContactOptions.reach` of that segment; farther
points keep ``d = reach``, where ``rho_c`` is 1 to within 1.3e-4.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from scipy.special import expit  # 1 / (1 + exp(-x)), without overflow

from checks.numbers import between, positive, within
from tracking.capsules import segment_distances
from tracking.errors import TrackingError
from tracking.model import SkinBoneModel
from tracking.neighbours import KnnIndex, NeighbourIndex

# Defaults in units of the model's mesh resolution (its median edge), see derived().
TAU_EDGES = 1.0
ALPHA_SPAN = 4.0


@dataclass(frozen=True)
class ContactOptions:
    """Parameters of rho_c.

    Attributes:
        alpha: steepness, 1/metres.
        tau: distance (metres) at which rho_c = 0.5.
    """

    alpha: float
    tau: float

    def __post_init__(self):
        within("alpha_c", self.alpha, positive(1e7), TrackingError, "1/m")
        within("tau_c", self.tau, between(-1, 1), TrackingError, "metres")

    @classmethod
    def derived(
        cls, edge: float, alpha: float | None = None, tau: float | None = None
    ) -> ContactOptions:
        """Parameters for a model mesh with edges of ``edge`` metres; given values are kept.

        Between two surfaces that touch, the nearest vertex of the other part is within about
        one edge, and a reconstruction loses the surface where the gap is too narrow to carve,
        about a voxel (= an edge). So ``tau_c = 1 edge`` by default, and ``alpha_c = 4 / tau_c``
        takes rho_c from 0.02 at touching (d = 0) to 0.98 at two edges. Larger ``tau_c`` also
        drops the weight of most of a thin limb lying on the body (a forearm's radius is a few
        edges), which then loses its data.
        """
        tau = TAU_EDGES * edge if tau is None else tau
        if alpha is None:
            if not tau > 0:
                raise TrackingError(f"tau_c {tau} needs an explicit alpha_c (the default is 4/tau)")
            alpha = ALPHA_SPAN / tau
        return cls(alpha=alpha, tau=tau)

    @property
    def reach(self) -> float:
        """Distance (metres) beyond which rho_c is taken as 1 (it is above 1 - 1.3e-4)."""
        return max(self.tau, 0.0) + 9.0 / self.alpha

    def rho(self, d: np.ndarray) -> np.ndarray:
        """Eq. 2 for signed distances ``d`` (metres)."""
        return expit(self.alpha * (d - self.tau))


class ContactWeights:
    """Eqs. 1-2 for the vertices of one skin-bone model at any pose."""

    def __init__(
        self,
        model: SkinBoneModel,
        options: ContactOptions,
        index: Callable[[np.ndarray], NeighbourIndex] = KnnIndex,
    ):
        self.model = model
        self.options = options
        slices = model.slices()
        self._trees = [index(model.vertices[p]) if p.stop > p.start else None for p in slices]
        segments = model.skeleton.positions[model.skeleton.bones]
        own = segment_distances(model.vertices, segments)[np.arange(len(model.parts)), model.parts]
        self._radii = np.array([own[p].max() if p.stop > p.start else 0.0 for p in slices])

    def signed_distances(
        self,
        vertices: np.ndarray,
        normals: np.ndarray,
        parts: np.ndarray,
        R: np.ndarray,
        t: np.ndarray,
    ) -> np.ndarray:
        """Eq. 1: ``(n,)`` signed distance (metres) from posed model vertices to the nearest
        vertex of another part, clipped to ``reach``.

        Args:
            vertices, normals: ``(n, 3)`` model vertices (all or some) posed by the bone
                transforms ``R (B, 3, 3)``, ``t (B, 3)``; ``parts``: ``(n,)`` their bones.
        """
        reach = self.options.reach
        segments = self.model.skeleton.positions[self.model.skeleton.bones]
        posed = np.einsum("bij,bkj->bki", R, segments) + t[:, None, :]
        near_bone = segment_distances(vertices, posed) <= self._radii + reach
        distance = np.full(len(vertices), reach)
        sign = np.ones(len(vertices))
        for b, tree in enumerate(self._trees):
            queries = np.flatnonzero(near_bone[:, b] & (parts != b))
            if tree is None or queries.size == 0:
                continue
            index, dist = tree.nearest((vertices[queries] - t[b]) @ R[b])
            closer = dist < distance[queries]
            queries, index, dist = queries[closer], index[closer], dist[closer]
            nearest = self.model.vertices[self.model.bounds[b] + index] @ R[b].T + t[b]
            facing = np.einsum("ni,ni->n", vertices[queries] - nearest, normals[queries])
            distance[queries] = dist
            sign[queries] = np.where(facing >= 0, 1.0, -1.0)
        return sign * distance

    def weights(
        self,
        vertices: np.ndarray,
        normals: np.ndarray,
        parts: np.ndarray,
        R: np.ndarray,
        t: np.ndarray,
    ) -> np.ndarray:
        """``(n,)`` rho_c of posed model vertices (arguments as :meth:`signed_distances`)."""
        return self.options.rho(self.signed_distances(vertices, normals, parts, R, t))
