"""The keypoint term: the model's markers projected into the cameras, against 2D detections.

    E_k(p) = sum_{v,k} lambda_k w_vk ||f_v (pi(R_v m_k(p) + t_v) - x_vk)||^2

``m_k(p)`` is marker ``k`` posed (:class:`tracking.keypoints.Markers`), ``pi`` the pinhole
projection, ``x_vk`` the undistorted detection, ``f_v`` the view's focal lengths (so residuals
are pixels). The weights are refreshed with the correspondences: the detector's confidence
times a Cauchy weight ``1 / (1 + (r / s)^2)``, ``s`` a few times the keypoint noise (a
detection of the wrong limb then barely counts). Which detection goes with which marker is a
correspondence too: a detector labels a person seen from behind as if from the front, so in
each view the detections are read as labelled or mirrored (left and right exchanged),
whichever costs less at the refresh's pose (the Cauchy cost ``s^2 log(1 + (r / s)^2)`` summed
with the confidences), as ICP re-finds its nearest neighbours.

``lambda_k`` balances the keypoints against Eq. 4 by their noise: the data term is a weighted
mean of squared distances over the whole surface, which behaves as one measurement per bone
with the surface's noise ``sigma_d`` (metres), and only as far as the surface was seen by two
cameras (a share ``c`` of it: the rest is a visual hull's silhouette-only facets, which bound
the body without locating it); a marker's detections, all its views together, are one
measurement with the keypoint noise ``sigma_k`` (pixels in each view): a detector places a
landmark off the joint by much the same in every view (its own definition of the joint, the
body's clothes), so more views do not make it more exact than the surface. Matched per axis:
a pair's residual has ``k`` rows (1 point-to-plane, 3 point-to-point) of the 3 axes, one view's
detection 2, so with ``W_d`` the data term's sum of weights, ``B`` its bones and ``V_k`` the
views that detect marker ``k``,
``lambda_k = weight W_d sigma_d^2 k / (2 B c sigma_k^2 V_k)``: where the surface is noisy or
unseen (few cameras) the keypoints count for more, where it is exact for less.

Jacobian: the marker moves with its bone's twist, ``dm = [I, -[m]_x] P_b delta``; the camera
point ``y = R_v m + t_v`` projects with ``d pi = [[1/z, 0, -x/z^2], [0, 1/z, -y/z^2]] dy``.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from checks.numbers import between, check, positive
from tracking.errors import TrackingError
from tracking.keypoints import KeypointFrame, KeypointViews, Markers
from tracking.pose import Pose, PoseSpace, skew
from tracking.terms.base import NormalEquations

# Nearer than this (metres) to a camera's image plane a marker is not used (behind it).
MIN_DEPTH = 1e-3
# The surface counts as at least this share seen: the keypoints weigh at most 100 times the
# balance of a surface seen whole.
MIN_SEEN = 0.01


@dataclass(frozen=True)
class KeypointOptions:
    """How 2D keypoints enter the tracker.

    Attributes:
        weight: multiplies the balance derived from the noise (module docstring); 0 leaves the
            keypoints out.
        min_confidence: detections below this confidence (0-1) are not used.
        robust: the Cauchy scale, in units of the keypoint noise: a detection this many noise
            levels off keeps half its weight.
        floor_px: the keypoint noise is taken as at least this many pixels (a detector is not
            more precise than about a pixel, whatever its residual at one frame).
    """

    weight: float = 1.0
    min_confidence: float = 0.5
    robust: float = 3.0
    floor_px: float = 1.0

    def __post_init__(self):
        check(
            self,
            TrackingError,
            weight=between(0, 1e6),
            min_confidence=between(0, 1),
            robust=positive(1000),
            floor_px=positive(1000),
        )


@dataclass(frozen=True)
class Balance:
    """What the keypoint term is weighed against: ``data_weight()`` the data term's sum of
    pair weights now, ``data_noise`` its noise (metres), ``bones`` its bones, ``noise_px``
    the keypoints' noise (pixels), ``seen`` the share of the observed surface seen by two
    cameras (taken as at least :data:`MIN_SEEN`), ``pair_rows`` the rows of a pair's residual
    (1 point-to-plane, 3 point-to-point)."""

    data_weight: Callable[[], float]
    data_noise: float
    bones: int
    noise_px: float
    seen: float = 1.0
    pair_rows: int = 1


class KeypointTerm:
    """The reprojection of the model's markers against one frame's detections."""

    def __init__(
        self,
        space: PoseSpace,
        markers: Markers,
        views: KeypointViews,
        frame: KeypointFrame,
        balance: Balance,
        options: KeypointOptions = KeypointOptions(),
    ):
        if frame.xy.shape[:2] != (views.n_views, len(markers.joints)):
            raise TrackingError(
                f"keypoints for {views.n_views} views and {len(markers.joints)} markers, got "
                f"{frame.xy.shape[:2]}"
            )
        self.space, self.markers, self.views, self.frame = space, markers, views, frame
        self.balance, self.options = balance, options
        self.mirrored, self._read_once = np.zeros(views.n_views, bool), False
        self.xy, self.confidence = frame.xy, frame.confidence
        self.weights = np.zeros(frame.confidence.shape)
        self.scale = np.zeros(len(markers.joints))

    @property
    def noise(self) -> float:
        return max(self.balance.noise_px, self.options.floor_px)

    def refresh(self, pose: Pose) -> None:
        """The Cauchy weights and the balance at ``pose``; at the first refresh also each
        view's reading (as labelled or mirrored), which then holds for the fit (read again at
        each refresh, a view near the swap point flipped to and fro and the fit never
        settled)."""
        s = self.options.robust * self.noise
        twin = self.markers.mirror
        if twin is not None and not self._read_once:
            own, other = (self._cost(pose, *self._read(flip), s) for flip in (False, True))
            self.mirrored, self._read_once = other < own, True
        self.xy, self.confidence = self._read(self.mirrored)
        distance, ok = self._distances(pose, self.xy, self.confidence)
        self.weights = np.where(ok, self.confidence / (1 + (distance / s) ** 2), 0.0)
        b = self.balance
        surface = b.data_weight() * b.data_noise**2 * b.pair_rows / 3
        measurements = b.bones * max(b.seen, MIN_SEEN)
        detection = 2 / 3 * self.noise**2 * np.maximum(ok.sum(axis=0), 1)
        self.scale = self.options.weight * surface / (measurements * detection)

    def _read(self, mirrored) -> tuple[np.ndarray, np.ndarray]:
        """The detections ``(V, K, 2)`` and confidences ``(V, K)`` with the views ``mirrored``
        (``(V,) bool`` or one bool for all) read mirrored."""
        xy, confidence, twin = self.frame.xy, self.frame.confidence, self.markers.mirror
        if twin is None:
            return xy, confidence
        flip = np.broadcast_to(np.asarray(mirrored, bool), (len(xy),))[:, None]
        return np.where(flip[..., None], xy[:, twin], xy), np.where(
            flip, confidence[:, twin], confidence
        )

    def _cost(self, pose: Pose, xy: np.ndarray, confidence: np.ndarray, s: float) -> np.ndarray:
        """``(V,)`` each view's Cauchy cost of the detections ``xy`` at ``pose``."""
        distance, ok = self._distances(pose, xy, confidence)
        return np.where(ok, confidence * s**2 * np.log1p((distance / s) ** 2), 0.0).sum(axis=1)

    def _distances(self, pose, xy, confidence) -> tuple[np.ndarray, np.ndarray]:
        r, ok = self._pixel_residuals(pose, xy, confidence)
        return np.linalg.norm(np.nan_to_num(r), axis=2), ok

    def energy(self, pose: Pose) -> float:
        r, ok = self._residuals(pose)
        w = np.where(ok, self.weights * self.scale, 0.0)
        return float(np.einsum("vk,vkd,vkd->", w, np.nan_to_num(r), np.nan_to_num(r)))

    def residuals(self, pose: Pose) -> np.ndarray:
        """``(V, K, 2)`` pixel residuals at ``pose``, NaN where a detection is not used."""
        r, ok = self._residuals(pose)
        return np.where(ok[..., None], r, np.nan)

    def residual_px(self, pose: Pose) -> float:
        """The median pixel distance of the used detections at ``pose`` (NaN: none)."""
        r, ok = self._residuals(pose)
        distance = np.linalg.norm(r, axis=2)[ok]
        return float(np.median(distance)) if distance.size else float("nan")

    def _residuals(self, pose: Pose) -> tuple[np.ndarray, np.ndarray]:
        return self._pixel_residuals(pose, self.xy, self.confidence)

    def _pixel_residuals(self, pose, xy, confidence) -> tuple[np.ndarray, np.ndarray]:
        """``(V, K, 2)`` pixel residuals against the detections ``xy`` and ``(V, K) bool``
        which are used (a confident detection of a marker in front of the camera)."""
        m = self.markers.posed(*self.space.bone_transforms(pose))
        projected, depth = self.views.project(m)
        r = self.views.focal[:, None, :] * (projected - xy)
        used = confidence >= max(self.options.min_confidence, 1e-9)
        return r, used & (depth > MIN_DEPTH)

    def linearize(self, pose: Pose) -> NormalEquations:
        R, t = self.space.bone_transforms(pose)
        m = self.markers.posed(R, t)
        r, ok = self._residuals(pose)
        v, k = np.nonzero(ok & (self.weights > 0))
        n = self.space.n_params
        if v.size == 0:
            return NormalEquations(0.0, np.zeros((n, n)), np.zeros(n))
        y = np.einsum("nij,nj->ni", self.views.R[v], m[k]) + self.views.t[v]
        z = y[:, 2]
        d_pi = np.zeros((len(v), 2, 3))
        d_pi[:, 0, 0] = d_pi[:, 1, 1] = 1 / z
        d_pi[:, :, 2] = -y[:, :2] / z[:, None] ** 2
        d_pi *= self.views.focal[v][:, :, None]
        d_m = np.concatenate([np.broadcast_to(np.eye(3), (len(k), 3, 3)), -skew(m[k])], axis=2)
        P = self.space.twist_matrices(pose)[self.markers.bones[k]]
        J = np.einsum("nab,nbc,ncd,nde->nae", d_pi, self.views.R[v], d_m, P)
        w = self.scale[k] * self.weights[v, k]
        H = np.einsum("n,nai,naj->ij", w, J, J)
        g = np.einsum("n,nai,na->i", w, J, r[v, k])
        energy = float(w @ np.einsum("na,na->n", r[v, k], r[v, k]))
        return NormalEquations(energy, H, g)
