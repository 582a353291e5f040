"""The `mvcap` command line: one subcommand per job, one-line errors, no tracebacks."""

from __future__ import annotations

import argparse
import os
import signal
import sys
import traceback

from data_tools.commands import (
    eval,
    import_middlebury,
    import_opencv,
    info,
    ingest,
    recon,
    report,
    run,
    synth,
    track,
)
from data_tools.errors import CaptureError
from recon.errors import ReconError
from tracking.errors import TrackingError

COMMANDS = (synth, info, import_opencv, import_middlebury, ingest, recon, track, run, eval, report)
USER_ERRORS = (CaptureError, ReconError, TrackingError)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="mvcap",
        description="Markerless performance capture: calibrated multi-view video in, "
        "per-frame meshes and a tracked skeleton out.",
    )
    parser.add_argument("--debug", action="store_true", help="show tracebacks of internal errors")
    subparsers = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for command in COMMANDS:
        command.add_parser(subparsers)
    return parser


# A reader that stops early (`mvcap info CAP | head -1`) ends the command as it would any
# Unix tool, quietly, with the status of a process that SIGPIPE ends.
BROKEN_PIPE = 128 + signal.SIGPIPE


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        return args.run(args)
    except BrokenPipeError:
        _detach_stdout()
        return BROKEN_PIPE
    except USER_ERRORS as exc:
        print(f"mvcap {args.command}: error: {exc}", file=sys.stderr)
    except OSError as exc:
        where = f"{exc.filename}: " if exc.filename else ""
        print(f"mvcap {args.command}: error: {where}{exc.strerror or exc}", file=sys.stderr)
    except KeyboardInterrupt:
        print(f"mvcap {args.command}: interrupted", file=sys.stderr)
        return 130
    except Exception as exc:  # a bug: say so in one line, the traceback only on request
        if args.debug:
            traceback.print_exc()
        print(
            f"mvcap {args.command}: internal error: {type(exc).__name__}: {exc} "
            "(rerun with --debug for the traceback, and please report it)",
            file=sys.stderr,
        )
    return 1


def _detach_stdout() -> None:
    """Point stdout at /dev/null, so that flushing it at exit does not fail once more."""
    devnull = os.open(os.devnull, os.O_WRONLY)
    os.dup2(devnull, sys.stdout.fileno())
    os.close(devnull)


if __name__ == "__main__":
    sys.exit(main())
