"""mvcap import-opencv and ingest: real video, synchronisation offsets, masks with ground truth."""

import shutil

import cv2
import numpy as np
import pytest

from data_tools.capture.load import load_capture
from data_tools.capture.summary import capture_summary
from data_tools.cli import main
from data_tools.errors import CaptureError
from data_tools.ingest.background import align_background, background_from_frames
from data_tools.ingest.masks import foreground_mask
from data_tools.ingest.sources import CameraSource, check_in_step
from data_tools.ingest.video import read_frames, video_info
from data_tools.synth.body import Pose
from data_tools.synth.cameras import look_at
from data_tools.synth.composite import composite
from data_tools.synth.humanoid import make_humanoid
from data_tools.synth.render import BodyRenderer
from recon.calibration import read_colmap, write_colmap_text
from recon.metrics import reprojection_iou
from recon.visual_hull import visual_hull

SIZE = (160, 120)


def _square_video(path, n_frames, lead, noise=1.5):
    """Frame k shows a bright square whose position encodes k - lead (none for lead > k), on
    a grey room with ``noise`` (grey levels), through the same lossy codec as a real camera."""
    rng = np.random.default_rng(n_frames)
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"MJPG"), 25, SIZE)
    for k in range(n_frames):
        frame = np.clip(rng.normal(90, noise, (SIZE[1], SIZE[0], 3)), 0, 255).astype(np.uint8)
        n = k - lead
        if n >= 0:
            cv2.rectangle(frame, (10 + 12 * n, 40), (30 + 12 * n, 70), (250, 240, 30), -1)
        writer.write(frame)
    writer.release()


@pytest.fixture
def square_capture(tmp_path):
    """Two cameras; cam01's video starts 2 frames late (its frame k+2 is cam00's frame k)."""
    root = tmp_path / "cap"
    (root / "videos").mkdir(parents=True)
    (root / "background").mkdir()
    K = np.array([[100.0, 0, 79.5], [0, 100, 59.5], [0, 0, 1]])
    cams = [look_at(f"cam0{i}", [3 * i - 1.5, -3, 1], [0, 0, 1], K, *SIZE) for i in range(2)]
    write_colmap_text(cams, root / "calibration")
    for cam, lead in zip(cams, (0, 2)):
        _square_video(root / "videos" / f"{cam.name}.avi", 8 + lead, lead)
        _square_video(root / "background" / f"{cam.name}.avi", 10, 99)  # the empty room
    return root


def _square_column(mask):
    """The frame number the square's centre encodes."""
    return (np.nonzero(mask)[1].mean() - 20) / 12


def test_offsets_synchronise_cameras_and_masks_find_the_subject(square_capture, capsys):
    assert main(["ingest", str(square_capture), "--offsets", "cam01=2", "--stride", "2"]) == 0
    cap = load_capture(square_capture)
    assert cap.frames == ("000000", "000002", "000004", "000006")
    assert cap.declared_fps == 25.0  # the container's rate; --stride spaces the frame numbers
    assert "frames every 2 numbers: 12.5 per second" in capture_summary(cap)
    for frame in cap.frames:
        for cam in cap.camera_names:
            assert _square_column(cap.mask(cam, frame)) == pytest.approx(int(frame), abs=0.2)
    # A second run keeps everything; nothing is rewritten.
    before = {p: p.stat().st_mtime_ns for p in square_capture.rglob("*.png")}
    assert main(["ingest", str(square_capture), "--offsets", "cam01=2", "--stride", "2"]) == 0
    assert "ingest: 0 frames written, 4 already there" in capsys.readouterr().out
    assert before == {p: p.stat().st_mtime_ns for p in square_capture.rglob("*.png")}


def test_without_offsets_the_late_camera_is_out_of_step(square_capture):
    assert main(["ingest", str(square_capture), "--quiet"]) == 0
    cap = load_capture(square_capture)
    assert cap.frames[-1] == "000007"  # the shorter video bounds the capture
    assert _square_column(cap.mask("cam01", "000004")) == pytest.approx(2, abs=0.2)


def _small_plate(root):
    (root / "background" / "cam00.avi").unlink()
    cv2.imwrite(str(root / "background" / "cam00.png"), np.zeros((5, 5, 3), np.uint8))


@pytest.mark.parametrize(
    "change, message",
    [
        (lambda root: (root / "videos" / "cam01.avi").unlink(), "no video for calibrated camera"),
        (lambda root: (root / "background" / "cam00.avi").unlink(), "no background/cam00.png"),
        (_small_plate, "background/cam00.png: background is 5x5 but camera 'cam00' is 160x120"),
        (
            lambda root: (root / "videos" / "cam00.avi").write_bytes(b"not a video"),
            "videos/cam00.avi: not a video OpenCV can decode",
        ),
    ],
)
def test_ingest_bad_input(square_capture, capsys, change, message):
    change(square_capture)
    assert main(["ingest", str(square_capture), "--quiet"]) == 1
    err = capsys.readouterr().err
    assert message in err and len(err.strip().splitlines()) == 1, err


def test_offsets_naming_unknown_cameras_are_refused(square_capture, capsys):
    assert main(["ingest", str(square_capture), "--offsets", "cam7=1"]) == 1
    assert "--offsets names unknown cameras: cam7" in capsys.readouterr().err


def _damage(path, size=20_000):
    """Overwrite ``size`` bytes in the middle of ``path`` with zeros, as a bad block would."""
    data = bytearray(path.read_bytes())
    middle = len(data) // 2
    data[middle : middle + size] = bytes(size)
    path.write_bytes(bytes(data))


def test_a_damaged_stretch_of_one_video_is_refused_not_shifted(square_capture, capsys):
    """20 kB of one camera's MJPG take destroyed: OpenCV decodes past the damage with the later
    frames moved up (the hazard); ingest refuses in one line naming the camera and the frame
    before anything is written, and ingests in step up to the --stop it suggests (item 1)."""
    for name in ("cam00", "cam01"):  # 12 frames of about 15 kB
        _square_video(square_capture / "videos" / f"{name}.avi", 12, 0, noise=12)
        _square_video(square_capture / "background" / f"{name}.avi", 10, 99, noise=12)
    video = square_capture / "videos" / "cam00.avi"
    _damage(video)
    decoded = [image for _, image in read_frames(video, range(video_info(video).n_frames))]
    assert len(decoded) < 12  # frames are lost, and the last one decoded shows frame 11:
    square = (decoded[-1][..., 0] < 100) & (decoded[-1][..., 2] > 200)
    assert _square_column(square) == pytest.approx(11, abs=0.2)
    assert main(["ingest", str(square_capture), "--quiet"]) == 1
    (line,) = capsys.readouterr().err.strip().splitlines()
    assert line.startswith(f"mvcap ingest: error: {video}: camera 'cam00': video frame(s) ")
    assert "damaged (not where the AVI index puts them)" in line
    assert not (square_capture / "images").exists()
    stop = int(line.rsplit("--stop ", 1)[1])
    assert 3 < stop < len(decoded)
    assert main(["ingest", str(square_capture), "--stop", str(stop), "--quiet"]) == 0
    cap = load_capture(square_capture)
    assert len(cap.frames) == stop
    for frame in cap.frames:
        for cam in cap.camera_names:
            assert _square_column(cap.mask(cam, frame)) == pytest.approx(int(frame), abs=0.2)


def test_h264_video_damaged_in_the_middle_is_refused(shared_data, tmp_path):
    """A real H.264 take (pose2sim, 100 frames) with 20 kB destroyed mid-file decodes only up
    to the damage; set beside an intact camera it is refused, naming the frame to stop at.
    (OpenCV's build here cannot encode H.264, hence the recorded file.)"""
    videos = tmp_path / "videos"
    videos.mkdir()
    for name in ("cam01", "cam02"):
        shutil.copy(
            shared_data / "pose2sim-demo" / "videos" / f"{name}.mp4", videos / f"{name}.mp4"
        )
    intact = [CameraSource(n, video_info(videos / f"{n}.mp4"), None) for n in ("cam01", "cam02")]
    check_in_step(intact, None)
    _damage(videos / "cam01.mp4")
    damaged = [CameraSource("cam01", video_info(videos / "cam01.mp4"), None), intact[1]]
    n = damaged[0].video.n_frames
    assert 0 < n < 100
    with pytest.raises(
        CaptureError, match=rf"camera 'cam01': {100 - n} of the 100 frames .* --stop {n}$"
    ):
        check_in_step(damaged, None)
    check_in_step(damaged, n)  # the frames before the damage are in step


def test_masks_against_ground_truth_on_real_room_frames(shared_data, tmp_path):
    """A rendered person and its shadow pasted into the uu recording's empty room."""
    root = tmp_path / "uu"
    assert (
        main(
            [
                "import-opencv",
                str(shared_data / "uu-4cam-seated"),
                str(root),
                "--calibration",
                "alt_calib_AIsvb/{cam}_config.xml",
            ]
        )
        == 0
    )
    cam = read_colmap(root / "calibration")[1]
    path = root / "background" / f"{cam.name}.avi"
    frames = np.stack([f for _, f in read_frames(path, range(0, video_info(path).n_frames, 2))])
    train, test = frames[: len(frames) // 2], frames[len(frames) // 2 :]
    background, _ = align_background(background_from_frames(train), test[::4])
    scene = make_humanoid(resolution=(64, 48))
    renderer = BodyRenderer(scene.body)
    for t in (0, 8):
        pose = Pose(scene.poses[t].root + [0.45, 0.1, 0.0], scene.poses[t].rotations)
        image, truth = composite(renderer, pose, cam, test[t], rng=np.random.default_rng(t))
        mask = foreground_mask(image, background)
        assert (mask & truth).sum() / (mask | truth).sum() > 0.95


def test_real_video_ingest(shared_data, tmp_path):
    root = tmp_path / "uu"
    assert (
        main(
            [
                "import-opencv",
                str(shared_data / "uu-4cam-seated"),
                str(root),
                "--calibration",
                "alt_calib_AIsvb/{cam}_config.xml",
                "--link",
            ]
        )
        == 0
    )
    assert main(["ingest", str(root), "--start", "200", "--stop", "201", "--quiet"]) == 0
    cap = load_capture(root)
    assert cap.frames == ("000200",) and cap.calibration_source == "colmap"
    assert cap.fps == pytest.approx(50.0)  # the recordings' container rate
    assert all(c.is_distorted for c in cap.cameras)
    masks = [cap.mask(cam, "000200") for cam in cap.camera_names]
    assert all(0.01 < m.mean() < 0.12 for m in masks)  # a seated person and a chair, not the room
    hull = visual_hull(list(cap.cameras), masks)
    iou = reprojection_iou(hull.mesh, list(cap.cameras), masks)
    assert iou.min() >= 0.85, iou
    # Four cameras looking down cannot carve below the feet: measure above the floor (z = 0,
    # the board's plane), as ../shared/data/README.md does (0.60 x 0.84 x 1.41 m).
    above = hull.mesh.vertices[hull.mesh.vertices[:, 2] >= 0]
    np.testing.assert_allclose(above.max(axis=0) - above.min(axis=0), [0.60, 0.84, 1.41], atol=0.1)
    shutil.rmtree(root / "images")
    assert main(["info", str(root)]) == 1  # no frames any more: info says so, no traceback
