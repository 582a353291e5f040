"""The tracker: known poses recovered, the paper's defects, suspect frames."""

from __future__ import annotations

import numpy as np
import pytest

from recon.mesh import Mesh
from tracking.errors import TrackingError
from tracking.gaps import fill_gaps
from tracking.observation import Observation
from tracking.terms.data import METRICS
from tracking.tracker import Tracker, TrackOptions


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


@pytest.mark.parametrize("metric", METRICS)
def test_a_known_pose_is_recovered_from_a_perturbation(apart, metric):
    truth = perturbed(apart, seed=3)
    start_error = np.linalg.norm(
        apart.space.joints(truth) - apart.space.joints(apart.space.rest()), axis=1
    )
    assert start_error.mean() > 0.05
    _, result = track_one(apart, apart.observe(apart.surface(truth)), metric=metric)
    tolerance = 0.1 if metric == "point-to-plane" else 0.3  # of the 3 cm mesh edge
    assert joint_error(apart, result, truth) < tolerance * 0.03
    assert result.converged and result.status == "ok"
    assert result.iterations > 1 and result.energy > 0


def defective_observation(rig, truth, seed=0) -> Observation:
    """Arms A and C touching: C's contact region cut away, and a phantom blob (ZNCC -1) beside
    C, where a visual hull leaves one."""
    pose = rig.body_pose(truth)
    mesh = rig.surface(truth)
    to_a = rig.body.part_distances(mesh.vertices, pose)[:, 0]
    keep = ~((mesh.attributes["part"] == 2) & (to_a < 0.04))
    a, c = rig.body.posed_segments(pose)[[0, 2]]
    side = np.cross(c[1] - c[0], a[1] - a[0])
    centre = c.mean(axis=0) + 0.22 * side / np.linalg.norm(side)
    rng = np.random.default_rng(seed)
    normals = rng.normal(size=(800, 3))
    normals /= np.linalg.norm(normals, axis=1, keepdims=True)
    blob = centre + 0.12 * normals
    outside = rig.body.signed_distance(blob, pose) > 0.01
    return Observation(
        np.vstack([mesh.vertices[keep], blob[outside]]),
        np.vstack([mesh.normals[keep], normals[outside]]),
        np.concatenate([np.full(keep.sum(), 0.9), np.full(outside.sum(), -1.0)]),
    )


def test_missing_surface_and_a_phantom_are_tracked_by_full_and_not_by_icp(touching):
    truth = perturbed(touching, seed=1, translation=0.01, rotation=0.02)
    observation = defective_observation(touching, truth)
    _, full = track_one(touching, observation, method="full")
    _, icp = track_one(touching, observation, method="icp")
    assert joint_error(touching, full, truth) < 0.005
    assert joint_error(touching, icp, truth) > 0.01
    assert full.status == "ok"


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
