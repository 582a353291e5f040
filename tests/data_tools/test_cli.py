import subprocess
import sys

import pytest

from data_tools.cli import main

MVCAP = [sys.executable, "-m", "data_tools.cli"]


def _run(*args):
    return subprocess.run([*MVCAP, *map(str, args)], capture_output=True, text=True, timeout=300)


def test_info_summarises_a_capture(paper_cg_small):
    result = _run("info", paper_cg_small)
    assert result.returncode == 0, result.stderr
    out = result.stdout
    assert "colmap (15 cameras)" in out and "320x240" in out
    assert "19 (000000 .. 000018)" in out and "4 joints, 3 bones (1.00-1.00 m)" in out


@pytest.mark.parametrize(
    "args, message",
    [
        (
            ["info", "/nonexistent/capture"],
            "mvcap info: error: /nonexistent/capture: capture directory not found",
        ),
        (
            ["synth", "paper-cg", "{tmp}/x", "--resolution", "big"],
            "--resolution 'big': expected WIDTHxHEIGHT",
        ),
        (
            ["synth", "paper-cg", "{tmp}/x", "--frames", "30:40"],
            "--frames '30:40' selects nothing out of 19 frames",
        ),
        (["synth", "paper-cg", "{tmp}/x", "--cameras", "1"], "--cameras 1: use 2 to 200 cameras"),
    ],
)
def test_bad_input_is_one_line_and_exit_1(tmp_path, args, message):
    result = _run(*(a.format(tmp=tmp_path) for a in args))
    assert result.returncode == 1
    assert result.stderr.strip().splitlines() == [message.replace("{tmp}", str(tmp_path))] or (
        message in result.stderr and len(result.stderr.strip().splitlines()) == 1
    ), result.stderr
    assert "Traceback" not in result.stderr


def test_synth_never_overwrites_without_force(tmp_path, capsys):
    out = tmp_path / "cap"
    out.mkdir()
    (out / "precious.txt").write_text("keep me")
    args = [
        "synth",
        "paper-cg",
        str(out),
        "--resolution",
        "64x48",
        "--cameras",
        "3",
        "--frames",
        "0:1",
        "--quiet",
    ]
    assert main(args) == 1
    assert "directory is not empty (use --force to replace it)" in capsys.readouterr().err
    assert (out / "precious.txt").read_text() == "keep me"
    assert main([*args, "--force"]) == 0
    assert not (out / "precious.txt").exists() and (out / "skeleton.json").exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["cap"]  # no partial or old copies


def test_synth_frames_do_not_depend_on_which_others_are_rendered(tmp_path):
    """Each frame's noise has its own stream: frame 6 alone is frame 6 of a longer render."""
    argv = ["--cameras", "3", "--resolution", "64x48", "--quiet"]
    assert main(["synth", "paper-cg", str(tmp_path / "a"), "--frames", "5:7", *argv]) == 0
    assert main(["synth", "paper-cg", str(tmp_path / "b"), "--frames", "6:7", *argv]) == 0
    for kind in ("images", "masks"):
        for cam in ("cam00", "cam02"):
            a = (tmp_path / "a" / kind / cam / "000006.png").read_bytes()
            assert a == (tmp_path / "b" / kind / cam / "000006.png").read_bytes()
    five = (tmp_path / "a" / "images" / "cam00" / "000005.png").read_bytes()
    assert five != (tmp_path / "a" / "images" / "cam00" / "000006.png").read_bytes()
