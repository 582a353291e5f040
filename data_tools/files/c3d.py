"""C3D (biomechanics motion files): the tracked joints as points, for OpenSim, Visual3D, Mokka.

Written with the ``c3d`` package (pure Python) in the conventions of marker data: +Z up (mvcap's
world axes), millimetres, floating-point storage, one point per joint labelled with its name as
one ASCII word (:func:`data_tools.files.bvh.bvh_name`), at one fixed rate.
"""

from __future__ import annotations

import io
import warnings
from pathlib import Path

import c3d
import numpy as np

from data_tools.files.atomic import write_bytes
from data_tools.files.bvh import bvh_name


def write_c3d(path: Path, names: list[str], positions: np.ndarray, rate: float) -> None:
    """Write joint positions ``(T, J, 3)`` (metres, mvcap's axes) sampled at ``rate`` (Hz) as
    ``path`` in millimetres, through a temporary file and a rename."""
    writer = c3d.Writer(point_rate=float(rate), point_scale=-1.0, point_units="mm")
    points = np.zeros((positions.shape[1], 5), dtype=np.float32)
    frames = []
    for frame in np.asarray(positions, dtype=np.float64) * 1000.0:
        points = points.copy()
        points[:, :3] = frame  # columns 3, 4: residual 0 (a valid point), camera mask 0
        frames.append((points, np.zeros((0, 0), dtype=np.float32)))
    writer.add_frames(frames)
    writer.set_point_labels([bvh_name(name) for name in names])
    handle = io.BytesIO()
    with warnings.catch_warnings():  # c3d warns that a file of points has no analog data
        warnings.filterwarnings("ignore", message="No analog data")
        writer.write(handle)
    write_bytes(path, handle.getvalue())
