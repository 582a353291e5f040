"""Symbolic links in a loop where a command reads or writes (issue 27, item 10): refused in one
line before any work, nothing left behind. Before, `run`, `recon` and `track` ended in
`internal error: RuntimeError: Symlink loop`, and `synth` rendered first, then failed and left
`.loopA.partial-PID` beside the loop."""

from __future__ import annotations

import shutil
from pathlib import Path

import cv2
import numpy as np
import pytest

from data_tools.cli import main

MIDDLEBURY = Path(__file__).resolve().parents[3] / "shared" / "data" / "middlebury"
LOOP = "symbolic links in a loop"


@pytest.fixture
def run_root(tracked_run) -> Path:
    """The folder of conftest's tracked run: its cap/ and out/."""
    return tracked_run[0].parent


def _loop(folder: Path, name: str = "loopA") -> Path:
    """``folder/name`` -> ``folder/name.b`` -> ``folder/name``."""
    folder.mkdir(parents=True, exist_ok=True)
    (folder / name).symlink_to(folder / f"{name}.b")
    (folder / f"{name}.b").symlink_to(folder / name)
    return folder / name


def _snapshot(root: Path) -> dict:
    return {
        p.relative_to(root): p.read_bytes() if p.is_file() else None
        for p in sorted(root.rglob("*"))
        if not p.is_symlink()
    }


def _refused(argv: list[str], capfd, where: Path) -> None:
    assert main(argv) == 1
    err = capfd.readouterr().err.splitlines()
    assert len(err) == 1 and err[0].startswith(f"mvcap {argv[0]}: error: {where}: {LOOP}"), err


COMMANDS = {
    "recon": "recon {cap} {loop} --no-refine --quiet",
    "track": "track {cap} {loop} --meshes {out}/meshes --quiet",
    "run": "run {cap} {loop} --workers 1 --quiet",
    "run-below": "run {cap} {loop}/new --workers 1 --quiet",
    "synth": "synth paper-cg {loop} --frames 0 --cameras 2 --resolution 32x24 --quiet",
    "eval": "eval {loop} --gt {cap}/ground_truth",
    "report": "report {loop}",
    "view": "view {loop}",
    "view-output": "view {out} --output {loop}",
    "import-middlebury": "import-middlebury {middlebury}/dinoSparseRing {loop}",
    "import-opencv": "import-opencv {cap} {loop}",
    "import-pose2sim": "import-pose2sim {cap} {loop}",
}


@pytest.mark.parametrize("argv", COMMANDS.values(), ids=COMMANDS.keys())
def test_a_looping_output_is_refused_before_any_work(run_root, tmp_path, capfd, argv):
    loop = _loop(tmp_path / "here")
    before = _snapshot(run_root)
    paths = dict(cap=run_root / "cap", out=run_root / "out", middlebury=MIDDLEBURY, loop=loop)
    words = argv.format(**paths).split()
    _refused(words, capfd, Path(next(w for w in words if w.startswith(str(loop)))))
    assert sorted(p.name for p in loop.parent.iterdir()) == ["loopA", "loopA.b"]
    assert _snapshot(run_root) == before


@pytest.mark.parametrize("command", ["recon", "run"])
def test_a_looping_link_inside_out_is_refused_before_any_work(run_root, tmp_path, capfd, command):
    out = tmp_path / "out"
    shutil.copytree(run_root / "out", out, symlinks=True)
    shutil.rmtree(out / "meshes")
    loop = _loop(out, "meshes")
    before = _snapshot(out)
    argv = [command, str(run_root / "cap"), str(out), "--voxel", "0.05", "--workers", "1"]
    _refused([*argv, "--quiet"], capfd, loop)
    assert _snapshot(out) == before


@pytest.mark.parametrize("name", ["masks", "skeleton.json", "images/cam01"])
def test_a_looping_link_inside_the_capture_is_named(run_root, tmp_path, capfd, name):
    cap = tmp_path / "cap"
    cap.mkdir()
    for entry in (run_root / "cap").iterdir():
        (cap / entry.name).symlink_to(entry)
    folder, _, leaf = name.rpartition("/")
    if folder:
        (cap / folder).unlink()
        (cap / folder).mkdir()
        for entry in (run_root / "cap" / folder).iterdir():
            (cap / folder / entry.name).symlink_to(entry)
    (cap / name).unlink()
    loop = _loop(cap / folder, leaf)
    assert main(["info", str(cap)]) == 1
    err = capfd.readouterr().err.splitlines()
    assert len(err) == 1 and f"{loop.parent}/{leaf}" in err[0] and LOOP in err[0], err


def test_a_looping_camera_folder_stops_ingest_before_it_writes(run_root, tmp_path, capfd):
    """From videos/: ingest writes images/<camera>/ without loading the capture first."""
    cap = tmp_path / "cap"
    shutil.copytree(run_root / "cap" / "calibration", cap / "calibration")
    for camera in sorted(p.name for p in (run_root / "cap" / "images").iterdir()):
        _video(cap / "videos" / f"{camera}.avi", (96, 72))
    (cap / "images").mkdir()
    loop = _loop(cap / "images", "cam01")
    before = _snapshot(cap)
    assert main(["ingest", str(cap), "--masks", "segmentation", "--quiet"]) == 1
    err = capfd.readouterr().err.splitlines()
    assert len(err) == 1 and str(loop) in err[0] and LOOP in err[0], err
    assert _snapshot(cap) == before


def _video(path: Path, size: tuple[int, int], frames: int = 3) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"MJPG"), 25, size)
    for _ in range(frames):
        writer.write(np.full((size[1], size[0], 3), 90, np.uint8))
    writer.release()
