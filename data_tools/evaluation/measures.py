"""Measures of a run against ground truth: joint errors, surface accuracy, ZNCC as an error
detector, and the timings the tracker recorded: functions of arrays, meshes and tracks, no I/O.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.stats import rankdata

from data_tools.errors import CaptureError
from data_tools.evaluation.options import SurfaceOptions
from data_tools.files.track import Track
from recon.mesh import Mesh
from recon.metrics import distance_to_mesh, sample_surface


@dataclass(frozen=True)
class JointErrors:
    """Distances between estimated and true joints over the frames both tracks hold.

    Attributes:
        frames: ``T`` frame ids, in the estimate's order; ``joints``: ``J`` joint names.
        errors: ``(T, J) float64`` Euclidean distances, metres.
    """

    frames: list[str]
    joints: list[str]
    errors: np.ndarray

    @property
    def per_frame(self) -> np.ndarray:
        """``(T,) float64``: the mean over joints per frame (the paper's Fig. 8), metres."""
        return self.errors.mean(axis=1)

    @property
    def per_joint(self) -> np.ndarray:
        """``(J,) float64``: the mean over frames per joint, metres."""
        return self.errors.mean(axis=0)


@dataclass(frozen=True)
class SurfaceScores:
    """One reconstructed frame against its true surface.

    Attributes:
        distances: ``(N,) float64`` distance of each reconstructed vertex to the true surface, m.
        accuracy_mean, accuracy_p90: mean and 90th percentile of ``distances``, metres.
        completeness: share (0-1) of the true surface within ``complete_within`` of the
            reconstruction.
    """

    distances: np.ndarray
    accuracy_mean: float
    accuracy_p90: float
    completeness: float


@dataclass(frozen=True)
class ZnccScores:
    """How well low ZNCC flags wrong vertices (farther than ``wrong_beyond`` from the truth).

    Attributes:
        auc: ROC AUC of ``-zncc`` as a detector of wrong vertices, ``None`` when the frame has
            no wrong vertex or no right one.
        median_right: median ZNCC of the right vertices seen by at least two cameras, ``None``
            when there is none.
        wrong, unseen: counts of wrong vertices and of vertices seen by fewer than two cameras.
    """

    auc: float | None
    median_right: float | None
    wrong: int
    unseen: int


def joint_errors(estimate: Track, truth: Track) -> JointErrors:
    """Per-frame, per-joint errors of ``estimate`` on the frames and joints ``truth`` shares.

    Joints are matched by name; every joint of the estimate must be in the truth.
    """
    missing = [name for name in estimate.joints if name not in truth.joints]
    if missing:
        raise CaptureError(f"joints {', '.join(missing)} of the track are not in the ground truth")
    frames = [f for f in estimate.frames if f in truth.frames]
    if not frames:
        raise CaptureError("the track and the ground truth share no frame")
    order = [truth.joints.index(name) for name in estimate.joints]
    est = np.stack([estimate.positions_of(f) for f in frames])
    true = np.stack([truth.positions_of(f)[order] for f in frames])
    return JointErrors(frames, list(estimate.joints), np.linalg.norm(est - true, axis=2))


def surface_scores(recon: Mesh, truth: Mesh, options: SurfaceOptions) -> SurfaceScores:
    """Accuracy (reconstruction to truth) and completeness (truth to reconstruction)."""
    if len(recon.faces) == 0 or len(truth.faces) == 0:
        raise CaptureError("cannot score a mesh without faces")
    distances = distance_to_mesh(truth, recon.vertices)
    samples = sample_surface(truth, options.spacing, np.random.default_rng(options.seed))
    covered = distance_to_mesh(recon, samples) <= options.complete_within
    return SurfaceScores(
        distances,
        float(distances.mean()),
        float(np.percentile(distances, 90)),
        float(np.mean(covered)),
    )


def zncc_scores(
    zncc: np.ndarray, n_views: np.ndarray, distances: np.ndarray, wrong_beyond: float
) -> ZnccScores:
    """Score ZNCC ``(N,)`` as a detector of vertices farther than ``wrong_beyond`` (metres)
    from the truth, given their ``distances`` ``(N,)``; ``n_views`` ``(N,) int``: cameras that
    see each vertex (unseen vertices keep the ZNCC of -1 that the tracker gives them)."""
    wrong = distances > wrong_beyond
    right_seen = zncc[~wrong & (n_views >= 2)]
    return ZnccScores(
        roc_auc(-np.asarray(zncc, dtype=np.float64), wrong),
        float(np.median(right_seen)) if right_seen.size else None,
        int(wrong.sum()),
        int(np.count_nonzero(n_views < 2)),
    )


def views_of(mesh: Mesh) -> np.ndarray:
    """``(N,) int``: the cameras that see each vertex (``n_views``); for meshes written without
    it, 2 where the vertex has a ZNCC and 0 where it is -1 (unseen)."""
    if "n_views" in mesh.attributes:
        return np.asarray(mesh.attributes["n_views"])
    return np.where(np.asarray(mesh.attributes["zncc"]) > -1, 2, 0)


def roc_auc(scores: np.ndarray, positives: np.ndarray) -> float | None:
    """Area under the ROC curve of ``scores`` ``(N,)`` (higher: more likely positive) for the
    ``(N,) bool`` labels ``positives``, as the Mann-Whitney rank statistic (ties count one
    half); ``None`` when either class is empty."""
    positives = np.asarray(positives, dtype=bool)
    n_pos = int(positives.sum())
    n_neg = positives.size - n_pos
    if n_pos == 0 or n_neg == 0:
        return None
    ranks = rankdata(scores)
    return float((ranks[positives].sum() - n_pos * (n_pos + 1) / 2) / (n_pos * n_neg))


def track_seconds(track: Track) -> dict[str, float]:
    """Frame id to the tracker's wall time for it (seconds), for frames that record one."""
    return {
        frame: float(extra["seconds"])
        for frame, extra in zip(track.frames, track.extras)
        if isinstance(extra.get("seconds"), (int, float))
    }


def summarise(frames: list[str], values: np.ndarray) -> dict:
    """Mean, median and worst (largest) of per-frame ``values`` ``(T,)``, and its frame."""
    worst = int(np.argmax(values))
    return {
        "mean": float(np.mean(values)),
        "median": float(np.median(values)),
        "worst": float(values[worst]),
        "worst_frame": frames[worst],
    }
