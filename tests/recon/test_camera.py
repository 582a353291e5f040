import pickle

import cv2
import numpy as np
import pytest

from recon.camera import Camera
from recon.errors import CalibrationError

K = np.array([[500.0, 0, 320], [0, 505, 240], [0, 0, 1]])
STRONG = [-0.39, 0.25, 0.0008, -0.0017, -0.107]  # the uu recording's lens


def _camera(dist=None, rvec=(0.1, -0.2, 0.3), t=(0.1, -0.2, 3.0)):
    rvec = np.asarray(rvec, dtype=np.float64)
    return Camera("c", K, dist, cv2.Rodrigues(rvec)[0], t, 640, 480)


@pytest.mark.parametrize(
    "dist", [None, STRONG, [0.1, -0.05, 0.001, 0.002, 0.01, 0.02, -0.01, 0.003]]
)
def test_project_matches_opencv(dist):
    cam = _camera(dist)
    points = np.random.default_rng(0).uniform(-1, 1, (2000, 3))
    uv, depth = cam.project(points)
    expected, _ = cv2.projectPoints(points, cv2.Rodrigues(cam.R)[0], cam.t, cam.K, cam.dist)
    ok = ~np.isnan(uv[:, 0])
    assert ok.mean() > 0.9
    np.testing.assert_allclose(uv[ok], expected.reshape(-1, 2)[ok], atol=1e-9)
    np.testing.assert_allclose(depth, cam.to_camera(points)[:, 2])


def test_known_point_projects_to_principal_point_and_centre():
    cam = Camera("c", K, None, np.eye(3), [0, 0, 2.0], 640, 480)
    uv, depth = cam.project(np.array([[0.0, 0, 0], [0.2, -0.1, 0]]))
    np.testing.assert_allclose(uv, [[320, 240], [370, 214.75]])
    np.testing.assert_allclose(depth, [2, 2])
    np.testing.assert_allclose(cam.centre, [0, 0, -2])


@pytest.mark.parametrize("dist", [None, STRONG])
def test_backproject_inverts_project(dist):
    cam = _camera(dist)
    points = np.random.default_rng(1).uniform(-0.8, 0.8, (500, 3))
    uv, depth = cam.project(points)
    inside = cam.in_image(uv)
    assert inside.sum() > 300
    np.testing.assert_allclose(
        cam.backproject(uv[inside], depth[inside]), points[inside], atol=1e-7
    )
    rays = cam.pixel_rays(uv[inside])
    to_points = points[inside] - cam.centre
    cosine = np.einsum("ij,ij->i", rays, to_points) / np.linalg.norm(to_points, axis=1)
    assert cosine.min() > 1 - 1e-12


def test_points_far_outside_a_barrel_lens_do_not_wrap_into_the_image():
    cam = _camera(STRONG, rvec=(0, 0, 0), t=(0, 0, 0))
    # 56 degrees off-axis (normalised radius 1.5): the polynomial has folded back and
    # cv2.projectPoints puts these points near the image centre.
    angles = np.deg2rad(np.linspace(0, 360, 36, endpoint=False))
    points = np.stack([1.5 * np.cos(angles), 1.5 * np.sin(angles), np.ones(36)], 1)
    folded, _ = cv2.projectPoints(points, np.zeros(3), np.zeros(3), cam.K, cam.dist)
    assert cam.in_image(folded.reshape(-1, 2)).any()
    uv, _ = cam.project(points)
    assert not cam.in_image(uv).any()


def test_undistort_image_moves_pixels_to_the_pinhole_projection():
    cam = _camera(STRONG, rvec=(0, 0, 0), t=(0, 0, 2.0))
    point = np.array([[0.5, 0.35, 0.0]])
    uv, _ = cam.project(point)
    image = np.zeros((480, 640), np.float32)
    cv2.circle(image, tuple(np.rint(uv[0]).astype(int)), 3, 1.0, -1)
    undistorted = cam.undistort_image(image)
    ys, xs = np.nonzero(undistorted > 0.5)
    expected, _ = cam.undistorted().project(point)
    np.testing.assert_allclose([xs.mean(), ys.mean()], expected[0], atol=1.0)


@pytest.mark.parametrize(
    "change, message",
    [
        ({"R": np.diag([1.0, 1.0, 1.1])}, "not orthonormal"),
        ({"R": np.diag([1.0, 1.0, -1.0])}, "not orthonormal"),
        ({"t": [0, np.nan, 1]}, "NaN"),
        ({"K": np.diag([-1.0, 1, 1])}, "focal"),
        ({"dist": [0.1, 0.2, 0.3]}, "distortion"),
        ({"width": 0}, "image size"),
    ],
)
def test_invalid_cameras_are_refused(change, message):
    args = {
        "name": "c",
        "K": K,
        "dist": None,
        "R": np.eye(3),
        "t": [0, 0, 1],
        "width": 640,
        "height": 480,
    } | change
    with pytest.raises(CalibrationError, match=message):
        Camera(**args)


def test_a_pickled_camera_leaves_its_caches_behind():
    small = np.diag([0.1, 0.1, 1.0]) @ K  # K of the 640x480 cameras, for a 64x48 image
    cam = Camera("c", small, STRONG, np.eye(3), [0, 0, 2.0], 64, 48)
    rays = cam.pixel_grid_rays
    copy = pickle.loads(pickle.dumps(cam))
    assert "pixel_grid_rays" not in copy.__dict__
    np.testing.assert_array_equal(copy.pixel_grid_rays, rays)
    np.testing.assert_array_equal(copy.dist, cam.dist)
