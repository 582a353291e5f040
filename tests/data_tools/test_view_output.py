"""`mvcap view --output` writes only a recording, never over the capture's or OUT's files, and
says a viewer command that works (issue 27, item 1 and the friction of `rerun` outside PATH)."""

from __future__ import annotations

import shutil
import sys
from pathlib import Path

import pytest

from data_tools.cli import main

pytest.importorskip("rerun", reason="rerun-sdk (the view extra) writes .rrd")


@pytest.fixture
def run(tracked_run, tmp_path):
    capture, reference = tracked_run
    root = tmp_path / "root"
    shutil.copytree(capture, root / "cap")
    shutil.copytree(reference, root / "out")
    state = (
        (root / "out" / "run.json").read_text().replace(str(capture.resolve()), str(root / "cap"))
    )
    (root / "out" / "run.json").write_text(state)
    return root / "cap", root / "out"


def _every_file(*roots: Path) -> dict[str, bytes]:
    return {
        str(p): p.read_bytes() for root in roots for p in sorted(root.rglob("*")) if p.is_file()
    }


@pytest.mark.parametrize(
    "target, words",
    [
        ("{cap}/images/cam00/000000.png", "expected FILE.rrd"),
        ("{cap}/skeleton.json", "expected FILE.rrd"),
        ("{out}/track.json", "expected FILE.rrd"),
        ("{cap}/view.rrd", "inside the capture"),
        ("{cap}/images/cam00/view.rrd", "inside the capture"),
        ("{out}/meshes/view.rrd", "inside a folder of"),
        ("{out}/model/view.rrd", "inside a folder of"),
        ("{out}/junk.rrd", "exists and is not a Rerun recording"),
        ("{out}/link.rrd", "exists and is not a Rerun recording"),
    ],
)
def test_an_output_over_the_capture_or_out_is_refused(run, capsys, target, words):
    capture, out = run
    (out / "junk.rrd").write_text("not a recording")
    (out / "link.rrd").symlink_to(capture / "skeleton.json")
    before = _every_file(capture, out)
    assert main(["view", str(out), "--output", target.format(cap=capture, out=out)]) == 1
    (line,) = capsys.readouterr().err.strip().splitlines()
    assert words in line, line
    assert _every_file(capture, out) == before
    assert main(["info", str(capture)]) == 0 and main(["report", str(out)]) == 0


def test_a_recording_replaces_its_own_and_says_how_to_open_it(run, capsys, monkeypatch, tmp_path):
    out = run[1]
    for path in (out / "view.rrd", out / "view.rrd", tmp_path / "elsewhere.rrd"):
        assert main(["view", str(out), "--output", str(path)]) == 0
        assert path.read_bytes()[:3] == b"RRF"
    monkeypatch.setenv("PATH", str(tmp_path))  # rerun not on PATH, as outside the venv
    capsys.readouterr()
    assert main(["view", str(out)]) == 0
    command = capsys.readouterr().out.split("open it with ", 1)[1].split()
    assert command[-1] == str(out / "view.rrd")
    assert Path(command[0]).is_file() and Path(command[0]).parent == Path(sys.executable).parent
