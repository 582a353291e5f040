"""PLY reading and writing with arbitrary per-vertex properties (``zncc``, ``n_views``, ``part``).

Writes binary little-endian PLY; reads binary (either endianness) and ASCII PLY as written by
Open3D, Blender, MeshLab, scanners and mvcap: polygons are fanned into triangles, other face
properties and other elements are skipped. A vertex property the writer cannot store exactly
(an int64 outside int32) is refused.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from checks.files import read_bytes
from checks.temporary import temporary_path
from recon.camera import MAX_TRANSLATION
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
        stored = values.astype(_PLY_TYPES[ply_type])
        if not np.array_equal(stored, values):
            raise ReconError(
                f"vertex attribute {name!r} holds values a PLY {ply_type} cannot store exactly"
            )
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
    tmp = temporary_path(path)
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
    data = read_bytes(path, "mesh", MeshFormatError, "mesh")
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
            tables[name], offset = _binary_rows(body, offset, count, props, order)
        else:
            dtype = np.dtype([(p[1], order + _PLY_TYPES[p[0]]) for p in props])
            rows = np.frombuffer(body, dtype=dtype, count=count, offset=offset)
            tables[name] = {p[1]: rows[p[1]] for p in props}
            offset += rows.nbytes
    return tables


def _binary_rows(body: bytes, offset: int, count: int, props, order: str) -> tuple[dict, int]:
    """An element with list properties: ``{name: (count, k) array}`` when every row's lists
    have the lengths of the first row's (all triangles, all quads), else ``{name: [arrays]}``;
    and the offset after it."""
    if count == 0:
        return {p[-1]: [] for p in props}, offset
    types = [
        [np.dtype(order + _PLY_TYPES[t]) for t in (p[1:3] if p[0] == "list" else p[:1])]
        for p in props
    ]
    first, position = [], offset
    for prop, kinds in zip(props, types):
        n = int(np.frombuffer(body, kinds[0], 1, position)[0]) if prop[0] == "list" else 1
        position += kinds[0].itemsize if prop[0] == "list" else 0
        first.append(n)
        position += n * kinds[-1].itemsize
    fields = []
    for prop, kinds, n in zip(props, types, first):
        if prop[0] == "list":
            fields += [(f"{prop[-1]}.n", kinds[0]), (prop[-1], kinds[1], (n,))]
        else:
            fields.append((prop[-1], kinds[0]))
    dtype = np.dtype(fields)
    if count == 0 or offset + count * dtype.itemsize <= len(body):
        rows = np.frombuffer(body, dtype=dtype, count=count, offset=offset)
        lists = [(p[-1], n) for p, n in zip(props, first) if p[0] == "list"]
        if all(np.all(rows[f"{name}.n"] == n) for name, n in lists):
            return {p[-1]: rows[p[-1]] for p in props}, offset + rows.nbytes
    columns = {p[-1]: [] for p in props}
    for _ in range(count):
        for prop, kinds in zip(props, types):
            n = 1
            if prop[0] == "list":
                n = int(np.frombuffer(body, kinds[0], 1, offset)[0])
                offset += kinds[0].itemsize
            columns[prop[-1]].append(np.frombuffer(body, kinds[-1], n, offset))
            offset += n * kinds[-1].itemsize
    return _scalars_joined(columns, props), offset


def _scalars_joined(columns: dict, props) -> dict:
    """Row-by-row ``columns`` with each scalar property's one-value rows joined into an array."""
    scalar = {p[-1] for p in props if p[0] != "list"}
    return {
        k: (np.concatenate(v) if v else np.zeros(0)) if k in scalar else v
        for k, v in columns.items()
    }


def _read_ascii(tokens: list[str], elements) -> dict:
    tables, pos = {}, 0
    for name, count, props in elements:
        if any(p[0] == "list" for p in props):
            columns = {p[-1]: [] for p in props}
            for _ in range(count):
                for prop in props:
                    n = int(tokens[pos]) if prop[0] == "list" else 1
                    pos += prop[0] == "list"
                    values = np.array(tokens[pos : pos + n], dtype=np.float64)
                    columns[prop[-1]].append(_typed(values, [prop[-2], prop[-1]]))
                    pos += n
            tables[name] = _scalars_joined(columns, props)
        else:
            width = len(props)
            block = np.array(tokens[pos : pos + width * count], dtype=np.float64)
            block = block.reshape(count, width)
            pos += width * count
            tables[name] = {p[1]: _typed(block[:, i], p) for i, p in enumerate(props)}
    return tables


def _triangles(polygons) -> np.ndarray:
    """``(F, 3) int64`` triangles of the faces' vertex lists (a ``(count, k)`` array or a list
    of arrays), each polygon fanned from its first vertex in its own order."""
    if isinstance(polygons, np.ndarray):
        rows = [polygons] if polygons.size else []
    else:
        rows = [np.asarray(p)[None] for p in polygons]
    out = []
    for block in rows:
        k = block.shape[1]
        if k < 3:
            raise ValueError(f"a face with {k} vertices")
        fan = np.stack([np.zeros(k - 2, int), np.arange(1, k - 1), np.arange(2, k)], axis=1)
        out.append(block[:, fan].reshape(-1, 3))
    return np.concatenate(out).astype(np.int64) if out else np.zeros((0, 3), dtype=np.int64)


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
    elif np.any(np.abs(values[np.isfinite(values)]) > np.finfo(dtype).max):
        raise ValueError(f"property {prop[1]!r} holds values beyond the range of {prop[0]}")
    return values.astype(dtype)


def _to_mesh(tables: dict) -> Mesh:
    vertex = tables.get("vertex")
    if vertex is None or any(axis not in vertex for axis in _POSITION):
        raise ValueError("no vertex positions")
    # a list property on vertices (texture lists, indices) is no per-vertex scalar: not kept
    vertex = {k: v for k, v in vertex.items() if isinstance(v, np.ndarray) and v.ndim == 1}
    if any(axis not in vertex for axis in _POSITION):
        raise ValueError("vertex positions are lists, not scalars")
    vertices = np.stack([vertex[a] for a in _POSITION], axis=1).astype(np.float64)
    face = tables.get("face", {})
    faces = _triangles(face.get("vertex_indices", face.get("vertex_index", np.zeros((0, 3)))))
    if faces.size and (faces.min() < 0 or faces.max() >= len(vertices)):
        raise ValueError("face index out of range")
    normals = None
    if all(axis in vertex for axis in _NORMAL):
        normals = np.stack([vertex[a] for a in _NORMAL], axis=1).astype(np.float64)
    skip = {*_POSITION, *_NORMAL}
    attributes = {k: np.array(v) for k, v in vertex.items() if k not in skip}
    if not np.all(np.abs(vertices) <= MAX_TRANSLATION):  # NaN fails too
        raise ValueError(f"vertex positions not finite or beyond {MAX_TRANSLATION:g}")
    return Mesh(vertices, faces, normals, attributes)
