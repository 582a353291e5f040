"""What the skeleton fits share (:mod:`data_tools.skeleton.hull_fit`,
:mod:`data_tools.skeleton.arm_check`): the capsule body a template is tracked with, how two
fits are compared (the residual, then the rim cost) on which points, and the one-arm
restarts."""

from __future__ import annotations

import numpy as np

from data_tools.skeleton.starts import LIMB_STARTS, aligning, facing_turn, mirrored, with_limbs
from recon.mesh import Mesh
from tracking.body_fit import fit_body_to_rims, rim_cost
from tracking.human import capsule_surface
from tracking.model import build_model
from tracking.observation import Observation
from tracking.pose import Pose
from tracking.skeleton import Skeleton
from tracking.template import TemplateOptions
from tracking.tracker import Tracker, TrackOptions

SEARCH_COARSENING = 2  # the starts are compared at twice the edge (a quarter of the points)
# Fits within this factor of each other's residual are told apart by their rim cost: a right
# and a wrong arm differ by under 0.5 % (002_05: 0.3 %), a body turned the wrong way by 3 %
# and more, with a rim fit that explains the outlines about as well (005_12).
RIM_TIE = 1.01
# A skeleton with the subject's own proportions (the arm check) tells its arms apart by the
# rims among fits within this factor of each other's residual: a phantom corner of the hull
# holds a wrong arm as well as the hull holds the right one, or better (on a CMU crouch seen
# at 320x240: 26.4 mm for a hand 70 cm off, 31.0 mm for one 3 cm off; rim costs 0.035, 0.021).
ARM_TIE = 1.25


def coarse_observation(mesh: Mesh) -> Observation:
    """The hull's points and normals the starts are compared on: every
    ``SEARCH_COARSENING ** 2``-th vertex."""
    every = SEARCH_COARSENING**2
    return Observation(mesh.vertices[::every], mesh.normals[::every])


def body_tracker(template: Skeleton, radii, edge: float) -> Tracker:
    """The tracker (plain ICP) of a capsule body around ``template``'s bones, ``radii``
    ``(B,)`` metres, sampled at ``edge``."""
    vertices, normals, faces = capsule_surface(template, radii, edge)
    model = build_model(template, vertices, normals, faces, options=TemplateOptions(fit=False))
    return Tracker(model, TrackOptions(method="icp"))


def arm_restarts(
    tracker: Tracker,
    observation: Observation,
    fits: dict,
    key: str,
    side: str,
    better,
    poses: dict[str, Pose] | None = None,
    torso: np.ndarray | None = None,
) -> str:
    """The arm on ``side`` of fit ``key`` started again from each arm start, set in that fit's
    pose (or in ``poses[key]``, given; its torso turned by ``torso`` ``(3, 3)`` from the
    template's upright one where the pose does not turn it); the fits go into ``fits``.
    Returns the key of the fit kept, judged by ``better(tried, kept)``."""
    poses = poses or {}
    torso = np.eye(3) if torso is None else torso
    for name, limbs in LIMB_STARTS.items():
        if name.startswith("arms"):
            directions = [torso @ d for d in mirrored(limbs["l_arm"], side)]
            one = {f"{side}_arm": directions, "one side": True}
            start = with_limbs(tracker.space, poses.get(key, fits[key][0].pose), one)
            tried = f"{key}, {side} {name.removeprefix('arms ')}"
            fits[tried] = tracker.fit_from(observation, start)
            key = tried if better(tried, key) else key
    return key


class FitCosts:
    """The rim cost of fits by key (computed once; the residual where there are no rims):
    the body of a fit, fitted to the rim rays, and how well it explains them."""

    def __init__(self, fits: dict, tracker, body, rims, edge: float):
        self.fits, self.tracker, self.body, self.rims, self.edge = fits, tracker, body, rims, edge
        self.known: dict[str, float] = {}

    def __call__(self, key: str) -> float:
        if self.rims is None:
            return self.fits[key][1]
        if key not in self.known:
            body = self.body(key)
            joints = self.tracker(key).space.joints(self.fits[key][0].pose)
            posed = Skeleton(body.template.names, body.template.parents, joints)
            fitted = fit_body_to_rims(posed, body.radii, *self.rims, self.edge)
            self.known[key] = rim_cost(*fitted, *self.rims, self.edge)
        return self.known[key]

    def better(self, a: str, b: str) -> bool:
        """Fit ``a``'s residual is clearly the smaller, or as small and its cost is."""
        ra, rb = self.fits[a][1], self.fits[b][1]
        return ra * RIM_TIE < rb or (ra <= RIM_TIE * rb and self(a) < self(b))

    def explains_rims_better(self, a: str, b: str) -> bool:
        """Fit ``a``'s body explains the rims better, its residual within ``ARM_TIE`` of
        ``b``'s."""
        return self.fits[a][1] <= ARM_TIE * self.fits[b][1] and self(a) < self(b)


def own_frame(skeleton: Skeleton, up: np.ndarray) -> tuple[Skeleton, Pose]:
    """A human skeleton as a template in the frame of :data:`LIMB_STARTS` (up +Z, its left
    hip on +X of its right), and the pose that puts it back where it is."""
    upright = Skeleton(skeleton.names, skeleton.parents, skeleton.positions @ aligning(up))
    to_template = facing_turn(upright) @ aligning(up).T
    template = Skeleton(skeleton.names, skeleton.parents, skeleton.positions @ to_template.T)
    rotations = np.tile(to_template.T, (skeleton.n_joints, 1, 1))
    return template, Pose(skeleton.positions[0].copy(), rotations)
