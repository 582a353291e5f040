"""A template skeleton fitted to a frame's visual hull by the articulated tracker.

The template (the human one, or any skeleton.json with rough bone lengths, standing along its
own +Z) is scaled to the hull's height along the up direction, placed over the hull and turned
to several headings; from each start the tracker (plain ICP: the hull has no photo-
consistency) fits a capsule body around the template's bones to the hull, and the fit with
the smallest residual is kept. Bone lengths stay the template's (scaled): the fit finds the
pose, :mod:`data_tools.skeleton.centring` then moves the joints onto the hull's medial axis.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial.transform import Rotation

from data_tools.errors import CaptureError
from recon.camera import Camera
from recon.mesh import Mesh
from tracking.human import capsule_surface
from tracking.model import build_model, mesh_resolution
from tracking.observation import Observation
from tracking.pose import Pose, PoseSpace
from tracking.skeleton import Skeleton
from tracking.template import TemplateOptions
from tracking.tracker import Tracker, TrackOptions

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
        if self.headings < 1:
            raise CaptureError(f"headings {self.headings}: must be >= 1")
        if self.up != "auto" and self.up not in _axis_names():
            raise CaptureError(
                f"up {self.up!r}: expected auto or one of {', '.join(_axis_names())}"
            )


@dataclass(frozen=True, eq=False)
class HullFit:
    """Attributes: ``skeleton`` (the fitted joints, metres); ``rms`` (the fit's weighted RMS
    residual, metres); ``heading`` (degrees) and ``arms`` of the start it came from;
    ``rms_by_start``: every start's residual, by ``"heading arms"``."""

    skeleton: Skeleton
    rms: float
    heading: float
    arms: str
    rms_by_start: dict[str, float]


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
) -> HullFit:
    """The template fitted to ``mesh`` (the frame's hull, metres): first from
    ``options.headings`` upright starts in the template's own pose, then, for the two best
    headings, with the arms of a human template set otherwise (:data:`ARM_STARTS`: the ICP
    does not swing an arm from the A-pose to one held in front of the chest); the fit with
    the smallest residual is kept."""
    template, radii = _scaled(template, radii, mesh, up)
    tracker = _tracker(template, radii, mesh_resolution(mesh.vertices, mesh.faces))
    observation = Observation(mesh.vertices, mesh.normals)
    fits = {}
    for heading in np.arange(options.headings) * 360.0 / options.headings:
        start = _start(tracker.space, mesh, up, float(heading))
        fits[(float(heading), "template")] = tracker.fit_from(observation, start)
    best = sorted(fits, key=lambda key: fits[key][1])[:2]
    for heading, _ in best if set(ARM_JOINTS) <= set(template.names) else ():
        for arms in ARM_STARTS:
            start = _with_arms(tracker.space, _start(tracker.space, mesh, up, heading), arms)
            fits[(heading, arms)] = tracker.fit_from(observation, start)
    key = min(fits, key=lambda k: fits[k][1])
    result, rms = fits[key]
    skeleton = Skeleton(template.names, template.parents, tracker.space.joints(result.pose))
    by_start = {f"{h:g} {arms}": round(r, 5) for (h, arms), (_, r) in fits.items()}
    return HullFit(skeleton, rms, key[0], key[1], by_start)


# Arm starts of the human template besides its own A-pose: for each arm, the directions
# (template frame: facing -Y, left on +X, up +Z) of the upper arm and of the forearm.
ARM_STARTS = {
    "down": ((0.17, 0.0, -0.98), (0.17, 0.0, -0.98)),
    "out": ((1.0, 0.0, 0.0), (1.0, 0.0, 0.0)),
    "forward": ((0.2, -0.5, -0.84), (-0.2, -0.8, 0.56)),
    "folded": ((0.3, -0.3, -0.9), (-0.85, -0.5, 0.15)),
}
ARM_JOINTS = ("l_shoulder", "l_elbow", "l_hand", "r_shoulder", "r_elbow", "r_hand")


def _with_arms(space: PoseSpace, pose: Pose, arms: str) -> Pose:
    """``pose`` with both arms turned to ``ARM_STARTS[arms]`` (world rotations: the body's
    turn, then each bone from its template direction to the new one)."""
    names, rest = space.skeleton.names, space.skeleton.positions
    turn = pose.rotations[0]
    rotations = pose.rotations.copy()
    for side, mirror in (("l", 1.0), ("r", -1.0)):
        chain = [names.index(f"{side}_{part}") for part in ("shoulder", "elbow", "hand")]
        for joint, child, direction in zip(chain, chain[1:], ARM_STARTS[arms]):
            target = np.array(direction) * [mirror, 1.0, 1.0]
            rotations[joint] = turn @ _aligning(
                target / np.linalg.norm(target), rest[child] - rest[joint]
            )
        rotations[chain[2]] = rotations[chain[1]]
    return Pose(pose.root, rotations)


def _tracker(template: Skeleton, radii: np.ndarray, edge: float) -> Tracker:
    vertices, normals, faces = capsule_surface(template, radii, edge)
    model = build_model(template, vertices, normals, faces, options=TemplateOptions(fit=False))
    return Tracker(model, TrackOptions(method="icp"))


def _scaled(template: Skeleton, radii: np.ndarray, mesh: Mesh, up: np.ndarray):
    """The template scaled so that its height (joints and capsules, along +Z) is the hull's
    along ``up``."""
    z = template.positions[:, 2]
    ends = template.positions[template.bones][:, :, 2]
    tall = float(max(z.max(), (ends.max(axis=1) + radii).max()) - (ends.min(axis=1) - radii).min())
    heights = mesh.vertices @ up
    scale = float(heights.max() - heights.min()) / tall
    return Skeleton(template.names, template.parents, template.positions * scale), radii * scale


def _start(space: PoseSpace, mesh: Mesh, up: np.ndarray, heading: float) -> Pose:
    """The template stood along ``up``, turned by ``heading`` degrees about it, its joints'
    box centred on the hull's box."""
    turn = Rotation.from_rotvec(np.deg2rad(heading) * up).as_matrix() @ _aligning(up)
    rest = space.skeleton.positions
    posed = (rest - rest[0]) @ turn.T
    root = 0.5 * (mesh.vertices.max(axis=0) + mesh.vertices.min(axis=0))
    root = root - 0.5 * (posed.max(axis=0) + posed.min(axis=0))
    return Pose(root, np.tile(turn, (space.skeleton.n_joints, 1, 1)))


def _aligning(up: np.ndarray, z: np.ndarray | None = None) -> np.ndarray:
    """A rotation taking the direction ``z`` (default +Z) to the unit ``up``."""
    z = np.array([0.0, 0.0, 1.0]) if z is None else z / np.linalg.norm(z)
    axis = np.cross(z, up)
    if np.linalg.norm(axis) < 1e-9:  # parallel, or opposite: half a turn about a normal
        normal = np.cross(z, [1.0, 0, 0] if abs(z[0]) < 0.9 else [0, 1.0, 0])
        return (
            np.eye(3)
            if up @ z > 0
            else Rotation.from_rotvec(np.pi * normal / np.linalg.norm(normal)).as_matrix()
        )
    angle = np.arctan2(np.linalg.norm(axis), z @ up)
    return Rotation.from_rotvec(angle * axis / np.linalg.norm(axis)).as_matrix()
