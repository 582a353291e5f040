"""Messages a user can act on (issue 27, friction): "arms not checked (the hull is 1.9 times
the body)", "rho_p not used: fewer than 50 % ..." and `suspect` frames each say what they mean
for the result and what to do."""

from __future__ import annotations

from pathlib import Path
from types import SimpleNamespace

from data_tools.cli import main
from data_tools.skeleton.summary import skeleton_line
from data_tools.track.summary import track_summary
from tracking.tracker import TrackOptions


def test_an_uninformative_zncc_says_what_the_track_is(tmp_path, capsys):
    cap, out = tmp_path / "cap", tmp_path / "out"
    synth = ["synth", "paper-cg", str(cap), "--frames", "0:2", "--cameras", "4"]
    assert main([*synth, "--resolution", "96x72", "--quiet"]) == 0
    assert main(["run", str(cap), str(out), "--workers", "1", "--no-refine", "--quiet"]) == 0
    line = next(x for x in capsys.readouterr().out.splitlines() if x.startswith("rho_p"))
    assert "so nothing tells phantom volume from the body" in line
    assert "the track is rho_c's; more cameras, closer together, let rho_p work" in line


def _summary(statuses: list[str]) -> str:
    results = [SimpleNamespace(status=s, seconds=0.1, reason="", reseated=None) for s in statuses]
    model = SimpleNamespace(vertices=[0] * 10, edge=0.01, zncc_informative=True)
    tracker = SimpleNamespace(results=results, options=TrackOptions(), model=model)
    frames = [f"{i:06d}" for i in range(len(statuses))]
    return next(
        x for x in track_summary(tracker, frames, Path("OUT")).splitlines() if "suspect" in x
    )


def test_suspect_frames_say_what_to_check():
    assert _summary(["ok"] * 4) == "suspect      none"
    few = _summary(["ok", "ok", "suspect", "ok", "ok", "ok"])
    assert few.startswith("suspect      000002 (the fit did not converge, or lies more than 3")
    assert "check them with `mvcap view OUT` or `mvcap report OUT`)" in few
    many = _summary(["ok", "suspect", "suspect", "ok"])
    assert "this many mean the model fits the meshes poorly: check the skeleton" in many


def test_a_loose_hull_says_what_was_not_done_and_what_to_do():
    record = {
        "moved_from_start_m": {"pelvis": 0.01},
        "refined": None,
        "frame": "000200",
        "method": "keypoints",
        "cameras": ["cam1", "cam3", "cam4"],
        "arms_started_again": [],
        "hull_to_body": 1.94,
    }
    line = skeleton_line(Path("UU"), record)
    assert "the arms were not checked on the hull and are the detector's: the hull is 1.9 " in line
    assert "too loose to tell a limb from the room around it" in line
    assert "check the limbs in skeleton.png" in line
