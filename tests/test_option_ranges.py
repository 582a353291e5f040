"""Every number of every options class finite and in range, checked where it is declared (issue
27, item 6): the issue's config values are one line naming the key, refused before OUT is
made, and no numeric field of any options class takes NaN, an infinity or 1e300."""

from __future__ import annotations

import dataclasses
import math
import typing

import pytest

from data_tools.cli import USER_ERRORS, main
from data_tools.evaluation.options import SurfaceOptions
from data_tools.pipeline.config import RunConfig, read_config
from data_tools.report.options import ReportOptions
from data_tools.skeleton.write import SkeletonOptions
from recon.triangulation import TriangulationOptions
from tracking.solver import ConvergenceCriteria, LMOptions
from tracking.weights.contact import ContactOptions

# The options users set (config tables, flags, the Python API), and what a class needs given.
ROOTS = [RunConfig, SkeletonOptions, ReportOptions, SurfaceOptions, TriangulationOptions]
NESTED_DEFAULT_NONE = [ConvergenceCriteria]
REQUIRED = {ContactOptions: {"alpha": 400.0, "tau": 0.01}}
BAD_FLOATS = [math.nan, math.inf, -math.inf, 1e300, -1e300]
BAD_INTS = [10**12, -(10**12)]


def _classes() -> list[type]:
    seen: list[type] = []

    def visit(cls: type) -> None:
        if cls in seen:
            return
        seen.append(cls)
        for hint in typing.get_type_hints(cls).values():
            for arg in (hint, *typing.get_args(hint)):
                if dataclasses.is_dataclass(arg):
                    visit(arg)

    for cls in [*ROOTS, *NESTED_DEFAULT_NONE, ContactOptions]:
        visit(cls)
    return seen


def _numeric_fields() -> list[tuple[type, str, object]]:
    cases = []
    for cls in _classes():
        for name, hint in typing.get_type_hints(cls).items():
            args = set(typing.get_args(hint)) or {hint}
            if args & {float, int} and bool not in args:
                bad = BAD_FLOATS if float in args else BAD_INTS
                cases += [(cls, name, value) for value in bad]
            elif typing.get_origin(hint) is tuple and int in args:
                cases += [(cls, name, (value, 1)) for value in BAD_INTS]
    return cases


@pytest.mark.parametrize(
    "cls, name, value",
    _numeric_fields(),
    ids=lambda v: v.__name__ if isinstance(v, type) else str(v),
)
def test_no_numeric_option_takes_an_absurd_value(cls, name, value):
    with pytest.raises(USER_ERRORS) as caught:
        cls(**{**REQUIRED.get(cls, {}), name: value})
    assert "\n" not in str(caught.value)


def test_the_walk_reaches_every_options_class():
    names = {cls.__name__ for cls in _classes()}
    assert {"LMOptions", "VisibilityOptions", "SuspectRule", "RenderOptions"} <= names
    assert len(_numeric_fields()) > 200


@pytest.mark.parametrize(
    "table, line, message",
    [
        ("track.tracker.lm", "initial_damping = -1.0", "initial_damping -1.0: must be"),
        ("track.tracker.lm", "max_rejections = -5", "max_rejections -5: must be"),
        ("track.tracker.lm", "min_damping = nan", "min_damping nan: must be"),
        ("recon.visibility", "margin_px = nan", "margin_px nan: must be"),
        ("track.tracker", "normal_radius = inf", "normal_radius inf: must be"),
    ],
)
def test_the_issues_config_values_name_their_key(table, line, message, tmp_path, capfd):
    path = tmp_path / "bad.toml"
    path.write_text(f"[{table}]\n{line}\n")
    with pytest.raises(USER_ERRORS, match=f"{table}: {message}"):
        read_config(path, tmp_path / "cap", tmp_path / "out")
    capture = tmp_path / "cap"
    argv = ["synth", "paper-cg", str(capture), "--frames", "0:1", "--cameras", "2"]
    assert main([*argv, "--resolution", "64x48", "--quiet"]) == 0
    capfd.readouterr()
    assert main(["run", str(capture), str(tmp_path / "out"), "--config", str(path)]) == 1
    errors = capfd.readouterr().err.strip().splitlines()
    assert len(errors) == 1 and f"mvcap run: error: {path}: {table}: {message}" in errors[0]
    assert not (tmp_path / "out").exists()


def test_the_defaults_and_the_bounds_themselves_are_accepted():
    LMOptions(initial_damping=1e6, min_damping=0.0, max_rejections=30)
    assert LMOptions() == LMOptions(initial_damping=1e-3, min_damping=1e-7, max_rejections=10)
    for cls in _classes():
        cls(**REQUIRED.get(cls, {}))
