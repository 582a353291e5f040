"""Everything a frame's reconstruction is told: one options object per stage."""

from __future__ import annotations

from dataclasses import dataclass, field

from checks.numbers import check, counts
from recon.errors import ReconError
from recon.graphcut import RefineOptions
from recon.photo_consistency import ZnccOptions
from recon.visibility import VisibilityOptions
from recon.visual_hull import HullOptions


@dataclass(frozen=True)
class ReconOptions:
    """Options of :func:`data_tools.reconstruction.frame.reconstruct_frame`; each stage's own
    options object, documented there; also the ``[recon]`` table of OUT/config.toml.

    Attributes:
        refine: run the photo-consistency refinement after the hull (default True).
        min_cameras: cameras with foreground in their mask that a frame needs, else it is
            skipped; default 2, the fewest that bound the subject in depth (one silhouette is
            an unbounded cone) and that can give a vertex a ZNCC (a pair of views).
    """

    hull: HullOptions = field(default_factory=HullOptions)
    refine: bool = True
    min_cameras: int = 2
    refinement: RefineOptions = field(default_factory=RefineOptions)
    visibility: VisibilityOptions = field(default_factory=VisibilityOptions)
    zncc: ZnccOptions = field(default_factory=ZnccOptions)

    def __post_init__(self):
        check(self, ReconError, min_cameras=counts(2, 10_000))
