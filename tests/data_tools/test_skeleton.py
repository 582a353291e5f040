"""`mvcap skeleton`'s parts: the hull fit of the human template on a synthetic frame with
known joints, the body fit to the silhouettes' rims (joints onto the medial axis, also where
three views leave the hull loose), the surroundings left out of the model, and the detector
paths (skipped, with what to install, without the pose extra)."""

from __future__ import annotations

import sys
from dataclasses import replace

import cv2
import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from data_tools.detect.landmarks import joint_weights, joints_from_landmarks, spine_shares
from data_tools.detect.mediapipe_models import (
    INSTALL,
    mediapipe_available,
    require_mediapipe,
    unturned,
)
from data_tools.errors import CaptureError
from data_tools.skeleton.arm_check import (
    LOOSE_HULL,
    hull_looseness,
    hull_to_body,
    is_loose,
    refit_arms,
)
from data_tools.skeleton.hull_fit import fit_template
from data_tools.skeleton.refine import ROUNDS, refined
from data_tools.skeleton.rims import rim_rays
from data_tools.skeleton.starts import (
    limb_positions,
    torso_frame,
    torso_twist,
    untwisted,
    with_limbs,
)
from data_tools.synth.body import Pose as BodyPose
from data_tools.synth.humanoid import make_humanoid
from data_tools.synth.render import BodyRenderer, Lighting
from recon.mesh import Mesh
from recon.visual_hull import HullOptions, visual_hull
from tracking.body_fit import fit_body_to_rims, rim_cost
from tracking.capsules import line_segment_distances
from tracking.human import human_template
from tracking.model import build_model
from tracking.pose import Pose, PoseSpace
from tracking.skeleton import Skeleton

EDGE = 0.02
NO_POSE = pytest.mark.skipif(not mediapipe_available(), reason=f"no MediaPipe: {INSTALL}")


@pytest.fixture(scope="module")
def scene():
    return make_humanoid(n_cameras=2, resolution=(32, 24))


def frame(scene, t: int) -> tuple[Skeleton, Mesh]:
    """The humanoid's true joints and its surface at frame ``t``."""
    pose, skeleton = scene.poses[t], scene.body.skeleton
    truth = Skeleton(skeleton.names, skeleton.parents, scene.body.joints(pose))
    return truth, scene.body.surface_mesh(pose, EDGE)


@pytest.fixture(scope="module")
def human(scene):
    return frame(scene, 0)


def turned(mesh: Mesh, truth: Skeleton, degrees: float, shift) -> tuple[Mesh, Skeleton]:
    """The frame turned about +Z and moved: the fit must find the heading."""
    a = np.deg2rad(degrees)
    R = np.array([[np.cos(a), -np.sin(a), 0], [np.sin(a), np.cos(a), 0], [0, 0, 1]])
    moved = Mesh(mesh.vertices @ R.T + shift, mesh.faces, mesh.normals @ R.T)
    joints = truth.positions @ R.T + shift
    return moved, Skeleton(truth.names, truth.parents, joints)


def test_the_hull_fit_finds_a_turned_and_moved_human(scene):
    """Frame 6: arms held forward, knees bent 22 degrees, so its front differs from its back
    (the A-pose of frame 0 is the same capsule surface turned by 180 degrees with left and
    right exchanged, which no fit to the surface alone can tell apart; docs/skeleton.md)."""
    truth, mesh = frame(scene, 6)
    mesh, truth = turned(mesh, truth, 110.0, [0.7, -0.4, 0.0])
    template, radii = human_template(1.6)  # the wrong height: scaled to the hull's
    fit = fit_template(template, radii, mesh, np.array([0.0, 0.0, 1.0]))
    error = np.linalg.norm(fit.skeleton.positions - truth.positions, axis=1)
    assert error.mean() < 0.02, error.round(3)
    assert facing_deg(fit.skeleton) == pytest.approx(facing_deg(truth), abs=10.0)


def facing_deg(skeleton: Skeleton) -> float:
    """Where the hips face about +Z (degrees): their left-to-right line turned by 90."""
    at = dict(zip(skeleton.names, skeleton.positions))
    across = at["l_hip"] - at["r_hip"]
    return float(np.degrees(np.arctan2(across[1], across[0])))


def test_a_torso_turned_half_round_is_turned_back_either_way():
    """The upper body turned 160 degrees against the hips: the twist is measured, and of the
    two untwisted starts one is the template itself, the other the template turned round."""
    template, _ = human_template()
    space = PoseSpace(template)
    rest = Pose(template.positions[0].copy(), np.tile(np.eye(3), (template.n_joints, 1, 1)))
    upper = [template.index(n) for n in ("chest", "neck", "head") + LIMB_UPPER]
    rotations = rest.rotations.copy()
    rotations[upper] = Rotation.from_rotvec([0.0, 0.0, np.deg2rad(160.0)]).as_matrix()
    twisted = Pose(rest.root, rotations)
    trunk, angle = torso_twist(limb_positions(space, twisted))
    assert np.allclose(trunk, [0.0, 0.0, 1.0]) and np.degrees(angle) == pytest.approx(160.0)
    upper_back, lower_round = untwisted(space, twisted)
    assert np.allclose(space.joints(upper_back), template.positions, atol=1e-9)
    for pose in (upper_back, lower_round):
        assert abs(torso_twist(limb_positions(space, pose))[1]) < 1e-9
    round_ = Rotation.from_rotvec([0.0, 0.0, np.deg2rad(160.0)]).as_matrix()
    turned = (template.positions - template.positions[0]) @ round_.T + template.positions[0]
    assert np.allclose(space.joints(lower_round), turned, atol=1e-9)


LIMB_UPPER = tuple(f"{s}_{j}" for s in "lr" for j in ("shoulder", "elbow", "hand"))


@pytest.fixture(scope="module")
def seen():
    """The humanoid's frame 0 in 8 cameras at 320x240: truth, cameras and masks."""
    scene = make_humanoid(n_cameras=8, resolution=(320, 240))
    pose, body = scene.poses[0], scene.body
    truth = Skeleton(body.skeleton.names, body.skeleton.parents, body.joints(pose))
    views = BodyRenderer(body).render(pose, scene.cameras, Lighting(), np.random.default_rng(0))
    return truth, list(scene.cameras), [mask for _, mask in views]


def body_fit_errors(truth, cameras, masks):
    """Joint errors (metres) of a start 3 cm off, and of the rim fit from it; the radii."""
    start = Skeleton(
        truth.names,
        truth.parents,
        truth.positions + np.random.default_rng(0).normal(0, 0.03, (16, 3)),
    )
    _, radii = human_template()
    rays = rim_rays(cameras, masks, truth.positions.mean(axis=0), EDGE)
    fitted, fitted_radii = fit_body_to_rims(start, radii * 1.3, *rays, EDGE)
    before = np.linalg.norm(start.positions - truth.positions, axis=1)
    return before, np.linalg.norm(fitted.positions - truth.positions, axis=1), fitted_radii


def test_the_hull_fit_finds_a_seated_human_at_its_size(scene):
    """Seated, the body is 0.7 of its standing height: a template scaled to the hull's height
    standing would be 30 % too small (the seated start is scaled in its own pose)."""
    body = scene.body
    space = PoseSpace(body.skeleton)
    rest = Pose(np.zeros(3), np.tile(np.eye(3), (body.skeleton.n_joints, 1, 1)))
    seated = with_limbs(space, rest, {"l_leg": ((0.1, -0.97, -0.2), (0.05, 0.2, -0.98))})
    turn = Rotation.from_rotvec([0.0, 0.0, np.deg2rad(30.0)]).as_matrix()
    pose = BodyPose(np.array([0.3, 0.2, 0.6]), turn @ seated.rotations)
    truth = Skeleton(body.skeleton.names, body.skeleton.parents, body.joints(pose))
    template, radii = human_template(1.6)
    fit = fit_template(template, radii, body.surface_mesh(pose, EDGE), np.array([0.0, 0.0, 1.0]))
    error = np.linalg.norm(fit.skeleton.positions - truth.positions, axis=1)
    assert "seated" in fit.start and error.mean() < 0.03, (fit.start, error.round(3))


def test_the_body_fit_moves_joints_onto_the_medial_axis(seen):
    truth, cameras, masks = seen
    before, after, fitted_radii = body_fit_errors(truth, cameras, masks)
    assert after.mean() < 0.7 * before.mean(), (before.mean(), after.mean())
    _, radii = human_template()
    limbs = [4, 5, 7, 8, 10, 11, 13, 14]  # forearms, upper arms, thighs, shins: seen whole
    pixel = 4.5 / cameras[0].focal  # metres per pixel at the subject, 4.5 m away (1 cm)
    assert np.abs(fitted_radii - radii)[limbs].max() < 1.5 * pixel


def test_the_rim_cost_tells_a_wrong_arm_from_the_right_one(seen):
    """The true body explains its silhouettes' outlines; with the left arm swung forward by
    50 degrees the rays of the real arm touch no capsule, also after the rim fit from it."""
    truth, cameras, masks = seen
    _, radii = human_template()
    rays = rim_rays(cameras, masks, truth.positions.mean(axis=0), EDGE)
    turn = Rotation.from_rotvec([np.deg2rad(50.0), 0.0, 0.0])
    wrong = truth.positions.copy()
    shoulder = truth.names.index("l_shoulder")
    for joint in ("l_elbow", "l_hand"):
        j = truth.names.index(joint)
        wrong[j] = truth.positions[shoulder] + turn.apply(
            truth.positions[j] - truth.positions[shoulder]
        )
    wrong_arm = Skeleton(truth.names, truth.parents, wrong)
    right = rim_cost(truth, radii, *rays, EDGE)
    assert right < 0.6 * rim_cost(wrong_arm, radii, *rays, EDGE), right
    refitted = fit_body_to_rims(wrong_arm, radii, *rays, EDGE)
    assert right < 0.8 * rim_cost(*refitted, *rays, EDGE), (right, rim_cost(*refitted, *rays, EDGE))


def arm_held_forward(truth: Skeleton) -> Skeleton:
    """``truth`` with its left arm held straight out in front instead."""
    wrong = truth.positions.copy()
    shoulder = truth.positions[truth.names.index("l_shoulder")]
    for joint, reach in (("l_elbow", 0.28), ("l_hand", 0.52)):
        wrong[truth.names.index(joint)] = shoulder + [0.0, -reach, 0.0]
    return Skeleton(truth.names, truth.parents, wrong)


def test_an_arm_the_detector_got_wrong_is_found_again_on_the_hull(seen):
    """The true skeleton with its left arm held straight out in front (a wrong elbow and hand,
    as two views that agree on a wrong wrist give): the arm starts find the arm held out to the
    side again; the right arm, already right, stays where it was (an arm start may find it
    again a millimetre or two off, where the fit it started from stopped at an ICP cycle)."""
    truth, cameras, masks = seen
    _, radii = human_template()
    hull = visual_hull(cameras, masks, HullOptions()).mesh
    rays = rim_rays(cameras, masks, truth.positions.mean(axis=0), EDGE)
    wrong_arm = arm_held_forward(truth)
    wrong = wrong_arm.positions
    refit, taken = refit_arms(wrong_arm, radii, hull, np.array([0.0, 0.0, 1.0]), rays)
    left = [truth.names.index(j) for j in ("l_elbow", "l_hand")]
    right = [truth.names.index(j) for j in ("r_elbow", "r_hand")]
    others = np.setdiff1d(np.arange(16), left + right)
    assert "l" in {t.split()[0] for t in taken}, taken
    assert np.array_equal(refit.positions[others], wrong[others])
    # the right arm found again where it was, if at all (measured 0.13, 0.23 cm)
    assert np.linalg.norm(refit.positions[right] - wrong[right], axis=1).max() < 0.005
    fitted, _ = fit_body_to_rims(refit, radii, *rays, EDGE)  # as `mvcap skeleton` goes on
    error = np.linalg.norm(fitted.positions - truth.positions, axis=1)
    assert error[left].max() < 0.012, error[left].round(4)  # measured 0.55 cm, 0.20 cm


def template_like(truth: Skeleton) -> Skeleton:
    """``truth`` as a template of other proportions fitted to its hull leaves it: the legs a
    sixth shorter, the upper torso a sixth longer and the head folded back into it."""
    at = {name: i for i, name in enumerate(truth.names)}
    joints = truth.positions.copy()
    chest, neck, head = (joints[at[n]] for n in ("chest", "neck", "head"))
    joints[at["neck"]] = chest + 1.17 * (neck - chest)
    joints[at["head"]] = joints[at["neck"]] - 0.8 * np.linalg.norm(head - neck) * (
        (neck - chest) / np.linalg.norm(neck - chest)
    )
    for side in "lr":
        hip, knee, ankle = (at[f"{side}_{j}"] for j in ("hip", "knee", "ankle"))
        joints[knee] = joints[hip] + 0.83 * (truth.positions[knee] - truth.positions[hip])
        joints[ankle] = joints[knee] + 0.83 * (truth.positions[ankle] - truth.positions[knee])
    return Skeleton(truth.names, truth.parents, joints)


def test_pose_and_proportions_found_in_turn_unfold_the_head(seen):
    """A template's proportions hold a hull fit off (docs/skeleton.md: the head folded into a
    torso too long for the subject, which the rims accept); tracked onto the hull and fitted
    to the rims in turn, the skeleton takes the subject's, the head set in line first."""
    truth, cameras, masks = seen
    _, radii = human_template()
    hull = visual_hull(cameras, masks, HullOptions()).mesh
    hull = hull if hull.normals is not None else hull.with_vertex_normals()
    rays = rim_rays(cameras, masks, truth.positions.mean(axis=0), EDGE)
    start, start_radii = fit_body_to_rims(template_like(truth), radii, *rays, EDGE)
    before = np.linalg.norm(start.positions - truth.positions, axis=1)
    result = refined(start, start_radii, hull, np.array([0.0, 0.0, 1.0]), rays, EDGE)
    after = np.linalg.norm(result.skeleton.positions - truth.positions, axis=1)
    head = truth.names.index("head")
    assert before[head] > 0.1 and result.head_in_line[:1] == [1], (before.round(3), result)
    # measured: 2.3 cm mean, the head 14.7 cm, before; 0.36 cm mean, 1.2 the worst, after
    assert after.mean() < 0.3 * before.mean() and after.max() < 0.04, after.round(3)
    assert 1 <= result.rounds <= ROUNDS and len(result.rms_m) == result.rounds


def test_arm_starts_follow_a_bent_torso():
    """Arm starts are written for the upright template: a torso bent forward by 80 degrees
    turns them with it (on a crouch the arm check would else look for arms below the hips)."""
    template, _ = human_template()
    assert np.allclose(torso_frame(template), np.eye(3), atol=1e-9)
    bend = Rotation.from_rotvec([np.deg2rad(80.0), 0.0, 0.0]).as_matrix()
    chest = template.positions[template.index("chest")]
    upper = [template.index(n) for n in ("neck", "head") + LIMB_UPPER]
    joints = template.positions.copy()
    joints[upper] = (joints[upper] - chest) @ bend.T + chest
    bent = Skeleton(template.names, template.parents, joints)
    assert np.allclose(torso_frame(bent), bend, atol=1e-9)


def test_a_hull_from_loose_masks_is_told_from_a_tight_one(seen):
    """The arms are checked on the hull only where it is tight (docs/skeleton.md): 8 views of
    the body, and the same masks 7 pixels too wide all round (a loose segmentation)."""
    truth, cameras, masks = seen
    _, radii = human_template()
    loose = [cv2.dilate(m.astype(np.uint8), np.ones((15, 15), np.uint8)) > 0 for m in masks]
    tight_ratio, loose_ratio = (
        hull_to_body(visual_hull(cameras, m, HullOptions()).mesh, truth, radii)
        for m in (masks, loose)
    )
    assert 1.0 < tight_ratio < 1.25 and loose_ratio > 2 * LOOSE_HULL  # measured 1.11, 4.91


def test_thin_parts_metres_from_the_body_make_a_hull_loose(seen):
    """Two views facing each other leave the cones of the limbs crossing again metres away,
    in parts too thin to count in the volume: a tight hull with two thin slabs 2 m to either
    side (a fifth of its vertices between them) stays under ``LOOSE_HULL`` by volume and is
    loose by the share of its surface away from the body."""
    import open3d as o3d

    truth, cameras, masks = seen
    _, radii = human_template()
    hull = visual_hull(cameras, masks, HullOptions()).mesh
    slab = o3d.geometry.TriangleMesh.create_box(0.01, 0.3, 1.2).subdivide_midpoint(3)
    slab_vertices = np.asarray(slab.vertices) - [0.005, 0.15, 0.0]
    vertices, faces = [hull.vertices], [hull.faces]
    for side in (-2.0, 2.0):
        faces.append(np.asarray(slab.triangles) + sum(len(v) for v in vertices))
        vertices.append(slab_vertices + [side + truth.positions[0, 0], truth.positions[0, 1], 0])
    phantom = Mesh(np.vstack(vertices), np.vstack(faces))
    assert not is_loose(hull_looseness(hull, truth, radii))
    looseness = hull_looseness(phantom, truth, radii)
    assert looseness["hull_to_body"] < LOOSE_HULL and looseness["hull_away_from_body"] > 0.15
    assert is_loose(looseness), looseness


def test_the_hull_to_body_ratio_holds_on_a_coarser_grid(seen, monkeypatch):
    """A fine hull of a large subject counts the body on a grid of at most ``_GRID_POINTS``:
    the ratio at 10 000 points (a 4.1 cm step here, against 1.6 cm) is the same within 5 %
    (measured 1.103 and 1.102)."""
    from data_tools.skeleton import arm_check

    truth, cameras, masks = seen
    _, radii = human_template()
    hull = visual_hull(cameras, masks, HullOptions()).mesh
    fine = hull_to_body(hull, truth, radii)
    monkeypatch.setattr(arm_check, "_GRID_POINTS", 10_000)
    assert hull_to_body(hull, truth, radii) == pytest.approx(fine, rel=0.05)


def test_three_views_loose_hull_the_rims_still_hold_the_body(seen):
    """Three cameras: the visual hull is fatter than the body (its corners are where no
    camera sees an edge), the rays through the silhouettes' outlines still touch the body."""
    truth, cameras, masks = seen
    three = [0, 3, 5]
    hull = visual_hull([cameras[i] for i in three], [masks[i] for i in three], HullOptions())
    eight = visual_hull(cameras, masks, HullOptions())
    assert hull.mesh.volume() > 1.15 * eight.mesh.volume()  # measured 1.20
    before, after, _ = body_fit_errors(
        truth, [cameras[i] for i in three], [masks[i] for i in three]
    )
    assert after.mean() < 0.8 * before.mean(), (before.mean(), after.mean())


def test_held_joints_stay_and_four_views_outlines_place_a_bent_chest():
    """A chest 7 cm in front of the line from the pelvis to the neck (the CMU rigs put theirs
    2-9 cm off it) and a start with it on that line, as the template's shares between the
    detector's hips and shoulders put it: with every other joint but the neck held, four
    views' rims move the chest onto the torso's bend and the held joints stay."""
    scene = make_humanoid(n_cameras=8, resolution=(320, 240))
    rest = scene.body.skeleton
    chest, neck, pelvis = (rest.index(n) for n in ("chest", "neck", "pelvis"))
    joints = rest.positions.copy()
    joints[chest, 1] -= 0.07  # the humanoid faces -Y
    body = replace(scene.body, skeleton=Skeleton(rest.names, rest.parents, joints))
    pose, cameras = scene.poses[0], list(scene.cameras)[::2]
    views = BodyRenderer(body).render(pose, cameras, Lighting(), np.random.default_rng(0))
    truth = body.joints(pose)
    start = truth.copy()
    axis = (truth[neck] - truth[pelvis]) / np.linalg.norm(truth[neck] - truth[pelvis])
    start[chest] = truth[pelvis] + axis * ((truth[chest] - truth[pelvis]) @ axis)
    rays = rim_rays(cameras, [m for _, m in views], truth.mean(axis=0), EDGE)
    held = tuple(n for n in rest.names if n not in ("chest", "neck"))
    fitted, _ = fit_body_to_rims(
        Skeleton(rest.names, rest.parents, start), human_template()[1], *rays, EDGE, held=held
    )
    kept = [rest.index(n) for n in held]
    assert np.array_equal(fitted.positions[kept], start[kept])
    before = np.linalg.norm(start[chest] - truth[chest])
    after = np.linalg.norm(fitted.positions[[chest, neck]] - truth[[chest, neck]], axis=1)
    assert before > 0.065 and after[0] < 0.3 * before and after[1] < 0.02, (before, after)


def test_the_distance_of_a_line_to_a_segment():
    rng = np.random.default_rng(2)
    origins, directions = rng.normal(size=(50, 3)), rng.normal(size=(50, 3))
    directions /= np.linalg.norm(directions, axis=1, keepdims=True)
    a, b = rng.normal(size=(50, 3)), rng.normal(size=(50, 3))
    distances = line_segment_distances(origins, directions, a, b)
    s, t = np.linspace(0, 1, 2001), np.linspace(-20, 20, 40001)
    for i in range(0, 50, 7):
        on_segment = a[i] + s[:, None] * (b[i] - a[i])
        on_line = origins[i] + t[:, None] * directions[i]
        nearest = line_segment_distances(
            np.broadcast_to(origins[i], on_segment.shape),
            np.broadcast_to(directions[i], on_segment.shape),
            on_segment,
            on_segment,
        ).min()
        assert abs(distances[i] - nearest) < 1e-6
        sampled = np.linalg.norm(on_line[::50, None] - on_segment[None, ::50], axis=2).min()
        assert distances[i] <= sampled + 1e-9 and sampled - distances[i] < 0.05


def test_a_chair_is_left_out_of_the_model_and_its_points_get_no_weight(human):
    truth, mesh = human
    grid = np.stack(np.meshgrid(*[np.arange(0, 0.4, EDGE)] * 2), axis=-1).reshape(-1, 2)
    seat = np.column_stack([grid + [0.5, 0.3], np.full(len(grid), 0.5)])  # beside the legs
    faces = np.array([[0, 1, 2]]) + len(mesh.vertices)
    vertices = np.vstack([mesh.vertices, seat])
    normals = np.vstack([mesh.normals, np.tile([0, 0, 1.0], (len(seat), 1))])
    model = build_model(truth, vertices, normals, np.vstack([mesh.faces, faces]))
    assert len(model.surroundings) == len(seat)
    assert not model.subject_points(seat + [0, 0, 0.005]).any()
    assert model.subject_points(mesh.vertices).mean() > 0.99


def test_the_spine_joints_follow_the_template():
    """The pelvis, chest and neck from landmarks sit where the template has them along the
    hips-shoulders and shoulders-head lines: the human's 4/28/30 %, or another rig's own."""
    human, _ = human_template()
    at = {name: i for i, name in enumerate(human.names)}
    landmarks = np.random.default_rng(1).normal(size=(33, 3))
    hips, shoulders = landmarks[[23, 24]].mean(axis=0), landmarks[[11, 12]].mean(axis=0)
    ears = landmarks[[7, 8]].mean(axis=0)
    joints = joints_from_landmarks(landmarks)
    assert np.allclose(joints[at["pelvis"]], hips + 0.0370 * (shoulders - hips), atol=1e-3)
    assert np.allclose(joints[at["chest"]], hips + 0.2778 * (shoulders - hips), atol=1e-3)
    assert np.allclose(joints[at["neck"]], shoulders + 0.3043 * (ears - shoulders), atol=1e-3)
    rig = human.positions.copy()  # Human3.6M's: the pelvis at the hips, the spine halfway up
    rig[at["pelvis"]] = rig[[at["l_hip"], at["r_hip"]]].mean(axis=0)
    rig[at["chest"]] = 0.5 * (
        rig[at["pelvis"]] + rig[[at["l_shoulder"], at["r_shoulder"]]].mean(axis=0)
    )
    shares = spine_shares(Skeleton(human.names, human.parents, rig))
    joints = joints_from_landmarks(
        landmarks, joint_weights(Skeleton(human.names, human.parents, rig))
    )
    assert np.allclose(joints[at["chest"]], hips + shares["chest"] * (shoulders - hips))
    assert np.allclose(joints[at["pelvis"]], hips)
    assert shares["chest"] == pytest.approx(0.5) and shares["pelvis"] == pytest.approx(0.0)
    assert np.allclose(joints[at["neck"]], shoulders + shares["neck"] * (ears - shoulders))


def test_without_the_pose_extra_the_detector_says_what_to_install(monkeypatch):
    for name in ("mediapipe", "mediapipe.python", "mediapipe.python.solutions"):
        monkeypatch.setitem(sys.modules, name, None)
    with pytest.raises(CaptureError, match="make pose"):
        require_mediapipe()


@pytest.mark.parametrize("turns", [1, 2, 3])
def test_a_landmark_found_in_a_turned_image_is_put_back_where_it_is(turns):
    """The detector's fallback for a body bent over or lying: a pixel of ``np.rot90(image,
    turns)`` goes back to the pixel of the image it shows."""
    image = np.zeros((5, 7), dtype=np.uint8)
    marks = np.array([[0, 0], [6, 4], [1, 3], [5, 1]])
    image[marks[:, 1], marks[:, 0]] = np.arange(1, 5)
    turned = np.rot90(image, turns)
    found = np.array([np.argwhere(turned == k + 1)[0][::-1] for k in range(4)])  # (x, y)
    assert np.array_equal(unturned(found, turns, image.shape), marks)
