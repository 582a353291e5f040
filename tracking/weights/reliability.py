"""Observation reliability rho_p (docs/method.md, Eq. 3) from each observed vertex's ZNCC.

``rho_p(u) = 1 / (1 + exp(-alpha_p (ZNCC(u) - tau_p)))``. ZNCC is dimensionless and already
normalised for image contrast, and the reconstruction gives -1 where fewer than two cameras see
``u``, so fixed defaults serve any scene: ``tau_p = 0.5`` sits halfway between uncorrelated
patches (0) and a perfect match (1), and ``alpha_p = 10`` gives rho_p 0.007 at ZNCC 0, 0.12 at
0.3, 0.88 at 0.7 and 3e-7 for unseen vertices.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.special import expit  # 1 / (1 + exp(-x)), without overflow

from checks.numbers import between, positive, within
from tracking.errors import TrackingError


@dataclass(frozen=True)
class ReliabilityOptions:
    """Parameters of rho_p.

    Attributes:
        alpha: steepness (per unit of ZNCC).
        tau: ZNCC at which rho_p = 0.5.
    """

    alpha: float = 10.0
    tau: float = 0.5

    def __post_init__(self):
        within("alpha_p", self.alpha, positive(1000), TrackingError, "per unit of ZNCC")
        within("tau_p", self.tau, between(-1, 1), TrackingError, "a ZNCC value")

    def rho(self, zncc: np.ndarray) -> np.ndarray:
        """Eq. 3: ``(M,)`` rho_p in (0, 1) for ZNCC values ``(M,)`` in [-1, 1]."""
        return expit(self.alpha * (np.asarray(zncc, dtype=np.float64) - self.tau))
