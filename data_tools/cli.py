# PYTHON_ARGCOMPLETE_OK
"""The `mvcap` command line: one subcommand per job, one-line errors, no tracebacks.

Start-up is kept short: only the subcommand being run builds its full parser (whose defaults
come from its options classes); the others are listed by name and one-line help, which their
modules hold without importing their stage.
"""

from __future__ import annotations

import argparse
import importlib
import os
import signal
import sys
import traceback
from pathlib import Path

from data_tools.errors import CaptureError
from recon.errors import ReconError
from tracking.errors import TrackingError

# subcommand -> module in data_tools.commands, in the order `mvcap --help` lists them
COMMANDS = {
    "synth": "synth",
    "info": "info",
    "import-opencv": "import_opencv",
    "import-middlebury": "import_middlebury",
    "import-pose2sim": "import_pose2sim",
    "ingest": "ingest",
    "skeleton": "skeleton",
    "keypoints": "keypoints",
    "recon": "recon",
    "track": "track",
    "run": "run",
    "eval": "eval",
    "report": "report",
    "view": "view",
}
USER_ERRORS = (CaptureError, ReconError, TrackingError)


class _Version(argparse.Action):
    """``--version``: the installed distribution's version, looked up only when asked for."""

    def __init__(self, option_strings, dest, **kwargs):
        super().__init__(option_strings, dest, nargs=0, help="print mvcap's version and exit")

    def __call__(self, parser, namespace, values, option_string=None):
        from importlib.metadata import PackageNotFoundError, version

        try:
            text = version("mvcap")
        except PackageNotFoundError:
            text = "unknown (not installed: pip install -e .)"
        print(f"mvcap {text}")
        parser.exit()


def build_parser(command: str | None = None) -> argparse.ArgumentParser:
    """The parser; ``command`` (``None``: none) gets its full sub-parser, the others a stub."""
    parser = argparse.ArgumentParser(
        prog="mvcap",
        description="Markerless performance capture: calibrated multi-view video in, "
        "per-frame meshes and a tracked skeleton out.",
    )
    parser.add_argument("--version", action=_Version)
    parser.add_argument("--debug", action="store_true", help="show tracebacks of internal errors")
    subparsers = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for name, module_name in COMMANDS.items():
        module = importlib.import_module(f"data_tools.commands.{module_name}")
        if name == command:
            module.add_parser(subparsers)
        else:
            subparsers.add_parser(name, help=module.HELP, add_help=False)
    return parser


def command_in(argv: list[str]) -> str | None:
    """The subcommand ``argv`` names: its first word that is not an option of ``mvcap``."""
    words = [word for word in argv if not word.startswith("-")]
    return words[0] if words and words[0] in COMMANDS else None


class Terminated(KeyboardInterrupt):
    """SIGTERM, raised where Python is when it arrives so that the command ends as Ctrl-C
    ends it: cleaned up, in one line."""


def _terminate(signum, frame) -> None:
    signal.signal(signal.SIGTERM, signal.SIG_DFL)  # a second one ends the process at once
    raise Terminated


def _terminated(exc: BaseException) -> bool:
    """Whether ``exc`` is, or was raised while handling, SIGTERM's :class:`Terminated`: a
    native module whose initialisation it interrupts re-raises it as ``ImportError:
    initialization failed``."""
    seen = set()
    while exc is not None and id(exc) not in seen:
        if isinstance(exc, Terminated):
            return True
        seen.add(id(exc))
        exc = exc.__cause__ or exc.__context__
    return False


TERMINATED = 128 + signal.SIGTERM

# A reader that stops early (`mvcap info CAP | head -1`) ends the command as it would any
# Unix tool, quietly, with the status of a process that SIGPIPE ends.
BROKEN_PIPE = 128 + signal.SIGPIPE


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else list(argv)
    completing = "_ARGCOMPLETE" in os.environ
    words = os.environ.get("COMP_LINE", "").split()[1:] if completing else argv
    parser = build_parser(command_in(words))
    if completing:
        _complete(parser)
    args = parser.parse_args(argv)
    previous = signal.signal(signal.SIGTERM, _terminate)
    try:
        _refuse_loops(args)
        return args.run(args)
    except BrokenPipeError:
        _detach_stdout()
        return BROKEN_PIPE
    except USER_ERRORS as exc:
        print(f"mvcap {args.command}: error: {exc}", file=sys.stderr)
    except OSError as exc:
        where = f"{exc.filename}: " if exc.filename else ""
        print(f"mvcap {args.command}: error: {where}{exc.strerror or exc}", file=sys.stderr)
    except Terminated:
        print(f"mvcap {args.command}: terminated (SIGTERM)", file=sys.stderr)
        return TERMINATED
    except KeyboardInterrupt:
        print(f"mvcap {args.command}: interrupted", file=sys.stderr)
        return 130
    except Exception as exc:  # a bug: say so in one line, the traceback only on request
        if _terminated(exc):
            print(f"mvcap {args.command}: terminated (SIGTERM)", file=sys.stderr)
            return TERMINATED
        if args.debug:
            traceback.print_exc()
        print(
            f"mvcap {args.command}: internal error: {type(exc).__name__}: {exc} "
            "(rerun with --debug for the traceback, and please report it)",
            file=sys.stderr,
        )
    finally:
        signal.signal(signal.SIGTERM, previous)
    return 1


def _refuse_loops(args: argparse.Namespace) -> None:
    """Refuse, before any work, a path argument that runs round symbolic links in a loop."""
    from data_tools.files.links import refuse_loop

    for value in vars(args).values():
        if isinstance(value, Path):
            refuse_loop(value)


def _complete(parser: argparse.ArgumentParser) -> None:
    """Shell completion through argcomplete (the ``completion`` extra), which exits here."""
    try:
        import argcomplete
    except ImportError:
        return
    argcomplete.autocomplete(parser)


def _detach_stdout() -> None:
    """Point stdout at /dev/null, so that flushing it at exit does not fail once more."""
    devnull = os.open(os.devnull, os.O_WRONLY)
    os.dup2(devnull, sys.stdout.fileno())
    os.close(devnull)


if __name__ == "__main__":
    sys.exit(main())
