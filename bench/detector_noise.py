"""How a 2D pose detector errs on real footage, measured on recordings without ground truth:
the figures :class:`data_tools.synth.keypoints.DetectorModel` simulates detections with.

    python -m bench detector_noise --capture CAP [--capture CAP2 ...]

CAPTURE/keypoints/ must hold the detections (`mvcap keypoints`). Per frame the landmarks that
mvcap's joints are made of are triangulated from every camera (left and right resolved per
view, :func:`data_tools.keypoints.views.resolved_landmarks`), and each confident detection's
re-projection error is a sample of the detector's error (plus the triangulation's, so the noise
is an upper bound): per axis the noise is the robust standard deviation (1.4826 times the
median absolute error component) of the errors under 5 % of the image diagonal, as a share of
the diagonal; gross errors are those over 5 %; lost the detections under confidence 0.5; and the
views whose labels the triangulation mirrored, at frames where most of the others are not.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from bench.common import save
from data_tools.capture.load import load_capture
from data_tools.keypoints.views import resolved_landmarks
from data_tools.synth.keypoints import LANDMARKS

USED = sorted({k for ks in LANDMARKS.values() for k in ks})
GROSS = 0.05


def measured(root: Path) -> dict:
    capture = load_capture(root, with_skeleton=False)
    diagonals = np.array([np.hypot(c.width, c.height) for c in capture.cameras])
    shares, confidences, swapped, frames = [], [], [], 0
    for frame in capture.frames:
        found = resolved_landmarks(capture, frame)
        if found is None:
            continue
        uv, confidence, result = found
        frames += 1
        projected = np.stack([c.project(result.points)[0] for c in capture.cameras])
        error = (projected - uv)[:, USED] / diagonals[:, None, None]
        keep = (confidence[:, USED] >= 0.5) & np.isfinite(error).all(axis=2)
        shares.append(error[keep])
        confidences.append(confidence[:, USED].ravel())
        swapped.append(result.swapped)
    errors = np.concatenate(shares)
    distance = np.linalg.norm(errors, axis=1)
    inlying = errors[distance < GROSS]
    swaps = np.array(swapped)
    always = swaps.mean(axis=0) > 0.5
    occasional = swaps[:, ~always].mean() if (~always).any() else 0.0
    names = capture.camera_names
    return {
        "capture": str(root),
        "frames": frames,
        "noise_share": round(float(1.4826 * np.median(np.abs(inlying))), 5),
        "gross_share": round(float(np.mean(distance >= GROSS)), 4),
        "lost_share": round(float(np.mean(np.concatenate(confidences) < 0.5)), 4),
        "mirrored_most_frames": [n for n, a in zip(names, always) if a],
        "mirrored_share_of_the_others": round(float(occasional), 4),
        "median_error_share": round(float(np.median(distance)), 5),
        "errors_checked": len(distance),
    }


def main(argv: list[str]) -> None:
    parser = argparse.ArgumentParser(prog="python -m bench detector_noise")
    parser.add_argument("--capture", type=Path, action="append", required=True)
    args = parser.parse_args(argv)
    results = [measured(root) for root in args.capture]
    for r in results:
        print(
            f"{r['capture']}: {r['frames']} frames, noise {100 * r['noise_share']:.2f} % of the "
            f"diagonal per axis, gross {100 * r['gross_share']:.1f} %, lost "
            f"{100 * r['lost_share']:.1f} %, mirrored most frames {r['mirrored_most_frames']}, "
            f"others mirrored {100 * r['mirrored_share_of_the_others']:.1f} % of the time"
        )
    print(f"saved {save('detector_noise', {'captures': results})}")
