"""How a run is scored: options light enough for `mvcap eval --help` to show their defaults."""

from __future__ import annotations

from dataclasses import dataclass

from checks.numbers import Range, check, counts, within
from data_tools.errors import CaptureError

_DISTANCES = Range(0, 10, open_low=True, open_high=True)


@dataclass(frozen=True)
class SurfaceOptions:
    """How a reconstructed mesh is scored against the true surface.

    Attributes:
        complete_within: a true-surface point counts as reconstructed when the reconstruction
            passes within this distance, metres (default 0.01: the paper's mesh resolution).
        wrong_beyond: a reconstructed vertex counts as wrong (phantom volume, misplaced
            surface) farther than this from the true surface, metres (default 0.02); these are
            the positives that -ZNCC is scored on.
        spacing: spacing of the points sampled on the true surface for completeness, metres
            (default 0.005, well below ``complete_within``).
        seed: seed of that sampling, so that scores repeat exactly.
    """

    complete_within: float = 0.01
    wrong_beyond: float = 0.02
    spacing: float = 0.005
    seed: int = 0

    def __post_init__(self):
        for name in ("complete_within", "wrong_beyond", "spacing"):
            within(name, getattr(self, name), _DISTANCES, CaptureError, "metres, e.g. 0.01")
        check(self, CaptureError, seed=counts(0, 2**32 - 1))
