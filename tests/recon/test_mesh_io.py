import os

import numpy as np
import open3d as o3d
import pytest

from checks.temporary import TEMPORARY
from recon.errors import ReconError
from recon.mesh import Mesh
from recon.mesh_io import MeshFormatError, read_ply, write_ply


def _sphere() -> Mesh:
    legacy = o3d.geometry.TriangleMesh.create_sphere(0.5, resolution=10)
    mesh = Mesh(np.asarray(legacy.vertices), np.asarray(legacy.triangles)).with_vertex_normals()
    mesh.attributes["zncc"] = np.linspace(-1, 1, mesh.n_vertices).astype(np.float32)
    mesh.attributes["n_views"] = (np.arange(mesh.n_vertices) % 9).astype(np.int32)
    return mesh


def test_ply_round_trip_keeps_attributes(tmp_path):
    mesh = _sphere()
    write_ply(tmp_path / "m.ply", mesh)
    back = read_ply(tmp_path / "m.ply")
    np.testing.assert_allclose(back.vertices, mesh.vertices, atol=1e-6)
    np.testing.assert_array_equal(back.faces, mesh.faces)
    np.testing.assert_allclose(back.normals, mesh.normals, atol=1e-6)
    np.testing.assert_array_equal(back.attributes["zncc"], mesh.attributes["zncc"])
    np.testing.assert_array_equal(back.attributes["n_views"], mesh.attributes["n_views"])
    assert list(tmp_path.iterdir()) == [tmp_path / "m.ply"]  # no temporary file left


@pytest.mark.parametrize("ascii_format", [True, False])
def test_reads_open3d_written_ply(tmp_path, ascii_format):
    legacy = o3d.geometry.TriangleMesh.create_box()
    legacy.compute_vertex_normals()
    o3d.io.write_triangle_mesh(str(tmp_path / "box.ply"), legacy, write_ascii=ascii_format)
    mesh = read_ply(tmp_path / "box.ply")
    np.testing.assert_allclose(mesh.vertices, np.asarray(legacy.vertices), atol=1e-6)
    np.testing.assert_array_equal(mesh.faces, np.asarray(legacy.triangles))
    assert mesh.normals is not None


def test_truncated_ply_is_a_clear_error(tmp_path):
    write_ply(tmp_path / "m.ply", _sphere())
    data = (tmp_path / "m.ply").read_bytes()
    (tmp_path / "cut.ply").write_bytes(data[: len(data) // 2])
    with pytest.raises(MeshFormatError, match=r"cut\.ply: not a readable PLY"):
        read_ply(tmp_path / "cut.ply")


# A unit square as two quads' worth of polygons: a quad, a triangle and a pentagon, with the
# extra face properties MeshLab and scanners write (a colour, texture coordinates) and an
# element the reader has no use for.
_SQUARE = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0], [2, 0, 0], [2, 1, 0]], float)
_POLYGONS = [[0, 1, 2, 3], [1, 4, 2], [1, 4, 5, 2, 0]]
_FANNED = [[0, 1, 2], [0, 2, 3], [1, 4, 2], [1, 4, 5], [1, 5, 2], [1, 2, 0]]


def _polygon_ply(path, binary: bool, polygons=_POLYGONS) -> None:
    header = [
        "ply",
        f"format {'binary_little_endian' if binary else 'ascii'} 1.0",
        f"element vertex {len(_SQUARE)}",
        "property float x",
        "property float y",
        "property float z",
        f"element face {len(polygons)}",
        "property uchar red",
        "property list uchar int vertex_indices",
        "property list uchar float texcoord",
        "element edge 1",
        "property int vertex1",
        "property int vertex2",
        "end_header",
    ]
    body = b""
    if binary:
        body += _SQUARE.astype("<f4").tobytes()
        for polygon in polygons:
            body += bytes([200, len(polygon)]) + np.array(polygon, "<i4").tobytes()
            body += bytes([2]) + np.array([0.5, 0.25], "<f4").tobytes()
        body += np.array([0, 1], "<i4").tobytes()
    else:
        lines = [" ".join(map(str, v)) for v in _SQUARE]
        lines += [f"200 {len(p)} {' '.join(map(str, p))} 2 0.5 0.25" for p in polygons]
        body = ("\n".join([*lines, "0 1"]) + "\n").encode()
    path.write_bytes(("\n".join(header) + "\n").encode() + body)


@pytest.mark.parametrize("binary", [True, False], ids=["binary", "ascii"])
def test_polygons_are_fanned_and_extra_face_properties_skipped(tmp_path, binary):
    _polygon_ply(tmp_path / "p.ply", binary)
    mesh = read_ply(tmp_path / "p.ply")
    np.testing.assert_array_equal(mesh.vertices, _SQUARE)
    np.testing.assert_array_equal(mesh.faces, _FANNED)


@pytest.mark.parametrize("binary", [True, False], ids=["binary", "ascii"])
def test_all_quads_read_as_two_triangles_each(tmp_path, binary):
    _polygon_ply(tmp_path / "q.ply", binary, polygons=[[0, 1, 2, 3], [1, 4, 5, 2]])
    faces = read_ply(tmp_path / "q.ply").faces
    np.testing.assert_array_equal(faces, [[0, 1, 2], [0, 2, 3], [1, 4, 5], [1, 5, 2]])


def test_a_face_of_two_vertices_is_refused(tmp_path):
    _polygon_ply(tmp_path / "bad.ply", True, polygons=[[0, 1]])
    with pytest.raises(MeshFormatError, match="a face with 2 vertices"):
        read_ply(tmp_path / "bad.ply")


def test_an_int64_property_is_written_exactly_or_refused(tmp_path):
    mesh = _sphere()
    mesh.attributes["id"] = np.arange(mesh.n_vertices, dtype=np.int64) - 5
    write_ply(tmp_path / "ok.ply", mesh)
    np.testing.assert_array_equal(
        read_ply(tmp_path / "ok.ply").attributes["id"], mesh.attributes["id"]
    )
    mesh.attributes["id"][0] = 2**40
    with pytest.raises(ReconError, match="'id' holds values a PLY int cannot store exactly"):
        write_ply(tmp_path / "big.ply", mesh)
    assert not (tmp_path / "big.ply").exists()


@pytest.mark.parametrize("binary", [True, False], ids=["binary", "ascii"])
def test_a_list_property_on_vertices_is_not_kept_as_an_attribute(tmp_path, binary):
    """Per-vertex lists (as in the mutated header hypothesis found) are no scalar attribute."""
    header = "ply\nformat {} 1.0\nelement vertex 2\nproperty float x\nproperty float y\n"
    header += "property float z\nproperty int n_views\nproperty list uchar int tags\nend_header\n"
    rows = [(0.0, 1.0, 2.0, 3, [7, 8]), (4.0, 5.0, 6.0, 4, [9, 10])]
    if binary:
        body = b"".join(
            np.array(r[:3], "<f4").tobytes()
            + np.array([r[3]], "<i4").tobytes()
            + bytes([2])
            + np.array(r[4], "<i4").tobytes()
            for r in rows
        )
        data = header.format("binary_little_endian").encode() + body
    else:
        body = "".join(f"{r[0]} {r[1]} {r[2]} {r[3]} 2 {r[4][0]} {r[4][1]}\n" for r in rows)
        data = (header.format("ascii") + body).encode()
    (tmp_path / "v.ply").write_bytes(data)
    mesh = read_ply(tmp_path / "v.ply")
    np.testing.assert_array_equal(mesh.vertices, [[0, 1, 2], [4, 5, 6]])
    assert set(mesh.attributes) == {"n_views"}
    np.testing.assert_array_equal(mesh.attributes["n_views"], [3, 4])


def test_the_volume_of_a_closed_mesh_wherever_it_is():
    """A box 2 x 3 x 0.5 (its 12 triangles, either orientation) far from the origin."""
    corners = np.array([[x, y, z] for x in (0, 2) for y in (0, 3) for z in (0, 0.5)]) + 40.0
    quads = [(0, 1, 3, 2), (4, 6, 7, 5), (0, 4, 5, 1), (2, 3, 7, 6), (0, 2, 6, 4), (1, 5, 7, 3)]
    faces = np.array([t for a, b, c, d in quads for t in ((a, b, c), (a, c, d))])
    assert Mesh(corners, faces).volume() == pytest.approx(3.0)
    assert Mesh(corners, faces[:, ::-1]).volume() == pytest.approx(3.0)


def test_a_killed_ply_write_leaves_a_temporary_the_cleanup_finds(tmp_path, monkeypatch):
    """recon cannot import data_tools' atomic writers, so both name their temporaries by
    checks.temporary; a PLY write killed before its rename leaves one that matches."""
    import recon.mesh_io

    def killed(src, dst):
        raise KeyboardInterrupt

    monkeypatch.setattr(recon.mesh_io.os, "replace", killed)
    with pytest.raises(KeyboardInterrupt):
        write_ply(tmp_path / "000000.ply", _sphere())
    (left,) = tmp_path.iterdir()
    match = TEMPORARY.match(left.name)
    assert match and int(match.group(1)) == os.getpid() and left.name.startswith(".000000.ply")
