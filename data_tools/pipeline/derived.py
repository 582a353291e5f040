"""What OUT holds that was made from its meshes or its track, removed once those change.

The tracking outputs (track.json, the motion files, model/), the methods' folders, eval's
files (keypoints/ too), the report and the view recordings are all made from OUT/meshes. Each
command that writes one records in run.json which meshes it read (``derived_from``: frame ->
SHA-256 of the PLY). A recon step that replaces, adds or deletes a mesh compares them with
OUT's meshes once it is done and removes those outputs if they differ: a mesh made again bit
for bit keeps them. While it runs, run.json says so (``recon_running``), so that after a kill
the next command that takes OUT's lock does the same. The tracking step, before it writes a
new track, removes what was made from the earlier one (eval's files, keypoints/, the report,
the view recordings); the methods' folders, made from the meshes alone, stay.
"""

from __future__ import annotations

import shutil
from pathlib import Path

from data_tools.files.digest import file_digest
from data_tools.pipeline.record import read_state, update_state
from data_tools.reconstruction.files import MESHES, mesh_frames
from data_tools.track.outputs import OUTPUTS

# OUT's entries made from its track (eval's files, view's recordings by pattern), and from
# its meshes: those and the tracking outputs and methods.
FROM_TRACK = ("keypoints", "report", "eval.json", "eval_*", "*.rrd")
FROM_MESHES = (*OUTPUTS, "methods", *FROM_TRACK)


def derived(out: Path, names: tuple[str, ...] = FROM_MESHES) -> list[Path]:
    """The entries of OUT that ``names`` (names or patterns) match, in their order."""
    found = []
    for name in names:
        found += sorted(p for p in Path(out).glob(name) if p not in found)
    return found


def track_replaced(out: Path) -> list[str]:
    """Before the tracking step writes OUT's track: remove what was made from the earlier one
    (eval's scores, the keypoint check, the report, view recordings); returns their names."""
    return _removed(derived(out, FROM_TRACK))


def made_from_meshes(out: Path) -> None:
    """After writing an output made from OUT/meshes: record which meshes they are."""
    update_state(out, derived_from=mesh_digests(out) or None)


def recon_starts(out: Path) -> None:
    """Before a recon step writes OUT's meshes. Outputs of an older mvcap, without a record,
    are taken as made from the meshes OUT holds now."""
    state = read_state(out)
    if state.get("derived_from") is None and derived(out):
        update_state(out, derived_from=mesh_digests(out))
    if read_state(out).get("derived_from") is not None:
        update_state(out, recon_running=True)


def settle(out: Path, recon_done: bool = False) -> list[str]:
    """Once a recon step is done (``recon_done``), or was killed (run.json still says it
    runs): remove what was made from other meshes than OUT holds; returns the names removed."""
    state = read_state(out)
    if not (recon_done or state.get("recon_running")):
        return []
    removed = []
    before = state.get("derived_from")
    if before is not None and mesh_digests(out) != before:
        removed = _removed(derived(out))
        update_state(out, track_inputs=None, track_outputs=None, derived_from=None)
    update_state(out, recon_running=None)
    return removed


def removal_note(names: list[str], made_from: str = "meshes") -> str:
    """What a command says of the outputs it removed, made from earlier ``made_from``."""
    return f"removed {', '.join(names)}: made from {made_from} this step replaced"


def _removed(paths: list[Path]) -> list[str]:
    for path in paths:
        if path.is_dir() and not path.is_symlink():
            shutil.rmtree(path)
        else:
            path.unlink()
    return [path.name for path in paths]


def mesh_digests(out: Path) -> dict[str, str]:
    """Frame id -> SHA-256 of OUT/meshes/<frame>.ply."""
    folder = Path(out) / MESHES
    if not folder.is_dir():
        return {}
    return {frame: file_digest(folder / f"{frame}.ply") for frame in mesh_frames(folder)}
