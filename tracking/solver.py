"""Levenberg-Marquardt inside an ICP loop that re-finds the correspondences.

Outer loop: each term refreshes its correspondences and weights at the current pose; inner loop:
a few Levenberg-Marquardt steps with those held fixed, damping ``H + lambda diag(H)`` adapted by
the gain ratio (Nielsen's rule). The loop ends when the energy or the pose stops changing
(:class:`ConvergenceCriteria`), or after ``max_iteration`` refreshes (not converged).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from functools import reduce

import numpy as np

from checks.numbers import between, check, counts, positive
from tracking.errors import TrackingError
from tracking.pose import Pose, PoseSpace
from tracking.terms.base import NormalEquations, Term
from tracking.timing import Timings


@dataclass(frozen=True)
class ConvergenceCriteria:
    """When the ICP loop stops, in the manner of Open3D's ``ICPConvergenceCriteria``.

    Attributes:
        max_iteration: most correspondence refreshes (outer iterations).
        relative_energy: stop once a refresh changes the energy by less than this share of it.
        step: stop once no joint moves farther than this in an outer iteration, in units of
            the mesh resolution (the model's median edge).
        lm_iterations: accepted Levenberg-Marquardt steps per correspondence refresh.
    The loop also stops where a refresh comes back to the pose of two refreshes before (no
    joint farther than ``step`` from it), keeping the lower of the two: the correspondences
    then cycle between two sets (an ICP limit cycle; on the Pose2Sim demo's four-camera
    meshes 9 of 50 frames alternated between two energies 0.04 % apart until the cap).
    """

    max_iteration: int = 30
    relative_energy: float = 1e-6
    step: float = 0.1
    lm_iterations: int = 2

    def __post_init__(self):
        check(
            self,
            TrackingError,
            max_iteration=counts(1, 10_000),
            relative_energy=between(0, 1),
            step=between(0, 100),
            lm_iterations=counts(1, 1000),
        )

    @classmethod
    def for_metric(cls, metric: str, **overrides) -> ConvergenceCriteria:
        """Defaults for an ICP residual. Point-to-plane converges in a few iterations and
        then only creeps; point-to-point converges linearly, by small steps along the
        surface, so it needs a finer step and more iterations before it is done."""
        defaults = {"max_iteration": 100, "step": 0.01} if metric == "point-to-point" else {}
        return cls(**(defaults | overrides))


@dataclass(frozen=True)
class LMOptions:
    """Levenberg-Marquardt damping.

    Attributes:
        initial_damping: lambda at the start of a frame (multiplies ``diag(H)``).
        min_damping: lambda never falls below this, which bounds steps along directions the
            data do not constrain (the twist of a round limb about its own axis).
        max_rejections: rejected steps in a row before the inner loop gives up (at most 30:
            each rejection doubles the factor the damping grows by, which after 30 is 2^465).
    """

    initial_damping: float = 1e-3
    min_damping: float = 1e-7
    max_rejections: int = 10

    def __post_init__(self):
        check(
            self,
            TrackingError,
            initial_damping=positive(1e6),
            min_damping=between(0, 1e6),
            max_rejections=counts(1, 30),
        )


@dataclass(frozen=True)
class FitResult:
    """The outcome of one frame's fit.

    Attributes:
        pose: the final pose; ``energy``: the terms at it, correspondences re-found there.
        iterations: outer iterations (correspondence refreshes) used; ``lm_steps``: accepted
            Levenberg-Marquardt steps; ``converged``: a criterion stopped the loop.
    """

    pose: Pose
    energy: float
    iterations: int
    lm_steps: int
    converged: bool


def fit(
    terms: Sequence[Term],
    space: PoseSpace,
    pose: Pose,
    displacement: Callable[[Pose, Pose], float],
    criteria: ConvergenceCriteria | None = None,
    lm: LMOptions | None = None,
    timings: Timings | None = None,
) -> FitResult:
    """Minimise the sum of ``terms`` over poses, starting from ``pose``.

    Args:
        displacement: how far two poses are apart, in the units of ``criteria.step``.
    """
    criteria, lm = criteria or ConvergenceCriteria(), lm or LMOptions()
    timings = timings or Timings()
    energy = _refresh(terms, pose)
    damping, lm_steps = lm.initial_damping, 0
    cycle = None  # the pose and energy two refreshes back
    for iteration in range(1, criteria.max_iteration + 1):
        new_pose, damping, steps = _lm_inner(terms, space, pose, damping, criteria, lm, timings)
        lm_steps += steps
        moved = displacement(pose, new_pose)
        before, pose = (pose, energy), new_pose
        new_energy = _refresh(terms, pose)
        settled = abs(energy - new_energy) <= criteria.relative_energy * energy
        energy = new_energy
        if steps == 0 or settled or moved <= criteria.step:
            return FitResult(pose, energy, iteration, lm_steps, True)
        if cycle is not None and displacement(cycle[0], pose) <= criteria.step:
            if cycle[1] < energy:
                pose, energy = cycle[0], _refresh(terms, cycle[0])
            return FitResult(pose, energy, iteration, lm_steps, True)
        cycle = before
    return FitResult(pose, energy, criteria.max_iteration, lm_steps, False)


def _refresh(terms: Sequence[Term], pose: Pose) -> float:
    for term in terms:
        term.refresh(pose)
    return sum(term.energy(pose) for term in terms)


def _linearize(terms: Sequence[Term], pose: Pose) -> NormalEquations:
    return reduce(lambda a, b: a + b, (term.linearize(pose) for term in terms))


def _lm_inner(
    terms: Sequence[Term],
    space: PoseSpace,
    pose: Pose,
    damping: float,
    criteria: ConvergenceCriteria,
    lm: LMOptions,
    timings: Timings,
) -> tuple[Pose, float, int]:
    """Up to ``criteria.lm_iterations`` accepted steps; returns the pose, damping and steps."""
    system = _linearize(terms, pose)
    nu, steps, rejections = 2.0, 0, 0
    while steps < criteria.lm_iterations and rejections < lm.max_rejections:
        with timings.measure("solve"):
            delta = _damped_step(system, damping)
            trial = space.retract(pose, delta)
            trial_energy = sum(term.energy(trial) for term in terms)
            predicted = -(2.0 * system.g @ delta + delta @ system.H @ delta)
            gain = (system.energy - trial_energy) / predicted if predicted > 0 else -1.0
        if gain > 0:
            pose, steps, rejections, nu = trial, steps + 1, 0, 2.0
            damping = max(lm.min_damping, damping * max(1 / 3, 1 - (2 * gain - 1) ** 3))
            if steps < criteria.lm_iterations:
                system = _linearize(terms, pose)
        else:
            damping, nu, rejections = damping * nu, 2 * nu, rejections + 1
    return pose, damping, steps


def _damped_step(system: NormalEquations, damping: float) -> np.ndarray:
    """Solve ``(H + lambda diag(H)) delta = -g``, ``diag(H)`` floored at 1e-12 of its largest."""
    diag = np.diag(system.H).copy()
    floor = 1e-12 * max(diag.max(), 1e-300)
    diag = np.maximum(diag, floor)
    return np.linalg.solve(system.H + damping * np.diag(diag), -system.g)
