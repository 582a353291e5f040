"""`mvcap recon CAPTURE OUT`: per-frame meshes with per-vertex ZNCC and visibility."""

from __future__ import annotations

import time
from pathlib import Path

from data_tools.capture import load_capture
from data_tools.errors import CaptureError
from data_tools.reconstruct import ReconOptions, frame_complete, reconstruct_frame, write_frame
from data_tools.selection import select
from recon.visual_hull import HullOptions


def add_parser(subparsers) -> None:
    p = subparsers.add_parser(
        "recon",
        help="reconstruct a mesh per frame (visual hull, refinement, ZNCC)",
        description="Reconstruct every selected frame of CAPTURE into OUT/meshes/<frame>.ply "
        "(vertex normals, zncc, n_views) with <frame>.vis.npz (camera names and the vertex x "
        "camera visibility) and <frame>.json (timings). Frames already complete in OUT are "
        "skipped unless --force.",
    )
    p.add_argument("capture", type=Path, help="capture directory (needs masks/)")
    p.add_argument("out", type=Path, help="output directory")
    p.add_argument("--frames", help="Python slice over the capture's frames, e.g. 0:10 or ::2")
    p.add_argument(
        "--voxel",
        default="auto",
        help="voxel size in metres, or auto: 3 pixels of the median camera footprint "
        "at the subject (default auto; about 1 cm on paper-cg)",
    )
    p.add_argument("--no-refine", action="store_true", help="keep the visual hull")
    p.add_argument(
        "--max-misses",
        type=int,
        default=0,
        help="silhouettes a point may fall outside, for noisy masks (default 0)",
    )
    p.add_argument("--force", action="store_true", help="redo frames that are already complete")
    p.add_argument("--quiet", action="store_true", help="print only errors")
    p.set_defaults(run=run)


def options_from_args(args) -> ReconOptions:
    voxel = args.voxel
    if voxel != "auto":
        try:
            voxel = float(voxel)
        except ValueError:
            raise CaptureError(f"--voxel {voxel!r}: expected a size in metres or auto") from None
        if not 0 < voxel < 10:
            raise CaptureError(f"--voxel {voxel}: expected metres, e.g. 0.01")
    if args.max_misses < 0:
        raise CaptureError("--max-misses must be >= 0")
    hull = HullOptions(voxel=voxel, max_misses=args.max_misses)
    return ReconOptions(hull=hull, refine=not args.no_refine)


def run(args) -> int:
    options = options_from_args(args)
    capture = load_capture(args.capture)
    if not capture.has_masks:
        raise CaptureError(f"{args.capture}: no masks/: run `mvcap ingest {args.capture}` first")
    frames = select(capture.frames, args.frames)
    say = (lambda _: None) if args.quiet else print
    for i, frame in enumerate(frames, start=1):
        if not args.force and frame_complete(args.out, frame):
            say(f"recon: frame {frame} ({i}/{len(frames)}) already complete")
            continue
        start = time.perf_counter()
        result = reconstruct_frame(capture, frame, options)
        write_frame(args.out, result, capture.camera_names)
        say(
            f"recon: frame {frame} ({i}/{len(frames)}): {result.mesh.n_vertices} vertices, "
            f"{time.perf_counter() - start:.1f} s"
        )
    return 0
