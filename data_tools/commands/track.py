"""`mvcap track CAPTURE OUT`: fit the skeleton to every frame's mesh (see docs/tracking.md)."""

from __future__ import annotations

import sys
from pathlib import Path

from data_tools.commands.flags import add_exclude_flag, camera_selection
from data_tools.commands.track_flags import add_track_flags, track_settings

HELP = "track the skeleton through the reconstructed meshes"


def add_parser(subparsers) -> None:
    p = subparsers.add_parser(
        "track",
        help=HELP,
        description="Build the skin-bone model from the first frame's mesh and skeleton.json, "
        "then fit it to each frame in turn (weighted bidirectional ICP, Levenberg-Marquardt). "
        "Writes OUT/track.json, OUT/motion.bvh and OUT/model/.",
    )
    p.add_argument("capture", type=Path, help="capture directory (with skeleton.json)")
    p.add_argument("out", type=Path, help="output directory; meshes are read from OUT/meshes")
    p.add_argument("--meshes", type=Path, help="read <frame>.ply from this folder instead")
    add_exclude_flag(p)
    add_track_flags(p)
    p.add_argument("--force", action="store_true", help="replace earlier tracking outputs")
    p.add_argument("--quiet", action="store_true", help="print only the summary")
    p.set_defaults(run=run)


def run(args) -> int:
    from data_tools.pipeline.run import track_capture
    from data_tools.track.summary import progress_line

    settings = track_settings(args)

    def show(frame: str, result) -> None:
        if not args.quiet:
            print(progress_line(frame, result), file=sys.stderr)

    meshes = args.meshes or args.out / "meshes"
    cameras = camera_selection(args)
    print(track_capture(args.capture, args.out, meshes, settings, args.force, show, cameras))
    return 0
