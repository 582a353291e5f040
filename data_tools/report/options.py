"""What the report shows."""

from __future__ import annotations

from dataclasses import dataclass, field

from checks.numbers import Range, between, check, counts
from data_tools.errors import CaptureError


@dataclass(frozen=True)
class RenderOptions:
    """How meshes are ray cast.

    Attributes:
        size: image width and height in pixels before cropping to the mesh (default 640x640).
        fov: vertical field of view, degrees (default 30).
        ambient: share of the light that does not depend on the surface's slope (default 0.35).
        elevation: degrees above (first view) and below (second view) the plane the cameras
            surround (default 40).
    """

    size: tuple[int, int] = (640, 640)
    fov: float = 30.0
    ambient: float = 0.35
    elevation: float = 40.0

    def __post_init__(self):
        check(
            self,
            CaptureError,
            size=counts(16, 8192),
            fov=Range(0, 180, open_low=True, open_high=True),
            ambient=between(0, 1),
            elevation=between(-90, 90),
        )


@dataclass(frozen=True)
class ReportOptions:
    """What the report shows.

    Attributes:
        frames: frames per kind of frame figure (meshes, skeletons), worst first (default 3).
        skeleton_cameras: cameras per skeleton figure, spread around the rig (default 4).
        overlay_cameras: cameras in the re-projection figure (default 6).
        render: how the meshes are ray cast.
    """

    frames: int = 3
    skeleton_cameras: int = 4
    overlay_cameras: int = 6
    render: RenderOptions = field(default_factory=RenderOptions)

    def __post_init__(self):
        shown = counts(1, 1000)
        check(self, CaptureError, frames=shown, skeleton_cameras=shown, overlay_cameras=shown)
