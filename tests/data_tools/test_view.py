"""`mvcap view OUT`: the Rerun recording is written and reads back with the SDK (meshes, the
tracked, plain-ICP and true skeletons, cameras with images, one row per frame)."""

from __future__ import annotations

import numpy as np
import pytest

from data_tools.cli import main
from data_tools.files.track import read_track
from data_tools.report.recording import viewer

rrchunk = pytest.importorskip("rerun.chunk", reason="rerun-sdk (the view extra) writes .rrd")


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    root = tmp_path_factory.mktemp("view")
    capture, out = root / "cap", root / "out"
    args = ["synth", "paper-cg", str(capture), "--frames", "0:3", "--cameras", "3"]
    assert main([*args, "--resolution", "96x72", "--quiet"]) == 0
    assert main(["run", str(capture), str(out), "--voxel", "0.05", "--quiet"]) == 0
    gt = str(capture / "ground_truth")
    assert main(["eval", str(out), "--gt", gt, "--methods", "icp", "--quiet"]) == 0
    return out


def _rows(path) -> dict[str, list]:
    """Entity path -> its chunks' record batches, read back with rerun's RRD reader."""
    rows = {}
    for chunk in rrchunk.RrdReader(str(path)).store().stream():
        rows.setdefault(chunk.entity_path, []).append(chunk.to_record_batch())
    return rows


def test_view_writes_a_recording_that_reads_back(run, capsys):
    assert main(["view", str(run)]) == 0
    printed = capsys.readouterr().out
    assert f"open it with {' '.join(viewer())} {run / 'view.rrd'}" in printed
    rows = _rows(run / "view.rrd")
    frames = sorted(f for b in rows["/world/mesh"] for f in b.column("frame").to_pylist())
    assert frames == [0, 1, 2]
    for label in ("track", "icp", "truth"):
        assert f"/world/skeleton/{label}/joints" in rows
    assert {f"/world/cameras/cam0{i}/image" for i in range(3)} <= rows.keys()
    batch = rows["/world/skeleton/track/joints"][0]
    frame = batch.column("frame").to_pylist()[0]
    logged = np.array(batch.column("Points3D:positions").to_pylist()[0])
    track = read_track(run / "track.json")
    np.testing.assert_allclose(logged, track.positions_of(f"{frame:06d}"), atol=1e-6)


def test_view_of_a_folder_without_a_run_is_one_line(tmp_path, capsys):
    (tmp_path / "empty").mkdir()
    assert main(["view", str(tmp_path / "empty")]) == 1
    assert "nothing to show" in capsys.readouterr().err
