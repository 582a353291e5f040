"""The layout's rules, read off the source: no import runs back up the layers, the libraries stay
apart, commands only bind flags, modules stay small."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
# data_tools' rooms, bottom up: a module may import its own room and the rooms of lower rank;
# rooms of the same rank (the stages) do not import one another.
RANK = {
    "errors": 0,
    "files": 1,
    "parallel": 1,
    "capture": 2,
    "detect": 2,
    "keypoints": 3,
    "ingest": 4,
    "synth": 4,
    "reconstruction": 4,
    "track": 4,
    "skeleton": 4,
    "pipeline": 5,
    "evaluation": 6,
    "report": 7,
    "commands": 8,
    "cli": 9,
}


def modules(package: str) -> list[Path]:
    return sorted((ROOT / package).rglob("*.py"))


def imported(path: Path) -> set[str]:
    """Dotted names of the modules ``path`` imports, anywhere in it (also inside functions)."""
    names = set()
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.Import):
            names.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            names.add(node.module)
            names.update(f"{node.module}.{alias.name}" for alias in node.names)
    return names


def room(dotted: str) -> str | None:
    """The room of ``data_tools.<room>...``; ``None`` for the package itself or anything else."""
    parts = dotted.split(".")
    return parts[1] if parts[0] == "data_tools" and len(parts) > 1 else None


def test_every_room_has_a_rank():
    rooms = {p.stem if p.is_file() else p.name for p in (ROOT / "data_tools").iterdir()}
    rooms -= {"__init__", "__pycache__"}
    assert rooms == set(RANK)


@pytest.mark.parametrize("path", modules("data_tools"), ids=lambda p: str(p.relative_to(ROOT)))
def test_no_import_runs_up_the_layers(path):
    own = room(".".join(path.relative_to(ROOT).with_suffix("").parts))
    for name in imported(path):
        other = room(name)
        if other is None or other == own or other not in RANK:
            continue
        assert RANK[other] < RANK[own], f"{path.name} ({own}) imports {name} ({other})"


@pytest.mark.parametrize(
    "package, forbidden",
    [
        ("recon", ("tracking", "data_tools")),
        ("tracking", ("recon", "data_tools")),
        ("checks", ("recon", "tracking", "data_tools")),
    ],
)
def test_libraries_do_not_import_each_other_or_data_tools(package, forbidden):
    for path in modules(package):
        for name in imported(path):
            assert name.split(".")[0] not in forbidden, f"{path} imports {name}"


@pytest.mark.parametrize("package", ["recon", "tracking"])
def test_a_librarys_subpackages_do_not_import_each_other_both_ways(package):
    """``tracking.terms`` uses ``tracking.weights`` (rho_c, rho_p), so the weights must not
    use the terms (they took ``logistic`` from ``terms.base``)."""
    subpackages = {p.name for p in (ROOT / package).iterdir() if (p / "__init__.py").is_file()}

    def sub(dotted: str) -> str | None:
        parts = dotted.split(".")
        return (
            parts[1] if parts[0] == package and len(parts) > 2 and parts[1] in subpackages else None
        )

    arrows = set()
    for path in modules(package):
        own = sub(".".join(path.relative_to(ROOT).with_suffix("").parts) + ".x")
        arrows |= {(own, other) for other in map(sub, imported(path)) if own and other}
    both = {(a, b) for a, b in arrows if a != b and (b, a) in arrows}
    assert not both, both


def test_commands_are_short_and_modules_small():
    for path in modules("data_tools/commands"):
        assert len(path.read_text().splitlines()) < 100, path
    for path in modules("data_tools"):
        assert len(path.read_text().splitlines()) < 300, path


def test_the_checker_sees_a_violation(tmp_path):
    """The walk finds imports inside functions, so a lazy import cannot hide a wrong one."""
    path = tmp_path / "probe.py"
    path.write_text("def f():\n    from data_tools.report.build import write_report\n")
    assert room(max(imported(path), key=len)) == "report"
