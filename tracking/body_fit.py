"""Joint positions and capsule radii fitted to a subject's silhouettes: the bones onto its
medial axis.

Every silhouette's outline, seen from its camera, is a set of rim rays: lines of sight that
touch the subject and do not enter it. Given a skeleton near the subject, every rim ray is
labelled by the capsule surface it passes nearest to, and the joints ``X (J, 3)`` and radii
``r (B,)`` minimise

    sum_i rho((d(ray_i, seg_b(i)(X)) - r_b(i)) / e) + sum_j |X_j - X0_j|^2 / s^2

with ``d`` the distance between a line and a segment, ``rho`` the soft L1 loss (rays that
belong to no bone, the outline of a chair, weigh like a distance of about ``e``, not its
square), ``e`` the rays' spacing at the subject and ``s`` how far the starting joints may be
trusted (only where the outlines do not decide, as along a straight limb, does the start keep
the joint); no joint moves more than ``3 s`` along an axis, no radius grows past 1.5 times the
one it starts from (a capsule that swallowed a neighbour's outline or a chair would). Labels
are found again from the fitted body a few times. Unlike the tracker's fit, bone lengths
change: this is what makes a template or a detector's joints the subject's own.

Rays, not the visual hull's surface: with few cameras the hull is much larger than the body
(on the 4-camera recordings three to four times the template body's volume), and capsules
fitted to its surface follow its phantom corners (a pelvis 17 cm off); a rim ray holds the
body only where a camera actually sees its edge.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.optimize import least_squares

from checks.numbers import positive, within
from tracking.capsules import line_segment_distances
from tracking.errors import TrackingError
from tracking.skeleton import Skeleton

_RELABELS = 3
_MAX_MOVE = 3.0  # priors: no joint moves farther than this from its start along any axis
_MAX_RADIUS = 1.5  # times the radius it starts from (or the rays' spacing)


@dataclass(frozen=True)
class BodyFitOptions:
    """Attributes:
    prior: how far (metres) the starting joints are trusted, ``s`` above.
    reach: rim rays farther than this many radii from their capsule's surface are left out
        of a round (they are not the bone's: another body part out of place, a chair).
    """

    prior: float = 0.05
    reach: float = 1.0

    def __post_init__(self):
        within("prior", self.prior, positive(10), TrackingError, "metres")
        within("reach", self.reach, positive(100), TrackingError, "radii")


def fit_body_to_rims(
    skeleton: Skeleton,
    radii: np.ndarray,
    origins: np.ndarray,
    directions: np.ndarray,
    spacing: float,
    options: BodyFitOptions = BodyFitOptions(),
    held: tuple[str, ...] = (),
) -> tuple[Skeleton, np.ndarray]:
    """The skeleton's joints and its ``(B,)`` capsule radii (metres) fitted to the rim rays
    ``origins + t directions`` (``(N, 3)`` each, unit directions, metres) that pass
    ``spacing`` metres apart at the subject; the joints named in ``held`` stay where they
    are."""
    if len(radii) != len(skeleton.bones):
        raise TrackingError(f"{len(skeleton.bones)} bones need {len(skeleton.bones)} radii")
    if len(origins) == 0:
        raise TrackingError("no rim rays: the silhouettes are empty")
    start = skeleton.positions.copy()
    free = np.repeat(~np.isin(skeleton.names, held), 3)
    joints, radii = start.copy(), np.asarray(radii, dtype=np.float64).copy()
    limits = _MAX_RADIUS * np.maximum(radii, spacing)
    bones = skeleton.bones
    for _ in range(_RELABELS):
        surface = _all_distances(origins, directions, joints[bones]) - radii
        labels = np.argmin(np.abs(surface), axis=1)
        near = np.abs(surface[np.arange(len(origins)), labels]) <= options.reach * radii[labels]
        rays = origins[near], directions[near], labels[near]
        solution = _solve(joints, radii, limits, start, free, rays, bones, spacing, options)
        joints = start.copy()
        joints.flat[free] = solution[: free.sum()]
        radii = solution[free.sum() :]
    return Skeleton(skeleton.names, skeleton.parents, joints), radii


def rim_cost(
    skeleton: Skeleton,
    radii: np.ndarray,
    origins: np.ndarray,
    directions: np.ndarray,
    spacing: float,
) -> float:
    """The mean soft L1 loss (``2 (sqrt(1 + x^2) - 1)``) of each rim ray's distance from the
    nearest capsule surface, ``x`` in units of ``spacing``: how well a body (its ``(B,)``
    radii, metres) explains the silhouettes' outlines, rays as in :func:`fit_body_to_rims`."""
    surface = _all_distances(origins, directions, skeleton.positions[skeleton.bones]) - radii
    x = np.abs(surface).min(axis=1) / spacing
    return float(np.mean(2.0 * (np.sqrt(1.0 + x**2) - 1.0)))


def _all_distances(origins, directions, segments) -> np.ndarray:
    """``(N, B)`` distance of every line to every segment ``(B, 2, 3)``."""
    return np.stack(
        [line_segment_distances(origins, directions, a, b) for a, b in segments], axis=1
    )


def _solve(joints, radii, limits, start, free, rays, bones, spacing, options) -> np.ndarray:
    """The ``free`` ones of the ``3 J`` joint coordinates, then the radii."""
    origins, directions, labels = rays
    k = int(free.sum())

    def residuals(x):
        X = start.copy()
        X.flat[free] = x[:k]
        r = x[k:]
        a, b = X[bones[labels, 0]], X[bones[labels, 1]]
        distance = line_segment_distances(origins, directions, a, b)
        return np.concatenate(
            [(distance - r[labels]) / spacing, (x[:k] - start.flat[free]) / options.prior]
        )

    x0 = np.concatenate([joints.flat[free], radii])
    reach = _MAX_MOVE * options.prior
    lower = np.concatenate([start.flat[free] - reach, np.full(len(radii), 0.1 * spacing)])
    upper = np.concatenate([start.flat[free] + reach, limits])
    result = least_squares(
        residuals,
        np.clip(x0, lower + 1e-12, upper - 1e-12),
        bounds=(lower, upper),
        loss="soft_l1",
        jac_sparsity=_sparsity(labels, bones, free, len(radii)),
        max_nfev=50,
    )
    return result.x


def _sparsity(labels, bones, free, n_bones):
    """Which parameters (the ``free`` joint coordinates, then the radii) each residual
    depends on: a ray its bone's free joint coordinates and its radius, a joint prior its
    own coordinate."""
    from scipy.sparse import coo_matrix

    k = int(free.sum())
    column = np.full(free.size, -1)
    column[free] = np.arange(k)
    m = len(labels)
    ends = bones[labels]  # (m, 2)
    joint_columns = column[(3 * ends[:, :, None] + np.arange(3)).reshape(m, 6)]
    columns = np.hstack([joint_columns, k + labels[:, None]])
    rows = np.repeat(np.arange(m), 7).reshape(m, 7)
    used = columns >= 0
    rows = np.concatenate([rows[used], m + np.arange(k)])
    columns = np.concatenate([columns[used], np.arange(k)])
    shape = (m + k, k + n_bones)
    return coo_matrix((np.ones(len(rows), np.int8), (rows, columns)), shape=shape)
