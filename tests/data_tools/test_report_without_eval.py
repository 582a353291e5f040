"""`mvcap report OUT` of a run that was not evaluated (issue 27, item 19 and a friction): it
named OUT/track.json's method "unknown method" though the file records it, and without
--capture it showed no images, overlays or camera layout though OUT/run.json records the
capture."""

from __future__ import annotations

import shutil
from pathlib import Path

from data_tools.cli import main
from data_tools.files.jsonio import read_json, write_json
from data_tools.report.style import METHOD_LABELS


def _copy(tracked_run: tuple[Path, Path], tmp_path: Path) -> Path:
    out = tmp_path / "out"
    shutil.copytree(tracked_run[1], out)
    return out


def _page(out: Path) -> str:
    assert main(["report", str(out)]) == 0
    return (out / "report" / "index.html").read_text(encoding="utf-8")


def test_the_method_comes_from_track_json(tracked_run, tmp_path):
    page = _page(_copy(tracked_run, tmp_path))
    assert f"Track: track.json: {METHOD_LABELS['full']}, 2 frames" in page
    assert "unknown method" not in page


def test_the_capture_comes_from_run_json(tracked_run, tmp_path):
    out = _copy(tracked_run, tmp_path)
    page = _page(out)
    assert "no capture" not in page
    assert {"camera_layout.png", "overlay_000000.png"} <= {
        p.name for p in (out / "report").iterdir()
    }


def test_a_recorded_capture_that_is_gone_is_said(tracked_run, tmp_path):
    out = _copy(tracked_run, tmp_path)
    gone = tmp_path / "gone"
    write_json(out / "run.json", read_json(out / "run.json") | {"capture": str(gone)})
    page = _page(out)
    assert f"the capture {out / 'run.json'} names, {gone}, is not there any more" in page
    assert "no capture (give --capture)" in page
