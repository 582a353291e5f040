"""How many voxels one frame's grid may have here: the memory free, over the bytes the
reconstruction's stages take per grid voxel.

Measured with tracemalloc on paper-cg and humanoid (6 cameras, 320x240) at 0.6-2 cm voxels,
peak bytes per voxel of the fine grid: the visual hull 27-35, the refinement 78-94 (its distance
transforms and smoothed fields), falling towards those figures as the grid grows. The budget
takes 40 and 100 and leaves a fifth of the free memory aside.
"""

from __future__ import annotations

import resource
from pathlib import Path

import psutil

HULL_BYTES_PER_VOXEL = 40
REFINE_BYTES_PER_VOXEL = 100
_USABLE = 0.8


def voxel_budget(refine: bool) -> int:
    """The most fine-grid voxels a frame may use (``refine``: with the refinement)."""
    per_voxel = REFINE_BYTES_PER_VOXEL if refine else HULL_BYTES_PER_VOXEL
    return int(_USABLE * free_memory() // per_voxel)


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
