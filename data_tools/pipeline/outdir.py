"""An output directory while a step writes it: where it may be, its lock, the temporaries killed
runs left, and the meshes a changed configuration deletes."""

from __future__ import annotations

import fcntl
import re
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

from data_tools.errors import CaptureError
from data_tools.files.atomic import remove_temporaries, write_bytes
from data_tools.files.links import refuse_loops_in
from data_tools.pipeline.record import LOCK
from data_tools.reconstruction.files import MESHES

# The parts of a capture that an output directory must stay out of (docs/capture-format.md).
CAPTURE_DATA = ("images", "masks", "calibration", "videos", "background", "ground_truth")
_FRAME_FILE = re.compile(r"^\d+\.(ply|json|vis\.npz)$")


def check_apart(capture_root: Path, out: Path) -> None:
    """Refuse an OUT inside the capture's data folders, or one that holds the capture: a step
    writes and deletes files in OUT, which must not touch the capture's."""
    capture, target = Path(capture_root).resolve(), Path(out).resolve()
    if target == capture or target in capture.parents:
        raise CaptureError(f"{out}: holds the capture {capture_root}: give another output folder")
    for name in CAPTURE_DATA:
        folder = capture / name
        if target == folder or folder in target.parents:
            raise CaptureError(
                f"{out}: inside the capture's {name}/, which the output would change: give an "
                f"output folder outside it (e.g. {capture_root}/../out)"
            )


def clear_meshes(out: Path) -> None:
    """Delete the frames OUT/meshes holds (their .ply, .json, .vis.npz and temporaries), through
    a symbolic link too, then the folder itself when it is a real, now empty, folder. Any
    failure is raised, naming the file."""
    folder = Path(out) / MESHES
    if not folder.exists():
        return
    remove_temporaries(folder)
    for path in sorted(folder.iterdir()):
        if _FRAME_FILE.match(path.name):
            path.unlink()
    if not folder.is_symlink() and not any(folder.iterdir()):
        folder.rmdir()


@contextmanager
def locked(out: Path) -> Iterator[None]:
    """Hold OUT's lock file; a second step on the same OUT is refused while one writes there.
    Temporaries that killed runs left in OUT and OUT/meshes are removed once it is held. An OUT
    this creates is removed again when the step fails before writing anything into it. A
    symbolic link in OUT that loops (OUT/meshes, OUT/logs) is refused before any work."""
    out = Path(out)
    created = not out.exists()
    out.mkdir(parents=True, exist_ok=True)
    with open(out / LOCK, "a") as fh:
        try:
            fcntl.flock(fh, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            raise CaptureError(f"{out}: another `mvcap run` is writing here; wait for it") from None
        try:
            refuse_loops_in(out)
            remove_temporaries(out)
            remove_temporaries(out / MESHES)
            yield
        except BaseException:
            if created and [p.name for p in out.iterdir()] == [LOCK]:
                (out / LOCK).unlink()
                out.rmdir()
            raise
        finally:
            fcntl.flock(fh, fcntl.LOCK_UN)


@contextmanager
def restored_on_failure(out: Path, names: tuple[str, ...]) -> Iterator[list]:
    """Keep the files ``names`` of OUT as they are now, and put them back when the block fails
    (bad input, a bug, Ctrl-C) before it wrote an output: the block appends to the list it is
    given as it writes outputs."""
    out = Path(out)
    saved = {name: (out / name).read_bytes() if (out / name).is_file() else None for name in names}
    written: list = []
    try:
        yield written
    except BaseException:
        if not written:
            for name, data in saved.items():
                if data is None:
                    (out / name).unlink(missing_ok=True)
                else:
                    write_bytes(out / name, data)
        raise
