"""Recon throughput with 1 and 2 local Dask workers, and the Dask path's overhead, in one run.

    python -m bench pipeline_workers [--resolution 512x384] [--cameras 15] [--frames 0:8]
                                     [--tiny-frames 0:4] [--repeat 2]

``throughput`` renders paper-cg at ``--resolution`` and reconstructs ``--frames`` (voxel: auto)
in this process, on a fresh LocalCluster of 1 worker and on one of 2 workers (made as `mvcap run`
makes them), each ``--repeat`` times, interleaved, keeping the fastest; frames per minute count
the cluster's start, which is also given alone. ``overhead`` compares, on a tiny capture (6
cameras, 160x120, 3 cm voxels) where a frame is little work, in-process with one Dask worker:
its first run (start, imports and capture load included) and a second, warm run on the same
cluster. Every run writes to its own empty folder, and all its frames must come out ``done``.
``free_cores`` before and after says how many cores the machine actually gave (a shared machine
may give fewer than it has): read the 2-worker ratio against it.
"""

from __future__ import annotations

import argparse
import contextlib
import io
import os
import tempfile
import time
from concurrent.futures import ProcessPoolExecutor
from dataclasses import replace
from pathlib import Path

from bench.common import save
from data_tools.capture.load import load_capture
from data_tools.capture.selection import parse_resolution
from data_tools.cli import main as mvcap
from data_tools.parallel.runner import local_cluster
from data_tools.reconstruction.frames import reconstruct_frames
from data_tools.reconstruction.options import ReconOptions

TINY = {"cameras": 6, "resolution": (160, 120), "voxel": 0.03}


def main(argv: list[str]) -> None:
    parser = argparse.ArgumentParser(prog="python -m bench pipeline_workers")
    parser.add_argument("--resolution", default="512x384", help="throughput images (512x384)")
    parser.add_argument("--cameras", type=int, default=15, help="throughput cameras (15)")
    parser.add_argument("--frames", default="0:8", help="throughput frames (0:8)")
    parser.add_argument("--tiny-frames", default="0:4", help="overhead frames (0:4)")
    parser.add_argument("--repeat", type=int, default=2, help="tries of each variant (2)")
    args = parser.parse_args(argv)
    with tempfile.TemporaryDirectory(prefix="bench-pipeline-") as tmp:
        root = Path(tmp)
        results = {
            "cores": len(os.sched_getaffinity(0)),
            "free_cores_before": free_cores(),
            "throughput": throughput(
                root, args.cameras, parse_resolution(args.resolution), args.frames, args.repeat
            ),
            "overhead": overhead(root, args.tiny_frames),
            "free_cores_after": free_cores(),
        }
    print(f"saved {save('pipeline_workers', results)}")


def throughput(
    root: Path, cameras: int, resolution: tuple[int, int], frames: str, repeat: int
) -> dict:
    """Each variant ``repeat`` times, interleaved (other load on the machine hits them alike);
    the fastest of each is kept."""
    capture, ids = _capture(root / "throughput", cameras, resolution, frames)
    record = {"cameras": cameras, "resolution": list(resolution), "frames": len(ids)}
    runs = {
        "in_process": lambda out: _in_process(capture, out, ids, ReconOptions()),
        "dask_1_worker": lambda out: _on_cluster(1, capture, [out], ids, ReconOptions())[0],
        "dask_2_workers": lambda out: _on_cluster(2, capture, [out], ids, ReconOptions())[0],
    }
    tries = {label: [] for label in runs}
    for i in range(repeat):
        for label, run in runs.items():
            tries[label].append(run(root / f"out-{label}-{i}"))
            print(f"throughput {label}, try {i + 1}: {tries[label][-1]}")
    for label, times in tries.items():
        best = min(times, key=lambda t: t["seconds"])
        record[label] = best | {"frames_per_min": _rate(ids, best["seconds"])}
        record[label]["all_seconds"] = [t["seconds"] for t in times]
    record["ratio_2_to_1_workers"] = round(
        record["dask_1_worker"]["seconds"] / record["dask_2_workers"]["seconds"], 2
    )
    print(f"2 workers / 1 worker: {record['ratio_2_to_1_workers']}x the frames per minute")
    return record


def overhead(root: Path, frames: str) -> dict:
    """In-process against one Dask worker on the tiny capture: the cluster's start, a cold run
    (the worker imports mvcap and loads the capture) and a warm one on the same cluster."""
    capture, ids = _capture(root / "tiny", TINY["cameras"], TINY["resolution"], frames)
    options = replace(ReconOptions(), hull=replace(ReconOptions().hull, voxel=TINY["voxel"]))
    cold, warm = _on_cluster(1, capture, [root / "tiny-cold", root / "tiny-warm"], ids, options)
    record = {
        "cameras": TINY["cameras"],
        "resolution": list(TINY["resolution"]),
        "frames": len(ids),
        "in_process": _in_process(capture, root / "tiny-in", ids, options),
        "dask_cold": cold,
        "dask_warm": {"seconds": warm["seconds"]},
    }
    base = record["in_process"]["seconds"]
    record["overhead_first_run_s"] = round(cold["seconds"] - base, 2)
    record["overhead_per_frame_warm_s"] = round((warm["seconds"] - base) / len(ids), 3)
    print(f"overhead on {len(ids)} tiny frames: {record}")
    return record


def free_cores(workers: int = 2) -> float:
    """How many cores the machine gives this run now: ``workers`` times the seconds of one
    fixed pure-Python loop alone over those of ``workers`` copies run at once in processes
    (2.0 on an idle 2-core machine, 1.0 when other jobs fill one core)."""
    with ProcessPoolExecutor(workers) as pool:
        pool.submit(_spin).result()  # start the processes before timing
        alone = pool.submit(_spin).result()
        together = [f.result() for f in [pool.submit(_spin) for _ in range(workers)]]
    cores = round(workers * alone / max(together), 2)
    print(f"free cores: {cores} (one loop {alone:.2f} s, {workers} at once {max(together):.2f} s)")
    return cores


def _spin(n: int = 10_000_000) -> float:
    start = time.perf_counter()
    total = 0
    for i in range(n):
        total += i
    return time.perf_counter() - start


def _capture(folder: Path, cameras: int, resolution: tuple[int, int], frames: str):
    argv = ["synth", "paper-cg", str(folder), "--cameras", str(cameras), "--frames", frames]
    with contextlib.redirect_stdout(io.StringIO()):
        assert mvcap([*argv, "--resolution", f"{resolution[0]}x{resolution[1]}", "--quiet"]) == 0
    return folder, load_capture(folder).frames


def _in_process(capture: Path, out: Path, frames: list[str], options: ReconOptions) -> dict:
    start = time.perf_counter()
    _check(reconstruct_frames(capture, out, frames, options, workers=1))
    return {"seconds": round(time.perf_counter() - start, 2)}


def _on_cluster(
    workers: int, capture: Path, outs: list[Path], frames: list[str], options: ReconOptions
) -> list[dict]:
    """Seconds of each run into ``outs`` in turn on one fresh LocalCluster made as `mvcap run`
    makes it; the first run's record also has the cluster's start (``start_s``), which its
    ``seconds`` include."""
    start = time.perf_counter()
    records = []
    with local_cluster(workers) as cluster:
        started = time.perf_counter() - start
        for out in outs:
            begin = time.perf_counter()
            _check(
                reconstruct_frames(
                    capture, out, frames, options, scheduler=cluster.scheduler_address
                )
            )
            records.append({"seconds": round(time.perf_counter() - begin, 2)})
    records[0] = {
        "seconds": round(records[0]["seconds"] + started, 2),
        "start_s": round(started, 2),
    }
    return records


def _check(outcomes) -> None:
    bad = [o for o in outcomes if o.status != "done"]
    assert not bad, f"frames not reconstructed: {bad}"


def _rate(frames: list[str], seconds: float) -> float:
    return round(60 * len(frames) / seconds, 2)
