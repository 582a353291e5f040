"""Metrics with known answers, and `mvcap eval` end to end on a tiny synthetic run."""

from __future__ import annotations

import csv
import json
import shutil

import numpy as np
import pytest

from data_tools.cli import main
from data_tools.errors import CaptureError
from data_tools.evaluation.measures import (
    SurfaceOptions,
    joint_errors,
    roc_auc,
    surface_scores,
    zncc_scores,
)
from data_tools.files.track import Track
from recon.mesh import Mesh


def grid_plane(size: float, step: float, z: float = 0.0, x_max: float | None = None) -> Mesh:
    """A square ``[0, size]^2`` (or ``[0, x_max] x [0, size]``) at height ``z``, triangulated."""
    n = round(size / step) + 1
    xs = np.linspace(0, size if x_max is None else x_max, n)
    ys = np.linspace(0, size, n)
    x, y = np.meshgrid(xs, ys, indexing="ij")
    vertices = np.column_stack([x.ravel(), y.ravel(), np.full(x.size, z)])
    index = np.arange(n * n).reshape(n, n)
    a, b, c, d = index[:-1, :-1], index[1:, :-1], index[1:, 1:], index[:-1, 1:]
    faces = np.vstack(
        [
            np.column_stack([a.ravel(), b.ravel(), c.ravel()]),
            np.column_stack([a.ravel(), c.ravel(), d.ravel()]),
        ]
    )
    return Mesh(vertices, faces)


@pytest.mark.parametrize("offset", [0.004, 0.007])
def test_a_mesh_offset_by_a_known_distance(offset):
    truth = grid_plane(0.5, 0.02)
    scores = surface_scores(grid_plane(0.5, 0.02, z=offset), truth, SurfaceOptions())
    assert scores.accuracy_mean == pytest.approx(offset, abs=1e-6)
    assert scores.accuracy_p90 == pytest.approx(offset, abs=1e-6)
    assert scores.completeness == 1.0
    farther = surface_scores(grid_plane(0.5, 0.02, z=0.015), truth, SurfaceOptions())
    assert farther.completeness == 0.0


def test_completeness_is_the_share_of_the_true_surface_covered():
    truth = grid_plane(0.5, 0.02)
    half = grid_plane(0.5, 0.02, x_max=0.25)
    scores = surface_scores(half, truth, SurfaceOptions(complete_within=0.001))
    assert scores.completeness == pytest.approx(0.5, abs=0.02)
    assert scores.accuracy_mean == pytest.approx(0.0, abs=1e-6)


def _track(positions, joints=("a", "b", "c"), frames=None) -> Track:
    positions = np.asarray(positions, dtype=np.float64)
    frames = frames or [f"{i:06d}" for i in range(len(positions))]
    return Track(list(joints), [-1, 0, 1], frames, positions)


def test_a_track_offset_by_a_known_vector():
    rng = np.random.default_rng(1)
    truth = _track(rng.normal(size=(5, 3, 3)))
    shifted = _track(truth.positions + np.array([0.03, -0.04, 0.0]))
    errors = joint_errors(shifted, truth)
    np.testing.assert_allclose(errors.errors, 0.05)
    np.testing.assert_allclose(errors.per_frame, 0.05)
    np.testing.assert_allclose(errors.per_joint, 0.05)


def test_joint_errors_match_joints_by_name_and_frames_by_id():
    rng = np.random.default_rng(2)
    truth = _track(rng.normal(size=(4, 3, 3)))
    order = [2, 0, 1]
    estimate = _track(
        truth.positions[1:, order],
        joints=[truth.joints[i] for i in order],
        frames=truth.frames[1:],
    )
    errors = joint_errors(estimate, truth)
    assert errors.frames == truth.frames[1:] and errors.joints == ["c", "a", "b"]
    np.testing.assert_allclose(errors.errors, 0.0, atol=1e-12)
    with pytest.raises(CaptureError, match="not in the ground truth"):
        joint_errors(_track(truth.positions, joints=("a", "b", "x")), truth)


def test_auc_of_perfect_reversed_tied_and_random_detectors():
    labels = np.array([0, 0, 0, 1, 1], dtype=bool)
    assert roc_auc(np.array([0.1, 0.2, 0.3, 0.8, 0.9]), labels) == 1.0
    assert roc_auc(np.array([0.9, 0.8, 0.7, 0.2, 0.1]), labels) == 0.0
    assert roc_auc(np.zeros(5), labels) == 0.5
    rng = np.random.default_rng(3)
    assert roc_auc(rng.random(20000), rng.random(20000) < 0.3) == pytest.approx(0.5, abs=0.03)
    assert roc_auc(np.arange(4.0), np.zeros(4, dtype=bool)) is None


def test_auc_equals_the_share_of_correctly_ordered_pairs():
    rng = np.random.default_rng(4)
    scores = rng.integers(0, 5, size=60).astype(float)  # many ties
    labels = rng.random(60) < 0.4
    pos, neg = scores[labels], scores[~labels]
    pairs = (pos[:, None] > neg[None, :]) + 0.5 * (pos[:, None] == neg[None, :])
    assert roc_auc(scores, labels) == pytest.approx(pairs.mean())


def test_zncc_scores_flag_far_vertices():
    distances = np.array([0.0, 0.005, 0.01, 0.03, 0.05, 0.001])
    zncc = np.array([0.9, 0.8, 0.7, 0.1, -1.0, -1.0])
    n_views = np.array([3, 3, 2, 2, 0, 1])
    scores = zncc_scores(zncc, n_views, distances, wrong_beyond=0.02)
    assert scores.wrong == 2 and scores.unseen == 2
    assert scores.median_right == pytest.approx(0.8)  # the unseen right vertex is left out
    assert scores.auc == pytest.approx(13 / 16)  # the far vertex at -1 ties the unseen near one


# ------------------------------------------------------------------ mvcap eval


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    """paper-cg frames 5-8 (the model's frame, then phantom volume, then contact at t8), 12
    cameras at 160x120 and 3 cm voxels: recon and track."""
    root = tmp_path_factory.mktemp("eval")
    capture, out = root / "cap", root / "out"
    args = ["synth", "paper-cg", str(capture), "--frames", "5:9", "--cameras", "12"]
    assert main([*args, "--resolution", "160x120", "--quiet"]) == 0
    assert main(["recon", str(capture), str(out), "--voxel", "0.03", "--quiet"]) == 0
    assert main(["track", str(capture), str(out), "--quiet"]) == 0
    return capture, out


def test_eval_scores_a_run_and_compares_methods(run, capsys):
    """Measured (joint error at t6, t7, t8 in cm, with 3 cm voxels): icp 2.00, 2.15, 1.01;
    full 0.63, 0.68, 0.42; ZNCC AUC 0.78-0.85."""
    capture, out = run
    assert (
        main(["eval", str(out), "--gt", str(capture / "ground_truth"), "--methods", "icp,full"])
        == 0
    )
    said = capsys.readouterr().out
    assert "joint error  icp" in said and "joint error  full" in said
    result = json.loads((out / "eval.json").read_text())
    assert set(result["tracks"]) == {"track", "icp", "full"}
    assert (out / "methods" / "icp" / "track.json").is_file()
    frames = ["000005", "000006", "000007", "000008"]
    assert result["frames"] == frames
    assert result["scene"] == {"phantom_frames": frames[1:], "contact_frames": ["000008"]}
    voxel_cm = 100 * result["voxel_m"]
    assert voxel_cm == pytest.approx(3.0)
    full = result["tracks"]["full"]["errors"]
    icp = result["tracks"]["icp"]["errors"]
    assert full["frames"] == frames == icp["frames"]
    assert result["tracks"]["track"]["errors"] == full  # the run's track is the default, full
    # full within a third of a voxel of the truth at every frame; at the phantom frames it beats
    # icp by a quarter of a voxel at least, and by 0.4 voxel on average
    assert max(full["mean_cm"]) < voxel_cm / 3, full
    gain = np.array(icp["mean_cm"][1:]) - np.array(full["mean_cm"][1:])
    assert np.all(gain > 0.1 * voxel_cm) and gain[:2].min() > 0.25 * voxel_cm, gain
    assert gain.mean() > 0.3 * voxel_cm, gain
    recon = result["reconstruction"]
    assert [r["frame"] for r in recon] == frames
    for row in recon:
        assert 0 < row["accuracy_mean_cm"] <= row["accuracy_p90_cm"]
        assert 50 < row["completeness_pct"] <= 100
        # low ZNCC points at the surface that is not the body's (the phantom, the hull)
        assert row["zncc_auc"] > 0.75, row
    assert set(result["recon_seconds"]["000006"]) >= {"hull", "photo_consistency"}
    assert result["skipped"] == {}
    with (out / "eval_methods.csv").open() as f:
        rows = list(csv.DictReader(f))
    assert [r["track"] for r in rows] == ["track", "icp", "full"]
    assert float(rows[2]["mean_cm"]) == pytest.approx(np.mean(full["mean_cm"]))
    with (out / "eval_joints.csv").open() as f:
        assert len(list(csv.DictReader(f))) == 3 * 4 * 4  # tracks x frames x joints
    with (out / "eval_frames.csv").open() as f:
        header = next(csv.reader(f))
    assert {"frame", "accuracy_mean_cm", "joint_error_icp_cm", "recon_hull_s"} <= set(header)


def test_eval_without_ground_truth_says_what_it_skipped(run, tmp_path, capsys):
    _, out = run
    assert main(["eval", str(out), "--quiet"]) == 0
    result = json.loads((out / "eval.json").read_text())
    assert result["skipped"]["joint_errors"] == "no --gt"
    assert result["skipped"]["reconstruction"] == "no --gt"
    assert "errors" not in result["tracks"]["track"] and result["recon_seconds"]
    assert "skipped      joint_errors: no --gt" in capsys.readouterr().out


def _one_line_error(capsys) -> str:
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "Traceback" not in err[0], err
    return err[0]


def test_eval_bad_input_is_one_line(run, tmp_path, capsys):
    capture, out = run
    assert main(["eval", str(tmp_path / "nowhere")]) == 1
    assert "output directory not found" in _one_line_error(capsys)
    assert (
        main(["eval", str(out), "--gt", str(capture / "ground_truth"), "--methods", "icp,x"]) == 1
    )
    assert "expected some of icp,rho_c,rho_p,full" in _one_line_error(capsys)
    assert main(["eval", str(out), "--methods", "icp"]) == 1
    assert "--methods needs the capture" in _one_line_error(capsys)


def test_methods_are_reused_only_while_made_from_the_same_inputs(run, tmp_path, capsys, dead_pid):
    """methods/<name>/ is kept while its provenance holds (same meshes, skeleton, settings,
    its files unchanged); other meshes, a damaged folder or a killed eval's half-written one
    are redone or removed (issue 16, item 3e)."""
    capture, made = run
    out = tmp_path / "out"
    shutil.copytree(made, out)
    shutil.rmtree(out / "methods", ignore_errors=True)  # an earlier test's
    argv = ["eval", str(out), "--gt", str(capture / "ground_truth"), "--methods", "icp"]
    assert main(argv) == 0
    assert "reusing" not in capsys.readouterr().out
    record = json.loads((out / "methods" / "icp" / "provenance.json").read_text())
    assert set(record["outputs"]) == {
        "track.json",
        "motion.bvh",
        "motion.glb",
        "joints.c3d",
        "model/model.ply",
        "model/skeleton.json",
    }
    assert main(argv) == 0
    assert "eval: method icp: reusing" in capsys.readouterr().out
    other = tmp_path / "other"
    argv_other = ["recon", str(capture), str(other), "--voxel", "0.12", "--no-refine", "--quiet"]
    assert main([*argv_other, "--frames", "8"]) == 0
    for suffix in (".ply", ".vis.npz", ".json"):
        shutil.copy(other / "meshes" / f"000008{suffix}", out / "meshes" / f"000008{suffix}")
    assert main(argv) == 0
    assert "reusing" not in capsys.readouterr().out
    (out / "methods" / "icp" / "motion.bvh").unlink()
    leftover = out / "methods" / f".icp.partial-{dead_pid}"
    leftover.mkdir()
    (leftover / "track.json").write_text("{")
    assert main(argv) == 0
    assert "reusing" not in capsys.readouterr().out
    assert sorted(p.name for p in (out / "methods").iterdir()) == ["icp"]
    assert (out / "methods" / "icp" / "motion.bvh").is_file()
