"""A capsule human, 1.75 m tall, doing contact-heavy moves over 24 frames.

16 joints, 15 capsules (the lower and the upper torso, the head with the neck, clavicles, upper
arms, forearms with the hand, the two halves of the pelvis, thighs and shins; the head has a
face; each bone is named
after its child joint: the upper torso is "neck"), standing on the
floor (z = 0) facing -Y, its left on +X. Frame 0 is the reference pose: a relaxed A-pose, arms
well away from the body, where a tracker builds its model. Then hands on hips (t3-t4), through
arms held forward (t6) to arms folded across the chest (t8-t9: the left forearm against the
chest, the right one on top of it), the right hand on the left shoulder (t12-t13, the left arm
hanging), the right arm unwinding in front (t17) and back to the A-pose (t21-t23). Meanwhile
the body sways, dips and turns by up to 30 degrees; the feet pivot on the floor and the knees
follow by two-bone IK. Frame 23 equals frame 0.

Each arm pose is set by a shoulder rotation (rotation vector, relative to the chest) and an elbow
bend. Key poses are found by IK towards elbow and hand targets; in the contact poses one shoulder
angle is then solved so that the intended capsules are ``CONTACT_GAP`` apart (the arms and the
pelvis move rigidly with the root, so the gap holds at every frame of the pose). Frames in
between interpolate the arm parameters with a monotone cubic (PCHIP) through the key poses.
"""

from __future__ import annotations

import numpy as np
from scipy.interpolate import PchipInterpolator
from scipy.optimize import brentq, least_squares
from scipy.spatial.transform import Rotation

from data_tools.synth.body import CapsuleBody, Pose
from data_tools.synth.cameras import ring_cameras
from data_tools.synth.legs import plant_leg
from data_tools.synth.measure import part_gap
from data_tools.synth.scene import SynthScene
from data_tools.synth.texture import body_textures
from tracking.human import TEMPLATE
from tracking.kinematics import world_rotations
from tracking.skeleton import Skeleton

N_FRAMES = 24
CONTACT_GAP = 0.005  # metres, between the capsules meant to touch
FRONT = np.array([0.0, -1.0, 0.0])
_A_POSE_DEG = 40.0  # arms down and out, from the vertical

# mvcap's human template (tracking/human.py): its bone radii, and its joints except the elbows
# and hands, which hang from the shoulders in the A-pose (_arm_joint)
_HUNG = ("l_elbow", "l_hand", "r_elbow", "r_hand")
_JOINTS = {
    name: (parent, None if name in _HUNG else position, radius)
    for name, (parent, position, radius) in TEMPLATE.items()
}
_ARM = (0.30, 0.34)  # upper arm, forearm to the hand's centre (metres)

# Arm key poses: side -> (elbow target, hand target), reference coordinates (metres).
_KEYS = {
    "a_pose": None,
    "hands_on_hips": {
        "l": ((0.40, 0.07, 1.22), (0.20, 0.0, 0.96)),
        "r": ((-0.40, 0.07, 1.22), (-0.20, 0.0, 0.96)),
    },
    "arms_forward": {
        "l": ((0.24, -0.06, 1.14), (0.14, -0.38, 1.12)),
        "r": ((-0.24, -0.06, 1.16), (-0.14, -0.38, 1.25)),
    },
    "arms_folded": {
        "l": ((0.21, -0.13, 1.15), (-0.11, -0.19, 1.12)),
        "r": ((-0.21, -0.19, 1.23), (0.13, -0.24, 1.22)),
    },
    "hand_on_shoulder": {
        "l": ((0.25, 0.0, 1.13), (0.31, -0.05, 0.80)),
        "r": ((-0.03, -0.25, 1.36), (0.17, -0.03, 1.52)),
    },
    "unwind": {
        "l": ((0.31, 0.0, 1.17), (0.45, -0.03, 0.88)),
        "r": ((-0.35, -0.12, 1.25), (-0.25, -0.42, 1.28)),
    },
}
# Contacts solved in each key pose, in order: (side that moves, its bone, the other bone, axis of
# the shoulder rotation that closes the gap).
_CONTACTS = {
    "hands_on_hips": [
        ("l", "l_hand", "l_hip", (0.0, 1.0, 0.0)),
        ("r", "r_hand", "r_hip", (0.0, 1.0, 0.0)),
    ],
    "arms_folded": [
        ("l", "l_hand", "neck", (1.0, 0.0, 0.0)),
        ("r", "r_hand", "l_hand", (1.0, 0.0, 0.0)),
    ],
    "hand_on_shoulder": [("r", "r_hand", "l_shoulder", (0.0, 1.0, 0.0))],
}
# (frame, key pose) through which the arms move; a pose held over two frames is a contact hold.
_ANCHORS = [
    (0, "a_pose"),
    (3, "hands_on_hips"),
    (4, "hands_on_hips"),
    (6, "arms_forward"),
    (8, "arms_folded"),
    (9, "arms_folded"),
    (12, "hand_on_shoulder"),
    (13, "hand_on_shoulder"),
    (17, "unwind"),
    (21, "a_pose"),
    (22, "a_pose"),
    (23, "a_pose"),
]


def make_humanoid(seed: int = 0, n_cameras: int = 15, resolution=(1024, 768)) -> SynthScene:
    """The scene; ``seed`` sets the textures and the camera jitter, the motion is fixed.

    ``notes["moves"]`` maps each key pose to its frames, ``notes["contacts"]`` each contact pose
    to the bone pairs that touch in it (also listed in ``non_adjacent``).
    """
    rng = np.random.default_rng(seed)
    skeleton = humanoid_skeleton()
    radii = np.array([_JOINTS[name][2] for name in skeleton.bone_names])
    body = CapsuleBody(skeleton, radii, body_textures(skeleton, radii, rng))
    keys = {name: _key_pose(body, name) for name in _KEYS}
    motion = _arm_motion(keys)
    poses = [_pose(body, motion(t), t) for t in range(N_FRAMES)]
    cameras = ring_cameras(
        n_cameras,
        target=[0, 0, 0.9],
        distance=4.5,
        elevations_deg=(-3, 6, 15),
        resolution=resolution,
        rng=rng,
    )
    bone = {name: b for b, name in enumerate(skeleton.bone_names)}
    contacts = {
        name: [sorted((bone[a], bone[b])) for _, a, b, _ in pairs]
        for name, pairs in _CONTACTS.items()
    }
    moves = {name: [t for t, key in _ANCHORS if key == name] for name in _KEYS}
    return SynthScene(
        name="humanoid",
        body=body,
        poses=poses,
        cameras=cameras,
        frame_ids=[f"{t:06d}" for t in range(N_FRAMES)],
        non_adjacent=[tuple(pair) for pairs in contacts.values() for pair in pairs],
        notes={
            "contact_frames": sorted(t for name in contacts for t in moves[name]),
            "moves": moves,
            "contacts": contacts,
        },
    )


def humanoid_skeleton() -> Skeleton:
    """The 16-joint skeleton in its reference pose (the A-pose), metres."""
    names = tuple(_JOINTS)
    positions = {}
    for name, (_, position, _) in _JOINTS.items():
        positions[name] = np.array(position) if position else _arm_joint(name, positions)
    parents = [names.index(p) if p else -1 for p, _, _ in _JOINTS.values()]
    return Skeleton(names, parents, np.stack([positions[n] for n in names]))


def _arm_joint(name: str, positions: dict) -> np.ndarray:
    """Elbow or hand of the straight arm hanging ``_A_POSE_DEG`` out from the vertical."""
    side, part = name.split("_")
    a = np.deg2rad(_A_POSE_DEG)
    direction = np.array([np.sin(a) if side == "l" else -np.sin(a), 0.0, -np.cos(a)])
    parent = _JOINTS[name][0]
    return positions[parent] + direction * _ARM[0 if part == "elbow" else 1]


def _key_pose(body: CapsuleBody, name: str) -> dict[str, np.ndarray]:
    """Arm parameters ``side -> (4,)`` (shoulder rotation vector, elbow bend) of a key pose."""
    if _KEYS[name] is None:
        return {side: np.zeros(4) for side in "lr"}
    arms = {side: _ik(body.skeleton, side, *targets) for side, targets in _KEYS[name].items()}
    for side, bone_a, bone_b, axis in _CONTACTS.get(name, []):
        arms[side] = _solve_contact(body, arms, side, bone_a, bone_b, np.array(axis))
    return arms


def _ik(skeleton: Skeleton, side: str, elbow, hand) -> np.ndarray:
    """Arm parameters that put the hand on ``hand`` and the elbow near ``elbow`` (metres)."""

    def residuals(x):
        elbow_at, hand_at = _arm_points(skeleton, side, x)
        return np.concatenate([10 * (hand_at - hand), elbow_at - elbow])

    bounds = ([-np.pi] * 3 + [0.0], [np.pi] * 3 + [2.6])
    return least_squares(residuals, np.array([0, 0, 0, 1.0]), bounds=bounds).x


def _rest_arm(skeleton: Skeleton, side: str) -> np.ndarray:
    """``(3, 3)`` reference shoulder, elbow and hand positions of one side."""
    return skeleton.positions[
        [skeleton.index(f"{side}_{p}") for p in ("shoulder", "elbow", "hand")]
    ]


def _elbow_axis(skeleton: Skeleton, side: str) -> np.ndarray:
    """Hinge axis of the elbow (reference frame): bending brings the forearm to the front."""
    shoulder, elbow, _ = _rest_arm(skeleton, side)
    axis = np.cross(elbow - shoulder, FRONT)
    return axis / np.linalg.norm(axis)


def _arm_local(skeleton: Skeleton, side: str, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Local rotations ``(3, 3)`` of the shoulder and the elbow from arm parameters ``(4,)``."""
    bend = Rotation.from_rotvec(x[3] * _elbow_axis(skeleton, side))
    return Rotation.from_rotvec(x[:3]).as_matrix(), bend.as_matrix()


def _arm_points(skeleton: Skeleton, side: str, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Elbow and hand positions ``(3,)`` (reference frame, chest at rest) for parameters ``x``."""
    shoulder, elbow, hand = _rest_arm(skeleton, side)
    R_shoulder, R_elbow = _arm_local(skeleton, side, x)
    elbow_at = shoulder + R_shoulder @ (elbow - shoulder)
    return elbow_at, elbow_at + R_shoulder @ R_elbow @ (hand - elbow)


def _solve_contact(
    body: CapsuleBody, arms: dict, side: str, bone_a: str, bone_b: str, axis: np.ndarray
) -> np.ndarray:
    """Parameters of arm ``side`` turned at the shoulder about ``axis`` (reference frame) by the
    angle nearest zero that leaves ``CONTACT_GAP`` between bones ``bone_a`` and ``bone_b``."""
    names = body.skeleton.bone_names
    a, b = names.index(bone_a), names.index(bone_b)

    def turned(angle):
        x = arms[side].copy()
        x[:3] = (Rotation.from_rotvec(angle * axis) * Rotation.from_rotvec(x[:3])).as_rotvec()
        return x

    def excess(angle):
        pose = _arm_pose(body, arms | {side: turned(angle)})
        return part_gap(body, pose, a, b) - CONTACT_GAP

    return turned(brentq(excess, *_bracket(excess), xtol=1e-10))


def _bracket(f, step=0.02, limit=0.6) -> tuple[float, float]:
    """An interval around 0 (radians) over which ``f`` changes sign, the nearest found."""
    for end in np.arange(step, limit, step):
        for lo, hi in ((0.0, end), (-end, 0.0)):
            if f(lo) * f(hi) <= 0:
                return lo, hi
    raise ValueError("no contact within reach")


def _arm_pose(body: CapsuleBody, arms: dict[str, np.ndarray]) -> Pose:
    """The reference pose with the arms set by ``arms`` (root and legs at rest)."""
    skeleton = body.skeleton
    local = np.tile(np.eye(3), (skeleton.n_joints, 1, 1))
    for side, x in arms.items():
        local[skeleton.index(f"{side}_shoulder")], local[skeleton.index(f"{side}_elbow")] = (
            _arm_local(skeleton, side, x)
        )
    return Pose(skeleton.positions[0].copy(), world_rotations(skeleton, local))


def _arm_motion(keys: dict) -> PchipInterpolator:
    """Arm parameters ``(8,)`` (left then right) as a smooth, overshoot-free function of time."""
    frames = [t for t, _ in _ANCHORS]
    values = [np.concatenate([keys[name]["l"], keys[name]["r"]]) for _, name in _ANCHORS]
    return PchipInterpolator(frames, np.stack(values))


def _root(t: int) -> tuple[np.ndarray, float]:
    """Root offset ``(3,)`` from the reference (metres) and yaw (radians) at frame ``t``."""
    phase = 2 * np.pi * t / (N_FRAMES - 1)
    offset = np.array(
        [0.04 * np.sin(phase), 0.03 * np.sin(0.5 * phase), -0.03 * np.sin(0.5 * phase) ** 2]
    )
    return offset, np.deg2rad(30.0) * np.sin(phase)


def _pose(body: CapsuleBody, arms: np.ndarray, t: int) -> Pose:
    """Frame ``t`` with arm parameters ``arms`` ``(8,)``: body turned and moved, feet planted."""
    skeleton = body.skeleton
    arm_pose = _arm_pose(body, {"l": arms[:4], "r": arms[4:]})
    offset, yaw = _root(t)
    turn = Rotation.from_rotvec([0.0, 0.0, yaw]).as_matrix()
    rotations = np.einsum("ij,njk->nik", turn, arm_pose.rotations)
    root = skeleton.positions[0] + offset
    for side in "lr":
        plant_leg(skeleton, side, root, rotations, FRONT)
    return Pose(root, rotations)
