"""MediaPipe's 33 pose landmarks and what they say about mvcap's 16 human joints.

Landmarks (the person's own left and right): 0 nose, 1-3 left eye (inner, centre, outer),
4-6 right eye, 7/8 ears, 9/10 mouth, 11/12 shoulders, 13/14 elbows, 15/16 wrists, 17/18 pinky,
19/20 index and 21/22 thumb knuckles, 23/24 hips, 25/26 knees, 27/28 ankles, 29/30 heels,
31/32 foot tips (odd: left, even: right, after the face).

Each joint is a weighted mean of landmarks (:func:`joint_weights`), which holds for 3D points
and, to first order, for their projections. The head is the ears' midpoint; the hand the mean
of the wrist and the index and pinky knuckles (the palm's centre). The pelvis, chest and neck,
which no landmark marks, are put where a template skeleton has them (:func:`spine_shares`):
the pelvis and chest a share of the way from the hips' midpoint to the shoulders', the neck a
share of the way from the shoulders' midpoint to the head; mvcap's human (tracking/human.py)
has them where a character rig does, at 4 %, 28 % and 30 % (the BVH scenes' iClone rig about
4 %, 24-28 % and 30-33 %). Hips,
knees, ankles, shoulders and elbows are the landmarks of the same name. docs/skeleton.md
measures what the definitions cost.
"""

from __future__ import annotations

import numpy as np

from tracking.human import NAMES, human_template
from tracking.skeleton import Skeleton

_PAIRS = [(1, 4), (2, 5), (3, 6), (7, 8), (9, 10)] + [(k, k + 1) for k in range(11, 33, 2)]
MIRROR = np.arange(33)
for _left, _right in _PAIRS:
    MIRROR[_left], MIRROR[_right] = _right, _left


def _between(a: dict, b: dict, share: float) -> dict:
    """The landmark weights of the point ``share`` of the way from mean ``a`` to mean ``b``."""
    return {k: (1 - share) * w for k, w in a.items()} | {k: share * w for k, w in b.items()}


def spine_shares(template: Skeleton) -> dict[str, float]:
    """Where ``template`` (mvcap's 16 human joints) has its pelvis and chest along the line
    from its hips' midpoint to its shoulders' (0 at the hips, 1 at the shoulders), and its
    neck along the line from its shoulders' midpoint to its head: the projections' shares."""
    at = dict(zip(template.names, template.positions))
    hips = 0.5 * (at["l_hip"] + at["r_hip"])
    shoulders = 0.5 * (at["l_shoulder"] + at["r_shoulder"])

    def share(joint: str, start: np.ndarray, end: np.ndarray) -> float:
        line = end - start
        return float((at[joint] - start) @ line / max(line @ line, 1e-12))

    return {
        "pelvis": share("pelvis", hips, shoulders),
        "chest": share("chest", hips, shoulders),
        "neck": share("neck", shoulders, at["head"]),
    }


def joint_weights(template: Skeleton | None = None) -> np.ndarray:
    """``(16, 33)``: each joint as a weighted mean of landmarks (rows sum to 1), the spine's
    joints placed as in ``template`` (default: mvcap's human)."""
    shares = spine_shares(template or human_template()[0])
    direct = {"shoulder": (11, 12), "elbow": (13, 14), "hip": (23, 24), "knee": (25, 26)}
    direct |= {"ankle": (27, 28)}
    shoulders, ears, hips = {11: 0.5, 12: 0.5}, {7: 0.5, 8: 0.5}, {23: 0.5, 24: 0.5}
    table = {"head": ears}
    table["neck"] = _between(shoulders, ears, shares["neck"])
    table["pelvis"] = _between(hips, shoulders, shares["pelvis"])
    table["chest"] = _between(hips, shoulders, shares["chest"])
    for part, (left, right) in direct.items():
        table[f"l_{part}"], table[f"r_{part}"] = {left: 1.0}, {right: 1.0}
    table["l_hand"] = {15: 1 / 3, 17: 1 / 3, 19: 1 / 3}
    table["r_hand"] = {16: 1 / 3, 18: 1 / 3, 20: 1 / 3}
    weights = np.zeros((len(NAMES), 33))
    for j, name in enumerate(NAMES):
        for k, w in table[name].items():
            weights[j, k] = w
    return weights


JOINT_WEIGHTS = joint_weights()
# Joints that are landmarks themselves (no mean of distant landmarks): scored in 2D.
DIRECT_JOINTS = tuple(
    n for n in NAMES if n.split("_")[-1] in ("shoulder", "elbow", "hip", "knee", "ankle")
)


def joints_from_landmarks(landmarks: np.ndarray, weights: np.ndarray = JOINT_WEIGHTS) -> np.ndarray:
    """``(..., 16, D)`` joint positions from ``(..., 33, D)`` landmarks (3D points or pixels)
    by ``weights`` (:func:`joint_weights`); NaN where a landmark a joint needs is NaN."""
    used = weights > 0
    out = np.einsum("jk,...kd->...jd", weights, np.nan_to_num(landmarks))
    missing = np.einsum("jk,...k->...j", used.astype(float), np.isnan(landmarks).any(-1)) > 0
    out[missing] = np.nan
    return out


def joint_confidence(confidence: np.ndarray) -> np.ndarray:
    """``(..., 16)``: the smallest confidence of the landmarks each joint needs."""
    used = JOINT_WEIGHTS > 0
    masked = np.where(used, confidence[..., None, :], np.inf)
    return masked.min(axis=-1)
