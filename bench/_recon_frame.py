"""One frame reconstructed by the mvcap of a given source tree, for benchmarks that compare
two versions in the same run (run as a script, in its own process):

    python bench/_recon_frame.py TREE CAPTURE FRAME VOXEL OUT.npz

``TREE`` goes first on ``sys.path``, so its ``recon`` and ``data_tools`` are the ones imported;
only APIs both versions share are used. ``OUT.npz`` gets the mesh (``vertices``, ``faces``,
``zncc``, ``n_views``) and ``record``, a JSON string: seconds per stage (the ``seconds`` of
``reconstruct_frame``) and the process's peak resident memory (MiB).
"""

import json
import resource
import sys

tree, capture_dir, frame, voxel, out = sys.argv[1:6]
sys.path.insert(0, tree)

from dataclasses import replace  # noqa: E402

import numpy as np  # noqa: E402

from data_tools.capture.load import load_capture  # noqa: E402
from data_tools.reconstruction.frame import reconstruct_frame  # noqa: E402
from data_tools.reconstruction.options import ReconOptions  # noqa: E402

options = ReconOptions()
options = replace(options, hull=replace(options.hull, voxel=float(voxel)))
result = reconstruct_frame(load_capture(capture_dir), frame, options)
record = {
    "seconds": result.seconds,
    "peak_rss_mib": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024,
}
mesh = result.mesh
np.savez(
    out,
    vertices=mesh.vertices,
    faces=mesh.faces,
    zncc=mesh.attributes["zncc"],
    n_views=mesh.attributes["n_views"],
    record=json.dumps(record),
)
