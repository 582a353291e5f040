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


TAKE_SIZE = (96, 72)


def _take_video(path, n_frames, seed=0, subject=True, size=TAKE_SIZE):
    """Frame k: a yellow block whose column encodes k, on a textured grey room (MJPG)."""
    import cv2
    import numpy as np

    room = np.random.default_rng(seed).integers(60, 120, (size[1], size[0], 3), dtype=np.uint8)
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"MJPG"), 25, size)
    for k in range(n_frames):
        frame = room.copy()
        if subject:
            cv2.rectangle(frame, (6 + 9 * k, 20), (20 + 9 * k, 50), (250, 240, 30), -1)
        writer.write(frame)
    writer.release()


@pytest.fixture
def take_video():
    """The writer of :func:`take`'s videos: ``(path, n_frames, seed=0, subject=True,
    size=(96, 72))``."""
    return _take_video


@pytest.fixture
def take(tmp_path) -> Path:
    """A capture for `mvcap ingest`: two cameras at 96x72, 7 frames each, and their
    empty-room videos."""
    import numpy as np

    from data_tools.synth.cameras import look_at
    from recon.calibration import write_colmap_text

    root = tmp_path / "cap"
    (root / "videos").mkdir(parents=True)
    (root / "background").mkdir()
    K = np.array([[80.0, 0, 47.5], [0, 80, 35.5], [0, 0, 1]])
    cams = [look_at(f"cam0{i}", [3 * i - 1.5, -3, 1], [0, 0, 1], K, *TAKE_SIZE) for i in range(2)]
    write_colmap_text(cams, root / "calibration")
    for i, cam in enumerate(cams):
        _take_video(root / "videos" / f"{cam.name}.avi", 7, i)
        _take_video(root / "background" / f"{cam.name}.avi", 5, i, subject=False)
    return root
