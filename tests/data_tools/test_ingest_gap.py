"""A take video whose timestamps show frames missing is refused by `mvcap ingest`, before
anything is written, and ingested up to the --stop the refusal suggests.

The videos are Matroska (OpenCV's MJPG writer), where every frame carries its own timestamp:
the one with the gap has the timestamps of its frames from frame 5 on moved two frames later,
as a stretch the decoder skipped leaves them (the decoder numbers the frames it reads
consecutively; only their timestamps show the loss)."""

import struct
import zlib

import cv2
import numpy as np

from data_tools.cli import main
from data_tools.ingest.video import video_info
from data_tools.synth.cameras import look_at
from recon.calibration import write_colmap_text

SIZE = (64, 48)
FRAME_MS = 40  # 25 frames per second
SEGMENT, CLUSTER, SIMPLE_BLOCK, CRC = 0x18538067, 0x1F43B675, 0xA3, 0xBF


def _vint(data, at: int, marker: bool) -> tuple[int, int]:
    """An EBML variable-length integer at ``at`` (with its length marker for element ids)
    and the offset after it."""
    length = 1
    while not data[at] & (0x80 >> (length - 1)):
        length += 1
    value = data[at] if marker else data[at] & ((0x80 >> (length - 1)) - 1)
    for byte in data[at + 1 : at + length]:
        value = (value << 8) | byte
    return value, at + length


def _elements(data, start: int, end: int):
    """``(id, payload start, payload size)`` of the EBML elements between two offsets."""
    while start < end:
        element, at = _vint(data, start, marker=True)
        size, at = _vint(data, at, marker=False)
        yield element, at, size
        start = at + size


def _delay_from(path, first: int, lost: int) -> None:
    """Move the timestamps of frames ``first`` on by ``lost`` frames, in place (a block's
    timestamp is 16 bits relative to its cluster's), the clusters' CRC-32 made right."""
    data = bytearray(path.read_bytes())
    frame = 0
    for element, at, size in _elements(data, 0, len(data)):
        for cluster, c_at, c_size in _elements(data, at, at + size) if element == SEGMENT else ():
            if cluster != CLUSTER:
                continue
            children = list(_elements(data, c_at, c_at + c_size))
            for _, b_at, _ in (c for c in children if c[0] == SIMPLE_BLOCK):
                _, stamp_at = _vint(data, b_at, marker=False)  # the track number
                if frame >= first:
                    (stamp,) = struct.unpack_from(">h", data, stamp_at)
                    struct.pack_into(">h", data, stamp_at, stamp + lost * FRAME_MS)
                frame += 1
            for _, crc_at, crc_size in (c for c in children if c[0] == CRC):
                rest = bytes(data[crc_at + crc_size : c_at + c_size])
                struct.pack_into("<I", data, crc_at, zlib.crc32(rest))
    path.write_bytes(bytes(data))


def _room(rng) -> np.ndarray:
    return np.clip(rng.normal(90, 1.5, (SIZE[1], SIZE[0], 3)), 0, 255).astype(np.uint8)


def _video(path, n_frames: int) -> None:
    """A square crossing a grey room, one step per frame."""
    rng = np.random.default_rng(0)
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"MJPG"), 25, SIZE)
    for k in range(n_frames):
        frame = _room(rng)
        cv2.rectangle(frame, (4 + 4 * k, 15), (16 + 4 * k, 30), (250, 240, 30), -1)
        writer.write(frame)
    writer.release()


def test_a_video_whose_timestamps_show_lost_frames_is_refused(tmp_path, capsys):
    root = tmp_path / "cap"
    for folder in ("videos", "background"):
        (root / folder).mkdir(parents=True)
    K = np.array([[60.0, 0, 31.5], [0, 60, 23.5], [0, 0, 1]])
    cams = [look_at(f"cam0{i}", [3 * i - 1.5, -3, 1], [0, 0, 1], K, *SIZE) for i in range(2)]
    write_colmap_text(cams, root / "calibration")
    for cam in cams:
        _video(root / "videos" / f"{cam.name}.mkv", 10)
        cv2.imwrite(str(root / "background" / f"{cam.name}.png"), _room(np.random.default_rng(1)))
    video = root / "videos" / "cam00.mkv"
    _delay_from(video, 5, 2)
    info = video_info(video)
    assert (info.n_frames, info.declared) == (10, 10)  # every frame decodes, as listed
    assert main(["ingest", str(root), "--quiet"]) == 1
    (line,) = capsys.readouterr().err.strip().splitlines()
    assert line.startswith(f"mvcap ingest: error: {video}: camera 'cam00': ")
    assert "2 frame(s) are missing before video frame 5" in line
    assert not (root / "images").exists() and not (root / "masks").exists()
    stop = int(line.rsplit("--stop ", 1)[1])
    assert 0 < stop <= 5  # no frame after the loss
    assert main(["ingest", str(root), "--stop", str(stop), "--quiet"]) == 0
    assert sorted(p.stem for p in (root / "images" / "cam00").iterdir()) == [
        f"{f:06d}" for f in range(stop)
    ]
