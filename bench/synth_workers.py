"""`mvcap synth` with 1 and 2 local workers, interleaved in the same run.

    python -m bench synth_workers [--scene paper-cg] [--frames 0:6] [--cameras 15]
                                  [--resolution 1024x768] [--repeat 2]

Each variant renders the same frames into its own empty folder (`mvcap synth ... --workers N`
in its own process, so the cluster's start and each worker's first-frame set-up, the pixel rays
of every camera, are counted), ``--repeat`` times, interleaved 1, 2, 1, 2, ...; the medians are
kept. The captures of both must be identical. ``free_cores`` before and after (as in
``pipeline_workers``) says how many cores the machine gave. Writes
``out/bench/synth_workers.json``.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from bench.common import save
from bench.pipeline_workers import free_cores

ROOT = Path(__file__).resolve().parents[1]


def main(argv: list[str]) -> None:
    parser = argparse.ArgumentParser(prog="python -m bench synth_workers")
    parser.add_argument("--scene", default="paper-cg")
    parser.add_argument("--frames", default="0:6")
    parser.add_argument("--cameras", type=int, default=15)
    parser.add_argument("--resolution", default="1024x768")
    parser.add_argument("--repeat", type=int, default=2)
    args = parser.parse_args(argv)
    results = {"scene": args.scene, "frames": args.frames, "cameras": args.cameras}
    results |= {"resolution": args.resolution, "free_cores_before": free_cores()}
    results["load_average_start"] = [round(x, 2) for x in os.getloadavg()]
    seconds = {1: [], 2: []}
    with tempfile.TemporaryDirectory(prefix="bench-synth-") as tmp:
        for i in range(args.repeat):
            for workers in seconds:
                out = Path(tmp) / f"w{workers}-{i}"
                seconds[workers].append(_synth(args, out, workers))
                print(f"--workers {workers}, try {i + 1}: {seconds[workers][-1]:.1f} s", flush=True)
        results["identical"] = _same(Path(tmp) / "w1-0", Path(tmp) / "w2-0")
        n = len(list((Path(tmp) / "w1-0" / "images" / "cam00").glob("*.png")))
    results["rendered_frames"] = n
    for workers, times in seconds.items():
        median = float(np.median(times))
        results[f"workers_{workers}"] = {"seconds": [round(t, 1) for t in times]}
        results[f"workers_{workers}"] |= {"median_s": round(median, 1)}
        results[f"workers_{workers}"]["frames_per_min"] = round(60 * n / median, 2)
    results["speedup_2_to_1"] = round(
        results["workers_1"]["median_s"] / results["workers_2"]["median_s"], 2
    )
    results["free_cores_after"] = free_cores()
    results["load_average_end"] = [round(x, 2) for x in os.getloadavg()]
    print(results)
    print(f"saved {save('synth_workers', results)}")


def _synth(args, out: Path, workers: int) -> float:
    command = [sys.executable, "-m", "data_tools.cli", "synth", args.scene, str(out)]
    command += ["--frames", args.frames, "--cameras", str(args.cameras)]
    command += ["--resolution", args.resolution, "--workers", str(workers), "--quiet"]
    start = time.perf_counter()
    subprocess.run(command, check=True, cwd=ROOT, stdout=subprocess.DEVNULL)
    return time.perf_counter() - start


def _same(a: Path, b: Path) -> bool:
    files = sorted(p.relative_to(a) for p in a.rglob("*") if p.is_file())
    if files != sorted(p.relative_to(b) for p in b.rglob("*") if p.is_file()):
        return False
    return all((a / f).read_bytes() == (b / f).read_bytes() for f in files)
