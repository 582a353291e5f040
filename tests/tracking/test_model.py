"""The skin-bone model: the paper's labelling by nearest bone segment, ordering, posing (the
fitted body's labelling: test_template.py)."""

from __future__ import annotations

import numpy as np
import pytest

from tracking.errors import TrackingError
from tracking.model import build_model
from tracking.skeleton import Skeleton
from tracking.template import TemplateOptions

PAPER = TemplateOptions(fit=False)  # every vertex kept, to its nearest bone segment


@pytest.fixture()
def two_bones() -> Skeleton:
    return Skeleton(("a", "b", "c"), [-1, 0, 1], [[0, 0, 0], [1, 0, 0], [1, 1, 0]])


def test_vertices_join_the_bone_segment_nearest_to_them(two_bones):
    # nearest to a-b, nearest to b-c, and one nearer b-c's segment though nearer a-b's line
    vertices = np.array([[0.5, -0.1, 0], [1.1, 0.6, 0], [1.2, 0.05, 0]])
    model = build_model(two_bones, vertices, np.tile([0, 0, 1.0], (3, 1)), [[0, 1, 2]], None, PAPER)
    labelled = {tuple(v): int(p) for v, p in zip(model.vertices, model.parts)}
    assert labelled == {(0.5, -0.1, 0): 0, (1.1, 0.6, 0): 1, (1.2, 0.05, 0): 1}


def test_vertices_are_sorted_by_bone_and_faces_follow(two_bones):
    rng = np.random.default_rng(0)
    vertices = rng.uniform(-0.2, 1.2, size=(200, 3))
    faces = rng.integers(0, 200, size=(50, 3))
    model = build_model(two_bones, vertices, np.tile([0, 0, 1.0], (200, 1)), faces, None, PAPER)
    assert np.all(np.diff(model.parts) >= 0)
    for b, part in enumerate(model.slices()):
        assert np.all(model.parts[part] == b)
    # the same triangles, by position
    assert sorted(map(tuple, vertices[faces].reshape(-1, 9).round(9))) == sorted(
        map(tuple, model.vertices[model.faces].reshape(-1, 9).round(9))
    )
    assert model.edge > 0


def test_posing_moves_each_part_with_its_bone(two_bones):
    vertices = np.array([[0.5, -0.1, 0], [1.1, 0.6, 0]])
    normals = np.array([[0, -1.0, 0], [1.0, 0, 0]])
    model = build_model(two_bones, vertices, normals, [[0, 1, 1]])
    quarter = np.array([[0, -1.0, 0], [1, 0, 0], [0, 0, 1]])  # +90 degrees about z
    R = np.stack([np.eye(3), quarter])
    t = np.array([[0, 0, 1.0], [0, 0, 0]])
    x, n = model.posed(R, t)
    assert np.allclose(x, [[0.5, -0.1, 1], [-0.6, 1.1, 0]])
    assert np.allclose(n, [[0, -1, 0], [0, 1, 0]])


def test_bad_model_meshes_are_refused(two_bones):
    with pytest.raises(TrackingError, match="no vertices"):
        build_model(two_bones, np.zeros((0, 3)), np.zeros((0, 3)), np.zeros((0, 3)))
    with pytest.raises(TrackingError, match="normal"):
        build_model(two_bones, np.zeros((3, 3)), np.zeros((2, 3)), [[0, 1, 2]])
    with pytest.raises(TrackingError, match="no faces"):
        build_model(two_bones, np.eye(3), np.eye(3), np.zeros((0, 3)))
