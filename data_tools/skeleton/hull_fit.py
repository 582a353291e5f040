"""A template skeleton fitted to a frame's visual hull by the articulated tracker.

The template (the human one, or any skeleton.json with rough bone lengths, standing along its
own +Z) is posed (a human one standing, seated and crouched), scaled so that its height in
that pose is the hull's along the up direction, placed over the hull and turned to several
headings; from each start the tracker (plain ICP: the hull has no photo-consistency) fits a
capsule body around the template's bones to the hull. Of the fits whose residual is within 1 %
of the smallest, the one whose body, fitted to the silhouettes' rim rays, best explains them
is kept (:func:`tracking.body_fit.rim_cost`): the hull's residual differs by a tenth of a
millimetre between a right and a wrong arm (a phantom corner of the hull holds a capsule as
well as the arm does), the rim cost by a third (on a CMU window 0.066 against 0.098); a body
turned the wrong way is 3 % and more off in the residual, and the rim fit, which moves joints
and radii, can make it explain the outlines about as well. Bone lengths stay the
template's (scaled): the fit finds the pose, the body fit (:mod:`tracking.body_fit`) then the
subject's proportions.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from checks.numbers import check, counts
from data_tools.errors import CaptureError
from data_tools.skeleton.search import (
    ARM_TIE,
    RIM_TIE,
    SEARCH_COARSENING,
    FitCosts,
    arm_restarts,
    body_tracker,
    coarse_observation,
)
from data_tools.skeleton.starts import (
    BODY_STARTS,
    LIMB_JOINTS,
    LIMB_STARTS,
    PosedBody,
    facing_front,
    limb_positions,
    start_pose,
    torso_twist,
    untwisted,
    with_limbs,
)
from recon.camera import Camera
from recon.mesh import Mesh
from tracking.model import mesh_resolution
from tracking.observation import Observation
from tracking.pose import Pose, PoseSpace
from tracking.skeleton import Skeleton
from tracking.tracker import Tracker

_AXES = np.vstack([np.eye(3), -np.eye(3)])
_SNAP_DEGREES = 25.0  # an up direction this close to a world axis is that axis
_RADIUS_SHARE = 0.15  # of its length: a bone's radius in a template that gives none


@dataclass(frozen=True)
class HullFitOptions:
    """Attributes:
    headings: how many headings about the up direction to start from (evenly spaced).
    up: ``"auto"`` or a world axis (``+z``, ``-y``, ...): the subject's up direction.
    """

    headings: int = 8
    up: str = "auto"

    def __post_init__(self):
        check(self, CaptureError, headings=counts(1, 360))
        if self.up != "auto" and self.up not in _axis_names():
            raise CaptureError(
                f"up {self.up!r}: expected auto or one of {', '.join(_axis_names())}"
            )


@dataclass(frozen=True, eq=False)
class HullFit:
    """Attributes: ``skeleton`` (the fitted joints, metres); ``rms`` (the fit's weighted RMS
    residual, metres); ``heading`` (degrees) and ``start`` (its name: the heading, then the
    limb starts tried from it) of the start it came from; ``rms_by_start``: every start's
    residual (on the coarse search), by name; ``rim_cost_by_start``: the rim cost of those
    compared by it."""

    skeleton: Skeleton
    rms: float
    heading: float
    start: str
    rms_by_start: dict[str, float]
    rim_cost_by_start: dict[str, float]


def _axis_names() -> list[str]:
    return [f"{sign}{axis}" for sign in "+-" for axis in "xyz"]


def up_direction(mesh: Mesh, cameras: list[Camera], up: str = "auto") -> np.ndarray:
    """``(3,)`` unit up direction: a named world axis; else the cameras' image up (``-y`` of
    each camera) where they agree (mean resultant length over 0.7: cameras held upright
    around a subject); else the hull's longest principal axis (a person is taller than wide,
    standing or seated), turned towards the side the cameras are on (they film from about
    head height, above the body's middle). Either is snapped to the nearest world axis within
    25 degrees (calibrations usually have one axis vertical)."""
    if up != "auto":
        return _AXES[_axis_names().index(up)]
    image_up = np.mean([-cam.R[1] for cam in cameras], axis=0)
    if np.linalg.norm(image_up) > 0.7:
        axis = image_up / np.linalg.norm(image_up)
    else:
        centre = mesh.vertices.mean(axis=0)
        _, vectors = np.linalg.eigh((mesh.vertices - centre).T @ (mesh.vertices - centre))
        axis = vectors[:, -1]
        axis = axis if np.mean([(cam.centre - centre) @ axis for cam in cameras]) >= 0 else -axis
    nearest = _AXES[np.argmax(_AXES @ axis)]
    return nearest if nearest @ axis >= np.cos(np.deg2rad(_SNAP_DEGREES)) else axis


def template_radii(template: Skeleton) -> np.ndarray:
    """``(B,)`` radii for a template that gives none: a share of each bone's length."""
    bones = template.positions[template.bones]
    return _RADIUS_SHARE * np.linalg.norm(bones[:, 1] - bones[:, 0], axis=1)


def fit_template(
    template: Skeleton,
    radii: np.ndarray,
    mesh: Mesh,
    up: np.ndarray,
    options: HullFitOptions = HullFitOptions(),
    rims: tuple[np.ndarray, np.ndarray] | None = None,
) -> HullFit:
    """The template fitted to ``mesh`` (the frame's hull, metres), fits compared by their rim
    cost against ``rims`` (the silhouettes' rim rays, origins and directions ``(N, 3)``, as
    :func:`data_tools.skeleton.rims.rim_rays` gives them at the hull's edge length) or, with
    none, by their residual.

    First from ``options.headings`` upright starts in the template's own pose (a human
    template also seated and crouched, :data:`BODY_STARTS`, each scaled to the hull in that
    pose); a human template is then started again from the four best of those with the arms
    set otherwise, and from the three best fits so far with the legs in a stride
    (:data:`LIMB_STARTS`: the ICP does not swing a limb from the A-pose to one held in front
    of the chest). Starts are
    compared on a model and hull sampled twice as coarsely. Fits whose torso is twisted half
    round are dropped (a capsule body's upper torso fits the same turned half round, arms
    hanging); of the others within 10 % of the smallest residual, one whose knees do not bend
    forward is kept (a capsule body's surface is the same seen from the front and from the
    back; its knees are not), and of those within
    ``RIM_TIE`` of the smallest residual the one of smallest cost; each arm is then started
    again on its own from the arm starts, kept where the residual falls clearly or, as small,
    the cost does; the result is fitted at the hull's own sampling."""
    human = set(LIMB_JOINTS) <= set(template.names)
    template = facing_front(template) if human else template
    edge = mesh_resolution(mesh.vertices, mesh.faces)
    observation = coarse_observation(mesh)
    bodies = {
        name: PosedBody.posed(template, radii, shape, mesh, up)
        for name, shape in (BODY_STARTS if human else {"standing": {}}).items()
    }
    coarse = SEARCH_COARSENING * edge
    trackers = {name: body_tracker(b.template, b.radii, coarse) for name, b in bodies.items()}
    fits = {}
    for name, body in bodies.items():
        for heading in np.arange(options.headings) * 360.0 / options.headings:
            start = start_pose(trackers[name].space, body.shape, mesh, up, float(heading))
            fits[f"{heading:g} {name}"] = trackers[name].fit_from(observation, start)

    def tracker(key: str) -> Tracker:
        return trackers[_body_name(key)]

    def twisted(key: str) -> bool:
        return _implausible(tracker(key).space, fits[key][0].pose, up)[0]

    for key in sorted(filter(twisted, fits), key=lambda k: fits[k][1])[:2] if human else ():
        for name, start in zip(
            ("upper turned", "lower turned"), untwisted(tracker(key).space, fits[key][0].pose)
        ):
            fits[f"{key}, {name}"] = tracker(key).fit_from(observation, start)
    for stage, count in (("arms", 4), ("legs", 3)) if human else ():
        straight = [k for k in fits if not twisted(k)] or list(fits)
        for key in sorted(straight, key=lambda k: fits[k][1])[:count]:
            for name, limbs in LIMB_STARTS.items():
                if name.startswith(stage):
                    start = with_limbs(tracker(key).space, fits[key][0].pose, limbs)
                    fits[f"{key}, {name}"] = tracker(key).fit_from(observation, start)
    costs = FitCosts(fits, tracker, lambda key: bodies[_body_name(key)], rims, edge)
    plausible = _plausible(tracker, fits, up) if human else list(fits)
    smallest = min(fits[k][1] for k in plausible)
    key = min((k for k in plausible if fits[k][1] <= RIM_TIE * smallest), key=costs)
    if human:
        key = _shape_by_rims(key, fits, costs, [k for k in fits if not twisted(k)])
    for side in "lr" if human else ():
        key = arm_restarts(tracker(key), observation, fits, key, side, costs.better)
    body = bodies[_body_name(key)]
    final = body_tracker(body.template, body.radii, edge)
    result, rms = final.fit_from(Observation(mesh.vertices, mesh.normals), fits[key][0].pose)
    skeleton = Skeleton(template.names, template.parents, final.space.joints(result.pose))
    by_start = {k: round(r, 5) for k, (_, r) in fits.items()}
    by_cost = {k: round(c, 4) for k, c in costs.known.items()}
    return HullFit(skeleton, rms, float(key.split()[0]), key, by_start, by_cost)


def _body_name(key: str) -> str:
    """The whole-body start a fit's key names: "90 seated, arms out" -> "seated"."""
    return key.split(",")[0].split()[1]


def _shape_by_rims(key: str, fits: dict, costs: FitCosts, straight: list[str]) -> str:
    """``key`` or, where the rims clearly prefer it (:data:`_SHAPE_RIMS`), the best fit of
    another whole-body start among the ``straight`` ones (torso not twisted) whose residual is
    within ``ARM_TIE`` of ``key``'s. Scaled to the hull's height, a shorter start (seated,
    crouched) is larger and thicker than a standing one, and a thick standing subject's hull
    fitted the seated start better (002_05 ``stocky``: 3.6 cm against 4.1, 20.6 cm off the
    truth) while its outlines are a standing person's."""
    best: dict[str, str] = {}
    for k in straight:
        shape = _body_name(k)
        if shape != _body_name(key) and (shape not in best or fits[k][1] < fits[best[shape]][1]):
            best[shape] = k
    others = [k for k in best.values() if fits[k][1] <= ARM_TIE * fits[key][1]]
    chosen = min(others, key=costs, default=key)
    return chosen if costs(chosen) < _SHAPE_RIMS * costs(key) else key


_SHAPE_RIMS = 0.5  # another body shape is taken where its rim cost is under half the kept one's
_TIE = 1.1  # fits within this factor of the smallest residual are equally good
_KNEE_BEND = np.deg2rad(15.0)  # a knee bent more than this is bent one way or the other
# A person turns the shoulders against the hips by 60 degrees at most; a capsule body whose
# upper torso is turned half round fits a symmetric hull (arms hanging) as well as a right one.
_TWIST_LIMIT = np.deg2rad(90.0)


def _plausible(tracker, fits: dict, up: np.ndarray) -> list[str]:
    """The fits whose torso is not twisted past ``_TWIST_LIMIT`` (all, if every one is), of
    those the ones within ``_TIE`` of their smallest residual, and of those the ones with the
    fewest knees bent forward; ``tracker(key)`` is the fit's tracker."""
    faults = {k: _implausible(tracker(k).space, fit.pose, up) for k, (fit, _) in fits.items()}
    upright = [k for k in fits if not faults[k][0]] or list(fits)
    smallest = min(fits[k][1] for k in upright)
    tied = [k for k in upright if fits[k][1] <= _TIE * smallest]
    fewest = min(faults[k][1] for k in tied)
    return [k for k in tied if faults[k][1] == fewest]


def _implausible(space: PoseSpace, pose: Pose, up: np.ndarray) -> tuple[bool, int]:
    """Whether a human pose has its torso twisted past ``_TWIST_LIMIT``, and how many knees
    bend towards where the hips face."""
    at = limb_positions(space, pose)
    return abs(torso_twist(at)[1]) > _TWIST_LIMIT, _knees_forward(at, up)


def _knees_forward(at: dict[str, np.ndarray], up: np.ndarray) -> int:
    """How many knees of a human pose (``at``: limb joint positions) bend towards where the
    hips face."""
    facing = np.cross(at["l_hip"] - at["r_hip"], up)
    facing /= max(np.linalg.norm(facing), 1e-12)
    count = 0
    for side in "lr":
        thigh, shin = (
            at[f"{side}_knee"] - at[f"{side}_hip"],
            at[f"{side}_ankle"] - at[f"{side}_knee"],
        )
        thigh, shin = thigh / np.linalg.norm(thigh), shin / np.linalg.norm(shin)
        bent = np.arccos(np.clip(thigh @ shin, -1, 1)) > _KNEE_BEND
        count += int(bent and (shin - (shin @ thigh) * thigh) @ facing > 0)
    return count
