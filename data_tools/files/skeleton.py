"""``skeleton.json``: ``{"units": "m", "joints": [{"name", "parent", "position"}, ...]}``."""

from __future__ import annotations

import math
from pathlib import Path

from checks.numbers import between, within
from data_tools.errors import CaptureError
from data_tools.files.jsonio import read_json, write_json
from tracking.errors import SkeletonError
from tracking.skeleton import Skeleton

_UNITS = {"m": 1.0, "cm": 0.01, "mm": 0.001}
_PLACES = between(-1e6, 1e6)  # in the file's units: a joint 1000 km away is not a body's


def read_skeleton(path: Path) -> Skeleton:
    """Read and validate a skeleton file; positions are returned in metres."""
    data = read_json(path, "skeleton")
    try:
        return skeleton_from_dict(data)
    except SkeletonError as exc:
        raise CaptureError(f"{path}: {exc}") from None


def skeleton_from_dict(data) -> Skeleton:
    if not isinstance(data, dict) or not isinstance(data.get("joints"), list):
        raise SkeletonError('expected an object with a "joints" list')
    units = data.get("units", "m")
    if not isinstance(units, str) or units not in _UNITS:
        raise SkeletonError(f'unknown "units" {units!r} (use m, cm or mm)')
    joints = data["joints"]
    names, parent_names, positions = [], [], []
    for i, joint in enumerate(joints):
        if not isinstance(joint, dict) or not isinstance(joint.get("name"), str):
            raise SkeletonError(f"joint #{i} needs a string 'name'")
        position = joint.get("position")
        if not (
            isinstance(position, list)
            and len(position) == 3
            and all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in position)
        ):
            raise SkeletonError(f"joint {joint['name']!r} needs a 'position' of 3 numbers")
        if not all(math.isfinite(v) for v in position):
            raise SkeletonError(f"joint {joint['name']!r} has a NaN or infinite position")
        within(f"joint {joint['name']!r} position", tuple(position), _PLACES, SkeletonError, units)
        parent = joint.get("parent")
        if parent is not None and not isinstance(parent, str):
            raise SkeletonError(f"joint {joint['name']!r}: 'parent' must be a joint name or null")
        names.append(joint["name"])
        parent_names.append(parent)
        positions.append([v * _UNITS[units] for v in position])
    _check_tree(names, parent_names)
    index = {name: i for i, name in enumerate(names)}
    parents = [-1 if p is None else index[p] for p in parent_names]
    return Skeleton(tuple(names), parents, positions)


def skeleton_to_dict(skeleton: Skeleton) -> dict:
    joints = [
        {
            "name": name,
            "parent": None if p < 0 else skeleton.names[p],
            "position": [float(v) for v in pos],
        }
        for name, p, pos in zip(skeleton.names, skeleton.parents, skeleton.positions)
    ]
    return {"units": "m", "joints": joints}


def write_skeleton(path: Path, skeleton: Skeleton) -> None:
    write_json(path, skeleton_to_dict(skeleton))


def _check_tree(names: list[str], parents: list[str | None]) -> None:
    """Name the first unknown parent or cycle; Skeleton checks order and the rest."""
    known = set(names)
    for name, parent in zip(names, parents):
        if parent is not None and parent not in known:
            raise SkeletonError(f"joint {name!r} names an unknown parent {parent!r}")
    if len(known) != len(names):
        return  # Skeleton reports the duplicates
    parent_of = dict(zip(names, parents))
    for start in names:
        seen, node = set(), start
        while node is not None:
            if node in seen:
                raise SkeletonError(f"the joints form a cycle through {node!r}: not a tree")
            seen.add(node)
            node = parent_of[node]
