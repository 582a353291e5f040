import numpy as np
import open3d as o3d
import pytest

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
