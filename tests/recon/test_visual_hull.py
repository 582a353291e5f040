"""Visual hull on analytic shapes seen by synthetic cameras, and on the Middlebury dino."""

from dataclasses import replace

import numpy as np
import pytest

from data_tools.ingest.middlebury import load_middlebury
from data_tools.synth.cameras import look_at
from recon.camera import Camera, as_distortion
from recon.errors import ReconError
from recon.metrics import distance_to_mesh, reprojection_iou
from recon.visual_hull import HullOptions, visual_hull

VOXEL = 0.02
RADIUS = 0.3
BOX_HALF = np.array([0.25, 0.15, 0.2])
BOX_R = np.array(  # box axes in world coordinates (columns): turned 30 degrees about z
    [[0.8660254, -0.5, 0.0], [0.5, 0.8660254, 0.0], [0.0, 0.0, 1.0]]
)
# Middlebury's tight bounding box of the dino (its README.txt), metres.
DINO_BOX = np.array([[-0.0619, -0.0189, -0.0578], [0.0109, 0.0682, 0.0155]])


def _camera(name, centre, target, resolution=(160, 120), fov_deg=40.0, dist=None):
    w, h = resolution
    f = 0.5 * w / np.tan(np.deg2rad(fov_deg) / 2)
    K = np.array([[f, 0, (w - 1) / 2], [0, f, (h - 1) / 2], [0, 0, 1]])
    cam = look_at(name, centre, target, K, w, h)
    return cam if dist is None else replace(cam, dist=as_distortion(dist))


def _rig(resolution=(160, 120), distance=2.0, dist=None, fov_deg=40.0, aside=0.0):
    """48 cameras on three rings (elevations -35, 0, 35 degrees) around the origin.

    Each looks at the origin, or ``aside`` metres to the side of it (the subject then lies off
    the image centre, where lens distortion is strong).
    """
    cams = []
    for ring, elevation in enumerate(np.deg2rad([-35.0, 0.0, 35.0])):
        for azimuth in 2 * np.pi * (np.arange(16) + ring / 3) / 16:
            direction = np.array(
                [
                    np.cos(elevation) * np.cos(azimuth),
                    np.cos(elevation) * np.sin(azimuth),
                    np.sin(elevation),
                ]
            )
            target = aside * np.array([-np.sin(azimuth), np.cos(azimuth), 0.0])
            name = f"cam{len(cams):02d}"
            cams.append(_camera(name, distance * direction, target, resolution, fov_deg, dist))
    return cams


def _box_rig(resolution=(160, 120), distance=2.0):
    """The rig plus one camera in the plane of each face of the box.

    A face is only carved flat by a camera that sees it edge-on: from anywhere else the hull
    keeps a wedge above it, as wide as the face times the camera's offset from its plane over
    the distance (2.9 cm for this box seen from the horizon).
    """
    cams = _rig(resolution, distance)
    for axis in range(3):
        for sign in (-1, 1):
            local = np.zeros(3)
            local[axis] = sign * BOX_HALF[axis]
            local[(axis + 1) % 3] = distance
            name = f"face{axis}{'+' if sign > 0 else '-'}"
            cams.append(_camera(name, BOX_R @ local, [0, 0, 0], resolution))
    return cams


def _sphere_sdf(points):
    return np.linalg.norm(points, axis=1) - RADIUS


def _box_sdf(points):
    q = np.abs(points @ BOX_R) - BOX_HALF
    return np.linalg.norm(np.maximum(q, 0), axis=1) + np.minimum(q.max(axis=1), 0)


def _sphere_hit(origin, rays):
    b = rays @ origin
    return (b * b - (origin @ origin - RADIUS**2) >= 0) & (b < 0)


def _box_hit(origin, rays):
    """Slab test of rays from ``origin`` against the turned box."""
    o, d = origin @ BOX_R, rays @ BOX_R
    with np.errstate(divide="ignore", invalid="ignore"):
        t1, t2 = (-BOX_HALF - o) / d, (BOX_HALF - o) / d
    near = np.nanmax(np.minimum(t1, t2), axis=1)
    far = np.nanmin(np.maximum(t1, t2), axis=1)
    return (far >= near) & (far > 0)


SHAPES = {"sphere": (_sphere_sdf, _sphere_hit), "box": (_box_sdf, _box_hit)}


def _masks(cams, shape):
    """Exact masks: pixels whose centre ray (lens distortion included) meets the shape."""
    hit = SHAPES[shape][1]
    masks = []
    for cam in cams:
        v, u = np.mgrid[0 : cam.height, 0 : cam.width]
        rays = cam.pixel_rays(np.stack([u.ravel(), v.ravel()], axis=1).astype(float))
        masks.append(hit(cam.centre, rays).reshape(cam.height, cam.width))
    return masks


def _closed_manifold(mesh) -> bool:
    """Every directed edge appears once and its reverse once: closed, oriented, manifold."""
    f = mesh.faces
    edges = np.concatenate([f[:, [0, 1]], f[:, [1, 2]], f[:, [2, 0]]])
    code = edges[:, 0] * mesh.n_vertices + edges[:, 1]
    reverse = edges[:, 1] * mesh.n_vertices + edges[:, 0]
    return len(np.unique(code)) == len(code) and np.array_equal(np.sort(code), np.sort(reverse))


def _euler(mesh) -> int:
    f = mesh.faces
    edges = np.sort(np.concatenate([f[:, [0, 1]], f[:, [1, 2]], f[:, [2, 0]]]), axis=1)
    return mesh.n_vertices - len(np.unique(edges, axis=0)) + len(f)


def _surface_points(sdf, n=4000, seed=0):
    """Points on the zero level of ``sdf`` (projected from random directions)."""
    rng = np.random.default_rng(seed)
    d = rng.normal(size=(n, 3))
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    t = np.linspace(0, 0.5, 2001)
    inside = sdf((d[:, None, :] * t[None, :, None]).reshape(-1, 3)).reshape(n, -1) <= 0
    last = inside.shape[1] - 1 - np.argmax(inside[:, ::-1], axis=1)
    return d * t[last][:, None]


def _field_at(hull, point):
    grid = hull.volume.grid
    index = np.rint((np.asarray(point) - grid.origin) / grid.voxel).astype(int)
    return hull.volume.field[tuple(index)]


def _assert_matches(hull, sdf, tolerance=VOXEL):
    """Vertices within a voxel of the surface, surface within a voxel of the mesh, closed."""
    assert np.abs(sdf(hull.mesh.vertices)).max() < tolerance
    assert distance_to_mesh(hull.mesh, _surface_points(sdf)).max() < tolerance
    assert _closed_manifold(hull.mesh)
    outward = np.einsum("ij,ij->i", hull.mesh.normals, hull.mesh.vertices)
    assert np.mean(outward > 0) > 0.99


@pytest.fixture(scope="module")
def rig():
    return _rig()


@pytest.fixture(scope="module")
def sphere_masks(rig):
    return _masks(rig, "sphere")


@pytest.mark.parametrize("shape", ["sphere", "box"])
def test_analytic_shape_within_one_voxel(rig, shape):
    sdf = SHAPES[shape][0]
    cams = rig if shape == "sphere" else _box_rig()
    hull = visual_hull(cams, _masks(cams, shape), HullOptions(voxel=VOXEL))
    _assert_matches(hull, sdf)
    assert _euler(hull.mesh) == 2
    assert hull.volume.grid.voxel == VOXEL


def test_strong_lens_distortion():
    cams = _rig(distance=1.5, dist=[-0.3, 0.0, 0.0, 0.0], fov_deg=60.0, aside=0.35)
    masks = _masks(cams, "sphere")
    _assert_matches(visual_hull(cams, masks, HullOptions(voxel=VOXEL)), _sphere_sdf)
    # The same masks read without the lens model cut centimetres off the sphere.
    naive = visual_hull([cam.undistorted() for cam in cams], masks, HullOptions(voxel=VOXEL))
    assert _sphere_sdf(naive.mesh.vertices).min() < -1.5 * VOXEL


def test_camera_seeing_half_the_object_does_not_cut_the_other_half(rig, sphere_masks):
    close = _camera("close", [0.0, -1.2, 0.0], [0.35, 0.0, 0.0])
    uv, _ = close.project(_surface_points(_sphere_sdf))
    assert 0.3 < np.mean(~close.in_image(uv)) < 0.7
    cams, masks = [*rig, close], [*sphere_masks, _masks([close], "sphere")[0]]
    hull = visual_hull(cams, masks, HullOptions(voxel=VOXEL))
    _assert_matches(hull, _sphere_sdf)
    # Demanding that every camera sees a point drops what the close camera misses.
    strict = visual_hull(cams, masks, HullOptions(voxel=VOXEL, min_views=len(cams)))
    assert strict.mesh.vertices[:, 0].min() > -0.15
    assert hull.mesh.vertices[:, 0].min() < -RADIUS + VOXEL


def test_max_misses_recovers_a_hole_punched_in_one_mask(rig, sphere_masks):
    damaged = [mask.copy() for mask in sphere_masks]
    (u, v) = rig[0].project(np.zeros((1, 3)))[0][0]
    rows, cols = np.ogrid[: damaged[0].shape[0], : damaged[0].shape[1]]
    damaged[0][(rows - v) ** 2 + (cols - u) ** 2 <= 5**2] = False
    carved = visual_hull(rig, damaged, HullOptions(voxel=VOXEL))
    assert _field_at(carved, [0, 0, 0]) < 0
    assert _euler(carved.mesh) == 0  # a tunnel through the sphere
    kept = visual_hull(rig, damaged, HullOptions(voxel=VOXEL, max_misses=1))
    assert _field_at(kept, [0, 0, 0]) > 0
    assert _euler(kept.mesh) == 2
    _assert_matches(kept, _sphere_sdf)


def test_auto_voxel_follows_the_pixel_footprint(rig, sphere_masks):
    def three_pixels(cams):  # both subjects are centred on the origin
        return 3 * np.median([np.linalg.norm(c.centre) / c.K[0, 0] for c in cams])

    near = visual_hull(rig, sphere_masks)
    far = _box_rig(resolution=(320, 240), distance=3.0)
    box = visual_hull(far, _masks(far, "box"))
    assert near.volume.grid.voxel == pytest.approx(three_pixels(rig), rel=0.01)
    assert box.volume.grid.voxel == pytest.approx(three_pixels(far), rel=0.01)
    assert box.volume.grid.voxel / near.volume.grid.voxel == pytest.approx(0.75, rel=0.02)
    _assert_matches(box, _box_sdf, box.volume.grid.voxel)


def test_dino_hull_reprojects_onto_its_silhouettes(shared_data):
    ring = load_middlebury(shared_data / "middlebury" / "dinoSparseRing")
    hull = visual_hull(ring.cameras, ring.silhouettes, HullOptions(voxel=0.002))
    iou = reprojection_iou(hull.mesh, ring.cameras, ring.silhouettes)
    assert iou.mean() >= 0.9
    assert _closed_manifold(hull.mesh)
    lo, hi = hull.mesh.vertices.min(axis=0), hull.mesh.vertices.max(axis=0)
    np.testing.assert_allclose(lo, DINO_BOX[0], atol=0.01)
    np.testing.assert_allclose(hi, DINO_BOX[1], atol=0.01)


def test_bad_input_is_one_line_error(rig, sphere_masks):
    with pytest.raises(ReconError, match="one mask per camera"):
        visual_hull(rig, sphere_masks[:-1])
    with pytest.raises(ReconError, match="mask of camera"):
        visual_hull(rig, [m[:-1] for m in sphere_masks])
    with pytest.raises(ReconError, match="every mask is empty"):
        visual_hull(rig, [np.zeros_like(m) for m in sphere_masks])
    with pytest.raises(ReconError, match="max_misses < min_views"):
        visual_hull(rig, sphere_masks, HullOptions(max_misses=3, min_views=3))
    with pytest.raises(ReconError, match=r"voxel -1\.0: expected metres"):
        visual_hull(rig, sphere_masks, HullOptions(voxel=-1.0))
    shifted = [np.roll(m, 60, axis=1) if i % 2 else m for i, m in enumerate(sphere_masks)]
    with pytest.raises(ReconError, match="no common volume"):
        visual_hull(rig, shifted, HullOptions(min_views=len(rig)))


def test_the_auto_voxel_follows_the_subject_in_any_unit_and_fits_the_memory():
    """The same sphere and rig in metres, in millimetres, and with a memory that holds only a
    coarse grid: the auto voxel scales with the unit (the same grid), and gives way to the
    memory instead of refusing; an explicit voxel is still refused."""
    cams = _rig((320, 240))[::4]
    masks = _masks(cams, "sphere")
    metres = visual_hull(cams, masks)
    mm = [Camera(c.name, c.K, c.dist, c.R, 1000 * c.t, c.width, c.height) for c in cams]
    millimetres = visual_hull(mm, masks)
    assert millimetres.volume.grid.voxel == pytest.approx(1000 * metres.volume.grid.voxel)
    assert millimetres.volume.grid.shape == metres.volume.grid.shape
    budget = int(np.prod(metres.volume.grid.shape) / 20)
    coarse = visual_hull(cams, masks, max_voxels=budget)
    assert np.prod(coarse.volume.grid.shape) <= budget
    assert coarse.volume.grid.voxel > 2 * metres.volume.grid.voxel
    with pytest.raises(ReconError, match="use a larger voxel"):
        visual_hull(cams, masks, HullOptions(voxel=metres.volume.grid.voxel), max_voxels=budget)
