"""Loading the Middlebury rings: cameras, images and thresholded silhouettes."""

import shutil

import numpy as np
import pytest

from data_tools.errors import CaptureError
from data_tools.ingest.middlebury import load_middlebury

# Tight bounding boxes of the objects, from each ring's README.txt (metres).
BOXES = {
    "dinoSparseRing": [[-0.0619, -0.0189, -0.0578], [0.0109, 0.0682, 0.0155]],
    "templeSparseRing": [[-0.0736, 0.0217, -0.0124], [0.0289, 0.1819, 0.0627]],
}
MARGIN_PX = 10  # the morphology and the box's looseness


@pytest.fixture(scope="module", params=sorted(BOXES))
def ring(request, shared_data):
    path = shared_data / "middlebury" / request.param
    return path, BOXES[request.param], load_middlebury(path)


def _box_windows(cameras, box):
    """Per camera, the pixel rectangle ``(lo, hi)`` around the projected bounding box."""
    lo, hi = np.asarray(box)
    corners = np.array(
        [[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])]
    )
    windows = []
    for cam in cameras:
        uv, _ = cam.project(corners)
        windows.append((uv.min(axis=0) - MARGIN_PX, uv.max(axis=0) + MARGIN_PX))
    return windows


def _share_inside(mask, window):
    (u0, v0), (u1, v1) = window
    rows, cols = np.nonzero(mask)
    return np.mean((cols >= u0) & (cols <= u1) & (rows >= v0) & (rows <= v1))


def _fill(mask, window):
    (u0, v0), (u1, v1) = np.rint(window).astype(int).clip(0)
    return mask[v0:v1, u0:u1].mean()


def test_loads_sixteen_calibrated_views(ring):
    _, _, (cameras, images, silhouettes) = ring
    assert len(cameras) == len(images) == len(silhouettes) == 16
    for cam, image, mask in zip(cameras, images, silhouettes):
        assert image.shape == (cam.height, cam.width, 3) and image.dtype == np.uint8
        assert mask.shape == (cam.height, cam.width) and mask.dtype == bool


def test_silhouettes_hold_the_object_and_little_else(ring):
    """Foreground lies in the projected bounding box (lit cloth next to the temple creeps in on
    a few views) and fills a good part of it."""
    _, box, (cameras, _, silhouettes) = ring
    windows = _box_windows(cameras, box)
    inside = [_share_inside(mask, window) for mask, window in zip(silhouettes, windows)]
    assert np.median(inside) > 0.98 and min(inside) > 0.9
    assert min(_fill(mask, window) for mask, window in zip(silhouettes, windows)) > 0.25


def test_a_dark_threshold_lets_the_background_in(ring):
    path, box, (cameras, _, auto) = ring
    dark = load_middlebury(path, threshold=5).silhouettes
    windows = _box_windows(cameras, box)
    outside_auto = np.mean([1 - _share_inside(m, w) for m, w in zip(auto, windows)])
    outside_dark = np.mean([1 - _share_inside(m, w) for m, w in zip(dark, windows)])
    assert outside_dark > 3 * outside_auto


def test_bad_ring_directory(tmp_path, shared_data):
    with pytest.raises(CaptureError, match="expected one"):
        load_middlebury(tmp_path)
    shutil.copy(shared_data / "middlebury" / "dinoSparseRing" / "dinoSR_par.txt", tmp_path)
    with pytest.raises(CaptureError, match="dinoSR0001"):
        load_middlebury(tmp_path)
