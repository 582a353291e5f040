"""Everything the tracking step is told."""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

from data_tools.errors import CaptureError
from tracking.model import SkinBoneModel
from tracking.tracker import TrackOptions
from tracking.weights.contact import ContactOptions


@dataclass(frozen=True)
class TrackSettings:
    """The tracking step's options; also the ``[track]`` table of OUT/config.toml.

    Attributes:
        tracker: the tracker's options; their ``contact`` stays ``None`` here, rho_c is set by
            ``alpha_c`` and ``tau_c``, and ``criteria`` ``None`` means the metric's defaults.
        alpha_c: rho_c steepness, 1/m (``None``: 4 / tau_c).
        tau_c: rho_c midpoint, metres (``None``: the model mesh's median edge); see
            :meth:`ContactOptions.derived`.
        fps: frame rate written to motion.bvh (default 25).
    """

    tracker: TrackOptions = field(default_factory=TrackOptions)
    alpha_c: float | None = None
    tau_c: float | None = None
    fps: float = 25.0

    def __post_init__(self):
        if not 0 < self.fps < math.inf:
            raise CaptureError(f"fps {self.fps}: must be positive")
        if self.tracker.contact is not None:
            raise CaptureError("rho_c is set by alpha_c and tau_c, not by tracker.contact")
        # ContactOptions checks alpha_c and tau_c; the edge only fills in a missing tau_c.
        ContactOptions.derived(1.0, alpha=self.alpha_c, tau=self.tau_c)

    def options_for(self, model: SkinBoneModel) -> TrackOptions:
        """The tracker's options for ``model``, with rho_c derived from its mesh resolution."""
        contact = ContactOptions.derived(model.edge, alpha=self.alpha_c, tau=self.tau_c)
        return replace(self.tracker, contact=contact)
