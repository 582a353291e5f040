"""Property-based tests of the readers of user files: calibration (COLMAP text, EasyMocap yml,
OpenCV xml, Middlebury par), skeleton.json and PLY.

Fed arbitrary text or bytes, or valid files with structured mutations (a token replaced, a line
dropped or repeated, the file cut short, bytes flipped), each reader either returns a valid
object or raises the project's own error, never anything else.
"""

from __future__ import annotations

import json
import os
import tempfile
from collections.abc import Callable
from pathlib import Path

import cv2
import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from data_tools.errors import CaptureError
from data_tools.files.skeleton import read_skeleton, skeleton_from_dict
from recon.calibration import (
    read_colmap,
    read_easymocap,
    read_middlebury_par,
    read_opencv_xml,
    write_colmap_text,
    write_easymocap,
)
from recon.camera import Camera
from recon.errors import CalibrationError
from recon.mesh import Mesh
from recon.mesh_io import MeshFormatError, read_ply, write_ply
from tracking.errors import SkeletonError
from tracking.skeleton import Skeleton

EXAMPLES = settings(
    max_examples=int(os.environ.get("MVCAP_HYPOTHESIS_EXAMPLES", "150")),
    deadline=None,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large],
)
TOKENS = st.sampled_from(
    ["0", "-1", "1e308", "-1e-308", "nan", "inf", "-inf", "NaN", ".Nan", "3", "65536", "x", "",
     "4294967296", "1.5", "PINHOLE", "OPENCV", "null", "[]", "{}", "\"\"", "-0", "ply", "list"]
)  # fmt: skip


def _cameras() -> list[Camera]:
    """Two cameras 3 m from the origin, one with distortion."""
    K = np.array([[100.0, 0, 47.5], [0, 100.0, 35.5], [0, 0, 1]])
    R0, _ = cv2.Rodrigues(np.array([0.1, -0.2, 0.05]))
    R1, _ = cv2.Rodrigues(np.array([0.0, 1.5, 0.0]))
    return [
        Camera("cam00", K, None, R0, [0, 0, 3], 96, 72),
        Camera("cam01", K, [0.05, -0.01, 0.001, 0.0, 0.002], R1, [0.1, 0, 3], 96, 72),
    ]


# ---------------------------------------------------------------------------- mutations
@st.composite
def mutated_text(draw, text: str) -> str:
    """``text`` after one to four edits of its lines and tokens."""
    lines = text.splitlines()
    for _ in range(draw(st.integers(1, 4))):
        if not lines:
            break
        i = draw(st.integers(0, len(lines) - 1))
        edit = draw(st.sampled_from(["token", "token", "drop", "repeat", "cut", "insert"]))
        if edit == "token":
            words = lines[i].split(" ")
            j = draw(st.integers(0, len(words) - 1))
            words[j] = draw(TOKENS | st.text(max_size=6))
            lines[i] = " ".join(words)
        elif edit == "drop":
            del lines[i]
        elif edit == "repeat":
            lines.insert(i, lines[i])
        elif edit == "insert":
            lines.insert(i, " ".join(draw(st.lists(TOKENS, min_size=1, max_size=6))))
        else:
            lines = lines[:i] + [lines[i][: draw(st.integers(0, len(lines[i])))]]
    return "\n".join(lines) + draw(st.sampled_from(["\n", ""]))


@st.composite
def mutated_bytes(draw, data: bytes) -> bytes:
    """``data`` cut short or with a few bytes overwritten."""
    data = bytearray(data)
    if draw(st.booleans()):
        data = data[: draw(st.integers(0, len(data)))]
    for _ in range(draw(st.integers(0, 4))):
        if data:
            data[draw(st.integers(0, len(data) - 1))] = draw(st.integers(0, 255))
    return bytes(data)


def _returns_or_raises(read: Callable, errors: tuple[type, ...], check: Callable) -> None:
    """Call ``read``; a result must pass ``check``, an error must be one of ``errors``."""
    try:
        result = read()
    except errors as exc:
        assert str(exc) and "\n" not in str(exc).strip(), repr(exc)
        return
    check(result)


def _valid_cameras(cameras) -> None:
    assert cameras and all(isinstance(cam, Camera) for cam in cameras)
    for cam in cameras:  # Camera validates on construction; these are its invariants
        assert np.isfinite(cam.K).all() and np.isfinite(cam.R).all() and np.isfinite(cam.t).all()
        assert np.allclose(cam.R.T @ cam.R, np.eye(3), atol=1e-3) and cam.K[0, 0] > 0


def _workdir():
    return tempfile.TemporaryDirectory(prefix="mvcap-prop-")


# ---------------------------------------------------------------------------- COLMAP text
def _colmap_files() -> dict[str, str]:
    with _workdir() as tmp:
        write_colmap_text(_cameras(), Path(tmp))
        return {name: (Path(tmp) / name).read_text() for name in ("cameras.txt", "images.txt")}


COLMAP = _colmap_files()


def _read_colmap_texts(cameras: str, images: str):
    with _workdir() as tmp:
        folder = Path(tmp)
        (folder / "cameras.txt").write_text(cameras)
        (folder / "images.txt").write_text(images)
        (folder / "points3D.txt").write_text("")
        return read_colmap(folder)


def test_colmap_sample_reads_back():
    assert [
        cam.name for cam in _read_colmap_texts(COLMAP["cameras.txt"], COLMAP["images.txt"])
    ] == [
        "cam00",
        "cam01",
    ]


@EXAMPLES
@given(st.data())
def test_colmap_text_mutations(data):
    which = data.draw(st.sampled_from(["cameras.txt", "images.txt"]))
    texts = dict(COLMAP)
    texts[which] = data.draw(mutated_text(texts[which]))
    _returns_or_raises(
        lambda: _read_colmap_texts(texts["cameras.txt"], texts["images.txt"]),
        (CalibrationError,),
        _valid_cameras,
    )


@EXAMPLES
@given(st.text(max_size=300), st.text(max_size=300))
def test_colmap_arbitrary_text(cameras, images):
    _returns_or_raises(
        lambda: _read_colmap_texts(cameras, images), (CalibrationError,), _valid_cameras
    )


def _colmap_binary() -> dict[str, bytes]:
    import pycolmap

    with _workdir() as text, _workdir() as binary:
        write_colmap_text(_cameras(), Path(text))
        pycolmap.Reconstruction(text).write_binary(binary)
        return {path.name: path.read_bytes() for path in Path(binary).iterdir()}


COLMAP_BINARY = _colmap_binary()


def _read_colmap_binary(files: dict[str, bytes]):
    with _workdir() as tmp:
        for name, data in files.items():
            (Path(tmp) / name).write_bytes(data)
        return read_colmap(Path(tmp))


def test_colmap_binary_sample_reads_back():
    assert len(_read_colmap_binary(COLMAP_BINARY)) == 2


@EXAMPLES
@given(st.data())
def test_colmap_binary_mutations(data):
    """pycolmap hung on corrupt record counts before the reader checked them. rigs.bin and
    frames.bin are left intact: pycolmap still hangs on some corrupt ones (see
    docs/robustness.md)."""
    files = dict(COLMAP_BINARY)
    which = data.draw(st.sampled_from(["cameras.bin", "images.bin", "points3D.bin"]))
    files[which] = data.draw(mutated_bytes(files[which]))
    _returns_or_raises(lambda: _read_colmap_binary(files), (CalibrationError,), _valid_cameras)


# ---------------------------------------------------------------------------- EasyMocap yml
def _easymocap_files() -> dict[str, str]:
    with _workdir() as tmp:
        intri, extri = Path(tmp) / "intri.yml", Path(tmp) / "extri.yml"
        write_easymocap(_cameras(), intri, extri)
        return {"intri": intri.read_text(), "extri": extri.read_text()}


EASYMOCAP = _easymocap_files()


def _read_easymocap_texts(intri: str, extri: str):
    with _workdir() as tmp:
        paths = Path(tmp) / "intri.yml", Path(tmp) / "extri.yml"
        paths[0].write_text(intri)
        paths[1].write_text(extri)
        return read_easymocap(*paths, sizes={"cam00": (96, 72)})


def test_easymocap_sample_reads_back():
    assert len(_read_easymocap_texts(EASYMOCAP["intri"], EASYMOCAP["extri"])) == 2


@EXAMPLES
@given(st.data())
def test_easymocap_mutations(data):
    which = data.draw(st.sampled_from(["intri", "extri"]))
    texts = dict(EASYMOCAP)
    texts[which] = data.draw(mutated_text(texts[which]))
    _returns_or_raises(
        lambda: _read_easymocap_texts(texts["intri"], texts["extri"]),
        (CalibrationError,),
        _valid_cameras,
    )


@EXAMPLES
@given(st.text(max_size=300))
def test_easymocap_arbitrary_text(text):
    _returns_or_raises(
        lambda: _read_easymocap_texts(text, EASYMOCAP["extri"]), (CalibrationError,), _valid_cameras
    )


# ---------------------------------------------------------------------------- OpenCV xml
def _opencv_xml() -> str:
    with _workdir() as tmp:
        path = Path(tmp) / "config.xml"
        fs = cv2.FileStorage(str(path), cv2.FILE_STORAGE_WRITE)
        fs.write("camera_matrix", _cameras()[1].K)
        fs.write("distortion_coefficients", _cameras()[1].dist[None, :5])
        fs.write("rotation_vectors", np.array([[0.1], [0.2], [0.3]]))
        fs.write("translation_vectors", np.array([[10.0], [-20.0], [3000.0]]))
        fs.release()
        return path.read_text()


OPENCV_XML = _opencv_xml()


def _read_xml_text(text: str):
    with _workdir() as tmp:
        path = Path(tmp) / "config.xml"
        path.write_text(text)
        return [read_opencv_xml(path, "cam0", 96, 72)]


def test_opencv_xml_sample_reads_back():
    assert _read_xml_text(OPENCV_XML)[0].t[2] == 3.0


@EXAMPLES
@given(st.data())
def test_opencv_xml_mutations(data):
    text = data.draw(mutated_text(OPENCV_XML))
    _returns_or_raises(lambda: _read_xml_text(text), (CalibrationError,), _valid_cameras)


@EXAMPLES
@given(st.text(max_size=300))
def test_opencv_xml_arbitrary_text(text):
    _returns_or_raises(lambda: _read_xml_text(text), (CalibrationError,), _valid_cameras)


# ---------------------------------------------------------------------------- Middlebury par
def _par_text() -> str:
    rows = [
        " ".join([f"view{i}.png", *map(str, np.concatenate([cam.K.ravel(), cam.R.ravel(), cam.t]))])
        for i, cam in enumerate(_cameras())
    ]
    return "\n".join(["2", *rows]) + "\n"


PAR = _par_text()


def _read_par_text(text: str):
    with _workdir() as tmp:
        for i in range(2):
            cv2.imwrite(str(Path(tmp) / f"view{i}.png"), np.zeros((72, 96), np.uint8))
        path = Path(tmp) / "ring_par.txt"
        path.write_text(text)
        return read_middlebury_par(path)


def test_middlebury_sample_reads_back():
    assert [cam.name for cam in _read_par_text(PAR)] == ["view0", "view1"]


@EXAMPLES
@given(st.data())
def test_middlebury_mutations(data):
    text = data.draw(mutated_text(PAR))
    _returns_or_raises(lambda: _read_par_text(text), (CalibrationError,), _valid_cameras)


@EXAMPLES
@given(st.text(max_size=300))
def test_middlebury_arbitrary_text(text):
    _returns_or_raises(lambda: _read_par_text(text), (CalibrationError,), _valid_cameras)


# ---------------------------------------------------------------------------- skeleton.json
SKELETON = {
    "units": "cm",
    "joints": [
        {"name": "root", "parent": None, "position": [0, 0, 100]},
        {"name": "spine", "parent": "root", "position": [0, 0, 150]},
        {"name": "arm", "parent": "spine", "position": [40, 0, 150]},
        {"name": "leg", "parent": "root", "position": [0, 10, 0]},
    ],
}
JSON_VALUES = st.recursive(
    st.none()
    | st.booleans()
    | st.integers(-(10**20), 10**20)
    | st.floats(allow_nan=True, allow_infinity=True)
    | st.text(max_size=8)
    | st.sampled_from(["root", "spine", "arm", "leg", "m", "mm"]),
    lambda inner: st.lists(inner, max_size=4)
    | st.dictionaries(st.text(max_size=8), inner, max_size=4),
    max_leaves=12,
)  # fmt: skip


def _valid_skeleton(skeleton) -> None:
    assert isinstance(skeleton, Skeleton)
    assert np.isfinite(skeleton.positions).all() and skeleton.parents[0] == -1
    assert np.all(skeleton.parents[1:] < np.arange(1, skeleton.n_joints))


@st.composite
def mutated_skeleton(draw) -> dict:
    """SKELETON with one to three joints' keys set to arbitrary JSON values (or removed),
    or joints dropped, repeated or reordered."""
    data = json.loads(json.dumps(SKELETON))
    joints = data["joints"]
    for _ in range(draw(st.integers(1, 3))):
        edit = draw(st.sampled_from(["value", "value", "drop", "repeat", "swap", "top"]))
        i = draw(st.integers(0, len(joints) - 1)) if joints else None
        if i is None:
            break
        if edit == "value":
            key = draw(st.sampled_from(["name", "parent", "position", "extra"]))
            if draw(st.integers(0, 4)) == 0:
                joints[i].pop(key, None)
            else:
                joints[i][key] = draw(JSON_VALUES)
        elif edit == "drop":
            del joints[i]
        elif edit == "repeat":
            joints.insert(i, dict(joints[i]))
        elif edit == "swap":
            j = draw(st.integers(0, len(joints) - 1))
            joints[i], joints[j] = joints[j], joints[i]
        else:
            data[draw(st.sampled_from(["units", "joints"]))] = draw(JSON_VALUES)
            break
    return data


def test_skeleton_sample_reads_back():
    assert skeleton_from_dict(SKELETON).positions[2].tolist() == [0.4, 0.0, 1.5]


@EXAMPLES
@given(mutated_skeleton())
def test_skeleton_mutations(data):
    _returns_or_raises(lambda: skeleton_from_dict(data), (SkeletonError,), _valid_skeleton)


@EXAMPLES
@given(JSON_VALUES)
def test_skeleton_arbitrary_json(data):
    _returns_or_raises(lambda: skeleton_from_dict(data), (SkeletonError,), _valid_skeleton)


def _read_skeleton_bytes(data: bytes):
    with _workdir() as tmp:
        path = Path(tmp) / "skeleton.json"
        path.write_bytes(data)
        return read_skeleton(path)


@EXAMPLES
@given(st.one_of(st.binary(max_size=200), mutated_bytes(json.dumps(SKELETON).encode())))
def test_skeleton_file_arbitrary_bytes(data):
    _returns_or_raises(lambda: _read_skeleton_bytes(data), (CaptureError,), _valid_skeleton)


# ---------------------------------------------------------------------------- PLY
def _tetra() -> Mesh:
    vertices = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]], dtype=np.float64)
    faces = np.array([[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]])
    mesh = Mesh(vertices, faces).with_vertex_normals()
    mesh.attributes["zncc"] = np.array([0.9, -1, 0.5, 0.1], np.float32)
    mesh.attributes["n_views"] = np.array([3, 0, 2, 2], np.int32)
    return mesh


def _ascii_ply(mesh: Mesh) -> str:
    header = ["ply", "format ascii 1.0", f"element vertex {mesh.n_vertices}"]
    header += [f"property float {axis}" for axis in ("x", "y", "z", "nx", "ny", "nz")]
    header += ["property float zncc", "property int n_views", f"element face {len(mesh.faces)}"]
    header += ["property list uchar int vertex_indices", "end_header"]
    rows = [
        " ".join(map(str, [*v, *n, z, c]))
        for v, n, z, c in zip(
            mesh.vertices, mesh.normals, mesh.attributes["zncc"], mesh.attributes["n_views"]
        )
    ]
    rows += ["3 " + " ".join(map(str, f)) for f in mesh.faces]
    return "\n".join(header + rows) + "\n"


def _binary_ply(mesh: Mesh) -> bytes:
    with _workdir() as tmp:
        write_ply(Path(tmp) / "m.ply", mesh)
        return (Path(tmp) / "m.ply").read_bytes()


ASCII_PLY, BINARY_PLY = _ascii_ply(_tetra()), _binary_ply(_tetra())


def _read_ply_bytes(data: bytes) -> Mesh:
    with _workdir() as tmp:
        path = Path(tmp) / "m.ply"
        path.write_bytes(data)
        return read_ply(path)


def _valid_mesh(mesh) -> None:
    assert isinstance(mesh, Mesh)
    assert mesh.vertices.ndim == 2 and mesh.vertices.shape[1] == 3
    assert np.isfinite(mesh.vertices).all()
    if mesh.faces.size:
        assert mesh.faces.min() >= 0 and mesh.faces.max() < mesh.n_vertices
    for values in mesh.attributes.values():
        assert values.shape == (mesh.n_vertices,)
    if mesh.normals is not None:
        assert mesh.normals.shape == mesh.vertices.shape


def test_ply_samples_read_back():
    for data in (ASCII_PLY.encode(), BINARY_PLY):
        mesh = _read_ply_bytes(data)
        np.testing.assert_allclose(mesh.vertices, _tetra().vertices, atol=1e-6)
        assert mesh.attributes["n_views"].tolist() == [3, 0, 2, 2]


@EXAMPLES
@given(st.data())
def test_ascii_ply_mutations(data):
    text = data.draw(mutated_text(ASCII_PLY))
    _returns_or_raises(lambda: _read_ply_bytes(text.encode()), (MeshFormatError,), _valid_mesh)


def _header_end(data: bytes) -> int:
    return data.index(b"end_header\n") + len(b"end_header\n")


@EXAMPLES
@given(st.data())
def test_binary_ply_mutations(data):
    cut = _header_end(BINARY_PLY)
    header = (
        data.draw(mutated_text(BINARY_PLY[:cut].decode())) if data.draw(st.booleans()) else None
    )
    body = data.draw(mutated_bytes(BINARY_PLY[cut:]))
    blob = (header.encode() if header is not None else BINARY_PLY[:cut]) + body
    _returns_or_raises(lambda: _read_ply_bytes(blob), (MeshFormatError,), _valid_mesh)


@EXAMPLES
@given(st.binary(max_size=400))
def test_ply_arbitrary_bytes(data):
    for blob in (data, b"ply\n" + data, BINARY_PLY[: _header_end(BINARY_PLY)] + data):
        _returns_or_raises(lambda blob=blob: _read_ply_bytes(blob), (MeshFormatError,), _valid_mesh)


PLY_HEADER = "ply\nformat ascii 1.0\nelement vertex 1\n" + "".join(
    f"property float {axis}\n" for axis in "xyz"
)


@pytest.mark.parametrize(
    "text, message",
    [
        (
            PLY_HEADER + "element face 4294967296\nproperty list uchar int vertex_indices\n"
            "end_header\n0 0 0\n",
            "impossible count 4294967296",
        ),
        (PLY_HEADER.replace("vertex 1", "vertex -1") + "end_header\n0 0 0\n", "count -1"),
        (
            PLY_HEADER + "property int n_views\nend_header\n0 0 0 nan\n",
            "'n_views' holds values that are not int",
        ),
        (
            PLY_HEADER + "property float zncc\nend_header\n0 0 0 1e39\n",
            "'zncc' holds values beyond the range of float",
        ),
    ],
)
def test_ply_found_by_the_properties(text, message):
    with pytest.raises(MeshFormatError, match=message):
        _read_ply_bytes(text.encode())


@pytest.mark.parametrize(
    "text, message",
    [
        ("%YAML 1.2\n---\n   - cam00\n[]\n   - cam01\n", "not a readable OpenCV FileStorage"),
        (
            "%YAML:1.0\nnames: [a]\nK_a: !!opencv-matrix\n  rows: 3\n  cols: 3\n  dt: d\n"
            "  data: [1, 2]\n",
            "a 3x3 opencv-matrix of 1 channel\\(s\\) has 2 values",
        ),
        (
            "%YAML:1.0\nnames: [a]\nK_a: !!opencv-matrix\n  rows: 1\n  cols: 9\n  dt: d\n"
            "  data: [1, 0, 5, 0, 1, 5, 0, 0, 1]\nW_a: [1, 2]\n",
            "'W_a' must be an integer",
        ),
        ("%YAML:1.0\nnames: {a: 1}\n", "missing the list 'names'"),
    ],
)
def test_filestorage_found_by_the_properties(text, message):
    """OpenCV's parser corrupted memory or hung on inputs like these; the Python one refuses."""
    with pytest.raises(CalibrationError, match=message):
        _read_easymocap_texts(text, EASYMOCAP["extri"])
