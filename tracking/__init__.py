"""mvcap tracking: articulated skin-bone model fitted by weighted bidirectional ICP."""

from tracking.errors import SkeletonError, TrackingError
from tracking.model import SkinBoneModel, build_model
from tracking.observation import Observation
from tracking.pose import Pose, PoseSpace
from tracking.skeleton import Skeleton
from tracking.tracker import METHODS, TrackedFrame, Tracker, TrackOptions

__all__ = [
    "METHODS",
    "Observation",
    "Pose",
    "PoseSpace",
    "Skeleton",
    "SkeletonError",
    "SkinBoneModel",
    "TrackOptions",
    "TrackedFrame",
    "Tracker",
    "TrackingError",
    "build_model",
]
