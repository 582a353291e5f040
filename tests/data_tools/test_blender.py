"""motion.bvh and motion.glb imported by Blender's own importers (Blender as a Python module,
`bpy`): the joint positions Blender computes at every frame match track.json within 1 mm, on a
paper-cg run and a humanoid run.

Blender runs in its own interpreter (bpy 5.0 needs numpy < 2, mvcap's OpenCV numpy >= 2): the
one named by MVCAP_BLENDER_PYTHON, else .venv-blender/bin/python (`make blender`), else this
one if it imports bpy. Without any, the test is skipped and says so.
"""

from __future__ import annotations

import importlib.util
import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from data_tools.cli import main
from data_tools.files.bvh import _channelled_joints, bvh_name
from data_tools.files.skeleton import read_skeleton
from data_tools.files.track import read_track

ROOT = Path(__file__).resolve().parents[2]
PROBE = Path(__file__).with_name("blender_probe.py")
TOLERANCE_M = 0.001


def blender_python() -> str | None:
    """An interpreter that imports bpy, or ``None``."""
    named = os.environ.get("MVCAP_BLENDER_PYTHON")
    if named:
        return named
    venv = ROOT / ".venv-blender" / "bin" / "python"
    if venv.is_file():
        return str(venv)
    return sys.executable if importlib.util.find_spec("bpy") else None


BLENDER = blender_python()
pytestmark = pytest.mark.skipif(
    BLENDER is None,
    reason="Blender's bpy is not installed: `make blender` (bpy 5.0 in .venv-blender) or set "
    "MVCAP_BLENDER_PYTHON to a Python that imports bpy",
)


@pytest.fixture(scope="module", params=["paper-cg", "humanoid"])
def run(request, tmp_path_factory) -> Path:
    """A small run of the scene: 6 cameras at 320x240, frames 0-3, 3 cm voxels."""
    root = tmp_path_factory.mktemp(request.param)
    capture, out = root / "cap", root / "out"
    synth = ["synth", request.param, str(capture), "--cameras", "6", "--resolution", "320x240"]
    assert main([*synth, "--frames", "0:4", "--quiet"]) == 0
    assert main(["run", str(capture), str(out), "--voxel", "0.03", "--quiet"]) == 0
    return out


def blender_joints(spec: dict, tmp_path: Path) -> np.ndarray:
    """``(T, J, 3)`` joint positions Blender computes after importing ``spec["path"]``."""
    path = tmp_path / "spec.json"
    path.write_text(json.dumps(spec))
    result = subprocess.run(
        [BLENDER, str(PROBE), str(path)], capture_output=True, text=True, timeout=300
    )
    assert result.returncode == 0, result.stderr[-2000:]
    return np.array(json.loads(result.stdout.strip().splitlines()[-1])["positions"])


@pytest.mark.parametrize(
    "fmt, flags",
    [("bvh", []), ("bvh", ["--bvh-up", "z", "--bvh-units", "cm"]), ("glb", [])],
    ids=["bvh", "bvh-z-cm", "glb"],
)
def test_blender_sees_the_tracked_joints(run, fmt, flags, tmp_path):
    out = run
    if flags:  # the same meshes tracked again into another folder, with these output options
        capture = Path(json.loads((out / "run.json").read_text())["capture"])
        out = tmp_path / "out"
        meshes = ["--meshes", str(run / "meshes")]
        assert main(["track", str(capture), str(out), *meshes, *flags, "--quiet"]) == 0
    skeleton = read_skeleton(out / "model" / "skeleton.json")
    track = read_track(out / "track.json")
    step = np.median(np.diff([int(f) for f in track.frames]))
    fps = json.loads((out / "track.json").read_text())["fps"] / step  # Blender's scene rate
    if fmt == "glb":
        spec = {"format": "glb", "options": {}, "joints": [[n, "head"] for n in skeleton.names]}
    else:
        z_cm = bool(flags)
        channelled = _channelled_joints(skeleton)
        joints = [
            [bvh_name(name), "head"]
            if j in channelled
            else [bvh_name(skeleton.names[skeleton.parents[j]]), "tail"]
            for j, name in enumerate(skeleton.names)
        ]
        axes = (
            {"axis_forward": "Y", "axis_up": "Z"}
            if z_cm
            else {"axis_forward": "-Z", "axis_up": "Y"}
        )
        options = {**axes, "global_scale": 0.01 if z_cm else 1.0, "use_fps_scale": False}
        spec = {"format": "bvh", "options": options, "joints": joints}
    spec |= {"path": str(out / f"motion.{fmt}"), "fps": round(fps)}
    seen = blender_joints(spec, tmp_path)
    assert seen.shape == track.positions.shape
    difference = np.linalg.norm(seen - track.positions, axis=2)
    print(f"{run.parent.name} {fmt} {flags}: largest joint difference {difference.max():.1e} m")
    assert difference.max() < TOLERANCE_M
