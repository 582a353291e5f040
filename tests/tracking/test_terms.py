"""Energy terms: rho_c (Eqs. 1-2), rho_p (Eq. 3) and the data term (Eq. 4) with its Jacobian."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial import cKDTree

from tracking.errors import TrackingError
from tracking.observation import Observation
from tracking.terms.data import METRICS, DataTerm, DataWeights
from tracking.weights.contact import ContactOptions, ContactWeights
from tracking.weights.reliability import ReliabilityOptions


def posed(rig, pose):
    R, t = rig.space.bone_transforms(pose)
    x, n = rig.model.posed(R, t)
    return x, n, R, t


def rho_c(rig, pose):
    contact = ContactWeights(rig.model, ContactOptions.derived(rig.model.edge))
    x, n, R, t = posed(rig, pose)
    return contact.weights(x, n, rig.model.parts, R, t), x


def test_rho_c_is_low_where_parts_touch_and_high_where_they_are_apart(touching):
    rho, x = rho_c(touching, touching.space.rest())
    parts = touching.model.parts
    a, c = touching.body.posed_segments(touching.reference)[[0, 2]]
    # surface of arm A within 1.5 cm of arm C's surface, and A's far half
    gap_to_c = np.linalg.norm(x - _nearest(x, *c), axis=1) - 0.1
    in_contact = (parts == 0) & (gap_to_c < 0.015)
    far_end = (parts == 0) & (np.linalg.norm(x - a[0], axis=1) < 0.45)
    assert in_contact.sum() > 5 and far_end.sum() > 100
    assert np.median(rho[in_contact]) < 0.1
    assert np.median(rho[far_end]) > 0.99


def test_rho_c_is_near_1_for_parts_well_apart(apart):
    rho, x = rho_c(apart, apart.space.rest())
    joints = apart.space.joints(apart.space.rest())
    away = np.linalg.norm(x[:, None, :] - joints[None, 1:3], axis=2).min(axis=1) > 0.2
    assert np.all(rho[away] > 0.99)


def test_rho_c_is_near_0_inside_another_part(apart):
    """Eq. 1's sign: a vertex whose nearest other-part vertex lies behind its own surface."""
    contact = ContactWeights(apart.model, ContactOptions.derived(apart.model.edge))
    x, n, R, t = posed(apart, apart.space.rest())
    # points 5 cm inside arm B (its vertices moved along the inward normals), taken as arm C's
    b = apart.model.parts == 1
    inside = x[b] - 0.05 * n[b]
    d = contact.signed_distances(inside, n[b], np.full(b.sum(), 2), R, t)
    assert np.median(d) < 0
    assert np.median(contact.options.rho(d)) < 0.02


def test_rho_p_follows_eq_3_with_the_values_its_defaults_are_chosen_for():
    """tracking/weights/reliability.py: rho_p 3e-7 for unseen vertices (ZNCC -1), 0.007 at
    ZNCC 0, 0.12 at 0.3, 0.5 at tau_p, 0.88 at 0.7."""
    rho = ReliabilityOptions().rho(np.array([-1.0, 0.0, 0.3, 0.5, 0.7]))
    assert rho == pytest.approx([3e-7, 0.007, 0.12, 0.5, 0.88], rel=0.05)
    other = ReliabilityOptions(alpha=4.0, tau=0.2).rho(np.array([0.2, 0.7]))
    assert other == pytest.approx([0.5, 1 / (1 + np.exp(-2.0))], rel=1e-12)


def test_rho_c_defaults_span_touching_to_two_edges():
    """ContactOptions.derived: rho_c 0.02 at touching (d = 0), 0.5 at one edge, 0.98 at two."""
    edge = 0.012
    options = ContactOptions.derived(edge)
    assert options.tau == edge and options.alpha == pytest.approx(4 / edge)
    rho = options.rho(np.array([0.0, edge, 2 * edge]))
    assert rho == pytest.approx([0.018, 0.5, 0.982], abs=0.001)


def test_bad_parameters_are_refused():
    with pytest.raises(TrackingError, match="alpha_c"):
        ContactOptions(alpha=-1, tau=0.01)
    with pytest.raises(TrackingError, match="tau_p"):
        ReliabilityOptions(tau=float("nan"))


def full_term(rig, obs, metric):
    contact = ContactWeights(rig.model, ContactOptions.derived(rig.model.edge))
    return DataTerm(rig.model, rig.space, obs, DataWeights(contact, ReliabilityOptions()), metric)


def moved_observation(rig, seed=0):
    rng = np.random.default_rng(seed)
    truth = rig.space.retract(rig.space.rest(), rng.normal(scale=0.05, size=rig.space.n_params))
    mesh = rig.surface(truth)
    return Observation(mesh.vertices, mesh.normals, rng.uniform(-1, 1, mesh.n_vertices)), truth


@pytest.mark.parametrize("metric", METRICS)
def test_energy_is_eq_4(touching, metric):
    """Brute-force Eq. 4 from its definition, with rho_c and rho_p at the pose; point-to-plane
    measures each pair along the normal of its observed point."""
    obs, _ = moved_observation(touching)
    pose = touching.space.rest()
    term = full_term(touching, obs, metric)
    term.refresh(pose)
    rho_p = ReliabilityOptions().rho(obs.zncc)
    rc, x = rho_c(touching, pose)
    _, u_v = cKDTree(obs.points).query(x)
    _, v_u = cKDTree(x).query(obs.points)

    def squared(model_points, observed):
        diff = model_points - obs.points[observed]
        if metric == "point-to-point":
            return np.sum(diff**2, axis=1)
        return np.einsum("ij,ij->i", diff, obs.normals[observed]) ** 2

    first = rc * rho_p[u_v] * squared(x, u_v)
    second = rc[v_u] * rho_p * squared(x[v_u], np.arange(len(obs.points)))
    expected = (first.sum() + second.sum()) / (rc.sum() * rho_p.sum())
    assert term.energy(pose) == pytest.approx(expected, rel=1e-9)
    assert term.linearize(pose).energy == pytest.approx(expected, rel=1e-9)


@pytest.mark.parametrize("metric", METRICS)
def test_analytic_jacobian_matches_finite_differences(touching, metric):
    obs, _ = moved_observation(touching, seed=1)
    space = touching.space
    pose = space.retract(
        space.rest(), np.random.default_rng(2).normal(scale=0.1, size=space.n_params)
    )
    term = full_term(touching, obs, metric)
    term.refresh(pose)
    J = term.jacobian(pose)
    eps = 1e-6
    numeric = np.stack(
        [
            (
                term.residuals(space.retract(pose, eps * e))
                - term.residuals(space.retract(pose, -eps * e))
            )
            / (2 * eps)
            for e in np.eye(space.n_params)
        ],
        axis=1,
    )
    # every block: root translation, then each active joint's rotation
    for block in range(0, space.n_params, 3):
        cols = slice(block, block + 3)
        assert np.abs(J[:, cols]).max() > 0.1
        assert np.allclose(J[:, cols], numeric[:, cols], atol=1e-7)
    # the normal equations the solver uses are J^T W J and J^T W r
    system = term.linearize(pose)
    w, r = term.row_weights(), term.residuals(pose)
    scale = np.abs(system.H).max()
    assert np.allclose(system.H, J.T @ (w[:, None] * J), atol=1e-12 * scale)
    assert np.allclose(system.g, J.T @ (w * r), atol=1e-12 * scale)
    assert system.energy == pytest.approx(w @ (r * r), rel=1e-12)


def test_rho_p_needs_zncc_and_point_to_plane_needs_normals(touching):
    bare = Observation(touching.model.vertices)
    with pytest.raises(TrackingError, match="zncc"):
        weights = DataWeights(reliability=ReliabilityOptions())
        DataTerm(touching.model, touching.space, bare, weights, "point-to-point")
    with pytest.raises(TrackingError, match="normals"):
        DataTerm(touching.model, touching.space, bare, DataWeights(), "point-to-plane")


def test_observations_are_validated():
    with pytest.raises(TrackingError, match="no vertices"):
        Observation(np.zeros((0, 3)))
    with pytest.raises(TrackingError, match="zncc"):
        Observation(np.zeros((3, 3)), zncc=np.zeros(2))


def _nearest(points, a, b):
    ab = b - a
    s = np.clip((points - a) @ ab / (ab @ ab), 0, 1)
    return a + s[:, None] * ab
