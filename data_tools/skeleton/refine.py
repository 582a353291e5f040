"""The pose and the proportions of a fitted skeleton found again in turn, on the frame's hull.

The tracker fits a pose with the bone lengths it is given; the body fit to the rims
(:func:`tracking.body_fit.fit_body_to_rims`) fits bone lengths and radii around the pose it is
given. Either alone stops where the other's error holds it: a template whose legs are short
for the subject and whose torso is long (CMU's subject 2 against mvcap's human: thighs 0.48 m
against 0.41 at the same stature) is scaled to fill the hull, and its head then folds back
into the subject's upper torso, which the rims accept. So both are run in turn: the
skeleton, with its own bone lengths and fitted radii, tracked onto the hull (a human one also
from its head set in line with its upper torso, the head's rest; one whose head is folded
back from that and from its upper torso shortened by the head's length instead; the fit of
the smallest residual kept), then fitted to the rims again, until no joint moves by more than
half the hull's edge (at most :data:`ROUNDS` rounds). On a CMU crouch this took the hull
method's skeleton from 4.5 cm to 0.6 cm mean joint error (docs/skeleton.md).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from data_tools.skeleton.search import body_tracker, own_frame
from recon.mesh import Mesh
from tracking.body_fit import BodyFitOptions, fit_body_to_rims
from tracking.observation import Observation
from tracking.skeleton import Skeleton

ROUNDS = 4  # measured: most fits settle in 2-3, a crouch still gains at the 4th
# A head bent further than this from the upper torso is folded back into it (a template's
# torso too long for the subject), which no neck does: on the CMU windows' true skeletons the
# head (its centre, from the base of the neck) leans 9-71 degrees, folded fits 148-153.
HEAD_FOLDED = np.deg2rad(100.0)


@dataclass(frozen=True, eq=False)
class Refined:
    """Attributes: the ``skeleton`` (metres) and its ``radii (B,)``; ``rounds`` run; the
    rounds (from 1) whose kept fit started with the head in line; each round's hull
    residual ``rms_m``."""

    skeleton: Skeleton
    radii: np.ndarray
    rounds: int
    head_in_line: list[int]
    rms_m: list[float]

    def record(self) -> dict:
        return {
            "rounds": self.rounds,
            "head_set_in_line": self.head_in_line,
            "rms_m": [round(r, 5) for r in self.rms_m],
        }


def refined(
    skeleton: Skeleton,
    radii: np.ndarray,
    mesh: Mesh,
    up: np.ndarray,
    rims: tuple[np.ndarray, np.ndarray],
    edge: float,
    options: BodyFitOptions | None = None,
) -> Refined:
    """``skeleton`` (metres, fitted to the ``rims`` rays with ``radii (B,)``) tracked onto
    ``mesh`` (the frame's hull, edge ``edge`` metres; ``up`` the subject's ``(3,)`` up) and
    fitted to the rims again, in turn (see the module's note)."""
    observation = Observation(mesh.vertices, mesh.normals)
    head_in_line, residuals = [], []
    for round_ in range(1, ROUNDS + 1):
        tracked = [
            (*_tracked(start, radii, observation, up, edge), moved_head)
            for start, moved_head in _starts(skeleton)
        ]
        best, rms, moved_head = min(tracked, key=lambda t: t[1])
        head_in_line += [round_] if moved_head else []
        residuals.append(rms)
        fitted, radii = fit_body_to_rims(best, radii, *rims, edge, options or BodyFitOptions())
        moved = np.linalg.norm(fitted.positions - skeleton.positions, axis=1).max()
        skeleton = fitted
        if moved < edge / 2:
            break
    return Refined(skeleton, radii, round_, head_in_line, residuals)


def _starts(skeleton: Skeleton) -> list[tuple[Skeleton, bool]]:
    """The skeletons a round starts from, each with whether its head was moved: the skeleton
    itself and, for a human one, the skeleton with its head in line with the upper torso (the
    bone from the chest to the neck), at its own length; where the head is folded back
    (:data:`HEAD_FOLDED`), not the skeleton itself but, besides the head in line, the upper
    torso shortened by the head's length, the head in line from there."""
    if not {"chest", "neck", "head"} <= set(skeleton.names):
        return [(skeleton, False)]
    chest, neck, head = (skeleton.index(name) for name in ("chest", "neck", "head"))
    if (skeleton.parents[neck], skeleton.parents[head]) != (chest, neck):
        return [(skeleton, False)]
    joints = skeleton.positions.copy()
    torso = joints[neck] - joints[chest]
    torso /= np.linalg.norm(torso)
    bone = joints[head] - joints[neck]
    joints[head] = joints[neck] + torso * np.linalg.norm(bone)
    in_line = (Skeleton(skeleton.names, skeleton.parents, joints), True)
    if bone @ torso >= np.cos(HEAD_FOLDED) * np.linalg.norm(bone):
        return [(skeleton, False), in_line]
    shorter = joints.copy()
    shorter[[neck, head]] -= torso * np.linalg.norm(bone)
    return [in_line, (Skeleton(skeleton.names, skeleton.parents, shorter), True)]


def _tracked(
    skeleton: Skeleton, radii: np.ndarray, observation: Observation, up: np.ndarray, edge: float
) -> tuple[Skeleton, float]:
    """``skeleton`` fitted to the hull's ``observation`` by the tracker (its bone lengths
    kept) and the fit's residual (metres)."""
    template, start = own_frame(skeleton, up)
    tracker = body_tracker(template, radii, edge)
    result, rms = tracker.fit_from(observation, start)
    return Skeleton(skeleton.names, skeleton.parents, tracker.space.joints(result.pose)), rms
