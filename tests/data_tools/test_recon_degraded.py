"""`mvcap recon` on degraded input: empty masks in some cameras, too few cameras, a bad image."""

from __future__ import annotations

import hashlib
import shutil
from pathlib import Path

import cv2
import numpy as np
import open3d as o3d
import pytest

from data_tools.cli import main
from data_tools.files.jsonio import read_json
from data_tools.files.toml import read_toml
from recon.mesh import Mesh
from recon.mesh_io import read_ply

VOXEL = "0.03"  # metres: a few thousand vertices, and a hull IoU that resolves 10 %


@pytest.fixture(scope="module")
def capture(tmp_path_factory) -> Path:
    """paper-cg frames 0-1, 12 cameras at 128x96."""
    cap = tmp_path_factory.mktemp("degraded") / "cap"
    argv = ["synth", "paper-cg", str(cap), "--frames", "0:2", "--cameras", "12"]
    assert main([*argv, "--resolution", "128x96", "--quiet"]) == 0
    return cap


@pytest.fixture(scope="module")
def clean(capture, tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("clean") / "out"
    assert main(["recon", str(capture), str(out), "--no-refine", "--voxel", VOXEL, "--quiet"]) == 0
    return out


def _blank(capture: Path, frame: str, cameras: list[str]) -> None:
    for cam in cameras:
        path = capture / "masks" / cam / f"{frame}.png"
        cv2.imwrite(str(path), np.zeros(cv2.imread(str(path)).shape[:2], np.uint8))


def _volume_iou(a: Mesh, b: Mesh, spacing: float = 0.01) -> float:
    """Intersection over union of the insides of two closed meshes, on a grid of ``spacing``."""
    lo = np.minimum(a.vertices.min(axis=0), b.vertices.min(axis=0))
    hi = np.maximum(a.vertices.max(axis=0), b.vertices.max(axis=0))
    axes = [np.arange(lo[i], hi[i] + spacing, spacing) for i in range(3)]
    points = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)
    inside = []
    for mesh in (a, b):
        scene = o3d.t.geometry.RaycastingScene()
        scene.add_triangles(
            o3d.core.Tensor(mesh.vertices.astype(np.float32)),
            o3d.core.Tensor(mesh.faces.astype(np.uint32)),
        )
        occupancy = scene.compute_occupancy(o3d.core.Tensor(points.astype(np.float32)))
        inside.append(occupancy.numpy() > 0.5)
    return float((inside[0] & inside[1]).sum() / (inside[0] | inside[1]).sum())


def test_empty_masks_in_two_cameras_are_left_out(capture, clean, tmp_path, capsys):
    cap, out = tmp_path / "cap", tmp_path / "out"
    shutil.copytree(capture, cap)
    _blank(cap, "000001", ["cam03", "cam08"])
    capsys.readouterr()
    assert main(["recon", str(cap), str(out), "--no-refine", "--voxel", VOXEL]) == 0
    assert "skipped" not in capsys.readouterr().out.replace("0 skipped", "")
    record = read_json(out / "meshes" / "000001.json")
    assert record["cameras_left_out"] == ["cam03", "cam08"]
    assert read_json(out / "meshes" / "000000.json")["cameras_left_out"] == []
    iou = _volume_iou(
        read_ply(out / "meshes" / "000001.ply"), read_ply(clean / "meshes" / "000001.ply")
    )
    assert iou > 0.9, iou
    with np.load(out / "meshes" / "000001.vis.npz", allow_pickle=False) as vis:
        cameras, visibility = vis["cameras"].tolist(), vis["visibility"]
    assert len(cameras) == 12 and visibility.shape[1] == 12
    assert not visibility[:, [cameras.index("cam03"), cameras.index("cam08")]].any()
    assert visibility.any(axis=0).sum() >= 8  # the other cameras see the subject


def test_a_frame_with_one_usable_mask_is_skipped_and_reported(capture, tmp_path, capsys):
    cap, out = tmp_path / "cap", tmp_path / "out"
    shutil.copytree(capture, cap)
    _blank(cap, "000000", [f"cam{i:02d}" for i in range(1, 12)])
    capsys.readouterr()
    assert main(["recon", str(cap), str(out), "--no-refine", "--voxel", VOXEL, "--quiet"]) == 0
    said = capsys.readouterr()
    assert said.err == ""
    assert "recon: skipped frame 000000: 1 of 12 cameras have a silhouette" in said.out
    assert not (out / "meshes" / "000000.ply").exists()
    assert read_ply(out / "meshes" / "000001.ply").n_vertices > 100
    record = read_json(out / "recon.json")
    assert list(record["skipped"]) == ["000000"]
    assert "1 of 12 cameras" in record["skipped"]["000000"]
    assert [(f["frame"], f["status"]) for f in record["frames"]] == [
        ("000000", "skipped"),
        ("000001", "done"),
    ]


def test_an_unreadable_image_skips_its_frame_only(capture, tmp_path, capsys):
    cap, out = tmp_path / "cap", tmp_path / "out"
    shutil.copytree(capture, cap)
    image = cap / "images" / "cam05" / "000001.png"
    image.write_bytes(image.read_bytes()[:300])
    assert main(["recon", str(cap), str(out), "--no-refine", "--voxel", VOXEL, "--quiet"]) == 0
    assert (
        f"{image}: unreadable or truncated image"
        in read_json(out / "recon.json")["skipped"]["000001"]
    )
    assert (out / "meshes" / "000000.ply").is_file()
    assert not (out / "meshes" / "000001.ply").exists()


def _hashes(root: Path) -> dict[str, str]:
    return {
        str(p.relative_to(root)): hashlib.sha256(p.read_bytes()).hexdigest()
        for p in root.rglob("*")
        if p.is_file()
    }


def test_rerun_keeps_frames_and_other_options_need_force(capture, clean, tmp_path, capsys):
    out = tmp_path / "out"
    shutil.copytree(clean, out)
    before = _hashes(out / "meshes")
    argv = ["recon", str(capture), str(out), "--no-refine"]
    capsys.readouterr()
    assert main([*argv, "--voxel", VOXEL]) == 0
    assert capsys.readouterr().out.count("already complete") == 2
    assert _hashes(out / "meshes") == before
    assert [f["status"] for f in read_json(out / "recon.json")["frames"]] == ["kept", "kept"]
    assert main([*argv, "--voxel", "0.06", "--frames", "0"]) == 1
    assert "hull.voxel: 0.03 before, 0.06 now" in capsys.readouterr().err
    assert _hashes(out / "meshes") == before
    assert main([*argv, "--voxel", "0.06", "--frames", "0", "--force", "--quiet"]) == 0
    record = read_json(out / "recon.json")
    assert read_toml(out / "config.toml")["recon"]["hull"]["voxel"] == 0.06
    assert [f["frame"] for f in record["frames"]] == ["000000"]  # 000001 was made otherwise
    assert read_json(out / "meshes" / "000000.json")["voxel"] == pytest.approx(0.06)


def test_masks_stored_as_0_and_1_are_left_out_saying_why(capture, tmp_path, capsys):
    """A camera whose mask file holds 0/1 instead of 0/255 reads as empty (foreground is
    > 127); the frame is made from the others and the output says that 0/1 is the cause."""
    cap, out = tmp_path / "cap", tmp_path / "out"
    shutil.copytree(capture, cap)
    path = cap / "masks" / "cam04" / "000001.png"
    cv2.imwrite(str(path), (cv2.imread(str(path), cv2.IMREAD_GRAYSCALE) > 127).astype(np.uint8))
    capsys.readouterr()
    assert main(["recon", str(cap), str(out), "--no-refine", "--voxel", VOXEL]) == 0
    said = capsys.readouterr().out
    assert "frame 000001 (2/2)" in said and "left out empty mask: it holds only 0 and 1" in said
    record = read_json(out / "meshes" / "000001.json")
    assert record["cameras_left_out"] == ["cam04"]
    assert record["why_left_out"] == [
        "empty mask: it holds only 0 and 1, and foreground is > 127 (store 0 and 255): cam04"
    ]
