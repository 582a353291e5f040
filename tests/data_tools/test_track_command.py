"""`mvcap track` end to end on a small synthetic capture, and its one-line errors."""

from __future__ import annotations

import json
import shutil

import numpy as np
import pytest

from data_tools.cli import main
from data_tools.files.bvh import read_bvh
from data_tools.files.motion import AXES
from data_tools.files.track import read_track
from recon.mesh import Mesh
from recon.mesh_io import read_ply, write_ply
from tracking.capsules import capsule_mesh

FRAMES = ("000000", "000001", "000002")


@pytest.fixture(scope="module")
def capture(tmp_path_factory):
    """paper-cg frames 0-2 (2 small cameras) with its true meshes given a ZNCC of 0.9."""
    root = tmp_path_factory.mktemp("track") / "cap"
    args = ["synth", "paper-cg", str(root), "--frames", "0:3", "--cameras", "2"]
    assert main([*args, "--resolution", "64x48", "--quiet"]) == 0
    meshes = root / "meshes"
    meshes.mkdir()
    for frame in FRAMES:
        mesh = read_ply(root / "ground_truth" / "meshes" / f"{frame}.ply")
        zncc = np.full(mesh.n_vertices, 0.9, dtype=np.float32)
        write_ply(
            meshes / f"{frame}.ply", Mesh(mesh.vertices, mesh.faces, mesh.normals, {"zncc": zncc})
        )
    return root


def test_track_writes_track_json_bvh_and_model(capture, tmp_path, capsys):
    out = tmp_path / "out"
    assert (
        main(["track", str(capture), str(out), "--meshes", str(capture / "meshes"), "--quiet"]) == 0
    )
    summary = capsys.readouterr().out
    assert "tracked      3 frames (000000 .. 000002), method full" in summary
    track = read_track(out / "track.json")
    truth = read_track(capture / "ground_truth" / "joints.json")
    assert track.frames == list(FRAMES) and track.joints == truth.joints
    record = json.loads((out / "track.json").read_text())
    assert record["tracker"]["method"] == "full" and record["tracker"]["tau_c"] > 0
    # the true surfaces: every frame fits, within 0.002 of the model's edge (measured at most
    # 0.0008 edges at 1 cm)
    error = np.linalg.norm(track.positions - truth.positions, axis=2).mean(axis=1)
    assert np.all(error < 0.002 * record["tracker"]["model_edge_m"]), error
    for frame in record["frames"]:
        assert frame["status"] == "ok" and frame["converged"] and frame["seconds"] >= 0
        assert {"pose", "energy", "iterations", "rms_m", "converged"} <= frame.keys()
        assert len(frame["pose"]["rotations"]) == 4 and len(frame["pose"]["root"]) == 3
    motion = read_bvh(out / "motion.bvh")  # Y-up by default: file = A world
    leaf = motion.names.index("j2 End Site")
    joints = [motion.names.index(n) for n in ("j0", "j1", "j2")] + [leaf]
    world = motion.positions[:, joints] @ AXES["y"]
    assert np.allclose(world, track.positions, atol=1e-5)
    model = read_ply(out / "model" / "model.ply")
    assert set(np.unique(model.attributes["part"])) == {0, 1, 2}
    assert (out / "model" / "skeleton.json").is_file()


def test_outputs_are_not_replaced_without_force(capture, tmp_path, capsys):
    out = tmp_path / "out"
    out.mkdir()
    (out / "track.json").write_text("precious")
    args = ["track", str(capture), str(out), "--meshes", str(capture / "meshes"), "--quiet"]
    assert main(args) == 1
    assert "already holds track.json (use --force" in capsys.readouterr().err
    assert (out / "track.json").read_text() == "precious"


def one_line_error(capsys) -> str:
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "Traceback" not in err[0], err
    return err[0]


def test_a_mesh_without_zncc_is_one_line_error(capture, tmp_path, capsys):
    meshes = tmp_path / "meshes"
    shutil.copytree(capture / "meshes", meshes)
    mesh = read_ply(meshes / "000001.ply")
    write_ply(meshes / "000001.ply", Mesh(mesh.vertices, mesh.faces, mesh.normals))
    assert (
        main(["track", str(capture), str(tmp_path / "out"), "--meshes", str(meshes), "--quiet"])
        == 1
    )
    line = one_line_error(capsys)
    assert "000001.ply: no 'zncc' vertex property" in line
    assert not (tmp_path / "out" / "track.json").exists()


def test_frames_without_a_usable_mesh_carry_the_previous_pose(capture, tmp_path, capsys):
    meshes = tmp_path / "meshes"
    shutil.copytree(capture / "meshes", meshes)
    (meshes / "000001.ply").unlink()
    whole = (meshes / "000002.ply").read_bytes()
    (meshes / "000002.ply").write_bytes(whole[: len(whole) // 2])
    out = tmp_path / "out"
    assert main(["track", str(capture), str(out), "--meshes", str(meshes), "--quiet"]) == 0
    summary = capsys.readouterr().out
    assert "missing      000001 (no mesh); 000002 (" in summary
    record = json.loads((out / "track.json").read_text())
    assert [s["frame"] for s in record["skipped"]] == ["000001", "000002"]
    assert record["skipped"][0]["reason"] == "no mesh" and record["skipped"][1]["reason"]
    first, *carried = record["frames"]
    assert [f["status"] for f in carried] == ["missing", "missing"]
    for frame in carried:
        assert frame["positions"] == first["positions"] and frame["energy"] is None


def test_an_empty_first_mesh_is_one_line_error(capture, tmp_path, capsys):
    meshes = tmp_path / "meshes"
    shutil.copytree(capture / "meshes", meshes)
    write_ply(meshes / "000000.ply", Mesh(np.zeros((0, 3)), np.zeros((0, 3), dtype=int)))
    assert (
        main(["track", str(capture), str(tmp_path / "out"), "--meshes", str(meshes), "--quiet"])
        == 1
    )
    assert "000000.ply: the mesh is empty" in one_line_error(capsys)


def test_a_capture_without_skeleton_is_one_line_error(capture, tmp_path, capsys):
    bare = tmp_path / "cap"
    shutil.copytree(capture, bare, ignore=shutil.ignore_patterns("skeleton.json"))
    assert (
        main(
            ["track", str(bare), str(tmp_path / "out"), "--meshes", str(bare / "meshes"), "--quiet"]
        )
        == 1
    )
    assert "skeleton.json: file not found" in one_line_error(capsys)


def test_missing_meshes_are_one_line_errors(capture, tmp_path, capsys):
    assert main(["track", str(capture), str(tmp_path / "out")]) == 1
    assert "no meshes folder (run `mvcap recon CAPTURE OUT` first" in one_line_error(capsys)
    meshes = tmp_path / "meshes"
    shutil.copytree(capture / "meshes", meshes)
    (meshes / "000000.ply").unlink()
    assert (
        main(["track", str(capture), str(tmp_path / "out"), "--meshes", str(meshes), "--quiet"])
        == 1
    )
    assert (
        "000000.ply: missing; the model is built from the capture's first frame"
        in one_line_error(capsys)
    )


def tracked_with_phantom(capture, tmp_path, gap: float, length: float, radius: float):
    """Per-frame joint errors ``(F,)`` (in model edges) of `mvcap track` on the capture's
    meshes where frames 1-2 carry a second part: a capsule ``length`` metres long along x,
    ``radius`` thick, starting ``gap`` metres beside the body's box."""
    meshes = tmp_path / "meshes"
    shutil.copytree(capture / "meshes", meshes)
    for frame in FRAMES[1:]:
        mesh = read_ply(meshes / f"{frame}.ply")
        start = mesh.vertices.mean(axis=0)
        start[0] = mesh.vertices[:, 0].max() + gap + radius
        axis = np.array([length, 0.0, 0.0])
        points, faces = capsule_mesh(start, start + axis, radius, 0.01)
        along = np.clip((points - start) @ axis / (axis @ axis), 0, 1)
        normals = points - (start + along[:, None] * axis)
        normals /= np.linalg.norm(normals, axis=1, keepdims=True)
        zncc = np.full(len(points) + mesh.n_vertices, 0.9, dtype=np.float32)
        both = Mesh(
            np.vstack([mesh.vertices, points]),
            np.vstack([mesh.faces, faces + mesh.n_vertices]),
            np.vstack([mesh.normals, normals]),
            {"zncc": zncc},
        )
        write_ply(meshes / f"{frame}.ply", both)
    out = tmp_path / "out"
    assert main(["track", str(capture), str(out), "--meshes", str(meshes), "--quiet"]) == 0
    track = read_track(out / "track.json")
    truth = read_track(capture / "ground_truth" / "joints.json")
    edge = json.loads((out / "track.json").read_text())["tracker"]["model_edge_m"]
    return np.linalg.norm(track.positions - truth.positions, axis=2).mean(axis=1) / edge


def test_a_phantom_part_away_from_the_body_is_not_fitted(capture, tmp_path):
    """Frames 1-2 carry a second part, a capsule 0.3 m beside the body's box (the phantom
    volume a few cameras' hull adds): left out, the track stays on the true joints."""
    error = tracked_with_phantom(capture, tmp_path, 0.3, 0.3, 0.1)
    assert np.all(error < 0.002), error  # measured at most 0.0008 edges, as without it


def test_a_phantom_part_that_reaches_the_body_is_not_fitted(capture, tmp_path):
    """The phantom of two facing views: a rod 2.5 m long from 5 cm beside the body's box,
    most of it farther than a quarter of the stature from every bone. Left out, the track
    stays on the true joints; kept (it comes within reach of the body), it pulled the track
    off by 63-65 model edges (the code before)."""
    error = tracked_with_phantom(capture, tmp_path, 0.05, 2.5, 0.05)
    assert np.all(error < 0.002), error
