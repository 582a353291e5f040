"""BVH output: written, parsed back, and the same joint positions."""

from __future__ import annotations

import numpy as np
import pytest

from data_tools.errors import CaptureError
from data_tools.files.bvh import read_bvh, write_bvh
from data_tools.synth.humanoid import humanoid_skeleton
from tracking.kinematics import local_rotations
from tracking.pose import PoseSpace
from tracking.skeleton import Skeleton


def random_motion(skeleton: Skeleton, n_frames: int, seed: int):
    space = PoseSpace(skeleton)
    rng = np.random.default_rng(seed)
    poses = [
        space.retract(space.rest(), rng.normal(scale=0.8, size=space.n_params))
        for _ in range(n_frames)
    ]
    roots = np.stack([p.root for p in poses])
    local = np.stack([local_rotations(skeleton, p.rotations) for p in poses])
    joints = np.stack([space.joints(p) for p in poses])
    return roots, local, joints


def node_positions(motion, skeleton: Skeleton) -> np.ndarray:
    """``(T, J, 3)``: each joint's node, a leaf's being its parent's End Site if it has one."""
    columns = []
    for name, parent in zip(skeleton.names, skeleton.parents):
        if name in motion.names:
            columns.append(motion.names.index(name))
        else:
            columns.append(motion.names.index(f"{skeleton.names[parent]} End Site"))
    return motion.positions[:, columns]


def test_bvh_round_trip_gives_the_same_joint_positions(tmp_path):
    skeleton = humanoid_skeleton()
    roots, local, joints = random_motion(skeleton, 5, seed=0)
    write_bvh(tmp_path / "motion.bvh", skeleton, roots, local, 0.04)
    motion = read_bvh(tmp_path / "motion.bvh")
    assert motion.frame_time == pytest.approx(0.04)
    assert np.allclose(node_positions(motion, skeleton), joints, atol=1e-5)
    text = (tmp_path / "motion.bvh").read_text()
    assert text.startswith("HIERARCHY\nROOT pelvis") and "\nMOTION\nFrames: 5\n" in text
    assert text.count("End Site") == 5 and "JOINT head" not in text  # leaves are End Sites
    assert "CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation" in text


def test_a_leaf_with_siblings_is_a_joint_with_an_end_site(tmp_path):
    skeleton = Skeleton(
        ("root", "hip", "leaf", "knee"),
        [-1, 0, 0, 1],
        [[0, 0, 1], [0.2, 0, 1], [0, 0.3, 1], [0.2, 0, 0.5]],
    )
    roots, local, joints = random_motion(skeleton, 3, seed=1)
    write_bvh(tmp_path / "m.bvh", skeleton, roots, local, 1 / 30)
    motion = read_bvh(tmp_path / "m.bvh")
    assert "leaf" in motion.names and "leaf End Site" in motion.names
    assert np.allclose(node_positions(motion, skeleton), joints, atol=1e-5)


def test_unreadable_bvh_is_one_error(tmp_path):
    (tmp_path / "bad.bvh").write_text("HIERARCHY\nROOT a\n{\nOFFSET 0 0\n")
    with pytest.raises(CaptureError, match=r"bad\.bvh"):
        read_bvh(tmp_path / "bad.bvh")
