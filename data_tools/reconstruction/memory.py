"""How many voxels one frame's grid may have here: the memory free, over the bytes the
reconstruction's stages take per grid voxel.

Measured with tracemalloc on paper-cg and humanoid (6 cameras, 320x240) at 0.6-2 cm voxels,
peak bytes per voxel of the fine grid: the visual hull 27-35, the refinement 78-94 (its distance
transforms and smoothed fields), falling towards those figures as the grid grows. The budget
takes 40 and 100 and leaves a fifth of the free memory aside.
"""

from __future__ import annotations

from data_tools.parallel.memory import free_memory

HULL_BYTES_PER_VOXEL = 40
REFINE_BYTES_PER_VOXEL = 100
_USABLE = 0.8


# A recon worker's resident memory: 454-498 MiB after frames of 4 cameras at 160x120 and
# 7 cm voxels (the libraries, mostly), 550-680 MiB at 1 cm with 15 cameras at 1024x768
# (docs/pipeline.md): about 24 bytes more per camera pixel.
RECON_BYTES_PER_PIXEL = 24


def voxel_budget(refine: bool) -> int:
    """The most fine-grid voxels a frame may use (``refine``: with the refinement)."""
    per_voxel = REFINE_BYTES_PER_VOXEL if refine else HULL_BYTES_PER_VOXEL
    return int(_USABLE * free_memory() // per_voxel)
