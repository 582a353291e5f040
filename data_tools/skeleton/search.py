"""What the skeleton fits share (:mod:`data_tools.skeleton.hull_fit`,
:mod:`data_tools.skeleton.arm_check`): the capsule body a template is tracked with, how two
fits are compared (the residual, then the rim cost) on which points, and the one-arm
restarts."""

from __future__ import annotations

from data_tools.skeleton.starts import LIMB_STARTS, mirrored, with_limbs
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
) -> str:
    """The arm on ``side`` of fit ``key`` started again from each arm start, set in that fit's
    pose (or in ``poses[key]``, given); the fits go into ``fits``. Returns the key of the fit
    kept, judged by ``better(tried, kept)``."""
    poses = poses or {}
    for name, limbs in LIMB_STARTS.items():
        if name.startswith("arms"):
            one = {f"{side}_arm": mirrored(limbs["l_arm"], side), "one side": True}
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
