"""`mvcap info CAPTURE`: validate a capture and print its summary."""

from __future__ import annotations

from pathlib import Path

HELP = "validate a capture and summarise it"


def add_parser(subparsers) -> None:
    p = subparsers.add_parser(
        "info",
        help=HELP,
        description="Load and validate a capture directory (calibration, images, masks, skeleton) "
        "and print cameras, frames, resolution, calibration source and skeleton.",
    )
    p.add_argument("capture", type=Path, help="capture directory")
    p.set_defaults(run=run)


def run(args) -> int:
    from data_tools.capture.load import load_capture
    from data_tools.capture.summary import capture_summary

    print(capture_summary(load_capture(args.capture)))
    return 0
