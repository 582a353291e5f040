"""One log file per run: ``<folder>/run-<UTC time>.log``, a timestamped line per event.

The log is appended to as the run goes, so a killed run's log ends where it was killed; a run
that fails logs the error as its last line.
"""

from __future__ import annotations

import logging
import sys
import time
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path


class RunLog:
    """Lines of one run's log; :meth:`open` creates the file."""

    def __init__(self, path: Path, logger: logging.Logger):
        self.path = path
        self._logger = logger

    @classmethod
    @contextmanager
    def open(cls, folder: Path) -> Iterator[RunLog]:
        """A new log file in ``folder`` (created if needed), closed when the block ends."""
        folder = Path(folder)
        folder.mkdir(parents=True, exist_ok=True)
        path = _new_path(folder)
        logger = logging.getLogger(f"mvcap.run.{path.stem}")
        logger.propagate = False
        logger.setLevel(logging.INFO)
        handler = _FileHandler(path, encoding="utf-8")
        handler.setFormatter(logging.Formatter("%(asctime)s %(message)s"))
        logger.addHandler(handler)
        log = cls(path, logger)
        try:
            yield log
        except BaseException as exc:
            log.line(f"failed: {type(exc).__name__}: {exc}")
            raise
        finally:
            logger.removeHandler(handler)
            handler.close()

    def line(self, text: str) -> None:
        self._logger.info(text)

    def block(self, title: str, text: str) -> None:
        """A multi-line text (the configuration), each line indented under ``title``."""
        self.line(title)
        for row in filter(None, text.splitlines()):
            self._logger.info("    %s", row)

    def frame(self, step: str, frame: str, outcome: str) -> None:
        self.line(f"{step} {frame}: {outcome}")


class _FileHandler(logging.FileHandler):
    """A log file whose failed write (a full disk) stops the run naming the file, instead of
    logging's own traceback on stderr."""

    def handleError(self, record):
        error = sys.exc_info()[1]
        if isinstance(error, OSError):
            raise OSError(error.errno, error.strerror or str(error), self.baseFilename) from None
        super().handleError(record)

    def close(self):
        try:
            super().close()
        except OSError as error:  # the lines a full disk kept back, flushed at the close
            raise OSError(error.errno, error.strerror or str(error), self.baseFilename) from None


def _new_path(folder: Path) -> Path:
    """``run-YYYYmmdd-HHMMSS.log``, with ``-2``, ``-3``... for runs started in the same second."""
    stamp = time.strftime("%Y%m%d-%H%M%S", time.gmtime())
    for n in range(1, 1000):
        path = folder / (f"run-{stamp}.log" if n == 1 else f"run-{stamp}-{n}.log")
        try:
            path.open("x").close()
        except FileExistsError:
            continue
        return path
    raise FileExistsError(f"{folder}: too many logs named run-{stamp}*.log")
