import cv2
import numpy as np
import pycolmap
import pytest

from recon.calibration import (
    read_colmap,
    read_easymocap,
    read_middlebury_par,
    read_opencv_xml,
    write_colmap_text,
    write_easymocap,
)
from recon.camera import Camera
from recon.errors import CalibrationError

# Middlebury bounding boxes, from ../shared/data/README.md (metres).
BOXES = {
    "dino": ([-0.061897, -0.018874, -0.057845], [0.010897, 0.068227, 0.015495]),
    "temple": ([-0.0736, 0.0217, -0.0124], [0.0289, 0.1819, 0.0627]),
}


def _cameras(n=4, dist=None):
    rng = np.random.default_rng(3)
    cams = []
    for i in range(n):
        R = cv2.Rodrigues(rng.normal(scale=0.5, size=3))[0]
        K = np.array([[800.0 + i, 0, 319.5], [0, 805.0 - i, 239.5], [0, 0, 1]])
        cams.append(Camera(f"cam{i:02d}", K, dist, R, rng.normal(size=3), 640, 480))
    return cams


def _same(a: Camera, b: Camera, atol=1e-9):
    assert a.name == b.name and (a.width, a.height) == (b.width, b.height)
    for key in ("K", "dist", "R", "t"):
        np.testing.assert_allclose(getattr(a, key), getattr(b, key), atol=atol, err_msg=key)


@pytest.mark.parametrize(
    "dist", [None, [0.1, -0.02, 0.001, -0.002], [0.1, -0.02, 0.001, -0.002, 0.01, 0.1, 0.01, 0.001]]
)
def test_colmap_text_round_trip(tmp_path, dist):
    cams = _cameras(dist=dist)
    write_colmap_text(cams, tmp_path)
    for a, b in zip(cams, read_colmap(tmp_path), strict=True):
        _same(a, b)


def test_easymocap_round_trip(tmp_path):
    cams = _cameras(dist=[0.1, -0.02, 0.001, -0.002, 0.003])
    write_easymocap(cams, tmp_path / "intri.yml", tmp_path / "extri.yml")
    read = read_easymocap(tmp_path / "intri.yml", tmp_path / "extri.yml")
    for a, b in zip(cams, read, strict=True):
        _same(a, b)


@pytest.mark.parametrize(
    "model, params",
    [
        ("SIMPLE_PINHOLE", [700, 320, 240]),
        ("PINHOLE", [700, 710, 320, 240]),
        ("SIMPLE_RADIAL", [700, 320, 240, -0.1]),
        ("RADIAL", [700, 320, 240, -0.1, 0.02]),
        ("OPENCV", [700, 710, 320, 240, -0.1, 0.02, 0.001, -0.002]),
    ],
)
def test_colmap_binary_models_project_like_colmap(tmp_path, model, params):
    """Our camera, read from a binary model, projects like COLMAP itself (pixel centres too)."""
    rec = pycolmap.Reconstruction()
    cam = pycolmap.Camera.create_from_model_name(1, model, 700.0, 640, 480)
    cam.params = np.array(params, dtype=np.float64)
    rec.add_camera_with_trivial_rig(cam)
    quat = np.array([0.1, 0.2, 0.3, 0.927])
    pose = pycolmap.Rigid3d(pycolmap.Rotation3d(quat / np.linalg.norm(quat)), [0.1, 0.2, 3])
    image = pycolmap.Image(name="cam07.png", camera_id=1, image_id=1)
    rec.add_image_with_trivial_frame(image, pose)
    rec.write_binary(str(tmp_path))
    (ours,) = read_colmap(tmp_path)
    assert ours.name == "cam07"
    points = np.random.default_rng(0).uniform(-0.5, 0.5, (50, 3))
    in_cam = points @ ours.R.T + ours.t
    theirs = cam.img_from_cam(in_cam)
    uv, _ = ours.project(points)
    np.testing.assert_allclose(uv, np.asarray(theirs) - 0.5, atol=1e-6)


def test_colmap_reader_refuses_unsupported_models(tmp_path):
    (tmp_path / "cameras.txt").write_text("1 OPENCV_FISHEYE 640 480 500 500 320 240 0 0 0 0\n")
    (tmp_path / "images.txt").write_text("1 1 0 0 0 0 0 1 1 cam00\n\n")
    (tmp_path / "points3D.txt").write_text("")
    with pytest.raises(CalibrationError, match="OPENCV_FISHEYE is not supported"):
        read_colmap(tmp_path)


def _box_coverage(cam, box_corners, image_path) -> float:
    """Share of the bright object's pixels inside the projected bounding box."""
    uv, _ = cam.project(box_corners)
    grey = cv2.imread(str(image_path), cv2.IMREAD_GRAYSCALE)
    fg = cv2.morphologyEx((grey > 60).astype(np.uint8), cv2.MORPH_OPEN, np.ones((5, 5)))
    box = np.zeros_like(fg)
    cv2.fillConvexPoly(box, cv2.convexHull(np.rint(uv).astype(np.int32)), 1)
    return (fg & box).sum() / fg.sum()


@pytest.mark.parametrize("scene", ["dino", "temple"])
def test_middlebury_cameras_see_the_object_box(shared_data, scene):
    par = shared_data / "middlebury" / f"{scene}SparseRing" / f"{scene}SR_par.txt"
    cams = read_middlebury_par(par)
    assert len(cams) == 16 and all((c.width, c.height) == (640, 480) for c in cams)
    lo, hi = (np.array(v) for v in BOXES[scene])
    corners = np.array(
        [[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])]
    )
    for cam in cams:
        uv, depth = cam.project(np.vstack([corners, (lo + hi) / 2]))
        assert (depth > 0).all() and cam.in_image(uv[-1:]).all()
        if scene == "temple":
            assert cam.in_image(uv).all(), cam.name  # the dino leaves some views at the top
    images = [par.parent / f"{cam.name}.png" for cam in cams]
    coverage = [_box_coverage(cam, corners, image) for cam, image in zip(cams, images)]
    assert min(coverage) > 0.99, coverage
    # Control: the box moved by its own size no longer holds the object.
    moved = corners + (hi - lo)
    assert max(_box_coverage(cam, moved, image) for cam, image in zip(cams, images)) < 0.5


def _first_frame(path) -> np.ndarray:
    video = cv2.VideoCapture(str(path))
    ok, frame = video.read()
    video.release()
    assert ok, path
    return cv2.cvtColor(frame, cv2.COLOR_BGR2GRAY)


def _detect_board(grey: np.ndarray, camera, square: float, inner=(8, 6)) -> np.ndarray | None:
    """Board corners found by OpenCV in a top view of the board, in undistorted pixels.

    The views are too oblique for the detector, so the undistorted image is first warped to a
    fronto-parallel view of the board plane (z = 0). Mapping the corners back through the same
    warp makes the result independent of it: they are the image's corners, not the calibration's.
    """
    pinhole = camera.undistorted()
    H = pinhole.K @ np.stack([pinhole.R[:, 0], pinhole.R[:, 1], pinhole.t], axis=1)
    scale, margin = 200.0, 0.2  # pixels per metre, metres around the board
    to_board = np.array([[1 / scale, 0, -margin], [0, 1 / scale, -margin], [0, 0, 1]])
    size = [int((square * (n - 1) + 2 * margin) * scale) for n in inner]
    top = cv2.warpPerspective(
        camera.undistort_image(grey),
        H @ to_board,
        size,
        flags=cv2.WARP_INVERSE_MAP | cv2.INTER_LINEAR,
    )
    flags = cv2.CALIB_CB_EXHAUSTIVE | cv2.CALIB_CB_ACCURACY
    found, corners = cv2.findChessboardCornersSB(top, inner, flags)
    if not found:
        return None
    image = np.c_[corners.reshape(-1, 2), np.ones(len(corners))] @ (H @ to_board).T
    return image[:, :2] / image[:, 2:]


@pytest.mark.parametrize("cam", [1, 2, 3, 4])
def test_uu_checkerboard_reprojects_within_about_a_pixel(shared_data, cam):
    """Board corners (8x6, 115 mm squares) projected with the calibration land on the image's."""
    root = shared_data / "uu-4cam-seated"
    grey = _first_frame(root / f"cam{cam}" / "checkerboard.avi")
    camera = read_opencv_xml(
        root / "alt_calib_AIsvb" / f"cam{cam}_config.xml", f"cam{cam}", 644, 486
    )
    board = np.array([[i * 0.115, j * 0.115, 0] for j in range(6) for i in range(8)])
    uv, depth = camera.project(board)
    assert camera.in_image(uv).all() and (depth > 0).all()
    detected = _detect_board(grey, camera, 0.115)
    assert detected is not None
    predicted, _ = camera.undistorted().project(board)
    error = np.linalg.norm(predicted[:, None] - detected[None], axis=2).min(axis=1)
    assert error.mean() < 1.5 and error.max() < 3.5, error
