"""What the report shows."""

from __future__ import annotations

from dataclasses import dataclass, field

from data_tools.report.zncc_meshes import RenderOptions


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
