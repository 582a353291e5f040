"""TOML configuration: round trips, and one-line errors for every kind of bad value."""

import math
from dataclasses import replace

import pytest

from data_tools.errors import CaptureError
from data_tools.files.toml import dumps, from_dict, read_toml, to_dict
from data_tools.pipeline.config import RunConfig, RunOptions, check_paths, read_config
from data_tools.pipeline.record import differences
from data_tools.reconstruction.options import ReconOptions
from data_tools.track.settings import TrackSettings
from recon.visual_hull import HullOptions
from tracking.solver import ConvergenceCriteria
from tracking.tracker import TrackOptions


def _custom() -> RunConfig:
    tracker = TrackOptions(
        method="rho_p",
        metric="point-to-point",
        strides=(8, 2, 1),
        criteria=ConvergenceCriteria(max_iteration=7, step=0.05),
    )
    return RunConfig(
        run=RunOptions(frames="0:10:2", logs="my logs"),
        recon=ReconOptions(hull=HullOptions(voxel=0.02, max_misses=1), refine=False),
        track=TrackSettings(tracker=tracker, tau_c=0.015, fps=30.0),
    )


@pytest.mark.parametrize("config", [RunConfig(), _custom()], ids=["defaults", "custom"])
def test_round_trip_through_toml_text(config, tmp_path):
    path = tmp_path / "run.toml"
    path.write_text(dumps(to_dict(config)))
    assert from_dict(RunConfig, read_toml(path)) == config


@pytest.mark.parametrize(
    "value",
    [
        "two\nlines",
        'quote " and \\ backslash',
        "tab\there",
        "ünïcødé ✓",
        float("inf"),
        -0.0,
        1e-320,
    ],
)
def test_awkward_values_and_keys_read_back_as_written(value, tmp_path):
    """Strings with newlines, quotes and non-ASCII text, infinities and subnormals, and keys
    with spaces or dots: what tomllib reads from the text is what was written."""
    data = {"run": {"logs": value, "key with spaces": [value], "a.b": {"c d": value}}}
    path = tmp_path / "x.toml"
    path.write_text(dumps(data), encoding="utf-8")
    assert read_toml(path) == data


def test_nan_is_written_as_nan(tmp_path):
    path = tmp_path / "x.toml"
    path.write_text(dumps({"t": {"v": float("nan")}}))
    assert math.isnan(read_toml(path)["t"]["v"])


def test_missing_keys_keep_defaults_and_ints_become_floats(tmp_path):
    path = tmp_path / "run.toml"
    path.write_text(
        "[recon.hull]\nvoxel = 1\n[track]\nfps = 50\n[track.tracker]\nstrides = [2, 1]\n"
    )
    config = from_dict(RunConfig, read_toml(path))
    assert config.recon.hull.voxel == 1.0 and isinstance(config.recon.hull.voxel, float)
    assert config.track.fps == 50.0 and config.track.tracker.strides == (2, 1)
    assert config.recon.refinement == RunConfig().recon.refinement
    assert config.track.tracker.method == "full"


@pytest.mark.parametrize(
    "text, message",
    [
        ("[recon\n", "invalid TOML"),
        ("[recon.hul]\nvoxel = 0.01\n", "recon: unknown key 'hul'"),
        ("colour = true\n", "config: unknown key 'colour'"),
        ("[recon]\nrefine = 1\n", "recon.refine: expected bool, got 1"),
        ("[recon.hull]\nmax_misses = 0.5\n", "recon.hull.max_misses: expected int, got 0.5"),
        ("[track]\nfps = true\n", "track.fps: expected float, got True"),
        ("[track.tracker]\nmethod = 'magic'\n", "track.tracker: unknown method 'magic'"),
        ("[track]\nfps = -1.0\n", "track: fps -1.0: must be a number in [0.1, 10000]"),
        ("[recon.hull]\nvoxel = 'big'\n", "recon.hull: voxel 'big': expected metres"),
        ("recon = 3\n", "recon: expected a table"),
        ("[track.tracker.contact]\nalpha = 1.0\ntau = 0.01\n", "rho_c is set by alpha_c and tau_c"),
    ],
)
def test_bad_values_are_one_line_errors_naming_the_key(text, message, tmp_path):
    path = tmp_path / "run.toml"
    path.write_text(text)
    with pytest.raises(CaptureError) as caught:
        read_config(path, tmp_path / "capture", tmp_path / "out")
    assert message in str(caught.value)
    assert str(caught.value).startswith(str(path)) and "\n" not in str(caught.value)


def test_missing_file_and_folder(tmp_path):
    with pytest.raises(CaptureError, match="configuration file not found"):
        read_toml(tmp_path / "nope.toml")
    with pytest.raises(CaptureError, match="is a folder"):
        read_toml(tmp_path)


@pytest.mark.parametrize(
    "options, key",
    [
        (RunOptions(skeleton="../elsewhere/skeleton.json"), "run.skeleton"),
        (RunOptions(logs="../../logs"), "run.logs"),
    ],
)
def test_paths_outside_capture_and_out_are_refused(options, key, tmp_path):
    (tmp_path / "capture").mkdir()
    with pytest.raises(CaptureError, match=f"{key} = .* leads outside"):
        check_paths(RunConfig(run=options), tmp_path / "capture", tmp_path / "out")


def test_paths_inside_either_directory_are_accepted_and_their_neighbours_are_not(tmp_path):
    """Inside the capture or OUT (both allowed for every path, also by a detour through
    ``..``) passes; a folder beside them whose name begins with theirs is outside."""
    capture, out = tmp_path / "capture", tmp_path / "out"
    capture.mkdir()
    # An absolute path is the user's choice, wherever it leads; relative ones stay inside.
    accepted = [
        RunOptions(skeleton="skeletons/t0.json", logs=str(out / "logs" / "a")),
        RunOptions(skeleton=str(out / "s.json"), logs=str(capture / "logs")),
        RunOptions(skeleton=str(tmp_path / "outside.json")),
        RunOptions(skeleton="../capture/skeletons/../t0.json", logs="../out/x/../logs"),
    ]
    refused = [
        (RunOptions(skeleton="../capture-old/t0.json"), "run.skeleton"),
        (RunOptions(logs="../out2/logs"), "run.logs"),
    ]
    for options in accepted:
        check_paths(RunConfig(run=options), capture, out)
    for options, key in refused:
        with pytest.raises(CaptureError, match=f"{key} = .* leads outside"):
            check_paths(RunConfig(run=options), capture, out)


def test_differences_ignore_the_log_folder_only():
    a = to_dict(RunConfig())
    assert differences(a, to_dict(RunConfig(run=RunOptions(logs="other")))) == []
    b = to_dict(replace(RunConfig(), recon=replace(ReconOptions(), refine=False)))
    assert differences(a, b) == ["recon.refine"]
    c = to_dict(RunConfig(track=TrackSettings(tau_c=0.02)))
    assert differences(a, c) == ["track.tau_c"]


def test_a_skeleton_linked_out_of_the_capture_is_refused_an_absolute_path_is_not(tmp_path):
    """Issue 27, item 21 (which replaces issue 16, item 9): a relative path stays inside the
    capture with links followed, so a link in the capture that leads out is refused like a
    path that climbs out; an absolute path is the user's own choice."""
    capture, elsewhere = tmp_path / "capture", tmp_path / "skeletons"
    capture.mkdir()
    elsewhere.mkdir()
    (elsewhere / "t0.json").write_text("{}")
    (capture / "skeleton.json").symlink_to(elsewhere / "t0.json")
    with pytest.raises(CaptureError, match=r"run\.skeleton = 'skeleton\.json' leads outside"):
        check_paths(RunConfig(), capture, tmp_path / "out")
    climbing = RunOptions(skeleton="sub/../../skeletons/t0.json")
    with pytest.raises(CaptureError, match=r"run\.skeleton = .* leads outside"):
        check_paths(RunConfig(run=climbing), capture, tmp_path / "out")
    absolute = RunOptions(skeleton=str(elsewhere / "t0.json"))
    check_paths(RunConfig(run=absolute), capture, tmp_path / "out")
