"""`mvcap import-middlebury RING OUT`: a Middlebury stereo ring laid out as a one-frame capture."""

from __future__ import annotations

from pathlib import Path

from data_tools.errors import CaptureError

HELP = "lay out a Middlebury ring (e.g. dinoSparseRing) as a capture"


def add_parser(subparsers) -> None:
    p = subparsers.add_parser(
        "import-middlebury",
        help=HELP,
        description="Make a one-frame capture (images/, masks/ from a grey threshold, "
        "calibration/ as COLMAP text) from a Middlebury ring folder holding one *_par.txt and "
        "its PNG views. Then run `mvcap recon OUT OUT_RECON`.",
    )
    p.add_argument(
        "ring", type=Path, help="ring folder, e.g. ../shared/data/middlebury/dinoSparseRing"
    )
    p.add_argument("out", type=Path, help="capture directory to create")
    p.add_argument(
        "--threshold",
        type=float,
        help="grey level 0-255 above which a pixel is the object (default: from the image borders)",
    )
    p.add_argument("--force", action="store_true", help="replace OUT if it is not empty")
    p.set_defaults(run=run)


def run(args) -> int:
    from data_tools.files.atomic import replaced_folder
    from data_tools.ingest.middlebury import import_middlebury

    if args.threshold is not None and not 0 <= args.threshold < 255:
        raise CaptureError(f"--threshold {args.threshold}: expected a grey level 0-255")
    with replaced_folder(args.out, args.force) as tmp:
        names = import_middlebury(args.ring, tmp, args.threshold)
    print(f"capture {args.out}: {len(names)} cameras ({names[0]} .. {names[-1]}), 1 frame")
    return 0
