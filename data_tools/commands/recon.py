"""`mvcap recon CAPTURE OUT`: per-frame meshes with per-vertex ZNCC and visibility."""

from __future__ import annotations

from pathlib import Path

from data_tools.capture.selection import FRAMES_HELP
from data_tools.commands.flags import add_exclude_flag, camera_selection
from data_tools.commands.recon_flags import add_recon_flags, recon_options
from data_tools.commands.workers import add_worker_flags, execution

HELP = "reconstruct a mesh per frame (visual hull, refinement, ZNCC)"


def add_parser(subparsers) -> None:
    p = subparsers.add_parser(
        "recon",
        help=HELP,
        description="Reconstruct every selected frame of CAPTURE into OUT/meshes/<frame>.ply "
        "(vertex normals, zncc, n_views) with <frame>.vis.npz (camera names and the vertex x "
        "camera visibility) and <frame>.json (timings). Frames already complete in OUT are "
        "skipped unless --force; OUT made with other options is refused unless --force.",
    )
    p.add_argument("capture", type=Path, help="capture directory (needs masks/)")
    p.add_argument("out", type=Path, help="output directory")
    p.add_argument("--frames", help=FRAMES_HELP)
    add_exclude_flag(p)
    add_recon_flags(p)
    add_worker_flags(p, default="1")
    p.add_argument(
        "--force",
        action="store_true",
        help="redo frames that are already complete; accept other options than OUT's",
    )
    p.add_argument("--quiet", action="store_true", help="print only errors")
    p.set_defaults(run=run)


def run(args) -> int:
    from data_tools.pipeline.derived import removal_note
    from data_tools.pipeline.recon_step import FRAMES_RECORD
    from data_tools.pipeline.run import reconstruct_capture

    options = recon_options(args)
    how = execution(args, workers=1)
    say = (lambda _: None) if args.quiet else print

    def progress(outcome, frames: list[str]) -> None:
        where = f"recon: frame {outcome.frame} ({frames.index(outcome.frame) + 1}/{len(frames)})"
        if outcome.status == "kept":
            say(f"{where} already complete")
        elif outcome.status == "done":
            note = f" ({outcome.reason})" if outcome.reason else ""
            say(f"{where}: {outcome.vertices} vertices, {outcome.seconds:.1f} s{note}")

    cameras = camera_selection(args)
    outcomes = reconstruct_capture(
        args.capture,
        args.out,
        args.frames,
        options,
        how,
        progress,
        lambda names: print(f"recon: {removal_note(names)}"),
        cameras,
        on_workers=lambda note: print(f"recon: {note}"),
    )
    skipped = [o for o in outcomes if o.status == "skipped"]
    for outcome in skipped:
        print(f"recon: skipped frame {outcome.frame}: {outcome.reason}")
    say(
        f"recon: {len(outcomes) - len(skipped)} of {len(outcomes)} frames in {args.out}, "
        f"{len(skipped)} skipped (see {args.out / FRAMES_RECORD})"
    )
    return 0
