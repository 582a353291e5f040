"""A point's ZNCC is the weighted mean over its camera pairs, checked against a value worked
out by hand.

Four cameras 1.5 m from a textured plane (z = 0), 10, 20, 20 and 30 degrees off its normal,
every pair of them within 45 degrees; the 30-degree camera sees the texture's negative. Every
pair of the other three correlates +1 and every pair with it -1, and a pair counts
``(cos a cos b) ** 2`` for its angles of view ``a``, ``b``, so the mean is

    sum over pairs of w * (+1 or -1) / sum over pairs of w

(0.097 at the origin), where the plain mean would be 0 and any single pair +1 or -1.
Measured: pairs correlate 0.989-0.995 in magnitude (the patches are resampled), the nine
points' ZNCC within 0.0035 of the value by hand.
"""

import itertools

import numpy as np
import pytest

from data_tools.synth.cameras import look_at
from recon.photo_consistency import vertex_zncc

SIZE = (160, 120)
FOCAL = 170.0
TILTS = (10, 20, 20, 30)  # degrees off the plane's normal
AZIMUTHS = (0, 90, 210, 330)
ODD = 3  # the camera that sees another texture


def _cameras():
    K = np.array([[FOCAL, 0, (SIZE[0] - 1) / 2], [0, FOCAL, (SIZE[1] - 1) / 2], [0, 0, 1]])
    cams = []
    for i, (tilt, azimuth) in enumerate(zip(np.deg2rad(TILTS), np.deg2rad(AZIMUTHS))):
        direction = [np.sin(tilt) * np.cos(azimuth), np.sin(tilt) * np.sin(azimuth), np.cos(tilt)]
        # a look-at camera needs a horizontal x axis: aim a little off the point straight below
        cams.append(look_at(f"c{i}", 1.5 * np.array(direction), [1e-3, 0, 0], K, *SIZE))
    return cams


def _albedo(xy):
    """Smooth grey texture on the plane, wavelengths 6-11 cm (7-13 pixels)."""
    x, y = xy[:, 0], xy[:, 1]
    return (
        0.5
        + 0.15 * np.sin(2 * np.pi * x / 0.07) * np.sin(2 * np.pi * y / 0.11 + 1)
        + 0.1 * (np.sin(2 * np.pi * (x + y) / 0.06))
    )


def _image(cam, negative: bool) -> np.ndarray:
    """``(H, W) float`` rendering of the plane (no noise, no rounding)."""
    v, u = np.mgrid[0 : cam.height, 0 : cam.width]
    rays = cam.pixel_rays(np.stack([u.ravel(), v.ravel()], 1).astype(np.float64))
    hit = cam.centre + rays * (-cam.centre[2] / rays[:, 2])[:, None]
    grey = _albedo(hit[:, :2])
    return (1 - grey if negative else grey).reshape(cam.height, cam.width)


def _by_hand(point, cams) -> float:
    towards = np.array([c.centre - point for c in cams])
    towards /= np.linalg.norm(towards, axis=1, keepdims=True)
    weight = towards[:, 2] ** 2  # (cos a) ** 2, the normal being +Z
    pairs = list(itertools.combinations(range(len(cams)), 2))
    for a, b in pairs:  # every pair within 45 degrees: all of them count
        assert towards[a] @ towards[b] > np.cos(np.deg2rad(45))
    sign = [-1.0 if ODD in pair else 1.0 for pair in pairs]
    w = [weight[a] * weight[b] for a, b in pairs]
    return float(np.dot(w, sign) / np.sum(w))


def test_zncc_is_the_weighted_mean_over_the_pairs():
    cams = _cameras()
    images = [_image(cam, negative=i == ODD) for i, cam in enumerate(cams)]
    points = np.array([[x, y, 0.0] for x in (-0.1, 0.0, 0.1) for y in (-0.1, 0.0, 0.1)])
    normals = np.tile([0.0, 0.0, 1.0], (len(points), 1))
    zncc = vertex_zncc(points, normals, np.ones((len(points), 4), bool), cams, images)
    expected = [_by_hand(p, cams) for p in points]
    assert expected[4] == pytest.approx(0.097, abs=0.001)  # the origin
    np.testing.assert_allclose(zncc, expected, atol=0.01)
