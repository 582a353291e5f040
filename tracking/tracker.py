"""Sequential tracking: the model's pose fitted to each frame in turn, from the previous one.

The paper's four methods differ only in the weights of Eq. 4: ``icp`` (rho_c = rho_p = 1),
``rho_c`` (contact only), ``rho_p`` (reliability only) and ``full`` (both).
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field, replace

import numpy as np

from checks.numbers import between, check, counts, positive
from tracking.errors import TrackingError
from tracking.keypoints import KeypointFrame, KeypointViews, Markers
from tracking.model import SkinBoneModel
from tracking.neighbours import KnnIndex, NeighbourIndex
from tracking.observation import Observation, fitted_normals
from tracking.pose import Pose, PoseSpace
from tracking.reseat import (
    Limb,
    LimbFit,
    ReseatOptions,
    limb_fit,
    limb_starts,
    limbs,
    lost_limbs,
)
from tracking.solver import ConvergenceCriteria, FitResult, LMOptions, fit
from tracking.template import TemplateOptions
from tracking.terms.base import Term
from tracking.terms.data import METRICS, DataTerm, DataWeights
from tracking.terms.keypoints import Balance, KeypointOptions, KeypointTerm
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

    def __post_init__(self):
        check(self, TrackingError, jump=positive(1e6), floor_edges=between(0, 100))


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
        keypoints: how 2D detections enter, where the tracker is given them
            (:mod:`tracking.terms.keypoints`).
        reseat: when a limb that has left the observed surface is started again
            (:mod:`tracking.reseat`).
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
    keypoints: KeypointOptions = field(default_factory=KeypointOptions)
    reseat: ReseatOptions = field(default_factory=ReseatOptions)

    def __post_init__(self):
        if self.method not in METHODS:
            raise TrackingError(f"unknown method {self.method!r} (use {', '.join(METHODS)})")
        if self.metric not in METRICS:
            raise TrackingError(f"unknown metric {self.metric!r} (use {' or '.join(METRICS)})")
        if self.prediction not in PREDICTIONS:
            raise TrackingError(
                f"unknown prediction {self.prediction!r} (use {' or '.join(PREDICTIONS)})"
            )
        if not self.strides:
            raise TrackingError("strides (): needs at least one level, the last 1")
        check(self, TrackingError, strides=counts(1, 1000), normal_radius=between(0, 100))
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
            last frame that was not suspect), ``"rest"``, or ``"reseat <joint> <k>"`` (a lost
            limb started again: :mod:`tracking.reseat`).
        lost: the joints of the limbs found lost after the first fit (started again);
            ``limbs``: how the kept fit's limbs meet the observed points (``None``: not
            looked at).
        seconds: wall time of the frame; ``timings``: its seconds per stage (normals, search,
            jacobian, solve).
        reason: why a ``"missing"`` frame had no observation; ``None`` otherwise.
        keypoint_px: the median pixel distance of the markers' projections from the used
            detections at the pose (``None``: the frame had no keypoints); ``mirrored``: the
            views whose detections were read with left and right exchanged.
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
    keypoint_px: float | None = None
    mirrored: tuple[int, ...] = ()
    lost: tuple[str, ...] = ()
    limbs: LimbFit | None = None

    @property
    def reseated(self) -> str | None:
        """The joint of the limb started again where the kept fit began (``None``: none)."""
        return self.start.split()[1] if self.start.startswith("reseat") else None


@dataclass(frozen=True)
class _Attempt:
    """One fit of a frame from one start, with its RMS residual (metres), status, and the
    keypoints' median residual (pixels, ``None`` without keypoints) and mirrored views."""

    origin: str
    result: FitResult
    rms: float
    status: str
    keypoint_px: float | None
    mirrored: tuple[int, ...]


class Tracker:
    """Tracks a skin-bone model through a sequence of observed frames.

    The first frame given is the model's own frame: its pose is the skeleton's (rest) pose.

    Args:
        index: builds the nearest-neighbour index of a point set (Open3D KD-trees by default).
        markers, views: the model's markers and the cameras of the keypoints that
            :meth:`step` may be given (both or neither).
    """

    def __init__(
        self,
        model: SkinBoneModel,
        options: TrackOptions | None = None,
        index: Callable[[np.ndarray], NeighbourIndex] = KnnIndex,
        markers: Markers | None = None,
        views: KeypointViews | None = None,
    ):
        if (markers is None) != (views is None):
            raise TrackingError("keypoints need both the markers and the views")
        self.model, self.markers, self.views = model, markers, views
        self.options = options or TrackOptions()
        self.space = PoseSpace(model.skeleton)
        self.limbs = limbs(model.skeleton)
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

    def step(
        self, observation: Observation, keypoints: KeypointFrame | None = None
    ) -> TrackedFrame:
        """Fit the next frame (the model's frame first) and remember it, to its detected
        ``keypoints`` too where they are given (and the tracker has markers).

        A frame started from the constant-velocity prediction that comes out suspect is fitted
        again from the previous pose (motion can change abruptly: paper-cg's arms stop folding
        and start tilting at t8); the better fit is kept: not suspect first, then lower energy.
        A limb the kept fit has lost is started again in other directions
        (:mod:`tracking.reseat`), kept by the same rule.
        """
        start = time.perf_counter()
        timings = Timings()
        with timings.measure("normals"):
            observation = self._with_fitted_normals(observation)
        with timings.measure("search"):
            observed = self.index(observation.points)
        seen = (observation, observed, self._keypoints(keypoints))
        if not self.results:
            tries = [self._attempt("rest", *self._reference(*seen, timings))]
        else:
            tries = []
            for origin, initial in self._starts():
                fitted = self._fit(*seen, initial, timings)
                tries.append(self._attempt(origin, *fitted))
                if tries[-1].status == "ok":
                    break
        best = min(tries, key=_preferred)
        limbs = self._limb_fit(best, observation, observed) if self.results else None
        lost = self._lost(limbs)
        if lost:
            best = self._reseated(lost, tries, seen, timings)
            limbs = self._limb_fit(best, observation, observed)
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
            keypoint_px=best.keypoint_px,
            mirrored=best.mirrored,
            lost=tuple(self.model.skeleton.names[limb.joint] for limb in lost),
            limbs=limbs,
        )
        self.results.append(frame)
        return frame

    def _limb_fit(
        self, attempt: _Attempt, observation: Observation, observed: NeighbourIndex
    ) -> LimbFit | None:
        if not self.options.reseat.enabled or not self.limbs:
            return None
        pose, points = attempt.result.pose, observation.points
        return limb_fit(
            self.model,
            self.space,
            pose,
            points,
            observed,
            self.limbs,
            self.options.reseat,
            self.index,
            self.model.zncc_informative,
        )

    def _lost(self, fit: LimbFit | None) -> list[Limb]:
        """The limbs ``fit`` shows lost (:func:`~tracking.reseat.lost_limbs`)."""
        if fit is None:
            return []
        earlier = [r.limbs for r in self.results[1:] if r.status == "ok" and r.limbs is not None]
        return lost_limbs(fit, earlier, self.limbs, self.options.reseat)

    def _reseated(self, lost: list[Limb], tries: list[_Attempt], seen: tuple, timings) -> _Attempt:
        """The frame's best fit once each ``lost`` limb is started again: its starts
        (:func:`~tracking.reseat.limb_starts`, from the best fit so far) fitted at the
        coarsest level, the lowest in energy fitted on to the end and added to ``tries``."""
        coarse = self.options.strides[:1]
        best = min(tries, key=_preferred)
        for limb in lost:
            starts = limb_starts(self.space, best.result.pose, limb)
            fits = [(o, self._fit(*seen, p, timings, coarse)[1]) for o, p in starts]
            origin, result = min(fits, key=lambda f: f[1].energy)
            tries.append(self._attempt(f"reseat {origin}", *self._fit(*seen, result.pose, timings)))
            best = min(tries, key=_preferred)
        return best

    def fit_from(self, observation: Observation, pose: Pose) -> tuple[FitResult, float]:
        """One fit of ``observation`` started at ``pose``, outside the sequence (nothing is
        remembered): its result and weighted RMS residual, metres. Fits a skeleton to a frame
        from several starts (``data_tools.skeleton``)."""
        timings = Timings()
        observation = self._with_fitted_normals(observation)
        terms, result = self._fit(observation, self.index(observation.points), None, pose, timings)
        return result, terms[0].rms(result.pose)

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

    def _attempt(self, origin: str, terms: list[Term], result: FitResult) -> _Attempt:
        rms = terms[0].rms(result.pose)
        status = self._status(result.converged, rms)
        if len(terms) == 1:
            return _Attempt(origin, result, rms, status, None, ())
        keypoints = terms[1]
        mirrored = tuple(int(v) for v in np.flatnonzero(keypoints.mirrored))
        return _Attempt(origin, result, rms, status, keypoints.residual_px(result.pose), mirrored)

    def _keypoints(self, keypoints: KeypointFrame | None) -> KeypointFrame | None:
        """The frame's keypoints where the tracker uses them: markers, a weight, detections."""
        if keypoints is None or self.markers is None or self.options.keypoints.weight == 0:
            return None
        return keypoints if keypoints.n_seen else None

    def _reference(
        self,
        observation: Observation,
        observed: NeighbourIndex,
        keypoints: KeypointFrame | None,
        timings: Timings,
    ) -> tuple[list[Term], FitResult]:
        """The model's own frame: the rest pose, evaluated."""
        pose = self.space.rest()
        terms = self._terms(observation, observed, keypoints, 1, timings, pose)
        energy = sum(_refreshed(term, pose) for term in terms)
        return terms, FitResult(pose, energy, 0, 0, True)

    def _fit(
        self,
        observation: Observation,
        observed: NeighbourIndex,
        keypoints: KeypointFrame | None,
        pose: Pose,
        timings: Timings,
        strides: tuple[int, ...] | None = None,
    ) -> tuple[list[Term], FitResult]:
        """Each level in turn from ``pose`` (``strides``: the options'); the last gives the
        energy."""
        iterations = lm_steps = 0
        for stride in strides or self.options.strides:
            terms = self._terms(observation, observed, keypoints, stride, timings, pose)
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
        return terms, FitResult(pose, result.energy, iterations, lm_steps, result.converged)

    def _terms(
        self,
        observation: Observation,
        observed: NeighbourIndex,
        keypoints: KeypointFrame | None,
        stride: int,
        timings: Timings,
        start: Pose,
    ) -> list[Term]:
        """The terms to minimise for one frame at one level from ``start``: the data term
        (Eq. 4) first, then the keypoint term where there are keypoints."""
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
        if keypoints is None:
            return [data]
        balance = Balance(
            lambda: float(data.pairs.weight.sum()),
            self._surface_noise(data, start),
            self.model.n_parts,
            self._keypoint_noise(),
            _seen_share(observation),
            data.rows,
        )
        term = KeypointTerm(
            self.space, self.markers, self.views, keypoints, balance, self.options.keypoints
        )
        return [data, term]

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

    def _noise(self) -> float:
        """The surface's noise, metres: the median RMS residual of the earlier tracked frames
        that were ``ok``, taken as at least ``suspect.floor_edges`` model edges."""
        earlier = [r.rms for r in self.results[1:] if r.status == "ok"]
        floor = self.options.suspect.floor_edges * self.model.edge
        return max(float(np.median(earlier)) if earlier else 0.0, floor)

    def _fitted_ok(self) -> bool:
        """Whether a tracked frame (not the model's own) is ``ok`` yet."""
        return any(r.status == "ok" for r in self.results[1:])

    def _surface_noise(self, data: DataTerm, start: Pose) -> float:
        """The surface's noise the keypoints are weighed against: :meth:`_noise`, or before any
        frame is ``ok`` the frame's own RMS residual at ``start`` (which the motion since the
        model's frame inflates; the floor alone had the first frame of a four-camera window
        weigh its keypoints 1700 times less than the rest and lose an elbow)."""
        if self._fitted_ok():
            return self._noise()
        data.refresh(start)
        return max(data.rms(start), self._noise())

    def _keypoint_noise(self) -> float:
        """The keypoints' noise, pixels: the median residual of the ``ok`` frames so far (the
        model's own frame included: its markers were placed from its keypoints)."""
        earlier = [
            r.keypoint_px
            for r in self.results
            if r.status == "ok" and r.keypoint_px is not None and np.isfinite(r.keypoint_px)
        ]
        return float(np.median(earlier)) if earlier else self.options.keypoints.floor_px

    def _status(self, converged: bool, rms: float) -> str:
        """``ok`` or ``suspect`` (see :class:`SuspectRule`); before any fitted frame is ``ok``
        there is no residual to have jumped from, and convergence alone decides (judged
        against half an edge, every frame of a four-camera hull, whose residual is a few
        centimetres from the start, was suspect)."""
        if not self.results:
            return "ok"
        if not self._fitted_ok():
            return "ok" if converged else "suspect"
        ok = converged and rms <= self.options.suspect.jump * self._noise()
        return "ok" if ok else "suspect"


def _preferred(attempt: _Attempt) -> tuple[bool, float]:
    """The order in which fits of a frame are kept: ``ok`` first, then the lower energy."""
    return attempt.status != "ok", attempt.result.energy


def _seen_share(observation: Observation) -> float:
    """The share of the observed vertices seen by two cameras (a ZNCC other than -1); 1
    without ZNCC."""
    if observation.zncc is None:
        return 1.0
    return float(np.mean(observation.zncc > -1))


def _refreshed(term: Term, pose: Pose) -> float:
    term.refresh(pose)
    return term.energy(pose)
