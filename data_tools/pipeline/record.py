"""What an output directory records about how it was made, shared by `mvcap recon`,
`mvcap track` and `mvcap run`, and the one test of whether a new step may keep what is there.

    OUT/config.toml   the options of each step that wrote here: [run], [recon], [track]
                      (the layout ``--config`` reads)
    OUT/run.json      the capture the meshes were made from and the fingerprint of the
                      tracking step's inputs

Each step writes its own tables before it writes outputs, so every output kept in OUT is one of
the configuration's. A step compares the tables it is about to write with those OUT holds
(:func:`changes`): another capture or other options mean other results.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from data_tools.errors import CaptureError
from data_tools.files import compare, toml
from data_tools.files.atomic import TEMPORARY, write_text
from data_tools.files.jsonio import write_json
from data_tools.files.schema import RunState, read_validated
from data_tools.pipeline.config import RunConfig

CONFIG = "config.toml"
STATE = "run.json"
LOCK = ".mvcap-run.lock"
# Keys of config.toml that do not change results, so a rerun may change them freely.
NOT_COMPARED = ("run.logs",)


@dataclass(frozen=True)
class Change:
    """How OUT's earlier work differs from this step's: ``reason`` in words (``""``: it does
    not), ``recon``: its meshes do not hold for this step's configuration."""

    reason: str = ""
    recon: bool = False


def changes(out: Path, capture_root: Path | None, now: dict) -> Change:
    """How ``out`` differs from a step that will write the tables ``now`` (``{"recon": {...}}``, as
    :func:`config_tables` gives them) from the capture at ``capture_root`` (``None``: any).

    Only the tables both hold are compared: a run after a recon keeps its meshes if the
    ``[recon]`` tables agree.
    """
    out = Path(out)
    if not out.exists():
        return Change()
    if not out.is_dir():
        raise CaptureError(f"{out}: exists and is not a directory")
    if not (out / CONFIG).is_file():
        others = sorted(
            p.name for p in out.iterdir() if p.name != LOCK and not TEMPORARY.match(p.name)
        )
        if not others:
            return Change()
        return Change(
            f"holds {', '.join(others[:3])}, not written by `mvcap run`/`recon`/`track`",
            recon=True,
        )
    try:
        data = toml.read_toml(out / CONFIG)
        tables = config_tables(toml.from_dict(RunConfig, data))
        earlier = {name: table for name, table in tables.items() if name in data}
    except CaptureError as exc:
        return Change(f"its {CONFIG} cannot be used ({exc})", recon=True)
    capture = read_state(out).get("capture")
    if capture_root is not None and capture is not None and capture != str(capture_root):
        return Change(f"was made from another capture, {capture}", recon=True)
    shared = [name for name in now if name in earlier]
    before, after = {n: earlier[n] for n in shared}, {n: now[n] for n in shared}
    keys = differences(before, after)
    if not keys:
        return Change()
    return Change(
        f"was made with another configuration ({compare.described(keys, before, after)})",
        recon=any(k.startswith(("recon.", "cameras.")) for k in keys),
    )


def differences(earlier: dict, now: dict) -> list[str]:
    """Dotted keys whose values differ between two nested dicts of options, results-wise."""
    return compare.differences(earlier, now, NOT_COMPARED)


def config_tables(config: RunConfig) -> dict:
    """``config`` as TOML tables: ``{"run": ..., "cameras": ..., "recon": ..., "track": ...}``."""
    return toml.to_dict(config)


def write_tables(out: Path, tables: dict) -> None:
    """Put ``tables`` into OUT/config.toml, keeping the other tables it holds (none when it is
    missing or unreadable)."""
    path = Path(out) / CONFIG
    try:
        kept = toml.read_toml(path) if path.is_file() else {}
    except CaptureError:
        kept = {}
    write_text(path, toml.dumps(kept | tables))


def read_state(out: Path) -> dict:
    """OUT/run.json (:class:`~data_tools.files.schema.RunState`), or ``{}`` when it is missing
    or does not hold to its schema: then nothing in OUT counts as made from known inputs."""
    path = Path(out) / STATE
    if not path.is_file():
        return {}
    try:
        return read_validated(RunState, path, "a run.json").model_dump(exclude_unset=True)
    except CaptureError:
        return {}


def update_state(out: Path, **values) -> None:
    """Set ``values`` in OUT/run.json, keeping its other keys."""
    write_json(Path(out) / STATE, read_state(out) | values)
