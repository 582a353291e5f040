"""`mvcap ingest CAPTURE`: videos to frames; masks by background subtraction or segmentation."""

from __future__ import annotations

from pathlib import Path

HELP = "decode videos/ into images/ and make masks/"


def add_parser(subparsers) -> None:
    from data_tools.ingest.masks import MaskOptions

    masks = MaskOptions()
    p = subparsers.add_parser(
        "ingest",
        help=HELP,
        description="Decode CAPTURE/videos/<cam>.* into images/<cam>/<frame>.png (frame = "
        "capture frame number) and make masks/ by background subtraction against "
        "background/<cam>.png or a background video. CAPTURE/ingest/<frame>.json records how "
        "each frame was made: a rerun keeps the frames made as it would make them (so an "
        "interrupted ingest resumes), makes the others again, and refuses to replace files it "
        "did not write unless --force. Without videos/, makes masks for the existing images.",
    )
    p.add_argument("capture", type=Path, help="capture directory")
    p.add_argument("--start", type=int, default=0, help="first capture frame (default 0)")
    p.add_argument("--stop", type=int, help="capture frame to stop before (default: the end)")
    p.add_argument("--stride", type=int, default=1, help="keep every Nth frame (default 1)")
    p.add_argument("--offsets", help="per-camera sync: cam=frames,... (video frame = frame + k)")
    p.add_argument(
        "--masks",
        choices=["background", "segmentation"],
        default="background",
        help="background: subtract the empty-room plate or video; segmentation: a person-"
        "segmentation model, no plate needed (the pose extra) (default %(default)s)",
    )
    p.add_argument(
        "--threshold",
        type=float,
        default=masks.threshold,
        help="mask threshold in noise standard deviations (default %(default)s)",
    )
    p.add_argument(
        "--shadow-min",
        type=float,
        default=masks.shadow_min,
        help="darkest brightness ratio taken for a shadow (default %(default)s)",
    )
    p.add_argument("--no-fill-holes", action="store_true", help="keep holes in the masks")
    p.add_argument(
        "--no-consistency",
        action="store_true",
        help="keep mask regions that the other cameras do not confirm",
    )
    p.add_argument("--force", action="store_true", help="rewrite frames and masks that exist")
    p.add_argument("--quiet", action="store_true", help="print only errors")
    p.set_defaults(run=run)


def run(args) -> int:
    from data_tools.commands.flags import named_by_flags
    from data_tools.ingest.frames import IngestOptions, ingest
    from data_tools.ingest.masks import MaskOptions
    from data_tools.ingest.sources import parse_offsets

    with named_by_flags():
        masks = MaskOptions(
            threshold=args.threshold, shadow_min=args.shadow_min, fill_holes=not args.no_fill_holes
        )
        options = IngestOptions(
            args.start,
            args.stop,
            args.stride,
            parse_offsets(args.offsets),
            masks,
            not args.no_consistency,
            args.force,
            args.masks,
        )
    ingest(args.capture, options, log=(lambda _: None) if args.quiet else print)
    return 0
