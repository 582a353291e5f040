"""`mvcap view OUT`: a run as a 3D timeline in the Rerun viewer (OUT/view.rrd)."""

from __future__ import annotations

from pathlib import Path

from data_tools.capture.selection import FRAMES_HELP
from data_tools.errors import CaptureError

HELP = "write a 3D timeline of a run (meshes, skeletons, cameras) for the Rerun viewer"


def add_parser(subparsers) -> None:
    p = subparsers.add_parser(
        "view",
        help=HELP,
        description="Write OUT/view.rrd, a Rerun recording of the run frame by frame on one "
        "timeline: the meshes coloured by ZNCC, the tracked skeleton (and the plain-ICP one of "
        "`mvcap eval --methods icp`, where it exists) and the cameras with their images. "
        "Prints the command that opens it; --serve opens the viewer where a display exists. "
        "Needs the view extra: pip install 'mvcap[view]'.",
    )
    p.add_argument("out", type=Path, help="output directory of recon/track")
    p.add_argument(
        "--capture", type=Path, help="the capture, for the cameras' images (default: OUT's)"
    )
    p.add_argument("--frames", help=FRAMES_HELP)
    p.add_argument(
        "--output", type=Path, metavar="FILE.rrd", help="where to write (default OUT/view.rrd)"
    )
    p.add_argument("--serve", action="store_true", help="also open the Rerun viewer on it")
    p.set_defaults(run=run)


def run(args) -> int:
    from data_tools.report.recording import open_viewer, write_recording

    if not args.out.is_dir():
        raise CaptureError(f"{args.out}: output directory not found")
    path = args.output or args.out / "view.rrd"
    print(write_recording(args.out, path, args.capture, args.frames))
    if args.serve:
        open_viewer(path)
    return 0
