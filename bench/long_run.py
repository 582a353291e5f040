"""A long sequence through `mvcap run`: time and memory per frame over hundreds of frames, the
files each frame reads and writes, and the report of the run.

    python -m bench long_run [--frames 600] [--cameras 6] [--resolution 320x240] [--voxel 0.03]
                             [--clip ../shared/data/cmu-mocap/002_07.bvh] [--workers 2]
                             [--cluster] [--keep DIR]
    python -m bench long_run --quick          # 60 frames, for checking

Renders ``--frames`` consecutive frames of a CMU clip on the capsule human (`mvcap synth bvh`,
``--workers`` processes), then `mvcap run` (recon on a LocalCluster of ``--workers``, tracking in
the driver), `mvcap eval` (the run's own track and meshes) and `mvcap report`, each timed. Per
frame it reads what the run itself records: the recon seconds and the resident memory of the
worker that made the frame (``meshes/<frame>.json``), the tracker's seconds (track.json) and the
driver's resident memory after each tracked frame (the run log). Flatness: the median of the last
100 frames over that of the first 100 (recon and tracking seconds); driver growth: its largest
resident memory over the tracking against the value after the first 100 tracked frames.
``--cluster`` also reconstructs the same frames in this process (``--workers 1``) and through
``--scheduler`` on a scheduler and 2 single-threaded workers started here, for frames per minute
and the overhead per frame. ``--keep DIR`` keeps (and reuses) the capture and the runs in DIR.
Writes ``out/bench/long_run.json`` and the figure docs/img/long-run.png.
"""

from __future__ import annotations

import argparse
import json
import os
import re
import shutil
import subprocess
import sys
import tempfile
import time
from datetime import datetime
from pathlib import Path

import numpy as np

from bench._long_run_cluster import dask_cluster, overhead_per_frame
from bench.common import save

ROOT = Path(__file__).resolve().parents[1]
CLIP = ROOT.parent / "shared" / "data" / "cmu-mocap" / "002_07.bvh"
FIGURE = ROOT / "docs" / "img" / "long-run.png"
WINDOW = 100  # frames compared at the start and the end


def main(argv: list[str]) -> None:
    parser = argparse.ArgumentParser(prog="python -m bench long_run")
    parser.add_argument("--frames", type=int, default=600)
    parser.add_argument("--quick", action="store_true", help="60 frames")
    parser.add_argument("--cameras", type=int, default=6)
    parser.add_argument("--resolution", default="320x240")
    parser.add_argument("--voxel", type=float, default=0.03)
    parser.add_argument("--clip", type=Path, default=CLIP)
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--cluster", action="store_true", help="also --workers 1, --scheduler")
    parser.add_argument("--keep", type=Path, help="folder for the capture and runs (reused)")
    args = parser.parse_args(argv)
    frames = 60 if args.quick else args.frames
    with tempfile.TemporaryDirectory(prefix="bench-long-") as tmp:
        root = args.keep or Path(tmp)
        root.mkdir(parents=True, exist_ok=True)
        results = {"frames": frames, "cameras": args.cameras, "resolution": args.resolution}
        results |= {"voxel": args.voxel, "workers": args.workers, "clip": args.clip.name}
        results["load_average_start"] = [round(x, 2) for x in os.getloadavg()]
        capture = root / f"capture-{frames}"
        results["synth"] = _synth(args, frames, capture)
        common = [str(capture), "--voxel", str(args.voxel), "--quiet", "--force"]
        out = root / f"run-{frames}"
        shutil.rmtree(out, ignore_errors=True)  # a fresh run: nothing kept from an earlier one
        results["run"] = _timed(
            ["run", common[0], str(out), *common[1:]], "--workers", args.workers
        )
        results["per_frame"] = per_frame(out)
        results["files"] = frame_files(capture, out)
        results["eval"] = _timed(["eval", str(out), "--gt", str(capture / "ground_truth")])
        results["report"] = _timed(["report", str(out)]) | report_size(out / "report")
        if args.cluster:
            results["cluster"] = _cluster(capture, root, common, frames)
        results["load_average_end"] = [round(x, 2) for x in os.getloadavg()]
        _figure(out, results, FIGURE)
    shown = results | {
        "per_frame": {k: v for k, v in results["per_frame"].items() if k != "curves"}
    }
    print(json.dumps(shown, indent=1))
    print(f"saved {save('long_run', results)}")


def _synth(args, frames: int, capture: Path) -> dict:
    if (capture / "ground_truth" / "scene.json").is_file():
        return {"kept": str(capture)}
    argv = ["synth", "bvh", str(args.clip), str(capture), "--start", "1", "--step", "1"]
    argv += ["--stop", str(frames + 1), "--cameras", str(args.cameras)]
    argv += ["--resolution", args.resolution, "--quiet", "--force"]
    return _timed(argv, "--workers", args.workers)


def _timed(argv: list[str], *extra) -> dict:
    """``mvcap ARGV`` in its own process: wall seconds."""
    start = time.perf_counter()
    command = [sys.executable, "-m", "data_tools.cli", *argv, *map(str, extra)]
    subprocess.run(command, check=True, cwd=ROOT, stdout=subprocess.DEVNULL)
    return {"seconds": round(time.perf_counter() - start, 1)}


def per_frame(out: Path) -> dict:
    """What the run recorded per frame, and the flatness and growth figures from it."""
    frames = [f["frame"] for f in json.loads((out / "track.json").read_text())["frames"]]
    track = json.loads((out / "track.json").read_text())["frames"]
    records = [json.loads((out / "meshes" / f"{f}.json").read_text()) for f in frames]
    recon_s = np.array([sum(r["seconds"].values()) for r in records])
    track_s = np.array([f["seconds"] for f in track])
    worker_rss = np.array([r["process"]["rss_mib"] for r in records])
    workers = {}
    for r in records:
        key = f"{r['process']['host']}:{r['process']['pid']}"
        entry = workers.setdefault(key, {"frames": 0, "first_rss_mib": r["process"]["rss_mib"]})
        entry["frames"] += 1
        entry["last_rss_mib"] = r["process"]["rss_mib"]
        entry["peak_rss_mib"] = r["process"]["peak_rss_mib"]
    driver, times = _driver_log(out)
    n = min(WINDOW, len(frames) // 3)
    return {
        "recon_seconds": _flatness(recon_s, n),
        "track_seconds": _flatness(track_s[1:], n),
        "workers": workers,
        "driver_rss_mib": {
            "after_first_frames": float(driver[n - 1]),
            "peak": float(driver.max()),
            "last": float(driver[-1]),
            "growth": round(float(driver.max() - driver[n - 1]), 1),
        },
        "track_wall_seconds": _flatness(np.diff(times), n),
        "curves": {
            "recon_s": recon_s.tolist(),
            "track_s": track_s.tolist(),
            "worker_rss_mib": worker_rss.tolist(),
            "driver_rss_mib": driver.tolist(),
        },
    }


def _flatness(values: np.ndarray, n: int) -> dict:
    first, last = float(np.median(values[:n])), float(np.median(values[-n:]))
    return {
        "median_first": round(first, 4),
        "median_last": round(last, 4),
        "last_over_first": round(last / first, 3),
        "median": round(float(np.median(values)), 4),
        "max": round(float(values.max()), 4),
        "window": n,
    }


def _driver_log(out: Path) -> tuple[np.ndarray, np.ndarray]:
    """The driver's resident MiB after each tracked frame and the times (s) of those lines."""
    log = sorted((out / "logs").glob("run-*.log"))[-1]
    rss, times = [], []
    for line in log.read_text().splitlines():
        if " tracked frame " in line and "driver " in line:
            stamp = datetime.strptime(line[:23], "%Y-%m-%d %H:%M:%S,%f")
            times.append(stamp.timestamp())
            rss.append(float(line.rsplit("driver ", 1)[1].split()[0]))
    return np.array(rss), np.array(times)


def frame_files(capture: Path, out: Path) -> dict:
    """MB each frame reads (its images and masks) and writes (its meshes/ files), the capture's
    calibration, and the run's track.json and motion.bvh."""
    plys = sorted(p.name[: -len(".ply")] for p in (out / "meshes").glob("*.ply"))
    frame = plys[len(plys) // 2]
    reads = sum(p.stat().st_size for p in capture.glob(f"*/*/{frame}.png"))
    writes = sum(p.stat().st_size for p in (out / "meshes").glob(f"{frame}.*"))
    return {
        "frame": frame,
        "reads_mb": round(reads / 1e6, 3),
        "writes_mb": round(writes / 1e6, 3),
        "calibration_mb": round(_size(capture / "calibration") / 1e6, 3),
        "track_json_mb": round((out / "track.json").stat().st_size / 1e6, 3),
        "motion_bvh_mb": round((out / "motion.bvh").stat().st_size / 1e6, 3),
        "meshes_mb": round(_size(out / "meshes") / 1e6, 1),
    }


def report_size(folder: Path) -> dict:
    return {
        "index_html_kb": round((folder / "index.html").stat().st_size / 1e3, 1),
        "folder_mb": round(_size(folder) / 1e6, 2),
        "images": len(list(folder.glob("*.png"))),
        "chromium_load_ms": page_load_ms(folder),
    }


def page_load_ms(folder: Path) -> float | None:
    """Milliseconds from navigation to the load event (every image decoded) of a copy of the
    page with a probe, in headless Chromium; ``None`` without Chromium."""
    chromium = shutil.which("chromium") or shutil.which("chromium-browser")
    if chromium is None:
        return None
    probe = folder / ".probe.html"
    script = (
        '<script>window.addEventListener("load", function () { document.body.setAttribute('
        '"data-load-ms", String(performance.now())); });</script>'
    )
    probe.write_text((folder / "index.html").read_text() + script)
    try:
        flags = ["--headless", "--no-sandbox", "--disable-gpu", "--dump-dom"]
        dom = subprocess.run(
            [chromium, *flags, probe.as_uri()], capture_output=True, text=True, timeout=120
        ).stdout
    finally:
        probe.unlink()
    found = re.search(r'data-load-ms="([\d.]+)"', dom)
    return round(float(found.group(1)), 1) if found else None


def _size(folder: Path) -> int:
    return sum(p.stat().st_size for p in folder.rglob("*") if p.is_file())


def _cluster(capture: Path, root: Path, common: list[str], frames: int) -> dict:
    """The same frames reconstructed in this process and through a 2-worker scheduler."""
    record = {}
    for label in ("in_process", "scheduler_2_workers"):
        out = root / f"recon-{label}-{frames}"
        shutil.rmtree(out, ignore_errors=True)
        argv = ["recon", common[0], str(out), *common[1:]]
        if label == "in_process":
            record[label] = _timed(argv, "--workers", 1)
        else:
            with dask_cluster(2) as address:
                record[label] = _timed(argv, "--scheduler", address)
        record[label] |= overhead_per_frame(
            out, record[label]["seconds"], 1 if "in" in label else 2
        )
        record[label]["frames_per_min"] = round(60 * frames / record[label]["seconds"], 1)
    return record


def _figure(out: Path, results: dict, path: Path) -> None:
    """Per-frame recon and tracking seconds and resident memory over the run."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    curves = results["per_frame"]["curves"]
    fig, (seconds, memory) = plt.subplots(2, 1, figsize=(9, 6), sharex=True)
    frames = np.arange(len(curves["recon_s"]))
    seconds.plot(frames, curves["recon_s"], lw=0.8, label="recon, in the worker")
    seconds.plot(frames, curves["track_s"], lw=0.8, label="tracking, in the driver")
    seconds.set_ylabel("seconds per frame")
    seconds.set_ylim(bottom=0)
    seconds.legend(loc="upper right", fontsize=9)
    seconds.set_title(f"{len(frames)} frames through mvcap run ({out.name})")
    memory.plot(frames, curves["worker_rss_mib"], ".", ms=2, label="recon worker after the frame")
    memory.plot(
        frames[: len(curves["driver_rss_mib"])],
        curves["driver_rss_mib"],
        lw=2,
        zorder=3,
        label="driver after the tracked frame",
    )
    memory.set_ylabel("resident memory (MiB)")
    memory.set_xlabel("frame")
    memory.set_ylim(bottom=0)
    memory.legend(loc="lower right", fontsize=9)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=90)
    plt.close(fig)
