"""Synthetic reconstruction defects: phantom surface, contact cut and bridge, ZNCC."""

from __future__ import annotations

import numpy as np
import pytest

from data_tools.synth.observe import Degradation, bridge_surface, degrade
from data_tools.synth.paper_cg import make_paper_cg
from data_tools.synth.render import BodyRenderer, Lighting


@pytest.fixture(scope="module")
def scene():
    return make_paper_cg(n_cameras=15, resolution=(80, 60))


def degraded(scene, t: int, degradation: Degradation | None = None):
    pose = scene.poses[t]
    rng = np.random.default_rng(0)
    masks = [m for _, m in BodyRenderer(scene.body).render(pose, scene.cameras, Lighting(), rng)]
    surface = scene.body.surface_mesh(pose, 0.02)
    degradation = degradation or Degradation()
    return surface, degrade(surface, scene.body, pose, scene.cameras, masks, degradation, rng)


def test_the_phantom_is_unseen_surface_off_the_body_and_hides_the_surface_under_it(scene):
    surface, mesh = degraded(scene, 7)
    phantom = mesh.attributes["part"] == -1
    assert phantom.sum() > 500
    assert np.all(mesh.attributes["zncc"][phantom] == -1)
    assert np.all(scene.body.signed_distance(mesh.vertices[phantom], scene.poses[7]) > 0.02)
    assert (~phantom).sum() < 0.97 * surface.n_vertices  # the surface under it is gone
    true_zncc = mesh.attributes["zncc"][~phantom]
    assert 0.7 < true_zncc.mean() < 0.9


def test_contact_cuts_the_touching_surface_and_bridges_the_gap(scene):
    _, mesh = degraded(scene, 9, Degradation(phantom=False, noise=0.0))
    true = mesh.attributes["part"] >= 0
    distances = scene.body.part_distances(mesh.vertices[true], scene.poses[9])
    part = mesh.attributes["part"][true]
    to_other = np.where(part == 0, distances[:, 2], np.where(part == 2, distances[:, 0], np.inf))
    assert to_other.min() >= 0.02
    bridge = mesh.vertices[~true]
    assert len(bridge) > 50
    near = scene.body.part_distances(bridge, scene.poses[9])[:, [0, 2]]
    assert np.all(near < 0.03 + 0.01) and np.all(near > 0)
    assert len(bridge_surface(scene.body, scene.poses[0], Degradation())[0]) == 0  # arms apart
