"""A Dask scheduler and workers started as separate processes (as on a cluster), and the overhead
per frame of a recon run measured against the seconds its frames record."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
import time
from contextlib import contextmanager
from pathlib import Path

# As mvcap's own LocalCluster: single-threaded numpy and Open3D, no statistical profiler.
WORKER_ENV = {var: "1" for var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS")}
WORKER_ENV["DASK_DISTRIBUTED__WORKER__PROFILE__ENABLED"] = "False"


@contextmanager
def dask_cluster(workers: int):
    """``dask scheduler`` and ``dask worker --nworkers workers --nthreads 1`` processes on this
    machine; yields the scheduler's address once every worker has joined."""
    dask = Path(sys.executable).with_name("dask")
    with tempfile.TemporaryDirectory(prefix="bench-dask-") as tmp:
        file = Path(tmp) / "scheduler.json"
        env = {**os.environ, **WORKER_ENV}
        quiet = dict(stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, env=env)
        scheduler = subprocess.Popen(
            [
                dask,
                "scheduler",
                "--scheduler-file",
                file,
                "--port",
                "0",
                "--dashboard-address",
                ":0",
            ],
            **quiet,
        )
        while not file.is_file():
            time.sleep(0.2)
        worker = subprocess.Popen(
            [
                dask,
                "worker",
                "--scheduler-file",
                file,
                "--nworkers",
                str(workers),
                "--nthreads",
                "1",
            ],
            **quiet,
        )
        try:
            from dask.distributed import Client

            address = json.loads(file.read_text())["address"]
            with Client(address) as client:
                client.wait_for_workers(workers, timeout=120)
            yield address
        finally:
            for process in (worker, scheduler):
                process.terminate()
                process.wait(timeout=60)


def overhead_per_frame(out: Path, seconds: float, workers: int) -> dict:
    """The frames' own seconds (``meshes/<frame>.json``) against the run's wall ``seconds`` on
    ``workers`` slots: ``(wall * workers - sum of frame seconds) / frames``."""
    records = [json.loads(p.read_text()) for p in Path(out, "meshes").glob("*.json")]
    work = sum(sum(r["seconds"].values()) for r in records)
    return {
        "frames_done": len(records),
        "frame_seconds_sum": round(work, 1),
        "overhead_per_frame_s": round((seconds * workers - work) / len(records), 3),
    }
