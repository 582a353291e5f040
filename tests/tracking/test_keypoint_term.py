"""The keypoint term: markers projected into pinhole views against 2D detections; its
Jacobian, its balance against Eq. 4, and a limb the surface lost held by the keypoints."""

from __future__ import annotations

import numpy as np
import pytest

from tracking.errors import TrackingError
from tracking.keypoints import KeypointFrame, KeypointViews, carrying_bones, place_markers
from tracking.observation import Observation
from tracking.terms.data import DataTerm
from tracking.terms.keypoints import Balance, KeypointOptions, KeypointTerm
from tracking.tracker import Tracker, TrackOptions

FOCAL = 800.0


def ring_views(n: int, radius: float = 3.0, height: float = 1.0) -> KeypointViews:
    """``n`` cameras on a circle about the world's z axis at ``radius`` metres, looking at the
    point (0, 0, height)."""
    R, t = [], []
    for angle in np.linspace(0, 2 * np.pi, n, endpoint=False):
        centre = np.array([radius * np.cos(angle), radius * np.sin(angle), height])
        forward = -centre + [0, 0, height]
        forward /= np.linalg.norm(forward)
        right = np.cross(forward, [0, 0, 1.0])
        right /= np.linalg.norm(right)
        down = np.cross(forward, right)
        rotation = np.stack([right, down, forward])
        R.append(rotation)
        t.append(-rotation @ centre)
    return KeypointViews(np.array(R), np.array(t), np.full((n, 2), FOCAL))


def detections(views: KeypointViews, points: np.ndarray, noise_px=0.0, seed=0) -> KeypointFrame:
    xy, _ = views.project(points)
    rng = np.random.default_rng(seed)
    xy = xy + rng.normal(scale=noise_px / FOCAL, size=xy.shape)
    return KeypointFrame(xy, np.full(xy.shape[:2], 0.9))


def markers_on_joints(rig, shift=0.0):
    joints = np.arange(rig.space.skeleton.n_joints)
    points = rig.space.skeleton.positions + shift
    return place_markers(rig.space.skeleton, joints, points, np.full(len(joints), 0.1))


def test_markers_ride_their_bones(apart):
    """A marker off its joint moves with the bone that ends at the joint (the root's with the
    first bone leaving it), exactly as the skin-bone model's vertices of that bone do."""
    space = apart.space
    markers = markers_on_joints(apart, shift=np.array([0.02, -0.01, 0.03]))
    pose = space.retract(space.rest(), np.random.default_rng(4).normal(0, 0.2, space.n_params))
    R, t = space.bone_transforms(pose)
    moved = markers.posed(R, t)
    joints = space.joints(pose)
    offsets = np.einsum("kij,j->ki", R[markers.bones], [0.02, -0.01, 0.03])
    assert np.allclose(moved, joints + offsets, atol=1e-12)
    assert list(carrying_bones(space.skeleton, [0, 1])) == [0, 0]


def test_a_far_keypoint_is_put_on_its_joint(apart):
    skeleton = apart.space.skeleton
    points = skeleton.positions.copy()
    points[1] += [0.5, 0, 0]
    points[2] = np.nan
    markers = place_markers(skeleton, np.arange(4), points, np.full(4, 0.1))
    assert np.allclose(markers.rest, skeleton.positions)


def keypoint_term(rig, views, frame, weight=1.0):
    balance = Balance(lambda: 1.0, 0.01, rig.model.n_parts, 2.0)
    term = KeypointTerm(
        rig.space, markers_on_joints(rig), views, frame, balance, KeypointOptions(weight)
    )
    return term


def test_analytic_jacobian_matches_finite_differences(apart):
    space, views = apart.space, ring_views(4)
    truth = space.retract(space.rest(), np.random.default_rng(1).normal(0, 0.1, space.n_params))
    pose = space.retract(space.rest(), np.random.default_rng(2).normal(0, 0.1, space.n_params))
    term = keypoint_term(apart, views, detections(views, space.joints(truth), noise_px=3))
    term.refresh(pose)
    eps = 1e-6

    def r(delta):
        return term.residuals(space.retract(pose, delta)).reshape(-1)

    numeric = np.stack([(r(eps * e) - r(-eps * e)) / (2 * eps) for e in np.eye(space.n_params)], 1)
    used = np.isfinite(r(np.zeros(space.n_params)))
    J = numeric[used]
    w = np.repeat((term.scale * term.weights).reshape(-1), 2)[used]
    residual = r(np.zeros(space.n_params))[used]
    system = term.linearize(pose)
    scale = np.abs(system.H).max()
    assert scale > 0
    assert np.allclose(system.H, J.T @ (w[:, None] * J), atol=1e-6 * scale)
    assert np.allclose(system.g, J.T @ (w * residual), atol=1e-6 * np.abs(system.g).max())
    assert system.energy == pytest.approx(term.energy(pose), rel=1e-12)
    assert system.energy == pytest.approx(w @ residual**2, rel=1e-9)


def _scale(rig, views, frame, data_noise=0.01, noise_px=4.0, weight=1.0, pair_rows=1):
    """The keypoint term's ``(K,)`` balance against a data term of sum of weights 2 over 3
    bones, refreshed at the rest pose."""
    balance = Balance(lambda: 2.0, data_noise, 3, noise_px, pair_rows=pair_rows)
    options = KeypointOptions(weight=weight)
    term = KeypointTerm(rig.space, markers_on_joints(rig), views, frame, balance, options)
    term.refresh(rig.space.rest())
    return term.scale


def test_the_balance_follows_the_noise(apart):
    """lambda = weight W_d sigma_d^2 k / (2 B sigma_k^2 V): twice the keypoint noise, a
    quarter of the weight; twice the surface's noise, four times; point-to-point pairs (k = 3
    rows each) three times."""
    views = ring_views(3)
    frame = detections(views, apart.space.skeleton.positions)

    def scale(*args, **kwargs):
        every = _scale(apart, views, frame, *args, **kwargs)
        assert np.ptp(every) == 0  # every marker seen by the three views
        return every[0]

    assert scale() == pytest.approx(2.0 * 0.01**2 / (2 * 3 * 4.0**2 * 3))
    assert scale(noise_px=8.0) == pytest.approx(scale() / 4)
    assert scale(data_noise=0.02) == pytest.approx(scale() * 4)
    assert scale(weight=0.5) == pytest.approx(scale() / 2)
    assert scale(pair_rows=3) == pytest.approx(scale() * 3)
    assert scale(noise_px=0.01) == scale(noise_px=1.0)  # the noise floor


def test_a_markers_views_together_are_one_measurement(apart):
    """A marker detected in 1 view of 3 has each detection weigh three times one detected in
    all three (more views do not make a detector's landmark more exact than the surface)."""
    views = ring_views(3)
    frame = detections(views, apart.space.skeleton.positions)
    confidence = frame.confidence.copy()
    confidence[1:, 2] = 0.0
    scale = _scale(apart, views, KeypointFrame(frame.xy, confidence))
    others = np.delete(scale, 2)
    assert np.ptp(others) == 0 and scale[2] == pytest.approx(3 * others[0])


def test_an_outlier_detection_barely_counts(apart):
    """A detection 100 noise levels off keeps under 0.1 % of its weight (Cauchy)."""
    views = ring_views(4)
    points = apart.space.skeleton.positions.copy()
    frame = detections(views, points)
    xy = frame.xy.copy()
    xy[0, 3] += 200 / FOCAL
    term = keypoint_term(apart, views, KeypointFrame(xy, frame.confidence))
    term.refresh(apart.space.rest())
    assert term.weights[0, 3] < 1e-3 * term.weights[1, 3]


def test_keypoints_hold_a_limb_the_surface_lost(apart):
    """paper-cg's arm C turned by 0.45 rad while its surface is gone from the observation but
    for its root (as a four-camera hull loses a forearm): the surface alone leaves its tip
    more than a quarter of the move behind, the keypoints of four views (2 px noise) bring it
    within half a centimetre. Measured: moved 44.6 cm; surface alone 12.9 cm off, keypoints 0.33."""
    space = apart.space
    delta = np.zeros(space.n_params)
    column = 3 + 3 * int(np.flatnonzero(space.active == 2)[0])
    delta[column : column + 3] = [0.0, 0.45, 0.0]
    truth = space.retract(space.rest(), delta)
    mesh = apart.surface(truth)
    a, c = space.joints(truth)[[2, 3]]
    keep = (mesh.vertices - a) @ (c - a) / np.sum((c - a) ** 2) < 0.15
    lost = Observation(mesh.vertices[keep], mesh.normals[keep], np.full(keep.sum(), 0.9))
    views = ring_views(4)
    first_frame = apart.observe(apart.surface(space.rest()))
    tip = {}
    for name, seen in (("surface", False), ("keypoints", True)):
        tracker = Tracker(
            apart.model, TrackOptions(method="icp"), markers=markers_on_joints(apart), views=views
        )
        rest, moved = space.skeleton.positions, space.joints(truth)
        tracker.step(first_frame, detections(views, rest, 0.0, seed=1) if seen else None)
        result = tracker.step(lost, detections(views, moved, 2.0, seed=2) if seen else None)
        tip[name] = float(np.linalg.norm(result.joints[3] - moved[3]))
    move = float(np.linalg.norm(space.joints(truth)[3] - space.skeleton.positions[3]))
    assert move > 0.2
    assert tip["surface"] > 0.25 * move, (move, tip)
    assert tip["keypoints"] < 0.005, (move, tip)


def test_keypoints_are_checked():
    with pytest.raises(TrackingError, match=r"weight -1: must be"):
        KeypointOptions(weight=-1)
    with pytest.raises(TrackingError, match=r"robust nan: must be"):
        KeypointOptions(robust=float("nan"))
    with pytest.raises(TrackingError, match="positive focal"):
        KeypointViews(np.eye(3)[None], np.zeros((1, 3)), np.zeros((1, 2)))


def test_the_first_frame_weighs_its_keypoints_by_its_own_residual(apart):
    """Before any frame is tracked, the surface's noise is the frame's own RMS residual at the
    start (here 6 cm of noise along the normals), not the floor of half an edge (with it, the
    first frame of a four-camera window, 0.74 cm against its 31 cm residual, weighed its
    keypoints 1700 times less than the frames after and lost an elbow by 22 cm); once frames
    are ``ok``, their median."""
    space = apart.space
    mesh = apart.surface(space.rest())
    along = np.random.default_rng(5).normal(0, 0.06, (mesh.n_vertices, 1)) * mesh.normals
    noisy = Observation(mesh.vertices + along, mesh.normals, np.full(mesh.n_vertices, 0.9))
    views = ring_views(4)
    tracker = Tracker(
        apart.model, TrackOptions(method="icp"), markers=markers_on_joints(apart), views=views
    )
    data = DataTerm(apart.model, space, noisy)
    floor = 0.5 * apart.model.edge
    tracker.step(apart.observe(mesh), detections(views, space.skeleton.positions))
    first = tracker._surface_noise(data, space.rest())
    assert first == pytest.approx(data.rms(space.rest())) and first > 2 * floor
    result = tracker.step(noisy, detections(views, space.skeleton.positions))
    assert result.status == "ok"
    assert tracker._surface_noise(data, space.rest()) == pytest.approx(max(result.rms, floor))
