"""`mvcap synth SCENE OUT`: render a synthetic capture with ground truth."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from data_tools.capture.selection import FRAMES_HELP
from data_tools.commands.workers import add_worker_flags, execution
from data_tools.synth.registry import SCENES

HELP = "render a synthetic capture with ground truth"


def add_parser(subparsers) -> None:
    common = argparse.ArgumentParser(add_help=False)
    common.add_argument("--seed", type=int, default=0, help="random seed (textures, cameras)")
    common.add_argument(
        "--frames", help=f"the scene's {FRAMES_HELP}; a bvh scene's are its clip's frame numbers"
    )
    common.add_argument("--cameras", type=int, default=15, help="number of cameras (default 15)")
    common.add_argument("--resolution", default="1024x768", help="image size WxH (default XGA)")
    common.add_argument("--force", action="store_true", help="replace OUT if it is not empty")
    common.add_argument("--quiet", action="store_true", help="print only the summary")
    add_worker_flags(common, default="1", what="synth")
    p = subparsers.add_parser(
        "synth",
        help=HELP,
        description="Render a synthetic capture (images, exact masks, COLMAP calibration, "
        "skeleton.json, ground_truth/) headless with Open3D ray casting.",
    )
    scenes = p.add_subparsers(dest="scene", required=True, metavar="SCENE")
    for name, what in SCENES.items():
        scene = scenes.add_parser(name, parents=[common], help=what, description=what)
        if name == "bvh":
            scene.add_argument("clip", type=Path, help="BVH file (e.g. a CMU clip)")
            scene.add_argument("--start", type=int, default=1, help="first clip frame (1)")
            scene.add_argument("--stop", type=int, help="clip frame to stop before (the end)")
            scene.add_argument("--step", type=int, default=3, help="every Nth clip frame (3)")
            scene.add_argument(
                "--proportions",
                default="",
                help="a body unlike the clip's: factors on its limbs' lengths (arms, legs, "
                "torso) and its capsules' radii (radii, arms_radii, legs_radii, torso_radii), "
                "hands reaching past the palm's centre (metres), e.g. "
                "arms=1.2,legs=0.85,arms_radii=0.8,hands=0.08 (default: the clip's)",
            )
        scene.add_argument("out", type=Path, help="capture directory to create")
    p.set_defaults(run=run)


def run(args) -> int:
    from data_tools.capture.selection import parse_resolution
    from data_tools.synth.write import synthesise

    def progress(frame: str, done: int, total: int) -> None:
        if not args.quiet:
            print(f"rendered frame {frame} ({done}/{total})", file=sys.stderr)

    options = dict(seed=args.seed, n_cameras=args.cameras)
    options["resolution"] = parse_resolution(args.resolution)
    if args.scene == "bvh":
        from data_tools.synth.proportions import Proportions

        options |= dict(clip=args.clip, start=args.start, stop=args.stop, step=args.step)
        options["proportions"] = Proportions.parse(args.proportions)
    how = execution(args, workers=1)
    summary = synthesise(
        args.scene, args.out, options, args.frames, args.force, progress, how.workers, how.scheduler
    )
    print(summary)
    return 0
