"""`mvcap run --scheduler` on a real `dask scheduler` and `dask worker` started on loopback."""

import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest

from data_tools.cli import main

DASK = Path(sys.executable).with_name("dask")
RUN = ["--voxel", "0.05", "--quiet"]


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def start(argv: list[str], log: Path) -> subprocess.Popen:
    with open(log, "wb") as fh:
        return subprocess.Popen(argv, stdout=fh, stderr=subprocess.STDOUT, start_new_session=True)


def wait_for_port(port: int, process: subprocess.Popen, log: Path, seconds: float = 60) -> None:
    deadline = time.monotonic() + seconds
    while time.monotonic() < deadline:
        assert process.poll() is None, f"dask scheduler exited: {log.read_text()[-2000:]}"
        with socket.socket() as s:
            if s.connect_ex(("127.0.0.1", port)) == 0:
                return
        time.sleep(0.2)
    raise AssertionError(f"dask scheduler did not listen on {port}: {log.read_text()[-2000:]}")


@pytest.fixture
def cluster(tmp_path):
    """The address of a scheduler with one single-threaded worker; both killed afterwards."""
    assert DASK.is_file(), f"{DASK} missing: install dask[distributed]"
    port = free_port()
    address = f"tcp://127.0.0.1:{port}"
    processes = []
    try:
        scheduler_log = tmp_path / "scheduler.log"
        scheduler = start(
            [str(DASK), "scheduler", "--host", "127.0.0.1", "--port", str(port), "--no-dashboard"],
            scheduler_log,
        )
        processes.append(scheduler)
        wait_for_port(port, scheduler, scheduler_log)
        worker = [str(DASK), "worker", address, "--nthreads", "1", "--nworkers", "1"]
        processes.append(start([*worker, "--no-dashboard"], tmp_path / "worker.log"))
        yield address
    finally:
        for process in processes:
            os.killpg(process.pid, signal.SIGKILL)
            process.wait()


def test_scheduler_gives_the_in_process_meshes(cluster, tmp_path):
    capture = tmp_path / "cap"
    argv = ["synth", "paper-cg", str(capture), "--frames", "6:9", "--cameras", "6"]
    assert main([*argv, "--resolution", "128x96", "--quiet"]) == 0
    local, remote = tmp_path / "local", tmp_path / "remote"
    assert main(["run", str(capture), str(local), "--workers", "1", *RUN]) == 0
    assert main(["run", str(capture), str(remote), "--scheduler", cluster, *RUN]) == 0
    names = sorted(p.name for p in (local / "meshes").iterdir())
    assert names == sorted(p.name for p in (remote / "meshes").iterdir())
    assert len([n for n in names if n.endswith(".ply")]) == 3
    for name in names:
        if name.endswith((".ply", ".vis.npz")):
            assert (remote / "meshes" / name).read_bytes() == (local / "meshes" / name).read_bytes()
    log = next((remote / "logs").glob("run-*.log")).read_text()
    assert f"recon on the Dask scheduler {cluster}" in log


def test_scheduler_without_workers_is_refused(tmp_path, capsys, monkeypatch):
    port = free_port()
    log = tmp_path / "scheduler.log"
    argv = [str(DASK), "scheduler", "--host", "127.0.0.1", "--port", str(port), "--no-dashboard"]
    scheduler = start(argv, log)
    try:
        wait_for_port(port, scheduler, log)
        monkeypatch.setattr("data_tools.parallel.runner.WAIT_FOR_WORKERS_S", 1)
        capture = tmp_path / "cap"
        synth = ["synth", "paper-cg", str(capture), "--frames", "0:1", "--cameras", "4"]
        assert main([*synth, "--resolution", "64x48", "--quiet"]) == 0
        out = tmp_path / "out"
        assert main(["run", str(capture), str(out), "--scheduler", f"tcp://127.0.0.1:{port}"]) == 1
        assert "no worker joined within 1 s" in capsys.readouterr().err
        assert not out.exists()
    finally:
        os.killpg(scheduler.pid, signal.SIGKILL)
        scheduler.wait()


def test_synth_on_the_scheduler_writes_the_in_process_capture(cluster, tmp_path):
    argv = ["paper-cg", "--frames", "5:8", "--cameras", "3", "--resolution", "64x48", "--quiet"]
    local, remote = tmp_path / "local", tmp_path / "remote"
    assert main(["synth", argv[0], str(local), *argv[1:]]) == 0
    assert main(["synth", argv[0], str(remote), *argv[1:], "--scheduler", cluster]) == 0
    files = sorted(p.relative_to(local) for p in local.rglob("*") if p.is_file())
    assert files == sorted(p.relative_to(remote) for p in remote.rglob("*") if p.is_file())
    assert len([f for f in files if f.parts[0] == "images"]) == 9
    for name in files:
        assert (remote / name).read_bytes() == (local / name).read_bytes(), name


def _worker_settings() -> tuple:
    import dask

    return dask.config.get("distributed.worker.profile.enabled"), os.environ["OMP_NUM_THREADS"]


def test_local_workers_run_single_threaded_without_the_profiler():
    """Dask's statistical profiler keeps call trees that grow a worker over a long run."""
    from dask.distributed import Client

    from data_tools.parallel.runner import local_cluster, run_frames

    with local_cluster(1) as cluster, Client(cluster) as client:
        assert list(client.run(_worker_settings).values()) == [(False, "1")]
        frames = [f"{i:06d}" for i in range(5)]
        results = run_frames(str.upper, frames, scheduler=cluster.scheduler_address)
        assert sorted(results) == frames
        # Released as read: the scheduler forgets the tasks (asynchronously, so give it time).
        deadline = time.monotonic() + 30
        while client.run_on_scheduler(lambda dask_scheduler: len(dask_scheduler.tasks)):
            assert time.monotonic() < deadline, "the scheduler still holds the tasks"
            time.sleep(0.1)
