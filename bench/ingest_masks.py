"""Background subtraction against ground truth: mvcap's shadow-aware model and OpenCV's methods.

A rendered humanoid and its cast shadow are pasted into real frames of the uu recording's empty
room (its background videos: real noise, compression and light). The first half of each
background video trains the methods, the composites use the second half, shifted by a random
sub-pixel amount as when a camera is nudged between the background and the take (mvcap aligns
its plate, the OpenCV methods cannot). IoU against the true masks, per method, with the body in
its own colours and camouflaged (60% room colour). With the pose extra, also the masks
`mvcap ingest --masks segmentation` makes without any plate.

    .venv/bin/python -m bench ingest_masks
"""

from __future__ import annotations

import time
from pathlib import Path

import cv2
import numpy as np

from bench.common import save
from data_tools.detect.mediapipe_models import mediapipe_available
from data_tools.ingest.background import align_background, background_from_frames
from data_tools.ingest.import_opencv import ImportOptions, import_opencv
from data_tools.ingest.masks import clean_mask, foreground_mask
from data_tools.ingest.segmentation import person_mask
from data_tools.ingest.video import read_frames, video_info
from data_tools.synth.body import Pose
from data_tools.synth.composite import composite
from data_tools.synth.humanoid import make_humanoid
from data_tools.synth.render import BodyRenderer
from recon.calibration import read_colmap

UU = Path(__file__).resolve().parents[2] / "shared" / "data" / "uu-4cam-seated"
PLACE = np.array([0.45, 0.1, 0.0])  # where the subject of the recording sits, metres
POSES = (0, 4, 8, 12, 17)


def _opencv_methods():
    bgsegm = cv2.bgsegm
    return {
        "MOG2": lambda: cv2.createBackgroundSubtractorMOG2(detectShadows=True),
        "KNN": lambda: cv2.createBackgroundSubtractorKNN(detectShadows=True),
        "bgsegm.MOG": bgsegm.createBackgroundSubtractorMOG,
        "bgsegm.GSOC": bgsegm.createBackgroundSubtractorGSOC,
        "bgsegm.CNT": bgsegm.createBackgroundSubtractorCNT,
        "bgsegm.LSBP": bgsegm.createBackgroundSubtractorLSBP,
    }


def main(argv: list[str]) -> None:
    tmp = Path("out/bench/uu-capture")
    if not (tmp / "calibration").is_dir():
        import_opencv(UU, tmp, ImportOptions(calibration="alt_calib_AIsvb/{cam}_config.xml"))
    cameras = read_colmap(tmp / "calibration")
    scene = make_humanoid(resolution=(64, 48))
    renderer = BodyRenderer(scene.body)
    poses = [Pose(scene.poses[t].root + PLACE, scene.poses[t].rotations) for t in POSES]
    scores: dict = {}
    seconds: dict = {}
    for index, cam in enumerate(cameras):
        path = tmp / "background" / f"{cam.name}.avi"
        n = video_info(path).n_frames
        frames = np.stack([f for _, f in read_frames(path, range(n))])
        train, test = frames[: n // 2], frames[n // 2 :]
        shift = np.random.default_rng(index).uniform(-1.5, 1.5, 2)
        test = np.stack([_shifted(frame, shift) for frame in test])
        background, _ = align_background(background_from_frames(train), test[::4])
        for camouflage in (0.0, 0.6):
            shots = [
                composite(
                    renderer,
                    pose,
                    cam,
                    test[5 * i],
                    camouflage=camouflage,
                    rng=np.random.default_rng(i),
                )
                for i, pose in enumerate(poses)
            ]
            key = f"camouflage {camouflage:.1f}"
            t0 = time.perf_counter()
            ours = [foreground_mask(image, background) for image, _ in shots]
            seconds.setdefault("mvcap", []).append((time.perf_counter() - t0) / len(shots))
            _score(scores, key, "mvcap", ours, shots)
            if mediapipe_available():  # no plate at all: the pose extra's person segmentation
                t0 = time.perf_counter()
                masks = [person_mask(image) for image, _ in shots]
                seconds.setdefault("segmentation", []).append(
                    (time.perf_counter() - t0) / len(shots)
                )
                _score(scores, key, "segmentation", masks, shots)
            for name, make in _opencv_methods().items():
                model = make()
                for frame in train:
                    model.apply(cv2.cvtColor(frame, cv2.COLOR_RGB2BGR))
                t0 = time.perf_counter()
                masks = [
                    clean_mask(model.apply(cv2.cvtColor(im, cv2.COLOR_RGB2BGR), None, 0) == 255)
                    for im, _ in shots
                ]
                seconds.setdefault(name, []).append((time.perf_counter() - t0) / len(shots))
                _score(scores, key, name, masks, shots)
    table = {
        key: {name: round(float(np.mean(v)), 4) for name, v in methods.items()}
        for key, methods in scores.items()
    }
    table["seconds per image"] = {name: round(float(np.mean(v)), 4) for name, v in seconds.items()}
    for key, row in table.items():
        print(f"{key:20s} " + "  ".join(f"{n} {v:.3f}" for n, v in row.items()))
    print(f"results: {save('ingest_masks', table)}")


def _score(scores: dict, key: str, name: str, masks, shots) -> None:
    ious = [(m & t).sum() / max((m | t).sum(), 1) for m, (_, t) in zip(masks, shots)]
    scores.setdefault(key, {}).setdefault(name, []).extend(ious)


def _shifted(frame: np.ndarray, shift: np.ndarray) -> np.ndarray:
    matrix = np.float32([[1, 0, shift[0]], [0, 1, shift[1]]])
    size = frame.shape[1::-1]
    return cv2.warpAffine(
        frame, matrix, size, flags=cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE
    )
