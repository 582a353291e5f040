"""Levenberg-Marquardt and the ICP loop's stopping rules, on problems whose minimum is known.

The terms here are small stand-ins for the data term: ``RootTarget`` is the exact quadratic
``|root - target|^2``, so the LM step is ``-(root - target) / (1 + lambda)`` and every trial
pose tells the damping it was made with; ``JointTarget`` pulls the joints to those of a known
pose (nonlinear in the rotations, with a null space: the spin of the last bone about itself).
"""

from __future__ import annotations

from itertools import pairwise

import numpy as np
import pytest

from tracking.errors import TrackingError
from tracking.pose import Pose, PoseSpace
from tracking.skeleton import Skeleton
from tracking.solver import ConvergenceCriteria, LMOptions, fit
from tracking.terms.base import NormalEquations

SPACE = PoseSpace(Skeleton(("a", "b", "c"), [-1, 0, 1], [[0, 0, 0], [0.5, 0, 0], [0.5, 0.4, 0]]))
TARGET = np.array([1.0, -2.0, 2.0])  # metres: the root starts 3 m from it


class RootTarget:
    """``|root - TARGET|^2``; records every pose the solver evaluates and each refresh.

    Args:
        wall: trial poses farther than this (metres) from the start are made 100 times
            worse, so that the solver must reject them; ``None``: no wall.
        lie: give the solver the gradient with the wrong sign (every step goes uphill).
    """

    def __init__(self, start: Pose, wall: float | None = None, lie: bool = False):
        self.start, self.wall, self.lie = start.root, wall, lie
        self.trials: list[np.ndarray] = []  # roots of the poses tried, in order
        self.refreshes = 0
        self._refreshed: Pose | None = None

    def refresh(self, pose: Pose) -> None:
        self.refreshes += 1
        self._refreshed = pose

    def energy(self, pose: Pose) -> float:
        if pose is not self._refreshed:
            self.trials.append(pose.root.copy())
        energy = float(np.sum((pose.root - TARGET) ** 2))
        if self.wall is not None and np.linalg.norm(pose.root - self.start) > self.wall:
            energy *= 100.0
        return energy

    def linearize(self, pose: Pose) -> NormalEquations:
        H = np.zeros((SPACE.n_params, SPACE.n_params))
        H[:3, :3] = np.eye(3)
        g = np.zeros(SPACE.n_params)
        g[:3] = (pose.root - TARGET) * (-1.0 if self.lie else 1.0)
        return NormalEquations(float(np.sum((pose.root - TARGET) ** 2)), H, g)


def damping_of(before: np.ndarray, trial: np.ndarray) -> float:
    """The lambda of a :class:`RootTarget` trial made from root ``before``."""
    return float(np.linalg.norm(before - TARGET) / np.linalg.norm(trial - before) - 1.0)


def root_distance(a: Pose, b: Pose) -> float:
    return float(np.linalg.norm(a.root - b.root))


def joint_distance(a: Pose, b: Pose) -> float:
    return float(np.linalg.norm(SPACE.joints(a) - SPACE.joints(b), axis=1).max())


class JointTarget:
    """``sum_j |joint_j(pose) - target_j|^2`` with a central-difference Jacobian."""

    def __init__(self, target: np.ndarray):
        self.target = target

    def refresh(self, pose: Pose) -> None:
        pass

    def residuals(self, pose: Pose) -> np.ndarray:
        return (SPACE.joints(pose) - self.target).ravel()

    def energy(self, pose: Pose) -> float:
        r = self.residuals(pose)
        return float(r @ r)

    def linearize(self, pose: Pose) -> NormalEquations:
        eps, steps = 1e-6, np.eye(SPACE.n_params)
        J = np.stack(
            [
                self.residuals(SPACE.retract(pose, eps * e))
                - self.residuals(SPACE.retract(pose, -eps * e))
                for e in steps
            ],
            axis=1,
        ) / (2 * eps)
        r = self.residuals(pose)
        return NormalEquations(float(r @ r), J.T @ J, J.T @ r)


def test_a_known_minimum_is_reached():
    rng = np.random.default_rng(0)
    truth = SPACE.retract(SPACE.rest(), rng.normal(scale=0.5, size=SPACE.n_params))
    term = JointTarget(SPACE.joints(truth))
    assert term.energy(SPACE.rest()) > 0.1
    criteria = ConvergenceCriteria(max_iteration=50, relative_energy=0.0, step=1e-9)
    result = fit([term], SPACE, SPACE.rest(), joint_distance, criteria)
    assert result.converged and result.energy < 1e-18
    assert np.allclose(SPACE.joints(result.pose), SPACE.joints(truth), atol=1e-9)
    assert result.lm_steps >= result.iterations > 1


def test_damping_shrinks_by_the_gain_rule_on_success_down_to_its_floor():
    """An exact quadratic has gain ratio 1: lambda is divided by 3 at each accepted step
    (Nielsen's ``max(1/3, 1 - (2 gain - 1)^3)``), never below ``min_damping``, and carried
    from one correspondence refresh to the next."""
    start = SPACE.rest()
    term = RootTarget(start)
    lm = LMOptions(initial_damping=0.9, min_damping=0.05)
    criteria = ConvergenceCriteria(max_iteration=3, relative_energy=0.0, step=0.0)
    result = fit([term], SPACE, start, root_distance, criteria, lm)
    assert result.lm_steps == 6 and term.refreshes == 4 and not result.converged
    roots = [start.root] + term.trials
    lambdas = [damping_of(a, b) for a, b in pairwise(roots)]
    assert lambdas == pytest.approx([0.9, 0.3, 0.1, 0.05, 0.05, 0.05], rel=1e-9)


def test_a_rejected_step_keeps_the_pose_and_raises_the_damping():
    """Trial steps longer than the wall are rejected: each next trial starts from the same
    pose with lambda multiplied by 2, 4, 8... until one is accepted."""
    start = SPACE.rest()
    distance = np.linalg.norm(start.root - TARGET)
    term = RootTarget(start, wall=distance / 50)  # a step needs lambda >= 49
    lm = LMOptions(initial_damping=1.0, max_rejections=10)
    criteria = ConvergenceCriteria(max_iteration=1, lm_iterations=1)
    result = fit([term], SPACE, start, root_distance, criteria, lm)
    lambdas = [damping_of(start.root, trial) for trial in term.trials]
    assert lambdas == pytest.approx([1, 2, 8, 64], rel=1e-9)  # 64 is the first >= 49
    towards = (TARGET - start.root) / distance
    for trial in term.trials:  # every trial on the line from the start to the target
        assert np.allclose(np.cross(trial - start.root, towards), 0, atol=1e-12)
    assert result.lm_steps == 1 and np.allclose(result.pose.root, term.trials[-1])


def test_max_rejections_ends_the_loop_without_moving():
    start = SPACE.rest()
    term = RootTarget(start, lie=True)
    lm = LMOptions(max_rejections=4)
    result = fit([term], SPACE, start, root_distance, ConvergenceCriteria(), lm)
    assert len(term.trials) == 4  # four trials, all uphill, all rejected
    assert all(np.sum((trial - TARGET) ** 2) > 9.0 for trial in term.trials)
    assert result.lm_steps == 0 and result.iterations == 1
    assert np.array_equal(result.pose.root, start.root)
    assert np.array_equal(result.pose.rotations, start.rotations)
    assert result.energy == pytest.approx(9.0)


# With lambda held at 1 (initial = min damping) each accepted step halves the distance to the
# target: after k refreshes (one step each) the root is 3 / 2^k m from it, the last refresh moved
# it 3 / 2^k m and the energy fell by 3/4 of itself.
HALVING = LMOptions(initial_damping=1.0, min_damping=1.0)


@pytest.mark.parametrize(
    ("criteria", "iterations", "converged"),
    [
        (ConvergenceCriteria(step=0.2, relative_energy=0.0, lm_iterations=1), 4, True),
        (ConvergenceCriteria(step=0.0, relative_energy=0.76, lm_iterations=1), 1, True),
        (ConvergenceCriteria(12, relative_energy=0.74, step=0.0, lm_iterations=1), 12, False),
        (ConvergenceCriteria(step=0.0, relative_energy=0.0, max_iteration=5), 5, False),
    ],
    ids=["step", "energy settled", "energy still falling", "max_iteration"],
)
def test_the_loop_stops_on_each_criterion(criteria, iterations, converged):
    start = SPACE.rest()
    term = RootTarget(start)
    result = fit([term], SPACE, start, root_distance, criteria, HALVING)
    assert (result.iterations, result.converged) == (iterations, converged)
    assert term.refreshes == iterations + 1
    assert result.lm_steps == iterations * criteria.lm_iterations
    remaining = 3.0 / 2.0**result.lm_steps
    assert np.linalg.norm(result.pose.root - TARGET) == pytest.approx(remaining, rel=1e-9)
    assert result.energy == pytest.approx(remaining**2, rel=1e-9)


def test_bad_criteria_are_refused():
    for bad in ({"max_iteration": 0}, {"lm_iterations": 0}, {"step": -1.0}):
        with pytest.raises(TrackingError):
            ConvergenceCriteria(**bad)
