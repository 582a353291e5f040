"""Bad input to every command: one line on stderr naming the file, exit 1, nothing lost.

Every case starts from copies of one small synthetic capture (4 cameras, 96x72, 2 frames) and
of its reconstruction, breaks one thing, runs ``mvcap`` in-process and checks that:

* the exit code is 1 (2 for argparse's usage errors),
* stderr (captured at the file descriptor, so C libraries count too) holds exactly one line,
  the ``mvcap CMD: error: ...`` line, naming what is wrong and where, and no traceback,
* every file that existed before in the capture and in OUT is byte-identical afterwards and no
  file was added (bad input writes nothing).
"""

from __future__ import annotations

import hashlib
import json
import re
import resource
import shutil
import subprocess
import sys
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np
import pytest

from data_tools.cli import main
from recon.calibration import read_colmap
from recon.mesh import Mesh
from recon.mesh_io import read_ply, write_ply

FRAMES = ("000000", "000001")


@pytest.fixture(scope="module")
def base(tmp_path_factory) -> Path:
    """``base/cap``: paper-cg, 4 cameras at 96x72, frames 0-1; ``base/out``: its hulls."""
    root = tmp_path_factory.mktemp("bad-input")
    cap, out = root / "cap", root / "out"
    synth = ["synth", "paper-cg", str(cap), "--frames", "0:2", "--cameras", "4"]
    assert main([*synth, "--resolution", "96x72", "--quiet"]) == 0
    assert main(["recon", str(cap), str(out), "--no-refine", "--quiet"]) == 0
    return root


# ---------------------------------------------------------------------------- mutations
def _rm(*parts: str) -> Callable[[Path], None]:
    def mutate(root: Path) -> None:
        path = root.joinpath(*parts)
        shutil.rmtree(path) if path.is_dir() else path.unlink()

    return mutate


def _write(relative: str, content: bytes | str) -> Callable[[Path], None]:
    def mutate(root: Path) -> None:
        path = root / relative
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_bytes(content.encode() if isinstance(content, str) else content)

    return mutate


def _truncate(relative: str, keep: int) -> Callable[[Path], None]:
    def mutate(root: Path) -> None:
        path = root / relative
        path.write_bytes(path.read_bytes()[:keep])

    return mutate


def _png(relative: str, width: int, height: int) -> Callable[[Path], None]:
    def mutate(root: Path) -> None:
        cv2.imwrite(str(root / relative), np.full((height, width, 3), 128, np.uint8))

    return mutate


def _blank_masks(frame: str, keep: int) -> Callable[[Path], None]:
    """Empty the masks of ``frame`` in all cameras but the first ``keep``."""

    def mutate(root: Path) -> None:
        for path in sorted((root / "cap" / "masks").glob(f"*/{frame}.png"))[keep:]:
            cv2.imwrite(str(path), np.zeros((72, 96), np.uint8))

    return mutate


def _copy(source: str, target: str) -> Callable[[Path], None]:
    def mutate(root: Path) -> None:
        shutil.copytree(root / source, root / target)

    return mutate


def _edit_text(relative: str, old: str, new: str) -> Callable[[Path], None]:
    def mutate(root: Path) -> None:
        path = root / relative
        text = path.read_text()
        assert old in text, f"{old!r} not in {path}"
        path.write_text(text.replace(old, new, 1))

    return mutate


def _skeleton(edit: Callable[[list[dict]], None]) -> Callable[[Path], None]:
    """Rewrite cap/skeleton.json after ``edit`` changes its joint list in place."""

    def mutate(root: Path) -> None:
        path = root / "cap" / "skeleton.json"
        data = json.loads(path.read_text())
        edit(data["joints"])
        path.write_text(json.dumps(data))

    return mutate


def _easymocap(**overrides) -> Callable[[Path], None]:
    """Replace calibration/ by intri.yml + extri.yml; ``overrides`` maps keys such as
    ``K_cam01`` or ``Rot_cam02`` to the value written instead (``names`` for both files)."""

    def mutate(root: Path) -> None:
        cap = root / "cap"
        cameras = read_colmap(cap / "calibration")
        shutil.rmtree(cap / "calibration")
        names = overrides.get("names", [cam.name for cam in cameras])
        intri = {"names": names}
        extri = {"names": names}
        for cam in cameras:
            intri.update({f"K_{cam.name}": cam.K, f"dist_{cam.name}": cam.dist[None, :5]})
            intri.update({f"W_{cam.name}": cam.width, f"H_{cam.name}": cam.height})
            extri.update({f"Rot_{cam.name}": cam.R, f"T_{cam.name}": cam.t[:, None]})
        for table in (intri, extri):
            for key in table:
                if key in overrides and key != "names":
                    table[key] = np.asarray(overrides[key], dtype=np.float64)
            table["names"] = names
        for name, table in (("intri.yml", intri), ("extri.yml", extri)):
            fs = cv2.FileStorage(str(cap / name), cv2.FILE_STORAGE_WRITE)
            for key, value in table.items():
                fs.write(key, value)
            fs.release()

    return mutate


def _calibration_value(key: str, change: Callable[[np.ndarray], np.ndarray]):
    """An EasyMocap override of ``key`` (e.g. ``K_cam01``) computed from the good camera."""

    def mutate(root: Path) -> None:
        cam = {c.name: c for c in read_colmap(root / "cap" / "calibration")}[key.split("_", 1)[1]]
        good = {"K": cam.K, "dist": cam.dist[None, :5], "Rot": cam.R, "T": cam.t[:, None]}
        _easymocap(**{key: change(np.array(good[key.split("_")[0]]))})(root)

    return mutate


def _nan_at(index: tuple[int, int]) -> Callable[[np.ndarray], np.ndarray]:
    def change(value: np.ndarray) -> np.ndarray:
        value[index] = np.nan
        return value

    return change


def _scaled(factor: float) -> Callable[[np.ndarray], np.ndarray]:
    return lambda value: value * factor


def _mesh(frame: str, build: Callable[[Mesh], Mesh]) -> Callable[[Path], None]:
    def mutate(root: Path) -> None:
        path = root / "out" / "meshes" / f"{frame}.ply"
        write_ply(path, build(read_ply(path)))

    return mutate


def _ring(par: str | None) -> Callable[[Path], None]:
    """``ring/``: a Middlebury-like folder with one view and ``par`` as its ``*_par.txt``."""

    def mutate(root: Path) -> None:
        ring = root / "ring"
        ring.mkdir()
        cv2.imwrite(str(ring / "v0.png"), np.zeros((72, 96, 3), np.uint8))
        if par is not None:
            (ring / "v_par.txt").write_text(par)

    return mutate


def _opencv_source(root: Path) -> None:
    """``src/cam0/video.avi`` (3 frames) with a valid ``config.xml``."""
    folder = root / "src" / "cam0"
    folder.mkdir(parents=True)
    writer = cv2.VideoWriter(
        str(folder / "video.avi"), cv2.VideoWriter_fourcc(*"MJPG"), 5, (64, 48)
    )
    for _ in range(3):
        writer.write(np.zeros((48, 64, 3), np.uint8))
    writer.release()
    fs = cv2.FileStorage(str(folder / "config.xml"), cv2.FILE_STORAGE_WRITE)
    fs.write("camera_matrix", np.array([[60.0, 0, 32], [0, 60, 24], [0, 0, 1]]))
    fs.write("distortion_coefficients", np.zeros((1, 5)))
    fs.write("rotation_vectors", np.zeros((3, 1)))
    fs.write("translation_vectors", np.array([[0.0], [0], [3000]]))
    fs.release()


def _pickled_visibility(root: Path) -> None:
    """Replace a frame's ``vis.npz`` by one whose ``cameras`` is an object (pickled) array."""
    path = root / "out" / "meshes" / "000000.vis.npz"
    cameras = np.array([{"name": "cam00"}], dtype=object)
    with open(path, "wb") as fh:
        np.savez(fh, cameras=cameras, visibility=np.zeros((1, 1), bool))


def _both(*mutations: Callable[[Path], None]) -> Callable[[Path], None]:
    def mutate(root: Path) -> None:
        for mutation in mutations:
            mutation(root)

    return mutate


def _nothing(root: Path) -> None:
    pass


def _videos(fourcc: str, suffix: str, damaged: str) -> Callable[[Path], None]:
    """``cap/videos/<cam><suffix>``: 40 frames each (the camera's frame 0 under fresh noise,
    encoded by OpenCV with ``fourcc``) and black ``background/`` plates; then 20 kB in the middle
    of camera ``damaged``'s file overwritten with zeros, as a bad disk block would."""

    def mutate(root: Path) -> None:
        cap = root / "cap"
        (cap / "videos").mkdir()
        (cap / "background").mkdir()
        rng = np.random.default_rng(1)
        for folder in sorted((cap / "images").iterdir()):
            image = cv2.imread(str(folder / "000000.png"))
            height, width = image.shape[:2]
            path = cap / "videos" / f"{folder.name}{suffix}"
            writer = cv2.VideoWriter(
                str(path), cv2.VideoWriter_fourcc(*fourcc), 25, (width, height)
            )
            assert writer.isOpened(), f"OpenCV cannot write {fourcc}"
            for _ in range(40):
                writer.write(cv2.add(image, rng.integers(0, 60, image.shape, dtype=np.uint8)))
            writer.release()
            cv2.imwrite(str(cap / "background" / f"{folder.name}.png"), np.zeros_like(image))
        path = cap / "videos" / f"{damaged}{suffix}"
        data = bytearray(path.read_bytes())
        middle = len(data) // 2
        data[middle : middle + 20_000] = bytes(20_000)
        path.write_bytes(bytes(data))

    return mutate


def _track_file(edit: Callable[[dict], None]) -> Callable[[Path], None]:
    """``out/track.json`` for the skeleton's joints at frames 0-1, then ``edit`` on it."""

    def mutate(root: Path) -> None:
        joints = json.loads((root / "cap" / "skeleton.json").read_text())["joints"]
        names = [j["name"] for j in joints]
        record = {
            "joints": names,
            "parents": [names.index(j["parent"]) if j["parent"] else -1 for j in joints],
            "frames": [
                {"frame": f, "positions": [j["position"] for j in joints], "status": "ok"}
                for f in FRAMES
            ],
            "tracker": {"method": "full"},
        }
        edit(record)
        (root / "out" / "track.json").write_text(json.dumps(record))

    return mutate


def _eval_file(edit: Callable[[dict], None]) -> Callable[[Path], None]:
    """``out/eval.json`` as `mvcap eval` writes it for the meshes, then ``edit`` on it."""

    def mutate(root: Path) -> None:
        gt = root / "cap" / "ground_truth"
        assert main(["eval", str(root / "out"), "--gt", str(gt), "--quiet"]) == 0
        path = root / "out" / "eval.json"
        record = json.loads(path.read_text())
        edit(record)
        path.write_text(json.dumps(record))

    return mutate


def _white_masks(frame: str) -> Callable[[Path], None]:
    """Every camera's mask of ``frame`` all foreground."""

    def mutate(root: Path) -> None:
        for path in (root / "cap" / "masks").glob(f"*/{frame}.png"):
            cv2.imwrite(str(path), np.full((72, 96), 255, np.uint8))

    return mutate


def _shifted_skeleton(dx: float) -> Callable[[Path], None]:
    return _skeleton(
        lambda joints: [j["position"].__setitem__(0, j["position"][0] + dx) for j in joints]
    )


# ---------------------------------------------------------------------------- the cases
@dataclass(frozen=True)
class Case:
    """``argv`` with ``{cap}``, ``{out}`` and ``{root}`` placeholders; ``mutate`` breaks the copy
    under root; the error line must hold every string of ``expect`` (placeholders allowed)."""

    id: str
    argv: tuple[str, ...]
    mutate: Callable[[Path], None]
    expect: tuple[str, ...]
    code: int = 1


def _case(id, argv, mutate, *expect, code=1) -> Case:
    return Case(id, tuple(argv.split()), mutate, expect, code)


INFO = "info {cap}"
RECON = "recon {cap} {root}/new --no-refine --quiet"
TRACK = "track {cap} {out} --quiet"
SKELETON = "{cap}/skeleton.json"
IMAGE0 = "cap/images/cam01/000000.png"

CASES = [
    # calibration
    _case("no-calibration", INFO, _rm("cap", "calibration"), "{cap}: no calibration"),
    _case(
        "garbage-cameras-txt",
        INFO,
        _write("cap/calibration/cameras.txt", "1 PINHOLE ninety six\n"),
        "{cap}/calibration: not a readable COLMAP model",
    ),
    _case(
        "unknown-camera-model",
        INFO,
        _edit_text("cap/calibration/cameras.txt", "1 PINHOLE", "1 FISHEYE_XYZ"),
        "{cap}/calibration",
    ),
    _case(
        "negative-focal",
        INFO,
        _edit_text("cap/calibration/cameras.txt", "1 PINHOLE 96 72 ", "1 PINHOLE 96 72 -"),
        "{cap}/calibration",
        "focal",
    ),
    _case(
        "nan-translation-colmap",
        INFO,
        _edit_text("cap/calibration/images.txt", "4.678306212413993", "nan"),
        "{cap}/calibration",
    ),
    _case(
        "extra-image-folder",
        INFO,
        _copy("cap/images/cam00", "cap/images/cam09"),
        "{cap}/images",
        "folders without calibration: cam09",
    ),
    _case(
        "calibrated-camera-without-images",
        INFO,
        _rm("cap", "images", "cam03"),
        "{cap}/images",
        "calibrated cameras without a folder: cam03",
    ),
    _case(
        "camera-missing-a-frame",
        INFO,
        _rm("cap", "images", "cam01", "000001.png"),
        "{cap}/images/cam01",
        "lacks 1 frame(s)",
        "000001",
    ),
    _case(
        "mask-missing-a-frame",
        INFO,
        _rm("cap", "masks", "cam02", "000000.png"),
        "{cap}/masks/cam02",
        "000000",
    ),
    _case(
        "truncated-image-header",
        INFO,
        _truncate(IMAGE0, 20),
        "{cap}/images/cam01/000000.png",
    ),
    _case(
        "not-an-image",
        INFO,
        _write(IMAGE0, "hello, I am text"),
        "{cap}/images/cam01/000000.png",
    ),
    _case(
        "image-size-differs",
        INFO,
        _png("cap/images/cam02/000001.png", 80, 60),
        "{cap}/images/cam02/000001.png",
        "80x60",
        "96x72",
    ),
    _case(
        "truncated-image-body",
        RECON + " --frames 0",
        _truncate(IMAGE0, 400),
        "{cap}/images/cam01/000000.png",
        "unreadable or truncated",
    ),
    _case(
        "mask-size-differs",
        RECON + " --frames 0",
        _png("cap/masks/cam00/000000.png", 48, 36),
        "{cap}/masks/cam00/000000.png",
        "48x36",
    ),
    _case(
        "non-orthonormal-rotation",
        INFO,
        _calibration_value("Rot_cam02", _scaled(1.1)),
        "{cap}/extri.yml",
        "cam02",
        "orthonormal",
    ),
    _case(
        "nan-in-K",
        INFO,
        _calibration_value("K_cam01", _nan_at((0, 2))),
        "{cap}/intri.yml",
        "cam01",
        "NaN",
    ),
    _case(
        "nan-in-R",
        INFO,
        _calibration_value("Rot_cam00", _nan_at((1, 1))),
        "{cap}/extri.yml",
        "NaN",
    ),
    _case(
        "nan-in-t",
        INFO,
        _calibration_value("T_cam03", _nan_at((2, 0))),
        "{cap}/extri.yml",
        "NaN",
    ),
    _case(
        "nan-in-distortion",
        INFO,
        _calibration_value("dist_cam01", _nan_at((0, 0))),
        "{cap}/intri.yml",
        "cam01",
        "NaN",
    ),
    _case(
        "easymocap-negative-focal",
        INFO,
        _calibration_value("K_cam02", lambda K: K * [[-1], [1], [1]]),
        "{cap}/intri.yml",
        "cam02",
        "positive focal lengths",
    ),
    _case(
        "easymocap-names-differ",
        INFO,
        _both(_easymocap(), _edit_text("cap/extri.yml", "cam03", "cam07")),
        "{cap}/extri.yml",
    ),
    _case(
        "easymocap-missing-extri",
        INFO,
        _both(_easymocap(), _rm("cap", "extri.yml")),
        "{cap}/extri.yml",
        "not found",
    ),
    _case(
        "easymocap-garbage-intri",
        INFO,
        _both(_easymocap(), _write("cap/intri.yml", "%YAML:1.0\n{{{ [[[ not yaml")),
        "{cap}/intri.yml",
    ),
    # skeleton.json
    _case(
        "skeleton-cycle",
        INFO,
        _skeleton(lambda j: j[0].update(parent="j3")),
        SKELETON,
        "cycle",
    ),
    _case(
        "skeleton-unknown-parent",
        INFO,
        _skeleton(lambda j: j[2].update(parent="elbow")),
        SKELETON,
        "unknown parent 'elbow'",
    ),
    _case(
        "skeleton-duplicate-name",
        INFO,
        _skeleton(lambda j: j[3].update(name="j1")),
        SKELETON,
        "duplicate",
        "j1",
    ),
    _case(
        "skeleton-nan-position",
        INFO,
        _skeleton(lambda j: j[1]["position"].__setitem__(0, float("nan"))),
        SKELETON,
        "'j1'",
        "NaN",
    ),
    _case(
        "skeleton-malformed-json",
        INFO,
        _write("cap/skeleton.json", '{"units": "m", "joints": [{"name": "j0",'),
        SKELETON,
        "invalid JSON",
    ),
    _case(
        "skeleton-two-roots",
        INFO,
        _skeleton(lambda j: j[2].update(parent=None)),
        SKELETON,
        "root",
    ),
    _case(
        "skeleton-zero-length-bone",
        INFO,
        _skeleton(lambda j: j[1].update(position=j[0]["position"])),
        SKELETON,
        "'j1'",
        "length",
    ),
    _case(
        "skeleton-bad-units",
        INFO,
        _write("cap/skeleton.json", '{"units": "ft", "joints": []}'),
        SKELETON,
        "units",
    ),
    _case(
        "skeleton-position-not-numbers",
        INFO,
        _skeleton(lambda j: j[1].update(position=["a", 0, 0])),
        SKELETON,
        "'j1'",
        "position",
    ),
    _case("capture-not-found", "info {root}/nowhere", _nothing, "{root}/nowhere: capture"),
    # recon
    _case("recon-without-masks", RECON, _rm("cap", "masks"), "{cap}: no masks/"),
    _case("recon-frames-not-integers", RECON + " --frames a:b", _nothing, "--frames 'a:b'"),
    _case("recon-frames-zero-step", RECON + " --frames ::0", _nothing, "step must not be zero"),
    _case(
        "recon-frames-select-nothing",
        RECON + " --frames 5:9",
        _nothing,
        "selects no frame: it takes frame numbers",
    ),
    _case("recon-voxel-zero", RECON + " --voxel 0", _nothing, "--voxel 0"),
    _case("recon-voxel-negative", RECON + " --voxel -0.01", _nothing, "--voxel -0.01"),
    _case("recon-voxel-nan", RECON + " --voxel nan", _nothing, "--voxel nan"),
    _case("recon-voxel-text", RECON + " --voxel big", _nothing, "--voxel 'big'"),
    _case("recon-max-misses-negative", RECON + " --max-misses -1", _nothing, "--max-misses"),
    _case(
        "recon-out-holds-other-run",
        "recon {cap} {out} --no-refine --quiet --voxel 0.2",
        _nothing,
        "{out}",
        "--force",
    ),
    _case(
        "recon-all-masks-empty",
        RECON + " --frames 0",
        _blank_masks("000000", keep=0),
        "000000",
        "mask",
    ),
    _case(
        "recon-pickled-visibility",
        "recon {cap} {out} --no-refine --quiet",
        _pickled_visibility,
        "{out}/meshes/000000.vis.npz",
        "pickled",
    ),
    # track
    _case("track-without-skeleton", TRACK, _rm("cap", "skeleton.json"), SKELETON),
    _case("track-no-meshes", "track {cap} {root}/new", _nothing, "{root}/new/meshes"),
    _case(
        "track-first-mesh-missing",
        TRACK,
        _rm("out", "meshes", "000000.ply"),
        "{out}/meshes/000000.ply",
    ),
    _case(
        "track-mesh-without-vertices",
        TRACK,
        _mesh(FRAMES[0], lambda m: Mesh(np.zeros((0, 3)), np.zeros((0, 3), np.int64))),
        "{out}/meshes/000000.ply",
        "empty",
    ),
    _case(
        "track-mesh-without-zncc",
        TRACK + " --method full",
        _mesh(FRAMES[1], lambda m: Mesh(m.vertices, m.faces, m.normals)),
        "{out}/meshes/000001.ply",
        "zncc",
    ),
    _case(
        "track-truncated-ply",
        TRACK,
        _truncate("out/meshes/000000.ply", 600),
        "{out}/meshes/000000.ply",
        "PLY",
    ),
    _case(
        "track-garbage-ply",
        TRACK,
        _write("out/meshes/000000.ply", b"\x00\xffgarbage" * 50),
        "{out}/meshes/000000.ply",
        "PLY",
    ),
    _case(
        "track-face-index-out-of-range",
        TRACK,
        _mesh(FRAMES[0], lambda m: Mesh(m.vertices, m.faces + len(m.vertices), m.normals)),
        "{out}/meshes/000000.ply",
        "face index",
    ),
    _case(
        "track-out-holds-other-run",
        TRACK,
        _write("out/track.json", '{"joints": [], "parents": [], "frames": []}'),
        "{out}: already holds track.json",
        "--force",
    ),
    _case("track-fps-zero", TRACK + " --fps 0", _nothing, "--fps 0"),
    _case("track-fps-inf", TRACK + " --fps inf", _nothing, "--fps inf"),
    # OUT where it would break the capture (issue 16, item 2)
    _case(
        "recon-out-in-images",
        "recon {cap} {cap}/images --no-refine --quiet",
        _nothing,
        "{cap}/images: inside the capture's images/",
    ),
    _case(
        "run-out-in-masks",
        "run {cap} {cap}/masks/cam00/runs --quiet",
        _nothing,
        "inside the capture's masks/",
    ),
    _case("recon-out-is-capture", "recon {cap} {cap} --quiet", _nothing, "holds the capture"),
    _case("track-out-holds-capture", "track {cap} {root}", _nothing, "{root}: holds the capture"),
    # a skeleton that does not fit the first mesh (item 4)
    _case(
        "track-skeleton-units-cm",
        TRACK,
        _edit_text("cap/skeleton.json", '"units": "m"', '"units": "cm"'),
        "skeleton.json does not fit the first mesh {out}/meshes/000000.ply",
        '"units"',
    ),
    _case(
        "track-skeleton-5m-away",
        TRACK,
        _shifted_skeleton(5.0),
        "skeleton.json does not fit the first mesh {out}/meshes/000000.ply",
        "0 of 4 joints lie inside it",
    ),
    # files mvcap reads back, hand-edited (item 6)
    _case(
        "eval-track-parent-out-of-range",
        "eval {out} --gt {cap}/ground_truth",
        _track_file(lambda t: t["parents"].__setitem__(2, 99)),
        "{out}/track.json: not a track file (parents.2: 99",
    ),
    _case(
        "eval-track-frame-not-a-number",
        "eval {out} --gt {cap}/ground_truth",
        _track_file(lambda t: t["frames"][1].update(frame="abc")),
        "{out}/track.json: not a track file (frames.1.frame",
    ),
    _case(
        "eval-track-tracker-a-list",
        "eval {out}",
        _track_file(lambda t: t.update(tracker=[1, 2])),
        "{out}/track.json: not a track file (tracker",
    ),
    _case(
        "report-track-parent-out-of-range",
        "report {out}",
        _track_file(lambda t: t["parents"].__setitem__(2, 99)),
        "{out}/track.json: not a track file (parents.2: 99",
    ),
    _case(
        "report-track-frame-not-a-number",
        "report {out}",
        _track_file(lambda t: t["frames"][0].update(frame="abc")),
        "{out}/track.json: not a track file (frames.0.frame",
    ),
    _case(
        "report-eval-tracks-wrong-type",
        "report {out}",
        _eval_file(lambda e: e.update(tracks="x")),
        "{out}/eval.json: not an eval.json of `mvcap eval` (tracks",
    ),
    _case(
        "report-eval-path-leaves-out",
        "report {out}",
        _both(
            _track_file(lambda t: None),
            _eval_file(lambda e: e["tracks"]["track"].update(path="../../etc/passwd")),
        ),
        "{out}/eval.json",
        "not a path inside OUT",
    ),
    _case(
        "report-capture-of-another-run",
        "report {out} --capture {root}/other",
        _both(
            _copy("cap", "other"),
            _edit_text("other/calibration/cameras.txt", "1 PINHOLE 96 72 ", "1 PINHOLE 96 72 1"),
        ),
        "capture {root}/other: its cameras are not those {out}/meshes/000000.ply was made from",
    ),
    _case(
        "report-capture-of-another-take",
        "report {out} --capture {root}/other",
        _both(_copy("cap", "other"), _png("other/images/cam01/000000.png", 96, 72)),
        "capture {root}/other: its images or masks of frame 000000 are not those",
    ),
    _case(
        "recon-voxel-denormal",
        RECON + " --voxel 1e-320 --frames 0",
        _nothing,
        "no frame reconstructed: frame 000000",
        "use a larger voxel",
    ),
    _case(
        "recon-scheduler-ucx",
        RECON + " --scheduler ucx://127.0.0.1:8786",
        _nothing,
        "--scheduler ucx://127.0.0.1:8786: expected tcp://HOST:PORT",
    ),
    _case(
        "recon-scheduler-tls",
        RECON + " --scheduler tls://127.0.0.1:8786",
        _nothing,
        "--scheduler tls://127.0.0.1:8786: expected tcp://HOST:PORT",
    ),
    _case(
        "recon-all-masks-white",
        RECON + " --frames 0",
        _white_masks("000000"),
        "0 of 4 cameras have a silhouette",
        "foreground, no silhouette to carve",
    ),
    # eval, report
    _case("eval-out-not-found", "eval {root}/nowhere", _nothing, "{root}/nowhere"),
    _case("eval-gt-not-a-folder", "eval {out} --gt {root}/nowhere", _nothing, "--gt {root}"),
    _case("eval-unknown-method", "eval {out} --methods icp,magic", _nothing, "--methods"),
    _case(
        "eval-wrong-beyond-zero",
        "eval {out} --wrong-beyond 0",
        _nothing,
        "--wrong-beyond 0",
    ),
    _case(
        "eval-malformed-track",
        "eval {out} --gt {cap}/ground_truth",
        _write("out/track.json", "{not json"),
        "{out}/track.json",
        "invalid JSON",
    ),
    _case(
        "eval-malformed-ground-truth",
        "eval {out} --gt {cap}/ground_truth",
        _write("cap/ground_truth/scene.json", "[1, 2"),
        "{cap}/ground_truth/scene.json",
    ),
    _case("report-out-not-found", "report {root}/nowhere", _nothing, "{root}/nowhere"),
    _case("report-frames-zero", "report {out} --frames 0", _nothing, "--frames 0"),
    # ingest, import-opencv, import-middlebury, synth
    _case("ingest-capture-not-found", "ingest {root}/nowhere", _nothing, "{root}/nowhere"),
    _case("ingest-stride-zero", "ingest {cap} --stride 0", _nothing, "--stride"),
    _case("ingest-bad-offsets", "ingest {cap} --offsets cam00:three", _nothing, "--offsets"),
    _case(
        "ingest-stride-not-a-number",
        "ingest {cap} --stride two",
        _nothing,
        "argument --stride: invalid int value: 'two'",
        code=2,
    ),
    _case(
        "import-opencv-source-not-found",
        "import-opencv {root}/nowhere {root}/new",
        _nothing,
        "{root}/nowhere",
    ),
    _case(
        "import-opencv-bad-pattern",
        "import-opencv {root}/src {root}/new --calibration {{camera}}.xml",
        _opencv_source,
        "--calibration",
    ),
    _case(
        "import-opencv-pattern-leaves-source",
        "import-opencv {root}/src {root}/new --calibration ../{{cam}}.xml",
        _opencv_source,
        "--calibration",
        "inside",
    ),
    _case(
        "import-opencv-nan-in-xml",
        "import-opencv {root}/src {root}/new",
        _both(
            _opencv_source,
            _edit_text("src/cam0/config.xml", "3000.", ".Nan"),
        ),
        "{root}/src/cam0/config.xml",
        "NaN",
    ),
    _case(
        "import-middlebury-no-par",
        "import-middlebury {root}/ring {root}/new",
        _ring(None),
        "{root}/ring",
        "_par.txt",
    ),
    _case(
        "import-middlebury-garbage-par",
        "import-middlebury {root}/ring {root}/new",
        _ring("1\nv0.png 1 2 3\n"),
        "{root}/ring/v_par.txt",
    ),
    _case(
        "import-middlebury-out-not-empty",
        "import-middlebury {root}/ring {out}",
        _ring("1\nv0.png" + " 1 0 0 0 1 0 0 0 1" * 2 + " 0 0 1\n"),
        "{out}: directory is not empty",
        "--force",
    ),
    _case("synth-out-not-empty", "synth paper-cg {cap}", _nothing, "{cap}: directory is not empty"),
    _case("synth-tiny-resolution", "synth paper-cg {root}/new --resolution 8x8", _nothing, "8x8"),
    _case("synth-one-camera", "synth paper-cg {root}/new --cameras 1", _nothing, "--cameras 1"),
    _case(
        "synth-frames-backwards",
        "synth paper-cg {root}/new --frames 3::-1",
        _nothing,
        "--frames '3::-1': step must be positive",
    ),
    # a damaged stretch in one camera's video (item 1)
    _case(
        "ingest-mjpg-avi-damaged",
        "ingest {cap}",
        _videos("MJPG", ".avi", "cam02"),
        "{cap}/videos/cam02.avi: camera 'cam02'",
        "damaged",
        "--stop",
    ),
    _case(
        "ingest-mpeg4-mp4-damaged",
        "ingest {cap}",
        _videos("mp4v", ".mp4", "cam01"),
        "{cap}/videos/cam01.mp4: camera 'cam01'",
        "do not decode",
        "--stop",
    ),
    _case(
        "unknown-scene",
        "synth paper-xx {root}/new",
        _nothing,
        "argument SCENE: invalid choice: 'paper-xx'",
        code=2,
    ),
    # skeleton, eval --keypoints (their happy paths: tests/data_tools/test_skeleton_command.py)
    _case("skeleton-exists", "skeleton {cap}", _nothing, SKELETON + ": exists (--force replaces"),
    _case(
        "skeleton-frame-unknown",
        "skeleton {cap} --frame 000099 --force",
        _nothing,
        "--frame '000099': not a frame of {cap} (000000..000001)",
    ),
    _case(
        "skeleton-exclude-unknown",
        "skeleton {cap} --exclude cam00,cam09 --force",
        _nothing,
        "--exclude cam09: no such camera",
    ),
    _case(
        "skeleton-exclude-all-but-one",
        "skeleton {cap} --exclude cam00,cam01,cam02 --force",
        _nothing,
        "--exclude leaves 1 camera: the fit needs two",
    ),
    _case(
        "skeleton-no-masks",
        "skeleton {cap} --method hull --force",
        _rm("cap", "masks"),
        "the skeleton fit needs masks/ (run `mvcap ingest` first)",
    ),
    _case(
        "skeleton-template-not-found",
        "skeleton {cap} --method hull --template {root}/nowhere.json --force",
        _nothing,
        "{root}/nowhere.json: file not found",
    ),
    _case(
        "skeleton-template-broken",
        "skeleton {cap} --method hull --template {cap}/calibration/cameras.txt --force",
        _nothing,
        "{cap}/calibration/cameras.txt",
    ),
    _case("skeleton-up-unknown", "skeleton {cap} --up +w --force", _nothing, "up '+w'"),
    _case(
        "eval-keypoints-nothing-held-out",
        "eval {out} --keypoints --capture {cap}",
        _track_file(lambda t: None),
        "{out}: no camera was held out (mvcap run --exclude CAM, or mvcap skeleton --exclude CAM",
    ),
    _case(
        "eval-keypoints-unknown-camera",
        "eval {out} --keypoints cam09 --capture {cap}",
        _track_file(lambda t: None),
        "--keypoints cam09: no such camera in {cap}",
    ),
    _case(
        "eval-keypoints-no-track",
        "eval {out} --keypoints cam01 --capture {cap}",
        _nothing,
        "{out}/track.json",
    ),
]


def test_the_table_is_large_and_ids_are_unique():
    assert len(CASES) >= 25
    assert len({case.id for case in CASES}) == len(CASES)


# ---------------------------------------------------------------------------- the check
def _tree_hashes(root: Path) -> dict[str, str]:
    return {
        str(path.relative_to(root)): hashlib.sha256(path.read_bytes()).hexdigest()
        for path in sorted(root.rglob("*"))
        if path.is_file()
    }


@pytest.mark.parametrize("case", CASES, ids=[case.id for case in CASES])
def test_bad_input(case: Case, base: Path, tmp_path: Path, capfd):
    root = tmp_path / "root"
    shutil.copytree(base, root)
    case.mutate(root)
    names = {"cap": root / "cap", "out": root / "out", "root": root}
    before = _tree_hashes(root)
    capfd.readouterr()
    argv = [part.format(**names) for part in case.argv]
    try:
        code = main(argv)
    except SystemExit as exc:  # argparse's usage errors
        code = exc.code
    err = capfd.readouterr().err
    lines = err.strip().splitlines()
    assert code == case.code, err
    assert "Traceback" not in err and "internal error" not in err, err
    if case.code == 2:  # argparse prints its usage, then the one error line
        lines = [line for line in lines if not line.startswith(("usage:", " "))]
    assert len(lines) == 1, err
    assert lines[0].startswith(f"mvcap {argv[0]}: error: "), err
    for expected in case.expect:
        assert expected.format(**names) in lines[0], err
    assert _tree_hashes(root) == before


# ---------------------------------------------------------------------------- needing a process
def _address_space(limit: int):
    return lambda: resource.setrlimit(resource.RLIMIT_AS, (limit, limit))


def test_a_voxel_too_fine_for_the_memory_is_refused_before_allocating(base, tmp_path):
    """Under an address-space limit (``ulimit -v``) of 1.5 GB above what the interpreter and
    its libraries take, a 2 mm voxel on this capture (about 80 million voxels, 8 GB with the
    refinement) is refused in one line before the grid is allocated, not a MemoryError."""
    import psutil

    limit = psutil.Process().memory_info().vms + 1_500_000_000
    argv = ["recon", base / "cap", tmp_path / "out", "--voxel", "0.002", "--frames", "0"]
    result = subprocess.run(
        [sys.executable, "-m", "data_tools.cli", *map(str, argv), "--quiet"],
        capture_output=True,
        text=True,
        timeout=300,
        preexec_fn=_address_space(limit),
    )
    lines = result.stderr.strip().splitlines()
    assert result.returncode == 1 and len(lines) == 1, result.stderr
    assert "no frame reconstructed: frame 000000: a 0.2 cm voxel needs" in lines[0]
    assert "that fit in the memory there is: use a larger voxel" in lines[0]
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize("command", ["synth paper-cg .", "import-middlebury {ring} ."])
def test_the_current_directory_as_out_is_one_line(command, tmp_path, monkeypatch, capfd):
    """OUT is replaced as a whole once complete, which the shell's own folder cannot be."""
    _ring("1\nv0.png" + " 1 0 0 0 1 0 0 0 1" * 2 + " 0 0 1\n")(tmp_path)
    empty = tmp_path / "here"
    empty.mkdir()
    monkeypatch.chdir(empty)
    assert main(command.format(ring=tmp_path / "ring").split()) == 1
    lines = capfd.readouterr().err.strip().splitlines()
    assert len(lines) == 1 and ".: holds the current directory" in lines[0], lines
    assert list(empty.iterdir()) == [] and sorted(p.name for p in tmp_path.iterdir()) == [
        "here",
        "ring",
    ]


# ---------------------------------------------------------------------------- safety
PACKAGES = ("checks", "recon", "tracking", "data_tools", "bench")
UNSAFE = (
    "import pickle",
    "pickle.load",
    "allow_pickle=True",
    "yaml.unsafe_load",
    "yaml.full_load",
    "yaml.Loader",
    "yaml.FullLoader",
    "yaml.UnsafeLoader",
    "marshal",
    "shelve",
)
YAML_LOAD = re.compile(r"yaml\.load\((?![^)]*Loader=)")  # the default loader builds objects


def _sources() -> list[Path]:
    repo = Path(__file__).resolve().parents[1]
    return [path for package in PACKAGES for path in sorted((repo / package).rglob("*.py"))]


def test_no_unpickling_or_eval_on_user_data():
    sources = _sources()
    assert len(sources) > 50
    for path in sources:
        text = path.read_text()
        for pattern in UNSAFE:
            assert pattern not in text, f"{path}: {pattern}"
        assert not YAML_LOAD.search(text), f"{path}: yaml.load without a safe Loader"
        for call in ("eval(", "exec("):
            assert f" {call}" not in text and f"({call}" not in text, f"{path}: {call}"


def test_every_np_load_refuses_pickles():
    calls = [
        (path, line)
        for path in _sources()
        for line in path.read_text().splitlines()
        if "np.load(" in line or "numpy.load(" in line
    ]
    assert calls, "the visibility reader loads with np.load"
    for path, line in calls:
        assert "allow_pickle=False" in line, f"{path}: {line.strip()}"
