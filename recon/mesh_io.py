"""PLY reading and writing with arbitrary per-vertex properties (``zncc``, ``n_views``, ``part``).

Writes binary little-endian PLY; reads binary (either endianness) and ASCII PLY with triangle
faces, as written by Open3D, Blender, MeshLab and mvcap.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from recon.errors import ReconError
from recon.mesh import Mesh

_PLY_TYPES = {
    "char": "i1",
    "int8": "i1",
    "uchar": "u1",
    "uint8": "u1",
    "short": "i2",
    "int16": "i2",
    "ushort": "u2",
    "uint16": "u2",
    "int": "i4",
    "int32": "i4",
    "uint": "u4",
    "uint32": "u4",
    "float": "f4",
    "float32": "f4",
    "double": "f8",
    "float64": "f8",
}
_NUMPY_TO_PLY = {
    "i1": "char",
    "u1": "uchar",
    "i2": "short",
    "u2": "ushort",
    "i4": "int",
    "u4": "uint",
    "f4": "float",
    "f8": "double",
    "b1": "uchar",
    "i8": "int",
    "u8": "uint",
}
_POSITION, _NORMAL = ("x", "y", "z"), ("nx", "ny", "nz")


class MeshFormatError(ReconError):
    """A mesh file that cannot be read."""


def write_ply(path: Path, mesh: Mesh) -> None:
    """Write ``mesh`` as binary PLY (float32 positions and normals, attributes in their dtype).

    The file is written to a temporary name and renamed, so a reader never sees half a file.
    """
    path = Path(path)
    fields = [(name, "<f4", mesh.vertices[:, i]) for i, name in enumerate(_POSITION)]
    if mesh.normals is not None:
        fields += [(name, "<f4", mesh.normals[:, i]) for i, name in enumerate(_NORMAL)]
    for name, values in mesh.attributes.items():
        values = np.asarray(values)
        code = values.dtype.str[1:]
        ply_type = _NUMPY_TO_PLY.get(code)
        if ply_type is None or values.shape != (mesh.n_vertices,):
            raise ReconError(f"vertex attribute {name!r} must be a numeric (N,) array")
        fields.append((name, "<" + _PLY_TYPES[ply_type], values))
    vertex = np.empty(mesh.n_vertices, dtype=[(n, t) for n, t, _ in fields])
    for name, _, values in fields:
        vertex[name] = values
    face = np.empty(len(mesh.faces), dtype=[("n", "u1"), ("idx", "<i4", (3,))])
    face["n"], face["idx"] = 3, mesh.faces
    header = [
        "ply",
        "format binary_little_endian 1.0",
        "comment written by mvcap",
        f"element vertex {mesh.n_vertices}",
    ]
    header += [f"property {_NUMPY_TO_PLY[t[1:]]} {n}" for n, t, _ in fields]
    header += [
        f"element face {len(mesh.faces)}",
        "property list uchar int vertex_indices",
        "end_header",
    ]
    tmp = path.with_name(f".{path.name}.tmp{os.getpid()}")
    try:
        with open(tmp, "wb") as fh:
            fh.write(("\n".join(header) + "\n").encode("ascii"))
            fh.write(vertex.tobytes())
            fh.write(face.tobytes())
        os.replace(tmp, path)
    except OSError as exc:
        tmp.unlink(missing_ok=True)
        if exc.filename is None:  # a failed write (disk full) names no file
            raise OSError(exc.errno, exc.strerror or str(exc), str(path)) from None
        raise


def read_ply(path: Path) -> Mesh:
    """Read a triangle mesh with its normals (``nx ny nz``) and other vertex properties."""
    path = Path(path)
    try:
        data = path.read_bytes()
    except OSError as exc:
        raise MeshFormatError(f"{path}: cannot read ({exc.strerror})") from None
    try:
        return _parse(data)
    except (ValueError, IndexError, KeyError, UnicodeDecodeError) as exc:
        raise MeshFormatError(f"{path}: not a readable PLY mesh ({exc})") from None


def _parse(data: bytes) -> Mesh:
    end = data.find(b"end_header")
    if not data.startswith(b"ply") or end < 0:
        raise ValueError("no PLY header")
    body_start = data.index(b"\n", end) + 1
    lines = data[:end].decode("ascii").splitlines()
    fmt, elements = None, []
    for line in lines[1:]:
        words = line.split()
        if not words or words[0] in ("comment", "obj_info"):
            continue
        if words[0] == "format":
            fmt = words[1]
        elif words[0] == "element":
            count = int(words[2])
            if not 0 <= count <= len(data):  # every element takes at least a byte
                raise ValueError(f"element {words[1]!r} has an impossible count {count}")
            elements.append((words[1], count, []))
        elif words[0] == "property" and elements:
            elements[-1][2].append(words[1:])
        else:
            raise ValueError(f"unexpected header line {line!r}")
    if fmt not in ("ascii", "binary_little_endian", "binary_big_endian"):
        raise ValueError(f"unknown format {fmt!r}")
    body = data[body_start:]
    if fmt == "ascii":
        tables = _read_ascii(body.decode("ascii").split(), elements)
    else:
        tables = _read_binary(body, elements, "<" if fmt.endswith("little_endian") else ">")
    return _to_mesh(tables)


def _read_binary(body: bytes, elements, order: str) -> dict:
    tables, offset = {}, 0
    for name, count, props in elements:
        if any(p[0] == "list" for p in props):
            if len(props) != 1 or name != "face":
                raise ValueError(f"element {name!r}: only a face list is supported")
            _, count_type, index_type, _ = props[0]
            n_dtype = np.dtype(order + _PLY_TYPES[count_type])
            i_dtype = np.dtype(order + _PLY_TYPES[index_type])
            dtype = np.dtype([("n", n_dtype), ("idx", i_dtype, (3,))])
            rows = np.frombuffer(body, dtype=dtype, count=count, offset=offset)
            if count and np.any(rows["n"] != 3):
                raise ValueError("only triangle faces are supported")
            tables[name] = {"vertex_indices": rows["idx"].astype(np.int64)}
        else:
            dtype = np.dtype([(p[1], order + _PLY_TYPES[p[0]]) for p in props])
            rows = np.frombuffer(body, dtype=dtype, count=count, offset=offset)
            tables[name] = {p[1]: rows[p[1]] for p in props}
        offset += rows.nbytes
    return tables


def _read_ascii(tokens: list[str], elements) -> dict:
    tables, pos = {}, 0
    for name, count, props in elements:
        if props and props[0][0] == "list":
            if len(props) != 1:
                raise ValueError("only a face list is supported")
            faces = np.empty((count, 3), dtype=np.int64)
            for i in range(count):
                if tokens[pos] != "3":
                    raise ValueError("only triangle faces are supported")
                faces[i] = [int(tok) for tok in tokens[pos + 1 : pos + 4]]
                pos += 4
            tables[name] = {"vertex_indices": faces}
        else:
            width = len(props)
            block = np.array(tokens[pos : pos + width * count], dtype=np.float64)
            block = block.reshape(count, width)
            pos += width * count
            tables[name] = {p[1]: _typed(block[:, i], p) for i, p in enumerate(props)}
    return tables


def _typed(values: np.ndarray, prop: list[str]) -> np.ndarray:
    """ASCII ``values`` (float64) of property ``prop`` (``[type, name]``) in the declared type."""
    dtype = np.dtype(_PLY_TYPES[prop[0]])
    if dtype.kind in "iu":
        info = np.iinfo(dtype)
        if not (
            np.all(values == np.round(values))
            and np.all((values >= info.min) & (values <= info.max))
        ):
            raise ValueError(f"property {prop[1]!r} holds values that are not {prop[0]}")
    return values.astype(dtype)


def _to_mesh(tables: dict) -> Mesh:
    vertex = tables.get("vertex")
    if vertex is None or any(axis not in vertex for axis in _POSITION):
        raise ValueError("no vertex positions")
    vertices = np.stack([vertex[a] for a in _POSITION], axis=1).astype(np.float64)
    faces = tables.get("face", {}).get("vertex_indices", np.zeros((0, 3), dtype=np.int64))
    if faces.size and (faces.min() < 0 or faces.max() >= len(vertices)):
        raise ValueError("face index out of range")
    normals = None
    if all(axis in vertex for axis in _NORMAL):
        normals = np.stack([vertex[a] for a in _NORMAL], axis=1).astype(np.float64)
    skip = {*_POSITION, *_NORMAL}
    attributes = {k: np.array(v) for k, v in vertex.items() if k not in skip}
    if not np.isfinite(vertices).all():
        raise ValueError("non-finite vertex positions")
    return Mesh(vertices, faces, normals, attributes)
