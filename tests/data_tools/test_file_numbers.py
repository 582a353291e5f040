"""Numbers read from a user's files and flags outside the options classes, finite and in range
(issue 27, beyond the list): a BVH clip's values, a skeleton's joints, a mesh's vertices, a
track's joints and synth's --seed."""

from __future__ import annotations

import numpy as np
import pytest

from data_tools.cli import main
from data_tools.errors import CaptureError
from data_tools.files.bvh import read_bvh
from data_tools.files.jsonio import write_json
from data_tools.files.skeleton import skeleton_from_dict
from data_tools.files.track import read_track
from recon.mesh import Mesh
from recon.mesh_io import MeshFormatError, read_ply, write_ply
from tracking.errors import SkeletonError

BVH = """HIERARCHY
ROOT hips
{
  OFFSET 0 0 0
  CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation
  End Site
  {
    OFFSET 0 10 0
  }
}
MOTION
Frames: 1
Frame Time: 0.033333
"""


@pytest.mark.parametrize("values", ["nan 0 0 0 0 0", "1e300 0 0 0 0 0", "0 0 0 0 inf 0"])
def test_a_bvh_value_that_is_not_a_sane_number_is_refused(values, tmp_path):
    path = tmp_path / "clip.bvh"
    path.write_text(BVH + values + "\n")
    with pytest.raises(CaptureError, match=r"clip\.bvh: not a readable BVH file \(an OFFSET"):
        read_bvh(path)
    path.write_text(BVH + "1 2 3 10 20 30\n")
    assert read_bvh(path).positions[0, 1].tolist() == pytest.approx([1, 12, 3], abs=10)


def test_a_joint_a_thousand_kilometres_away_is_refused():
    joints = [{"name": "root", "parent": None, "position": [1e300, 0, 0]}]
    with pytest.raises(SkeletonError, match=r"joint 'root' position \(1e\+300, 0, 0\): each"):
        skeleton_from_dict({"units": "cm", "joints": joints})


def test_a_mesh_vertex_beyond_the_calibrations_range_is_refused(tmp_path):
    vertices = np.array([[0, 0, 0], [1, 0, 0], [0, 1e30, 0]], dtype=np.float64)
    write_ply(tmp_path / "far.ply", Mesh(vertices, np.array([[0, 1, 2]])))
    with pytest.raises(MeshFormatError, match="vertex positions not finite or beyond 1e"):
        read_ply(tmp_path / "far.ply")


def test_a_negative_seed_is_one_line(tmp_path, capfd):
    argv = ["synth", "paper-cg", str(tmp_path / "cap"), "--seed", "-1", "--frames", "0:1"]
    assert main([*argv, "--cameras", "2", "--resolution", "64x48", "--quiet"]) == 1
    errors = capfd.readouterr().err.strip().splitlines()
    assert errors == ["mvcap synth: error: --seed -1: must be a whole number in [0, 4294967295]"]
    assert list(tmp_path.iterdir()) == []


def test_a_tracked_joint_a_thousand_kilometres_away_is_refused(tmp_path):
    frames = [{"frame": "000000", "positions": [[0.0, 1e300, 0.0]]}]
    write_json(tmp_path / "track.json", {"joints": ["root"], "parents": [-1], "frames": frames})
    with pytest.raises(CaptureError, match=r"positions\.0\.1: Input should be less than or equal"):
        read_track(tmp_path / "track.json")
