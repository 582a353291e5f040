"""Shared fixtures: paths to the real recordings and small synthetic captures built once."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

SHARED_DATA = Path(__file__).resolve().parents[1].parent / "shared" / "data"


@pytest.fixture(scope="session")
def shared_data() -> Path:
    """``../shared/data`` beside the repository; its absence is an error, not a skip."""
    assert SHARED_DATA.is_dir(), f"{SHARED_DATA} is missing: the tests read the real recordings"
    return SHARED_DATA


@pytest.fixture(scope="session")
def paper_cg_small(tmp_path_factory) -> Path:
    """All 19 paper-cg frames, 15 cameras at 320x240: enough to measure phantom and contact."""
    from data_tools.cli import main

    out = tmp_path_factory.mktemp("synth") / "paper-cg"
    assert main(["synth", "paper-cg", str(out), "--resolution", "320x240", "--quiet"]) == 0
    return out


@pytest.fixture
def dead_pid() -> int:
    """The id of a process that has ended, as the temporaries of a killed writer carry."""
    child = subprocess.Popen([sys.executable, "-c", ""])
    child.wait()
    return child.pid


@pytest.fixture(scope="session")
def tracked_run(tmp_path_factory) -> tuple[Path, Path]:
    """``(capture, OUT)``: paper-cg frames 0-1, 3 cameras at 96x72, reconstructed at 5 cm and
    tracked (about 5 s); copy OUT before changing it."""
    from data_tools.cli import main

    root = tmp_path_factory.mktemp("tracked")
    capture, out = root / "cap", root / "out"
    argv = ["synth", "paper-cg", str(capture), "--frames", "0:2", "--cameras", "3"]
    assert main([*argv, "--resolution", "96x72", "--quiet"]) == 0
    assert (
        main(["run", str(capture), str(out), "--voxel", "0.05", "--workers", "1", "--quiet"]) == 0
    )
    return capture, out
