"""Poses for frames the tracker had no observation of, once the frames around them are known."""

from __future__ import annotations

from dataclasses import replace
from itertools import pairwise

from tracking.pose import PoseSpace
from tracking.tracker import TrackedFrame


def fill_gaps(space: PoseSpace, results: list[TrackedFrame]) -> list[TrackedFrame]:
    """``results`` with each run of "missing" frames between two fitted frames given poses
    interpolated between those two (``start`` "interpolated"), evenly in frame index.

    While tracking, a missing frame carries the previous pose forward (the next fit starts
    there); afterwards the frame on each side is known, and for motion that is smooth over a
    few frames the interpolation is the better estimate. Missing frames at the end keep the
    carried pose. Status stays "missing": these poses are not fitted to data.
    """
    filled = list(results)
    fitted = [i for i, r in enumerate(results) if r.status != "missing"]
    for a, b in pairwise(fitted):
        for i in range(a + 1, b):
            pose = space.interpolate(results[a].pose, results[b].pose, (i - a) / (b - a))
            filled[i] = replace(
                results[i], pose=pose, joints=space.joints(pose), start="interpolated"
            )
    return filled
