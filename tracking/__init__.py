"""mvcap tracking: articulated skin-bone model fitted by weighted bidirectional ICP."""

from tracking.errors import SkeletonError, TrackingError
from tracking.model import SkinBoneModel, build_model
from tracking.observation import Observation
from tracking.pose import Pose, PoseSpace
from tracking.skeleton import Skeleton
from tracking.tracker import METHODS, FrameResult, Tracker, TrackOptions

__all__ = [
    "METHODS",
    "FrameResult",
    "Observation",
    "Pose",
    "PoseSpace",
    "Skeleton",
    "SkeletonError",
    "SkinBoneModel",
    "TrackOptions",
    "Tracker",
    "TrackingError",
    "build_model",
]
