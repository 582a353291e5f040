"""Bodies unlike the template (issue 26): a BVH scene with longer arms, shorter legs and thinner
capsules, measured in its own ground truth against the clip's body."""

from __future__ import annotations

import json

import numpy as np
import pytest

from data_tools.cli import main
from data_tools.files.track import read_track
from data_tools.synth.bvh_scene import make_bvh_scene
from data_tools.synth.proportions import Proportions

CLIP = "002_06.bvh"  # a crouch: the feet's height depends on how the legs fold


def _length(joints: np.ndarray, names: list[str], chain: tuple[str, ...]) -> np.ndarray:
    """``(T,)`` metres along the joints ``chain`` at each frame of ``joints`` ``(T, J, 3)``."""
    at = [names.index(name) for name in chain]
    return np.linalg.norm(np.diff(joints[:, at], axis=1), axis=2).sum(axis=1)


@pytest.fixture(scope="module")
def scenes(shared_data):
    clip = shared_data / "cmu-mocap" / CLIP
    made = {}
    for name, proportions in (
        ("clip", Proportions()),
        ("other", Proportions(arms=1.2, legs=0.85, radii=0.9)),
        ("hands", Proportions(arms_radii=0.8, legs_radii=1.2, hands=0.08)),
    ):
        scene = make_bvh_scene(
            clip, 403, 500, 30, n_cameras=4, resolution=(80, 60), **{"proportions": proportions}
        )
        joints = np.stack([scene.body.joints(pose) for pose in scene.poses])
        made[name] = scene, joints
    return made


def test_the_limbs_are_scaled_at_every_frame_and_the_rest_is_not(scenes):
    (clip, before), (other, after) = scenes["clip"], scenes["other"]
    names = list(clip.body.skeleton.names)
    for side in "lr":
        arm = (f"{side}_shoulder", f"{side}_elbow", f"{side}_hand")
        leg = (f"{side}_hip", f"{side}_knee", f"{side}_ankle")
        ratio = _length(after, names, arm) / _length(before, names, arm)
        assert ratio == pytest.approx(np.full(len(ratio), 1.2), abs=1e-9)
        ratio = _length(after, names, leg) / _length(before, names, leg)
        assert ratio == pytest.approx(np.full(len(ratio), 0.85), abs=1e-9)
    spine = ("pelvis", "chest", "neck", "head")
    assert _length(after, names, spine) == pytest.approx(_length(before, names, spine), abs=1e-9)
    assert other.body.radii == pytest.approx(0.9 * clip.body.radii)


def test_limb_radii_and_hands_shape_the_surface_not_the_skeleton(scenes):
    """Thinner arms, thicker legs and hands past the wrist: the skeleton (the truth) is the
    clip's; the ground-truth surface around a forearm is 0.8 times as thick and reaches 8 cm
    past the hand joint (the palm's centre), measured on the rendered mesh."""
    (clip, before), (hands, after) = scenes["clip"], scenes["hands"]
    assert after == pytest.approx(before, abs=1e-12)
    bones = clip.body.skeleton.bone_names
    factor = np.ones(len(bones))
    factor[[bones.index(n) for n in ("l_elbow", "l_hand", "r_elbow", "r_hand")]] = 0.8
    factor[[bones.index(n) for n in ("l_knee", "l_ankle", "r_knee", "r_ankle")]] = 1.2
    assert hands.body.radii == pytest.approx(factor * clip.body.radii)
    names = list(clip.body.skeleton.names)
    elbow, hand = names.index("l_elbow"), names.index("l_hand")
    for body, pose, joints in (
        (clip.body, clip.poses[0], before[0]),
        (hands.body, hands.poses[0], after[0]),
    ):
        mesh = body.surface_mesh(pose, 0.005)
        forearm = mesh.vertices[mesh.attributes["part"] == bones.index("l_hand")]
        axis = (joints[hand] - joints[elbow]) / np.linalg.norm(joints[hand] - joints[elbow])
        past = ((forearm - joints[hand]) @ axis).max()
        radius = body.radii[bones.index("l_hand")]
        expected = radius + (0.08 if body is hands.body else 0.0)
        assert past == pytest.approx(expected, abs=0.004)


def test_the_feet_keep_the_clips_floor_in_a_crouch_and_standing(scenes):
    """Shorter legs lower the root by what the pose makes of them: the lowest joint at each
    frame is where the clip's is (moving the root by the standing legs' change instead
    sank the crouched frame's feet by 8 cm)."""
    (_, before), (_, after) = scenes["clip"], scenes["other"]
    assert after[:, :, 2].min(axis=1) == pytest.approx(before[:, :, 2].min(axis=1), abs=1e-9)
    head = list(scenes["clip"][0].body.skeleton.names).index("head")
    drop = before[:, head, 2] - after[:, head, 2]
    assert (drop > 0.01).all()  # the body is shorter: little in the crouch,
    assert drop[np.argmax(before[:, head, 2])] > 0.1  # 15 % of the legs standing


def test_synth_records_the_proportions_and_refuses_bad_ones(shared_data, tmp_path, capsys):
    clip = str(shared_data / "cmu-mocap" / CLIP)
    out = tmp_path / "cap"
    common = ["synth", "bvh", clip, "--start", "403", "--stop", "410", "--step", "6"]
    common += ["--cameras", "2", "--resolution", "64x48", "--quiet"]
    for bad, said in (
        ("arms=0.1", "arms 0.1: must be"),
        ("legs", "expected NAME=FACTOR items"),
        ("feet=2", "expected NAME=FACTOR items"),
        ("hands=0.5", "hands 0.5: must be"),
        ("legs=x", "'x' is not a number"),
    ):
        assert main([*common, "--proportions", bad, str(out)]) == 1
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and said in err[0], err
        assert not out.exists()
    assert main([*common, "--proportions", "arms=1.2, legs=0.85", str(out)]) == 0
    scene = json.loads((out / "ground_truth" / "scene.json").read_text())
    assert Proportions(**scene["notes"]["proportions"]) == Proportions(arms=1.2, legs=0.85)
    truth = read_track(out / "ground_truth" / "joints.json")
    hand, shoulder = (truth.joints.index(name) for name in ("l_hand", "l_shoulder"))
    reach = np.linalg.norm(truth.positions[:, hand] - truth.positions[:, shoulder], axis=1)
    assert (reach > 0.5).all()  # a 1.2-times arm of a 1.7 m subject
