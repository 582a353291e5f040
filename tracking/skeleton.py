"""The joint tree of an articulated subject: names, parents and rest positions."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from tracking.errors import SkeletonError


@dataclass(frozen=True, eq=False)
class Skeleton:
    """A tree of joints listed parents first; each non-root joint and its parent form a bone.

    Attributes:
        names: ``J`` distinct joint names.
        parents: ``(J,) int64`` index of each joint's parent, ``-1`` for the single root.
        positions: ``(J, 3) float64`` joint positions in the reference frame, metres.
    """

    names: tuple[str, ...]
    parents: np.ndarray
    positions: np.ndarray

    def __post_init__(self):
        names = tuple(self.names)
        parents = np.asarray(self.parents, dtype=np.int64).ravel()
        positions = np.asarray(self.positions, dtype=np.float64)
        _validate(names, parents, positions)
        parents.setflags(write=False)
        positions.setflags(write=False)
        object.__setattr__(self, "names", names)
        object.__setattr__(self, "parents", parents)
        object.__setattr__(self, "positions", positions)

    @property
    def n_joints(self) -> int:
        return len(self.names)

    @property
    def bones(self) -> np.ndarray:
        """``(B, 2) int64`` ``(parent, child)`` joint indices, one per non-root joint, in order."""
        children = np.flatnonzero(self.parents >= 0)
        return np.stack([self.parents[children], children], axis=1)

    @property
    def bone_names(self) -> list[str]:
        """Each bone named after its child joint."""
        return [self.names[child] for _, child in self.bones]

    @property
    def lengths(self) -> np.ndarray:
        """``(B,) float64`` bone lengths, metres, in :attr:`bones` order."""
        bones = self.bones
        return np.linalg.norm(self.positions[bones[:, 1]] - self.positions[bones[:, 0]], axis=1)

    @property
    def stature(self) -> float:
        """The longest path between two joints along the bones, metres: a size that does not
        change with the pose (a seated person is as long as a standing one)."""
        neighbours = {j: [] for j in range(self.n_joints)}
        for (parent, child), length in zip(self.bones, self.lengths):
            neighbours[parent].append((child, float(length)))
            neighbours[child].append((parent, float(length)))

        def farthest(source: int) -> tuple[int, float]:
            distance, todo = {source: 0.0}, [source]
            while todo:
                joint = todo.pop()
                for other, length in neighbours[joint]:
                    if other not in distance:
                        distance[other] = distance[joint] + length
                        todo.append(other)
            end = max(distance, key=distance.get)
            return end, distance[end]

        # In a tree the joint farthest from any joint ends a longest path.
        return farthest(farthest(0)[0])[1]

    def with_lengths(self, lengths: np.ndarray) -> Skeleton:
        """The skeleton with each bone ``(B,)`` metres long, along its own direction (the root
        stays, each joint is moved with its parent)."""
        positions = self.positions.copy()
        for (parent, child), length in zip(self.bones, np.asarray(lengths, dtype=np.float64)):
            bone = self.positions[child] - self.positions[parent]
            positions[child] = positions[parent] + bone * (length / np.linalg.norm(bone))
        return Skeleton(self.names, self.parents, positions)

    def index(self, name: str) -> int:
        try:
            return self.names.index(name)
        except ValueError:
            raise SkeletonError(f"no joint named {name!r}") from None


def _validate(names: tuple[str, ...], parents: np.ndarray, positions: np.ndarray) -> None:
    n = len(names)
    if n == 0:
        raise SkeletonError("the skeleton has no joints")
    if parents.shape != (n,) or positions.shape != (n, 3):
        raise SkeletonError(f"{n} joint names need {n} parents and {n} positions of 3 values")
    if not all(isinstance(name, str) and name for name in names):
        raise SkeletonError("every joint needs a non-empty name")
    duplicates = sorted({name for name in names if names.count(name) > 1})
    if duplicates:
        raise SkeletonError(f"duplicate joint names: {', '.join(duplicates)}")
    roots = np.flatnonzero(parents < 0)
    if roots.size != 1 or roots[0] != 0:
        raise SkeletonError("exactly one root joint, listed first, must have no parent")
    late = np.flatnonzero(parents >= np.arange(n))
    if late.size:
        j = late[0]
        raise SkeletonError(
            f"joint {names[j]!r} has parent index {parents[j]} not listed before it "
            "(joints must be listed parents first, with no cycles)"
        )
    if not np.isfinite(positions).all():
        bad = names[int(np.flatnonzero(~np.isfinite(positions).all(axis=1))[0])]
        raise SkeletonError(f"joint {bad!r} has a NaN or infinite position")
    lengths = np.linalg.norm(positions[1:] - positions[parents[1:]], axis=1)
    if np.any(lengths < 1e-6):
        bad = names[1 + int(np.argmin(lengths))]
        raise SkeletonError(f"joint {bad!r} sits on its parent: bones need a length > 0")
