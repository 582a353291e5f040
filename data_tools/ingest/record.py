"""How `mvcap ingest` made each frame, recorded in the capture, and what a rerun may keep.

    CAP/ingest/<frame>.json     {"frame", "made": how its files were made, "inputs": the
                                SHA-256 of "made", "outputs": {path: SHA-256} of its files}
    CAP/ingest/<frame>.pending  while the frame's files are written: the capture leaves the
                                frame out until its record is complete

``made`` (built by :mod:`.frames`) names everything a frame's images and masks depend on: per
camera the digest of its video and the video frame read (capture frame + offset), or of its
image when ingest makes masks only; the mask method, its options and the cross-view
consistency with the calibration it uses; for background subtraction the digest of each
camera's plate or background video and the plate's shift onto the take (which depends on the
frames ingested, since the alignment samples them). A rerun keeps a frame only while its
record names what it would make now and its files are those recorded; it makes the others
again, saying why, and refuses, before it writes anything, to replace files it did not write
as recorded (edited by hand, made by another tool or an older mvcap) unless ``force``.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path

from data_tools.capture.load import INGEST_RECORDS, PENDING
from data_tools.errors import CaptureError
from data_tools.files import compare
from data_tools.files.digest import file_digest, folder_digests, value_digest
from data_tools.files.jsonio import write_json
from data_tools.files.schema import IngestRecord, read_validated


@dataclass(frozen=True)
class Plan:
    """``todo``: the frames to write; ``kept``: how many are kept as they are; ``remade``:
    frame -> why the files ingest made before are made again."""

    todo: list[str]
    kept: int
    remade: dict[str, str] = field(default_factory=dict)


def plan_frames(
    root: Path, wanted: dict[str, dict], outputs: Callable[[str], list[str]], force: bool
) -> Plan:
    """What to do with each frame of ``wanted`` (frame -> its ``made``), whose files are
    ``outputs(frame)`` (paths relative to ``root``); refuses files ingest did not write."""
    todo, kept, remade, foreign = [], 0, {}, []
    for frame, made in wanted.items():
        names = outputs(frame)
        found = {name: file_digest(root / name) for name in names if (root / name).is_file()}
        record = read_record(root, frame)
        pending = (root / INGEST_RECORDS / f"{frame}{PENDING}").exists()
        if not force and not pending and _holds(record, made, found, names):
            kept += 1
            continue
        todo.append(frame)
        if force:
            continue
        if record is not None or pending:
            remade[frame] = _why(record, made, pending)
        if not pending:
            ours = record.outputs if record is not None else {}
            foreign += [name for name, digest in found.items() if ours.get(name) != digest]
    if foreign:
        raise CaptureError(_refusal(root, foreign))
    return Plan(todo, kept, remade)


def read_record(root: Path, frame: str) -> IngestRecord | None:
    """The frame's record, ``None`` without one or when it breaks its schema."""
    path = Path(root) / INGEST_RECORDS / f"{frame}.json"
    if not path.is_file():
        return None
    try:
        return read_validated(IngestRecord, path, "an ingest record")
    except CaptureError:
        return None


@contextmanager
def recorded(root: Path, frame: str, made: dict, names: list[str]) -> Iterator[None]:
    """Mark ``frame`` pending, let the block write its files ``names``, then record them: a
    kill at any moment leaves the frame pending (left out, made again) or recorded."""
    folder = Path(root) / INGEST_RECORDS
    folder.mkdir(exist_ok=True)
    pending = folder / f"{frame}{PENDING}"
    write_json(pending, {"frame": frame, "made": made})
    yield
    record = {
        "frame": frame,
        "made": made,
        "inputs": value_digest(made),
        "outputs": folder_digests(root, tuple(names)),
    }
    write_json(folder / f"{frame}.json", record)
    pending.unlink()


def _holds(record: IngestRecord | None, made: dict, found: dict, names: list[str]) -> bool:
    """Whether ``record`` names ``made`` and the files ``found`` are all of ``names``, as
    recorded."""
    if record is None or record.inputs != value_digest(made):
        return False
    return set(found) == set(names) and record.outputs == found


def _why(record: IngestRecord | None, made: dict, pending: bool) -> str:
    if pending:
        return "an interrupted ingest left them half-written"
    keys = compare.differences(record.made, made)
    if not keys:
        return "their files are not those recorded"
    return f"they were made otherwise ({compare.described(keys, record.made, made)})"


def _refusal(root: Path, foreign: list[str]) -> str:
    more = f" ({len(foreign)} such files)" if len(foreign) > 1 else ""
    return (
        f"{Path(root) / foreign[0]}: not written by `mvcap ingest` as {INGEST_RECORDS}/ "
        f"records (edited, or made by hand, another tool or an older mvcap){more}: use "
        "--force to make it again"
    )
