"""Robust triangulation on synthetic views with known points: noise, a wrong view, two wrong
views outvoted (by unconfident views, by the silhouettes), a view whose left and right labels
are swapped, lens distortion."""

from __future__ import annotations

import numpy as np
import pytest

from data_tools.synth.cameras import ring_cameras
from recon.camera import Camera
from recon.errors import ReconError
from recon.triangulation import triangulate

N_POINTS = 12
MIRROR = np.array([1, 0, 3, 2, 5, 4, 7, 6, 9, 8, 11, 10])  # pairs of "left" and "right"


@pytest.fixture(scope="module")
def scene():
    rng = np.random.default_rng(3)
    cameras = ring_cameras(6, [0, 0, 1.0], 3.5, (0, 10, 20), (640, 480), rng=rng)
    distortion = np.array([-0.2, 0.05, 0.001, -0.001, 0, 0, 0, 0])
    cameras = [Camera(c.name, c.K, distortion, c.R, c.t, c.width, c.height) for c in cameras]
    points = rng.uniform([-0.4, -0.3, 0.2], [0.4, 0.3, 1.8], (N_POINTS, 3))
    uv = np.stack([cam.project(points)[0] for cam in cameras])
    return cameras, points, uv, rng


def test_noisy_views_give_the_points(scene):
    cameras, points, uv, rng = scene
    noisy = uv + rng.normal(0, 1.0, uv.shape)
    result = triangulate(cameras, noisy, np.full(uv.shape[:2], 0.9))
    assert np.linalg.norm(result.points - points, axis=1).max() < 0.01
    assert result.inliers.all()


def test_one_wrong_view_is_left_out(scene):
    cameras, points, uv, rng = scene
    wrong = uv + rng.normal(0, 1.0, uv.shape)
    wrong[2] += rng.uniform(60, 120, (N_POINTS, 2))  # another person, a mislabelled limb
    result = triangulate(cameras, wrong, np.full(uv.shape[:2], 0.9))
    assert np.linalg.norm(result.points - points, axis=1).max() < 0.01
    assert not result.inliers[2].any() and result.inliers[[0, 1, 3, 4, 5]].all()


def test_a_swapped_view_is_mirrored_back(scene):
    cameras, points, uv, rng = scene
    swapped = uv + rng.normal(0, 1.0, uv.shape)
    swapped[4] = swapped[4, MIRROR]
    plain = triangulate(cameras, swapped, np.full(uv.shape[:2], 0.9))
    result = triangulate(cameras, swapped, np.full(uv.shape[:2], 0.9), mirror=MIRROR)
    assert result.swapped.tolist() == [False] * 4 + [True, False]
    assert result.inliers.all() and not plain.inliers[4].all()
    assert np.linalg.norm(result.points - points, axis=1).max() < 0.01


@pytest.mark.parametrize(
    ("views", "mirrored"), [(6, (1, 4)), (6, (0, 2, 4)), (4, (1, 2)), (5, (0, 3))]
)
def test_views_mirrored_together_are_found_and_a_mirrored_majority_read_back(
    scene, views, mirrored
):
    """Views read mirrored together (as views from behind are), less confident: judged each
    against the others as detected, a view fits its mirrored labels wherever half or more of
    the others are mirrored (two of four: every view was); found one at a time, exactly those
    are, and half and half, the more confident views keep their labels."""
    cameras, points, uv, rng = scene
    cameras, uv = cameras[:views], uv[:views]
    detected = uv + rng.normal(0, 1.0, uv.shape)
    confidence = np.full(uv.shape[:2], 0.9)
    for view in mirrored:
        detected[view] = detected[view, MIRROR]
        confidence[view] = 0.6
    result = triangulate(cameras, detected, confidence, mirror=MIRROR)
    assert np.flatnonzero(result.swapped).tolist() == list(mirrored)
    assert np.linalg.norm(result.points - points, axis=1).max() < 0.01


def test_unconfident_and_missing_detections_are_not_used(scene):
    cameras, points, uv, _ = scene
    confidence = np.full(uv.shape[:2], 0.9)
    confidence[1:, 0] = 0.1  # point 0 is confident in one view only
    missing = uv.copy()
    missing[:, 1] = np.nan
    result = triangulate(cameras, missing, confidence)
    assert np.isnan(result.points[:2]).all()
    assert np.linalg.norm(result.points[2:] - points[2:], axis=1).max() < 1e-6


def test_unconfident_views_that_agree_outvote_two_confident_wrong_ones(scene):
    """Views 0 and 1 agree on a point 42 cm off with confidence 0.95, views 2 and 3 see the
    right one with 0.8: the right one wins by the two views that see it unconfidently (0.2,
    a wrist behind the body), which vote but are not triangulated from."""
    cameras, points, uv, _ = scene
    wrong = np.stack([cam.project(points + [0.3, 0.0, 0.3])[0] for cam in cameras])
    detections = uv.copy()
    detections[:2] = wrong[:2]
    confidence = np.array([0.95, 0.95, 0.8, 0.8, 0.2, 0.2])[:, None].repeat(N_POINTS, axis=1)
    result = triangulate(cameras, detections, confidence)
    assert np.linalg.norm(result.points - points, axis=1).max() < 1e-6
    assert result.inliers[[2, 3]].all() and not result.inliers[[0, 1, 4, 5]].any()


def _disk_masks(cameras, points, radius_px: float) -> list[np.ndarray]:
    """Each view's silhouette of a body made of balls around ``points``."""
    rows, cols = np.mgrid[0 : cameras[0].height, 0 : cameras[0].width]
    masks = []
    for cam in cameras:
        centres = cam.project(points)[0]
        d2 = (cols[..., None] - centres[:, 0]) ** 2 + (rows[..., None] - centres[:, 1]) ** 2
        masks.append((d2 <= radius_px**2).any(axis=-1))
    return masks


def test_the_silhouettes_outvote_two_confident_views_that_agree_on_a_wrong_point(scene):
    """Views 0 and 1 agree on points 42 cm off (0.95), views 2 and 3 see the right ones (0.8),
    views 4 and 5 none: the confident pair wins on its own, but its points lie outside the
    other views' silhouettes of the body (balls of 12 px around the true points)."""
    cameras, points, uv, _ = scene
    wrong = np.stack([cam.project(points + [0.3, 0.0, 0.3])[0] for cam in cameras])
    detections = uv.copy()
    detections[:2] = wrong[:2]
    detections[4:] = np.nan
    confidence = np.array([0.95, 0.95, 0.8, 0.8, 0.0, 0.0])[:, None].repeat(N_POINTS, axis=1)
    plain = triangulate(cameras, detections, confidence)
    result = triangulate(cameras, detections, confidence, masks=_disk_masks(cameras, points, 12))
    assert np.linalg.norm(plain.points - points, axis=1).min() > 0.3
    assert np.linalg.norm(result.points - points, axis=1).max() < 1e-6
    assert result.inliers[[2, 3]].all() and not result.inliers[[0, 1]].any()


def test_bad_shapes_are_refused(scene):
    cameras, _, uv, _ = scene
    with pytest.raises(ReconError, match="detections"):
        triangulate(cameras[:3], uv, np.ones(uv.shape[:2]))
    with pytest.raises(ReconError, match="mask"):
        triangulate(cameras, uv, np.ones(uv.shape[:2]), masks=[np.ones((4, 4), bool)] * 6)
