"""Files a user names are read only when they are regular files of a sane size (issue 27, item
9): `--template /dev/zero` is refused at once, not read until the kernel kills mvcap; a FIFO
does not block any reader; and every reader goes through the one rule, checks.files."""

from __future__ import annotations

import os
import re
import resource
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

from checks.files import LIMITS
from data_tools.cli import main
from data_tools.errors import CaptureError
from data_tools.files.bvh import read_bvh
from data_tools.files.images import read_image
from data_tools.files.jsonio import read_json
from data_tools.files.skeleton import read_skeleton
from data_tools.files.toml import read_toml
from data_tools.ingest.video import video_info
from data_tools.reconstruction.files import read_visibility
from recon.calibration import (
    read_colmap,
    read_easymocap,
    read_middlebury_par,
    read_opencv_xml,
    read_pose2sim_toml,
)
from recon.calibration.common import image_size
from recon.errors import ReconError
from recon.mesh_io import read_ply

ROOT = Path(__file__).resolve().parents[2]


def _colmap(folder: Path) -> None:
    read_colmap(folder.parent)


def _easymocap(path: Path) -> None:
    read_easymocap(path, path.parent / "extri.yml")


READERS = {
    "json": read_json,
    "toml": read_toml,
    "skeleton": read_skeleton,
    "bvh": read_bvh,
    "ply": read_ply,
    "image": read_image,
    "image size": image_size,
    "opencv xml": lambda path: read_opencv_xml(path, "c", 64, 48),
    "easymocap": _easymocap,
    "pose2sim": read_pose2sim_toml,
    "middlebury": read_middlebury_par,
    "colmap": _colmap,
    "video": video_info,
    "visibility": read_visibility,
}


def _outcome(read, path: Path) -> Exception | None:
    """What ``read(path)`` raised; fails the test when it blocks (then lets it go on)."""
    outcome = {}

    def target():
        try:
            read(path)
        except Exception as exc:
            outcome["error"] = exc

    thread = threading.Thread(target=target, daemon=True)
    thread.start()
    thread.join(10)
    if thread.is_alive():
        os.close(os.open(path, os.O_WRONLY | os.O_NONBLOCK))  # the blocked open returns
        thread.join(10)
        pytest.fail(f"the reader blocked on the FIFO {path}")
    return outcome.get("error")


@pytest.mark.parametrize("name", READERS)
def test_a_fifo_is_refused_at_once_by_every_reader(name, tmp_path):
    folder = tmp_path / "calibration"
    folder.mkdir()
    path = folder / ("cameras.txt" if name == "colmap" else "input")
    os.mkfifo(path)
    error = _outcome(READERS[name], path)
    assert isinstance(error, (CaptureError, ReconError)), repr(error)
    assert f"{path}: is a FIFO, not a regular" in str(error)


@pytest.mark.parametrize(
    "command, kind",
    [
        ("run {cap} {tmp}/out --config {path}", "configuration"),
        ("info {cap}", "skeleton"),
        ("import-pose2sim {src} {tmp}/new --calibration {path}", "calibration"),
    ],
)
def test_a_file_larger_than_its_kind_is_refused_before_it_is_read(command, kind, tmp_path, capfd):
    cap, src = tmp_path / "cap", tmp_path / "src"
    assert (
        main(
            ["synth", "paper-cg", str(cap), "--frames", "0:1", "--cameras", "2"]
            + ["--resolution", "64x48", "--quiet"]
        )
        == 0
    )
    (src / "videos").mkdir(parents=True)
    path = cap / "skeleton.json" if kind == "skeleton" else tmp_path / "big"
    with open(path, "wb") as fh:
        fh.truncate(LIMITS[kind] + 1)  # sparse: no disk, and no memory unless read
    capfd.readouterr()
    argv = command.format(cap=cap, tmp=tmp_path, path=path, src=src).split()
    assert main(argv) == 1
    errors = capfd.readouterr().err.strip().splitlines()
    assert len(errors) == 1 and f"{path}: 64 MiB, over the 64 MiB limit of {kind}" in errors[0]
    assert not (tmp_path / "out").exists() and not (tmp_path / "new").exists()


def test_a_template_that_is_a_device_is_refused_at_once(tmp_path):
    """The issue's probe, in a process whose memory is capped (the old reader was killed at
    22 GB; capped, it fails with a MemoryError instead)."""
    cap = tmp_path / "cap"
    assert (
        main(
            ["synth", "paper-cg", str(cap), "--frames", "0:1", "--cameras", "4"]
            + ["--resolution", "160x120", "--quiet"]
        )
        == 0
    )
    before = (cap / "skeleton.json").read_bytes()

    def cap_memory():
        resource.setrlimit(resource.RLIMIT_AS, (6 << 30, 6 << 30))

    argv = ["skeleton", str(cap), "--method", "hull", "--template", "/dev/zero", "--force"]
    start = time.perf_counter()
    done = subprocess.run(
        [sys.executable, "-m", "data_tools.cli", *argv],
        capture_output=True,
        text=True,
        cwd=ROOT,
        preexec_fn=cap_memory,
        timeout=300,
    )
    assert done.returncode == 1
    assert done.stderr.strip() == (
        "mvcap skeleton: error: /dev/zero: is a character device, not a regular file"
    )
    assert time.perf_counter() - start < 60
    assert (cap / "skeleton.json").read_bytes() == before


# Reads that do not go through checks.files, and why they need not.
RAW_READS_ALLOWED = {
    "data_tools/parallel/memory.py": "the cgroup's own files under /sys/fs/cgroup",
    "data_tools/pipeline/outdir.py": "OUT's own records, saved to restore them (is_file first)",
    "data_tools/ingest/avi_index.py": "a video that video_info has checked (checks.files)",
    "recon/calibration/common.py": "Pillow opens an image regular_file has checked",
    "data_tools/ingest/video.py": "OpenCV opens a video regular_file has checked",
}
RAW_READ = re.compile(
    r"\.read_text\(|\.read_bytes\(|np\.fromfile\(|np\.load\(|json\.load\(|tomllib\.load\("
    r"|Image\.open\(|VideoCapture\(|(?<![\w.])open\([^)]*[\"']r"
)


def test_every_reader_of_a_file_goes_through_checks_files():
    found = {}
    for package in ("recon", "tracking", "data_tools"):
        for path in sorted((ROOT / package).rglob("*.py")):
            for line in path.read_text().splitlines():
                if RAW_READ.search(line) and "opened(" not in line:
                    found.setdefault(str(path.relative_to(ROOT)), []).append(line.strip())
    assert set(found) == set(RAW_READS_ALLOWED), found
