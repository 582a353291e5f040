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
def small_run(tmp_path_factory) -> Path:
    """``cap``: paper-cg, frames 0-1, 4 cameras at 96x72; ``out``: its hulls (`recon
    --no-refine`), tracked by `full`. Copy what a test changes."""
    from data_tools.cli import main

    root = tmp_path_factory.mktemp("small-run")
    cap, out = root / "cap", root / "out"
    synth = ["synth", "paper-cg", str(cap), "--frames", "0:2", "--cameras", "4"]
    assert main([*synth, "--resolution", "96x72", "--quiet"]) == 0
    assert main(["recon", str(cap), str(out), "--no-refine", "--quiet"]) == 0
    assert main(["track", str(cap), str(out), "--quiet"]) == 0
    return root
