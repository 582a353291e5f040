"""The synthetic humanoid: ground truth that is consistent, on the floor, in contact where meant."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from data_tools.synth.humanoid import make_humanoid
from data_tools.synth.measure import part_gap
from data_tools.synth.render import BodyRenderer, Lighting

SMALL = (128, 96)
MAX_OVERLAP = 0.02  # metres, between capsules apart in the reference pose


@pytest.fixture(scope="module")
def scene():
    return make_humanoid(seed=0, resolution=SMALL)


def _joints(scene) -> np.ndarray:
    """``(T, J, 3)`` posed joints, metres."""
    return np.stack([scene.body.joints(pose) for pose in scene.poses])


def _separate_pairs(scene) -> list[tuple[int, int]]:
    """Capsules apart in the reference pose (the torso's overlap the hips', as a body's do)."""
    bones = scene.body.skeleton.bones
    return [
        (a, b)
        for a, b in itertools.combinations(range(len(bones)), 2)
        if part_gap(scene.body, scene.poses[0], a, b) > 0
    ]


def test_deterministic_from_seed(scene):
    again = make_humanoid(seed=0, resolution=SMALL)
    for pose, other in zip(scene.poses, again.poses):
        np.testing.assert_array_equal(pose.root, other.root)
        np.testing.assert_array_equal(pose.rotations, other.rotations)
    for cam, other in zip(scene.cameras, again.cameras):
        np.testing.assert_array_equal(cam.K, other.K)
        np.testing.assert_array_equal(cam.R, other.R)
        np.testing.assert_array_equal(cam.t, other.t)
    points = np.random.default_rng(0).uniform(-1.0, 2.0, (500, 3))
    for texture, other in zip(scene.body.textures, again.body.textures):
        np.testing.assert_array_equal(texture.albedo(points), other.albedo(points))
    assert not np.array_equal(
        scene.body.textures[0].albedo(points),
        make_humanoid(seed=1, resolution=SMALL).body.textures[0].albedo(points),
    )


def test_shape_of_the_scene(scene):
    skeleton = scene.body.skeleton
    assert 16 <= skeleton.n_joints <= 17
    assert len(scene.poses) == len(scene.frame_ids) == 24
    assert scene.frame_ids[:2] == ["000000", "000001"]
    assert len(scene.cameras) == 15
    np.testing.assert_allclose(_joints(scene)[0], skeleton.positions, atol=1e-6)
    top = scene.body.segments[:, :, 2].max(axis=1) + scene.body.radii
    assert 1.7 < top.max() < 1.8


def test_bone_lengths_are_constant(scene):
    bones = scene.body.skeleton.bones
    joints = _joints(scene)
    lengths = np.linalg.norm(joints[:, bones[:, 1]] - joints[:, bones[:, 0]], axis=2)
    np.testing.assert_allclose(lengths, np.broadcast_to(lengths[0], lengths.shape), atol=1e-9)


def test_feet_stay_on_the_floor(scene):
    skeleton = scene.body.skeleton
    joints = _joints(scene)
    for side in "lr":
        ankle = skeleton.index(f"{side}_ankle")
        shin = list(skeleton.bone_names).index(f"{side}_ankle")
        sole = joints[:, ankle, 2] - scene.body.radii[shin]
        assert np.all(sole >= -1e-9) and np.all(sole <= 0.05), sole


def test_a_pose_keeps_the_arms_away(scene):
    """The forearms hang well clear of the body; the upper arms leave the shoulders 3.5 cm
    beside the upper torso."""
    names = list(scene.body.skeleton.bone_names)

    def gap(arm: str) -> float:
        return min(
            part_gap(scene.body, scene.poses[0], names.index(arm), b)
            for b in range(len(names))
            if not names[b].endswith(("elbow", "hand", "shoulder"))
        )

    assert min(gap("l_hand"), gap("r_hand")) > 0.05
    assert min(gap("l_elbow"), gap("r_elbow")) > 0.03


def test_contacts_at_the_keyframes(scene):
    moves, contacts = scene.notes["moves"], scene.notes["contacts"]
    separate = set(_separate_pairs(scene))
    assert set(scene.non_adjacent) <= separate
    frames = []
    for move, pairs in contacts.items():
        for t in moves[move]:
            frames.append(t)
            for a, b in pairs:
                assert (a, b) in scene.non_adjacent and a < b
                gap = part_gap(scene.body, scene.poses[t], a, b)
                assert 0.0 <= gap <= 0.01, (move, t, a, b, gap)
    assert sorted(frames) == scene.notes["contact_frames"]
    assert len(contacts) >= 3


def test_no_deep_interpenetration(scene):
    pairs = _separate_pairs(scene)
    for t, pose in enumerate(scene.poses):
        worst = min(part_gap(scene.body, pose, a, b) for a, b in pairs)
        assert worst > -MAX_OVERLAP, (t, worst)


def test_body_inside_every_image(scene):
    reach = scene.body.radii.max() * np.vstack([np.eye(3), -np.eye(3)])
    for t, joints in enumerate(_joints(scene)):
        points = (joints[:, None, :] + reach[None]).reshape(-1, 3)
        for cam in scene.cameras:
            uv, depth = cam.project(np.vstack([joints, points]))
            assert np.all(depth > 0) and np.all(cam.in_image(uv)), (t, cam.name)


def test_rendered_masks_stay_inside_the_images(scene):
    views = BodyRenderer(scene.body, edge=0.01).render(
        scene.poses[0], scene.cameras, Lighting(), np.random.default_rng(0)
    )
    for cam, (rgb, mask) in zip(scene.cameras, views):
        assert rgb.shape == (SMALL[1], SMALL[0], 3)
        assert mask.sum() > 100, cam.name
        border = np.concatenate([mask[0], mask[-1], mask[:, 0], mask[:, -1]])
        assert not border.any(), cam.name
