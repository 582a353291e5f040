"""`--workers N` capped at the frames to do and at what the free memory holds, and said so
(issue 27, item 20): `--workers 16` on 4 frames started 16 processes (about 90 MB each) and
took 56 s instead of 7 s, and nothing capped `--workers 1000`."""

from __future__ import annotations

from pathlib import Path

import pytest

from data_tools.cli import main
from data_tools.parallel import runner


@pytest.fixture
def clusters(monkeypatch) -> list[int]:
    """The sizes of the local clusters started; one of more than 4 workers is refused rather
    than started (on code that does not cap them)."""
    sizes, start = [], runner.local_cluster

    def spy(workers: int):
        sizes.append(workers)
        assert workers <= 4, f"a local cluster of {workers} workers"
        return start(workers)

    monkeypatch.setattr(runner, "local_cluster", spy)
    return sizes


@pytest.fixture
def capture(tracked_run) -> Path:
    return tracked_run[0]


def test_workers_are_capped_at_the_frames_to_do(capture, tmp_path, capsys, clusters):
    out = tmp_path / "out"
    argv = ["run", str(capture), str(out), "--voxel", "0.05", "--quiet", "--workers", "16"]
    assert main(argv) == 0
    said = capsys.readouterr().out.splitlines()
    assert "workers      --workers 16: 2 local workers, one per frame to do (2)" in said
    assert clusters == [2]
    log = next((out / "logs").glob("run-*.log")).read_text()
    assert "--workers 16: 2 local workers, one per frame to do (2)" in log
    for name in ("000001.ply", "000001.json", "000001.vis.npz"):
        (out / "meshes" / name).unlink()
    assert main(argv) == 0
    said = capsys.readouterr().out.splitlines()
    assert "workers      --workers 16: in this process, one per frame to do (1)" in said
    assert clusters == [2]


def test_workers_are_capped_at_what_memory_holds(tmp_path, capsys, clusters, monkeypatch):
    monkeypatch.setattr(runner, "free_memory", lambda: 700 * 2**20)
    synth = ["synth", "paper-cg", str(tmp_path / "cap"), "--frames", "0:3", "--cameras", "4"]
    assert main([*synth, "--resolution", "96x72", "--quiet", "--workers", "1000"]) == 0
    said = capsys.readouterr().out.splitlines()
    assert said[0] == (
        "workers      --workers 1000: in this process, as many as the 0.7 GiB of free memory "
        "holds at 461 MiB a worker"
    )
    assert clusters == []
