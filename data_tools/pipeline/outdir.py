"""An output directory while a step writes it: where it may be, its lock, the temporaries killed
runs left, and the meshes a changed configuration deletes."""

from __future__ import annotations

import os
import re
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

from data_tools.errors import CaptureError
from data_tools.files.atomic import remove_temporaries, write_bytes
from data_tools.files.links import refuse_loops_in
from data_tools.files.lock import held
from data_tools.pipeline.derived import settle
from data_tools.pipeline.record import LOCK
from data_tools.reconstruction.files import MESHES

# The parts of a capture that an output directory must stay out of (docs/capture-format.md).
CAPTURE_DATA = (
    "images",
    "masks",
    "calibration",
    "videos",
    "background",
    "ground_truth",
    "ingest",
)
_FRAME_FILE = re.compile(r"^\d+\.(ply|json|vis\.npz)$")


def check_apart(capture_root: Path, out: Path) -> None:
    """Refuse an OUT inside the capture's data folders, or one that holds the capture: a step
    writes and deletes files in OUT, which must not touch the capture's."""
    capture, target = Path(capture_root).resolve(), Path(out).resolve()
    if within(capture, target):
        raise CaptureError(f"{out}: holds the capture {capture_root}: give another output folder")
    for name in CAPTURE_DATA:
        if within(target, capture / name):
            raise CaptureError(
                f"{out}: inside the capture's {name}/, which the output would change: give an "
                f"output folder outside it (e.g. {capture_root}/../out)"
            )


def within(path: Path, folder: Path) -> bool:
    """Whether the resolved ``path`` is ``folder`` or lies inside it."""
    return path == folder or folder in path.parents


def check_recording_path(path: Path, out: Path, capture_root: Path | None) -> None:
    """Refuse a recording (`mvcap view --output`) that is no ``.rrd``, lies inside the capture
    or inside one of OUT's folders, or would replace a file that is not a Rerun recording:
    what OUT and the capture hold stays as their commands wrote it."""
    if path.suffix != ".rrd":
        raise CaptureError(f"--output {path}: expected FILE.rrd (what the Rerun viewer opens)")
    target, top = Path(os.path.realpath(path.parent)) / path.name, Path(out).resolve()
    if within(target, top) and target.parent != top:
        raise CaptureError(
            f"--output {path}: inside a folder of {out}, which its commands write: give a "
            f"path at its top ({Path(out) / path.name}) or outside it"
        )
    if not within(target, top) and capture_root and within(target, Path(capture_root).resolve()):
        raise CaptureError(
            f"--output {path}: inside the capture {capture_root}, which the recording must not "
            f"change: write it into {out} or outside the capture"
        )
    if path.is_symlink() or (path.exists() and not _is_recording(path)):
        raise CaptureError(
            f"--output {path}: exists and is not a Rerun recording, which is all `mvcap view` "
            "replaces: give another path"
        )


def _is_recording(path: Path) -> bool:
    """Whether ``path`` is a regular file that starts as Rerun's .rrd files do."""
    if not path.is_file():
        return False
    with open(path, "rb") as handle:
        return handle.read(3) == b"RRF"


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
    """Hold OUT's lock file; a second command on the same OUT is refused while one writes
    there. Once it is held, the temporaries that killed runs left in OUT and OUT/meshes are
    removed, and so are the outputs made from meshes a killed recon step replaced
    (:func:`.derived.settle`). An OUT this creates is removed again when the step fails
    before writing anything into it. A symbolic link in OUT that loops (OUT/meshes, OUT/logs)
    is refused before any work."""
    out = Path(out)
    created = not out.exists()
    out.mkdir(parents=True, exist_ok=True)
    with held(out / LOCK, f"{out}: another mvcap command is writing here; wait for it"):
        try:
            refuse_loops_in(out)
            remove_temporaries(out)
            remove_temporaries(out / MESHES)
            settle(out)
            yield
        except BaseException:
            if created and [p.name for p in out.iterdir()] == [LOCK]:
                (out / LOCK).unlink()
                out.rmdir()
            raise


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
