"""`mvcap run` end to end on a small capture: resume, SIGKILL mid-run, config, logs, bad input."""

import hashlib
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import cv2
import psutil
import pytest

from data_tools.capture.load import load_capture
from data_tools.cli import main
from data_tools.files.jsonio import read_json
from data_tools.files.toml import dumps, read_toml
from data_tools.pipeline.record import update_state
from data_tools.reconstruction.files import frame_complete
from data_tools.reconstruction.options import ReconOptions
from data_tools.reconstruction.provenance import frame_inputs
from recon.visual_hull import HullOptions

# Six frames at 3 cm: about half a second each, long enough to kill a run between frames.
RUN = ["--voxel", "0.03", "--quiet"]
TEMPORARY = (".tmp", ".partial-", ".old-")


@pytest.fixture(scope="module")
def capture(tmp_path_factory) -> Path:
    path = tmp_path_factory.mktemp("run") / "cap"
    argv = ["synth", "paper-cg", str(path), "--frames", "4:10", "--cameras", "6"]
    assert main([*argv, "--resolution", "160x120", "--quiet"]) == 0
    return path


@pytest.fixture(scope="module")
def reference(capture, tmp_path_factory) -> Path:
    """An uninterrupted in-process run."""
    out = tmp_path_factory.mktemp("reference") / "out"
    assert main(["run", str(capture), str(out), "--workers", "1", *RUN]) == 0
    return out


def snapshot(root: Path) -> dict:
    """Every file under ``root`` with the SHA-256 of its content."""
    return {
        str(p.relative_to(root)): hashlib.sha256(p.read_bytes()).hexdigest()
        for p in sorted(root.rglob("*"))
        if p.is_file()
    }


def track_without_timings(path: Path) -> dict:
    record = read_json(path)
    for frame in record["frames"]:
        frame.pop("seconds")
    return record


def assert_same_results(out: Path, reference: Path) -> None:
    meshes = sorted(p.name for p in (reference / "meshes").iterdir())
    assert sorted(p.name for p in (out / "meshes").iterdir()) == meshes
    for name in meshes:
        if name.endswith((".ply", ".vis.npz")):
            assert (out / "meshes" / name).read_bytes() == (
                reference / "meshes" / name
            ).read_bytes()
    assert track_without_timings(out / "track.json") == track_without_timings(
        reference / "track.json"
    )
    assert (out / "motion.bvh").read_bytes() == (reference / "motion.bvh").read_bytes()
    assert (out / "model" / "model.ply").read_bytes() == (
        reference / "model" / "model.ply"
    ).read_bytes()
    left = [p for p in out.rglob("*") if any(t in p.name for t in TEMPORARY)]
    assert left == []


def test_outputs_config_and_log(capture, reference):
    assert sorted(p.name for p in (reference / "meshes").glob("*.ply")) == [
        f"{f:06d}.ply" for f in range(4, 10)
    ]
    frames = read_json(reference / "track.json")["frames"]
    assert [f["frame"] for f in frames] == [f"{f:06d}" for f in range(4, 10)]
    config = read_toml(reference / "config.toml")
    assert config["recon"]["hull"]["voxel"] == 0.03
    assert config["track"]["tracker"]["method"] == "full"
    assert read_json(reference / "run.json")["capture"] == str(capture.resolve())
    (log,) = (reference / "logs").glob("run-*.log")
    text = log.read_text()
    assert "voxel = 0.03" in text and "recon in this process" in text
    for f in range(4, 10):
        assert f"recon {f:06d}: done," in text and f"tracked frame {f:06d}:" in text
    assert text.rstrip().endswith("finished")


def test_second_run_keeps_everything(reference, capture, tmp_path, capsys):
    out = tmp_path / "out"
    shutil.copytree(reference, out)
    before = snapshot(out / "meshes") | {"track.json": snapshot(out)["track.json"]}
    assert main(["run", str(capture), str(out), "--workers", "1", *RUN]) == 0
    said = capsys.readouterr().out
    assert "0 reconstructed, 6 kept" in said and "track        kept" in said
    after = snapshot(out / "meshes") | {"track.json": snapshot(out)["track.json"]}
    assert after == before
    assert len(list((out / "logs").glob("run-*.log"))) == 2


def test_broken_frames_are_redone(reference, capture, tmp_path, capsys):
    out = tmp_path / "out"
    shutil.copytree(reference, out)
    (out / "meshes" / "000007.ply").write_bytes(b"ply\nformat binary_little_endian 1.0\n")
    (out / "meshes" / "000008.vis.npz").unlink()
    assert main(["run", str(capture), str(out), "--workers", "1", *RUN]) == 0
    said = capsys.readouterr().out
    # The redone meshes are bit-identical, so the tracking inputs did not change.
    assert "2 reconstructed, 4 kept" in said and "track        kept" in said
    assert_same_results(out, reference)


def test_a_frame_made_with_other_options_is_redone(reference, capture, tmp_path, capsys):
    """A frame's files copied from a run at another voxel are not kept: its record names other
    inputs (issue 16, item 3a)."""
    out = tmp_path / "out"
    shutil.copytree(reference, out)
    other = tmp_path / "other"
    assert (
        main(["run", str(capture), str(other), "--workers", "1", "--voxel", "0.04", "--quiet"]) == 0
    )
    for suffix in (".ply", ".vis.npz", ".json"):
        shutil.copy(other / "meshes" / f"000009{suffix}", out / "meshes" / f"000009{suffix}")
    capsys.readouterr()
    assert main(["run", str(capture), str(out), "--workers", "1", *RUN]) == 0
    said = capsys.readouterr().out
    assert "1 reconstructed, 5 kept" in said and "track        kept" in said
    assert_same_results(out, reference)


def _moved(capture: Path, reference: Path, tmp_path: Path) -> tuple[Path, Path]:
    """Copies of the capture and of its run, the run's record pointed at the copy."""
    cap, out = tmp_path / "cap", tmp_path / "out"
    shutil.copytree(capture, cap)
    shutil.copytree(reference, out)
    update_state(out, capture=str(cap.resolve()))
    return cap, out


def test_changed_masks_or_images_redo_their_frames_and_tracking(
    reference, capture, tmp_path, capsys
):
    """Editing the capture after a run: the frames whose masks or images changed are redone
    (item 3d), and the tracking with them, the others kept byte for byte."""
    cap, out = _moved(capture, reference, tmp_path)
    mask = cap / "masks" / "cam02" / "000007.png"
    levels = cv2.imread(str(mask), cv2.IMREAD_GRAYSCALE)
    levels[:, : levels.shape[1] // 2] = 0
    cv2.imwrite(str(mask), levels)
    image = cap / "images" / "cam04" / "000009.png"
    cv2.imwrite(str(image), 255 - cv2.imread(str(image)))
    kept = {f: (out / "meshes" / f"{f}.ply").read_bytes() for f in ("000004", "000008")}
    capsys.readouterr()
    assert main(["run", str(cap), str(out), "--workers", "1", *RUN]) == 0
    said = capsys.readouterr().out
    assert "2 reconstructed, 4 kept" in said and "tracked      6 frames" in said
    redone = (out / "meshes" / "000007.ply").read_bytes()
    assert redone != (reference / "meshes" / "000007.ply").read_bytes()
    assert kept == {f: (out / "meshes" / f"{f}.ply").read_bytes() for f in kept}
    assert main(["run", str(cap), str(out), "--workers", "1", *RUN]) == 0
    assert "0 reconstructed, 6 kept" in capsys.readouterr().out


def test_tracking_by_another_method_is_not_kept(reference, capture, tmp_path, capsys):
    """`track --method icp --force` into a run's OUT, then `run`: refused, as the [track] table
    differs; with --force the tracking is redone with the run's method (item 3b). A hand-edited
    motion.bvh is not kept either (its digest is in run.json)."""
    out = tmp_path / "out"
    shutil.copytree(reference, out)
    assert main(["track", str(capture), str(out), "--method", "icp", "--force", "--quiet"]) == 0
    capsys.readouterr()
    assert main(["run", str(capture), str(out), "--workers", "1", *RUN]) == 1
    assert "track.tracker.method: 'icp' before, 'full' now" in capsys.readouterr().err
    assert main(["run", str(capture), str(out), "--workers", "1", "--force", *RUN]) == 0
    assert "tracked      6 frames" in capsys.readouterr().out
    assert read_json(out / "track.json")["tracker"]["method"] == "full"
    with (out / "motion.bvh").open("a") as fh:
        fh.write("\n")
    assert main(["run", str(capture), str(out), "--workers", "1", *RUN]) == 0
    assert "tracked      6 frames" in capsys.readouterr().out
    assert_same_results(out, reference)


def test_meshes_behind_a_symbolic_link_are_replaced_through_it(
    reference, capture, tmp_path, capsys
):
    """OUT/meshes a link to another disk: another configuration with --force deletes the
    frames through the link (not silently nothing, item 3c) and keeps the user's own files."""
    out, elsewhere = tmp_path / "out", tmp_path / "disk" / "meshes"
    shutil.copytree(reference, out)
    elsewhere.parent.mkdir()
    shutil.move(out / "meshes", elsewhere)
    (out / "meshes").symlink_to(elsewhere)
    (elsewhere / "notes.txt").write_text("mine")
    argv = ["run", str(capture), str(out), "--workers", "1", "--voxel", "0.04", "--force"]
    capsys.readouterr()
    assert main([*argv, "--quiet"]) == 0
    assert "6 reconstructed, 0 kept" in capsys.readouterr().out
    assert (out / "meshes").is_symlink() and (elsewhere / "notes.txt").read_text() == "mine"
    assert {read_json(p)["voxel"] for p in elsewhere.glob("0*.json")} == {0.04}


def _workers(pid: int) -> list:
    """The Dask worker processes a run has spawned (multiprocessing's spawn_main)."""
    children = psutil.Process(pid).children(recursive=True)
    return [c for c in children if "spawn_main" in " ".join(c.cmdline())]


def test_ctrl_c_on_a_local_cluster_is_one_line(capture, tmp_path):
    """Ctrl-C (SIGINT to the terminal's process group) once two Dask workers run: only mvcap's
    own line, not each worker's traceback (item 9)."""
    out = tmp_path / "out"
    argv = [sys.executable, "-m", "data_tools.cli", "run", str(capture), str(out)]
    run = subprocess.Popen(
        [*argv, "--workers", "2", *RUN],
        start_new_session=True,
        # a background job of a non-interactive shell (as pytest may be) ignores SIGINT, and
        # its children inherit that: the terminal's Ctrl-C is what is being tested
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL),
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        deadline = time.monotonic() + 120
        while len(_workers(run.pid)) < 2 and time.monotonic() < deadline:
            assert run.poll() is None, "the run ended before it could be interrupted"
            time.sleep(0.05)
        time.sleep(1.0)  # the workers are importing or running their first frame
        os.killpg(run.pid, signal.SIGINT)
        err = run.communicate(timeout=120)[1]
    finally:
        if run.poll() is None:
            os.killpg(run.pid, signal.SIGKILL)
    assert run.returncode == 130
    assert err == "mvcap run: interrupted\n"


def test_invalid_track_output_reruns_tracking_only(reference, capture, tmp_path, capsys):
    out = tmp_path / "out"
    shutil.copytree(reference, out)
    (out / "track.json").write_text("{")
    assert main(["run", str(capture), str(out), "--workers", "1", *RUN]) == 0
    said = capsys.readouterr().out
    assert "0 reconstructed, 6 kept" in said and "tracked      6 frames" in said
    assert_same_results(out, reference)


def test_forced_track_change_keeps_meshes_and_reruns_tracking(reference, capture, tmp_path):
    out = tmp_path / "out"
    shutil.copytree(reference, out)
    meshes = snapshot(out / "meshes")
    argv = ["run", str(capture), str(out), "--workers", "1", *RUN, "--method", "icp"]
    assert main(argv) == 1  # refused without --force
    assert main([*argv, "--force"]) == 0
    assert snapshot(out / "meshes") == meshes
    assert read_json(out / "track.json")["tracker"]["method"] == "icp"
    assert read_toml(out / "config.toml")["track"]["tracker"]["method"] == "icp"


def test_forced_recon_change_redoes_every_frame(reference, capture, tmp_path):
    out = tmp_path / "out"
    shutil.copytree(reference, out)
    argv = ["run", str(capture), str(out), "--workers", "1", "--quiet", "--voxel", "0.05"]
    assert main([*argv, "--frames", ":7"]) == 1
    assert main([*argv, "--frames", ":7", "--force"]) == 0
    # Only the selected frames remain, all made with the new voxel.
    assert sorted(p.name for p in (out / "meshes").glob("*.json")) == [
        f"{f:06d}.json" for f in (4, 5, 6)
    ]
    assert {read_json(p)["voxel"] for p in (out / "meshes").glob("*.json")} == {0.05}
    assert read_toml(out / "config.toml")["recon"]["hull"]["voxel"] == 0.05


def test_config_file_with_flags_over_it(capture, tmp_path, capsys):
    config = tmp_path / "run.toml"
    tables = {
        "run": {"frames": ":6"},
        "recon": {"refine": False, "hull": {"voxel": 0.05}},
        "track": {"fps": 50.0, "tracker": {"method": "rho_c"}},
    }
    config.write_text(dumps(tables))
    out = tmp_path / "out"
    argv = ["run", str(capture), str(out), "--config", str(config), "--voxel", "0.04"]
    assert main([*argv, "--workers", "1", "--quiet"]) == 0
    saved = read_toml(out / "config.toml")
    assert saved["run"]["frames"] == ":6" and saved["recon"]["refine"] is False
    assert saved["recon"]["hull"]["voxel"] == 0.04  # the flag wins over the file
    assert saved["track"]["fps"] == 50.0 and saved["track"]["tracker"]["method"] == "rho_c"
    assert read_json(out / "meshes" / "000004.json")["voxel"] == 0.04
    assert sorted(p.name for p in (out / "meshes").glob("*.ply")) == ["000004.ply", "000005.ply"]
    # The saved file is itself a valid --config, and gives the same configuration: here it
    # redoes nothing, and a new OUT made from it alone records the same tables and meshes.
    saved_file = str(out / "config.toml")
    meshes = snapshot(out / "meshes")
    capsys.readouterr()
    again_argv = ["--config", saved_file, "--workers", "1", "--quiet"]
    assert main(["run", str(capture), str(out), *again_argv]) == 0
    said = capsys.readouterr().out
    assert "0 reconstructed, 2 kept" in said and "track        kept" in said
    assert snapshot(out / "meshes") == meshes
    again = tmp_path / "again"
    assert main(["run", str(capture), str(again), *again_argv]) == 0
    assert read_toml(again / "config.toml") == saved
    assert read_json(again / "meshes" / "000004.json")["voxel"] == 0.04
    assert sorted(p.name for p in (again / "meshes").glob("*.ply")) == ["000004.ply", "000005.ply"]


def frame_files(out: Path, frame: str) -> dict[str, tuple[int, int, str]]:
    """The files of one frame in OUT/meshes: ``{name: (inode, mtime_ns, sha256)}``."""
    files = sorted((out / "meshes").glob(f"{frame}.*"))
    return {
        p.name: (p.stat().st_ino, p.stat().st_mtime_ns, hashlib.sha256(p.read_bytes()).hexdigest())
        for p in files
    }


def test_sigkill_mid_run_then_rerun_keeps_finished_frames_and_gives_the_same_result(
    capture, reference, tmp_path, capsys
):
    out = tmp_path / "out"
    argv = [sys.executable, "-m", "data_tools.cli", "run", str(capture), str(out)]
    argv += ["--workers", "1", *RUN]
    run = subprocess.Popen(
        argv, start_new_session=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL
    )
    try:
        deadline = time.monotonic() + 120
        while len(list((out / "meshes").glob("*.ply"))) < 2 and time.monotonic() < deadline:
            assert run.poll() is None, "the run ended before it could be killed"
            time.sleep(0.05)
        os.killpg(run.pid, signal.SIGKILL)
    finally:
        run.wait()
    assert run.returncode == -signal.SIGKILL
    assert len(list((out / "meshes").glob("*.ply"))) < 6 and not (out / "track.json").exists()
    frames = [f"{f:06d}" for f in range(4, 10)]
    loaded = load_capture(capture)
    options = ReconOptions(hull=HullOptions(voxel=0.03))
    finished = {
        f: frame_files(out, f)
        for f in frames
        if frame_complete(out, f, frame_inputs(loaded, f, options))
    }
    assert 1 <= len(finished) < 6, finished
    capsys.readouterr()
    assert main(["run", str(capture), str(out), "--workers", "2", *RUN]) == 0
    said = capsys.readouterr().out
    kept = len(finished)
    assert f"{6 - kept} reconstructed, {kept} kept" in said
    # The frames finished before the kill were reused as they were: same files, not rewritten.
    assert {f: frame_files(out, f) for f in finished} == finished
    assert_same_results(out, reference)


def _write(path: Path, text: str) -> Path:
    path.write_text(text)
    return path


BAD_INPUT = {
    "missing capture": (lambda t, cap: [str(t / "nope")], "capture directory not found"),
    "missing config file": (
        lambda t, cap: [str(cap), "--config", str(t / "none.toml")],
        "configuration file not found",
    ),
    "bad TOML": (
        lambda t, cap: [str(cap), "--config", str(_write(t / "c.toml", "[run\n"))],
        "invalid TOML",
    ),
    "unknown key": (
        lambda t, cap: [str(cap), "--config", str(_write(t / "c.toml", "[recon]\nrefin = 1\n"))],
        "recon: unknown key 'refin'",
    ),
    "wrong type": (
        lambda t, cap: [str(cap), "--config", str(_write(t / "c.toml", "[track]\nfps = 'x'\n"))],
        "track.fps: expected float",
    ),
    "skeleton outside": (
        lambda t, cap: [
            str(cap),
            "--config",
            str(_write(t / "c.toml", "[run]\nskeleton = '../../x.json'\n")),
        ],
        "run.skeleton = '../../x.json' leads outside",
    ),
    "logs outside": (
        lambda t, cap: [str(cap), "--config", str(_write(t / "c.toml", "[run]\nlogs = '/tmp'\n"))],
        "run.logs = '/tmp' leads outside",
    ),
    "config mismatch": (lambda t, cap: [str(cap), "--method", "icp"], "another configuration"),
    "frames without the first": (lambda t, cap: [str(cap), "--frames", "5:7"], "first frame"),
    "zero workers": (lambda t, cap: [str(cap), "--workers", "0"], "--workers 0"),
    "workers and scheduler": (
        lambda t, cap: [str(cap), "--workers", "2", "--scheduler", "tcp://127.0.0.1:1"],
        "not both",
    ),
    "bad voxel": (lambda t, cap: [str(cap), "--voxel", "big"], "--voxel 'big'"),
    "no scheduler": (
        lambda t, cap: [str(cap), "--scheduler", "tcp://127.0.0.1:1", "--force"],
        "cannot connect",
    ),
}


@pytest.mark.parametrize("case", list(BAD_INPUT))
def test_bad_input_is_one_line_and_changes_nothing(case, capture, reference, tmp_path, capsys):
    out = tmp_path / "out"
    shutil.copytree(reference, out)
    before = snapshot(out)
    make_argv, message = BAD_INPUT[case]
    head = make_argv(tmp_path, capture)
    assert main(["run", head[0], str(out), *RUN, *head[1:]]) == 1
    err = capsys.readouterr().err
    assert err.startswith("mvcap run: error: ") and err.count("\n") == 1, err
    assert message in err
    assert snapshot(out) == before


def test_output_of_another_command_is_refused(capture, reference, tmp_path, capsys):
    out = tmp_path / "out"
    out.mkdir()
    (out / "notes.txt").write_text("mine")
    assert main(["run", str(capture), str(out), *RUN]) == 1
    assert "not written by `mvcap run`" in capsys.readouterr().err
    assert sorted(p.name for p in out.iterdir()) == ["notes.txt"]
