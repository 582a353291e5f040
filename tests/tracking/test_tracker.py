"""The tracker: known poses recovered, the paper's two defects and each method on them,
suspect and missing frames."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.optimize import minimize_scalar

from data_tools.synth.measure import part_gap
from data_tools.synth.observe import Degradation, degrade
from recon.mesh import Mesh
from tracking.errors import TrackingError
from tracking.gaps import fill_gaps
from tracking.observation import Observation
from tracking.pose import Pose
from tracking.tracker import METHODS, Tracker, TrackOptions

ARM_A, ARM_C = 0, 2  # paper-cg's outer arms (bones j0-j1 and j2-j3), which touch at t8-t10


def perturbed(rig, seed: int, translation=0.03, rotation=0.06):
    rng = np.random.default_rng(seed)
    delta = np.concatenate(
        [
            rng.normal(scale=translation, size=3),
            rng.normal(scale=rotation, size=rig.space.n_params - 3),
        ]
    )
    return rig.space.retract(rig.space.rest(), delta)


def track_one(rig, observation, **options):
    """Track the model's own frame, then ``observation``; returns the second frame's result."""
    tracker = Tracker(rig.model, TrackOptions(**options))
    tracker.step(rig.observe(rig.surface(rig.space.rest())))
    return tracker, tracker.step(observation)


def joint_error(rig, result, truth) -> float:
    return float(np.linalg.norm(result.joints - rig.space.joints(truth), axis=1).mean())


@pytest.mark.parametrize(
    ("metric", "method", "tolerance"),
    [("point-to-plane", method, 0.005) for method in METHODS] + [("point-to-point", "full", 0.2)],
)
def test_a_known_pose_is_recovered_from_a_perturbation(apart, metric, method, tolerance):
    """The true surface, sampled unlike the model: each method recovers the pose to within
    ``tolerance`` model edges (point-to-plane measured 0.001-0.002 edges; point-to-point stalls
    short of the minimum, measured 0.15 edges, see docs/tracking.md)."""
    truth = perturbed(apart, seed=3)
    start_error = np.linalg.norm(
        apart.space.joints(truth) - apart.space.joints(apart.space.rest()), axis=1
    )
    assert start_error.mean() > 0.05
    observation = apart.observe(apart.surface(truth))
    _, result = track_one(apart, observation, metric=metric, method=method)
    assert joint_error(apart, result, truth) < tolerance * apart.model.edge
    assert result.converged and result.status == "ok"
    assert result.iterations > 1 and result.energy > 0


# ---------------------------------------------------------------- the paper's two defects
#
# Modelled reconstructions of paper-cg at the model's resolution (observed points 0.9 model
# edges apart, the edge e = 3 cm here), as docs/method.md describes them:
# - a phantom volume: a ball of 5 e radius sunk 1 e into arm C, its surface seen by no camera
#   pair (ZNCC -1) and the true surface inside it lost;
# - contact: arms A and C touching (4 mm apart); the visual hull leaves the crevice between them
#   uncarved (the space within ``width`` of both arms), so the true surface in it is lost and the
#   crevice's boundary is observed instead, as photo-consistent as the true surface (ZNCC 0.8),
#   as the paper has it: only the model side (rho_c) can tell.
# Joint errors are in model edges: "holds" is a worst joint under 0.1 e, "loses" a mean or worst
# joint error of a few tenths of an edge. The figures each test measured are in its docstring.


def errors(rig, observation, truth, methods=tuple(METHODS)) -> dict[str, tuple[float, float]]:
    """``{method: (mean, worst)}`` joint error in model edges after tracking ``observation``."""
    found = {}
    for method in methods:
        _, result = track_one(rig, observation, method=method)
        error = np.linalg.norm(result.joints - rig.space.joints(truth), axis=1) / rig.model.edge
        found[method] = (float(error.mean()), float(error.max()))
    return found


def touching_truth(rig, seed: int) -> Pose:
    """A small random motion of the touching rig with arm C then turned about arm B, so that
    A and C keep the reference gap instead of passing through each other."""
    start = perturbed(rig, seed, translation=0.01, rotation=0.02)
    joints = rig.space.joints(start)
    axis = (joints[2] - joints[1]) / np.linalg.norm(joints[2] - joints[1])
    gap = part_gap(rig.body, rig.reference, ARM_A, ARM_C)

    def turned(angle: float) -> Pose:
        delta = np.zeros(rig.space.n_params)
        delta[9:12] = angle * axis  # the rotation of j2, which carries arm C
        return rig.space.retract(start, delta)

    def miss(angle: float) -> float:
        return (part_gap(rig.body, rig.body_pose(turned(angle)), ARM_A, ARM_C) - gap) ** 2

    truth = turned(minimize_scalar(miss, bounds=(-0.1, 0.1), method="bounded").x)
    assert part_gap(rig.body, rig.body_pose(truth), ARM_A, ARM_C) == pytest.approx(gap, abs=1e-4)
    return truth


def crevice_observation(rig, truth, width_edges: float) -> Observation:
    """The true surface with the crevice between arms A and C (``width_edges`` model edges)
    uncarved: the surface in it lost, its boundary observed with the true surface's ZNCC."""
    edge = rig.model.edge
    width = width_edges * edge
    degradation = Degradation(
        phantom=False,
        contact_cut=width,
        bridge=width,
        bridge_zncc=(0.8, 0.1),
        noise=0.0,
        step=0.9 * edge,
    )
    pose = rig.body_pose(truth)
    rng = np.random.default_rng(0)
    mesh = degrade(rig.surface(truth), rig.body, pose, [], [], degradation, rng)
    return Observation(mesh.vertices, mesh.normals, mesh.attributes["zncc"].astype(np.float64))


def with_phantom(rig, truth, observation: Observation) -> Observation:
    """``observation`` with a phantom ball of 5 model edges' radius sunk 1 edge into arm C, on
    the side away from arm A: its surface at the mesh's resolution with ZNCC -1, and the
    observed points inside it removed."""
    edge = rig.model.edge
    pose = rig.body_pose(truth)
    a, c = rig.body.posed_segments(pose)[[ARM_A, ARM_C]]
    side = np.cross(c[1] - c[0], a[1] - a[0])
    radius = 5 * edge
    centre = c.mean(axis=0) + (rig.body.radii[ARM_C] + radius - edge) * side / np.linalg.norm(side)
    spacing = 0.9 * edge
    directions = fibonacci_sphere(round(4 * np.pi * radius**2 / (spacing**2 * np.sqrt(3) / 2)))
    ball = centre + radius * directions
    outside = rig.body.signed_distance(ball, pose) > 0
    kept = np.linalg.norm(observation.points - centre, axis=1) > radius
    return Observation(
        np.vstack([observation.points[kept], ball[outside]]),
        np.vstack([observation.normals[kept], directions[outside]]),
        np.concatenate([observation.zncc[kept], np.full(outside.sum(), -1.0)]),
    )


def fibonacci_sphere(n: int) -> np.ndarray:
    """``(n, 3)`` evenly spread unit vectors (a Fibonacci lattice)."""
    i = np.arange(n) + 0.5
    z = 1 - 2 * i / n
    ring = np.sqrt(1 - z * z)
    phi = np.pi * (1 + np.sqrt(5)) * i
    return np.column_stack([ring * np.cos(phi), ring * np.sin(phi), z])


def test_a_phantom_fails_icp_and_rho_c_and_not_rho_p_or_full(apart):
    """Arms apart, a phantom beside arm C. Measured (mean / worst joint, edges): icp 0.34 /
    0.84, rho_c 0.37 / 0.79, rho_p 0.0031 / 0.0048, full 0.0020 / 0.0028."""
    truth = perturbed(apart, seed=1, translation=0.01, rotation=0.02)
    found = errors(apart, with_phantom(apart, truth, apart.observe(apart.surface(truth))), truth)
    for method in ("icp", "rho_c"):
        assert found[method][0] > 0.25, found
    for method, worst in (("rho_p", 0.012), ("full", 0.007)):
        assert found[method][1] < worst, found
    assert found["icp"][0] - found["full"][0] > 0.25, found
    # nothing in contact: rho_c has nothing to fix on top of rho_p
    assert abs(found["full"][0] - found["rho_p"][0]) * apart.model.edge < 0.001, found


@pytest.mark.parametrize(
    "width",
    [
        3.5,
        pytest.param(
            5.0,
            marks=pytest.mark.xfail(
                strict=True,
                reason="rho_c reaches about 2 edges (tau_c = 1 edge): a crevice 5 edges wide "
                "halves icp's error but is not held. Measured (mean / worst joint, edges): icp "
                "0.56 / 1.03, rho_p 0.55 / 1.02, rho_c 0.26 / 0.48, full 0.26 / 0.48",
            ),
        ),
    ],
)
def test_contact_fails_icp_and_rho_p_and_not_rho_c_or_full(touching, width):
    """Arms A and C touching, the crevice ``width`` edges wide. Measured at 3.5 edges (mean /
    worst joint, edges): icp 0.11 / 0.24, rho_p 0.11 / 0.24, rho_c 0.047 / 0.070, full 0.042
    / 0.067 (over seeds 1-6: icp's worst 0.24-0.34, full's 0.02-0.07)."""
    truth = touching_truth(touching, seed=1)
    found = errors(touching, crevice_observation(touching, truth, width), truth)
    for method in ("icp", "rho_p"):
        assert found[method][1] > 0.2, found
    for method in ("rho_c", "full"):
        assert found[method][1] < 0.1, found
    assert found["icp"][1] - found["full"][1] > 0.15, found
    # the crevice is as photo-consistent as the body: rho_p has nothing to fix on top of rho_c
    assert abs(found["full"][0] - found["rho_c"][0]) * touching.model.edge < 0.001, found
    assert abs(found["rho_p"][0] - found["icp"][0]) * touching.model.edge < 0.001, found


def test_contact_and_a_phantom_together_need_both_weights(touching):
    """The 3.5-edge crevice and the phantom in one frame: only full holds. Measured (mean /
    worst joint, edges): icp 0.52 / 1.45, rho_c 0.52 / 1.21, rho_p 0.11 / 0.27, full 0.044 /
    0.071."""
    truth = touching_truth(touching, seed=1)
    observation = with_phantom(touching, truth, crevice_observation(touching, truth, 3.5))
    found = errors(touching, observation, truth)
    assert found["full"][1] < 0.1, found
    for method in ("icp", "rho_c", "rho_p"):
        assert found[method][1] > 0.2, found
        assert found[method][1] - found["full"][1] > 0.15, found


def test_a_bad_frame_is_suspect_and_tracking_goes_on(apart):
    truth = perturbed(apart, seed=4, translation=0.01, rotation=0.02)
    tracker = Tracker(apart.model, TrackOptions(method="icp"))
    tracker.step(apart.observe(apart.surface(apart.space.rest())))
    tracker.step(apart.observe(apart.surface(truth)))
    rng = np.random.default_rng(0)
    garbage, normals = rng.uniform(-2, 2, size=(3000, 3)), rng.normal(size=(3000, 3))
    bad = tracker.step(Observation(garbage, normals / np.linalg.norm(normals, axis=1)[:, None]))
    assert bad.status == "suspect"
    after = tracker.step(apart.observe(apart.surface(truth)))
    assert len(tracker.results) == 4 and np.isfinite(after.joints).all()
    assert after.start != "prediction"  # no prediction from a suspect frame
    assert joint_error(apart, after, truth) < 0.1 * 0.03


def test_a_missing_frame_carries_the_pose_and_is_filled_in_between(apart):
    truth = perturbed(apart, seed=5, translation=0.01, rotation=0.02)
    tracker = Tracker(apart.model, TrackOptions(method="icp"))
    tracker.step(apart.observe(apart.surface(apart.space.rest())))
    carried = tracker.carry("no mesh")
    assert carried.status == "missing" and carried.pose is tracker.results[0].pose
    after = tracker.step(apart.observe(apart.surface(truth)))
    assert after.start == "previous" and joint_error(apart, after, truth) < 0.1 * 0.03
    filled = fill_gaps(tracker.space, tracker.results)
    middle = tracker.space.interpolate(tracker.results[0].pose, after.pose, 0.5)
    assert filled[1].status == "missing" and filled[1].start == "interpolated"
    assert np.allclose(filled[1].joints, tracker.space.joints(middle))
    assert filled[0] is tracker.results[0] and filled[2] is after


def test_the_model_frame_cannot_be_missing(apart):
    with pytest.raises(TrackingError, match="model's own frame"):
        Tracker(apart.model).carry("no mesh")


def test_noisy_normals_are_refitted_for_point_to_plane(apart):
    """1 cm noise on 3 cm edges: the mesh's own normals point anywhere, fitted ones do not."""
    truth = perturbed(apart, seed=6, translation=0.01, rotation=0.02)
    mesh = apart.surface(truth)
    rng = np.random.default_rng(1)
    noisy = mesh.vertices + rng.normal(scale=0.01, size=mesh.vertices.shape)
    raw = Mesh(noisy, mesh.faces).with_vertex_normals()
    observation = Observation(noisy, raw.normals, np.full(len(noisy), 0.9))
    _, own = track_one(apart, observation, method="icp", normal_radius=0)
    _, fitted = track_one(apart, observation, method="icp")
    assert joint_error(apart, fitted, truth) < 0.5 * joint_error(apart, own, truth)
    assert joint_error(apart, fitted, truth) < 0.01


def test_options_are_checked():
    bad_options = (
        {"method": "nope"},
        {"metric": "nope"},
        {"prediction": "nope"},
        {"strides": (0,)},
        {"normal_radius": -1.0},
    )
    for bad in bad_options:
        with pytest.raises(TrackingError):
            TrackOptions(**bad)
