"""The tracking step's files for other tools: motion.bvh (names, axes, units, frame time),
motion.glb read back as a glTF player computes it, joints.c3d read back by ezc3d (the other C3D
library than the one that writes it)."""

from __future__ import annotations

import json
import shutil
from types import SimpleNamespace

import numpy as np
import pygltflib
import pytest
from scipy.spatial.transform import Rotation

from data_tools.capture.timing import write_fps
from data_tools.cli import main
from data_tools.files.atomic import TEMPORARY
from data_tools.files.bvh import read_bvh, write_bvh
from data_tools.files.gltf import SkinnedMesh, write_glb
from data_tools.files.motion import AXES, Motion, frame_times, in_axes
from data_tools.files.track import read_track
from data_tools.synth.humanoid import make_humanoid
from recon.mesh import Mesh
from recon.mesh_io import read_ply, write_ply
from tracking.kinematics import local_rotations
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


class Glb:
    """A .glb as a glTF player computes it from the specification alone (numpy, no mvcap code):
    node transforms at each keyframe, parents first, and the skinned mesh."""

    def __init__(self, path):
        self.gltf = pygltflib.GLTF2().load(path)
        self.blob = self.gltf.binary_blob()
        animation = self.gltf.animations[0]
        self.times = self.array(animation.samplers[0].input)[:, 0]
        self.nodes = self._global_matrices(animation)  # (T, nodes, 4, 4)

    def array(self, index: int) -> np.ndarray:
        accessor = self.gltf.accessors[index]
        view = self.gltf.bufferViews[accessor.bufferView]
        dtype = {5121: np.uint8, 5123: np.uint16, 5125: np.uint32, 5126: np.float32}
        width = {"SCALAR": 1, "VEC3": 3, "VEC4": 4, "MAT4": 16}[accessor.type]
        offset = view.byteOffset + (accessor.byteOffset or 0)
        data = np.frombuffer(
            self.blob, dtype[accessor.componentType], accessor.count * width, offset
        )
        return data.reshape(accessor.count, width).astype(np.float64)

    def _global_matrices(self, animation) -> np.ndarray:
        n, frames = len(self.gltf.nodes), len(self.times)
        trs = {
            path: np.array([getattr(node, path) or rest for node in self.gltf.nodes], float)
            for path, rest in (("translation", [0, 0, 0]), ("rotation", [0, 0, 0, 1]))
        }
        trs = {path: np.repeat(value[None], frames, axis=0) for path, value in trs.items()}
        for channel in animation.channels:
            values = self.array(animation.samplers[channel.sampler].output)
            trs[channel.target.path][:, channel.target.node] = values
        local = np.tile(np.eye(4), (frames, n, 1, 1))
        local[..., :3, :3] = (
            Rotation.from_quat(trs["rotation"].reshape(-1, 4)).as_matrix().reshape(frames, n, 3, 3)
        )
        local[..., :3, 3] = trs["translation"]
        parent = {c: j for j, node in enumerate(self.gltf.nodes) for c in node.children}
        world = np.empty_like(local)
        for j in sorted(range(n), key=lambda j: self._depth(j, parent)):  # parents first
            world[:, j] = world[:, parent[j]] @ local[:, j] if j in parent else local[:, j]
        return world

    @staticmethod
    def _depth(node: int, parent: dict) -> int:
        return 0 if node not in parent else 1 + Glb._depth(parent[node], parent)

    def joints(self) -> np.ndarray:
        """``(T, J, 3)`` the skin's joint positions at each keyframe."""
        return self.nodes[:, self.gltf.skins[0].joints][..., :3, 3]

    def skinned(self) -> tuple[np.ndarray, np.ndarray]:
        """``(T, N, 3)`` vertex positions and unit normals at each keyframe (linear blend
        skinning: joint matrix times inverse bind matrix, weighted; normals by the inverse
        transpose)."""
        skin, primitive = self.gltf.skins[0], self.gltf.meshes[0].primitives[0]
        bind = self.array(skin.inverseBindMatrices).reshape(-1, 4, 4).transpose(0, 2, 1)
        joint = self.nodes[:, skin.joints] @ bind  # (T, J, 4, 4)
        a = primitive.attributes
        influences = self.array(a.JOINTS_0).astype(int)
        matrix = np.einsum("nk,tnkab->tnab", self.array(a.WEIGHTS_0), joint[:, influences])
        position = self.array(a.POSITION)
        points = np.einsum("tnab,nb->tna", matrix[..., :3, :3], position) + matrix[..., :3, 3]
        normal = np.einsum("tnba,nb->tna", np.linalg.inv(matrix[..., :3, :3]), self.array(a.NORMAL))
        return points, normal / np.linalg.norm(normal, axis=-1, keepdims=True)


def test_glb_is_a_skinned_animated_mesh_with_the_tracked_joints(tracked, capture):
    track = read_track(tracked / "track.json")
    glb = Glb(tracked / "motion.glb")
    np.testing.assert_allclose(glb.times, [0, 0.02, 0.04, 0.06], atol=1e-7)
    np.testing.assert_allclose(glb.joints(), track.positions @ AXES["y"].T, atol=1e-5)  # +Y up
    gltf = pygltflib.GLTF2().load(tracked / "motion.glb")
    assert [gltf.nodes[j].name for j in gltf.skins[0].joints] == NAMES
    primitive = gltf.meshes[0].primitives[0]
    model = read_ply(tracked / "model" / "model.ply")
    assert gltf.accessors[primitive.attributes.POSITION].count == model.n_vertices
    assert primitive.attributes.COLOR_0 is not None and primitive.attributes.JOINTS_0 is not None


@pytest.fixture(scope="module")
def humanoid(tmp_path_factory):
    """The synthetic humanoid's true motion (24 frames; it faces -Y with its left on +X, and
    holds its arms forward at the frame the generator notes) written as the tracking step
    writes it: a Y-up and a Z-up BVH, and a glTF whose mesh is the generator's capsules (each
    vertex on its bone's capsule, skinned to the joint that starts the bone)."""
    scene = make_humanoid(n_cameras=1, resolution=(32, 24))
    skeleton = scene.body.skeleton
    world = np.stack([p.rotations for p in scene.poses])
    motion = Motion(
        skeleton,
        np.stack([p.root for p in scene.poses]),
        np.stack([local_rotations(skeleton, w) for w in world]),
        frame_times(scene.frame_ids, 25.0),
    )
    root = tmp_path_factory.mktemp("humanoid")
    for up in AXES:
        bvh = in_axes(motion, up)
        write_bvh(root / f"{up}.bvh", bvh.skeleton, bvh.roots, bvh.local, bvh.frame_time)
    meshes = scene.body.reference_meshes(0.05)
    vertices = np.vstack([v for v, _ in meshes])
    bone = np.repeat(np.arange(len(meshes)), [len(v) for v, _ in meshes])
    normals = np.vstack([scene.body.reference_normals(v, b) for b, (v, _) in enumerate(meshes)])
    offsets = np.cumsum([0] + [len(v) for v, _ in meshes[:-1]])
    faces = np.vstack([f + o for (_, f), o in zip(meshes, offsets)])
    mesh = SkinnedMesh(vertices, normals, faces, skeleton.bones[bone, 0])
    write_glb(root / "motion.glb", motion, mesh)
    truth = np.stack([scene.body.joints(p) for p in scene.poses])
    return SimpleNamespace(
        root=root, scene=scene, skeleton=skeleton, bone=bone, truth=truth, motion=motion
    )


def bvh_joints(path, skeleton: Skeleton) -> np.ndarray:
    """``(T, J, 3)`` the skeleton's joints in a BVH file (a leaf is its parent's End Site)."""
    motion = read_bvh(path)
    parent = {n: skeleton.names[p] for n, p in zip(skeleton.names, skeleton.parents) if p >= 0}
    nodes = [n if n in motion.names else f"{parent[n]} End Site" for n in skeleton.names]
    return motion.positions[:, [motion.names.index(n) for n in nodes]]


def body_axes(joints: np.ndarray, skeleton: Skeleton, frame: int) -> dict[str, np.ndarray]:
    """Unit directions of the body in the file's axes, read off its joints ``(T, J, 3)``:
    ``up`` (feet to head, every frame), ``left`` (right to left shoulder and hip) and
    ``front`` (the way the hands reach, held forward at ``frame``, across ``up``)."""
    at = {n: joints[:, i] for i, n in enumerate(skeleton.names)}
    up = at["head"] - (at["l_ankle"] + at["r_ankle"]) / 2
    left = at["l_shoulder"] - at["r_shoulder"] + at["l_hip"] - at["r_hip"]
    reach = (at["l_hand"] + at["r_hand"] - at["l_shoulder"] - at["r_shoulder"])[frame]
    unit_up = up / np.linalg.norm(up, axis=1, keepdims=True)
    front = reach - (reach @ unit_up[frame]) * unit_up[frame]
    return {
        "height": np.linalg.norm(up, axis=1),
        "up": unit_up,
        "left": left[frame] / np.linalg.norm(left[frame]),
        "front": front / np.linalg.norm(front),
    }


# The file's axes: Y-up files as glTF specifies (+Y up, the front faces +Z) and Blender's BVH
# importer reads them (Up Y, Forward -Z); a Z-up file is mvcap's world, which is Blender's
# (+Z up, the front faces -Y). Both right-handed: the subject's left is up x front.
FILE_AXES = {
    "y": {"up": [0, 1, 0], "front": [0, 0, 1], "left": [1, 0, 0]},
    "z": {"up": [0, 0, 1], "front": [0, -1, 0], "left": [1, 0, 0]},
}


@pytest.mark.parametrize("name, up", [("y.bvh", "y"), ("z.bvh", "z"), ("motion.glb", "y")])
def test_the_files_stand_the_subject_upright_facing_front_with_its_left_on_its_left(
    humanoid, name, up
):
    """The head 1.5 m above the feet at every frame; at the frame the arms are held forward
    the hands reach to the file's front, and the left shoulder and hip lie on the subject's
    left: up x front, so that seen from the front (a viewer facing it, upright) its left
    hand is on the viewer's right, as a person facing you holds it. The humanoid sways and
    turns (30 degrees at the arms-forward frame): measured cosines 0.9996 for up at the worst
    frame, 0.858 for front and 0.867 for left, 0.9994 between left and up x front."""
    path = humanoid.root / name
    joints = Glb(path).joints() if name.endswith(".glb") else bvh_joints(path, humanoid.skeleton)
    (forward,) = humanoid.scene.notes["moves"]["arms_forward"]
    axes = body_axes(joints, humanoid.skeleton, forward)
    expected = FILE_AXES[up]
    assert np.all(axes["height"] > 1.5) and np.all(axes["up"] @ expected["up"] > 0.99)
    assert axes["front"] @ expected["front"] > 0.8, axes["front"]
    assert axes["left"] @ expected["left"] > 0.8, axes["left"]
    assert axes["left"] @ np.cross(axes["up"][forward], axes["front"]) > 0.99


def test_z_up_and_y_up_files_differ_by_a_proper_rotation(humanoid):
    """The linear map that takes the Z-up BVH's joints (every frame) to the Y-up BVH's and to
    the glTF's is a rotation (orthonormal, determinant +1), not a mirror."""
    z = bvh_joints(humanoid.root / "z.bvh", humanoid.skeleton).reshape(-1, 3)
    np.testing.assert_allclose(z, humanoid.truth.reshape(-1, 3), atol=1e-6)  # the world itself
    for y in (
        bvh_joints(humanoid.root / "y.bvh", humanoid.skeleton),
        Glb(humanoid.root / "motion.glb").joints(),
    ):
        mapping, *_ = np.linalg.lstsq(z, y.reshape(-1, 3), rcond=None)  # y = z @ mapping
        np.testing.assert_allclose(mapping.T @ mapping, np.eye(3), atol=1e-5)
        assert np.linalg.det(mapping) == pytest.approx(1.0, abs=1e-5)
        np.testing.assert_allclose(z @ mapping, y.reshape(-1, 3), atol=1e-5)


def test_glb_mesh_vertices_lie_on_their_skinned_bones_at_every_frame(humanoid):
    """Skinned as a player does, every vertex of the capsule mesh is its capsule's radius from
    its bone (the segment between the glTF's joints at that frame) and its normal points
    straight out from the bone, at every frame."""
    glb = Glb(humanoid.root / "motion.glb")
    points, normals = glb.skinned()
    joints = glb.joints()
    sk = humanoid.skeleton
    radii = humanoid.scene.body.radii[humanoid.bone]
    for t in range(len(glb.times)):
        a, b = joints[t][sk.bones[humanoid.bone, 0]], joints[t][sk.bones[humanoid.bone, 1]]
        along = np.einsum("ij,ij->i", points[t] - a, b - a) / np.einsum("ij,ij->i", b - a, b - a)
        out = points[t] - (a + np.clip(along, 0, 1)[:, None] * (b - a))
        distance = np.linalg.norm(out, axis=1)
        np.testing.assert_allclose(distance, radii, atol=1e-5, err_msg=f"frame {t}")
        cosine = np.einsum("ij,ij->i", normals[t], out / distance[:, None])
        assert cosine.min() > 0.9999, (t, cosine.min())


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
