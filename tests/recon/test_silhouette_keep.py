"""The silhouette constraint: a carved part that the cameras saw comes back, a hidden one does not.

The solid is a 30 x 30 x 30 cm block with a 6 x 6 x 9 cm "hand" standing on its top, 1.5 cm
voxels, seen by a ring of 8 cameras level with the block's middle and 4 looking down at 45
degrees. The cuts are given, not computed, so each case is known: the hand carved whole
(every view loses its silhouette), a cavity inside the block (no view loses anything), one
voxel layer off a face (the rims move by a voxel: within the tolerance).

Then through `refine`, the scene ray-traced at 160x120: the block has one texture that every
camera sees; the hand shows each camera another, so no pair of views agrees on it (a real part
whose photo-consistency does not hold, as a hand's near the torso may not) and the cut carves
it whole. Measured: the hull has the hand's points within 0.2 voxels; with the default options
they are back within 0.34 voxels (the top at 0.4435 m, true 0.44); with ``silhouettes=None``
nothing is left above the block's top (0.356 m), the hand's points 4.4 to 8.5 cm from the mesh.
"""

import numpy as np
import pytest

from data_tools.synth.cameras import look_at
from data_tools.synth.texture import random_texture
from recon.band import BandOptions, inner_band
from recon.errors import ReconError
from recon.graphcut import RefineOptions, refine
from recon.metrics import distance_to_mesh
from recon.silhouette_keep import SilhouetteOptions, keep_silhouettes
from recon.visual_hull import HullOptions, visual_hull
from recon.volume import Grid, Volume

VOXEL = 0.015
SIZE = (320, 240)
BLOCK = (np.array([-0.15, -0.15, 0.05]), np.array([0.15, 0.15, 0.35]))
HAND = (np.array([-0.03, 0.06, 0.35]), np.array([0.03, 0.12, 0.44]))


def _cameras(size=SIZE):
    f = 0.5 * size[0] / np.tan(np.deg2rad(20))
    K = np.array([[f, 0, (size[0] - 1) / 2], [0, f, (size[1] - 1) / 2], [0, 0, 1]])
    target = np.array([0.0, 0.0, 0.2])
    cams = []
    for k, (elevation, n) in enumerate([(0.0, 8), (np.deg2rad(45), 4)]):
        for azimuth in 2 * np.pi * (np.arange(n) + 0.5 * k) / n:
            direction = [np.cos(azimuth) * np.cos(elevation), np.sin(azimuth) * np.cos(elevation)]
            centre = target + 1.5 * np.array([*direction, np.sin(elevation)])
            cams.append(look_at(f"cam{len(cams):02d}", centre, target, K, *size))
    return cams


def _solid():
    """The block and its hand on a grid, and the hand's voxels."""
    grid = Grid(np.array([-0.3, -0.3, -0.1]), VOXEL, (40, 40, 40))
    x, y, z = np.meshgrid(
        *(grid.origin[i] + VOXEL * np.arange(40) for i in range(3)), indexing="ij"
    )
    block = (abs(x) < 0.15) & (abs(y) < 0.15) & (z > 0.05) & (z < 0.35)
    hand = (abs(x) < 0.03) & (abs(y - 0.09) < 0.03) & (z >= 0.35) & (z < 0.44)
    inside = block | hand
    field = np.where(inside, VOXEL, -VOXEL).astype(np.float32)
    return inner_band(Volume(grid, field), BandOptions(share=1.0, max_voxels=6)), hand


def _carve(band, region):
    return region[tuple(band.index.T)]


def test_a_part_carved_whole_comes_back():
    band, hand = _solid()
    carved = _carve(band, hand)
    assert carved.sum() == hand.sum()  # the whole hand is band: the cut could take it
    kept = keep_silhouettes(band, carved, _cameras())
    # all but some of its edge voxels, within the tolerance of a voxel at the rims
    assert kept.sum() <= 0.15 * carved.sum()
    plain = keep_silhouettes(band, carved, _cameras(), SilhouetteOptions(rounds=1))
    assert kept.sum() <= plain.sum()


def test_what_no_view_sees_go_stays_carved():
    band, _ = _solid()
    centre = band.grid.centres(band.index)
    cavity = np.linalg.norm(centre - [0.0, 0.0, 0.2], axis=1) < 0.08
    rim = band.depth < 1.1 * VOXEL
    cavity &= ~rim
    assert cavity.sum() > 20
    kept = keep_silhouettes(band, cavity, _cameras())
    np.testing.assert_array_equal(kept, cavity)


def test_a_voxel_off_a_face_is_within_the_tolerance():
    band, _ = _solid()
    centre = band.grid.centres(band.index)
    layer = (band.depth < 1.1 * VOXEL) & (centre[:, 0] > 0.13) & (centre[:, 2] < 0.34)
    assert layer.sum() > 50
    kept = keep_silhouettes(band, layer, _cameras())
    assert kept.sum() >= 0.95 * layer.sum()
    strict = keep_silhouettes(band, layer, _cameras(), SilhouetteOptions(tolerance=0.0))
    assert strict.sum() < kept.sum()


def _hit(origin, rays, box):
    """``(N,)`` distance along each ray to an axis-aligned box, inf where it misses."""
    with np.errstate(divide="ignore", invalid="ignore"):
        t1, t2 = (box[0] - origin) / rays, (box[1] - origin) / rays
    enter = np.nanmax(np.minimum(t1, t2), axis=1)
    leave = np.nanmin(np.maximum(t1, t2), axis=1)
    return np.where((leave >= enter) & (enter > 0), enter, np.inf)


def _render(cams, rng):
    """Images ``(H, W, 3) uint8`` and exact masks; the hand's texture is drawn again per view."""
    block = random_texture(rng, wavelengths=(0.03, 0.2))
    images, masks = [], []
    for cam in cams:
        textures = (block, random_texture(rng, wavelengths=(0.03, 0.2)))
        v, u = np.mgrid[0 : cam.height, 0 : cam.width]
        rays = cam.pixel_rays(np.stack([u.ravel(), v.ravel()], 1).astype(np.float64))
        t = np.stack([_hit(cam.centre, rays, box) for box in (BLOCK, HAND)])
        hit, part = np.isfinite(t.min(axis=0)), np.argmin(t, axis=0)
        points = cam.centre + rays * np.where(hit, t.min(axis=0), 0)[:, None]
        colour = np.full((len(rays), 3), 0.1)
        for k, texture in enumerate(textures):
            colour[hit & (part == k)] = texture.albedo(points[hit & (part == k)])
        image = np.clip(np.rint(colour * 255), 0, 255).astype(np.uint8)
        images.append(image.reshape(cam.height, cam.width, 3))
        masks.append(hit.reshape(cam.height, cam.width))
    return images, masks


def _hand_points():
    """Points on the hand's top and its four sides above the block, metres."""
    (x0, y0, _), (x1, y1, z1) = HAND
    xm, ym, zm = (x0 + x1) / 2, (y0 + y1) / 2, 0.4
    return np.array([[xm, ym, z1], [x0, ym, zm], [x1, ym, zm], [xm, y0, zm], [xm, y1, zm]])


@pytest.fixture(scope="module")
def rendered():
    cams = _cameras((160, 120))
    images, masks = _render(cams, np.random.default_rng(0))
    return cams, images, visual_hull(cams, masks, HullOptions(voxel=VOXEL))


def test_the_default_refinement_gives_back_a_hand_the_cut_takes(rendered):
    cams, images, hull = rendered
    assert distance_to_mesh(hull.mesh, _hand_points()).max() < 0.5 * VOXEL
    kept = refine(hull, cams, images).mesh
    cut = refine(hull, cams, images, RefineOptions(silhouettes=None)).mesh
    assert distance_to_mesh(cut, _hand_points()).min() > 2.5 * VOXEL  # the cut took it whole
    assert cut.vertices[:, 2].max() < BLOCK[1][2] + VOXEL
    assert distance_to_mesh(kept, _hand_points()).max() < 0.7 * VOXEL
    assert kept.vertices[:, 2].max() == pytest.approx(HAND[1][2], abs=0.5 * VOXEL)


@pytest.mark.parametrize("bad", [{"min_views": 0}, {"rounds": 0}, {"tolerance": -1.0}])
def test_bad_options_are_one_line_errors(bad):
    with pytest.raises(ReconError, match=f"{next(iter(bad))} .*: must be"):
        SilhouetteOptions(**bad)
