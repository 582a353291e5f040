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
    residual, metres); ``heading`` (degrees) of the start it came from; ``rms_by_heading``."""

    skeleton: Skeleton
    rms: float
    heading: float
    rms_by_heading: dict[float, float]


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
    """The template fitted to ``mesh`` (the frame's hull, metres) from ``options.headings``
    upright starts; the one with the smallest residual is kept."""
    template, radii = _scaled(template, radii, mesh, up)
    tracker = _tracker(template, radii, mesh_resolution(mesh.vertices, mesh.faces))
    observation = Observation(mesh.vertices, mesh.normals)
    fits = {}
    for heading in np.arange(options.headings) * 360.0 / options.headings:
        start = _start(tracker.space, mesh, up, heading)
        result, rms = tracker.fit_from(observation, start)
        fits[float(heading)] = (rms, result.pose)
    heading = min(fits, key=lambda h: fits[h][0])
    rms, pose = fits[heading]
    skeleton = Skeleton(template.names, template.parents, tracker.space.joints(pose))
    return HullFit(skeleton, rms, heading, {h: r for h, (r, _) in fits.items()})


def refit(skeleton: Skeleton, radii: np.ndarray, mesh: Mesh) -> tuple[Skeleton, float]:
    """``skeleton`` (already near the subject) fitted to ``mesh`` from its own pose, bone
    lengths kept: the joints and the residual (metres)."""
    tracker = _tracker(skeleton, radii, mesh_resolution(mesh.vertices, mesh.faces))
    result, rms = tracker.fit_from(Observation(mesh.vertices, mesh.normals), tracker.space.rest())
    joints = tracker.space.joints(result.pose)
    return Skeleton(skeleton.names, skeleton.parents, joints), rms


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


def _aligning(up: np.ndarray) -> np.ndarray:
    """A rotation taking +Z to ``up``."""
    z = np.array([0.0, 0.0, 1.0])
    axis = np.cross(z, up)
    if np.linalg.norm(axis) < 1e-9:
        return np.eye(3) if up @ z > 0 else np.diag([1.0, -1.0, -1.0])
    angle = np.arctan2(np.linalg.norm(axis), z @ up)
    return Rotation.from_rotvec(angle * axis / np.linalg.norm(axis)).as_matrix()
