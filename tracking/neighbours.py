"""Nearest-neighbour search: Open3D KD-trees queried in batches."""

from __future__ import annotations

from typing import Protocol

import numpy as np


class NeighbourIndex(Protocol):
    """A fixed point set that answers nearest-point queries."""

    def nearest(self, queries: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """For queries ``(Q, 3)``: index ``(Q,) int64`` of the nearest point, distance ``(Q,)``."""


class KnnIndex:
    """A KD-tree over points ``(N, 3) float64`` (``open3d.core.nns``), searched in one batch."""

    def __init__(self, points: np.ndarray):
        import open3d as o3d  # here, not at import: Open3D takes a second to load

        self._nns = o3d.core.nns.NearestNeighborSearch(
            o3d.core.Tensor(np.ascontiguousarray(points, dtype=np.float64))
        )
        self._nns.knn_index()

    def nearest(self, queries: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        if len(queries) == 0:
            return np.zeros(0, dtype=np.int64), np.zeros(0)
        import open3d as o3d

        index, squared = self._nns.knn_search(
            o3d.core.Tensor(np.ascontiguousarray(queries, dtype=np.float64)), 1
        )
        return index.numpy()[:, 0], np.sqrt(squared.numpy()[:, 0])
