"""Visibility of mesh vertices against analytic expectations: occluder, facing, image border."""

import numpy as np
import pytest

from data_tools.synth.cameras import look_at
from recon.errors import ReconError
from recon.mesh import Mesh
from recon.visibility import Occluder, VisibilityOptions, point_visibility, visibility
from tracking.capsules import capsule_mesh

SIZE = (200, 150)
K = np.array([[180.0, 0, 99.5], [0, 180, 74.5], [0, 0, 1]])
HALF, STEP = 0.5, 0.02  # the floor: a 1 m square grid of 2 cm cells on z = 0
LID = (0.15, 0.3)  # a square occluder of half-width 0.15 m at height 0.3 m, facing down


def _grid(half: float, step: float, height: float, flip: bool) -> tuple[np.ndarray, np.ndarray]:
    ticks = np.arange(-half, half + 1e-9, step)
    x, y = np.meshgrid(ticks, ticks, indexing="ij")
    vertices = np.stack([x.ravel(), y.ravel(), np.full(x.size, height)], axis=1)
    n = len(ticks)
    i, j = np.meshgrid(np.arange(n - 1), np.arange(n - 1), indexing="ij")
    a = (i * n + j).ravel()
    faces = np.vstack([np.stack([a, a + n, a + n + 1], 1), np.stack([a, a + n + 1, a + 1], 1)])
    return vertices, faces[:, ::-1] if flip else faces


def _scene() -> tuple[Mesh, int]:
    """Floor and lid in one mesh, and the number of floor vertices (they come first)."""
    floor_v, floor_f = _grid(HALF, STEP, 0.0, flip=False)
    lid_v, lid_f = _grid(LID[0], STEP, LID[1], flip=True)
    mesh = Mesh(np.vstack([floor_v, lid_v]), np.vstack([floor_f, lid_f + len(floor_v)]))
    return mesh.with_vertex_normals(), len(floor_v)


def _camera(name, centre, target=(0, 0, 0)):
    return look_at(name, centre, target, K, *SIZE)


def _under_lid(points: np.ndarray, centre: np.ndarray) -> np.ndarray:
    """``(N,) bool``: the segment from each floor point to ``centre`` crosses the lid."""
    s = LID[1] / (centre[2] - points[:, 2])
    crossing = points + s[:, None] * (centre - points)
    return (s <= 1) & (np.abs(crossing[:, :2]).max(axis=1) < LID[0])


def test_vertices_behind_the_lid_are_hidden_from_above_and_seen_from_the_side():
    mesh, n_floor = _scene()
    above, side = _camera("above", [0.05, 0.0, 2.5]), _camera("side", [2.0, 0.3, 1.0])
    vis = visibility(mesh, [above, side])[:n_floor]
    floor = mesh.vertices[:n_floor]
    hidden = _under_lid(floor, above.centre)
    assert hidden.sum() > 100
    uv, _ = above.project(floor)
    in_view = above.in_image(uv, VisibilityOptions().margin_px)
    # Exact away from the lid's shadow outline (one grid step either side of it).
    near_outline = hidden != _under_lid(floor + [STEP, 0, 0], above.centre)
    near_outline |= hidden != _under_lid(floor - [STEP, 0, 0], above.centre)
    near_outline |= hidden != _under_lid(floor + [0, STEP, 0], above.centre)
    near_outline |= hidden != _under_lid(floor - [0, STEP, 0], above.centre)
    far = ~near_outline
    np.testing.assert_array_equal(vis[far, 0], (in_view & ~hidden)[far])
    centre = np.argmin(np.linalg.norm(floor, axis=1))
    assert not vis[centre, 0] and vis[centre, 1]
    np.testing.assert_array_equal(
        vis[hidden & far, 1], ~_under_lid(floor, side.centre)[hidden & far]
    )


def test_vertices_facing_away_or_too_grazing_are_not_visible():
    mesh, n_floor = _scene()
    below = _camera("below", [0.05, 0.0, -2.5])
    grazing = _camera("grazing", [3.0, 0.0, 0.12])  # 87-88 degrees from the floor's normal
    vis = visibility(mesh, [below, grazing])
    assert not vis[:n_floor].any()
    loose = visibility(mesh, [grazing], VisibilityOptions(max_angle_deg=89))
    assert loose[:n_floor].sum() > 100


def test_points_outside_the_image_are_not_visible():
    mesh, n_floor = _scene()
    off_centre = _camera("off", [0.7, 0.5, 0.8], target=(0.3, 0.3, 0.0))
    vis = visibility(mesh, [off_centre])[:n_floor, 0]
    floor = mesh.vertices[:n_floor]
    uv, _ = off_centre.project(floor)
    inside = off_centre.in_image(uv, VisibilityOptions().margin_px)
    assert 100 < inside.sum() < n_floor - 100
    assert not vis[~inside].any()
    assert vis[inside & ~_under_lid(floor, off_centre.centre)].mean() > 0.95


def test_a_closed_convex_surface_does_not_occlude_its_own_front():
    """Shadow rays start off the surface: every vertex facing the camera is seen."""
    vertices, faces = capsule_mesh(np.array([0, 0, 0.0]), np.array([0, 0, 0.6]), 0.1, 0.01)
    mesh = Mesh(vertices, faces).with_vertex_normals()
    cams = [
        _camera(f"c{i}", [2 * np.cos(a), 2 * np.sin(a), 0.8], (0, 0, 0.3))
        for i, a in enumerate(np.linspace(0, 2 * np.pi, 5, endpoint=False))
    ]
    vis = visibility(mesh, cams)
    for c, cam in enumerate(cams):
        towards = cam.centre - mesh.vertices
        towards /= np.linalg.norm(towards, axis=1, keepdims=True)
        cosine = np.einsum("ij,ij->i", mesh.normals, towards)
        limit = np.cos(np.deg2rad(VisibilityOptions().max_angle_deg))
        np.testing.assert_array_equal(vis[:, c], cosine > limit)


def test_visibility_does_not_depend_on_the_scene_scale():
    mesh, _ = _scene()
    cams = [_camera("above", [0.05, 0.0, 2.5]), _camera("side", [2.0, 0.3, 1.0])]
    scaled = Mesh(mesh.vertices * 100, mesh.faces).with_vertex_normals()
    scaled_cams = [_camera(c.name, c.centre * 100) for c in cams]
    np.testing.assert_array_equal(visibility(mesh, cams), visibility(scaled, scaled_cams))


def test_bad_input_raises_recon_error():
    mesh, _ = _scene()
    cam = _camera("above", [0.05, 0.0, 2.5])
    with pytest.raises(ReconError, match="normals"):
        visibility(Mesh(mesh.vertices, mesh.faces), [cam])
    with pytest.raises(ReconError, match="must both be"):
        point_visibility(mesh.vertices, mesh.normals[:-1], [cam], Occluder.from_mesh(mesh))
    with pytest.raises(ReconError, match="no faces"):
        Occluder(mesh.vertices, np.zeros((0, 3), dtype=int))
