"""Masks without a background plate: a person-segmentation model (MediaPipe Pose's, the
``pose`` extra), then the same clean-up as background subtraction (:func:`clean_mask`: open,
close, small components dropped, holes filled); across views, :mod:`consistency` removes what
the other cameras do not confirm (a person in the background seen by one camera)."""

from __future__ import annotations

from functools import cache

import numpy as np

from data_tools.detect.mediapipe_models import PersonSegmenter
from data_tools.ingest.masks import MaskOptions, clean_mask

PROBABILITY = 0.5


@cache
def segmenter() -> PersonSegmenter:
    """The model, loaded once (its one-line error when the pose extra is missing)."""
    return PersonSegmenter()


def person_mask(image: np.ndarray, options: MaskOptions | None = None) -> np.ndarray:
    """``(H, W) bool``: where the model puts a person with probability over one half, in an
    ``(H, W, 3) uint8`` RGB image, cleaned up."""
    return clean_mask(segmenter().probability(image) > PROBABILITY, options or MaskOptions())
