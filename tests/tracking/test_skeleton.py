import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from tracking.errors import SkeletonError
from tracking.kinematics import bone_transforms, joint_positions, local_rotations, world_rotations
from tracking.skeleton import Skeleton

CHAIN = Skeleton(("a", "b", "c", "d"), [-1, 0, 1, 1], [[0, 0, 0], [1, 0, 0], [2, 0, 0], [1, 1, 0]])


def test_bones_pair_each_joint_with_its_parent():
    assert CHAIN.bones.tolist() == [[0, 1], [1, 2], [1, 3]]
    assert CHAIN.bone_names == ["b", "c", "d"]


@pytest.mark.parametrize(
    "names, parents, message",
    [
        (("a", "a"), [-1, 0], "duplicate joint names: a"),
        (("a", "b"), [-1, -1], "exactly one root"),
        (("a", "b", "c"), [-1, 2, 1], "not listed before it"),
        (("a", "b"), [1, -1], "exactly one root"),
    ],
)
def test_bad_trees_are_refused(names, parents, message):
    positions = np.arange(3 * len(names), dtype=float).reshape(-1, 3)
    with pytest.raises(SkeletonError, match=message):
        Skeleton(names, parents, positions)


def test_nan_and_zero_length_bones_are_refused():
    with pytest.raises(SkeletonError, match="NaN"):
        Skeleton(("a", "b"), [-1, 0], [[0, 0, 0], [np.nan, 0, 0]])
    with pytest.raises(SkeletonError, match="sits on its parent"):
        Skeleton(("a", "b"), [-1, 0], [[0, 0, 0], [0, 0, 0]])


def test_forward_kinematics_of_a_bent_chain():
    local = np.tile(np.eye(3), (4, 1, 1))
    local[1] = Rotation.from_rotvec([0, 0, np.pi / 2]).as_matrix()  # bend at b
    world = world_rotations(CHAIN, local)
    posed = joint_positions(CHAIN, np.array([0.0, 0, 1]), world)
    np.testing.assert_allclose(posed, [[0, 0, 1], [1, 0, 1], [1, 1, 1], [0, 0, 1]], atol=1e-12)
    np.testing.assert_allclose(local_rotations(CHAIN, world), local, atol=1e-12)
    R, t = bone_transforms(CHAIN, np.array([0.0, 0, 1]), world)
    rest_children = CHAIN.positions[CHAIN.bones[:, 1]]
    np.testing.assert_allclose(np.einsum("bij,bj->bi", R, rest_children) + t, posed[1:], atol=1e-12)


def test_stature_is_the_longest_path_along_the_bones_whatever_the_pose():
    """Three arms of 1, 2 and 3 m from the root: 5 m, between the two longest arms' ends (not
    from the root, nor from joint 0), the same with the arms folded back onto each other."""
    parents = [-1, 0, 0, 0]
    spread = Skeleton(("a", "b", "c", "d"), parents, [[0, 0, 0], [1, 0, 0], [0, 2, 0], [0, 0, 3]])
    folded = Skeleton(("a", "b", "c", "d"), parents, [[0, 0, 0], [1, 0, 0], [2, 0, 0], [3, 0, 0]])
    assert spread.stature == pytest.approx(5.0) and folded.stature == pytest.approx(5.0)
