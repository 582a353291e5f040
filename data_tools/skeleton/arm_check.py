"""A fitted skeleton's arms checked on the frame's visual hull: a hand the detector lost, an
elbow that the confident views agree on wrongly, or an arm the hull fit left in a phantom
corner, is a whole arm off while the rest of the skeleton is right; each arm is started again
on the hull from the hull fit's arm starts and kept where its body explains the rims better
(:mod:`data_tools.skeleton.search`). Not on a loose hull, which has room for an arm where
there is none (:func:`hull_looseness`)."""

from __future__ import annotations

import numpy as np

from data_tools.skeleton.search import (
    SEARCH_COARSENING,
    FitCosts,
    arm_restarts,
    body_tracker,
    coarse_observation,
    own_frame,
)
from data_tools.skeleton.starts import PosedBody, torso_frame
from recon.mesh import Mesh
from tracking.capsules import segment_distance, segment_distances
from tracking.model import mesh_resolution
from tracking.observation import Observation
from tracking.skeleton import Skeleton
from tracking.template import away_from_body

# A hull this many times the body's volume holds room for an arm where there is none: the
# hull and the outlines no longer tell the right arm from a wrong one. Measured (the body's
# capsules at the template's radii): 1.08-1.20 on the CMU windows with a person detected
# upright, 1.13 on the humanoid (12 and 8 cameras), 1.51 on 002_06's crouch (limbs folded
# against the body); 2.26 on the Pose2Sim demo's 3 views and 2.35 on the uu recording's (its
# chair inside the masks), where a 1-2 % fall of the residual took wrong arms. Between them.
LOOSE_HULL = 1.8
# A hull with more than FAR_SHARE of its vertices away from the body (farther than
# tracking.template.FAR_REACH of the stature from every bone) has parts its volume may not
# show: where two of few views face each other, the cones of the limbs cross again metres away
# in thin parts. A start whose arms are wrong leaves little there. Measured: 0.0 % on the CMU
# windows' and the humanoid's hulls of 12, 8 and 6 views; 18 % on 005_12 at 4 of its 12
# cameras (0, 120, 180 and 270 degrees: parts 2 m to either side, the volume 1.71 times the
# body's, which the fit was then pulled onto); 4.8 % around the humanoid's skeleton turned 90
# degrees on its 8 views (10.9 % at a fifth).
FAR_SHARE = 0.1


def refit_arms(
    skeleton: Skeleton,
    radii: np.ndarray,
    mesh: Mesh,
    up: np.ndarray,
    rims: tuple[np.ndarray, np.ndarray],
) -> tuple[Skeleton, list[str]]:
    """A human ``skeleton`` (metres, fitted to the rims with ``radii (B,)``) with each arm
    started again on ``mesh`` (the frame's hull) from the arm starts (:data:`LIMB_STARTS`,
    turned with its torso: :func:`torso_frame`), its own bone lengths kept: the skeleton is
    fitted to the hull by the tracker, then each arm is moved to another start's fit where
    that fit's body explains the ``rims`` better and its residual is within
    :data:`ARM_TIE` of the kept one's. A hand the detector lost, or an elbow two wrong views
    agreed on, is found on the hull. Returns the
    skeleton with the elbows and hands of the moved arms replaced, and the starts taken. The
    arms are set in the detected pose, not in its fit: a wrong elbow pulls the whole fit off
    (on a CMU window it moved every joint by 5 cm). The caller leaves a loose hull out
    (:func:`hull_to_body`, :data:`LOOSE_HULL`)."""
    edge = mesh_resolution(mesh.vertices, mesh.faces)
    observation = coarse_observation(mesh)
    template, start = own_frame(skeleton, up)
    torso = torso_frame(template)
    tracker = body_tracker(template, radii, SEARCH_COARSENING * edge)
    fits = {"detected": tracker.fit_from(observation, start)}
    body = PosedBody(template, radii, start.rotations)
    costs = FitCosts(fits, lambda _: tracker, lambda _: body, rims, edge)
    key, moved = "detected", []
    for side in "lr":
        kept = arm_restarts(
            tracker,
            observation,
            fits,
            key,
            side,
            costs.explains_rims_better,
            {"detected": start},
            torso,
        )
        moved += [] if kept == key else [f"{side}_elbow", f"{side}_hand"]
        key = kept
    joints = skeleton.positions.copy()
    if moved:
        final = body_tracker(template, radii, edge)
        fitted, _ = final.fit_from(Observation(mesh.vertices, mesh.normals), fits[key][0].pose)
        index = [skeleton.index(name) for name in moved]
        joints[index] = final.space.joints(fitted.pose)[index]
    taken = key.removeprefix("detected").removeprefix(", ")
    return Skeleton(skeleton.names, skeleton.parents, joints), taken.split(", ") if taken else []


def hull_looseness(mesh: Mesh, skeleton: Skeleton, radii: np.ndarray) -> dict[str, float]:
    """How loose ``mesh`` (a closed hull, metres) is around the body of ``skeleton``'s bones
    at ``radii (B,)``: its volume over the body's (:func:`hull_to_body`) and the share of its
    vertices away from the body (:func:`tracking.template.away_from_body`)."""
    distances = segment_distances(mesh.vertices, skeleton.positions[skeleton.bones])
    away = float(away_from_body(skeleton, distances).mean())
    return {
        "hull_to_body": round(hull_to_body(mesh, skeleton, radii), 3),
        "hull_away_from_body": round(away, 4),
    }


def is_loose(looseness: dict[str, float]) -> bool:
    """Whether a hull of :func:`hull_looseness` has room for limbs where there are none."""
    return (
        looseness["hull_to_body"] >= LOOSE_HULL
        or looseness.get("hull_away_from_body", 0.0) > FAR_SHARE
    )


def hull_to_body(mesh: Mesh, skeleton: Skeleton, radii: np.ndarray) -> float:
    """The volume of ``mesh`` (a closed hull, metres) over the body's: the union of the
    capsules of radii ``radii`` ``(B,)`` around the bones, counted on a grid of half the
    hull's edge, coarser where that would pass :data:`_GRID_POINTS` (a fine hull of a large
    subject)."""
    low = skeleton.positions.min(axis=0) - radii.max()
    high = skeleton.positions.max(axis=0) + radii.max()
    box = float(np.prod(high - low))
    step = max(mesh_resolution(mesh.vertices, mesh.faces) / 2, (box / _GRID_POINTS) ** (1 / 3))
    axes = [np.arange(a, b + step, step) for a, b in zip(low, high)]
    points = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)
    inside = np.zeros(len(points), dtype=bool)
    for (a, b), radius in zip(skeleton.positions[skeleton.bones], radii):
        inside |= segment_distance(points, a, b) < radius
    return mesh.volume() / (inside.sum() * step**3)


_GRID_POINTS = 4_000_000  # about 100 MB of grid, 0.4 GB at the peak of a bone's distances
