"""What every energy term provides to the solver."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import numpy as np

from tracking.pose import Pose


@dataclass(frozen=True)
class NormalEquations:
    """A term linearised at a pose: ``E(delta) ~ energy + 2 g.delta + delta^T H delta``.

    Attributes:
        energy: the term's value at the pose.
        H: ``(n, n) float64`` ``J^T W J``; ``g``: ``(n,) float64`` ``J^T W r``.
    """

    energy: float
    H: np.ndarray
    g: np.ndarray

    def __add__(self, other: NormalEquations) -> NormalEquations:
        return NormalEquations(self.energy + other.energy, self.H + other.H, self.g + other.g)


class Term(Protocol):
    """A weighted sum of squared residuals of the pose."""

    def refresh(self, pose: Pose) -> None:
        """Re-find, at ``pose``, what the solver holds fixed: correspondences, weights."""

    def energy(self, pose: Pose) -> float:
        """The term at ``pose`` with the correspondences and weights of the last refresh."""

    def linearize(self, pose: Pose) -> NormalEquations:
        """Gauss-Newton normal equations at ``pose`` (same fixed correspondences)."""
