"""`mvcap synth SCENE OUT`: render a synthetic capture with ground truth."""

from __future__ import annotations

import importlib
import sys
from pathlib import Path

from data_tools.capture import load_capture
from data_tools.outdir import fresh_output
from data_tools.selection import parse_resolution, select
from data_tools.summary import capture_summary
from data_tools.synth.scene import FrameStats, write_scene

SCENES = {"paper-cg": "paper_cg:make_paper_cg", "humanoid": "humanoid:make_humanoid"}


def make_scene(name: str, **options):
    """Build the named scene (modules are imported only when asked for)."""
    module, function = SCENES[name].split(":")
    return getattr(importlib.import_module(f"data_tools.synth.{module}"), function)(**options)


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
        help="paper-cg: the paper's three-arm benchmark; humanoid: a capsule human",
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
    from data_tools.errors import CaptureError

    if not 2 <= args.cameras <= 200:
        raise CaptureError(f"--cameras {args.cameras}: use 2 to 200 cameras")
    resolution = parse_resolution(args.resolution)
    scene = make_scene(args.scene, seed=args.seed, n_cameras=args.cameras, resolution=resolution)
    frames = select(range(len(scene.frame_ids)), args.frames)
    scene = scene.select(slice(frames[0], frames[-1] + 1, _step(frames)))
    done = [0]

    def progress(frame: str) -> None:
        done[0] += 1
        if not args.quiet:
            print(f"rendered frame {frame} ({done[0]}/{len(scene.frame_ids)})", file=sys.stderr)

    with fresh_output(args.out, args.force) as tmp:
        stats = write_scene(scene, tmp, seed=args.seed, progress=progress)
    print(capture_summary(load_capture(args.out)))
    print(stats_table(stats))
    return 0


def stats_table(stats: list[FrameStats]) -> str:
    rows = [
        "frame   min gap between non-adjacent parts   phantom volume (outside the body,"
        " inside every silhouette)"
    ]
    rows += [
        f"{s.frame}  {100 * s.min_gap:8.2f} cm{'  (contact)' if s.min_gap < 0.01 else '':11}"
        f"          {s.phantom_litres:6.1f} L"
        for s in stats
    ]
    return "\n".join(rows)


def _step(frames: list[int]) -> int:
    return frames[1] - frames[0] if len(frames) > 1 else 1
