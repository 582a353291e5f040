"""`mvcap run CAPTURE OUT`: reconstruct every frame, then track; resumable (docs/pipeline.md)."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

from data_tools.commands import recon, track
from data_tools.pipeline import Execution, RunConfig, check_paths, read_config, run_pipeline


def add_parser(subparsers) -> None:
    p = subparsers.add_parser(
        "run",
        help="reconstruct every frame (on a Dask cluster), then track; resumable",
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
    p.add_argument("--frames", help="Python slice over the capture's frames, e.g. 0:10 or ::2")
    recon.add_options(p)
    track.add_options(p)
    p.add_argument(
        "--workers",
        type=int,
        metavar="N",
        help="local Dask worker processes for recon (default: one per core; 1: in this process)",
    )
    p.add_argument(
        "--scheduler",
        metavar="tcp://HOST:PORT",
        help="reconstruct on an existing Dask cluster (its workers must read CAPTURE and OUT "
        "at the same paths)",
    )
    p.add_argument(
        "--force",
        action="store_true",
        help="accept a configuration that differs from OUT's, redoing what it changes",
    )
    p.add_argument("--quiet", action="store_true", help="no progress bars; print the summary")
    p.set_defaults(run=run)


def run(args) -> int:
    how = Execution(args.workers, args.scheduler, args.force, args.quiet)
    config = config_from_args(args)
    print(run_pipeline(args.capture, args.out, config, how))
    return 0


def config_from_args(args) -> RunConfig:
    """The --config file (or the defaults) with the flags given applied over it."""
    if args.config is not None:
        base = read_config(args.config, args.capture, args.out)
    else:
        base = RunConfig()
    frames = base.run.frames if args.frames is None else args.frames
    config = replace(
        base,
        run=replace(base.run, frames=frames),
        recon=recon.options_from_args(args, base.recon),
        track=track.settings_from_args(args, base.track),
    )
    check_paths(config, args.capture, args.out)
    return config
