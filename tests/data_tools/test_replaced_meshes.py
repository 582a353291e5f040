"""Outputs made from meshes a recon replaced do not stay beside the new meshes, and every
command that writes OUT holds its lock (issue 27, item 12)."""

from __future__ import annotations

import fcntl
import shutil
from contextlib import contextmanager

import pytest

from data_tools.cli import main
from data_tools.files.jsonio import read_json
from data_tools.pipeline.record import LOCK

DERIVED = ["track.json", "motion.bvh", "model", "methods", "eval.json", "eval_frames.csv"]


@contextmanager
def holding(lock):
    """OUT's lock held as another process's command would hold it (flock on its own file
    description)."""
    with open(lock, "a") as handle:
        fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
        yield


@pytest.fixture
def evaluated(tracked_run, tmp_path):
    capture, reference = tracked_run
    out = tmp_path / "out"
    shutil.copytree(reference, out)
    gt = str(capture / "ground_truth")
    assert main(["eval", str(out), "--gt", gt, "--methods", "icp", "--quiet"]) == 0
    assert main(["report", str(out)]) == 0
    assert all((out / name).exists() for name in [*DERIVED, "report"])
    return capture, out


def test_recon_force_at_another_voxel_removes_what_the_old_meshes_made(evaluated, capsys):
    """The issue's probe: `recon --voxel 0.04 --force` over an OUT tracked at another voxel."""
    capture, out = evaluated
    capsys.readouterr()
    assert main(["recon", str(capture), str(out), "--voxel", "0.04", "--force", "--quiet"]) == 0
    said = capsys.readouterr().out
    assert "recon: removed track.json, motion.bvh" in said and "made from meshes" in said
    assert not any((out / name).exists() for name in [*DERIVED, "report"])
    state = read_json(out / "run.json")
    assert state["track_inputs"] is None and state["derived_from"] is None
    assert main(["report", str(out)]) == 0  # the new meshes alone, no old track beside them
    assert main(["run", str(capture), str(out), "--voxel", "0.04", "--quiet"]) == 0
    assert (out / "track.json").is_file()


def test_meshes_made_again_bit_for_bit_keep_what_was_made_from_them(evaluated, capsys):
    capture, out = evaluated
    (out / "meshes" / "000001.ply").write_bytes(b"ply\n")  # broken: made again, identical
    assert main(["recon", str(capture), str(out), "--voxel", "0.05", "--quiet"]) == 0
    assert "removed" not in capsys.readouterr().out
    assert all((out / name).exists() for name in DERIVED)


def test_a_recon_killed_after_changing_meshes_is_settled_by_the_next_command(evaluated):
    """A recon killed between its meshes and its removal leaves run.json saying it runs; the
    next command that takes the lock removes the stale outputs."""
    capture, out = evaluated
    assert main(["recon", str(capture), str(out / "other"), "--voxel", "0.04", "--quiet"]) == 0
    from data_tools.pipeline.derived import recon_starts

    recon_starts(out)
    shutil.copy(out / "other" / "meshes" / "000001.ply", out / "meshes" / "000001.ply")
    shutil.rmtree(out / "other")
    assert main(["report", str(out)]) == 0
    assert not (out / "track.json").exists() and not (out / "eval.json").exists()


@pytest.mark.parametrize(
    "argv",
    [
        ["eval", "{out}", "--gt", "{cap}/ground_truth"],
        ["report", "{out}"],
        ["track", "{cap}", "{out}", "--force"],
        ["recon", "{cap}", "{out}", "--voxel", "0.05", "--force"],
    ],
    ids=["eval", "report", "track", "recon"],
)
def test_every_command_that_writes_out_waits_for_its_lock(tracked_run, tmp_path, capsys, argv):
    capture, reference = tracked_run
    out = tmp_path / "out"
    shutil.copytree(reference, out)
    argv = [part.format(out=out, cap=capture) for part in argv]
    with holding(out / LOCK):
        assert main(argv) == 1
    assert f"{out}: another" in capsys.readouterr().err  # (track and recon held it before)


def test_track_reads_the_meshes_under_the_lock(tracked_run, tmp_path, monkeypatch):
    """`recon --force` while `track` digests the meshes must be locked out (it was not: the
    digest was taken before the lock)."""
    import data_tools.pipeline.run as run

    capture, reference = tracked_run
    out = tmp_path / "out"
    shutil.copytree(reference, out)
    fingerprint, seen = run.track_fingerprint, []

    def while_locked(*args):
        try:
            with holding(out / LOCK):
                seen.append("unlocked")
        except BlockingIOError:
            seen.append("locked")
        return fingerprint(*args)

    monkeypatch.setattr(run, "track_fingerprint", while_locked)
    assert main(["track", str(capture), str(out), "--force", "--quiet"]) == 0
    assert seen == ["locked"]


def test_a_new_track_removes_the_scores_and_report_of_the_old_one(evaluated, capsys):
    """`track --method icp --force` after eval and report: their scores and pictures were of
    the earlier track."""
    capture, out = evaluated
    capsys.readouterr()
    argv = ["track", str(capture), str(out), "--method", "icp", "--force", "--quiet"]
    assert main(argv) == 0
    assert "removed report, eval.json" in capsys.readouterr().out
    assert not (out / "eval.json").exists() and not (out / "report").exists()
    assert (out / "methods" / "icp" / "track.json").is_file()  # made from the meshes alone
