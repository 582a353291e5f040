"""Without ground truth: the tracked joints projected into a held-out camera, against the 2D
pose detector's keypoints there (`mvcap eval OUT --keypoints`).

The held-out cameras are those the run held out of everything (OUT/config.toml ``[cameras]
exclude``: `mvcap run --exclude CAM`), else those ``CAPTURE/skeleton_fit.json`` lists as left
out of the skeleton fit (`mvcap skeleton --exclude CAM`; the meshes then saw the camera, which
flatters the score), or the ones named. For every tracked frame the detector's landmarks in
the camera (stored in CAPTURE/keypoints/ by `mvcap keypoints`, else detected here); each joint's
keypoint is the landmarks' mean it is defined by (:mod:`data_tools.detect.landmarks`), kept
where all its landmarks are confident. The figure of merit is the median over the 12 limb
joints (shoulders, elbows, hands, hips, knees, ankles) of each joint's median pixel distance,
the measure the keypoint-triangulation peer is scored by too (``python -m bench
keypoints_baseline``). Writes OUT/eval_keypoints.json (per camera and joint: median and 90th
percentile of the pixel distance, and how many frames) and OUT/keypoints/<cam>_<frame>.png
overlays of three frames.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import numpy as np

from data_tools.capture.load import Capture, load_capture
from data_tools.detect.landmarks import joint_confidence, joints_from_landmarks
from data_tools.errors import CaptureError
from data_tools.files import toml
from data_tools.files.images import write_image
from data_tools.files.jsonio import read_json, write_json
from data_tools.files.keypoints import keypoints_path, read_keypoints
from data_tools.files.track import read_track
from data_tools.pipeline.derived import made_from_meshes
from data_tools.pipeline.outdir import locked
from data_tools.skeleton.overlay import overlay_mosaic
from data_tools.skeleton.write import FIT_RECORD
from tracking.human import NAMES
from tracking.skeleton import Skeleton

MIN_CONFIDENCE = 0.5
RESULT = "eval_keypoints.json"
LIMB_PARTS = ("shoulder", "elbow", "hand", "hip", "knee", "ankle")
LIMBS = tuple(n for n in NAMES if n.split("_")[-1] in LIMB_PARTS)


class HeldOutDetections:
    """The detector's joint keypoints in one camera, frame by frame: stored ones where
    CAPTURE/keypoints/ has them, else detected (and the detector kept open)."""

    def __init__(self, capture: Capture, camera: str):
        self.capture, self.camera, self._detector = capture, camera, None

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        if self._detector is not None:
            self._detector.__exit__(*exc)

    def joints(self, frame: str) -> np.ndarray:
        """``(16, 2)`` pixels of mvcap's joints (NaN where not confident)."""
        uv, confidence = self._landmarks(frame)
        keypoints = joints_from_landmarks(uv)
        keypoints[joint_confidence(confidence) < MIN_CONFIDENCE] = np.nan
        return keypoints

    def _landmarks(self, frame: str) -> tuple[np.ndarray, np.ndarray]:
        path = keypoints_path(self.capture.root, frame)
        if path.is_file():
            try:
                found = read_keypoints(path).get(self.camera)
            except CaptureError:
                found = None
            if found is not None:
                return found.uv, found.confidence
        if self._detector is None:
            from data_tools.detect.mediapipe_models import PoseDetector

            self._detector = PoseDetector().__enter__()
        return self._detector.detect(self.capture.image(self.camera, frame))


def held_out_table(
    capture: Capture,
    camera: str,
    frames: list[str],
    positions: Callable[[str], np.ndarray],
    names: list[str],
    on_frame: Callable[[str, np.ndarray, np.ndarray], None] = lambda f, p, k: None,
) -> dict:
    """Per joint of ``names``: median and 90th percentile pixel distance between
    ``positions(frame)`` ``(J, 3)`` projected into ``camera`` and the detector's keypoints
    there, over ``frames``; ``on_frame(frame, positions, keypoints)`` sees each frame."""
    cam = capture.camera(camera)
    columns = [NAMES.index(n) if n in NAMES else None for n in names]
    distances = []
    with HeldOutDetections(capture, camera) as detections:
        for frame in frames:
            keypoints = detections.joints(frame)
            mapped = np.array(
                [keypoints[c] if c is not None else (np.nan, np.nan) for c in columns]
            )
            points = positions(frame)
            projected, _ = cam.project(points)
            distances.append(np.linalg.norm(projected - mapped, axis=1))
            on_frame(frame, points, mapped)
    return per_joint(names, np.array(distances))


def score_keypoints(out: Path, capture_root: Path, cameras: list[str] | None = None) -> list[str]:
    """Score OUT's track in the held-out cameras; returns the lines to print."""
    out, capture = Path(out), load_capture(capture_root)
    named = cameras is not None
    cameras, how = (cameras, "named") if named else _held_out(out, capture.root)
    unknown = [c for c in cameras if c not in capture.camera_names]
    if unknown:
        raise CaptureError(f"--keypoints {','.join(unknown)}: no such camera in {capture.root}")
    with locked(out):
        lines = _scored(out, capture, cameras, how)
        made_from_meshes(out)
    return lines


def _scored(out: Path, capture, cameras: list[str], how: str) -> list[str]:
    track = read_track(out / "track.json")
    frames = [f for f in track.frames if f in capture.frames]
    result, lines = {"frames": len(frames), "held_out": how, "cameras": {}}, []
    shown = {frames[0], frames[len(frames) // 2], frames[-1]}
    for name in cameras:

        def picture(frame, points, keypoints, camera=name):
            if frame in shown:
                skeleton = Skeleton(track.joints, track.parents, points)
                image = capture.image(camera, frame)
                mosaic = overlay_mosaic(skeleton, [capture.camera(camera)], [image], [keypoints])
                write_image(out / "keypoints" / f"{camera}_{frame}.png", mosaic)

        table = held_out_table(capture, name, frames, track.positions_of, track.joints, picture)
        result["cameras"][name] = table
        lines.append(f"keypoints {name} ({how}): {summary_line(table)}")
    write_json(out / RESULT, result)
    return [*lines, f"wrote {out / RESULT} and {out / 'keypoints'}/"]


def summary_line(table: dict) -> str:
    """The limb joints' median of medians, the hands', the worst limb joint's."""
    limbs = {n: table[n] for n in LIMBS if n in table and table[n]["median_px"] is not None}
    if not limbs:
        return "no confident limb keypoint"
    medians = {n: v["median_px"] for n, v in limbs.items()}
    worst = max(medians, key=medians.get)
    hands = [medians[n] for n in ("l_hand", "r_hand") if n in medians]
    hand = f", hands {' / '.join(f'{h:.1f}' for h in hands)}" if hands else ""
    return (
        f"median over the {len(limbs)} limb joints {np.median(list(medians.values())):.1f} px"
        f"{hand}, worst {worst} {medians[worst]:.1f} px"
    )


def _held_out(out: Path, root: Path) -> tuple[list[str], str]:
    """The cameras OUT's run held out of everything, else those left out of the skeleton fit."""
    config = out / "config.toml"
    try:
        excluded = toml.read_toml(config).get("cameras", {}).get("exclude", [])
    except (CaptureError, AttributeError):
        excluded = []
    if excluded:
        return list(excluded), "held out of everything"
    path = root / FIT_RECORD
    excluded = read_json(path).get("excluded", []) if path.is_file() else []
    if not excluded:
        raise CaptureError(
            f"{out}: no camera was held out (mvcap run --exclude CAM, or mvcap skeleton "
            "--exclude CAM; or name the cameras: --keypoints CAM,...)"
        )
    return list(excluded), "held out of the skeleton fit only"


def per_joint(names, distances: np.ndarray) -> dict:
    """``distances (T, J)`` pixels (NaN: no confident keypoint) to per-joint statistics."""
    table = {}
    for j, name in enumerate(names):
        values = distances[:, j][np.isfinite(distances[:, j])]
        table[name] = {
            "median_px": round(float(np.median(values)), 1) if values.size else None,
            "p90_px": round(float(np.percentile(values, 90)), 1) if values.size else None,
            "frames": int(values.size),
        }
    return table
