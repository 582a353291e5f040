"""What a killed command leaves behind, removed by the next run of that command (issue 16,
item 8); a temporary of a process still running is left alone.

Each case puts the hidden temporaries a writer killed at the wrong moment leaves (named by
``data_tools.files.atomic.temporary_path``: ``.<name>.tmp<pid>``, ``.<name>.partial-<pid>``)
with the id of a process that has ended, reruns the command and checks they are gone.
"""

from __future__ import annotations

import shutil
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np
import pytest

from data_tools.cli import main


@pytest.fixture(scope="module")
def base(tmp_path_factory) -> Path:
    """``cap``: paper-cg, 4 cameras at 96x72, frames 0-1, with black background plates;
    ``out``: its hulls, tracked."""
    root = tmp_path_factory.mktemp("leftovers")
    cap, out = root / "cap", root / "out"
    synth = ["synth", "paper-cg", str(cap), "--frames", "0:2", "--cameras", "4"]
    assert main([*synth, "--resolution", "96x72", "--quiet"]) == 0
    (cap / "background").mkdir()
    for folder in (cap / "images").iterdir():
        cv2.imwrite(str(cap / "background" / f"{folder.name}.png"), np.zeros((72, 96, 3)))
    assert main(["recon", str(cap), str(out), "--no-refine", "--quiet"]) == 0
    assert main(["track", str(cap), str(out), "--quiet"]) == 0
    return root


@dataclass(frozen=True)
class Case:
    """``argv`` (``{root}``, ``{cap}``, ``{out}`` placeholders) run after the temporaries
    ``left`` (paths under root, ``{pid}`` the writer's id; a trailing ``/`` makes a folder)."""

    id: str
    argv: str
    left: tuple[str, ...]


CASES = [
    Case(
        "synth",
        "synth paper-cg {root}/new --frames 0 --cameras 2 --resolution 32x24 --quiet",
        (".new.partial-{pid}/", ".new.old-{pid}/"),
    ),
    Case("report", "report {out}", ("out/.report.partial-{pid}/",)),
    Case(
        "track",
        "track {cap} {out} --force --quiet",
        ("out/.model.partial-{pid}/", "out/.track.json.tmp{pid}", "out/model/.model.ply.tmp{pid}"),
    ),
    Case(
        "ingest",
        "ingest {cap} --force --quiet",
        ("cap/images/cam00/.000001.png.tmp{pid}", "cap/masks/cam02/.000000.png.tmp{pid}"),
    ),
    Case(
        "recon",
        "recon {cap} {out} --no-refine --quiet",
        ("out/.recon.json.tmp{pid}", "out/meshes/.000001.ply.tmp{pid}"),
    ),
    Case(
        "import-middlebury",
        "import-middlebury {shared}/middlebury/dinoSparseRing {root}/dino",
        (".dino.partial-{pid}/",),
    ),
]


def _leave(root: Path, left: tuple[str, ...], pid: int) -> list[Path]:
    paths = []
    for name in left:
        path = root / name.format(pid=pid)
        if name.endswith("/"):
            path.mkdir(parents=True)
            (path / "half.txt").write_text("half-written")
        else:
            path.parent.mkdir(parents=True, exist_ok=True)
            path.write_bytes(b"half")
        paths.append(path)
    return paths


@pytest.mark.parametrize("case", CASES, ids=[case.id for case in CASES])
def test_a_rerun_removes_what_a_killed_run_left(case, base, tmp_path, dead_pid, shared_data):
    root = tmp_path / "root"
    shutil.copytree(base, root)
    left = _leave(root, case.left, dead_pid)
    names = {"root": root, "cap": root / "cap", "out": root / "out", "shared": shared_data}
    assert main(case.argv.format(**names).split()) == 0
    assert [path for path in left if path.exists()] == []


def test_the_temporaries_of_a_running_process_stay(base, tmp_path):
    """Two commands may write beside each other (two `mvcap synth` into one parent folder):
    one never removes what the other, still running, is writing."""
    root = tmp_path / "root"
    shutil.copytree(base, root)
    other = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(60)"])
    try:
        left = _leave(root, (".new.partial-{pid}/", "out/.report.partial-{pid}/"), other.pid)
        argv = ["synth", "paper-cg", str(root / "new"), "--frames", "0", "--cameras", "2"]
        assert main([*argv, "--resolution", "32x24", "--quiet"]) == 0
        assert main(["report", str(root / "out")]) == 0
        assert all(path.exists() for path in left)
    finally:
        other.kill()
        other.wait()
