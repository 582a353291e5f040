"""`mvcap report OUT` of a run that was not evaluated (issue 27, item 19 and a friction): it
named OUT/track.json's method "unknown method" though the file records it, and without
--capture it showed no images, overlays or camera layout though OUT/run.json records the
capture."""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest

from data_tools.cli import main
from data_tools.report.style import METHOD_LABELS


@pytest.fixture(scope="module")
def run(tmp_path_factory) -> Path:
    """``cap``: paper-cg, 2 frames, 4 cameras at 96x72; ``out``: its hulls, tracked by full."""
    root = tmp_path_factory.mktemp("report")
    cap, out = root / "cap", root / "out"
    synth = ["synth", "paper-cg", str(cap), "--frames", "0:2", "--cameras", "4"]
    assert main([*synth, "--resolution", "96x72", "--quiet"]) == 0
    assert main(["recon", str(cap), str(out), "--no-refine", "--quiet"]) == 0
    assert main(["track", str(cap), str(out), "--quiet"]) == 0
    return root


def _page(out: Path) -> str:
    assert main(["report", str(out)]) == 0
    return (out / "report" / "index.html").read_text(encoding="utf-8")


def test_the_method_comes_from_track_json(run):
    page = _page(run / "out")
    assert f"Track: track.json: {METHOD_LABELS['full']}, 2 frames" in page
    assert "unknown method" not in page


def test_the_capture_comes_from_run_json(run):
    page = _page(run / "out")
    assert "no capture" not in page
    assert {"camera_layout.png", "overlay_000000.png"} <= {
        p.name for p in (run / "out" / "report").iterdir()
    }


def test_a_recorded_capture_that_is_gone_is_said(run, tmp_path):
    out = tmp_path / "out"
    shutil.copytree(run / "out", out)
    cap = run / "cap"
    moved = cap.rename(run / "moved")
    try:
        page = _page(out)
    finally:
        moved.rename(cap)
    assert f"the capture {out / 'run.json'} names, {cap}, is not there any more" in page
    assert "no capture (give --capture)" in page
