"""`mvcap keypoints CAPTURE`: a 2D pose detector's landmarks in every image, for the tracker."""

from __future__ import annotations

import sys
from pathlib import Path

from data_tools.capture.selection import FRAMES_HELP

HELP = "detect 2D pose keypoints in every image (CAPTURE/keypoints/, for the tracker)"


def add_parser(subparsers) -> None:
    p = subparsers.add_parser(
        "keypoints",
        help=HELP,
        description="Run MediaPipe Pose (the pose extra) on every camera's image of the "
        "selected frames, any way up, into CAPTURE/keypoints/<frame>.json. A camera's entry is "
        "kept while its image is unchanged, so a rerun detects only what changed. `mvcap run` "
        "does this step itself when MediaPipe is installed; the tracker fits the model's "
        "markers to these keypoints as well as to the meshes.",
    )
    p.add_argument("capture", type=Path, help="capture directory (with images/)")
    p.add_argument("--frames", help=FRAMES_HELP)
    p.add_argument("--force", action="store_true", help="detect again where entries hold")
    p.add_argument("--quiet", action="store_true", help="print only the summary")
    p.set_defaults(run=run)


def run(args) -> int:
    from data_tools.capture.load import load_capture
    from data_tools.capture.selection import select
    from data_tools.detect.mediapipe_models import require_mediapipe
    from data_tools.keypoints.step import detect_keypoints

    require_mediapipe()
    capture = load_capture(args.capture, with_skeleton=False)
    frames = select(capture.frames, args.frames)

    def show(frame: str) -> None:
        if not args.quiet:
            print(f"keypoints: frame {frame}", file=sys.stderr)

    outcome = detect_keypoints(capture, frames, args.force, show)
    empty = f", nobody found in {len(outcome.empty)} views" if outcome.empty else ""
    print(
        f"keypoints {args.capture / 'keypoints'}: {len(frames)} frames, "
        f"{len(outcome.detected)} detected, {len(outcome.kept)} kept (same images){empty}"
    )
    return 0
