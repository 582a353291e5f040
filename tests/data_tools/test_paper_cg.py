"""The paper-cg benchmark really has the phantom and contact frames it is meant to have."""

import cv2
import numpy as np
import pytest

from data_tools.capture.load import load_capture
from data_tools.cli import main
from data_tools.files.jsonio import read_json
from data_tools.files.track import read_track
from data_tools.synth.measure import phantom_volume
from data_tools.synth.paper_cg import make_paper_cg
from recon.mesh_io import read_ply
from tracking.capsules import segments_distance


@pytest.fixture(scope="module")
def capture(paper_cg_small):
    return load_capture(paper_cg_small)


def test_writes_the_whole_capture(capture):
    assert len(capture.cameras) == 15 and len(capture.frames) == 19
    assert all((c.width, c.height) == (320, 240) for c in capture.cameras)
    track = read_track(capture.root / "ground_truth" / "joints.json")
    assert track.frames == list(capture.frames) and track.joints == ["j0", "j1", "j2", "j3"]
    np.testing.assert_allclose(track.positions[0], capture.skeleton.positions)
    lengths = np.linalg.norm(np.diff(track.positions, axis=1), axis=2)
    np.testing.assert_allclose(lengths, 1.0, atol=1e-9)  # three rigid 100 cm arms


def test_arms_a_and_c_touch_at_t8_to_t10_only(capture):
    """Gap between the non-adjacent arms, from the ground-truth joints and 10 cm radii."""
    track = read_track(capture.root / "ground_truth" / "joints.json")
    radii = read_json(capture.root / "ground_truth" / "scene.json")["radii"]
    gaps = np.array(
        [segments_distance(j[0], j[1], j[2], j[3]) - radii[0] - radii[2] for j in track.positions]
    )
    contact = np.flatnonzero(gaps < 0.01)
    assert contact.tolist() == [8, 9, 10]
    assert (gaps[contact] > 0).all()  # touching, not interpenetrating
    assert gaps[:6].min() > 0.5 and gaps[14:].min() > 0.5


def test_phantom_volume_peaks_at_t6_to_t8(capture):
    """Space outside the true shape that lies inside every silhouette (masks read from disk)."""
    scene = make_paper_cg(resolution=(320, 240))
    litres = []
    for frame, pose in zip(capture.frames, scene.poses):
        masks = [capture.mask(cam.name, frame) for cam in capture.cameras]
        litres.append(1000 * phantom_volume(scene.body, pose, capture.cameras, masks))
    litres = np.array(litres)
    assert set(np.argsort(litres)[-3:]) <= {6, 7, 8, 9}, litres.round(1)
    assert litres[6:9].min() > 8, litres.round(1)  # the size of a fist, or more
    assert litres[6:9].min() > 4 * max(litres[0], 1.0), litres.round(1)


@pytest.mark.parametrize("frame", ["000000", "000008"])
def test_masks_are_the_projection_of_the_ground_truth_mesh(capture, frame):
    mesh = read_ply(capture.root / "ground_truth" / "meshes" / f"{frame}.ply")
    for cam in capture.cameras[::4]:
        uv, _ = cam.project(mesh.vertices)
        drawn = np.zeros((cam.height, cam.width), np.uint8)
        # One call per triangle: fillPoly on a list would apply the even-odd rule and cancel
        # the front and back surfaces out.
        for triangle in np.rint(uv[mesh.faces] * 16).astype(np.int32):  # 4 bits of sub-pixel
            cv2.fillConvexPoly(drawn, triangle, 1, shift=4)
        mask = capture.mask(cam.name, frame)
        differ = mask != drawn.astype(bool)
        edge = cv2.morphologyEx(mask.astype(np.uint8), cv2.MORPH_GRADIENT, np.ones((3, 3))) > 0
        assert not (differ & ~edge).any(), cam.name  # only boundary pixels may differ
        # OpenCV also fills pixels the triangle only touches; on those the exact rule decides:
        # a pixel is foreground when its centre lies in a projected triangle.
        ys, xs = np.nonzero(differ)
        exact = _centre_inside(uv[mesh.faces], np.stack([xs, ys], axis=1).astype(float))
        wrong = np.count_nonzero(exact != mask[ys, xs])
        assert wrong <= 2, (cam.name, wrong, len(xs))  # a centre within a hair of an edge


def _centre_inside(triangles: np.ndarray, points: np.ndarray) -> np.ndarray:
    """``(P,) bool``: each point ``(P, 2)`` lies in at least one triangle ``(T, 3, 2)``."""
    a, b, c = (triangles[None, :, i] for i in range(3))
    p = points[:, None]

    def side(u, v):
        return (v[..., 0] - u[..., 0]) * (p[..., 1] - u[..., 1]) - (v[..., 1] - u[..., 1]) * (
            p[..., 0] - u[..., 0]
        )

    s1, s2, s3 = side(a, b), side(b, c), side(c, a)
    inside = ((s1 >= 0) & (s2 >= 0) & (s3 >= 0)) | ((s1 <= 0) & (s2 <= 0) & (s3 <= 0))
    return inside.any(axis=1)


def test_deterministic_from_the_seed(capture, tmp_path):
    args = ["synth", "paper-cg", "--resolution", "320x240", "--frames", "8:9", "--quiet"]
    assert main([*args[:2], str(tmp_path / "same"), *args[2:]]) == 0
    assert main([*args[:2], str(tmp_path / "other"), *args[2:], "--seed", "1"]) == 0
    same = load_capture(tmp_path / "same")
    other = load_capture(tmp_path / "other")
    # Noise is drawn per frame in order, so compare only what does not depend on it.
    np.testing.assert_array_equal(same.mask("cam03", "000008"), capture.mask("cam03", "000008"))
    for a, b in zip(same.cameras, capture.cameras):
        np.testing.assert_array_equal(a.K, b.K)
    assert not np.allclose(other.cameras[0].K, capture.cameras[0].K)
    image = same.image("cam03", "000008").astype(int)
    assert np.abs(image - capture.image("cam03", "000008")).mean() < 3  # sensor noise only
