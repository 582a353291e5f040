"""Graph-cut refinement on a textured box with a bowl in its top face, which no silhouette shows.

The scene is ray-traced analytically: a 50 x 50 x 40 cm box standing on z = 0 with a spherical
bowl 6 cm deep (4 voxels) in its top, seen by 24 cameras at 320x240: a ring level with the
bottom face and one level with the top (they see those faces edge-on, so the hull is flat
there) and a ring 50 degrees up that looks into the bowl. No camera sees the bottom face.
"""

import numpy as np
import open3d as o3d
import pytest

from data_tools.synth.cameras import look_at
from data_tools.synth.texture import random_texture
from recon.band import BandOptions, inner_band, local_half_thickness
from recon.band_cost import CostOptions, photo_cost
from recon.errors import ReconError
from recon.graphcut import RefineOptions, ballooning, crofton_weights, cut_band, refine
from recon.metrics import distance_to_mesh, raycasting_scene
from recon.visual_hull import HullOptions, visual_hull
from recon.volume import Grid, Volume

VOXEL = 0.015
SIZE = (320, 240)
HALF = np.array([0.25, 0.25, 0.2])
CENTRE = np.array([0.0, 0.0, 0.2])
TOP = 0.4
BOWL_RADIUS, BOWL_DEPTH = 0.3, 0.06
BOWL_CENTRE = np.array([0.0, 0.0, TOP + BOWL_RADIUS - BOWL_DEPTH])
LIGHT = np.array([0.3, -0.4, 0.87]) / np.linalg.norm([0.3, -0.4, 0.87])


def _cameras():
    f = 0.5 * SIZE[0] / np.tan(np.deg2rad(20))
    K = np.array([[f, 0, (SIZE[0] - 1) / 2], [0, f, (SIZE[1] - 1) / 2], [0, 0, 1]])
    cams = []
    for ring, elevation in enumerate([None, None, np.deg2rad(50)]):
        for azimuth in 2 * np.pi * (np.arange(8) + ring / 3) / 8:
            direction = np.array([np.cos(azimuth), np.sin(azimuth), 0.0])
            if elevation is None:
                centre = 1.6 * direction + [0, 0, (0.0, TOP)[ring]]
            else:
                centre = CENTRE + 1.6 * (np.cos(elevation) * direction + [0, 0, np.sin(elevation)])
            cams.append(look_at(f"cam{len(cams):02d}", centre, CENTRE, K, *SIZE))
    return cams


def _trace(origin, rays):
    """First hit ``(t, normal)`` of rays ``(N, 3)`` from ``origin`` on the box minus the bowl's
    ball; ``t`` is inf where they miss."""
    with np.errstate(divide="ignore", invalid="ignore"):
        t1, t2 = (CENTRE - HALF - origin) / rays, (CENTRE + HALF - origin) / rays
    enter = np.nanmax(np.minimum(t1, t2), axis=1)
    leave = np.nanmin(np.maximum(t1, t2), axis=1)
    offset = origin - BOWL_CENTRE
    b = rays @ offset
    disc = b**2 - (offset @ offset - BOWL_RADIUS**2)
    root = np.sqrt(np.maximum(disc, 0))
    ball_in = np.where(disc > 0, -b - root, np.inf)
    ball_out = np.where(disc > 0, -b + root, -np.inf)
    in_bowl = (enter >= ball_in) & (enter <= ball_out)
    t = np.where(in_bowl, ball_out, enter)
    hit = (leave >= enter) & (t <= leave) & (leave > 0)
    point = origin + rays * np.where(hit, t, 0)[:, None]
    scaled = (point - CENTRE) / HALF
    axis = np.argmax(np.abs(scaled), axis=1)
    normal = np.zeros_like(point)
    normal[np.arange(len(point)), axis] = np.sign(scaled[np.arange(len(point)), axis])
    normal = np.where(in_bowl[:, None], (BOWL_CENTRE - point) / BOWL_RADIUS, normal)
    return np.where(hit, t, np.inf), point, normal


def _render(cams, albedo, rng):
    """Lambertian images ``(H, W, 3) uint8`` (1 grey level of noise) and exact masks."""
    images, masks = [], []
    for cam in cams:
        v, u = np.mgrid[0 : cam.height, 0 : cam.width]
        rays = cam.pixel_rays(np.stack([u.ravel(), v.ravel()], 1).astype(np.float64))
        t, point, normal = _trace(cam.centre, rays)
        hit = np.isfinite(t)
        colour = np.full((len(rays), 3), 0.1)
        shade = 0.35 + 0.65 * np.abs(normal[hit] @ LIGHT)
        colour[hit] = albedo(point[hit]) * shade[:, None]
        colour += rng.normal(scale=1 / 255, size=colour.shape)
        image = np.clip(np.rint(colour * 255), 0, 255).astype(np.uint8)
        images.append(image.reshape(cam.height, cam.width, 3))
        masks.append(hit.reshape(cam.height, cam.width))
    return images, masks


def _scene(textured: bool):
    rng = np.random.default_rng(0)
    cams = _cameras()
    texture = random_texture(rng, wavelengths=(0.03, 0.2))
    albedo = texture.albedo if textured else (lambda p: np.full((len(p), 3), 0.5))
    images, masks = _render(cams, albedo, rng)
    hull = visual_hull(cams, masks, HullOptions(voxel=VOXEL))
    return hull, refine(hull, cams, images)


@pytest.fixture(scope="module")
def textured():
    return _scene(textured=True)


@pytest.fixture(scope="module")
def textureless():
    return _scene(textured=False)


def _height(mesh, xy):
    """``(N,)`` height of the first surface straight below ``xy`` ``(N, 2)``, metres."""
    rays = np.hstack([xy, np.full((len(xy), 1), 2.0), np.tile([0.0, 0.0, -1.0], (len(xy), 1))])
    hit = raycasting_scene(mesh).cast_rays(o3d.core.Tensor(rays.astype(np.float32)))
    return 2.0 - hit["t_hit"].numpy()


def _watertight(mesh) -> bool:
    """Every directed edge once and its reverse once: closed, consistently oriented, manifold."""
    f = mesh.faces
    edges = np.concatenate([f[:, [0, 1]], f[:, [1, 2]], f[:, [2, 0]]])
    code = edges[:, 0] * mesh.n_vertices + edges[:, 1]
    reverse = edges[:, 1] * mesh.n_vertices + edges[:, 0]
    return len(np.unique(code)) == len(code) and np.array_equal(np.sort(code), np.sort(reverse))


BOWL_FLOOR = np.array([[0.0, 0.0], [0.04, 0.0], [0.0, -0.05], [-0.03, 0.03]])  # within 5 cm


def test_carves_a_bowl_that_the_hull_fills(textured):
    hull, refined = textured
    truth = TOP - BOWL_DEPTH + BOWL_RADIUS - np.sqrt(BOWL_RADIUS**2 - (BOWL_FLOOR**2).sum(1))
    assert np.all(_height(hull.mesh, BOWL_FLOOR) - truth > 3 * VOXEL)
    assert np.all(np.abs(_height(refined.mesh, BOWL_FLOOR) - truth) < VOXEL)
    # Outside the bowl the top is where the hull had it.
    corners = np.array([[0.2, 0.2], [-0.2, 0.21], [0.21, -0.2]])
    np.testing.assert_allclose(_height(refined.mesh, corners), TOP, atol=0.3 * VOXEL)


def test_unseen_bottom_face_stays_at_the_hull(textured):
    hull, refined = textured
    points = refined.band.points
    # The face away from its edges, where the seen sides begin.
    below = (points[:, 2] < 2 * VOXEL) & (np.abs(points[:, :2]).max(axis=1) < HALF[0] - 3 * VOXEL)
    assert below.sum() > 500 and np.all(refined.costs.n_views[below] < 2)
    away = np.abs(hull.mesh.vertices[:, :2]).max(axis=1) < HALF[0] - 2 * VOXEL
    face = hull.mesh.vertices[(hull.mesh.vertices[:, 2] < 0.5 * VOXEL) & away]
    assert len(face) > 500
    assert distance_to_mesh(refined.mesh, face).max() < VOXEL
    low = refined.mesh.vertices[:, 2] < 0.5 * VOXEL
    assert distance_to_mesh(hull.mesh, refined.mesh.vertices[low]).max() < VOXEL


def test_textureless_object_stays_at_the_hull(textureless):
    hull, refined = textureless
    costs = refined.costs
    assert np.median(np.abs(costs.zncc[costs.n_views >= 2])) < 0.1
    np.testing.assert_allclose(
        _height(refined.mesh, BOWL_FLOOR), _height(hull.mesh, BOWL_FLOOR), atol=0.1 * VOXEL
    )
    assert refined.carved.mean() < 0.01
    assert np.quantile(distance_to_mesh(refined.mesh, hull.mesh.vertices), 0.99) < VOXEL


@pytest.mark.parametrize("scene", ["textured", "textureless"])
def test_refined_mesh_is_watertight_with_outward_normals(scene, request):
    _, refined = request.getfixturevalue(scene)
    mesh = refined.mesh
    assert _watertight(mesh)
    outward = np.einsum("ij,ij->i", mesh.normals, mesh.vertices - CENTRE)
    assert np.mean(outward > 0) > 0.95
    edges = np.linalg.norm(
        mesh.vertices[mesh.faces] - mesh.vertices[mesh.faces[:, [1, 2, 0]]], axis=2
    )
    assert edges.max() < 1.8 * VOXEL


def _box_volume(shape=(30, 30, 30), half=10.0, voxel=0.01):
    """A cube of ``half`` voxels' half side in the middle of a grid, as a signed field."""
    grid = Grid(np.zeros(3), voxel, shape)
    centre = (np.array(shape) - 1) / 2
    index = np.indices(shape).reshape(3, -1).T
    field = (half - np.abs(index - centre).max(axis=1)) * voxel
    return Volume(grid, field.reshape(shape).astype(np.float32))


def test_cut_follows_a_consistent_layer_below_an_inconsistent_one():
    volume = _box_volume()
    band = inner_band(volume)
    layer = np.isclose(band.depth, 3 * volume.grid.voxel)
    cost = np.where(layer, 0.0, 1.0)
    balloon = 3 / (10 * volume.grid.voxel)  # area over volume of a cube of half side 10 voxels
    carved = cut_band(band, cost, balloon)
    # The cut runs along the layer (it may cut the layer's own corners, both sides cost 1/2).
    assert carved[band.depth < 3 * volume.grid.voxel - 1e-9].all()
    assert not carved[band.depth > 3 * volume.grid.voxel + 1e-9].any()
    assert carved[layer].mean() < 0.2
    # With no evidence anywhere (rho = 1) a balloon of half the area-to-volume ratio lets the
    # cube collapse onto its core; from about 0.86 A / V (module notes) it keeps its faces and
    # only rounds its edges, by a radius of about 1 / lambda.
    uniform = np.ones(len(band))
    assert cut_band(band, uniform, 0.5 * balloon).all()
    centre = volume.grid.centres((np.array(volume.grid.shape) - 1) / 2)
    face_middle = np.sort(np.abs(band.points - centre), axis=1)[:, 1] < 0.03
    assert face_middle.sum() > 50
    rounded = [cut_band(band, uniform, share * balloon) for share in (1.0, 2.0)]
    assert not rounded[0][face_middle].any() and not rounded[1][face_middle].any()
    assert 0.2 > rounded[0].mean() > rounded[1].mean()
    # ... and keeps it whole, at any lambda, where keeping the hull surface costs nothing.
    assert not cut_band(band, uniform, balloon=0.0, surface_cost=np.zeros(len(band))).any()


def test_band_depth_follows_the_local_thickness():
    volume = _box_volume(shape=(40, 40, 40), half=16.0)
    band = inner_band(volume, BandOptions(share=0.5, max_voxels=20))
    voxel = volume.grid.voxel
    assert band.depth.max() == pytest.approx(7 * voxel)  # below share * 16 voxels
    assert band.core.sum() > 0 and not (band.core & ~band.inside).any()
    capped = inner_band(volume, BandOptions(share=0.5, max_voxels=4))
    assert capped.depth.max() < 4 * voxel
    # Normals point out of the faces.
    centre = volume.grid.centres((np.array(volume.grid.shape) - 1) / 2)
    outward = np.einsum("ij,ij->i", band.normals, band.points - centre)
    assert np.all(outward > 0)


def test_local_half_thickness_of_a_rod_on_a_block():
    shape = (60, 40, 40)
    index = np.indices(shape).reshape(3, -1).T
    block = np.all(np.abs(index - [14.5, 19.5, 19.5]) < [12, 16, 16], axis=1)
    rod = (index[:, 0] >= 26) & (np.linalg.norm(index[:, 1:] - 19.5, axis=1) < 3.5)
    inside = (block | rod).reshape(shape)
    voxel = 0.01
    thickness = local_half_thickness(inside, voxel, largest=0.2) / voxel  # in voxels
    assert 3.5 / 1.19 - 2 <= thickness[45, 19, 19] <= 3.5  # the rod, far from the block
    assert 12 / 1.19 - 2 <= thickness[14, 19, 19] <= 12  # the block's middle
    assert thickness[45, 19, 19] < thickness[24, 19, 19]  # where the rod meets the block
    assert thickness[~inside].max() == 0
    # Thin parts get the ballooning of a cylinder of their radius.
    volume = Volume(Grid(np.zeros(3), voxel, shape), np.where(inside, 1.0, -1.0).astype(np.float32))
    band = inner_band(volume)
    mesh = volume.mesh()
    plain = ballooning(mesh, band)
    thin = ballooning(mesh, band, thin_parts=True)
    assert np.ptp(plain) == 0 and np.all(thin >= plain)
    on_rod = band.index[:, 0] > 40
    assert np.all(thin[on_rod] >= 2 / (3.5 * voxel)) and thin[on_rod].min() > 2 * plain[0]


def test_crofton_weights_measure_the_area_of_a_voxelised_sphere():
    offsets, weights = crofton_weights(1.0)
    assert len(offsets) == 13
    index = np.indices((60, 60, 60)).reshape(3, -1).T - 29.63
    for radius in (8.0, 20.0):
        inside = (np.linalg.norm(index, axis=1) < radius).reshape(60, 60, 60)
        area = 0.0
        for offset, weight in zip(offsets, weights):
            a = tuple(slice(max(0, -d), 60 - max(0, d)) for d in offset)
            b = tuple(slice(max(0, d), 60 - max(0, -d)) for d in offset)
            area += weight * np.count_nonzero(inside[a] != inside[b])
        assert area == pytest.approx(4 * np.pi * radius**2, rel=0.02)


def test_photo_cost_is_zero_for_a_match_and_one_without_correlation():
    cost = photo_cost(np.array([1.0, 0.95, 0.8, 0.0, -1.0]), sigma=0.2)
    assert cost[0] == 0.0 and cost[-1] == 1.0 and cost[3] > 0.999
    assert np.all(np.diff(cost) > 0)
    assert cost[1] < 0.05 < cost[2] < 0.6


def test_bad_input_is_one_line_errors(textured):
    hull, _ = textured
    with pytest.raises(ReconError, match="cameras but"):
        refine(hull, _cameras(), [])
    with pytest.raises(ReconError, match="sigma"):
        CostOptions(sigma=0.0)
    with pytest.raises(ReconError, match="balloon"):
        RefineOptions(balloon=-1.0)
    with pytest.raises(ReconError, match="share"):
        BandOptions(share=1.5)
    empty = Volume(Grid(np.zeros(3), 0.01, (4, 4, 4)), np.full((4, 4, 4), -1.0, np.float32))
    with pytest.raises(ReconError, match="empty"):
        inner_band(empty)
