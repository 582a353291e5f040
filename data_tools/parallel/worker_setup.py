"""What every Dask worker does once, before its first task."""

from __future__ import annotations

from distributed.diagnostics.plugin import WorkerPlugin


class QuietNativeImports(WorkerPlugin):
    """Imports pycolmap in the worker's main thread, where its SIGTERM handler can be taken
    back (:func:`recon.calibration.colmap.load_pycolmap`). Imported first in a task's thread,
    it would keep its handler, and a worker ended by SIGTERM (its cluster closing, a stopped
    job) would print a native stack dump."""

    def setup(self, worker) -> None:
        from recon.calibration.colmap import load_pycolmap

        load_pycolmap()
