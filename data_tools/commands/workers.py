"""Where the reconstruction runs (`mvcap recon`, `mvcap run`): local workers or a cluster."""

from __future__ import annotations


def add_worker_flags(p, default: str, what: str = "recon") -> None:
    p.add_argument(
        "--workers",
        type=int,
        metavar="N",
        help=f"local Dask worker processes for {what} (default {default}; 1 runs in this process)",
    )
    p.add_argument(
        "--scheduler",
        metavar="tcp://HOST:PORT",
        help=f"run {what} on an existing Dask cluster (its workers must read and write the "
        "capture and OUT at the same paths)",
    )


def execution(args, workers: int | None = None):
    """How the step runs: the flags, with ``workers`` when neither flag is given."""
    from data_tools.pipeline.config import Execution

    if args.workers is None and args.scheduler is None:
        return Execution(workers, None, args.force, args.quiet)
    return Execution(args.workers, args.scheduler, args.force, args.quiet)
