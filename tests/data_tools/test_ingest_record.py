"""`mvcap ingest` records how it made each frame (CAP/ingest/<frame>.json) and a rerun keeps only
what it would make the same way (issue 27, item 2): offsets, threshold, mask method, a replaced
video, another range; files it did not write are refused; an interrupted ingest leaves a capture
that loads and resumes to the same bytes."""

from __future__ import annotations

import shutil

import cv2
import numpy as np

from data_tools.capture.load import load_capture
from data_tools.capture.summary import capture_summary
from data_tools.cli import main
from data_tools.files.jsonio import read_json

SIZE = (96, 72)


def _files(root) -> dict[str, bytes]:
    return {
        str(p.relative_to(root)): p.read_bytes()
        for kind in ("images", "masks")
        for p in sorted((root / kind).rglob("*.png"))
    }


def _fresh(take, tmp_path, *argv) -> dict[str, bytes]:
    """The images and masks a first ingest with ``argv`` makes of a copy of the take."""
    copy = tmp_path / f"fresh{len(list(tmp_path.iterdir()))}"
    shutil.copytree(take, copy, ignore=shutil.ignore_patterns("images", "masks", "ingest"))
    assert main(["ingest", str(copy), "--quiet", *argv]) == 0
    return _files(copy)


def _ingest(capsys, *argv) -> str:
    capsys.readouterr()
    assert main(["ingest", *map(str, argv)]) == 0
    return capsys.readouterr().out


def test_a_camera_named_twice_in_offsets_is_refused(take, capsys):
    assert main(["ingest", str(take), "--stop", "1", "--offsets", "cam01=1,cam01=2"]) == 1
    (line,) = capsys.readouterr().err.strip().splitlines()
    assert "camera 'cam01' is named twice" in line
    assert not (take / "images").exists() and not (take / "capture.json").exists()


def test_a_rerun_without_the_offset_does_not_keep_the_shifted_camera(take, tmp_path, capsys):
    """The issue's probe: cam01 ingested 2 frames late, then again without offsets."""
    _ingest(capsys, take, "--stop", "2", "--offsets", "cam01=2")
    said = _ingest(capsys, take, "--stop", "2")
    assert "ingest: 2 frames written, 0 already there" in said
    assert "cameras.cam01.offset: 2 before, 0 now" in said
    assert _files(take) == _fresh(take, tmp_path, "--stop", "2")
    record = read_json(take / "ingest" / "000001.json")
    assert record["made"]["cameras"]["cam01"]["offset"] == 0
    assert record["made"]["cameras"]["cam01"]["video_frame"] == 1


def test_masks_of_another_threshold_or_method_are_made_again(take, tmp_path, capsys, monkeypatch):
    _ingest(capsys, take, "--stop", "2", "--threshold", "60")
    said = _ingest(capsys, take, "--stop", "2")
    assert "masks.options.threshold: 60 before, 5 now" in said
    assert _files(take) == _fresh(take, tmp_path, "--stop", "2")
    # A person segmenter that finds a box (MediaPipe itself is tested in test_skeleton_command).
    monkeypatch.setattr("data_tools.ingest.frames.segmenter", lambda: None)
    box = np.zeros(SIZE[::-1], bool)
    box[10:30, 10:30] = True
    monkeypatch.setattr("data_tools.ingest.frames.person_mask", lambda image, options: box)
    said = _ingest(capsys, take, "--stop", "2", "--masks", "segmentation", "--no-consistency")
    assert "masks.method: 'background' before, 'segmentation' now" in said
    masks = [cv2.imread(str(p), cv2.IMREAD_GRAYSCALE) for p in (take / "masks").rglob("*.png")]
    assert len(masks) == 4 and all(np.array_equal(m > 127, box) for m in masks)
    said = _ingest(capsys, take, "--stop", "2")
    assert "masks.method: 'segmentation' before, 'background' now" in said
    assert _files(take) == _fresh(take, tmp_path, "--stop", "2")


def test_a_replaced_video_remakes_its_frames(take, take_video, tmp_path, capsys):
    _ingest(capsys, take, "--stop", "3")
    take_video(take / "videos" / "cam00.avi", 7, 5)  # another room: other pictures
    said = _ingest(capsys, take, "--stop", "3")
    assert "3 frames written" in said and "cameras.cam00.video: sha256 " in said
    assert _files(take) == _fresh(take, tmp_path, "--stop", "3")


def test_frames_keep_the_record_of_the_range_they_were_made_with(take, tmp_path, capsys):
    """The plate is aligned on the frames ingested, so another range may make a frame's mask
    otherwise: what the range changed is made again, the frames outside it keep theirs."""
    _ingest(capsys, take, "--stop", "3")
    _ingest(capsys, take, "--start", "2", "--stop", "6")
    later = _fresh(take, tmp_path, "--start", "2", "--stop", "6")
    first = _fresh(take, tmp_path, "--stop", "3")
    now = _files(take)
    for name, data in now.items():
        frame = int(name[-10:-4])
        assert data == (later[name] if frame >= 2 else first[name]), name
    records = {p.stem: read_json(p) for p in (take / "ingest").glob("*.json")}
    assert sorted(records) == [f"{f:06d}" for f in range(6)]
    shifts = {f: r["made"]["cameras"]["cam00"]["plate_shift"] for f, r in records.items()}
    assert shifts["000000"] == shifts["000001"] and shifts["000002"] == shifts["000005"]


def test_files_ingest_did_not_write_are_refused_unless_forced(take, tmp_path, capsys):
    _ingest(capsys, take, "--stop", "2")
    mask = take / "masks" / "cam01" / "000001.png"
    edited = np.zeros(SIZE[::-1], np.uint8)
    cv2.imwrite(str(mask), edited)
    before = _files(take)
    for argv in (["--stop", "2"], ["--stop", "2", "--threshold", "7"]):
        assert main(["ingest", str(take), *argv]) == 1
        (line,) = capsys.readouterr().err.strip().splitlines()
        assert f"{mask}: not written by `mvcap ingest`" in line and "--force" in line
        assert _files(take) == before
    shutil.rmtree(take / "ingest")  # an older mvcap's capture: no records at all
    assert main(["ingest", str(take), "--stop", "2"]) == 1
    assert "(8 such files)" in capsys.readouterr().err
    _ingest(capsys, take, "--stop", "2", "--force")
    assert _files(take) == _fresh(take, tmp_path, "--stop", "2")


def test_an_interrupted_ingest_leaves_a_capture_that_loads_and_resumes(
    take, tmp_path, capsys, monkeypatch
):
    """Stopped inside a frame (as a kill would): with no frame finished the capture refuses in
    one line that says why; stopped after cam00's image of frame 1 it loads with frame 0 alone
    and says why; the rerun makes frames 1-3 and ends with the bytes of one ingest."""
    import data_tools.ingest.frames as frames

    write = frames.write_image
    calls, stop_at = [], [2]  # first in frame 0, at cam00's mask

    def stopping(path, image, **kwargs):
        calls.append(path)
        if len(calls) == stop_at[0]:
            raise KeyboardInterrupt
        write(path, image, **kwargs)

    monkeypatch.setattr(frames, "write_image", stopping)
    assert main(["ingest", str(take), "--stop", "1", "--quiet"]) == 130
    capsys.readouterr()
    assert main(["info", str(take)]) == 1
    assert "1 frame(s) left out, which `mvcap ingest` has not finished" in capsys.readouterr().err
    calls.clear()
    stop_at[0] = 6  # frame 0 made again, then in frame 1 at cam00's mask
    assert main(["ingest", str(take), "--stop", "4", "--quiet"]) == 130
    monkeypatch.setattr(frames, "write_image", write)
    assert (take / "images" / "cam00" / "000001.png").exists()
    capture = load_capture(take)
    assert capture.frames == ("000000",) and capture.pending == ("000001",)
    assert "1 frame(s) `mvcap ingest` has not finished (000001)" in capture_summary(capture)
    said = _ingest(capsys, take, "--stop", "4")
    assert "3 frames written, 1 already there" in said
    assert "1 of them made again: an interrupted ingest left them half-written" in said
    assert load_capture(take).frames == tuple(f"{f:06d}" for f in range(4))
    assert _files(take) == _fresh(take, tmp_path, "--stop", "4")
    assert sorted(p.name for p in (take / "ingest").iterdir()) == [
        f"{f:06d}.json" for f in range(4)
    ]


def test_ingest_names_the_masks_with_no_foreground(take, take_video, capsys):
    """A frame where the subject has left cam01's view (the friction of pose2sim-demo's
    cam03, frame 42, that only the run's summary reported)."""
    take_video(take / "videos" / "cam01.avi", 7, 1, subject=False)
    said = _ingest(capsys, take, "--stop", "2", "--no-consistency")
    assert "ingest: 2 mask(s) with no foreground" in said
    assert "cam01 000000, cam01 000001" in said


def test_a_second_ingest_of_the_same_capture_waits_its_turn(take, capsys):
    from data_tools.files.lock import held

    with held(take, "busy"):
        assert main(["ingest", str(take), "--stop", "1"]) == 1
    assert "another `mvcap ingest` is writing here" in capsys.readouterr().err
    assert not (take / "images").exists()
