"""`mvcap skeleton CAPTURE`: skeleton.json at the first frame, from a pose detector or the hull."""

from __future__ import annotations

from pathlib import Path

HELP = "fit CAPTURE/skeleton.json at the first frame (pose detector or visual hull)"


def add_parser(subparsers) -> None:
    p = subparsers.add_parser(
        "skeleton",
        help=HELP,
        description="Write CAPTURE/skeleton.json for a frame (default: the first, where "
        "tracking starts), a picture of it in every camera (CAPTURE/skeleton.png) and what the "
        "fit measured (CAPTURE/skeleton_fit.json). keypoints: MediaPipe's 2D pose in every "
        "view, triangulated robustly; hull: a template fitted to the frame's visual hull by the "
        "tracker from several upright starts; both then fitted to the silhouettes' outlines. "
        "Needs masks/.",
    )
    p.add_argument("capture", type=Path, help="capture directory (with images/ and masks/)")
    p.add_argument("--frame", help="frame id to fit (default: the capture's first)")
    p.add_argument("--method", choices=["keypoints", "hull"], default="keypoints")
    p.add_argument(
        "--template",
        default="human",
        help="'human' or a skeleton.json standing along its +Z with rough bone lengths: the "
        "hull method fits it, the keypoints method places pelvis, chest and neck as it has "
        "them (default human)",
    )
    p.add_argument("--up", default="auto", help="hull method: up axis, auto or +z, -y, ...")
    p.add_argument("--exclude", default="", help="cameras to leave out of the fit: cam1,cam2")
    p.add_argument(
        "--length-frames",
        type=int,
        default=30,
        metavar="N",
        help="keypoints method: bone lengths from the keypoints of N frames from --frame on "
        "few cameras, the hands' and ankles' from up to 10 of them on many (default 30)",
    )
    p.add_argument("--force", action="store_true", help="replace an existing skeleton.json")
    p.set_defaults(run=run)


def run(args) -> int:
    from data_tools.skeleton.hull_fit import HullFitOptions
    from data_tools.skeleton.summary import skeleton_line
    from data_tools.skeleton.write import SkeletonOptions, make_skeleton

    template = None if args.template == "human" else Path(args.template)
    exclude = tuple(name for name in args.exclude.split(",") if name)
    options = SkeletonOptions(
        args.method,
        args.frame,
        template,
        exclude,
        HullFitOptions(up=args.up),
        length_frames=args.length_frames,
    )
    record = make_skeleton(args.capture, options, args.force)
    print(skeleton_line(args.capture, record))
    return 0
