"""mvcap tracking: articulated skin-bone model fitted by weighted bidirectional ICP."""

from tracking.errors import SkeletonError, TrackingError
from tracking.skeleton import Skeleton

__all__ = ["Skeleton", "SkeletonError", "TrackingError"]
