"""A lost limb found again (issue 26): the capsule humanoid whose left arm jumps between two
frames further than the fit's basin reaches, tracked with and without the re-seat."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from data_tools.synth.body import Pose as BodyPose
from data_tools.synth.humanoid import make_humanoid
from data_tools.track.outputs import track_record
from tracking.model import build_model
from tracking.observation import Observation
from tracking.pose import Pose, PoseSpace
from tracking.reseat import ReseatOptions, limbs
from tracking.skeleton import Skeleton
from tracking.template import TemplateOptions
from tracking.tracker import Tracker, TrackOptions

EDGE = 0.03


@pytest.fixture(scope="module")
def human():
    scene = make_humanoid(n_cameras=2, resolution=(32, 24))
    body, reference = scene.body, scene.poses[0]
    skeleton = Skeleton(body.skeleton.names, body.skeleton.parents, body.joints(reference))
    mesh = body.surface_mesh(reference, EDGE)
    model = build_model(
        skeleton, mesh.vertices, mesh.normals, mesh.faces, None, TemplateOptions(fit=False)
    )

    def observed(pose: Pose) -> tuple[Observation, np.ndarray]:
        """The body's surface at ``pose`` (another edge than the model's) and its joints."""
        posed = BodyPose(pose.root, np.einsum("jab,jbc->jac", pose.rotations, reference.rotations))
        surface = body.surface_mesh(posed, EDGE * 0.9)
        zncc = np.full(surface.n_vertices, 0.9)
        return Observation(surface.vertices, surface.normals, zncc), body.joints(posed)

    return model, PoseSpace(skeleton), observed


def _arm_turned(space: PoseSpace, degrees: float, axis) -> Pose:
    """The rest pose with the left arm turned at the shoulder by ``degrees`` about ``axis``
    (world)."""
    rest = space.rest()
    turn = Rotation.from_rotvec(np.radians(degrees) * np.asarray(axis, float)).as_matrix()
    rotations = rest.rotations.copy()
    for name in ("l_shoulder", "l_elbow", "l_hand"):
        rotations[space.skeleton.index(name)] = turn
    return Pose(rest.root, rotations)


def test_the_limbs_are_the_chains_below_a_branching_joint(human, apart):
    _, space, _ = human
    names = space.skeleton.names
    found = {
        names[limb.joint]: [names[j] for j in space.skeleton.bones[limb.bones, 1]]
        for limb in limbs(space.skeleton)
    }
    assert found == {
        "neck": ["head"],
        "l_shoulder": ["l_elbow", "l_hand"],
        "r_shoulder": ["r_elbow", "r_hand"],
        "l_hip": ["l_knee", "l_ankle"],
        "r_hip": ["r_knee", "r_ankle"],
    }
    assert limbs(apart.space.skeleton) == []  # paper-cg's chain of three arms has none


@pytest.mark.parametrize(
    ("degrees", "axis"),
    [(-90, (0, 1, 0)), (90, (1, 0, 0))],
    ids=["raised sideways", "raised backwards"],
)
def test_an_arm_that_jumped_is_lost_and_found_again(human, degrees, axis):
    """Without the re-seat the fit keeps the arm by the side, the hand 0.6-1.2 m from the
    truth; with it the hand is within a centimetre, and track.json says which frame and limb."""
    model, space, observed = human
    first, _ = observed(space.rest())
    jumped, truth = observed(_arm_turned(space, degrees, axis))
    hand = space.skeleton.index("l_hand")
    errors = {}
    for enabled in (False, True):
        tracker = Tracker(model, TrackOptions(method="icp", reseat=ReseatOptions(enabled=enabled)))
        tracker.step(first)
        fitted = tracker.step(jumped)
        errors[enabled] = np.linalg.norm(fitted.joints - truth, axis=1)
    assert errors[False][hand] > 0.5
    assert errors[True].max() < 0.01
    assert "l_shoulder" in fitted.lost and fitted.reseated is not None
    record = track_record(tracker, ["000000", "000001"], tracker.results)
    assert record["reseated"] == [{"frame": "000001", "limb": fitted.reseated}]
    assert "l_shoulder" in record["frames"][1]["lost_limbs"]


def test_small_motion_loses_no_limb(human):
    """An arm moving 10 degrees a frame is followed by the fit alone: nothing is lost, and
    the re-seat costs no fit."""
    model, space, observed = human
    tracker = Tracker(model, TrackOptions(method="icp"))
    for degrees in range(0, 50, 10):
        observation, truth = observed(_arm_turned(space, -degrees, (0, 1, 0)))
        fitted = tracker.step(observation)
        assert fitted.lost == () and fitted.reseated is None
        assert np.linalg.norm(fitted.joints - truth, axis=1).max() < 0.01


def test_reseat_options_are_checked():
    with pytest.raises(Exception, match="lost"):
        ReseatOptions(lost=0.5)
