"""Tracking real human motion: a CMU clip driving the capsule human, observed as a
reconstruction sees it (the hand's side that touches the thigh cut away, a bridge of false
surface in the uncarved gap, noise), from a first frame where the left hand rests on the thigh
(002_06, bending over)."""

from __future__ import annotations

import numpy as np
import pytest

from data_tools.synth.bvh_scene import make_bvh_scene
from data_tools.synth.observe import Degradation, degrade
from tracking.model import build_model
from tracking.observation import Observation
from tracking.skeleton import Skeleton
from tracking.template import TemplateOptions
from tracking.tracker import Tracker, TrackOptions

EDGE = 0.02  # metres


@pytest.fixture(scope="module")
def clip(shared_data):
    """14 frames at 20 fps from 002_06's frame 403, their observations and true joints."""
    scene = make_bvh_scene(
        shared_data / "cmu-mocap" / "002_06.bvh", 403, 445, 3, n_cameras=2, resolution=(32, 24)
    )
    rng = np.random.default_rng(0)
    defects = Degradation(phantom=False, noise=0.1 * EDGE)
    meshes = [
        degrade(scene.body.surface_mesh(pose, EDGE), scene.body, pose, [], [], defects, rng)
        for pose in scene.poses
    ]
    truth = np.stack([scene.body.joints(pose) for pose in scene.poses])
    skeleton = Skeleton(scene.body.skeleton.names, scene.body.skeleton.parents, truth[0])
    return skeleton, meshes, truth


def tracked(clip, model_options: TemplateOptions, method: str = "full") -> np.ndarray:
    """``(T, J)`` joint errors (metres) of a track whose model is built with ``model_options``."""
    skeleton, meshes, truth = clip
    first = meshes[0]
    model = build_model(
        skeleton,
        first.vertices,
        first.normals,
        first.faces,
        first.attributes["zncc"],
        model_options,
    )
    tracker = Tracker(model, TrackOptions(method=method))
    errors = []
    for mesh, true in zip(meshes, truth):
        fitted = tracker.step(Observation(mesh.vertices, mesh.normals, mesh.attributes["zncc"]))
        errors.append(np.linalg.norm(fitted.joints - true, axis=1))
    return np.array(errors)


@pytest.fixture(scope="module")
def fitted(clip) -> np.ndarray:
    return tracked(clip, TemplateOptions())


def test_the_fitted_model_holds_the_arm_that_leaves_the_thigh(clip, fitted):
    """Measured: fitted model 0.17 cm mean, 0.40 cm worst frame, 1.1 cm worst joint; the
    paper's model (every vertex of the first mesh, bridge included) 0.55, 0.82 and 2.2 cm."""
    paper = tracked(clip, TemplateOptions(fit=False))
    assert fitted.mean() < 0.1 * EDGE and fitted.mean(axis=1).max() < 0.25 * EDGE
    assert fitted.max() < 0.7 * EDGE
    assert paper.mean() > 2 * fitted.mean() and paper.max() > 1.5 * fitted.max()


def test_full_is_better_than_icp_on_the_fitted_model(clip, fitted):
    """Measured: icp 0.35 cm mean, 0.63 cm worst frame; full 0.17 and 0.40 cm."""
    icp = tracked(clip, TemplateOptions(), method="icp")
    assert fitted.mean() < 0.6 * icp.mean()
    assert fitted.mean(axis=1).max() < icp.mean(axis=1).max()
