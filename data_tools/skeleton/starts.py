"""The poses the hull fit starts from: the template turned to face -Y, posed standing, seated
or crouched and scaled to the hull in that pose, its limbs set to other bone directions."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial.transform import Rotation

from recon.mesh import Mesh
from tracking.pose import Pose, PoseSpace
from tracking.skeleton import Skeleton

# Whole-body starts of the human template (template frame: facing -Y, left on +X, up +Z): the
# legs' bone directions as in LIMB_STARTS, after the body is pitched forward by ``pitch``
# degrees about its hips. Each is scaled so that its own height is the hull's (a seated or
# crouched subject is shorter than a standing one of the same size).
BODY_STARTS = {
    "standing": {},
    "seated": {"l_leg": ((0.0, -1.0, 0.0), (0.0, 0.0, -1.0))},
    "crouched": {"pitch": 60.0, "l_leg": ((0.0, -0.95, -0.3), (0.0, 0.35, -0.94))},
    "squatting": {"pitch": 80.0, "l_leg": ((0.0, -0.95, -0.3), (0.0, 0.5, -0.87))},
}


# Starts of the human template besides its own A-pose: per limb, the directions (template
# frame: facing -Y, left on +X, up +Z) of its two bones; the right limb mirrors the left one
# unless it is given.
LIMB_STARTS = {
    "arms down": {"l_arm": ((0.17, 0.0, -0.98), (0.17, 0.0, -0.98))},
    "arms out": {"l_arm": ((1.0, 0.0, 0.0), (1.0, 0.0, 0.0))},
    "arms forward": {"l_arm": ((0.2, -0.5, -0.84), (-0.2, -0.8, 0.56))},
    "arms folded": {"l_arm": ((0.3, -0.3, -0.9), (-0.85, -0.5, 0.15))},
    "arms bent": {"l_arm": ((0.1, 0.0, -1.0), (0.0, -1.0, -0.1))},
    "arms raised": {"l_arm": ((0.3, 0.0, 0.95), (0.1, 0.0, 1.0))},
    "arms to the face": {"l_arm": ((0.15, -0.93, 0.33), (-0.6, 0.0, 0.8))},
    "legs stride left": {
        "l_leg": ((0.0, -0.5, -0.87), (0.0, 0.0, -1.0)),
        "r_leg": ((0.0, 0.34, -0.94), (0.0, 0.5, -0.87)),
    },
    "legs stride right": {
        "l_leg": ((0.0, 0.34, -0.94), (0.0, 0.5, -0.87)),
        "r_leg": ((0.0, -0.5, -0.87), (0.0, 0.0, -1.0)),
    },
}
_CHAINS = {"arm": ("shoulder", "elbow", "hand"), "leg": ("hip", "knee", "ankle")}
LIMB_JOINTS = tuple(f"{s}_{j}" for s in "lr" for chain in _CHAINS.values() for j in chain)


def with_limbs(space: PoseSpace, pose: Pose, limbs: dict) -> Pose:
    """``pose`` with the limbs set to the bone directions of ``limbs``, relative to the
    joint they hang from (world rotations: that joint's, then each bone turned from its
    template direction to the new one)."""
    names, parents, rest = space.skeleton.names, space.skeleton.parents, space.skeleton.positions
    rotations = pose.rotations.copy()
    for side in "lr":
        for limb, parts in _CHAINS.items():
            directions = limbs.get(f"{side}_{limb}")
            if directions is None and f"r_{limb}" not in limbs and not limbs.get("one side"):
                directions = mirrored(limbs.get(f"l_{limb}"), side)
            if directions is None:
                continue
            chain = [names.index(f"{side}_{part}") for part in parts]
            turn = rotations[parents[chain[0]]]
            for joint, child, direction in zip(chain, chain[1:], directions):
                target = np.asarray(direction, dtype=float)
                bone = rest[child] - rest[joint]
                rotations[joint] = turn @ aligning(target / np.linalg.norm(target), bone)
            rotations[chain[2]] = rotations[chain[1]]
    return Pose(pose.root, rotations)


def mirrored(directions, side: str):
    """A left limb's bone directions for ``side`` (the right one mirrors x); ``None`` stays."""
    if directions is None or side == "l":
        return directions
    return [np.array(d) * [-1.0, 1.0, 1.0] for d in directions]


def limb_positions(space: PoseSpace, pose: Pose) -> dict[str, np.ndarray]:
    """The ``(3,)`` positions of a human pose's limb joints (:data:`LIMB_JOINTS`), by name."""
    names, joints = space.skeleton.names, space.joints(pose)
    return {name: joints[names.index(name)] for name in LIMB_JOINTS}


def torso_twist(at: dict[str, np.ndarray]) -> tuple[np.ndarray, float]:
    """The trunk's unit direction (the hips' midpoint to the shoulders') and the angle
    (radians, right-handed about it) the shoulders' line is turned by from the hips'."""
    trunk = (at["l_shoulder"] + at["r_shoulder"] - at["l_hip"] - at["r_hip"]) / 2
    trunk /= max(np.linalg.norm(trunk), 1e-12)
    hips, shoulders = (at[f"l_{j}"] - at[f"r_{j}"] for j in ("hip", "shoulder"))
    hips, shoulders = (v - (v @ trunk) * trunk for v in (hips, shoulders))
    return trunk, float(np.arctan2(np.cross(hips, shoulders) @ trunk, hips @ shoulders))


def untwisted(space: PoseSpace, pose: Pose) -> tuple[Pose, Pose]:
    """A human pose with the shoulders turned onto the hips' line: its upper body (the chest
    and what hangs from it) turned about the trunk, and its lower body (the pelvis and the
    legs) turned the other way instead."""
    trunk, angle = torso_twist(limb_positions(space, pose))
    turn = Rotation.from_rotvec(-angle * trunk).as_matrix()
    upper = _subtree(space.skeleton, space.skeleton.index("chest"))
    turned_upper, turned_lower = pose.rotations.copy(), pose.rotations.copy()
    turned_upper[upper] = turn @ turned_upper[upper]
    turned_lower[~upper] = turn.T @ turned_lower[~upper]
    return Pose(pose.root, turned_upper), Pose(pose.root, turned_lower)


def _subtree(skeleton: Skeleton, joint: int) -> np.ndarray:
    """``(J,) bool``: ``joint`` and the joints below it."""

    def below(k: int) -> bool:
        while k >= 0 and k != joint:
            k = skeleton.parents[k]
        return k == joint

    return np.array([below(k) for k in range(skeleton.n_joints)])


def torso_frame(skeleton: Skeleton) -> np.ndarray:
    """``(3, 3)``: the rotation taking the template's upright torso (up +Z along the chest to
    the neck, the shoulders' line along +X) to a human skeleton's: how far its upper body is
    bent (limb starts are written for the template's)."""
    at = dict(zip(skeleton.names, skeleton.positions))
    up = at["neck"] - at["chest"]
    up /= np.linalg.norm(up)
    across = at["l_shoulder"] - at["r_shoulder"]
    across -= (across @ up) * up
    across /= np.linalg.norm(across)
    return np.column_stack([across, np.cross(up, across), up])


def facing_front(template: Skeleton) -> Skeleton:
    """A human template turned about +Z so that its left hip lies on +X of its right one: the
    frame (facing -Y) :data:`LIMB_STARTS` are written in (a skeleton.json of a recorded frame
    faces wherever its subject did)."""
    turn = facing_turn(template)
    return Skeleton(template.names, template.parents, template.positions @ turn.T)


def facing_turn(skeleton: Skeleton) -> np.ndarray:
    """``(3, 3)``: the rotation about +Z that puts a human skeleton's left hip on +X of its
    right one; none for a skeleton without the two hips (a template of another body keeps
    its own facing)."""
    if not {"l_hip", "r_hip"} <= set(skeleton.names):
        return np.eye(3)
    across = (
        skeleton.positions[skeleton.index("l_hip")] - skeleton.positions[skeleton.index("r_hip")]
    )
    return Rotation.from_rotvec([0.0, 0.0, -np.arctan2(across[1], across[0])]).as_matrix()


@dataclass(frozen=True, eq=False)
class PosedBody:
    """A whole-body start: the template scaled to the hull in that shape, its radii and the
    shape's rotations (template frame, ``(J, 3, 3)``)."""

    template: Skeleton
    radii: np.ndarray
    shape: np.ndarray

    @classmethod
    def posed(cls, template, radii, shape: dict, mesh: Mesh, up: np.ndarray) -> PosedBody:
        space = PoseSpace(template)
        rest = Pose(np.zeros(3), np.tile(np.eye(3), (template.n_joints, 1, 1)))
        pitch = Rotation.from_rotvec([np.deg2rad(shape.get("pitch", 0.0)), 0.0, 0.0])
        pitched = Pose(rest.root, pitch.as_matrix() @ rest.rotations)
        legs = {k: [pitch.inv().apply(d) for d in v] for k, v in shape.items() if k != "pitch"}
        rotations = with_limbs(space, pitched, legs).rotations
        scale = _scale(template, radii, space.joints(Pose(rest.root, rotations)), mesh, up)
        scaled = Skeleton(template.names, template.parents, template.positions * scale)
        return cls(scaled, radii * scale, rotations)


def _scale(template: Skeleton, radii: np.ndarray, posed: np.ndarray, mesh: Mesh, up) -> float:
    """How much larger the hull is than the template posed at ``posed`` (``(J, 3)``), by their
    heights (joints and capsules) along ``up`` and +Z."""
    ends = posed[template.bones][:, :, 2]
    tall = (
        max(posed[:, 2].max(), (ends.max(axis=1) + radii).max()) - (ends.min(axis=1) - radii).min()
    )
    heights = mesh.vertices @ up
    return float(heights.max() - heights.min()) / float(tall)


def start_pose(space: PoseSpace, shape: np.ndarray, mesh: Mesh, up: np.ndarray, heading: float):
    """The template in ``shape`` (its rotations, template frame) stood along ``up``, turned by
    ``heading`` degrees about it, its joints' box centred on the hull's box."""
    turn = Rotation.from_rotvec(np.deg2rad(heading) * up).as_matrix() @ aligning(up)
    rotations = turn @ shape
    posed = space.joints(Pose(np.zeros(3), rotations))
    root = 0.5 * (mesh.vertices.max(axis=0) + mesh.vertices.min(axis=0))
    return Pose(root - 0.5 * (posed.max(axis=0) + posed.min(axis=0)), rotations)


def aligning(up: np.ndarray, z: np.ndarray | None = None) -> np.ndarray:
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
