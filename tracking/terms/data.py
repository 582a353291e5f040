"""The bidirectional weighted data term (docs/method.md, Eq. 4), its residuals and Jacobian.

    E(p) = sum_v rho_c(v)/R_c rho_p(u_v)/R_p ||v - u_v||^2
         + sum_u rho_c(v_u)/R_c rho_p(u)/R_p ||u - v_u||^2

``u_v`` is the observed vertex nearest to model vertex ``v``, ``v_u`` the model vertex nearest to
observed vertex ``u``; ``R_c``, ``R_p`` are the sums of all rho_c and all rho_p. Both sums are pairs
(model vertex, observed vertex, weight), so the term holds one list of pairs, re-found by
:meth:`DataTerm.refresh`; the residual of a pair is ``x_model(p) - u`` (point-to-point) or
``n_u . (x_model(p) - u)`` (point-to-plane, with the observed normal).

Jacobian: a model vertex ``x`` of bone ``b`` moves by the twist ``(v, w) = P_b delta`` of its bone
(see :mod:`tracking.pose`), ``dx = v + w x x``, so the residual's Jacobian is ``J0(x) P_b`` with
``J0 = [I, -[x]_x]`` (point-to-point) or ``[n^T, (x x n)^T]`` (point-to-plane). The normal
equations are summed per bone: ``H = sum_b P_b^T (sum_i w_i J0_i^T J0_i) P_b``.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from tracking.errors import TrackingError
from tracking.model import SkinBoneModel
from tracking.neighbours import KnnIndex, NeighbourIndex
from tracking.observation import Observation
from tracking.pose import Pose, PoseSpace, skew
from tracking.terms.base import NormalEquations
from tracking.timing import Timings
from tracking.weights.contact import ContactWeights
from tracking.weights.reliability import ReliabilityOptions

METRICS = ("point-to-plane", "point-to-point")


@dataclass(frozen=True, eq=False)
class Pairs:
    """The pairs of both sums of Eq. 4, sorted by the bone of their model vertex.

    Attributes:
        model: ``(K,) int64`` model vertex of each pair.
        target: ``(K, 3) float64`` observed point, metres; ``normal``: its ``(K, 3)`` normal
            (point-to-plane only, else ``None``).
        weight: ``(K,) float64`` ``rho_c rho_p / (R_c R_p)``.
        bounds: ``(B + 1,) int64``: the pairs of bone ``b`` are ``bounds[b]:bounds[b + 1]``.
    """

    model: np.ndarray
    target: np.ndarray
    normal: np.ndarray | None
    weight: np.ndarray
    bounds: np.ndarray


@dataclass(frozen=True, eq=False)
class DataWeights:
    """The weights of Eq. 4's pairs; each ``None`` is a weight of 1 (the paper's methods:
    ``icp`` neither, ``rho_c`` and ``rho_p`` one, ``full`` both).

    Attributes:
        contact: rho_c of the model's vertices (Eqs. 1-2).
        reliability: rho_p of the observed vertices from their ZNCC (Eq. 3).
    """

    contact: ContactWeights | None = None
    reliability: ReliabilityOptions | None = None


class DataTerm:
    """Eq. 4 between a skin-bone model and one observed frame.

    Args:
        weights: rho_c and rho_p, or neither (plain ICP).
        metric: one of :data:`METRICS` (checked by ``TrackOptions``).
        stride: use every ``stride``-th model and observed vertex (a coarse level of a
            coarse-to-fine fit); ``u_v`` is still searched among all observed vertices.
        observed: an index over ``observation.points``, to share one between levels (built
            here if ``None``).
        index: builds a nearest-neighbour index over ``(N, 3)`` points.
        timings: where the time of the searches and of the Jacobian is added up.
    """

    def __init__(
        self,
        model: SkinBoneModel,
        space: PoseSpace,
        observation: Observation,
        weights: DataWeights = DataWeights(),
        metric: str = "point-to-plane",
        stride: int = 1,
        *,
        observed: NeighbourIndex | None = None,
        index: Callable[[np.ndarray], NeighbourIndex] = KnnIndex,
        timings: Timings | None = None,
    ):
        if metric == "point-to-plane" and observation.normals is None:
            raise TrackingError("point-to-plane needs normals on the observed mesh")
        reliability = weights.reliability
        if reliability is not None and observation.zncc is None:
            raise TrackingError("rho_p needs a 'zncc' value per observed vertex (run recon)")
        self.model, self.space, self.observation = model, space, observation
        self.contact, self.metric, self._index = weights.contact, metric, index
        self.timings = timings or Timings()
        if observed is None:
            with self.timings.measure("search"):
                observed = index(observation.points)
        self._observed = observed
        self._model_rows = np.arange(0, len(model.vertices), stride)
        self._observed_rows = np.arange(0, len(observation.points), stride)
        n_observed = len(observation.points)
        self.rho_p = (
            np.ones(n_observed) if reliability is None else reliability.rho(observation.zncc)
        )
        self.rho_c = np.ones(len(self._model_rows))
        self.pairs: Pairs | None = None

    def refresh(self, pose: Pose) -> None:
        """Re-find ``u_v`` and ``v_u`` and recompute rho_c at ``pose``."""
        rows, targets = self._model_rows, self._observed_rows
        with self.timings.measure("search"):
            R, t = self.space.bone_transforms(pose)
            x, n = self.model.posed(R, t)
            x, n, parts = x[rows], n[rows], self.model.parts[rows]
            u_v, _ = self._observed.nearest(x)
            v_u, _ = self._index(x).nearest(self.observation.points[targets])
            if self.contact is not None:
                self.rho_c = self.contact.weights(x, n, parts, R, t)
        rho_p = self.rho_p[targets]
        scale = 1.0 / (self.rho_c.sum() * rho_p.sum())
        model = np.concatenate([rows, rows[v_u]])
        target = np.concatenate([u_v, targets])
        weight = scale * np.concatenate([self.rho_c * self.rho_p[u_v], self.rho_c[v_u] * rho_p])
        bones = self.model.parts[model]
        order = np.argsort(bones, kind="stable")
        normals = self.observation.normals
        self.pairs = Pairs(
            model=model[order],
            target=self.observation.points[target[order]],
            normal=None if self.metric == "point-to-point" else normals[target[order]],
            weight=weight[order],
            bounds=np.searchsorted(bones[order], np.arange(self.model.n_parts + 1)),
        )

    def _points(self, pose: Pose) -> np.ndarray:
        """``(K, 3)`` posed model vertex of each pair."""
        R, t = self.space.bone_transforms(pose)
        x, _ = self.model.posed(R, t)
        return x[self._pairs.model]

    @property
    def _pairs(self) -> Pairs:
        if self.pairs is None:
            raise RuntimeError("DataTerm.refresh must be called before it is evaluated")
        return self.pairs

    def _residuals(self, x: np.ndarray) -> np.ndarray:
        """``(K, k)`` residuals of the pairs for posed model points ``x`` (k = 3 or 1)."""
        diff = x - self._pairs.target
        if self.metric == "point-to-point":
            return diff
        return np.einsum("ki,ki->k", diff, self._pairs.normal)[:, None]

    def _local_jacobians(self, x: np.ndarray, normal: np.ndarray | None) -> np.ndarray:
        """``(K, k, 6)`` derivative of each residual with respect to its bone's twist, for
        posed model points ``x`` ``(K, 3)`` and observed normals ``(K, 3)`` (point-to-plane)."""
        if self.metric == "point-to-point":
            J0 = np.zeros((len(x), 3, 6))
            J0[:, :, :3] = np.eye(3)
            J0[:, :, 3:] = -skew(x)
            return J0
        return np.concatenate([normal, np.cross(x, normal)], axis=1)[:, None, :]

    def residuals(self, pose: Pose) -> np.ndarray:
        """``(K k,)`` unweighted residuals at ``pose``, metres."""
        return self._residuals(self._points(pose)).ravel()

    def jacobian(self, pose: Pose) -> np.ndarray:
        """``(K k, n_params)`` analytic Jacobian of :meth:`residuals` at ``pose``."""
        P = self.space.twist_matrices(pose)
        J0 = self._local_jacobians(self._points(pose), self._pairs.normal)
        bones = self.model.parts[self._pairs.model]
        return np.einsum("kri,kin->krn", J0, P[bones]).reshape(-1, self.space.n_params)

    @property
    def rows(self) -> int:
        """The rows ``k`` of a pair's residual: 3 point-to-point, 1 point-to-plane."""
        return 3 if self.metric == "point-to-point" else 1

    def row_weights(self) -> np.ndarray:
        """``(K k,)`` the weight of each residual row."""
        return np.repeat(self._pairs.weight, self.rows)

    def energy(self, pose: Pose) -> float:
        r = self._residuals(self._points(pose))
        return float(self._pairs.weight @ np.einsum("kr,kr->k", r, r))

    def rms(self, pose: Pose) -> float:
        """Weighted RMS distance (metres) between the pairs' points at ``pose``."""
        diff = self._points(pose) - self._pairs.target
        w = self._pairs.weight
        return float(np.sqrt(w @ np.einsum("ki,ki->k", diff, diff) / w.sum()))

    def linearize(self, pose: Pose) -> NormalEquations:
        with self.timings.measure("jacobian"):
            x = self._points(pose)
            r = self._residuals(x)
            w = self._pairs.weight
            P = self.space.twist_matrices(pose)
            n = self.space.n_params
            H, g = np.zeros((n, n)), np.zeros(n)
            bounds = self._pairs.bounds
            for b in np.flatnonzero(np.diff(bounds)):
                part = slice(bounds[b], bounds[b + 1])
                normal = None if self._pairs.normal is None else self._pairs.normal[part]
                A, c = self._twist_system(x[part], normal, r[part], w[part])
                H += P[b].T @ A @ P[b]
                g += P[b].T @ c
            energy = float(w @ np.einsum("kr,kr->k", r, r))
        return NormalEquations(energy, H, g)

    def _twist_system(
        self, x: np.ndarray, normal: np.ndarray | None, r: np.ndarray, w: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """``sum w J0^T J0`` ``(6, 6)`` and ``sum w J0^T r`` ``(6,)`` over the pairs of one bone.

        Point-to-point in closed form from the weighted moments of the points: with
        ``W = sum w``, ``s = sum w x``, ``Q = sum w x x^T``,
        ``sum w J0^T J0 = [[W I, -[s]_x], [[s]_x, tr(Q) I - Q]]``.
        """
        if self.metric == "point-to-plane":
            Z = self._local_jacobians(x, normal)[:, 0, :]
            wZ = Z * w[:, None]
            return wZ.T @ Z, wZ.T @ r[:, 0]
        x1 = np.hstack([x, np.ones((len(x), 1))])
        M = (x1 * w[:, None]).T @ x1
        Q, s, W = M[:3, :3], M[:3, 3], M[3, 3]
        A = np.empty((6, 6))
        A[:3, :3], A[:3, 3:] = W * np.eye(3), -skew(s)
        A[3:, :3], A[3:, 3:] = skew(s), np.trace(Q) * np.eye(3) - Q
        wr = r * w[:, None]
        return A, np.concatenate([wr.sum(axis=0), np.cross(x, wr).sum(axis=0)])
