"""`mvcap eval OUT --gt CAPTURE/ground_truth`: a run's errors against ground truth, its timings,
and (``--methods``) the paper's comparison of the four trackers on the same meshes.

Writes, each atomically and regenerated on every run (they are a function of OUT and the truth):
OUT/eval.json, OUT/eval_frames.csv, OUT/eval_joints.csv, OUT/eval_methods.csv and
OUT/eval_distances.npz (see docs/reports.md).
"""

from __future__ import annotations

from pathlib import Path

from data_tools.commands.flags import named_by_flags
from data_tools.evaluation.options import SurfaceOptions

HELP = "score a run against ground truth; compare the four trackers"


def add_parser(subparsers) -> None:
    from tracking.tracker import METHODS

    defaults = SurfaceOptions()
    p = subparsers.add_parser(
        "eval",
        help=HELP,
        description="Score OUT (meshes/ from `mvcap recon`, track.json from `mvcap track`) "
        "against CAPTURE/ground_truth: joint errors (cm), reconstruction accuracy and "
        "completeness, ZNCC as a detector of wrong surface, timings. Writes OUT/eval.json and "
        "OUT/eval_*.csv. Parts without ground truth are skipped, and eval.json says why.",
    )
    p.add_argument("out", type=Path, help="output directory of recon/track")
    p.add_argument("--gt", type=Path, help="ground-truth folder (CAPTURE/ground_truth)")
    p.add_argument(
        "--capture",
        type=Path,
        help="the capture (default: the folder holding --gt); --methods tracks with its skeleton",
    )
    p.add_argument(
        "--methods",
        help="comma-separated trackers to run on OUT/meshes into OUT/methods/<name>/ "
        f"({','.join(METHODS)}; existing results are reused unless --force)",
    )
    p.add_argument(
        "--complete-within",
        type=float,
        default=defaults.complete_within,
        metavar="M",
        help="completeness: true surface within M metres of the reconstruction "
        f"(default {defaults.complete_within:g})",
    )
    p.add_argument(
        "--wrong-beyond",
        type=float,
        default=defaults.wrong_beyond,
        metavar="M",
        help="a vertex farther than M metres from the true surface is wrong, for the ZNCC AUC "
        f"(default {defaults.wrong_beyond:g})",
    )
    p.add_argument("--force", action="store_true", help="rerun the --methods trackers")
    p.add_argument("--quiet", action="store_true", help="print only the summary")
    p.set_defaults(run=run)


def run(args) -> int:
    from data_tools.evaluation.evaluate import score_run
    from data_tools.evaluation.methods import parse_methods

    with named_by_flags():
        options = SurfaceOptions(
            complete_within=args.complete_within, wrong_beyond=args.wrong_beyond
        )
    methods = parse_methods(args.methods)
    say = (lambda _: None) if args.quiet else print
    print(score_run(args.out, args.gt, args.capture, methods, options, args.force, say))
    return 0
