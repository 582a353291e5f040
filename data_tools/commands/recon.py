"""`mvcap recon CAPTURE OUT`: per-frame meshes with per-vertex ZNCC and visibility."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

from data_tools.capture import load_capture
from data_tools.errors import CaptureError
from data_tools.frames_runner import FrameOutcome, reconstruct_frames
from data_tools.reconstruct import RUN_RECORD, ReconOptions, earlier_frames, write_run_record
from data_tools.selection import select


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
    add_options(p)
    p.add_argument("--force", action="store_true", help="redo frames that are already complete")
    p.add_argument("--quiet", action="store_true", help="print only errors")
    p.set_defaults(run=run)


def add_options(p) -> None:
    """The reconstruction flags, shared by `mvcap recon` and `mvcap run`; each is ``None`` when
    not given, so that :func:`options_from_args` keeps the base value."""
    defaults = ReconOptions().hull
    p.add_argument(
        "--voxel",
        help="voxel size in metres, or auto: 3 pixels of the median camera footprint "
        f"at the subject (default {defaults.voxel}; about 1 cm on paper-cg)",
    )
    p.add_argument("--no-refine", action="store_true", default=None, help="keep the visual hull")
    p.add_argument(
        "--max-misses",
        type=int,
        help="silhouettes a point may fall outside, for noisy masks "
        f"(default {defaults.max_misses})",
    )


def options_from_args(args, base: ReconOptions | None = None) -> ReconOptions:
    """``base`` (default: the defaults) with the flags of :func:`add_options` that were given
    applied over it."""
    base = base or ReconOptions()
    hull = {}
    if args.voxel is not None:
        hull["voxel"] = _voxel(args.voxel)
    if args.max_misses is not None:
        if args.max_misses < 0:
            raise CaptureError("--max-misses must be >= 0")
        hull["max_misses"] = args.max_misses
    refine = base.refine if args.no_refine is None else not args.no_refine
    return replace(base, hull=replace(base.hull, **hull), refine=refine)


def _voxel(text: str) -> float | str:
    if text == "auto":
        return text
    try:
        voxel = float(text)
    except ValueError:
        raise CaptureError(f"--voxel {text!r}: expected a size in metres or auto") from None
    if not 0 < voxel < 10:
        raise CaptureError(f"--voxel {voxel}: expected metres, e.g. 0.01")
    return voxel


def run(args) -> int:
    options = options_from_args(args)
    capture = load_capture(args.capture)
    if not capture.has_masks:
        raise CaptureError(f"{args.capture}: no masks/: run `mvcap ingest {args.capture}` first")
    frames = select(capture.frames, args.frames)
    earlier = earlier_frames(args.out, options, args.force)
    say = (lambda _: None) if args.quiet else print
    position = {frame: i for i, frame in enumerate(frames, start=1)}

    def progress(outcome: FrameOutcome) -> None:
        where = f"recon: frame {outcome.frame} ({position[outcome.frame]}/{len(frames)})"
        if outcome.status == "kept":
            say(f"{where} already complete")
        elif outcome.status == "done":
            say(f"{where}: {outcome.vertices} vertices, {outcome.seconds:.1f} s")

    outcomes = reconstruct_frames(
        args.capture, args.out, frames, options, workers=1, force=args.force, on_outcome=progress
    )
    skipped = [o for o in outcomes if o.status == "skipped"]
    if len(skipped) == len(outcomes):
        more = f" ({len(skipped) - 1} more frames skipped)" if len(skipped) > 1 else ""
        raise CaptureError(
            f"no frame reconstructed: frame {skipped[0].frame}: {skipped[0].reason}{more}"
        )
    write_run_record(args.out, options, outcomes, earlier)
    for outcome in skipped:
        print(f"recon: skipped frame {outcome.frame}: {outcome.reason}")
    say(
        f"recon: {len(outcomes) - len(skipped)} of {len(outcomes)} frames in {args.out}, "
        f"{len(skipped)} skipped (see {args.out / RUN_RECORD})"
    )
    return 0
