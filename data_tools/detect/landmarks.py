"""MediaPipe's 33 pose landmarks and what they say about mvcap's 16 human joints.

Landmarks (the person's own left and right): 0 nose, 1-3 left eye (inner, centre, outer),
4-6 right eye, 7/8 ears, 9/10 mouth, 11/12 shoulders, 13/14 elbows, 15/16 wrists, 17/18 pinky,
19/20 index and 21/22 thumb knuckles, 23/24 hips, 25/26 knees, 27/28 ankles, 29/30 heels,
31/32 foot tips (odd: left, even: right, after the face).

Each joint is a weighted mean of landmarks (:data:`JOINT_WEIGHTS`), which holds for 3D points
and, to first order, for their projections. The head is the ears' midpoint; the hand the mean
of the wrist and the index and pinky knuckles (the palm's centre); the pelvis the hips'
midpoint raised 31 % of the way to the shoulders' midpoint and the chest 74 %; the neck 57 %
of the way from the shoulders' midpoint to the ears' (where the template, tracking/human.py,
has them). Hips, knees, ankles, shoulders and
elbows are the landmarks of the same name. The neck, chest and pelvis of a detector are not
where the synthetic humanoid puts them (its spine is a segment through the capsules' axes):
docs/skeleton.md measures what that costs.
"""

from __future__ import annotations

import numpy as np

from tracking.human import NAMES

_PAIRS = [(1, 4), (2, 5), (3, 6), (7, 8), (9, 10)] + [(k, k + 1) for k in range(11, 33, 2)]
MIRROR = np.arange(33)
for _left, _right in _PAIRS:
    MIRROR[_left], MIRROR[_right] = _right, _left


def _between(a: dict, b: dict, share: float) -> dict:
    """The landmark weights of the point ``share`` of the way from mean ``a`` to mean ``b``."""
    return {k: (1 - share) * w for k, w in a.items()} | {k: share * w for k, w in b.items()}


def _weights() -> np.ndarray:
    """``(16, 33)``: each joint as a weighted mean of landmarks (rows sum to 1)."""
    direct = {"shoulder": (11, 12), "elbow": (13, 14), "hip": (23, 24), "knee": (25, 26)}
    direct |= {"ankle": (27, 28)}
    shoulders, ears, hips = {11: 0.5, 12: 0.5}, {7: 0.5, 8: 0.5}, {23: 0.5, 24: 0.5}
    table = {"head": ears}
    table["neck"] = _between(shoulders, ears, 0.57)
    table["pelvis"] = _between(hips, shoulders, 0.31)
    table["chest"] = _between(hips, shoulders, 0.74)
    for part, (left, right) in direct.items():
        table[f"l_{part}"], table[f"r_{part}"] = {left: 1.0}, {right: 1.0}
    table["l_hand"] = {15: 1 / 3, 17: 1 / 3, 19: 1 / 3}
    table["r_hand"] = {16: 1 / 3, 18: 1 / 3, 20: 1 / 3}
    weights = np.zeros((len(NAMES), 33))
    for j, name in enumerate(NAMES):
        for k, w in table[name].items():
            weights[j, k] = w
    return weights


JOINT_WEIGHTS = _weights()
# Joints that are landmarks themselves (no mean of distant landmarks): scored in 2D.
DIRECT_JOINTS = tuple(
    n for n in NAMES if n.split("_")[-1] in ("shoulder", "elbow", "hip", "knee", "ankle")
)


def joints_from_landmarks(landmarks: np.ndarray) -> np.ndarray:
    """``(..., 16, D)`` joint positions from ``(..., 33, D)`` landmarks (3D points or pixels);
    NaN where a landmark a joint needs is NaN."""
    used = JOINT_WEIGHTS > 0
    out = np.einsum("jk,...kd->...jd", JOINT_WEIGHTS, np.nan_to_num(landmarks))
    missing = np.einsum("jk,...k->...j", used.astype(float), np.isnan(landmarks).any(-1)) > 0
    out[missing] = np.nan
    return out


def joint_confidence(confidence: np.ndarray) -> np.ndarray:
    """``(..., 16)``: the smallest confidence of the landmarks each joint needs."""
    used = JOINT_WEIGHTS > 0
    masked = np.where(used, confidence[..., None, :], np.inf)
    return masked.min(axis=-1)
