"""SIGTERM ends a command as Ctrl-C does (issue 27, item 11): one line, exit 143, and outputs
that a rerun resumes from. pycolmap's import installs a native SIGTERM handler, which printed
a stack dump of 24-32 lines instead, from mvcap and from each Dask worker that loaded it."""

from __future__ import annotations

import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import cv2
import numpy as np
import pytest

from data_tools.cli import main

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def base(tmp_path_factory) -> Path:
    """``cap``: paper-cg, 6 frames, 4 cameras at 160x120; ``plates``: the same without masks,
    with black background plates."""
    root = tmp_path_factory.mktemp("sigterm")
    synth = ["synth", "paper-cg", str(root / "cap"), "--frames", "0:6", "--cameras", "4"]
    assert main([*synth, "--resolution", "160x120", "--quiet"]) == 0
    plates = root / "plates"
    shutil.copytree(root / "cap", plates)
    shutil.rmtree(plates / "masks")
    (plates / "background").mkdir()
    for folder in (plates / "images").iterdir():
        cv2.imwrite(str(plates / "background" / f"{folder.name}.png"), np.zeros((120, 160, 3)))
    return root


def _start(argv: list[str]) -> subprocess.Popen:
    return subprocess.Popen(
        [sys.executable, "-m", "data_tools.cli", *argv],
        env={**os.environ, "PYTHONPATH": str(ROOT)},
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        start_new_session=True,
    )


def _pycolmap_loaded(pid: int) -> bool:
    try:
        return "pycolmap" in Path(f"/proc/{pid}/maps").read_text()
    except OSError:
        return False


def _terminated(argv: list[str], ready, group: bool = False) -> tuple[int, list[str]]:
    """Run mvcap ``argv``, send SIGTERM (to its process group: ``group``) once ``ready()``
    holds and pycolmap is loaded; its exit code and stderr lines."""
    process = _start(argv)
    try:
        deadline = time.monotonic() + 60
        while not (_pycolmap_loaded(process.pid) and ready()):
            assert process.poll() is None, process.communicate()
            assert time.monotonic() < deadline, "the command never got going"
            time.sleep(0.05)
        time.sleep(0.3)
        assert process.poll() is None, "the command ended before SIGTERM: give it more work"
        (os.killpg if group else os.kill)(process.pid, signal.SIGTERM)
        _, err = process.communicate(timeout=60)
    finally:
        if process.poll() is None:
            os.killpg(process.pid, signal.SIGKILL)
            process.wait()
    return process.returncode, err.decode().splitlines()


def _like_ctrl_c(result: tuple[int, list[str]], command: str) -> None:
    assert result == (143, [f"mvcap {command}: terminated (SIGTERM)"])


def _meshes(out: Path) -> list[Path]:
    return sorted((out / "meshes").glob("*.ply")) if (out / "meshes").is_dir() else []


def _hidden(folder: Path) -> list[str]:
    return [p.name for p in folder.rglob(".*") if p.name != ".mvcap-run.lock"]


@pytest.mark.parametrize(
    "workers, group",
    [("1", False), ("2", False), ("2", True)],
    ids=["in-process", "two-workers", "two-workers-group"],
)
def test_sigterm_ends_a_run_like_ctrl_c(base, tmp_path, capsys, workers, group):
    out = tmp_path / "out"
    argv = ["run", str(base / "cap"), str(out), "--quiet", "--workers"]
    _like_ctrl_c(_terminated([*argv, workers], lambda: bool(_meshes(out)), group), "run")
    assert not (out / "track.json").exists()
    assert _hidden(out) == []
    if workers == "1":  # the same code resumes after the others
        kept = len(_meshes(out))
        assert main([*argv, "1"]) == 0
        assert f"{kept} kept (same inputs)" in capsys.readouterr().out
        assert (out / "track.json").is_file()


def test_sigterm_ends_recon_like_ctrl_c(base, tmp_path):
    out = tmp_path / "out"
    argv = ["recon", str(base / "cap"), str(out), "--workers", "1", "--quiet"]
    _like_ctrl_c(_terminated(argv, lambda: bool(_meshes(out))), "recon")
    assert main(argv) == 0
    assert len(_meshes(out)) == 6 and _hidden(out) == []


def test_sigterm_ends_ingest_like_ctrl_c(base, tmp_path):
    cap = tmp_path / "plates"
    shutil.copytree(base / "plates", cap)
    _like_ctrl_c(_terminated(["ingest", str(cap), "--quiet"], lambda: True), "ingest")
    assert main(["ingest", str(cap), "--quiet"]) == 0
    assert len(list((cap / "masks").rglob("*.png"))) == 4 * 6 and _hidden(cap) == []


def test_sigterm_ends_skeleton_like_ctrl_c(base, tmp_path):
    cap = tmp_path / "cap"
    shutil.copytree(base / "cap", cap)
    before = (cap / "skeleton.json").read_bytes()
    argv = ["skeleton", str(cap), "--method", "hull", "--force"]
    _like_ctrl_c(_terminated(argv, lambda: True), "skeleton")
    assert (cap / "skeleton.json").read_bytes() == before and _hidden(cap) == []


def test_sigterm_during_a_native_import_ends_like_ctrl_c(base, monkeypatch, capsys):
    """A SIGTERM that lands while a pybind11 module (Open3D, pycolmap) initialises comes out
    of the import as ``ImportError: initialization failed`` raised from it (seen with a timer
    on ``import open3d``); the command still ends as terminated, not as an internal error."""
    import data_tools.cli as cli

    def importing(args):
        try:
            os.kill(os.getpid(), signal.SIGTERM)
            time.sleep(10)
        except cli.Terminated as exc:
            raise ImportError("initialization failed") from exc

    monkeypatch.setattr(cli, "_refuse_loops", importing)
    assert main(["info", str(base / "cap")]) == 143
    assert capsys.readouterr().err.splitlines() == ["mvcap info: terminated (SIGTERM)"]
