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
