"""`mvcap import-opencv SRC OUT`: a capture from per-camera video folders and OpenCV xml files."""

from __future__ import annotations

from pathlib import Path

from data_tools.ingest.options import ImportOptions

HELP = "lay out a capture from video folders with OpenCV calibrations"


def add_parser(subparsers) -> None:
    defaults = ImportOptions()
    p = subparsers.add_parser(
        "import-opencv",
        help=HELP,
        description="Make a capture (calibration/ as COLMAP text in metres, videos/, background/) "
        "from SRC/<cam>/ folders, each with a take video, optionally a background video, and an "
        "OpenCV FileStorage calibration (camera_matrix, distortion_coefficients, rotation_vectors, "
        "translation_vectors). Then run `mvcap ingest OUT`.",
    )
    p.add_argument("src", type=Path, help="folder with one sub-folder per camera")
    p.add_argument("out", type=Path, help="capture directory to create")
    p.add_argument(
        "--calibration",
        default=defaults.calibration,
        help="xml path relative to SRC, {cam} is the camera (default %(default)s)",
    )
    p.add_argument("--video", default=defaults.video, help="take video stem (default %(default)s)")
    p.add_argument(
        "--background",
        default=defaults.background,
        help="background video stem (default %(default)s)",
    )
    p.add_argument(
        "--units",
        default=defaults.units,
        choices=["m", "cm", "mm"],
        help="unit of the xml translations (default %(default)s)",
    )
    p.add_argument("--link", action="store_true", help="symlink the videos instead of copying")
    p.add_argument("--force", action="store_true", help="replace OUT if it is not empty")
    p.set_defaults(run=run)


def run(args) -> int:
    from data_tools.files.atomic import replaced_folder
    from data_tools.ingest.import_opencv import import_opencv

    options = ImportOptions(args.calibration, args.video, args.background, args.units, args.link)
    with replaced_folder(args.out, args.force) as tmp:
        names = import_opencv(args.src, tmp, options)
    print(
        f"capture {args.out}: {len(names)} cameras ({', '.join(names)}); "
        f"next: mvcap ingest {args.out}"
    )
    return 0
