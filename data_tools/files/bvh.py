"""BVH motion files (Biovision hierarchy): the tracked skeleton and its motion.

Written as Blender's BVH importer reads them: a ``HIERARCHY`` with the root (``OFFSET 0 0 0``, 6
channels: ``Xposition Yposition Zposition Zrotation Xrotation Yrotation``, the position absolute
in world coordinates), every joint with children as ``JOINT`` (the offset from its parent in the
reference pose, 3 channels ``Zrotation Xrotation Yrotation``), and a leaf joint (no bone below it,
so no rotation) as its parent's ``End Site``. A leaf that has siblings cannot be told apart as an
End Site, so it is written as a ``JOINT`` with zero rotation whose End Site lies a quarter of its
bone further on. ``MOTION`` holds one line per frame.

Units and axes are those of the positions given (the tracking step converts with
:func:`data_tools.files.motion.in_axes`); angles in degrees; a joint's rotation is its rotation
relative to its parent, as intrinsic Z-X-Y Euler angles (``R = Rz(z) Rx(x) Ry(y)``, the channel
order). :func:`read_bvh` reads such files back (any channel order, translations on any joint)
and gives every node's world rotation and position per frame.

Joint names: a BVH name is one ASCII word, so every character outside ``A-Z a-z 0-9 _ . - ~`` is
written as ``%XX`` per UTF-8 byte (``left arm`` as ``left%20arm``, ``é`` as ``%C3%A9``), which
:func:`read_bvh` decodes: names survive the round trip exactly, and tools that show the file's
names show a readable ASCII word.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from urllib.parse import quote, unquote

import numpy as np
from scipy.spatial.transform import Rotation

from checks.files import read_text
from data_tools.errors import CaptureError
from data_tools.files.atomic import streamed
from tracking.skeleton import Skeleton

ROTATION_CHANNELS = ("Zrotation", "Xrotation", "Yrotation")
POSITION_CHANNELS = ("Xposition", "Yposition", "Zposition")
_LEAF_TAIL = 0.25
MAX_VALUE = 1e6  # of an OFFSET or channel value read: 10 km in centimetres, 1e6 degrees


def write_bvh(
    path: Path,
    skeleton: Skeleton,
    roots: np.ndarray,
    local_rotations: np.ndarray,
    frame_time: float,
) -> None:
    """Write a motion as BVH, through a temporary file and a rename.

    Args:
        skeleton: joint names, tree and reference positions (metres).
        roots: ``(T, 3)`` root joint positions per frame, metres.
        local_rotations: ``(T, J, 3, 3)`` each joint's rotation relative to its parent (the
            root's relative to the world).
        frame_time: seconds per frame.
    """
    roots = np.asarray(roots, dtype=np.float64).reshape(-1, 3)
    local_rotations = np.asarray(local_rotations, dtype=np.float64)
    channelled = _channelled_joints(skeleton)
    lines = ["HIERARCHY", *_hierarchy(skeleton, channelled), "MOTION"]
    lines += [f"Frames: {len(roots)}", f"Frame Time: {frame_time:.6f}"]
    euler = Rotation.from_matrix(local_rotations[:, channelled].reshape(-1, 3, 3))
    angles = euler.as_euler("ZXY", degrees=True).reshape(len(roots), -1)
    with streamed(path, encoding="ascii") as handle:
        handle.write("\n".join(lines) + "\n")
        for root, row in zip(roots, angles):
            handle.write(" ".join(f"{v:.6f}" for v in np.concatenate([root, row])) + "\n")


def bvh_name(name: str) -> str:
    """``name`` as one ASCII word: UTF-8 bytes outside ``A-Za-z0-9_.-~`` as ``%XX``."""
    return quote(name, safe="")


def _children(skeleton: Skeleton) -> list[list[int]]:
    children = [[] for _ in skeleton.names]
    for j, parent in enumerate(skeleton.parents):
        if parent >= 0:
            children[parent].append(j)
    return children


def _channelled_joints(skeleton: Skeleton) -> list[int]:
    """Joints written as ROOT/JOINT (all but leaves that are their parent's only child), in the
    depth-first order of the hierarchy, which is the order of their channels in MOTION."""
    children = _children(skeleton)
    order = []

    def visit(j: int) -> None:
        order.append(j)
        for c in children[j]:
            if children[c] or len(children[j]) > 1:
                visit(c)

    visit(0)
    return order


def _hierarchy(skeleton: Skeleton, channelled: list[int]) -> list[str]:
    children = _children(skeleton)
    rest = skeleton.positions
    lines: list[str] = []

    def offset(v) -> str:
        return "OFFSET " + " ".join(f"{x:.6f}" for x in v)

    def end_site(indent: str, v) -> None:
        lines.extend([f"{indent}End Site", f"{indent}{{", f"{indent}  {offset(v)}", f"{indent}}}"])

    def write(j: int, indent: str) -> None:
        parent = skeleton.parents[j]
        if parent < 0:
            lines.extend([f"ROOT {bvh_name(skeleton.names[j])}", "{", f"  {offset([0, 0, 0])}"])
            channels = [*POSITION_CHANNELS, *ROTATION_CHANNELS]
        else:
            lines.extend([f"{indent}JOINT {bvh_name(skeleton.names[j])}", f"{indent}{{"])
            lines.append(f"{indent}  {offset(rest[j] - rest[parent])}")
            channels = list(ROTATION_CHANNELS)
        lines.append(f"{indent}  CHANNELS {len(channels)} {' '.join(channels)}")
        for c in children[j]:
            if c in channelled:
                write(c, indent + "  ")
            else:
                end_site(indent + "  ", rest[c] - rest[j])
        if not children[j]:
            end_site(indent + "  ", _LEAF_TAIL * (rest[j] - rest[parent]))
        lines.append(f"{indent}}}")

    write(0, "")
    return lines


@dataclass(frozen=True)
class BvhMotion:
    """A BVH file read back.

    Attributes:
        names: node names (``%XX`` decoded), hierarchy order; an End Site is named
            ``"<parent> End Site"``.
        parents: ``(N,)`` parent node index, -1 for the root.
        frame_time: seconds per frame.
        positions: ``(T, N, 3)`` world position of every node per frame (file units).
        offsets: ``(N, 3)`` each node's OFFSET from its parent, in the parent's frame (file
            units; the root's from the origin).
        rotations: ``(T, N, 3, 3)`` world rotation of every node per frame (an End Site has its
            parent's): a node's offset and translation turn with its parent's rotation.
    """

    names: list[str]
    parents: np.ndarray
    frame_time: float
    positions: np.ndarray
    offsets: np.ndarray
    rotations: np.ndarray


def read_bvh(path: Path) -> BvhMotion:
    """Read a BVH file and compute its node rotations and positions for every frame."""
    path = Path(path)
    tokens = read_text(path, "motion", CaptureError, "BVH file", encoding="ascii").split()
    try:
        return _parse(tokens)
    except (ValueError, IndexError) as exc:
        raise CaptureError(f"{path}: not a readable BVH file ({exc})") from None


def _parse(tokens: list[str]) -> BvhMotion:
    if tokens[0] != "HIERARCHY":
        raise ValueError("no HIERARCHY")
    names, parents, offsets, channels = [], [], [], []
    stack, pos = [], 1
    while tokens[pos] != "MOTION":
        word = tokens[pos]
        if word in ("ROOT", "JOINT") or (word == "End" and tokens[pos + 1] == "Site"):
            end = word == "End"
            names.append(f"{names[stack[-1]]} End Site" if end else unquote(tokens[pos + 1]))
            parents.append(stack[-1] if stack else -1)
            channels.append([])
            pos += 2
        elif word == "{":
            stack.append(len(names) - 1)
            pos += 1
        elif word == "}":
            stack.pop()
            pos += 1
        elif word == "OFFSET":
            offsets.append([float(v) for v in tokens[pos + 1 : pos + 4]])
            pos += 4
        elif word == "CHANNELS":
            n = int(tokens[pos + 1])
            channels[-1] = tokens[pos + 2 : pos + 2 + n]
            pos += 2 + n
        else:
            raise ValueError(f"unexpected {word!r}")
    if tokens[pos + 1] != "Frames:" or tokens[pos + 3 : pos + 5] != ["Frame", "Time:"]:
        raise ValueError("MOTION needs 'Frames:' and 'Frame Time:'")
    n_frames, frame_time = int(tokens[pos + 2]), float(tokens[pos + 5])
    width = sum(len(c) for c in channels)
    values = np.array(tokens[pos + 6 :], dtype=np.float64)
    if values.size != n_frames * width:
        raise ValueError(f"{values.size} motion values for {n_frames} frames of {width} channels")
    offsets = np.array(offsets, dtype=np.float64).reshape(-1, 3)
    if not all(np.all(np.abs(a) <= MAX_VALUE) for a in (offsets, values)):  # NaN fails too
        raise ValueError(f"an OFFSET or channel value is not a number of size <= {MAX_VALUE:g}")
    rotations, positions = _forward(parents, offsets, channels, values.reshape(n_frames, width))
    return BvhMotion(names, np.array(parents), frame_time, positions, offsets, rotations)


def _forward(
    parents, offsets: np.ndarray, channels, values: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """World rotations ``(T, N, 3, 3)`` and positions ``(T, N, 3)`` of the nodes:
    ``W_j = W_parent [R_j | offset_j + translation_j]``."""
    n_frames = len(values)
    rotation = np.tile(np.eye(3), (n_frames, len(parents), 1, 1))
    position = np.zeros((n_frames, len(parents), 3))
    column = 0
    for j, (parent, names) in enumerate(zip(parents, channels)):
        local_t = np.broadcast_to(offsets[j], (n_frames, 3)).copy()
        local_R = np.tile(np.eye(3), (n_frames, 1, 1))
        for name in names:
            v = values[:, column]
            column += 1
            axis = "XYZ".index(name[0].upper())
            if name[1:].lower() == "position":
                local_t[:, axis] += v
            else:
                turn = Rotation.from_euler("XYZ"[axis], v[:, None], degrees=True)
                local_R = local_R @ turn.as_matrix()
        if parent < 0:
            rotation[:, j], position[:, j] = local_R, local_t
        else:
            rotation[:, j] = rotation[:, parent] @ local_R
            position[:, j] = position[:, parent] + np.einsum(
                "tij,tj->ti", rotation[:, parent], local_t
            )
    return rotation, position
