"""Without ground truth: the tracked joints projected into a camera the skeleton fit did not
use, against the 2D pose detector's keypoints there (`mvcap eval OUT --keypoints`).

The held-out cameras are those ``CAPTURE/skeleton_fit.json`` lists as excluded (``mvcap
skeleton --exclude CAM``), or the ones named. For every tracked frame the detector runs on the
camera's image; each joint's keypoint is the landmarks' mean it is defined by
(:mod:`data_tools.detect.landmarks`), kept where all its landmarks are confident. Writes
OUT/eval_keypoints.json (per camera and joint: median and 90th percentile of the pixel
distance, and how many frames) and OUT/keypoints/<cam>_<frame>.png overlays of three frames.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from data_tools.capture.load import load_capture
from data_tools.detect.landmarks import joint_confidence, joints_from_landmarks
from data_tools.detect.mediapipe_models import PoseDetector
from data_tools.errors import CaptureError
from data_tools.files.images import write_image
from data_tools.files.jsonio import read_json, write_json
from data_tools.files.links import refuse_loops_in
from data_tools.files.track import read_track
from data_tools.skeleton.overlay import overlay_mosaic
from data_tools.skeleton.write import FIT_RECORD
from tracking.skeleton import Skeleton

MIN_CONFIDENCE = 0.5
RESULT = "eval_keypoints.json"


def score_keypoints(out: Path, capture_root: Path, cameras: list[str] | None = None) -> list[str]:
    """Score OUT's track in the held-out cameras; returns the lines to print."""
    out, capture = Path(out), load_capture(capture_root)
    refuse_loops_in(out)
    cameras = cameras or _held_out(capture.root)
    unknown = [c for c in cameras if c not in capture.camera_names]
    if unknown:
        raise CaptureError(f"--keypoints {','.join(unknown)}: no such camera in {capture.root}")
    track = read_track(out / "track.json")
    frames = [f for f in track.frames if f in capture.frames]
    result, lines = {"frames": len(frames), "cameras": {}}, []
    with PoseDetector() as detector:
        for name in cameras:
            cam = capture.camera(name)
            distances = []
            for frame in frames:
                image = capture.image(name, frame)
                uv, confidence = detector.detect(image)
                keypoints = joints_from_landmarks(uv)
                keypoints[joint_confidence(confidence) < MIN_CONFIDENCE] = np.nan
                projected, _ = cam.project(track.positions_of(frame))
                distances.append(np.linalg.norm(projected - keypoints, axis=1))
                if frame in (frames[0], frames[len(frames) // 2], frames[-1]):
                    skeleton = Skeleton(track.joints, track.parents, track.positions_of(frame))
                    picture = overlay_mosaic(skeleton, [cam], [image], [keypoints])
                    write_image(out / "keypoints" / f"{name}_{frame}.png", picture)
            table = _per_joint(track.joints, np.array(distances))
            result["cameras"][name] = table
            lines.append(_line(name, table))
    write_json(out / RESULT, result)
    return [*lines, f"wrote {out / RESULT} and {out / 'keypoints'}/"]


def _held_out(root: Path) -> list[str]:
    path = root / FIT_RECORD
    excluded = read_json(path).get("excluded", []) if path.is_file() else []
    if not excluded:
        raise CaptureError(
            f"{path}: no camera was left out of the skeleton fit (mvcap skeleton --exclude CAM, "
            "or name the cameras: --keypoints CAM,...)"
        )
    return list(excluded)


def _per_joint(names, distances: np.ndarray) -> dict:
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


def _line(camera: str, table: dict) -> str:
    medians = [v["median_px"] for v in table.values() if v["median_px"] is not None]
    overall = f"{np.median(medians):.1f}" if medians else "-"
    return f"keypoints {camera}: median over joints of the per-joint medians {overall} px"
