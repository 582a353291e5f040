"""An output directory while a step writes it: its lock and the temporaries killed runs left."""

from __future__ import annotations

import fcntl
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

from data_tools.errors import CaptureError
from data_tools.files.atomic import remove_temporaries, write_bytes
from data_tools.pipeline.record import LOCK
from data_tools.reconstruction.files import MESHES
from recon.errors import ReconError


@contextmanager
def locked(out: Path) -> Iterator[None]:
    """Hold OUT's lock file; a second step on the same OUT is refused while one writes there.
    Temporaries that killed runs left in OUT and OUT/meshes are removed once it is held. An OUT
    this creates is removed again when the step fails before writing anything into it."""
    out = Path(out)
    created = not out.exists()
    out.mkdir(parents=True, exist_ok=True)
    with open(out / LOCK, "a") as fh:
        try:
            fcntl.flock(fh, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            raise CaptureError(f"{out}: another `mvcap run` is writing here; wait for it") from None
        try:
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
    on bad input before it wrote an output: the block appends to the list it is given as it
    writes outputs."""
    out = Path(out)
    saved = {name: (out / name).read_bytes() if (out / name).is_file() else None for name in names}
    written: list = []
    try:
        yield written
    except (CaptureError, ReconError):
        if not written:
            for name, data in saved.items():
                if data is None:
                    (out / name).unlink(missing_ok=True)
                else:
                    write_bytes(out / name, data)
        raise
