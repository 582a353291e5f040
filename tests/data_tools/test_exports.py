"""The tracking step's files for other tools: motion.bvh (names, axes, units, frame time),
motion.glb read back as a glTF player computes it, joints.c3d read back by ezc3d (the other C3D
library than the one that writes it)."""

from __future__ import annotations

import json
import shutil

import numpy as np
import pygltflib
import pytest
from scipy.spatial.transform import Rotation

from data_tools.capture.timing import write_fps
from data_tools.cli import main
from data_tools.files.atomic import TEMPORARY
from data_tools.files.bvh import read_bvh, write_bvh
from data_tools.files.motion import AXES, frame_times
from data_tools.files.track import read_track
from recon.mesh import Mesh
from recon.mesh_io import read_ply, write_ply
from tracking.skeleton import Skeleton

NAMES = ["hips root", "épaule", "100% arm", "hand\tleft"]  # paper-cg's four joints, renamed


@pytest.fixture(scope="module")
def capture(tmp_path_factory):
    """paper-cg frames 0-3 (2 small cameras), its true meshes given a ZNCC, joints renamed to
    names BVH cannot hold as they are, and a declared rate of 50 frames per second."""
    root = tmp_path_factory.mktemp("exports") / "cap"
    args = ["synth", "paper-cg", str(root), "--frames", "0:4", "--cameras", "2"]
    assert main([*args, "--resolution", "64x48", "--quiet"]) == 0
    skeleton = json.loads((root / "skeleton.json").read_text())
    rename = dict(zip([j["name"] for j in skeleton["joints"]], NAMES))
    for joint in skeleton["joints"]:
        joint["name"] = rename[joint["name"]]
        joint["parent"] = rename.get(joint["parent"])
    (root / "skeleton.json").write_text(json.dumps(skeleton, ensure_ascii=False))
    write_fps(root, 50.0)
    (root / "meshes").mkdir()
    for i, path in enumerate(sorted((root / "ground_truth" / "meshes").glob("*.ply"))):
        mesh = read_ply(path)
        zncc = np.linspace(-1, 1, mesh.n_vertices).astype(np.float32) * (i % 2 * 2 - 1)
        attributes = {"zncc": zncc}
        write_ply(
            root / "meshes" / path.name, Mesh(mesh.vertices, mesh.faces, mesh.normals, attributes)
        )
    return root


@pytest.fixture(scope="module")
def tracked(capture, tmp_path_factory):
    out = tmp_path_factory.mktemp("exports") / "out"
    assert (
        main(["track", str(capture), str(out), "--meshes", str(capture / "meshes"), "--quiet"]) == 0
    )
    return out


def test_names_bvh_cannot_hold_are_written_and_read_back(tracked):
    """Spaces, a tab, '%' and non-ASCII letters: no internal error, no temporary left, and
    read_bvh gives the skeleton's names back (issue 16 item 5)."""
    text = (tracked / "motion.bvh").read_text(encoding="ascii")
    assert "ROOT hips%20root\n" in text and "JOINT %C3%A9paule" in text
    motion = read_bvh(tracked / "motion.bvh")
    assert motion.names[:3] == NAMES[:3] and motion.names[3] == f"{NAMES[2]} End Site"
    assert not [p for p in tracked.rglob("*") if TEMPORARY.match(p.name)]


def test_bvh_is_y_up_metres_at_the_capture_rate(tracked):
    track = read_track(tracked / "track.json")
    motion = read_bvh(tracked / "motion.bvh")
    assert motion.frame_time == pytest.approx(1 / 50)
    joints = motion.positions[:, [0, 1, 2, 3]] @ AXES["y"]  # file = A world
    assert np.allclose(joints, track.positions, atol=1e-5)


def test_bvh_up_units_and_fps_flags(capture, tmp_path):
    out = tmp_path / "out"
    meshes = ["--meshes", str(capture / "meshes")]
    flags = ["--bvh-up", "z", "--bvh-units", "cm", "--fps", "10", "--quiet"]
    assert main(["track", str(capture), str(out), *meshes, *flags]) == 0
    motion = read_bvh(out / "motion.bvh")
    track = read_track(out / "track.json")
    assert motion.frame_time == pytest.approx(0.1)
    assert np.allclose(motion.positions[:, :4] / 100, track.positions, atol=1e-7)


def test_frame_times_follow_the_frame_numbers():
    """With --stride 2 at ingest the frames are numbered 0, 2, 4: 2 / fps apart."""
    np.testing.assert_allclose(frame_times(["000010", "000012", "000014"], 50.0), [0, 0.04, 0.08])


def test_bvh_names_round_trip_exactly(tmp_path):
    names = ("a b", "%41", "日本", "x_y.z-~")
    skeleton = Skeleton(names, [-1, 0, 1, 2], [[0, 0, 0], [0, 0, 1], [0, 0, 2], [0, 1, 2]])
    local = np.tile(np.eye(3), (2, 4, 1, 1))
    write_bvh(tmp_path / "m.bvh", skeleton, np.zeros((2, 3)), local, 0.04)
    assert read_bvh(tmp_path / "m.bvh").names[:3] == list(names[:3])


def _gltf_joints(path) -> tuple[np.ndarray, np.ndarray]:
    """Joint positions ``(T, J, 3)`` at each keyframe, and the keyframe times, computed from
    the glTF nodes and animation as a player does (node TRS, parents first)."""
    gltf = pygltflib.GLTF2().load(path)
    blob = gltf.binary_blob()

    def array(index: int) -> np.ndarray:
        accessor = gltf.accessors[index]
        view = gltf.bufferViews[accessor.bufferView]
        width = {"SCALAR": 1, "VEC3": 3, "VEC4": 4, "MAT4": 16}[accessor.type]
        data = np.frombuffer(blob, np.float32, accessor.count * width, view.byteOffset)
        return data.reshape(accessor.count, width)

    skin = gltf.skins[0]
    animation = gltf.animations[0]
    times = array(animation.samplers[0].input)[:, 0]
    translation = {j: np.array(gltf.nodes[j].translation) for j in skin.joints}
    rotation = {j: np.tile([0.0, 0, 0, 1], (len(times), 1)) for j in skin.joints}
    for channel in animation.channels:
        values = array(animation.samplers[channel.sampler].output)
        if channel.target.path == "rotation":
            rotation[channel.target.node] = values
        else:
            translation[channel.target.node] = values
    parent = {c: j for j in skin.joints for c in gltf.nodes[j].children}
    positions, world = {}, {}
    for j in skin.joints:  # parents first
        local_t = np.broadcast_to(translation[j], (len(times), 3))
        local_r = Rotation.from_quat(rotation[j]).as_matrix()
        if j in parent:
            p = parent[j]
            positions[j] = positions[p] + np.einsum("tab,tb->ta", world[p], local_t)
            world[j] = world[p] @ local_r
        else:
            positions[j], world[j] = local_t, local_r
    return np.stack([positions[j] for j in skin.joints], axis=1), times


def test_glb_is_a_skinned_animated_mesh_with_the_tracked_joints(tracked, capture):
    track = read_track(tracked / "track.json")
    joints, times = _gltf_joints(tracked / "motion.glb")
    np.testing.assert_allclose(times, [0, 0.02, 0.04, 0.06], atol=1e-7)
    np.testing.assert_allclose(joints, track.positions @ AXES["y"].T, atol=1e-5)  # +Y up
    gltf = pygltflib.GLTF2().load(tracked / "motion.glb")
    assert [gltf.nodes[j].name for j in gltf.skins[0].joints] == NAMES
    primitive = gltf.meshes[0].primitives[0]
    model = read_ply(tracked / "model" / "model.ply")
    assert gltf.accessors[primitive.attributes.POSITION].count == model.n_vertices
    assert primitive.attributes.COLOR_0 is not None and primitive.attributes.JOINTS_0 is not None


def test_glb_without_zncc_colours(capture, tmp_path):
    out = tmp_path / "out"
    args = ["track", str(capture), str(out), "--meshes", str(capture / "meshes")]
    assert main([*args, "--no-glb-zncc", "--quiet"]) == 0
    gltf = pygltflib.GLTF2().load(out / "motion.glb")
    assert gltf.meshes[0].primitives[0].attributes.COLOR_0 is None


def test_c3d_read_back_by_ezc3d(tracked):
    ezc3d = pytest.importorskip("ezc3d", reason="ezc3d (the test extra) reads the C3D back")
    c3d = ezc3d.c3d(str(tracked / "joints.c3d"))
    point = c3d["parameters"]["POINT"]
    assert point["LABELS"]["value"] == ["hips%20root", "%C3%A9paule", "100%25%20arm", "hand%09left"]
    assert point["UNITS"]["value"] == ["mm"] and point["RATE"]["value"][0] == pytest.approx(50)
    positions = c3d["data"]["points"][:3].transpose(2, 1, 0) / 1000  # (T, J, 3) metres
    np.testing.assert_allclose(positions, read_track(tracked / "track.json").positions, atol=1e-6)


def test_a_rerun_keeps_outputs_only_when_every_motion_file_is_there(capture, tmp_path):
    out = tmp_path / "run"
    shutil.copytree(capture, tmp_path / "cap")
    assert main(["run", str(tmp_path / "cap"), str(out), "--voxel", "0.05", "--quiet"]) == 0
    (out / "joints.c3d").unlink()
    assert main(["run", str(tmp_path / "cap"), str(out), "--voxel", "0.05", "--quiet"]) == 0
    assert (out / "joints.c3d").is_file()
