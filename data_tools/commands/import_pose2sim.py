"""`mvcap import-pose2sim SRC OUT`: a capture from a Pose2Sim project's videos and TOML."""

from __future__ import annotations

from pathlib import Path

HELP = "lay out a capture from a Pose2Sim project (videos/ and a TOML calibration)"


def add_parser(subparsers) -> None:
    p = subparsers.add_parser(
        "import-pose2sim",
        help=HELP,
        description="Make a capture (calibration/ as COLMAP text, videos/) from SRC/videos/"
        "<cam>.* and a Pose2Sim TOML calibration whose camera names contain the video stems. "
        "Then run `mvcap ingest OUT --masks segmentation` (Pose2Sim projects have no "
        "empty-room video).",
    )
    p.add_argument("src", type=Path, help="Pose2Sim project folder (with videos/)")
    p.add_argument("out", type=Path, help="capture directory to create")
    p.add_argument(
        "--calibration",
        default="Calib_scene.toml",
        help="TOML path relative to SRC (default %(default)s)",
    )
    p.add_argument("--link", action="store_true", help="symlink the videos instead of copying")
    p.add_argument("--force", action="store_true", help="replace OUT if it is not empty")
    p.set_defaults(run=run)


def run(args) -> int:
    from data_tools.files.atomic import replaced_folder
    from data_tools.ingest.import_pose2sim import import_pose2sim

    with replaced_folder(args.out, args.force) as tmp:
        names, notes = import_pose2sim(args.src, tmp, args.calibration, args.link)
    for note in notes:
        print(f"import-pose2sim: {note}")
    print(
        f"capture {args.out}: {len(names)} cameras ({', '.join(names)}); "
        f"next: mvcap ingest {args.out} --masks segmentation"
    )
    return 0
