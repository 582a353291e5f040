"""Articulated pose and its minimal, singularity-free parametrisation for the solver.

A :class:`Pose` is the root joint's position and one world rotation ``G_j`` per joint (the
convention of :mod:`tracking.kinematics`). Joints with at least one child (the root included) are
*active*: their rotation moves a bone. Leaves move nothing, so they have no parameter; their local
rotation relative to the parent is kept as it is.

The solver works on increments about the current pose: ``delta = (t, w_a for each active joint
a)``, ``3 + 3 A`` values. ``t`` (metres) moves the root; ``w_a`` (a rotation vector, radians,
world axes) turns the subtree below joint ``a`` about that joint. To first order a point ``x``
carried by a bone whose parent joint is ``p`` moves by

    dx = t + sum over active joints a in {p and its ancestors} of  w_a x (x - y_a)

(``y_a`` the posed joint position), i.e. by the rigid twist ``(v, w) = P_b delta`` of its bone
``b`` about the world origin: ``dx = v + w x x``. :meth:`PoseSpace.twist_matrices` gives ``P_b``;
:meth:`PoseSpace.retract` applies a finite increment exactly (rotation vectors through the
exponential map, so there is no singularity at any pose).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from tracking.errors import TrackingError
from tracking.kinematics import bone_transforms, joint_positions, local_rotations, world_rotations
from tracking.skeleton import Skeleton


@dataclass(frozen=True, eq=False)
class Pose:
    """Root joint position ``(3,) float64`` (metres) and world joint rotations ``(J, 3, 3)``."""

    root: np.ndarray
    rotations: np.ndarray


def skew(v: np.ndarray) -> np.ndarray:
    """Cross-product matrices ``(..., 3, 3)`` of vectors ``(..., 3)``: ``skew(a) @ b = a x b``."""
    v = np.asarray(v, dtype=np.float64)
    out = np.zeros(v.shape[:-1] + (3, 3))
    out[..., 0, 1], out[..., 0, 2] = -v[..., 2], v[..., 1]
    out[..., 1, 0], out[..., 1, 2] = v[..., 2], -v[..., 0]
    out[..., 2, 0], out[..., 2, 1] = -v[..., 1], v[..., 0]
    return out


class PoseSpace:
    """The parameters of a skeleton's poses: which joints rotate, increments and their effect.

    Attributes:
        skeleton: the joint tree; its positions are the reference (rest) pose.
        active: ``(A,) int64`` joints with at least one child, parents first (the root first).
        n_params: ``3 + 3 A``: root translation, then one rotation vector per active joint.
        chains: ``(B, A) bool``; ``chains[b, k]`` is true when active joint ``active[k]`` is the
            parent joint of bone ``b`` or one of its ancestors (so it moves the bone).
    """

    def __init__(self, skeleton: Skeleton):
        if skeleton.n_joints < 2:
            raise TrackingError("the skeleton needs at least one bone to track")
        self.skeleton = skeleton
        has_child = np.zeros(skeleton.n_joints, dtype=bool)
        has_child[skeleton.parents[skeleton.parents >= 0]] = True
        self.active = np.flatnonzero(has_child)
        self.n_params = 3 + 3 * len(self.active)
        column = np.full(skeleton.n_joints, -1)
        column[self.active] = np.arange(len(self.active))
        self.chains = np.zeros((len(skeleton.bones), len(self.active)), dtype=bool)
        for b, (parent, _) in enumerate(skeleton.bones):
            joint = parent
            while joint >= 0:
                self.chains[b, column[joint]] = True
                joint = skeleton.parents[joint]

    def rest(self) -> Pose:
        """The reference pose: the skeleton's own joint positions, identity rotations."""
        n = self.skeleton.n_joints
        return Pose(self.skeleton.positions[0].copy(), np.tile(np.eye(3), (n, 1, 1)))

    def joints(self, pose: Pose) -> np.ndarray:
        """``(J, 3) float64`` posed joint positions, metres."""
        return joint_positions(self.skeleton, pose.root, pose.rotations)

    def bone_transforms(self, pose: Pose) -> tuple[np.ndarray, np.ndarray]:
        """Per bone ``R (B, 3, 3)``, ``t (B, 3)``: ``x_posed = R x_rest + t``."""
        return bone_transforms(self.skeleton, pose.root, pose.rotations)

    def twist_matrices(self, pose: Pose) -> np.ndarray:
        """``(B, 6, n_params) float64``: the twist ``(v, w)`` of each bone is ``P_b @ delta``."""
        y = self.joints(pose)[self.active]
        P = np.zeros((len(self.chains), 6, self.n_params))
        P[:, 0:3, 0:3] = np.eye(3)
        blocks = np.concatenate([skew(y), np.broadcast_to(np.eye(3), y.shape + (3,))], axis=1)
        for k in range(len(self.active)):
            P[self.chains[:, k], :, 3 + 3 * k : 6 + 3 * k] = blocks[k]
        return P

    def retract(self, pose: Pose, delta: np.ndarray) -> Pose:
        """The pose moved by the increment ``delta`` ``(n_params,)`` (see the module docstring).

        Joint ``j`` turns by the world rotation ``exp(w_j)`` on top of its parent's new
        rotation: ``G'_j = G'_parent G_parent^T exp(w_j) G_j``; leaves keep their local rotation.
        """
        from scipy.spatial.transform import Rotation  # here: scipy.spatial loads in 0.3 s

        delta = np.asarray(delta, dtype=np.float64)
        turn = np.tile(np.eye(3), (self.skeleton.n_joints, 1, 1))
        turn[self.active] = Rotation.from_rotvec(delta[3:].reshape(-1, 3)).as_matrix()
        old = pose.rotations
        new = np.empty_like(old)
        for j, parent in enumerate(self.skeleton.parents):
            moved = turn[j] @ old[j]
            new[j] = moved if parent < 0 else new[parent] @ old[parent].T @ moved
        return Pose(pose.root + delta[:3], new)

    def local_rotvecs(self, pose: Pose) -> np.ndarray:
        """``(J, 3)`` rotation vectors (radians) of the joints' rotations relative to the parent
        (the root's relative to the world)."""
        from scipy.spatial.transform import Rotation  # here: scipy.spatial loads in 0.3 s

        return Rotation.from_matrix(local_rotations(self.skeleton, pose.rotations)).as_rotvec()

    def from_local_rotvecs(self, root: np.ndarray, rotvecs: np.ndarray) -> Pose:
        """Inverse of :meth:`local_rotvecs`: the pose with root ``(3,)`` and those rotations."""
        from scipy.spatial.transform import Rotation  # here: scipy.spatial loads in 0.3 s

        local = Rotation.from_rotvec(np.asarray(rotvecs, dtype=np.float64)).as_matrix()
        return Pose(np.asarray(root, dtype=np.float64), world_rotations(self.skeleton, local))

    def interpolate(self, a: Pose, b: Pose, s: float) -> Pose:
        """The pose a share ``s`` in [0, 1] of the way from ``a`` to ``b``: the root along the
        line, each joint turned by that share of its move (:meth:`_moves`)."""
        return self._moved(a, self._moves(a, b, s), (1 - s) * a.root + s * b.root)

    def predict(self, previous: Pose, before: Pose) -> Pose:
        """Constant-velocity prediction: the root and each joint repeat their last move."""
        moves = self._moves(before, previous, 1.0)
        return self._moved(previous, moves, 2 * previous.root - before.root)

    def _moves(self, a: Pose, b: Pose, share: float) -> np.ndarray:
        """``(J, 3, 3)`` world rotations turning each active joint ``share`` of the way from
        ``a`` to ``b`` (identity for leaves), along the shortest arc.

        A joint with a single bone below it moves only by the swing of that bone (the
        rotation along the great circle from its direction in ``a`` to that in ``b``), not by
        its spin about its own axis: the spin of a round limb is barely constrained by the
        data and wanders from frame to frame, and mixing it in turns the swing the wrong way
        (paper-cg t15 was predicted 37 cm off).
        """
        from scipy.spatial.transform import Rotation  # here: scipy.spatial loads in 0.3 s

        moves = np.tile(np.eye(3), (len(a.rotations), 1, 1))
        rest = self.skeleton.positions
        for j in self.active:
            children = np.flatnonzero(self.skeleton.parents == j)
            if len(children) == 1:
                bone = rest[children[0]] - rest[j]
                whole = _swing(a.rotations[j] @ bone, b.rotations[j] @ bone)
            else:
                whole = b.rotations[j] @ a.rotations[j].T
            moves[j] = Rotation.from_rotvec(
                share * Rotation.from_matrix(whole).as_rotvec()
            ).as_matrix()
        return moves

    def _moved(self, pose: Pose, moves: np.ndarray, root: np.ndarray) -> Pose:
        """``pose`` with each active joint's world rotation turned by ``moves``; leaves keep
        their rotation relative to the parent."""
        rotations = np.einsum("jab,jbc->jac", moves, pose.rotations)
        local = local_rotations(self.skeleton, pose.rotations)
        for j, parent in enumerate(self.skeleton.parents):
            if parent >= 0 and j not in self.active:
                rotations[j] = rotations[parent] @ local[j]
        return Pose(root, rotations)


def _swing(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """The smallest rotation ``(3, 3)`` that turns direction ``a`` ``(3,)`` into ``b``; for
    opposite directions a half turn about an axis perpendicular to both."""
    from scipy.spatial.transform import Rotation

    rotation, _ = Rotation.align_vectors(np.atleast_2d(b), np.atleast_2d(a))
    return rotation.as_matrix()
