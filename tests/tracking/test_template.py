"""The model from a body fitted to the skeleton and the first mesh, on the capsule human, whose
true radii and parts are known."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial import cKDTree

from data_tools.synth.humanoid import make_humanoid
from recon.mesh import Mesh
from tracking.capsules import segment_distances
from tracking.errors import TrackingError
from tracking.model import build_model
from tracking.skeleton import Skeleton
from tracking.template import TemplateOptions, fit_body
from tracking.tracker import Tracker, TrackOptions

EDGE = 0.02
HANDS_ON_HIPS = 3  # the humanoid's frame with both hands on the hips (5 mm gaps)


@pytest.fixture(scope="module")
def human():
    return make_humanoid(n_cameras=2, resolution=(32, 24))


def frame(human, t: int) -> tuple[Skeleton, Mesh]:
    """The skeleton and the true surface (with ``part``) at frame ``t``."""
    pose = human.poses[t]
    names, parents = human.body.skeleton.names, human.body.skeleton.parents
    skeleton = Skeleton(names, parents, human.body.joints(pose))
    return skeleton, human.body.surface_mesh(pose, EDGE)


def true_parts(mesh: Mesh, points: np.ndarray) -> np.ndarray:
    return mesh.attributes["part"][cKDTree(mesh.vertices).query(points)[1]]


@pytest.mark.parametrize("t", [0, HANDS_ON_HIPS])
def test_radii_are_measured_also_for_bones_inside_the_torso(human, t):
    skeleton, mesh = frame(human, t)
    distances = segment_distances(mesh.vertices, skeleton.positions[skeleton.bones])
    body = fit_body(skeleton, mesh.vertices, distances, np.ones(mesh.n_vertices, bool))
    # The nearest-segment median puts the clavicles (5 cm) at over 9 cm: the torso's surface.
    np.testing.assert_allclose(body.radii, human.body.radii, atol=0.004)


def test_phantom_volume_metres_from_the_body_measures_no_radius(human):
    """Four views leave sheets of phantom volume about a metre in front of and behind the body
    (78 % of the first mesh of a CMU window seen by four cameras): they measure no capsule and
    are left out of the model, whose parts stay the body's. Before, the forearm's capsule
    nearest to them grew to a metre and took the whole mesh as its part."""
    skeleton, mesh = frame(human, 0)
    rng = np.random.default_rng(3)
    n = 3 * mesh.n_vertices
    sheets = np.column_stack(
        [rng.uniform(-0.7, 0.7, n), rng.choice([-1, 1], n) * rng.uniform(0.8, 1.2, n)]
    )
    phantom = np.column_stack([sheets, rng.uniform(0.1, 1.6, n)])
    vertices = np.vstack([mesh.vertices, phantom])
    normals = np.vstack([mesh.normals, np.tile([0.0, 1.0, 0.0], (n, 1))])
    distances = segment_distances(vertices, skeleton.positions[skeleton.bones])
    body = fit_body(skeleton, vertices, distances, np.ones(len(vertices), bool))
    np.testing.assert_allclose(body.radii, human.body.radii, atol=0.004)
    model = build_model(skeleton, vertices, normals, mesh.faces)
    assert not (cKDTree(phantom).query(model.vertices)[0] < 1e-9).any()
    assert np.mean(model.parts != true_parts(mesh, model.vertices)) < 0.03


def test_labels_follow_the_capsule_surface_not_the_nearest_segment(human):
    skeleton, mesh = frame(human, 0)
    fitted = build_model(skeleton, mesh.vertices, mesh.normals, mesh.faces)
    paper = build_model(skeleton, mesh.vertices, mesh.normals, mesh.faces, None, PAPER)
    wrong = [np.mean(m.parts != true_parts(mesh, m.vertices)) for m in (fitted, paper)]
    assert wrong[0] < 0.03 < 0.15 < wrong[1], wrong


PAPER = TemplateOptions(fit=False)


def test_contact_surface_is_left_out_and_filled_from_the_capsules(human):
    """Hands on the hips as a reconstruction sees them: the hand's side that touches the hip
    is missing and the uncarved gap between them holds false surface."""
    skeleton, mesh = frame(human, HANDS_ON_HIPS)
    names = list(human.body.skeleton.bone_names)
    hand, hip = names.index("l_hand"), names.index("l_hip")
    segments = skeleton.positions[skeleton.bones]
    d = segment_distances(mesh.vertices, segments)
    gap = d[:, hip] - human.body.radii[hip]
    touching = (mesh.attributes["part"] == hand) & (gap < 0.03)
    keep = ~touching
    remap = np.cumsum(keep) - 1
    faces = remap[mesh.faces[keep[mesh.faces].all(axis=1)]]
    towards_hip = mesh.normals[touching]
    bridge = mesh.vertices[touching] + 0.5 * gap[touching, None] * towards_hip
    vertices = np.vstack([mesh.vertices[keep], bridge])
    normals = np.vstack([mesh.normals[keep], towards_hip])
    model = build_model(skeleton, vertices, normals, faces)
    assert not (cKDTree(model.vertices).query(bridge)[0] < 1e-9).any()  # the bridge is out
    true_hand = mesh.vertices[touching]
    covered = cKDTree(model.vertices[model.parts == hand]).query(true_hand)[0]
    assert np.median(covered) < 0.5 * EDGE  # the hand's missing side is back, from its capsule
    paper = build_model(skeleton, vertices, normals, faces, None, PAPER)
    assert (cKDTree(paper.vertices).query(bridge)[0] < 1e-9).all()  # it keeps the bridge


def test_untrusted_vertices_are_left_out_and_nothing_is_added_outside_the_mesh(human):
    skeleton, mesh = frame(human, 0)
    # Sampled unlike the capsules the model adds, so that the vertices it keeps can be told.
    vertices = mesh.vertices + np.random.default_rng(1).normal(
        scale=0.001, size=(mesh.n_vertices, 3)
    )
    mesh = Mesh(vertices, mesh.faces, mesh.normals, mesh.attributes)
    zncc = np.where(mesh.vertices[:, 2] > 1.5, -1.0, 0.9)  # the head unseen
    model = build_model(skeleton, mesh.vertices, mesh.normals, mesh.faces, zncc)
    kept = cKDTree(mesh.vertices).query(model.vertices)[0] < 1e-9
    assert not (kept & (model.vertices[:, 2] > 1.5)).any()
    head = model.parts == list(human.body.skeleton.bone_names).index("head")
    assert head.sum() > 100  # the head's capsule stands in for the untrusted surface
    depth = human.body.signed_distance(model.vertices, human.poses[0])
    assert depth.max() < 0.3 * EDGE  # the capsules fill inside the body, not outside it


@pytest.mark.parametrize("seen", [0.4, 0.6])
def test_zncc_that_trusts_under_half_the_mesh_is_not_used(human, seen):
    """A few wide-baseline cameras (the real 4-camera recordings: 17-26 % of the first mesh at
    ZNCC >= 0.3) say nothing about which surface is right: the model keeps every vertex and
    the full tracker leaves rho_p out; with most of the mesh trusted both are used."""
    skeleton, mesh = frame(human, 0)
    rng = np.random.default_rng(2)
    vertices = mesh.vertices + rng.normal(scale=0.001, size=(mesh.n_vertices, 3))  # see above
    zncc = np.where(rng.random(mesh.n_vertices) < seen, 0.9, -1.0)
    model = build_model(skeleton, vertices, mesh.normals, mesh.faces, zncc)
    kept = cKDTree(model.vertices).query(vertices)[0] < 1e-9
    tracker = Tracker(model, TrackOptions(method="full"))
    assert model.zncc_informative is (seen > 0.5)
    assert (tracker.weights.reliability is None) is (seen < 0.5)
    assert tracker.weights.contact is not None
    # Untrusted vertices are left out only where ZNCC is informative (contact ones always).
    assert kept[zncc < 0].mean() > 0.9 if seen < 0.5 else kept[zncc < 0].mean() < 0.01


def test_options_are_checked():
    with pytest.raises(TrackingError, match="min_zncc 2"):
        TemplateOptions(min_zncc=2)
    with pytest.raises(TrackingError, match="fill_edges -1"):
        TemplateOptions(fill_edges=-1)
    with pytest.raises(TrackingError, match=r"informative_share 1\.5"):
        TemplateOptions(informative_share=1.5)
