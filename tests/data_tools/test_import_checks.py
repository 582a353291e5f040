"""What importers and calibration readers take (issue 27, items 14, 15 and 21): values bounded
beyond finite, no camera named twice, and inputs named relative to SRC kept inside it."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
import pytest

from data_tools.cli import main
from recon.calibration import (
    read_colmap,
    read_easymocap,
    read_middlebury_par,
    read_opencv_xml,
    read_pose2sim_toml,
)
from recon.errors import CalibrationError

GOOD_K = [[60.0, 0, 32], [0, 60, 24], [0, 0, 1]]
HUGE_K = [[1e308, 0, 1e308], [0, 60, 24], [0, 0, 1]]


def _video(path: Path) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"MJPG"), 5, (64, 48))
    for _ in range(3):
        writer.write(np.zeros((48, 64, 3), np.uint8))
    writer.release()


def _opencv_xml(path: Path, K, t=(0.0, 0.0, 3000.0)) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    fs = cv2.FileStorage(str(path), cv2.FILE_STORAGE_WRITE)
    fs.write("camera_matrix", np.array(K, dtype=np.float64))
    fs.write("distortion_coefficients", np.zeros((1, 5)))
    fs.write("rotation_vectors", np.zeros((3, 1)))
    fs.write("translation_vectors", np.array(t, dtype=np.float64).reshape(3, 1))
    fs.release()
    return path


def _pose2sim_toml(path: Path, names=("int_cam01_img",), K=GOOD_K, t=(0.0, 0.0, 3.0)) -> Path:
    tables = [
        f'[table{i}]\nname = "{name}"\nsize = [64.0, 48.0]\nmatrix = {K}\n'
        f"distortions = [0.0, 0.0, 0.0, 0.0]\nrotation = [0.0, 0.0, 0.0]\n"
        f"translation = {list(t)}\nfisheye = false\n"
        for i, name in enumerate(names)
    ]
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text("\n".join(tables))
    return path


def _pose2sim_project(root: Path) -> Path:
    _video(root / "videos" / "cam01.avi")
    _pose2sim_toml(root / "Calib_scene.toml")
    return root


def _ring(root: Path, views: list[str], K=GOOD_K) -> Path:
    root.mkdir(parents=True, exist_ok=True)
    for view in set(views):
        cv2.imwrite(str(root / view), np.zeros((48, 64, 3), np.uint8))
    numbers = " ".join(str(v) for v in [*np.ravel(K), *np.eye(3).ravel(), 0, 0, 3])
    lines = [str(len(views)), *(f"{view} {numbers}" for view in views)]
    path = root / "ring_par.txt"
    path.write_text("\n".join(lines) + "\n")
    return path


def _colmap(root: Path, cameras: str, images: str) -> Path:
    root.mkdir(parents=True)
    (root / "cameras.txt").write_text(cameras)
    (root / "images.txt").write_text(images)
    (root / "points3D.txt").write_text("")
    return root


def _easymocap(root: Path, K) -> Path:
    root.mkdir(parents=True)
    fs = cv2.FileStorage(str(root / "intri.yml"), cv2.FILE_STORAGE_WRITE)
    fs.write("names", ["cam0"])
    fs.write("K_cam0", np.array(K, dtype=np.float64))
    fs.write("dist_cam0", np.zeros((1, 5)))
    fs.write("W_cam0", 64)
    fs.write("H_cam0", 48)
    fs.release()
    fs = cv2.FileStorage(str(root / "extri.yml"), cv2.FILE_STORAGE_WRITE)
    fs.write("names", ["cam0"])
    fs.write("Rot_cam0", np.eye(3))
    fs.write("T_cam0", np.array([[0.0], [0.0], [3.0]]))
    fs.release()
    return root / "intri.yml"


def _one_error(capfd, argv) -> str:
    capfd.readouterr()
    assert main([str(a) for a in argv]) == 1
    errors = capfd.readouterr().err.strip().splitlines()
    assert len(errors) == 1 and "internal error" not in errors[0], errors
    return errors[0]


# ---------------------------------------------------------------------------- item 14
def _image(number: int = 1, tz: float = 3.0) -> str:
    """A line of images.txt: camera 1 posed as ``cam0``, with no points."""
    return f"{number} 1 0 0 0 0 0 {tz} 1 cam0\n\n"


BOUNDED = {
    "opencv xml": lambda t: read_opencv_xml(_opencv_xml(t / "c.xml", HUGE_K), "c", 64, 48),
    "pose2sim": lambda t: read_pose2sim_toml(_pose2sim_toml(t / "c.toml", t=(0, 0, 1e44))),
    "middlebury": lambda t: read_middlebury_par(_ring(t / "ring", ["v0.png"], HUGE_K)),
    "colmap": lambda t: read_colmap(_colmap(t / "m", "1 PINHOLE 64 48 60 60 1e308 24\n", _image())),
    "colmap far": lambda t: read_colmap(
        _colmap(t / "m", "1 PINHOLE 64 48 60 60 32 24\n", _image(tz=1e44))
    ),
    "easymocap": lambda t: read_easymocap(_easymocap(t / "e", HUGE_K), t / "e" / "extri.yml"),
}


@pytest.mark.parametrize("name", BOUNDED)
def test_every_reader_bounds_calibration_values(name, tmp_path):
    with pytest.raises(CalibrationError, match=r"(focal lengths|cx|\|t\|) .*: .*must be a number"):
        BOUNDED[name](tmp_path)


def test_import_opencv_refuses_a_focal_length_of_1e308(tmp_path, capfd):
    _video(tmp_path / "src" / "cam0" / "video.avi")
    _opencv_xml(tmp_path / "src" / "cam0" / "config.xml", HUGE_K)
    error = _one_error(capfd, ["import-opencv", tmp_path / "src", tmp_path / "cap"])
    assert "src/cam0/config.xml: camera 'cam0': focal lengths (1e+308, 60.0)" in error
    assert sorted(p.name for p in tmp_path.iterdir()) == ["src"]


def test_import_pose2sim_refuses_a_translation_of_1e44(tmp_path, capfd):
    src = _pose2sim_project(tmp_path / "src")
    _pose2sim_toml(src / "Calib_scene.toml", t=(0.0, 1e44, 0.0))
    error = _one_error(capfd, ["import-pose2sim", src, tmp_path / "cap"])
    assert "Calib_scene.toml: camera 'int_cam01_img': |t| 1e+44: must be a number" in error
    assert sorted(p.name for p in tmp_path.iterdir()) == ["src"]


# ---------------------------------------------------------------------------- item 15
def test_import_middlebury_refuses_a_view_listed_twice(tmp_path, capfd):
    _ring(tmp_path / "ring", ["v0.png", "v1.png", "v0.png"])
    error = _one_error(capfd, ["import-middlebury", tmp_path / "ring", tmp_path / "cap"])
    assert error.endswith("ring_par.txt: camera 'v0' is listed more than once")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["ring"]


@pytest.mark.parametrize(
    "read",
    [
        lambda t: read_pose2sim_toml(_pose2sim_toml(t / "c.toml", names=("cam01", "cam01"))),
        lambda t: read_colmap(
            _colmap(t / "m", "1 PINHOLE 64 48 60 60 32 24\n", _image(1) + _image(2))
        ),
    ],
    ids=["pose2sim", "colmap"],
)
def test_a_camera_named_twice_is_refused_by_every_reader(read, tmp_path):
    with pytest.raises(CalibrationError, match="is listed more than once"):
        read(tmp_path)


# ---------------------------------------------------------------------------- item 21
def test_import_pose2sim_keeps_a_relative_calibration_inside_src(tmp_path, capfd):
    src = _pose2sim_project(tmp_path / "src")
    argv = ["import-pose2sim", src, tmp_path / "cap", "--calibration", "../../../etc/passwd"]
    error = _one_error(capfd, argv)
    assert f"--calibration '../../../etc/passwd' leads outside {src}" in error
    outside = _pose2sim_toml(tmp_path / "elsewhere" / "calib.toml")
    (src / "Calib_scene.toml").unlink()
    (src / "Calib_scene.toml").symlink_to(outside)
    error = _one_error(capfd, ["import-pose2sim", src, tmp_path / "cap"])
    assert f"--calibration 'Calib_scene.toml' leads outside {src}" in error
    assert not (tmp_path / "cap").exists()
    assert (
        main(["import-pose2sim", str(src), str(tmp_path / "cap"), "--calibration", str(outside)])
        == 0
    )


def test_import_opencv_takes_an_absolute_pattern_as_the_users_choice(tmp_path):
    _video(tmp_path / "src" / "cam0" / "video.avi")
    _opencv_xml(tmp_path / "calib" / "cam0.xml", GOOD_K)
    pattern = str(tmp_path / "calib" / "{cam}.xml")
    assert (
        main(
            [
                "import-opencv",
                str(tmp_path / "src"),
                str(tmp_path / "cap"),
                "--calibration",
                pattern,
            ]
        )
        == 0
    )


def test_a_skeleton_linked_out_of_the_capture_is_refused(tmp_path, capfd):
    cap = tmp_path / "cap"
    argv = ["synth", "paper-cg", str(cap), "--frames", "0:1", "--cameras", "2"]
    assert main([*argv, "--resolution", "64x48", "--quiet"]) == 0
    (cap / "skeleton.json").rename(tmp_path / "skeleton.json")
    (cap / "skeleton.json").symlink_to(tmp_path / "skeleton.json")
    error = _one_error(capfd, ["run", cap, tmp_path / "out"])
    assert error.endswith(
        f"run.skeleton = 'skeleton.json' leads outside {cap} (a path named "
        "relative to it must stay inside it)"
    )
    assert not (tmp_path / "out").exists()
    assert f"{cap}/skeleton.json leads outside {cap}" in _one_error(capfd, ["info", cap])
