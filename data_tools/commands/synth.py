"""`mvcap synth SCENE OUT`: render a synthetic capture with ground truth."""

from __future__ import annotations

import sys
from pathlib import Path

from data_tools.synth.registry import SCENES


def add_parser(subparsers) -> None:
    p = subparsers.add_parser(
        "synth",
        help="render a synthetic capture with ground truth",
        description="Render a synthetic capture (images, exact masks, COLMAP calibration, "
        "skeleton.json, ground_truth/) headless with Open3D ray casting.",
    )
    p.add_argument(
        "scene",
        choices=list(SCENES),
        help="; ".join(f"{name}: {what}" for name, what in SCENES.items()),
    )
    p.add_argument("out", type=Path, help="capture directory to create")
    p.add_argument("--seed", type=int, default=0, help="random seed (textures, cameras, noise)")
    p.add_argument("--frames", help="Python slice over the scene's frames, e.g. 6:11 (default all)")
    p.add_argument("--cameras", type=int, default=15, help="number of cameras (default 15)")
    p.add_argument("--resolution", default="1024x768", help="image size WxH (default 1024x768)")
    p.add_argument("--force", action="store_true", help="replace OUT if it is not empty")
    p.add_argument("--quiet", action="store_true", help="print only the summary")
    p.set_defaults(run=run)


def run(args) -> int:
    from data_tools.capture.selection import parse_resolution
    from data_tools.synth.write import synthesise

    def progress(frame: str, done: int, total: int) -> None:
        if not args.quiet:
            print(f"rendered frame {frame} ({done}/{total})", file=sys.stderr)

    resolution = parse_resolution(args.resolution)
    options = dict(seed=args.seed, n_cameras=args.cameras, resolution=resolution)
    print(synthesise(args.scene, args.out, options, args.frames, args.force, progress))
    return 0
