"""Helpers shared by the benchmarks: timing, peak memory, result files."""

from __future__ import annotations

import json
import resource
import time
import tracemalloc
from contextlib import contextmanager
from pathlib import Path

RESULTS = Path(__file__).resolve().parents[1] / "out" / "bench"


@contextmanager
def measured(record: dict, key: str):
    """Record wall seconds and peak traced Python/numpy allocations (MiB) under ``key``."""
    tracemalloc.start()
    start = time.perf_counter()
    try:
        yield
    finally:
        seconds = time.perf_counter() - start
        _, peak = tracemalloc.get_traced_memory()
        tracemalloc.stop()
        record[key] = {"seconds": round(seconds, 4), "peak_mib": round(peak / 2**20, 1)}


def max_rss_mib() -> float:
    """Peak resident memory of this process so far (MiB), native allocations included."""
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024


def save(name: str, results: dict) -> Path:
    RESULTS.mkdir(parents=True, exist_ok=True)
    path = RESULTS / f"{name}.json"
    path.write_text(json.dumps(results, indent=1) + "\n")
    return path
