import os
import re
import resource
import signal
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
            "--frames '30:40' selects no frame: it takes frame numbers, and the frames are "
            "000000 .. 000018 (19)",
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


_IMPORTS_AFTER_HELP = """
import sys
from data_tools.cli import main
try:
    main(sys.argv[1:])
except SystemExit:
    pass
print(" ".join(sorted(sys.modules)))
"""


@pytest.mark.parametrize(
    "args, heavy",
    [
        (["--help"], ("numpy", "open3d", "scipy", "cv2", "matplotlib")),
        (["--version"], ("numpy", "open3d", "scipy")),
        (["report", "--help"], ("numpy", "open3d", "matplotlib")),
        (["view", "--help"], ("numpy", "open3d", "rerun")),
        (["recon", "--help"], ("open3d", "scipy", "maxflow", "matplotlib")),
        (["track", "--help"], ("open3d", "scipy.spatial", "matplotlib")),
        (["run", "--help"], ("open3d", "scipy.spatial", "matplotlib", "dask")),
        (["eval", "--help"], ("open3d", "scipy.stats", "matplotlib")),
    ],
)
def test_help_loads_no_stage(args, heavy):
    """`mvcap --help` and `mvcap CMD --help` import only what the flags' defaults need: the
    start-up time (bench/cli_startup.py) follows from what is imported."""
    code = _IMPORTS_AFTER_HELP
    result = subprocess.run(
        [sys.executable, "-c", code, *args], capture_output=True, text=True, timeout=120
    )
    loaded = set(result.stdout.split())
    assert loaded, result.stderr
    assert not [name for name in heavy if name in loaded]


def test_version_names_the_distribution():
    result = _run("--version")
    assert result.returncode == 0 and result.stdout.startswith("mvcap ")


# ---------------------------------------------------------------- the process (issue 16, item 9)
def test_a_reader_that_stops_early_ends_the_command_quietly(paper_cg_small):
    """`mvcap info CAP | head -0`: the pipe is closed before mvcap writes; like any Unix tool it
    exits quietly with the status SIGPIPE gives (141), no "error: Broken pipe"."""
    read, write = os.pipe()
    os.close(read)
    try:
        result = subprocess.run(
            [*MVCAP, "info", str(paper_cg_small)], stdout=write, stderr=subprocess.PIPE, timeout=300
        )
    finally:
        os.close(write)
    assert result.returncode == 128 + signal.SIGPIPE
    assert result.stderr == b""


def _limit_file_size(limit: int):
    return lambda: resource.setrlimit(resource.RLIMIT_FSIZE, (limit, limit))


@pytest.mark.parametrize("command", ["synth", "run"])
def test_a_write_that_fails_names_its_file(command, tmp_path):
    """A file-size limit (``ulimit -f``) makes writes fail as a full disk does, after the file
    is opened; the error line names the file (synth: an image; run: a frame's PLY, written by
    recon's own writer), and no temporary is left."""
    cap = tmp_path / "cap"
    small = ["--resolution", "64x48", "--cameras", "3", "--frames", "0", "--quiet"]
    if command == "run":
        assert main(["synth", "paper-cg", str(cap), *small]) == 0
    argv = {
        "synth": ["synth", "paper-cg", cap, *small],
        "run": ["run", cap, tmp_path / "out", "--workers", "1", "--voxel", "0.05", "--quiet"],
    }[command]
    result = subprocess.run(
        [*MVCAP, *map(str, argv)],
        capture_output=True,
        text=True,
        timeout=300,
        preexec_fn=_limit_file_size(4096),
    )
    lines = result.stderr.strip().splitlines()
    assert result.returncode == 1 and len(lines) == 1, result.stderr
    named = rf"mvcap {command}: error: {re.escape(str(tmp_path))}/\S+: File too large$"
    assert re.match(named, lines[0]), lines[0]
    assert [p for p in tmp_path.rglob("*") if ".tmp" in p.name or ".partial-" in p.name] == []
    if command == "synth":
        assert sorted(p.name for p in tmp_path.iterdir()) == []
