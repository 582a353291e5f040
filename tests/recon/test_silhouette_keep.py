"""The silhouette constraint: a carved part that the cameras saw comes back, a hidden one does not.

The solid is a 30 x 30 x 30 cm block with a 6 x 6 x 9 cm "hand" standing on its top, 1.5 cm
voxels, seen by a ring of 8 cameras level with the block's middle and 4 looking down at 45
degrees. The cuts are given, not computed, so each case is known: the hand carved whole
(every view loses its silhouette), a cavity inside the block (no view loses anything), one
voxel layer off a face (the rims move by a voxel: within the tolerance).
"""

import numpy as np
import pytest

from data_tools.synth.cameras import look_at
from recon.band import BandOptions, inner_band
from recon.errors import ReconError
from recon.silhouette_keep import SilhouetteOptions, keep_silhouettes
from recon.volume import Grid, Volume

VOXEL = 0.015
SIZE = (320, 240)


def _cameras():
    f = 0.5 * SIZE[0] / np.tan(np.deg2rad(20))
    K = np.array([[f, 0, (SIZE[0] - 1) / 2], [0, f, (SIZE[1] - 1) / 2], [0, 0, 1]])
    target = np.array([0.0, 0.0, 0.2])
    cams = []
    for k, (elevation, n) in enumerate([(0.0, 8), (np.deg2rad(45), 4)]):
        for azimuth in 2 * np.pi * (np.arange(n) + 0.5 * k) / n:
            direction = [np.cos(azimuth) * np.cos(elevation), np.sin(azimuth) * np.cos(elevation)]
            centre = target + 1.5 * np.array([*direction, np.sin(elevation)])
            cams.append(look_at(f"cam{len(cams):02d}", centre, target, K, *SIZE))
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


@pytest.mark.parametrize("bad", [{"min_views": 0}, {"rounds": 0}, {"tolerance": -1.0}])
def test_bad_options_are_one_line_errors(bad):
    with pytest.raises(ReconError, match=f"{next(iter(bad))} .*: must be"):
        SilhouetteOptions(**bad)
