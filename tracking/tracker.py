"""Sequential tracking: the model's pose fitted to each frame in turn, from the previous one.

The paper's four methods differ only in the weights of Eq. 4: ``icp`` (rho_c = rho_p = 1),
``rho_c`` (contact only), ``rho_p`` (reliability only) and ``full`` (both).
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field, replace

import numpy as np

from tracking.errors import TrackingError
from tracking.model import SkinBoneModel
from tracking.neighbours import KnnIndex, NeighbourIndex
from tracking.observation import Observation, fitted_normals
from tracking.pose import Pose, PoseSpace
from tracking.solver import ConvergenceCriteria, FitResult, LMOptions, fit
from tracking.template import TemplateOptions
from tracking.terms.base import Term
from tracking.terms.data import METRICS, DataTerm, DataWeights
from tracking.timing import Timings
from tracking.weights.contact import ContactOptions, ContactWeights
from tracking.weights.reliability import ReliabilityOptions

# method: (uses rho_c, uses rho_p)
METHODS = {
    "icp": (False, False),
    "rho_c": (True, False),
    "rho_p": (False, True),
    "full": (True, True),
}
PREDICTIONS = ("constant-velocity", "previous")


@dataclass(frozen=True)
class SuspectRule:
    """When a frame's fit is marked "suspect" (it did not converge, or its residual jumped).

    Attributes:
        jump: suspect when the weighted RMS residual exceeds ``jump`` times the median of the
            earlier tracked frames that were not suspect...
        floor_edges: ...that median taken as at least this many model mesh edges (so that
            a near-perfect first fit does not make every later frame suspect).
    """

    jump: float = 3.0
    floor_edges: float = 0.5


@dataclass(frozen=True)
class TrackOptions:
    """How frames are tracked.

    Attributes:
        method: one of :data:`METHODS`.
        contact: rho_c parameters; ``None`` derives them from the model's mesh resolution
            (:meth:`ContactOptions.derived`).
        reliability: rho_p parameters.
        metric: ``"point-to-plane"`` or ``"point-to-point"`` (the paper's ``||v - u||^2``,
            which converges linearly and stalls a good part of an edge short on sampled
            surfaces; see docs/tracking.md).
        prediction: start each frame from a constant-velocity extrapolation of the two
            previous poses, or from the previous pose (the paper).
        strides: coarse-to-fine levels, each fitted to convergence from the last: at stride
            ``s`` every ``s``-th model and observed vertex is used (the last must be 1).
        criteria: when each level's ICP loop stops; ``None``: the metric's defaults
            (:meth:`ConvergenceCriteria.for_metric`).
        normal_radius: point-to-plane uses observed normals fitted over this radius, in model
            edges (:func:`~tracking.observation.fitted_normals`: robust to reconstruction
            noise); 0 uses the mesh's own vertex normals.
        model: how the first frame's mesh becomes the model (:mod:`tracking.template`).
    """

    method: str = "full"
    contact: ContactOptions | None = None
    reliability: ReliabilityOptions = field(default_factory=ReliabilityOptions)
    metric: str = "point-to-plane"
    prediction: str = "constant-velocity"
    strides: tuple[int, ...] = (4, 1)
    criteria: ConvergenceCriteria | None = None
    normal_radius: float = 3.0
    lm: LMOptions = field(default_factory=LMOptions)
    suspect: SuspectRule = field(default_factory=SuspectRule)
    model: TemplateOptions = field(default_factory=TemplateOptions)

    def __post_init__(self):
        if self.method not in METHODS:
            raise TrackingError(f"unknown method {self.method!r} (use {', '.join(METHODS)})")
        if self.metric not in METRICS:
            raise TrackingError(f"unknown metric {self.metric!r} (use {' or '.join(METRICS)})")
        if self.prediction not in PREDICTIONS:
            raise TrackingError(
                f"unknown prediction {self.prediction!r} (use {' or '.join(PREDICTIONS)})"
            )
        if not self.strides or any(int(s) != s or s < 1 for s in self.strides):
            raise TrackingError(f"strides must be whole numbers >= 1, not {self.strides}")
        if not self.normal_radius >= 0:
            raise TrackingError(f"normal_radius must be >= 0, not {self.normal_radius}")
        if self.strides[-1] != 1:
            raise TrackingError(f"the last stride must be 1 (all vertices), not {self.strides}")


@dataclass(frozen=True, eq=False)
class TrackedFrame:
    """One tracked frame.

    Attributes:
        pose: the fitted pose; ``joints``: ``(J, 3)`` its joint positions, metres.
        energy: Eq. 4 at the pose; ``rms``: the weighted RMS distance of its pairs, metres.
        iterations: correspondence refreshes; ``lm_steps``: accepted LM steps (both 0 for the
            model's own frame, whose pose is known; both summed over the starts tried).
        converged: the fit met its convergence criteria.
        status: ``"ok"``, ``"suspect"``, or ``"missing"`` (no usable observation: the previous
            pose carried forward, ``energy`` and ``rms`` NaN).
        start: where the kept fit started: ``"prediction"``, ``"previous"``, ``"last ok"`` (the
            last frame that was not suspect) or ``"rest"``.
        seconds: wall time of the frame; ``timings``: its seconds per stage (normals, search,
            jacobian, solve).
        reason: why a ``"missing"`` frame had no observation; ``None`` otherwise.
    """

    pose: Pose
    joints: np.ndarray
    energy: float
    rms: float
    iterations: int
    lm_steps: int
    converged: bool
    status: str
    start: str
    seconds: float
    timings: dict[str, float]
    reason: str | None = None


@dataclass(frozen=True)
class _Attempt:
    """One fit of a frame from one start, with its RMS residual (metres) and status."""

    origin: str
    result: FitResult
    rms: float
    status: str


class Tracker:
    """Tracks a skin-bone model through a sequence of observed frames.

    The first frame given is the model's own frame: its pose is the skeleton's (rest) pose.

    Args:
        index: builds the nearest-neighbour index of a point set (Open3D KD-trees by default).
    """

    def __init__(
        self,
        model: SkinBoneModel,
        options: TrackOptions | None = None,
        index: Callable[[np.ndarray], NeighbourIndex] = KnnIndex,
    ):
        self.model = model
        self.options = options or TrackOptions()
        self.space = PoseSpace(model.skeleton)
        self.index = index
        self.contact_options = self.options.contact or ContactOptions.derived(model.edge)
        uses_contact, uses_reliability = METHODS[self.options.method]
        uses_reliability &= model.zncc_informative
        self.weights = DataWeights(
            ContactWeights(model, self.contact_options, index) if uses_contact else None,
            self.options.reliability if uses_reliability else None,
        )
        self.criteria = self.options.criteria or ConvergenceCriteria.for_metric(self.options.metric)
        self.results: list[TrackedFrame] = []
        # Called after each level's fit (e.g. to advance a progress bar by its iterations).
        self.on_fit: Callable[[FitResult], None] = lambda result: None

    def step(self, observation: Observation) -> TrackedFrame:
        """Fit the next frame (the model's frame first) and remember it.

        A frame started from the constant-velocity prediction that comes out suspect is fitted
        again from the previous pose (motion can change abruptly: paper-cg's arms stop folding
        and start tilting at t8); the better fit is kept: not suspect first, then lower energy.
        """
        start = time.perf_counter()
        timings = Timings()
        with timings.measure("normals"):
            observation = self._with_fitted_normals(observation)
        with timings.measure("search"):
            observed = self.index(observation.points)
        if not self.results:
            tries = [self._attempt("rest", *self._reference(observation, observed, timings))]
        else:
            tries = []
            for origin, initial in self._starts():
                fitted = self._fit(observation, observed, initial, timings)
                tries.append(self._attempt(origin, *fitted))
                if tries[-1].status == "ok":
                    break
        best = min(tries, key=lambda a: (a.status != "ok", a.result.energy))
        frame = TrackedFrame(
            pose=best.result.pose,
            joints=self.space.joints(best.result.pose),
            energy=best.result.energy,
            rms=best.rms,
            iterations=sum(a.result.iterations for a in tries),
            lm_steps=sum(a.result.lm_steps for a in tries),
            converged=best.result.converged,
            status=best.status,
            start=best.origin,
            seconds=time.perf_counter() - start,
            timings=timings.as_dict(),
        )
        self.results.append(frame)
        return frame

    def fit_from(self, observation: Observation, pose: Pose) -> tuple[FitResult, float]:
        """One fit of ``observation`` started at ``pose``, outside the sequence (nothing is
        remembered): its result and weighted RMS residual, metres. Fits a skeleton to a frame
        from several starts (``data_tools.skeleton``)."""
        timings = Timings()
        observation = self._with_fitted_normals(observation)
        data, result = self._fit(observation, self.index(observation.points), pose, timings)
        return result, data.rms(result.pose)

    def _with_fitted_normals(self, observation: Observation) -> Observation:
        radius = self.options.normal_radius * self.model.edge
        if self.options.metric != "point-to-plane" or radius <= 0 or observation.normals is None:
            return observation
        normals = fitted_normals(observation.points, observation.normals, radius)
        return replace(observation, normals=normals)

    def carry(self, reason: str) -> TrackedFrame:
        """A frame with no usable observation: the previous pose carried forward, "missing".

        The next frame then starts from that pose without the velocity prediction.
        """
        if not self.results:
            raise TrackingError(f"the model's own frame has no observation: {reason}")
        previous = self.results[-1]
        frame = TrackedFrame(
            pose=previous.pose,
            joints=previous.joints,
            energy=float("nan"),
            rms=float("nan"),
            iterations=0,
            lm_steps=0,
            converged=False,
            status="missing",
            start="previous",
            seconds=0.0,
            timings={},
            reason=reason,
        )
        self.results.append(frame)
        return frame

    def _attempt(self, origin: str, data: DataTerm, result: FitResult) -> _Attempt:
        rms = data.rms(result.pose)
        return _Attempt(origin, result, rms, self._status(result.converged, rms))

    def _reference(
        self, observation: Observation, observed: NeighbourIndex, timings: Timings
    ) -> tuple[DataTerm, FitResult]:
        """The model's own frame: the rest pose, evaluated."""
        pose = self.space.rest()
        data, terms = self._terms(observation, observed, 1, timings)
        energy = sum(_refreshed(term, pose) for term in terms)
        return data, FitResult(pose, energy, 0, 0, True)

    def _fit(
        self, observation: Observation, observed: NeighbourIndex, pose: Pose, timings: Timings
    ) -> tuple[DataTerm, FitResult]:
        """Each level in turn from ``pose``; the last (stride 1) gives the energy."""
        iterations = lm_steps = 0
        for stride in self.options.strides:
            data, terms = self._terms(observation, observed, stride, timings)
            result = fit(
                terms,
                self.space,
                pose,
                lambda a, b, s=stride: self._displacement(a, b) / (self.model.edge * np.sqrt(s)),
                self.criteria,
                self.options.lm,
                timings,
            )
            self.on_fit(result)
            pose = result.pose
            iterations, lm_steps = iterations + result.iterations, lm_steps + result.lm_steps
        return data, FitResult(pose, result.energy, iterations, lm_steps, result.converged)

    def _terms(
        self, observation: Observation, observed: NeighbourIndex, stride: int, timings: Timings
    ) -> tuple[DataTerm, list[Term]]:
        """The data term (Eq. 4) of one frame at one level, and all the terms to minimise."""
        data = DataTerm(
            self.model,
            self.space,
            observation,
            self.weights,
            self.options.metric,
            stride,
            observed=observed,
            index=self.index,
            timings=timings,
        )
        return data, [data]

    def _starts(self) -> list[tuple[str, Pose]]:
        """Where to start the fit: the prediction, if there is one, then the previous pose,
        then (after a suspect frame) the last pose that was not suspect."""
        previous = self.results[-1]
        starts = [("previous", previous.pose)]
        if self.options.prediction == "constant-velocity" and len(self.results) >= 2:
            before = self.results[-2]
            if previous.status == "ok" and before.status == "ok":
                starts.insert(0, ("prediction", self.space.predict(previous.pose, before.pose)))
        last_ok = next(r for r in reversed(self.results) if r.status != "suspect")
        if last_ok.pose is not previous.pose:
            starts.append(("last ok", last_ok.pose))
        return starts

    def _displacement(self, a: Pose, b: Pose) -> float:
        """Largest distance (metres) a joint moves from pose ``a`` to pose ``b``.

        Joints, not vertices: turning a round limb about its own axis moves its surface but no
        joint, and the data barely constrain it, so vertices would keep creeping after the
        joints have settled.
        """
        return float(np.linalg.norm(self.space.joints(a) - self.space.joints(b), axis=1).max())

    def _status(self, converged: bool, rms: float) -> str:
        if not self.results:
            return "ok"
        earlier = [r.rms for r in self.results[1:] if r.status == "ok"]
        floor = self.options.suspect.floor_edges * self.model.edge
        baseline = max(float(np.median(earlier)) if earlier else 0.0, floor)
        ok = converged and rms <= self.options.suspect.jump * baseline
        return "ok" if ok else "suspect"


def _refreshed(term: Term, pose: Pose) -> float:
    term.refresh(pose)
    return term.energy(pose)
