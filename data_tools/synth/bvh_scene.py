"""A capsule human driven by real motion capture: a BVH clip rendered as a synthetic capture.

The clip is mapped onto the humanoid's 16-joint skeleton (:mod:`data_tools.synth.mocap`); the
skeleton's reference is a T-pose built from the clip, each frame's pose keeps the clip's joint
rotations (limb twists included) and its root. The capsules are the humanoid's (mvcap's human
template's), scaled to the clip's stature. Frame ids are the clip's frame
numbers, so a capture says which clip frame each image shows. The ground truth is the capsule
body's own kinematics, exact whatever the mapping leaves out.
"""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np

from data_tools.errors import CaptureError
from data_tools.synth.body import CapsuleBody, Pose
from data_tools.synth.cameras import ring_cameras
from data_tools.synth.humanoid import humanoid_skeleton
from data_tools.synth.measure import part_gap
from data_tools.synth.mocap import MappedMotion, read_mocap, retarget
from data_tools.synth.proportions import Proportions, planted
from data_tools.synth.scene import SynthScene
from data_tools.synth.texture import body_textures
from recon.camera import Camera
from tracking.human import TEMPLATE
from tracking.skeleton import Skeleton

CONTACT_GAP = 0.01  # metres: non-adjacent parts closer than this touch
IMAGE_MARGIN = 0.05  # share of the image's width and height kept clear on each side
ELEVATIONS_DEG = (-3, 6, 15)  # the humanoid's
# Bones a forearm (with its hand: bone "l_hand"/"r_hand") may touch: torso, head, pelvis, thighs.
_BODY_BONES = ("chest", "neck", "head", "l_hip", "r_hip", "l_knee", "r_knee")


def make_bvh_scene(
    clip: Path,
    start: int,
    stop: int | None,
    step: int,
    seed: int = 0,
    n_cameras: int = 15,
    resolution=(1024, 768),
    proportions: Proportions | None = None,
) -> SynthScene:
    """The scene of clip frames ``start, start + step, ...`` (below ``stop``; None: the end).

    ``seed`` sets the textures and the camera jitter; ``proportions`` the body's limbs and
    capsules against the clip's (``None``: the clip's own; the root moved up or down at each
    frame so that the lowest joint keeps the clip's height). ``notes`` holds the clip, its
    rig, the proportions, the capture's frame rate, the clip frame of each frame
    (``clip_frame_numbers``) and, per frame id, the non-adjacent bones closer than
    ``CONTACT_GAP`` (``contacts``; the frames with any:
    ``contact_frames``).
    """
    clip = Path(clip)
    motion = read_mocap(clip)
    frames = clip_frames(motion.n_frames, start, stop, step)
    reference = retarget(motion)
    proportions = proportions or Proportions()
    skeleton = proportions.skeleton(reference.skeleton)
    rng = np.random.default_rng(seed)
    radii = body_radii(reference.skeleton) * proportions.radius_factors(skeleton)
    textures = body_textures(skeleton, radii, rng)
    body = CapsuleBody(skeleton, radii, textures, proportions.reach(skeleton))
    poses = [reference.pose(motion, t) for t in frames]
    root = [planted(reference.skeleton, skeleton, p.root, p.rotations) for p in poses]
    poses = [replace(pose, root=r) for pose, r in zip(poses, root)]
    pairs = non_adjacent_pairs(body.skeleton)
    frame_ids = [f"{t:06d}" for t in frames]
    contacts = {frame: touching(body, pose, pairs) for frame, pose in zip(frame_ids, poses)}
    return SynthScene(
        name=f"bvh-{clip.stem}",
        body=body,
        poses=poses,
        cameras=framing_ring(body, poses, n_cameras, resolution, seed),
        frame_ids=frame_ids,
        non_adjacent=pairs,
        notes={
            "clip": clip.name,
            "rig": motion.rig.name,
            "proportions": proportions.as_dict(),
            "head": HEAD,
            "fps": capture_fps(motion, step),
            "clip_frame_numbers": frames,  # not "*_frames": those name frames with a property
            "contact_gap_m": CONTACT_GAP,
            "contacts": contacts,
            "contact_frames": [t for t, f in zip(frames, frame_ids) if contacts[f]],
        },
        fps=capture_fps(motion, 1),  # the frame ids are clip frame numbers
    )


HEAD = "face"  # the head's look (notes["head"]): captures made before it had none


def clip_frames(n_frames: int, start: int, stop: int | None, step: int) -> list[int]:
    """Clip frame numbers ``range(start, stop, step)``, checked against a clip of ``n_frames``."""
    stop = n_frames if stop is None else stop
    if step < 1 or not 0 <= start < stop <= n_frames:
        raise CaptureError(
            f"frames {start}:{stop}:{step}: need 0 <= start < stop <= {n_frames} "
            "(the clip's frame count) and step >= 1"
        )
    return list(range(start, stop, step))


def capture_fps(motion: MappedMotion, step: int) -> float:
    """Frames per second of a capture taking every ``step``-th frame of the clip."""
    return round(1.0 / motion.frame_time, 2) / step


def body_radii(skeleton: Skeleton) -> np.ndarray:
    """``(B,) float64`` capsule radii (metres), the human template's scaled by the stature (head
    joint above the ankles in the reference) over the humanoid's."""
    return np.array([TEMPLATE[name][2] for name in skeleton.bone_names]) * (
        _stature(skeleton) / _stature(humanoid_skeleton())
    )


def _stature(skeleton: Skeleton) -> float:
    z = skeleton.positions[:, 2]
    return float(z[skeleton.index("head")] - z[skeleton.index("l_ankle")])


def non_adjacent_pairs(skeleton: Skeleton) -> list[tuple[int, int]]:
    """Bone index pairs to watch: each forearm (with the hand) against the torso, head, pelvis,
    thighs and the other arm."""
    bone = {name: b for b, name in enumerate(skeleton.bone_names)}
    pairs = set()
    for side, other in (("l", "r"), ("r", "l")):
        for name in (*_BODY_BONES, f"{other}_elbow", f"{other}_hand"):
            pairs.add(tuple(sorted((bone[f"{side}_hand"], bone[name]))))
    return sorted(pairs)


def touching(body: CapsuleBody, pose: Pose, pairs: list[tuple[int, int]]) -> list[list[str]]:
    """Names of the bone pairs of ``pairs`` less than ``CONTACT_GAP`` apart in ``pose``."""
    names = body.skeleton.bone_names
    return [[names[a], names[b]] for a, b in pairs if part_gap(body, pose, a, b) < CONTACT_GAP]


def framing_ring(
    body: CapsuleBody, poses: list[Pose], n: int, resolution: tuple[int, int], seed: int
) -> list[Camera]:
    """A ring of ``n`` cameras around the mean root, as close as keeps every pose's capsules
    ``IMAGE_MARGIN`` inside every image."""
    target = np.mean([pose.root for pose in poses], axis=0)
    points = np.concatenate([body.joints(pose) for pose in poses])
    radii = np.tile(_joint_radii(body), len(poses))

    def ring(distance: float) -> list[Camera]:
        rng = np.random.default_rng([seed, 2])
        return ring_cameras(n, target, distance, ELEVATIONS_DEG, resolution, rng=rng)

    unit = ring(1.0)
    return ring(max(_distance_scale(cam, target, points, radii) for cam in unit))


def _joint_radii(body: CapsuleBody) -> np.ndarray:
    """``(J,)`` the largest radius of the capsules that end at each joint, metres."""
    radii = np.zeros(body.skeleton.n_joints)
    for (a, b), r in zip(body.skeleton.bones, body.radii):
        radii[[a, b]] = np.maximum(radii[[a, b]], r)
    return radii


def _distance_scale(
    cam: Camera, target: np.ndarray, points: np.ndarray, radii: np.ndarray
) -> float:
    """The factor on ``cam``'s distance from ``target`` that puts the spheres ``points`` ``(N, 3)``
    of ``radii`` ``(N,)`` (metres) ``IMAGE_MARGIN`` inside its image.

    Moving a camera along its line of sight adds to the depth of every point and changes
    nothing else, and a sphere lies in the box of half-size ``r`` around its centre, whose
    farthest-out corner bounds its image.
    """
    away = np.linalg.norm(cam.centre - target)
    q = (points - target) @ cam.R.T
    needed = []
    for axis, size in ((0, cam.width), (1, cam.height)):
        f, c = cam.K[axis, axis], cam.K[axis, 2]
        room = min(c, size - 1 - c) - IMAGE_MARGIN * size
        needed.append(f * (np.abs(q[:, axis]) + radii) / room + radii - q[:, 2])
    return float(np.max(needed) / away)
