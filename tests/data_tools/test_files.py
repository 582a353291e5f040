"""The JSON writer's streamed lists: the same data back, one item per line, nothing half-written."""

import json

import pytest

from data_tools.files.jsonio import read_json, write_json


@pytest.mark.parametrize("count", [0, 1, 3])
def test_rows_are_written_one_per_line_and_read_back(tmp_path, count):
    data = {
        "joints": ["a", "b"],
        "frames": [{"frame": f"{i:06d}", "x": [i, 0.5]} for i in range(count)],
    }
    data["tracker"] = {"method": "full"}
    path = tmp_path / "track.json"
    write_json(path, data, rows="frames")
    assert read_json(path) == data
    lines = path.read_text().splitlines()
    assert [json.loads(line.strip().rstrip(",")) for line in lines if '"frame"' in line] == data[
        "frames"
    ]


def test_a_failed_write_leaves_the_old_file_and_no_temporary(tmp_path):
    path = tmp_path / "track.json"
    write_json(path, {"frames": [1]}, rows="frames")
    with pytest.raises(ValueError):
        write_json(path, {"frames": [1, float("nan")]}, rows="frames")
    assert read_json(path) == {"frames": [1]}
    assert [p.name for p in tmp_path.iterdir()] == ["track.json"]
