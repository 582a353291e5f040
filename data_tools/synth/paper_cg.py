"""The paper's CG benchmark: three 100 cm capsule arms joined end to end, folding over 19 frames.

Arms A (j0-j1), B (j1-j2) and C (j2-j3). B's frame has an ``along`` axis (j1 to j2), a ``fold``
axis towards which A and C bend, and their ``normal``. ``beta`` is the bend: -90 deg is a straight
chain, 0 deg a U, above 30 deg A and C cross. ``tilt`` is the angle of the fold plane above the
horizon. The 15 cameras stand in a ring 5 m out, as in a studio, at three heights (0.25, 1.5 and
2.3 m: -12, 2 and 11 degrees from the ring's centre at 1.3 m). With the fold plane near horizontal
none of them looks steeply enough to see into the corners and the closing loop of the arms, and
the visual hull keeps a phantom volume there (t6-t8), while the low cameras still see the arms'
undersides; at t8-t10 A and C cross and touch, set apart out of the plane so that the gap
between them is a few millimetres.
"""

from __future__ import annotations

import numpy as np
from scipy.optimize import brentq
from scipy.spatial.transform import Rotation

from data_tools.synth.body import CapsuleBody, Pose
from data_tools.synth.cameras import ring_cameras
from data_tools.synth.scene import SynthScene
from data_tools.synth.texture import random_texture
from tracking.capsules import segments_distance
from tracking.skeleton import Skeleton

ARM_LENGTH = 1.0
RADIUS = 0.1
N_FRAMES = 19
CONTACT_GAP = (0.005, 0.004, 0.006)  # metres, at t8, t9, t10

# t: (beta_A, beta_C, tilt, yaw) in degrees. In the contact frames (_CONTACT) the out-of-plane
# offset of A and C is solved for CONTACT_GAP.
_SCHEDULE = [
    (-50, -50, 90, 0),
    (-42, -42, 82, 4),
    (-34, -34, 72, 8),
    (-26, -26, 60, 12),
    (-18, -18, 50, 16),
    (-8, -8, 36, 20),
    (4, 4, 10, 24),
    (18, 18, 2, 28),
    (40, 40, 0, 32),
    (40, 40, 35, 38),
    (40, 40, 55, 44),
    (30, 14, 55, 50),
    (16, 0, 62, 56),
    (2, -14, 70, 62),
    (-10, -26, 76, 68),
    (-20, -36, 80, 74),
    (-28, -44, 84, 80),
    (-34, -50, 87, 86),
    (-40, -56, 90, 92),
]
_CONTACT = {8: 0, 9: 1, 10: 2}
_OFFSET_RAMP = {7: 0.5, 11: 0.6, 12: 0.2}  # share of the contact offset around contact


def make_paper_cg(seed: int = 0, n_cameras: int = 15, resolution=(1024, 768)) -> SynthScene:
    rng = np.random.default_rng(seed)
    skeleton = Skeleton(
        ("j0", "j1", "j2", "j3"),
        [-1, 0, 1, 2],
        [
            [-1.5 * ARM_LENGTH, 0, 0],
            [-0.5 * ARM_LENGTH, 0, 0],
            [0.5 * ARM_LENGTH, 0, 0],
            [1.5 * ARM_LENGTH, 0, 0],
        ],
    )
    body = CapsuleBody(skeleton, np.full(3, RADIUS), tuple(random_texture(rng) for _ in range(3)))
    contact_offset = [_solve_offset(body, t) for t in sorted(_CONTACT)]
    offsets = {t: contact_offset[i] for t, i in _CONTACT.items()}
    offsets |= {t: share * contact_offset[0] for t, share in _OFFSET_RAMP.items()}
    poses = [_pose(body, t, offsets.get(t, 0.0)) for t in range(N_FRAMES)]
    cameras = ring_cameras(
        n_cameras,
        target=[0, 0, 1.3],
        distance=5.0,
        elevations_deg=(-12, 2, 11),
        resolution=resolution,
        rng=rng,
    )
    return SynthScene(
        name="paper-cg",
        body=body,
        poses=poses,
        cameras=cameras,
        frame_ids=[f"{t:06d}" for t in range(N_FRAMES)],
        non_adjacent=[(0, 2)],
        notes={"phantom_frames": [6, 7, 8], "contact_frames": [8, 9, 10]},
    )


def _pose(body: CapsuleBody, t: int, offset: float) -> Pose:
    beta_a, beta_c, tilt, yaw = np.deg2rad(_SCHEDULE[t])
    along = np.array([np.cos(yaw), np.sin(yaw), 0.0])
    across = np.array([-np.sin(yaw), np.cos(yaw), 0.0])
    fold = np.cos(tilt) * across + np.sin(tilt) * np.array([0.0, 0.0, 1.0])
    frame_b = np.stack([along, fold, np.cross(along, fold)], axis=1)
    frame_a = frame_b @ _bend(np.arctan2(-np.cos(beta_a), -np.sin(beta_a)), offset)
    frame_c = frame_b @ _bend(np.arctan2(np.cos(beta_c), -np.sin(beta_c)), offset)
    phase = 2 * np.pi * t / (N_FRAMES - 1)
    centre = np.array([0.15 * np.sin(phase), 0.1 * np.sin(0.5 * phase), 1.0 - 0.35 * np.sin(tilt)])
    j1 = centre - 0.5 * ARM_LENGTH * along
    root = j1 - frame_a @ (body.skeleton.positions[1] - body.skeleton.positions[0])
    return Pose(root, np.stack([frame_a, frame_b, frame_c, frame_c]))


def _bend(theta: float, offset: float) -> np.ndarray:
    """In-plane rotation by ``theta`` then a tilt of ``offset`` radians out of the plane."""
    in_plane = Rotation.from_rotvec([0, 0, theta])
    direction = in_plane.apply([1.0, 0, 0])
    tilt_axis = np.cross([0, 0, 1.0], direction)
    return (Rotation.from_rotvec(-offset * tilt_axis) * in_plane).as_matrix()


def _solve_offset(body: CapsuleBody, t: int) -> float:
    """Out-of-plane offset (radians) that leaves ``CONTACT_GAP`` between arms A and C."""
    target = 2 * RADIUS + CONTACT_GAP[_CONTACT[t]]

    def excess(offset: float) -> float:
        (a0, a1), _, (c0, c1) = body.posed_segments(_pose(body, t, offset))
        return segments_distance(a0, a1, c0, c1) - target

    return brentq(excess, 0.0, 0.6, xtol=1e-10)
