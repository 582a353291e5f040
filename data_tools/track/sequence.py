"""The tracking step over a sequence of meshes: the model from the first, then each frame in
turn (weighted bidirectional ICP, Levenberg-Marquardt; see docs/tracking.md), each later mesh
without its parts away from the body at the previous frame (phantom volumes)."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

from data_tools.track.fit import check_fit
from data_tools.track.keypoints import TrackedKeypoints
from data_tools.track.observations import (
    load_mesh,
    model_from_mesh,
    near_the_subject,
    observation_from_mesh,
    read_mesh,
    without_surroundings,
)
from data_tools.track.settings import TrackSettings
from tracking.skeleton import Skeleton
from tracking.solver import FitResult
from tracking.tracker import TrackedFrame, Tracker


def track_sequence(
    skeleton: Skeleton,
    folder: Path,
    frames: list[str],
    settings: TrackSettings,
    on_frame: Callable[[str, TrackedFrame], None] = lambda frame, fit: None,
    on_fit: Callable[[FitResult], None] = lambda result: None,
    keypoints: TrackedKeypoints | None = None,
) -> Tracker:
    """Track ``folder/<frame>.ply`` for each of ``frames``, the model built from the first,
    and the frames' ``keypoints`` where there are any.

    Args:
        skeleton: the skeleton at the first frame.
        on_frame: called after each frame (progress); ``on_fit``: after each solver level.

    Returns:
        The tracker, holding the model and one result per frame.
    """
    first = Path(folder) / f"{frames[0]}.ply"
    mesh = read_mesh(first)
    check_fit(skeleton, mesh, first)
    model = model_from_mesh(skeleton, mesh, settings.tracker.model)
    markers, views = (None, None) if keypoints is None else (keypoints.markers, keypoints.views)
    tracker = Tracker(model, settings.options_for(model), markers=markers, views=views)
    tracker.on_fit = on_fit
    for frame in frames:
        path = folder / f"{frame}.ply"
        observed, reason = load_mesh(path)
        if observed is not None and tracker.results:
            observed = near_the_subject(observed, model, tracker.results[-1].pose, tracker.space)
        observation = None
        if observed is not None:
            observation = observation_from_mesh(observed, path, tracker.options)
            observation = without_surroundings(observation, model)
        detected = None if keypoints is None else keypoints.frames.get(frame)
        fitted = tracker.step(observation, detected) if observation else tracker.carry(reason)
        on_frame(frame, fitted)
    return tracker
