"""`mvcap recon` end to end on a small synthetic capture."""

import os
import shutil

import numpy as np
import pytest

from data_tools.cli import main
from data_tools.files.jsonio import read_json
from data_tools.reconstruction.files import frame_record
from data_tools.synth.paper_cg import make_paper_cg
from recon.mesh_io import read_ply


@pytest.fixture(scope="module")
def small(tmp_path_factory):
    root = tmp_path_factory.mktemp("recon")
    capture = root / "cap"
    assert (
        main(
            [
                "synth",
                "paper-cg",
                str(capture),
                "--resolution",
                "320x240",
                "--cameras",
                "8",
                "--frames",
                "0:2",
                "--quiet",
            ]
        )
        == 0
    )
    return capture


def test_writes_meshes_with_zncc_and_visibility(small, tmp_path):
    out = tmp_path / "out"
    assert main(["recon", str(small), str(out), "--no-refine", "--quiet"]) == 0
    scene = make_paper_cg(n_cameras=8, resolution=(320, 240))
    for t, frame in enumerate(["000000", "000001"]):
        mesh = read_ply(out / "meshes" / f"{frame}.ply")
        zncc, n_views = mesh.attributes["zncc"], mesh.attributes["n_views"]
        assert zncc.dtype == np.float32 and ((zncc >= -1) & (zncc <= 1)).all()
        assert np.all((zncc == -1) == (n_views < 2))
        with np.load(out / "meshes" / f"{frame}.vis.npz", allow_pickle=False) as vis:
            assert vis["cameras"].tolist() == [f"cam{i:02d}" for i in range(8)]
            np.testing.assert_array_equal(vis["visibility"].sum(axis=1), n_views)
        assert np.linalg.norm(mesh.normals, axis=1).min() > 0.99
        # The hull lies on or just outside the true surface at these open frames.
        distance = scene.body.signed_distance(mesh.vertices, scene.poses[t])
        record = frame_record(out / "meshes", frame)  # checked against its schema
        assert distance.min() > -record.voxel and np.median(distance) < 2 * record.voxel
        process = record.process  # this process made it (--workers 1)
        assert process.pid == os.getpid()
        assert 0 < process.rss_mib <= process.peak_rss_mib
        assert np.median(zncc[n_views >= 2]) > 0.5


def test_complete_frames_are_skipped_and_broken_ones_redone(small, tmp_path, capsys):
    out = tmp_path / "out"
    args = ["recon", str(small), str(out), "--no-refine"]
    assert main(args) == 0
    first = (out / "meshes" / "000000.ply").stat().st_mtime_ns
    (out / "meshes" / "000001.ply").write_bytes(b"ply\nformat binary_little_endian 1.0\n")
    capsys.readouterr()
    assert main(args) == 0
    printed = capsys.readouterr().out
    assert "frame 000000 (1/2) already complete" in printed and "frame 000001 (2/2):" in printed
    assert (out / "meshes" / "000000.ply").stat().st_mtime_ns == first
    assert read_ply(out / "meshes" / "000001.ply").n_vertices > 100


@pytest.mark.parametrize(
    "extra, message",
    [
        (["--voxel", "big"], "--voxel 'big': expected a size in metres or auto"),
        (["--voxel", "-1"], "--voxel -1.0: expected metres"),
        (
            ["--frames", "5:9"],
            "--frames '5:9' selects no frame: it takes frame numbers, and the frames are "
            "000000 .. 000001 (2)",
        ),
    ],
)
def test_bad_options(small, tmp_path, capsys, extra, message):
    assert main(["recon", str(small), str(tmp_path / "o"), *extra]) == 1
    assert message in capsys.readouterr().err


def test_capture_without_masks(small, tmp_path, capsys):
    copy = tmp_path / "cap"
    shutil.copytree(small, copy)
    shutil.rmtree(copy / "masks")
    assert main(["recon", str(copy), str(tmp_path / "o")]) == 1
    assert "no masks/: run `mvcap ingest" in capsys.readouterr().err


def test_refinement_runs_by_default_and_moves_towards_the_truth(tmp_path):
    """At 2 cm voxels (15 cameras, 512x384). Much coarser voxels, a few pixels across a limb,
    make the refinement shave convex parts (noted in docs/reconstruction.md)."""
    capture, hull, refined = tmp_path / "cap", tmp_path / "hull", tmp_path / "refined"
    assert (
        main(
            [
                "synth",
                "paper-cg",
                str(capture),
                "--resolution",
                "512x384",
                "--frames",
                "6",
                "--quiet",
            ]
        )
        == 0
    )
    assert main(["recon", str(capture), str(hull), "--no-refine", "--quiet"]) == 0
    assert main(["recon", str(capture), str(refined), "--quiet"]) == 0
    assert "refine" in read_json(refined / "meshes" / "000006.json")["seconds"]
    scene = make_paper_cg(resolution=(512, 384))
    errors = [
        np.abs(
            scene.body.signed_distance(
                read_ply(out / "meshes" / "000006.ply").vertices, scene.poses[6]
            )
        ).mean()
        for out in (hull, refined)
    ]
    assert errors[1] < 0.5 * errors[0], errors  # t6: the hull keeps a phantom the cut removes
