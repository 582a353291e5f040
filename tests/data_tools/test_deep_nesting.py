"""JSON and TOML nested tens of thousands deep (issue 27, item 5): one line naming the file,
and a record of OUT's own that is so broken counts as missing and is made again."""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest

from data_tools.cli import main
from data_tools.errors import CaptureError
from data_tools.files.jsonio import read_json
from data_tools.files.schema import FrameRecord, RunState, read_validated
from data_tools.files.toml import read_toml

DEEP_JSON = "[" * 100_000 + "]" * 100_000
DEEP_TOML = "a = " + "[" * 50_000 + "]" * 50_000 + "\n"


@pytest.fixture(scope="module")
def capture(tmp_path_factory) -> Path:
    path = tmp_path_factory.mktemp("deep") / "cap"
    argv = ["synth", "paper-cg", str(path), "--frames", "0:2", "--cameras", "4"]
    assert main([*argv, "--resolution", "160x120", "--quiet"]) == 0
    return path


@pytest.fixture(scope="module")
def reference(capture, tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("deep") / "out"
    assert (
        main(["run", str(capture), str(out), "--voxel", "0.05", "--workers", "1", "--quiet"]) == 0
    )
    return out


def _mvcap(capfd, *argv) -> tuple[int, str, list[str]]:
    capfd.readouterr()
    code = main([str(a) for a in argv])
    captured = capfd.readouterr()
    return code, captured.out, captured.err.strip().splitlines()


def test_the_readers_say_so_in_one_line(tmp_path):
    (tmp_path / "deep.json").write_text(DEEP_JSON)
    (tmp_path / "deep.toml").write_text(DEEP_TOML)
    with pytest.raises(CaptureError, match=r"deep\.json: invalid JSON: nested too deeply"):
        read_json(tmp_path / "deep.json")
    with pytest.raises(CaptureError, match=r"deep\.toml: invalid TOML: nested too deeply"):
        read_toml(tmp_path / "deep.toml")


@pytest.mark.parametrize("record", ["run.json", "meshes/000001.json"])
def test_a_deep_record_of_out_is_remade(record, capture, reference, tmp_path, capfd):
    out = tmp_path / "out"
    shutil.copytree(reference, out)
    (out / record).write_text(DEEP_JSON)
    code, printed, errors = _mvcap(capfd, "run", capture, out, "--voxel", "0.05", "--quiet")
    assert code == 0, errors
    if record == "run.json":
        assert read_validated(RunState, out / record, "a run.json").track_inputs is not None
    else:
        assert read_validated(FrameRecord, out / record, "a frame record").frame == "000001"
        assert "1 reconstructed, 1 kept" in printed


@pytest.mark.parametrize(
    "command, broken",
    [
        ("info {cap}", "{cap}/skeleton.json"),
        ("eval {out} --gt {cap}/ground_truth", "{out}/track.json"),
        ("report {out}", "{out}/track.json"),
        ("report {out}", "{out}/eval.json"),
        ("run {cap} {new} --config {tmp}/deep.toml", "{tmp}/deep.toml"),
    ],
)
def test_a_deep_file_is_one_line(command, broken, capture, reference, tmp_path, capfd):
    cap, out = tmp_path / "cap", tmp_path / "out"
    shutil.copytree(capture, cap)
    shutil.copytree(reference, out)
    names = {"cap": cap, "out": out, "new": tmp_path / "new", "tmp": tmp_path}
    path = Path(broken.format(**names))
    path.write_text(DEEP_TOML if path.suffix == ".toml" else DEEP_JSON)
    code, _, errors = _mvcap(capfd, *command.format(**names).split())
    assert code == 1
    assert len(errors) == 1 and f"{path}: invalid" in errors[0], errors
    assert "nested too deeply" in errors[0] and "internal error" not in errors[0]
    assert not (tmp_path / "new").exists()
