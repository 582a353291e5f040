"""A lost limb found again: after a frame's fit, a limb whose model surface has left the observed
one is started again in other directions, the frame fitted from each start; the tracker keeps
the best fit as it does among its other starts (lowest energy, ``ok`` first).

A limb is the chain of bones below a joint whose parent has other children (a human's arms
from the shoulders, legs from the hips, the head from the neck); a chain skeleton such as
paper-cg's has none. Far is several times the whole model's median distance from the observed
points (the frame's own noise, whatever the cameras and the voxel). A limb is lost when

- its model vertices are far from the observed points (the median: a hand the reconstruction
  lacks does not count): the limb is where there is nothing; or
- observed points far from the whole model lie within its reach, more of them (for its size)
  than at twice the earlier frames' median: the limb is somewhere else, and what it left is
  still near the body (an arm that hung by the side when it rose). Against the earlier frames,
  because a hull keeps phantom parts next to the body; and only where the first mesh's ZNCC
  tells the surface from them (the model's ``zncc_informative``): on the Pose2Sim demo's four
  views, whose phantoms come and go, this test flagged 13 of 50 frames and made tracking ten
  times slower for nothing (14.9 px in the held-out camera, 14.8 with it).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from checks.numbers import between, check
from tracking.errors import TrackingError
from tracking.model import SkinBoneModel
from tracking.neighbours import NeighbourIndex
from tracking.pose import Pose, PoseSpace
from tracking.skeleton import Skeleton


@dataclass(frozen=True)
class ReseatOptions:
    """When a limb is lost, and found again.

    Attributes:
        enabled: look for lost limbs after each frame's fit.
        lost: a limb is lost when the median distance of its model vertices from the observed
            points passes ``lost`` times the whole model's median...
        floor_edges: ...and this many model edges (a near-perfect fit's median is a fraction
            of an edge, and a limb a few millimetres off is not lost).
        unexplained: ...or when the observed points that far from the whole model within its
            reach number more than this share of its own vertices (and twice the earlier
            frames' median share).
    """

    enabled: bool = True
    lost: float = 4.0
    floor_edges: float = 2.0
    unexplained: float = 0.25

    def __post_init__(self):
        check(
            self,
            TrackingError,
            lost=between(1, 1000),
            floor_edges=between(0, 1000),
            unexplained=between(0, 100),
        )


@dataclass(frozen=True)
class Limb:
    """``joint``: the joint that turns the limb; ``bones``: ``(K,) int64`` the bones it moves;
    ``reach``: metres from the joint to the end of the limb along its bones."""

    joint: int
    bones: np.ndarray
    reach: float


@dataclass(frozen=True)
class LimbFit:
    """How each limb of a frame's fit meets the observed points.

    Attributes:
        own: ``(L,)`` metres, the median distance of its model vertices from them.
        unexplained: ``(L,)`` the observed points far from the whole model within its reach,
            per model vertex of the limb (observed points counted per model vertex).
        far: metres, the distance that counts as far.
    """

    own: np.ndarray
    unexplained: np.ndarray
    far: float


def limbs(skeleton: Skeleton) -> list[Limb]:
    """The limbs of ``skeleton``: each chain of bones below a joint whose parent has other
    children, down to a leaf."""
    parents = skeleton.parents
    children = [np.flatnonzero(parents == j) for j in range(skeleton.n_joints)]
    found = []
    for joint, parent in enumerate(parents):
        if parent < 0 or len(children[parent]) < 2:
            continue
        chain, below = [joint], children[joint]
        while len(below) == 1:
            chain.append(int(below[0]))
            below = children[chain[-1]]
        if len(below) == 0 and len(chain) > 1:
            bones = np.flatnonzero(np.isin(skeleton.bones[:, 0], chain))
            found.append(Limb(joint, bones, float(skeleton.lengths[bones].sum())))
    return found


def limb_fit(
    model: SkinBoneModel,
    space: PoseSpace,
    pose: Pose,
    points: np.ndarray,
    observed: NeighbourIndex,
    limbs: list[Limb],
    options: ReseatOptions,
    index: Callable[[np.ndarray], NeighbourIndex],
    strays: bool = True,
) -> LimbFit:
    """How ``limbs`` at ``pose`` meet the observed ``points`` ``(M, 3)`` (``observed``: their
    nearest-neighbour index; ``index`` builds one of the posed model); ``strays``: whether the
    observed points far from the model count (the surface is told from phantoms), else none
    is looked for and ``unexplained`` is 0."""
    vertices, _ = model.posed(*space.bone_transforms(pose))
    _, to_observed = observed.nearest(vertices)
    far = max(options.lost * float(np.median(to_observed)), options.floor_edges * model.edge)
    stray = points[:0]
    if strays:
        _, to_model = index(vertices).nearest(points)
        stray = points[to_model > far]
    joints = space.joints(pose)
    parts = model.slices()
    own, unexplained = np.zeros(len(limbs)), np.zeros(len(limbs))
    for k, limb in enumerate(limbs):
        distance = np.concatenate([to_observed[parts[b]] for b in limb.bones])
        own[k] = np.median(distance) if len(distance) else 0.0
        near = np.linalg.norm(stray - joints[limb.joint], axis=1) < limb.reach
        unexplained[k] = near.sum() * len(vertices) / len(points) / max(len(distance), 1)
    return LimbFit(own, unexplained, far)


def lost_limbs(
    fit: LimbFit, earlier: list[LimbFit], limbs: list[Limb], options: ReseatOptions
) -> list[Limb]:
    """The limbs ``fit`` shows lost (see the module's docstring); ``earlier``: the fits of
    the earlier frames kept ``ok``."""
    usual = np.median([e.unexplained for e in earlier], axis=0) if earlier else 0.0
    stray = fit.unexplained > np.maximum(options.unexplained, 2 * usual)
    return [limb for limb, away, gone in zip(limbs, fit.own > fit.far, stray) if away or gone]


# Directions a limb is started in, in its parent's frame at the model's frame: its own, then
# the axes and the cube's diagonals (14 about 55 degrees apart at most); those within 30 degrees
# of its own are left out.
_AXES = np.vstack([np.eye(3), -np.eye(3)])
_DIAGONALS = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)]) / np.sqrt(3)
_NEAR = np.cos(np.radians(30))


def limb_starts(space: PoseSpace, pose: Pose, limb: Limb) -> list[tuple[str, Pose]]:
    """``pose`` with ``limb`` set as at the model's frame relative to its parent joint, then
    turned at its joint to point along each of the other start directions; named
    ``"<joint> <k>"`` (k = 0: as at the model's frame)."""
    from scipy.spatial.transform import Rotation  # here: scipy.spatial loads in 0.3 s

    skeleton = space.skeleton
    joint = limb.joint
    child = skeleton.bones[limb.bones[0], 1]
    own = skeleton.positions[child] - skeleton.positions[joint]
    own /= np.linalg.norm(own)
    directions = [own] + [d for d in np.vstack([_AXES, _DIAGONALS]) if d @ own < _NEAR]
    moved = np.unique(skeleton.bones[limb.bones].ravel())
    parent = pose.rotations[skeleton.parents[joint]]
    starts = []
    for k, direction in enumerate(directions):
        turn, _ = Rotation.align_vectors(direction[None], own[None])
        rotations = pose.rotations.copy()
        rotations[moved] = parent @ turn.as_matrix()
        starts.append((f"{skeleton.names[joint]} {k}", Pose(pose.root.copy(), rotations)))
    return starts
