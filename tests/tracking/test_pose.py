"""Pose parametrisation: increments, twists, rotation vectors and prediction."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from data_tools.synth.humanoid import humanoid_skeleton
from tracking.errors import TrackingError
from tracking.pose import PoseSpace
from tracking.skeleton import Skeleton


@pytest.fixture(scope="module")
def space() -> PoseSpace:
    return PoseSpace(humanoid_skeleton())


def random_pose(space: PoseSpace, rng, scale=0.4):
    return space.retract(space.rest(), rng.normal(scale=scale, size=space.n_params))


def test_leaves_have_no_parameters(space):
    names = space.skeleton.names
    leaves = {"head", "l_hand", "r_hand", "l_ankle", "r_ankle"}
    assert {names[j] for j in space.active} == set(names) - leaves
    assert space.n_params == 3 + 3 * (len(names) - len(leaves))


def test_rest_pose_is_the_skeleton(space):
    assert np.allclose(space.joints(space.rest()), space.skeleton.positions)


def test_twist_matrices_give_the_first_order_motion_of_every_bone(space):
    rng = np.random.default_rng(0)
    pose = random_pose(space, rng)
    P = space.twist_matrices(pose)
    points = rng.normal(scale=0.3, size=(len(space.skeleton.bones), 3))  # one per bone, rest
    R, t = space.bone_transforms(pose)
    eps = 1e-6
    for k in range(space.n_params):
        step = np.zeros(space.n_params)
        step[k] = eps
        Rp, tp = space.bone_transforms(space.retract(pose, step))
        Rm, tm = space.bone_transforms(space.retract(pose, -step))
        numeric = (np.einsum("bij,bj->bi", Rp - Rm, points) + tp - tm) / (2 * eps)
        x = np.einsum("bij,bj->bi", R, points) + t
        v, w = P[:, :3, k], P[:, 3:, k]
        assert np.allclose(numeric, v + np.cross(w, x), atol=1e-7)


def test_retract_keeps_rotations_orthonormal_and_leaves_rigid(space):
    rng = np.random.default_rng(1)
    pose = random_pose(space, rng, scale=2.0)
    assert np.allclose(np.einsum("jab,jcb->jac", pose.rotations, pose.rotations), np.eye(3))
    local = space.local_rotvecs(pose)
    leaves = np.setdiff1d(np.arange(space.skeleton.n_joints), space.active)
    assert np.allclose(local[leaves], 0)


def test_local_rotation_vectors_round_trip(space):
    pose = random_pose(space, np.random.default_rng(2))
    again = space.from_local_rotvecs(pose.root, space.local_rotvecs(pose))
    assert np.allclose(again.rotations, pose.rotations)
    assert np.allclose(space.joints(again), space.joints(pose))


def test_constant_velocity_prediction_repeats_the_last_move():
    chain = Skeleton(
        ("a", "b", "c", "d"), [-1, 0, 1, 2], [[0, 0, 0], [1, 0, 0], [2, 0, 0], [3, 0, 0]]
    )
    space = PoseSpace(chain)
    # world angular velocities across each bone (so that each bone swings in a plane)
    velocity = np.array([[0, 0, 0.1], [0, 0.2, 0.1], [0, -0.3, 0], [0, 0, 0]])

    def at(time: float):
        turn = Rotation.from_rotvec(time * velocity).as_matrix()
        return type(space.rest())(np.array([0.1, 0.2, 0.3]) * time, turn)

    predicted = space.predict(at(2), at(1))
    assert np.allclose(space.joints(predicted), space.joints(at(3)), atol=1e-9)


def test_prediction_ignores_the_spin_of_a_limb_about_its_axis():
    chain = Skeleton(("a", "b", "c"), [-1, 0, 1], [[0, 0, 0], [1, 0, 0], [2, 0, 0]])
    space = PoseSpace(chain)
    before = space.rest()
    # b turns its bone (b-c) towards +y and spins it by 90 degrees about itself
    spun = before.rotations.copy()
    spun[1] = (
        Rotation.from_rotvec([0, 0, 0.2]).as_matrix()
        @ Rotation.from_rotvec([1.5, 0, 0]).as_matrix()
    )
    spun[2] = spun[1]
    previous = type(before)(before.root, spun)
    predicted = space.predict(previous, before)
    direction = space.joints(predicted)[2] - space.joints(predicted)[1]
    assert np.allclose(direction, [np.cos(0.4), np.sin(0.4), 0], atol=1e-9)


def test_a_skeleton_without_bones_cannot_be_tracked():
    with pytest.raises(TrackingError, match="at least one bone"):
        PoseSpace(Skeleton(("root",), [-1], [[0, 0, 0]]))


def test_interpolation_swings_each_bone_halfway_and_keeps_the_bones(space):
    rng = np.random.default_rng(3)
    a, b = random_pose(space, rng), random_pose(space, rng)
    mid = space.interpolate(a, b, 0.5)
    assert np.allclose(mid.root, (a.root + b.root) / 2)
    assert np.allclose(space.joints(space.interpolate(a, b, 1.0)), space.joints(b))
    parent, child = space.skeleton.bones.T
    single = [np.sum(parent == p) == 1 for p in parent]
    directions = []
    for pose in (a, mid, b):
        bones = space.joints(pose)[child] - space.joints(pose)[parent]
        rest = space.skeleton.positions[child] - space.skeleton.positions[parent]
        assert np.allclose(np.linalg.norm(bones, axis=1), np.linalg.norm(rest, axis=1))
        directions.append(bones / np.linalg.norm(bones, axis=1)[:, None])
    angle = lambda u, v: np.arccos(np.clip(np.einsum("ij,ij->i", u, v), -1, 1))  # noqa: E731
    first, second = angle(directions[0], directions[1]), angle(directions[1], directions[2])
    assert np.allclose(first[single], second[single], atol=1e-6)


@pytest.mark.parametrize("axis", [[0, 0, 1], [0, 1, 0], [0, 1, 1]])
def test_interpolation_turns_a_bone_that_comes_to_point_the_other_way(axis):
    """A half turn of a single-child bone: the swing between opposite directions is a half
    turn, not the identity (which left the bone where it was)."""
    chain = Skeleton(("a", "b", "c"), [-1, 0, 1], [[0, 0, 0], [1, 0, 0], [2, 0, 0]])
    space = PoseSpace(chain)
    rest = space.rest()
    half_turn = Rotation.from_rotvec(np.pi * np.array(axis) / np.linalg.norm(axis)).as_matrix()
    flipped = type(rest)(rest.root, np.stack([half_turn] * 3))
    assert np.allclose(space.joints(space.interpolate(rest, flipped, 1.0)), space.joints(flipped))
    mid = space.joints(space.interpolate(rest, flipped, 0.5))
    bone = mid[1] - mid[0]
    assert np.linalg.norm(bone) == pytest.approx(1.0)
    assert bone[0] == pytest.approx(0.0, abs=1e-9)  # a quarter turn: across the x axis
