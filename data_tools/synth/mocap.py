"""Real motion capture (BVH) on mvcap's 16-joint human skeleton, mapped by joint name.

A :class:`Rig` is a small table: for each skeleton joint (the humanoid's names), the rig joints
whose mean is its position and the rig joint whose world rotation moves the bones that leave it.
Adding a rig is adding a table to ``RIGS``.

Retargeting keeps the motion's rotations: a skeleton joint ``j`` driven by rig joint ``m`` has the
world rotation ``R_j(t) = G_m(t) Q_m^T``, where ``Q_m`` is what ``G_m`` is in the reference pose,
so limb twists come through. Each bone's reference vector, seen in ``m``'s frame, is the mean over
the clip of ``G_m(t)^T (p_child(t) - p_j(t))``: where the child hangs directly off ``m`` this is
its constant BVH offset and the posed bone is exact; where rig joints lie in between (the spine,
the neck, the wrist) it is the least-squares fit and the bone is off by what they bend.

The reference pose is a T-pose built from the clip's first frame (the shared CMU clips hold no
T-pose: their frame 0 is an ordinary frame of the motion): the body turned upright, facing -Y
with its left on +X, the spine straightened, arms straight out sideways and legs straight down,
the pelvis over the origin and the ankles on z = 0; the neck and head keep their frame-0 turn
relative to the chest.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation

from checks.numbers import between, within
from data_tools.capture.timing import FRAME_RATES
from data_tools.errors import CaptureError
from data_tools.files.bvh import BvhMotion, read_bvh
from data_tools.synth.body import Pose
from tracking.skeleton import Skeleton

# Skeleton joints and parents, the humanoid's (data_tools.synth.humanoid).
PARENTS = {
    "pelvis": None,
    "chest": "pelvis",
    "neck": "chest",
    "head": "neck",
    "l_shoulder": "chest",
    "l_elbow": "l_shoulder",
    "l_hand": "l_elbow",
    "r_shoulder": "chest",
    "r_elbow": "r_shoulder",
    "r_hand": "r_elbow",
    "l_hip": "pelvis",
    "l_knee": "l_hip",
    "l_ankle": "l_knee",
    "r_hip": "pelvis",
    "r_knee": "r_hip",
    "r_ankle": "r_knee",
}
# (x, y, z) -> (x, -z, y): +Y up to +Z up, right-handed; a rig facing +Z then faces -Y.
Y_UP_TO_Z_UP = np.array([[1.0, 0, 0], [0, 0, -1.0], [0, 1.0, 0]])
# Joints stood upright in the reference: (their bone along +Z, the pair of bones whose ends'
# difference, right to left, lies along +X).
_UPRIGHT = {"pelvis": ("chest", "l_hip", "r_hip"), "chest": ("neck", "l_shoulder", "r_shoulder")}
# Joints whose bone to their first child is straightened along a direction in the reference.
_STRAIGHT = {
    "l_shoulder": (1.0, 0, 0),
    "l_elbow": (1.0, 0, 0),
    "r_shoulder": (-1.0, 0, 0),
    "r_elbow": (-1.0, 0, 0),
    "l_hip": (0, 0, -1.0),
    "l_knee": (0, 0, -1.0),
    "r_hip": (0, 0, -1.0),
    "r_knee": (0, 0, -1.0),
}


@dataclass(frozen=True, eq=False)
class Rig:
    """How one BVH rig stands for the skeleton.

    Attributes:
        name: the rig's name, for messages.
        unit: metres per file unit.
        joints: skeleton joint -> (rig joints whose mean is its position, rig joint whose world
            rotation turns its bones).
        axes: ``(3, 3)`` rotation from the file's world axes to mvcap's (+Z up).
    """

    name: str
    unit: float
    joints: dict[str, tuple[tuple[str, ...], str]]
    axes: np.ndarray = field(default_factory=Y_UP_TO_Z_UP.copy)

    @property
    def needs(self) -> list[str]:
        """Every rig joint the table uses, in table order."""
        names = [n for positions, rotation in self.joints.values() for n in (*positions, rotation)]
        return list(dict.fromkeys(names))


def _cc_joints() -> dict[str, tuple[tuple[str, ...], str]]:
    """iClone Character Creator: the pelvis at the root turned with Pelvis (the thighs hang off
    it), the chest at Spine01 turned with Spine02 (the rib cage), the neck at its base turned
    with NeckTwist02, the head between the skull's base and the eyes, the hand between the
    wrist and the middle finger's knuckle, turned with the wrist."""
    c = "CC_Base_"
    joints = {
        "pelvis": ((f"{c}Hip",), f"{c}Pelvis"),
        "chest": ((f"{c}Spine01",), f"{c}Spine02"),
        "neck": ((f"{c}NeckTwist01",), f"{c}NeckTwist02"),
        "head": ((f"{c}Head", f"{c}L_Eye", f"{c}R_Eye"), f"{c}Head"),
    }
    for s in "LR":
        side = s.lower()
        joints |= {
            f"{side}_shoulder": ((f"{c}{s}_Upperarm",), f"{c}{s}_Upperarm"),
            f"{side}_elbow": ((f"{c}{s}_Forearm",), f"{c}{s}_Forearm"),
            f"{side}_hand": ((f"{c}{s}_Hand", f"{c}{s}_Mid1"), f"{c}{s}_Hand"),
            f"{side}_hip": ((f"{c}{s}_Thigh",), f"{c}{s}_Thigh"),
            f"{side}_knee": ((f"{c}{s}_Calf",), f"{c}{s}_Calf"),
            f"{side}_ankle": ((f"{c}{s}_Foot",), f"{c}{s}_Foot"),
        }
    return joints


def _cmu_joints() -> dict[str, tuple[tuple[str, ...], str]]:
    """CMU's own BVH conversion (Hips, LeftUpLeg, ...), the same choices as for iClone."""
    joints = {
        "pelvis": (("Hips",), "Hips"),
        "chest": (("Spine",), "Spine1"),
        "neck": (("Neck",), "Neck1"),
        "head": (("Head", "Head End Site"), "Head"),
    }
    for side, s in (("l", "Left"), ("r", "Right")):
        joints |= {
            f"{side}_shoulder": ((f"{s}Arm",), f"{s}Arm"),
            f"{side}_elbow": ((f"{s}ForeArm",), f"{s}ForeArm"),
            f"{side}_hand": ((f"{s}Hand", f"{s}FingerBase"), f"{s}Hand"),
            f"{side}_hip": ((f"{s}UpLeg",), f"{s}UpLeg"),
            f"{side}_knee": ((f"{s}Leg",), f"{s}Leg"),
            f"{side}_ankle": ((f"{s}Foot",), f"{s}Foot"),
        }
    return joints


# The CMU unit is the ASF files' (length 0.45: 1/0.45 inch), kept by the usual BVH conversion.
RIGS = (Rig("iClone CC_Base", 0.01, _cc_joints()), Rig("CMU", 0.0254 / 0.45, _cmu_joints()))


@dataclass(frozen=True)
class MappedMotion:
    """A clip on the skeleton's joints, mvcap's world axes.

    Attributes:
        rig: the rig it was mapped from.
        frame_time: seconds per frame.
        positions: ``(T, 16, 3) float64`` joint positions, metres, joints in ``PARENTS`` order.
        rotations: ``(T, 16, 3, 3) float64`` world rotation of each joint's rotation source.
    """

    rig: Rig
    frame_time: float
    positions: np.ndarray
    rotations: np.ndarray

    @property
    def n_frames(self) -> int:
        return len(self.positions)


def read_mocap(path: Path) -> MappedMotion:
    """Read a BVH clip of a known rig and map it onto the skeleton; its frame rate must be
    one mvcap takes (:data:`~data_tools.capture.timing.FRAME_RATES`)."""
    motion = read_bvh(path)
    frame_times = between(1 / FRAME_RATES.high, 1 / FRAME_RATES.low)
    within(f"{path}: Frame Time", motion.frame_time, frame_times, CaptureError, "seconds")
    return map_motion(motion, find_rig(motion.names, path))


def find_rig(names: list[str], path: Path) -> Rig:
    """The first rig of ``RIGS`` whose joints are all among ``names``."""
    for rig in RIGS:
        if set(rig.needs) <= set(names):
            return rig
    wanted = "; or ".join(f"{rig.name}: {', '.join(rig.needs)}" for rig in RIGS)
    raise CaptureError(f"{path}: unknown BVH rig, it needs the joints of {wanted}")


def map_motion(motion: BvhMotion, rig: Rig) -> MappedMotion:
    """Positions (metres, mean of the mapped rig joints) and rotations, axes converted."""
    index = {name: i for i, name in enumerate(motion.names)}
    positions = np.stack(
        [motion.positions[:, [index[n] for n in rig.joints[j][0]]].mean(axis=1) for j in PARENTS],
        axis=1,
    )
    rotations = motion.rotations[:, [index[rig.joints[j][1]] for j in PARENTS]]
    C = rig.axes
    return MappedMotion(
        rig,
        motion.frame_time,
        rig.unit * positions @ C.T,
        np.einsum("ij,tnjk,lk->tnil", C, rotations, C),
    )


@dataclass(frozen=True, eq=False)
class Retarget:
    """The skeleton in its reference pose and what the motion's rotations are in it.

    Attributes:
        skeleton: the 16 joints in the T-pose, metres.
        reference_rotations: ``(16, 3, 3)`` world rotation ``Q`` of each joint's rotation source
            in the reference pose.
    """

    skeleton: Skeleton
    reference_rotations: np.ndarray

    def pose(self, motion: MappedMotion, frame: int) -> Pose:
        """The skeleton's pose at clip frame ``frame``: root at the mapped root, ``G Q^T``."""
        return Pose(
            motion.positions[frame, 0].copy(),
            motion.rotations[frame] @ np.swapaxes(self.reference_rotations, 1, 2),
        )


def retarget(motion: MappedMotion) -> Retarget:
    """The T-pose reference (see the module docstring) for ``motion``."""
    names = tuple(PARENTS)
    parents = [names.index(p) if p else -1 for p in PARENTS.values()]
    local = bone_vectors(motion, parents)
    Q = reference_turns(motion.rotations[0], local, names, parents) @ motion.rotations[0]
    positions = np.zeros((len(names), 3))
    for j in range(1, len(names)):
        positions[j] = positions[parents[j]] + Q[parents[j]] @ local[j]
    positions[:, 2] -= positions[:, 2].min()
    return Retarget(Skeleton(names, parents, positions), Q)


def reference_turns(
    G: np.ndarray, local: np.ndarray, names: tuple[str, ...], parents: list[int]
) -> np.ndarray:
    """``(16, 3, 3)`` world rotation taking each joint's rotation source from its pose ``G``
    ``(16, 3, 3)`` to the T-pose; the neck, head and leaves turn with their parent."""
    turn = np.empty_like(G)
    for j, name in enumerate(names):
        base = np.eye(3) if parents[j] < 0 else turn[parents[j]]
        seen = base @ G[j]
        if name in _UPRIGHT:
            up, left, right = (local[names.index(n)] for n in _UPRIGHT[name])
            turn[j] = _upright(seen @ up, seen @ (left - right)) @ base
        elif name in _STRAIGHT:
            child = parents.index(j)
            turn[j] = _align(seen @ local[child], np.array(_STRAIGHT[name])) @ base
        else:
            turn[j] = base
    return turn


def bone_vectors(motion: MappedMotion, parents: list[int]) -> np.ndarray:
    """``(16, 3)`` each bone in its parent joint's rotation frame, metres, fitted over the clip
    (the root's row is zero)."""
    parents = np.asarray(parents)
    child = np.flatnonzero(parents >= 0)
    offsets = motion.positions[:, child] - motion.positions[:, parents[child]]
    vectors = np.zeros((len(parents), 3))
    seen = np.einsum("tnji,tnj->tni", motion.rotations[:, parents[child]], offsets)
    vectors[child] = seen.mean(axis=0)
    return vectors


def _upright(up: np.ndarray, left: np.ndarray) -> np.ndarray:
    """The rotation ``(3, 3)`` that takes ``up`` ``(3,)`` along +Z and ``left`` into the half
    plane of +X."""
    z = up / np.linalg.norm(up)
    x = left - (left @ z) * z
    x /= np.linalg.norm(x)
    return np.stack([x, np.cross(z, x), z])


def _align(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """The smallest rotation ``(3, 3)`` that turns direction ``a`` onto direction ``b``."""
    return Rotation.align_vectors(b[None], a[None])[0].as_matrix()
