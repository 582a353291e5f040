"""`mvcap report OUT`: OUT/report/index.html, a self-contained page of a run's figures."""

from __future__ import annotations

from pathlib import Path

from data_tools.commands.flags import named_by_flags
from data_tools.errors import CaptureError
from data_tools.report.options import ReportOptions

HELP = "write an HTML report of a run (errors, timings, meshes, skeletons, calibration)"


def add_parser(subparsers) -> None:
    defaults = ReportOptions()
    p = subparsers.add_parser(
        "report",
        help=HELP,
        description="Write OUT/report/index.html with its PNG figures beside it: joint errors "
        "and reconstruction scores (from OUT/eval.json, see `mvcap eval`), seconds per stage, "
        "meshes coloured by ZNCC, the skeleton over the images, the mesh re-projected onto the "
        "masks and the camera layout. Parts whose inputs are missing are listed as not shown. "
        "An earlier report is replaced once the new one is complete.",
    )
    p.add_argument("out", type=Path, help="output directory of recon/track/eval")
    p.add_argument(
        "--capture",
        type=Path,
        help="the capture (default: the one OUT/eval.json names, else the one OUT/run.json "
        "records the meshes were made from)",
    )
    p.add_argument(
        "--frames",
        type=int,
        default=defaults.frames,
        help=f"frames per kind of frame figure, worst first (default {defaults.frames})",
    )
    p.set_defaults(run=run)


def run(args) -> int:
    from data_tools.report.build import write_report

    if not args.out.is_dir():
        raise CaptureError(f"{args.out}: output directory not found")
    with named_by_flags():
        options = ReportOptions(frames=args.frames)
    page = write_report(args.out, args.capture, options)
    print(f"report       {page}")
    return 0
