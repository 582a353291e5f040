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
        help="few cameras: bone lengths from the keypoints of N frames from --frame (default 30)",
    )
    p.add_argument("--force", action="store_true", help="replace an existing skeleton.json")
    p.set_defaults(run=run)


def run(args) -> int:
    from data_tools.skeleton.hull_fit import HullFitOptions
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
    moved = max(record["moved_from_start_m"].values())
    fits = "fits to the silhouettes and the hull" if record["refined"] else "fit to the silhouettes"
    print(
        f"skeleton {args.capture / 'skeleton.json'}: frame {record['frame']}, {args.method} on "
        f"{len(record['cameras'])} cameras{_found(record)}, joints moved up to "
        f"{100 * moved:.1f} cm by the {fits}; picture "
        f"{args.capture / 'skeleton.png'}"
    )
    return 0


def _found(record: dict) -> str:
    """What the method did besides its fit: views read turned, the hull method's skeleton
    taken instead of the detector's, the arms started again, or the hull too loose for
    either."""
    from data_tools.skeleton.arm_check import LOOSE_HULL

    compared = record.get("hull_method", {})
    detected = record["keypoints"] if compared.get("taken") else record
    turned = detected.get("views_found_turned")
    said = f" ({len(turned)} read turned)" if turned else ""
    if compared.get("taken"):
        return (
            f"{said}, the hull method's skeleton taken (it lies {1000 * compared['rms_m']:.1f} "
            f"mm from the hull, the detector's {1000 * compared['keypoints_rms_m']:.1f} mm)"
        )
    if record["arms_started_again"]:
        return f"{said}, arms started again on the hull ({', '.join(record['arms_started_again'])})"
    if record["hull_to_body"] >= LOOSE_HULL:
        checked = "arms not checked" if record["method"] == "keypoints" else "not refined"
        return f"{said}, {checked} (the hull is {record['hull_to_body']:.1f} times the body)"
    return said
