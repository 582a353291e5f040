import shutil

import cv2
import numpy as np
import pytest

from data_tools.capture.load import load_capture
from data_tools.cli import main
from data_tools.errors import CaptureError
from recon.calibration import write_easymocap


@pytest.fixture(scope="module")
def tiny(tmp_path_factory):
    out = tmp_path_factory.mktemp("tiny") / "cap"
    args = [
        "synth",
        "paper-cg",
        str(out),
        "--resolution",
        "64x48",
        "--cameras",
        "4",
        "--frames",
        "0:3",
        "--quiet",
    ]
    assert main(args) == 0
    return out


@pytest.fixture
def capture_copy(tiny, tmp_path):
    dest = tmp_path / "cap"
    shutil.copytree(tiny, dest)
    return dest


def test_loads_a_valid_capture(tiny):
    cap = load_capture(tiny)
    assert cap.camera_names == ["cam00", "cam01", "cam02", "cam03"]
    assert cap.frames == ("000000", "000001", "000002")
    assert cap.calibration_source == "colmap"
    assert cap.skeleton.names == ("j0", "j1", "j2", "j3")
    image, mask = cap.image("cam01", "000002"), cap.mask("cam01", "000002")
    assert image.shape == (48, 64, 3) and image.dtype == np.uint8
    assert mask.shape == (48, 64) and mask.dtype == bool and 0 < mask.sum() < mask.size


@pytest.mark.parametrize("with_size", [True, False])
def test_colmap_and_yml_calibrations_agree(capture_copy, with_size):
    colmap = load_capture(capture_copy)
    write_easymocap(colmap.cameras, capture_copy / "intri.yml", capture_copy / "extri.yml")
    if not with_size:  # EasyMocap files often carry no image size: it comes from the images
        text = (capture_copy / "intri.yml").read_text().splitlines()
        kept = [line for line in text if not line.startswith(("W_", "H_"))]
        (capture_copy / "intri.yml").write_text("\n".join(kept) + "\n")
    shutil.rmtree(capture_copy / "calibration")
    yml = load_capture(capture_copy)
    assert yml.calibration_source == "easymocap"
    points = np.random.default_rng(0).uniform(-1, 1, (100, 3)) + [0, 0, 1]
    for a, b in zip(colmap.cameras, yml.cameras):
        assert (a.name, a.width, a.height) == (b.name, b.width, b.height)
        np.testing.assert_allclose(a.project(points)[0], b.project(points)[0], atol=1e-6)


def _rename_camera_folder(root):
    (root / "images" / "cam03").rename(root / "images" / "cam09")


def _drop_frames(root):
    (root / "images" / "cam02" / "000001.png").unlink()
    (root / "images" / "cam02" / "000002.png").unlink()


def _resize_image(root):
    path = root / "images" / "cam01" / "000000.png"
    cv2.imwrite(str(path), cv2.resize(cv2.imread(str(path)), (32, 24)))


def _skew_rotation(root):
    """EasyMocap calibration whose Rot_ matrix of cam00 is scaled by 1.01."""
    cams = load_capture(root).cameras
    write_easymocap(cams, root / "intri.yml", root / "extri.yml")
    shutil.rmtree(root / "calibration")
    text = (root / "extri.yml").read_text()
    start = text.index("Rot_cam00")
    data = text.index("data: [", start) + len("data: [")
    end = text.index("]", data)
    values = [float(v) * 1.01 for v in text[data:end].replace("\n", " ").split(",")]
    text = text[:data] + ", ".join(map(repr, values)) + text[end:]
    (root / "extri.yml").write_text(text)


def _cyclic_skeleton(root):
    path = root / "skeleton.json"
    path.write_text(path.read_text().replace('"parent": null', '"parent": "j3"', 1))


def _unknown_parent(root):
    path = root / "skeleton.json"
    path.write_text(path.read_text().replace('"parent": "j1"', '"parent": "elbow"', 1))


def _remove_calibration(root):
    shutil.rmtree(root / "calibration")


def _drop_mask(root):
    (root / "masks" / "cam00" / "000001.png").unlink()


@pytest.mark.parametrize(
    "damage, message",
    [
        (
            _rename_camera_folder,
            r"cameras do not match the calibration \(calibrated cameras without "
            r"a folder: cam03; folders without calibration: cam09\)",
        ),
        (
            _drop_frames,
            r"images/cam02: camera 'cam02' lacks 2 frame\(s\) that others have: "
            r"000001, 000002",
        ),
        (
            _resize_image,
            r"cam01/000000.png: image is 32x24 but camera 'cam01' is calibrated for 64x48",
        ),
        (_skew_rotation, r"extri.yml: camera 'cam00': rotation is not orthonormal"),
        (_cyclic_skeleton, r"skeleton.json: the joints form a cycle"),
        (_unknown_parent, r"skeleton.json: joint 'j2' names an unknown parent 'elbow'"),
        (_remove_calibration, r"no calibration: expected calibration/"),
        (_drop_mask, r"masks/cam00: camera 'cam00' lacks 1 frame\(s\) that others have: 000001"),
    ],
)
def test_broken_captures_fail_with_one_line_naming_the_file(capture_copy, damage, message):
    damage(capture_copy)
    with pytest.raises(CaptureError, match=message) as info:
        load_capture(capture_copy)
    assert "\n" not in str(info.value)


def test_exif_orientation_is_ignored_in_info_and_recon_alike(capture_copy, tmp_path):
    """A JPEG tagged "rotate 90" (EXIF orientation 6) is used as its pixels are stored, as the
    size check reads it: `info` and `recon` agree, and recon reconstructs the frame."""
    from PIL import Image

    for cam in ("cam00", "cam02"):
        png = capture_copy / "images" / cam / "000001.png"
        stored = Image.open(png).convert("RGB")
        exif = Image.Exif()
        exif[0x0112] = 6
        stored.save(png.with_suffix(".jpg"), quality=95, exif=exif)
        png.unlink()
    jpeg = capture_copy / "images" / "cam00" / "000001.jpg"
    capture = load_capture(capture_copy)
    image = capture.image("cam00", "000001")
    assert image.shape == (48, 64, 3)
    as_stored = np.asarray(Image.open(jpeg).convert("RGB")).astype(int)  # PIL does not rotate
    assert np.abs(image.astype(int) - as_stored).max() <= 2  # two JPEG decoders
    out = tmp_path / "out"
    argv = ["recon", str(capture_copy), str(out), "--no-refine", "--voxel", "0.05", "--quiet"]
    assert main(argv) == 0
    assert (out / "meshes" / "000001.ply").is_file()
