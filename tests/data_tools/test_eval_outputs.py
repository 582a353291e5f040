"""`mvcap eval` refuses a track.json that lists a frame twice (issue 27, item 13) and replaces a
method's folder behind a symbolic link through it, leaving nothing beside it (item 22)."""

from __future__ import annotations

import json
import shutil

from data_tools.cli import main


def test_a_track_listing_a_frame_twice_is_one_line(tracked_run, tmp_path, capsys):
    """Frame 000001 renamed 000000: eval scored one frame twice and dropped the other."""
    capture, reference = tracked_run
    out = tmp_path / "out"
    shutil.copytree(reference, out)
    track = json.loads((out / "track.json").read_text())
    track["frames"][1]["frame"] = track["frames"][0]["frame"]
    (out / "track.json").write_text(json.dumps(track))
    assert main(["eval", str(out), "--gt", str(capture / "ground_truth")]) == 1
    (line,) = capsys.readouterr().err.strip().splitlines()
    assert line.endswith("track.json: not a track file (frames: frame 000000 is listed twice)")
    assert not (out / "eval.json").exists()


def test_a_method_folder_behind_a_link_is_replaced_through_it(tracked_run, tmp_path):
    capture, reference = tracked_run
    out, elsewhere = tmp_path / "out", tmp_path / "disk" / "icp"
    shutil.copytree(reference, out)
    elsewhere.mkdir(parents=True)
    (elsewhere / "stale.txt").write_text("an earlier run's")
    (out / "methods").mkdir()
    (out / "methods" / "icp").symlink_to(elsewhere)
    gt = str(capture / "ground_truth")
    assert main(["eval", str(out), "--gt", gt, "--methods", "icp", "--force", "--quiet"]) == 0
    assert sorted(p.name for p in (out / "methods").iterdir()) == ["icp"]
    assert (out / "methods" / "icp").is_symlink() and (elsewhere / "track.json").is_file()
    assert not (elsewhere / "stale.txt").exists()
    assert [p.name for p in elsewhere.parent.iterdir()] == ["icp"]
