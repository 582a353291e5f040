"""Per-point ZNCC on ray-cast renderings of a textured plane with known texture and geometry."""

from dataclasses import replace

import numpy as np
import open3d as o3d
import pytest

from data_tools.synth.cameras import look_at
from recon.errors import ReconError
from recon.mesh import Mesh
from recon.patches import Sightlines, camera_pairs, patch_pixels, tangent_frames
from recon.photo_consistency import (
    ZnccOptions,
    estimate_noise,
    mesh_photo_consistency,
    pair_weights,
    vertex_zncc,
)

SIZE = (160, 120)
FOCAL = 170.0  # pixels: 50 degrees across, 9 mm per pixel at 1.6 m
NOISE = 1.0 / 255


def _cameras(distortion=None):
    K = np.array([[FOCAL, 0, (SIZE[0] - 1) / 2], [0, FOCAL, (SIZE[1] - 1) / 2], [0, 0, 1]])
    cams = []
    for i, azimuth in enumerate(np.deg2rad([10, 100, 190, 280])):
        centre = [1.0 * np.cos(azimuth), 1.0 * np.sin(azimuth), 1.3]
        cams.append(look_at(f"c{i}", centre, [0, 0, 0], K, *SIZE))
    return [replace(c, dist=distortion) if distortion is not None else c for c in cams]


def _plane(half=0.6, step=0.03) -> Mesh:
    """A square grid mesh on z = 0 facing +Z."""
    ticks = np.arange(-half, half + 1e-9, step)
    x, y = np.meshgrid(ticks, ticks, indexing="ij")
    vertices = np.stack([x.ravel(), y.ravel(), np.zeros(x.size)], axis=1)
    n = len(ticks)
    i, j = np.meshgrid(np.arange(n - 1), np.arange(n - 1), indexing="ij")
    a = (i * n + j).ravel()
    faces = np.vstack([np.stack([a, a + n, a + n + 1], 1), np.stack([a, a + n + 1, a + 1], 1)])
    return Mesh(vertices, faces).with_vertex_normals()


def _texture(seed: int):
    """A smooth random grey texture on the plane: sinusoids of 5-12 cm wavelength."""
    rng = np.random.default_rng(seed)
    angles = rng.uniform(0, np.pi, 12)
    freq = (2 * np.pi / rng.uniform(0.05, 0.12, 12))[:, None] * np.stack(
        [np.cos(angles), np.sin(angles)], 1
    )
    phase = rng.uniform(0, 2 * np.pi, 12)
    return lambda xy: 0.5 + 0.08 * np.sin(xy @ freq.T + phase).sum(axis=1)


def _render(cam, mesh: Mesh, albedo, rng) -> np.ndarray:
    """``(H, W, 3) uint8`` image of ``mesh`` with grey ``albedo(hit xy)``, grey background."""
    scene = o3d.t.geometry.RaycastingScene()
    scene.add_triangles(
        o3d.core.Tensor(mesh.vertices.astype(np.float32)),
        o3d.core.Tensor(mesh.faces.astype(np.uint32)),
    )
    v, u = np.mgrid[0 : cam.height, 0 : cam.width]
    directions = cam.pixel_rays(np.stack([u.ravel(), v.ravel()], 1).astype(np.float64))
    rays = np.hstack([np.broadcast_to(cam.centre, directions.shape), directions])
    depth = scene.cast_rays(o3d.core.Tensor(rays.astype(np.float32)))["t_hit"].numpy()
    hit = np.isfinite(depth)
    grey = np.full(len(depth), 0.5)
    grey[hit] = albedo((cam.centre + directions[hit] * depth[hit, None])[:, :2])
    grey += rng.normal(scale=NOISE, size=grey.shape)
    image = np.clip(np.rint(grey * 255), 0, 255).astype(np.uint8).reshape(cam.height, cam.width)
    return np.repeat(image[:, :, None], 3, axis=2)


def _images(cams, mesh, seeds):
    rng = np.random.default_rng(7)
    return [_render(cam, mesh, _texture(seed), rng) for cam, seed in zip(cams, seeds)]


@pytest.fixture(scope="module")
def plane():
    return _plane()


@pytest.fixture(scope="module")
def consistent(plane):
    cams = _cameras()
    return cams, _images(cams, plane, [0, 0, 0, 0])


def _seen(result, plane):
    """Vertices seen by two cameras or more whose patches stay on the plane (5 cm from its edge)."""
    seen = result.n_views >= 2
    assert seen.mean() > 0.9
    return seen & (np.abs(plane.vertices[:, :2]).max(axis=1) < plane.vertices[:, 0].max() - 0.05)


def test_textured_plane_is_photo_consistent(plane, consistent):
    cams, images = consistent
    result = mesh_photo_consistency(plane, cams, images)
    seen = _seen(result, plane)
    assert np.median(result.zncc[seen]) > 0.97
    assert np.quantile(result.zncc[seen], 0.05) > 0.95
    assert result.n_views.max() == 4
    np.testing.assert_array_equal(result.n_views, result.visibility.sum(axis=1))


def test_independent_textures_per_camera_correlate_near_zero(plane):
    cams = _cameras()
    result = mesh_photo_consistency(plane, cams, _images(cams, plane, [1, 2, 3, 4]))
    seen = _seen(result, plane)
    assert abs(result.zncc[seen].mean()) < 0.1
    assert result.zncc[seen].std() > 0.05  # random, not degenerate zeros


def test_surface_off_by_a_few_centimetres_is_not_consistent(plane, consistent):
    cams, images = consistent
    result = mesh_photo_consistency(plane, cams, images)
    lifted = plane.vertices + [0, 0, 0.05]
    zncc = vertex_zncc(lifted, plane.normals, result.visibility, cams, images)
    seen = result.n_views >= 2
    assert np.median(zncc[seen]) < 0.3 < np.median(result.zncc[seen])


def test_distorted_lenses_are_sampled_at_distorted_projections(plane):
    cams = _cameras(distortion=[-0.39, 0.25, 0.0008, -0.0017, -0.107])  # the uu lens
    images = _images(cams, plane, [0, 0, 0, 0])
    result = mesh_photo_consistency(plane, cams, images)
    seen = _seen(result, plane)
    assert np.median(result.zncc[seen]) > 0.97
    pinholes = [cam.undistorted() for cam in cams]
    shift = np.stack(
        [
            np.linalg.norm(cam.project(plane.vertices)[0] - pin.project(plane.vertices)[0], axis=1)
            for cam, pin in zip(cams, pinholes)
        ],
        axis=1,
    )
    moved = seen & (np.where(result.visibility, shift, 0).max(axis=1) > 4)
    assert moved.sum() > 50
    ignored = vertex_zncc(plane.vertices, plane.normals, result.visibility, pinholes, images)
    assert np.median(result.zncc[moved]) > 0.95
    assert np.median(ignored[moved]) < 0.7


def test_a_camera_occluded_by_another_part_of_the_mesh_is_left_out(plane):
    """A 20 cm square 50 cm above the plane hides part of it from camera c0 only. The plane's
    ZNCC there comes from the other three cameras and stays high; c0's patches show the square
    and would spoil it."""
    blocker = _plane(half=0.1, step=0.025)
    centre = np.array([0.44, 0.07, 0.5])  # on the way from c0 to the plane's middle
    mesh = Mesh(
        np.vstack([plane.vertices, blocker.vertices + centre]),
        np.vstack([plane.faces, blocker.faces + plane.n_vertices]),
    ).with_vertex_normals()
    cams = _cameras()
    images = _images(cams, mesh, [0, 0, 0, 0])
    result = mesh_photo_consistency(mesh, cams, images)
    # where the segment from a plane vertex to c0 crosses z = 0.5, from the square's middle
    crossing = mesh.vertices + 0.5 / cams[0].centre[2] * (cams[0].centre - mesh.vertices)
    off = np.abs(crossing[:, :2] - centre[:2]).max(axis=1)
    on_plane = np.arange(mesh.n_vertices) < plane.n_vertices
    hidden, clear = on_plane & (off < 0.09), on_plane & (off > 0.12)
    assert hidden.sum() > 50
    assert not result.visibility[hidden, 0].any()
    assert result.visibility[clear, 0].mean() > 0.9
    assert np.all(result.n_views[hidden] == 3) and np.median(result.zncc[hidden]) > 0.95
    ignored = result.visibility.copy()
    ignored[hidden, 0] = True
    spoilt = vertex_zncc(mesh.vertices, mesh.normals, ignored, cams, images)
    assert np.median(spoilt[hidden]) < 0.7


def test_fewer_than_two_cameras_give_minus_one(plane, consistent):
    cams, images = consistent
    vis = np.zeros((plane.n_vertices, len(cams)), dtype=bool)
    centre = np.argmin(np.linalg.norm(plane.vertices, axis=1))
    vis[centre, 0] = True
    vis[centre + 1, :2] = True
    zncc = vertex_zncc(plane.vertices, plane.normals, vis, cams, images)
    assert zncc[centre + 1] > 0.9
    zncc[centre + 1] = -1
    np.testing.assert_array_equal(zncc, -1.0)


def test_textureless_patches_correlate_zero_not_nan(plane):
    cams = _cameras()
    rng = np.random.default_rng(3)
    flat = [_render(cam, plane, lambda xy: np.full(len(xy), 0.5), rng) for cam in cams]
    saturated = [np.full_like(image, 255) for image in flat]
    for images in (flat, saturated):
        result = mesh_photo_consistency(plane, cams, images)
        seen = _seen(result, plane)
        assert np.isfinite(result.zncc).all()
        assert np.abs(result.zncc[seen]).max() < 0.5
        assert abs(result.zncc[seen].mean()) < 0.05


def test_noise_estimate_recovers_sensor_noise():
    rng = np.random.default_rng(0)
    ramp = np.linspace(0.2, 0.8, 400)[None, :] * np.ones((300, 1))
    noisy = ramp + rng.normal(scale=0.02, size=ramp.shape)
    assert estimate_noise(noisy.astype(np.float32)) == pytest.approx(0.02, rel=0.1)


@pytest.mark.parametrize("distortion", [None, [-0.3, 0.1, 0.001, -0.002, 0.0]])
def test_patch_pixels_are_the_projected_tangent_plane_grid(distortion):
    cam = _cameras(distortion)[0]
    rng = np.random.default_rng(0)
    points = rng.uniform(-0.3, 0.3, (200, 3))
    normals = rng.normal(size=(200, 3))
    footprint = cam.to_camera(points)[:, 2] / FOCAL  # one pixel, as views_zncc spaces them
    frames = tangent_frames(normals) * footprint[:, None, None]
    np.testing.assert_allclose(np.einsum("nkj,nj->nk", frames, normals), 0, atol=1e-15)
    uv = patch_pixels(cam, points, frames, 7)
    assert uv.shape == (2, 200, 49) and uv.dtype == np.float32
    steps = np.arange(7) - 3.0
    a, b = (g.ravel() for g in np.meshgrid(steps, steps, indexing="ij"))
    grid = points[:, None] + a[:, None] * frames[:, None, 0] + b[:, None] * frames[:, None, 1]
    exact, _ = cam.project(grid.reshape(-1, 3))
    # Linearised about the centre: the perspective's second-order term at the corners of a
    # 7x7 patch of one pixel per sample is about 9 / f px (0.06 px at this short focal).
    error = np.abs(np.stack([uv[0].ravel(), uv[1].ravel()], axis=1) - exact)
    assert np.nanmax(error) < 11 / FOCAL
    assert np.nanmax(np.abs(uv[:, :, 24] - cam.project(points)[0].T)) < 1e-3  # the centre


def test_bad_input_raises_recon_error(plane, consistent):
    cams, images = consistent
    vis = np.ones((plane.n_vertices, len(cams)), dtype=bool)
    with pytest.raises(ReconError, match="visibility must be"):
        vertex_zncc(plane.vertices, plane.normals, vis[:, :2], cams, images)
    with pytest.raises(ReconError, match="does not match"):
        vertex_zncc(plane.vertices, plane.normals, vis, cams, [im[:-1] for im in images])
    with pytest.raises(ReconError, match="cameras but"):
        vertex_zncc(plane.vertices, plane.normals, vis, cams, images[:3])
    with pytest.raises(ReconError, match="patch_size"):
        ZnccOptions(patch_size=1)


def test_pairs_far_apart_are_left_out_where_closer_pairs_exist():
    K = np.array([[100.0, 0, 50], [0, 100, 50], [0, 0, 1]])
    azimuths = np.deg2rad([0, 30, 100, 200])  # pairs 30, 70, 100, 170 ... degrees apart
    cams = [
        look_at(f"c{i}", [np.cos(a), np.sin(a), 0], [0, 0, 0], K, 100, 100)
        for i, a in enumerate(azimuths)
    ]
    points, normals = np.zeros((2, 3)), np.array([[1.0, 0, 0], [1.0, 0, 0]])
    vis = np.array([[True, True, True, False], [True, False, True, False]])
    sight = Sightlines.of(points, vis, cams)
    first, second = camera_pairs(sight.point)
    pairs = [(sight.point[i], sight.camera[i], sight.camera[j]) for i, j in zip(first, second)]
    assert pairs == [(0, 0, 1), (0, 1, 2), (1, 0, 2), (0, 0, 2)]
    weights = pair_weights(normals, sight, first, second, ZnccOptions(foreshortening_power=0))
    # Point 0: the only pair within 45 degrees; point 1 has no close pair: the wide one counts.
    np.testing.assert_array_equal(weights, [1, 0, 1, 0])
    cosines = np.cos(azimuths[:2])
    weighted = pair_weights(normals, sight, first, second)[0]
    assert weighted == pytest.approx(np.prod(cosines) ** 2)
