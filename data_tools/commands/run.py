"""`mvcap run CAPTURE OUT`: reconstruct every frame, then track; resumable (docs/pipeline.md)."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

from data_tools.capture.selection import FRAMES_HELP
from data_tools.commands.flags import add_exclude_flag, camera_selection, named_by_flags
from data_tools.commands.recon_flags import add_recon_flags, recon_options
from data_tools.commands.track_flags import add_track_flags, track_settings
from data_tools.commands.workers import add_worker_flags, execution

HELP = "reconstruct every frame (on a Dask cluster), then track; resumable"


def add_parser(subparsers) -> None:
    p = subparsers.add_parser(
        "run",
        help=HELP,
        description="Reconstruct the selected frames of CAPTURE into OUT/meshes (in parallel: "
        "a local Dask cluster, --scheduler, or --workers 1 in this process), then track them "
        "into OUT/track.json, OUT/motion.bvh and OUT/model/. The resolved configuration is "
        "saved as OUT/config.toml and each run logs to OUT/logs/. Rerunning resumes: complete "
        "frames are kept, tracking reruns only when its inputs changed. A configuration that "
        "differs from OUT/config.toml is refused unless --force.",
    )
    p.add_argument("capture", type=Path, help="capture directory (with masks/ and skeleton.json)")
    p.add_argument("out", type=Path, help="output directory")
    p.add_argument(
        "--config",
        type=Path,
        metavar="FILE.toml",
        help="every parameter, in the layout of OUT/config.toml; flags given here override it",
    )
    p.add_argument("--frames", help=FRAMES_HELP)
    add_exclude_flag(p)
    add_recon_flags(p)
    add_track_flags(p)
    add_worker_flags(p, default="one per core")
    p.add_argument(
        "--force",
        action="store_true",
        help="accept a configuration that differs from OUT's, redoing what it changes",
    )
    p.add_argument("--quiet", action="store_true", help="no progress bars; print the summary")
    p.set_defaults(run=run)


def run(args) -> int:
    from data_tools.pipeline.run import run_pipeline

    how = execution(args)
    print(run_pipeline(args.capture, args.out, config_from_args(args), how))
    return 0


def config_from_args(args):
    """The --config file (or the defaults) with the flags given applied over it."""
    from data_tools.pipeline.config import RunConfig, check_paths, read_config

    base = RunConfig() if args.config is None else read_config(args.config, args.capture, args.out)
    with named_by_flags():
        frames = base.run.frames if args.frames is None else args.frames
        run = replace(base.run, frames=frames)
    config = replace(
        base,
        run=run,
        cameras=camera_selection(args, base.cameras),
        recon=recon_options(args, base.recon),
        track=track_settings(args, base.track),
    )
    check_paths(config, args.capture, args.out)
    return config
