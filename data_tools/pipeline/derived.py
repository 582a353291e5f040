"""What OUT holds that was made from its meshes, removed once the meshes change.

The tracking outputs (track.json, the motion files, model/), the methods' folders, eval's
files (keypoints/ too), the report and the view recordings are all made from OUT/meshes. Each
command that writes one records in run.json which meshes it read (``derived_from``: frame ->
SHA-256 of the PLY). A recon step that replaces, adds or deletes a mesh compares them with
OUT's meshes once it is done and removes those outputs if they differ: a mesh made again bit
for bit keeps them. While it runs, run.json says so (``recon_running``), so that after a kill
the next command that takes OUT's lock does the same.
"""

from __future__ import annotations

import shutil
from pathlib import Path

from data_tools.files.digest import file_digest
from data_tools.pipeline.record import read_state, update_state
from data_tools.reconstruction.files import MESHES, mesh_frames
from data_tools.track.outputs import OUTPUTS

# OUT's entries made from its meshes, and the patterns of eval's files and view's recordings
DERIVED = (*OUTPUTS, "methods", "keypoints", "report")
DERIVED_PATTERNS = ("eval.json", "eval_*", "*.rrd")


def derived(out: Path) -> list[Path]:
    """The entries of OUT made from its meshes that exist, in a stable order."""
    out = Path(out)
    found = [out / name for name in DERIVED if (out / name).exists() or (out / name).is_symlink()]
    for pattern in DERIVED_PATTERNS:
        found += sorted(p for p in out.glob(pattern) if p not in found)
    return found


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
        for path in derived(out):
            removed.append(path.name)
            if path.is_dir() and not path.is_symlink():
                shutil.rmtree(path)
            else:
                path.unlink()
        update_state(out, track_inputs=None, track_outputs=None, derived_from=None)
    update_state(out, recon_running=None)
    return removed


def removal_note(names: list[str]) -> str:
    """What a command says of the outputs :func:`settle` removed."""
    return f"removed {', '.join(names)}: made from meshes this step replaced"


def mesh_digests(out: Path) -> dict[str, str]:
    """Frame id -> SHA-256 of OUT/meshes/<frame>.ply."""
    folder = Path(out) / MESHES
    if not folder.is_dir():
        return {}
    return {frame: file_digest(folder / f"{frame}.ply") for frame in mesh_frames(folder)}
