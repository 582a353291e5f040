"""The memory this process may still use, and what a local worker process needs."""

from __future__ import annotations

import resource
from pathlib import Path

import psutil

# A worker process with mvcap's libraries loaded (NumPy, SciPy, Open3D, OpenCV, pycolmap,
# Dask): 454-498 MiB resident after a recon frame or a rendered one of 4 cameras at 160x120.
WORKER_BASE_BYTES = 460 * 2**20


def worker_bytes(pixels: int, bytes_per_pixel: int) -> int:
    """What a worker needs for a frame of ``pixels`` camera pixels (all its cameras'),
    at ``bytes_per_pixel`` a pixel on top of its libraries."""
    return WORKER_BASE_BYTES + pixels * bytes_per_pixel


def free_memory() -> int:
    """Bytes this process may still allocate: the machine's available memory, or less where
    the process's address-space limit (``ulimit -v``), its cgroup's limit or the Dask worker's
    memory limit leaves less."""
    process = psutil.Process()
    limits = [psutil.virtual_memory().available]
    soft, _ = resource.getrlimit(resource.RLIMIT_AS)
    if soft != resource.RLIM_INFINITY:
        limits.append(soft - process.memory_info().vms)
    limits.append(_cgroup_room())
    worker = _worker_limit()
    if worker:
        limits.append(worker - process.memory_info().rss)
    return max(0, min(limit for limit in limits if limit is not None))


def _cgroup_room() -> int | None:
    """What the cgroup (v2) memory limit leaves, ``None`` without one."""
    folder = Path("/sys/fs/cgroup")
    try:
        limit = (folder / "memory.max").read_text().strip()
        used = int((folder / "memory.current").read_text())
    except (OSError, ValueError):
        return None
    return None if limit == "max" else int(limit) - used


def _worker_limit() -> int | None:
    """The memory limit of the Dask worker running this task (``None`` outside one)."""
    try:
        from distributed import get_worker

        return get_worker().memory_manager.memory_limit
    except (ImportError, ValueError, AttributeError):
        return None
