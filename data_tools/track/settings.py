"""Everything the tracking step is told."""

from __future__ import annotations

from dataclasses import dataclass, field, replace

from data_tools.capture.timing import check_fps
from data_tools.errors import CaptureError
from tracking.model import SkinBoneModel
from tracking.tracker import TrackOptions
from tracking.weights.contact import ContactOptions

BVH_UP = ("y", "z")
BVH_UNITS = ("m", "cm")


@dataclass(frozen=True)
class TrackSettings:
    """The tracking step's options; also the ``[track]`` table of OUT/config.toml.

    Attributes:
        tracker: the tracker's options; their ``contact`` stays ``None`` here, rho_c is set by
            ``alpha_c`` and ``tau_c``, and ``criteria`` ``None`` means the metric's defaults.
        alpha_c: rho_c steepness, 1/m (``None``: 4 / tau_c).
        tau_c: rho_c midpoint, metres (``None``: the model mesh's median edge); see
            :meth:`ContactOptions.derived`.
        fps: frame numbers per second, for the outputs' timing (``None``: the capture's, see
            :attr:`data_tools.capture.load.Capture.fps`); frame ``n`` is at ``n / fps`` seconds.
        bvh_up: the up axis of motion.bvh, ``y`` (Blender's and most BVH tools' default) or ``z``
            (mvcap's world).
        bvh_units: the unit of motion.bvh, ``m`` or ``cm`` (MotionBuilder, Maya).
        glb_zncc: colour motion.glb's mesh by the first frame's ZNCC (else it has no colour).
    """

    tracker: TrackOptions = field(default_factory=TrackOptions)
    alpha_c: float | None = None
    tau_c: float | None = None
    fps: float | None = None
    bvh_up: str = "y"
    bvh_units: str = "m"
    glb_zncc: bool = True

    def __post_init__(self):
        if self.fps is not None:
            check_fps("fps", self.fps)
        if self.bvh_up not in BVH_UP:
            raise CaptureError(f"bvh_up {self.bvh_up!r}: expected one of {', '.join(BVH_UP)}")
        if self.bvh_units not in BVH_UNITS:
            raise CaptureError(
                f"bvh_units {self.bvh_units!r}: expected one of {', '.join(BVH_UNITS)}"
            )
        if self.tracker.contact is not None:
            raise CaptureError("rho_c is set by alpha_c and tau_c, not by tracker.contact")
        # ContactOptions checks alpha_c and tau_c; the edge only fills in a missing tau_c.
        ContactOptions.derived(1.0, alpha=self.alpha_c, tau=self.tau_c)

    def frame_rate(self, capture_fps: float) -> float:
        """Frame numbers per second: ``fps`` where it is given, else the capture's."""
        return capture_fps if self.fps is None else self.fps

    def options_for(self, model: SkinBoneModel) -> TrackOptions:
        """The tracker's options for ``model``, with rho_c derived from its mesh resolution."""
        contact = ContactOptions.derived(model.edge, alpha=self.alpha_c, tau=self.tau_c)
        return replace(self.tracker, contact=contact)
