"""Joint positions and capsule radii fitted to a surface: the bones onto its medial axis.

Given a skeleton near a subject and the subject's surface (a visual hull), every surface point
is labelled by the capsule surface it lies nearest to, and the joints ``X (J, 3)`` and radii
``r (B,)`` minimise

    sum_v rho((|v - seg_b(v)(X)| - r_b(v)) / e) + sum_j |X_j - X0_j|^2 / s^2

with ``rho`` the soft L1 loss (points of the surface that belong to no bone, a chair, weigh
like a distance of about ``e``, not its square), ``e`` the surface's sampling and ``s`` how far
the starting joints may be trusted (only where the surface does not decide, as along a straight
limb, does the start keep the joint); no joint moves more than ``3 s`` along an axis, no radius
grows past 1.5 times the one it starts from (a visual hull is fatter than the body where
cameras are few, and a capsule that swallowed a neighbour's surface or a chair would). Labels are
found again from the fitted body a few times. Unlike the tracker's fit, bone lengths change:
this is what makes a template or a detector's joints the subject's own.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.optimize import least_squares

from tracking.capsules import segment_distances
from tracking.errors import TrackingError
from tracking.skeleton import Skeleton

_RELABELS = 3
_MAX_MOVE = 3.0  # priors: no joint moves farther than this from its start along any axis
_MAX_RADIUS = 1.5  # times the radius it starts from (or the sampling): a hull is fatter


@dataclass(frozen=True)
class BodyFitOptions:
    """Attributes:
    prior: how far (metres) the starting joints are trusted, ``s`` above.
    reach: surface points farther than this many radii from their capsule's surface are left
        out of a round (they are not the bone's: another body part out of place, a chair).
    """

    prior: float = 0.05
    reach: float = 1.0

    def __post_init__(self):
        if not self.prior > 0:
            raise TrackingError(f"prior {self.prior}: must be > 0 (metres)")
        if not self.reach > 0:
            raise TrackingError(f"reach {self.reach}: must be > 0 (radii)")


def fit_body_to_surface(
    skeleton: Skeleton,
    radii: np.ndarray,
    points: np.ndarray,
    edge: float,
    options: BodyFitOptions = BodyFitOptions(),
) -> tuple[Skeleton, np.ndarray]:
    """The skeleton's joints and its ``(B,)`` capsule radii (metres) fitted to ``points``
    ``(N, 3)`` (metres) sampled ``edge`` metres apart."""
    if len(radii) != len(skeleton.bones):
        raise TrackingError(f"{len(skeleton.bones)} bones need {len(skeleton.bones)} radii")
    start = skeleton.positions.copy()
    joints, radii = start.copy(), np.asarray(radii, dtype=np.float64).copy()
    limits = _MAX_RADIUS * np.maximum(radii, edge)
    bones = skeleton.bones
    for _ in range(_RELABELS):
        surface = segment_distances(points, joints[bones]) - radii
        labels = np.argmin(np.abs(surface), axis=1)
        near = np.abs(surface[np.arange(len(points)), labels]) <= options.reach * radii[labels]
        solution = _solve(
            joints, radii, limits, start, points[near], labels[near], bones, edge, options
        )
        joints, radii = solution[: joints.size].reshape(-1, 3), solution[joints.size :]
    return Skeleton(skeleton.names, skeleton.parents, joints), radii


def _solve(joints, radii, limits, start, points, labels, bones, edge, options) -> np.ndarray:
    n = joints.size

    def residuals(x):
        X, r = x[:n].reshape(-1, 3), x[n:]
        a, c = X[bones[labels, 0]], X[bones[labels, 1]]
        ac = c - a
        s = np.clip(np.einsum("ij,ij->i", points - a, ac) / np.einsum("ij,ij->i", ac, ac), 0, 1)
        distance = np.linalg.norm(points - a - s[:, None] * ac, axis=1)
        return np.concatenate([(distance - r[labels]) / edge, (X - start).ravel() / options.prior])

    x0 = np.concatenate([joints.ravel(), radii])
    reach = _MAX_MOVE * options.prior
    lower = np.concatenate([start.ravel() - reach, np.full(len(radii), 0.1 * edge)])
    upper = np.concatenate([start.ravel() + reach, limits])
    result = least_squares(
        residuals,
        np.clip(x0, lower + 1e-12, upper - 1e-12),
        bounds=(lower, upper),
        loss="soft_l1",
        jac_sparsity=_sparsity(labels, bones, n, len(radii)),
        max_nfev=50,
    )
    return result.x


def _sparsity(labels, bones, n_joint_values, n_bones):
    """Which parameters each residual depends on: a point its bone's two joints and radius, a
    joint prior its own coordinate."""
    from scipy.sparse import coo_matrix

    m = len(labels)
    ends = bones[labels]  # (m, 2)
    joint_columns = (3 * ends[:, :, None] + np.arange(3)).reshape(m, 6)
    columns = np.hstack([joint_columns, n_joint_values + labels[:, None]])
    rows = np.repeat(np.arange(m), 7)
    rows = np.concatenate([rows, m + np.arange(n_joint_values)])
    columns = np.concatenate([columns.ravel(), np.arange(n_joint_values)])
    shape = (m + n_joint_values, n_joint_values + n_bones)
    return coo_matrix((np.ones(len(rows), np.int8), (rows, columns)), shape=shape)
