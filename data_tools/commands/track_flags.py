"""The tracking flags of `mvcap track` and `mvcap run`."""

from __future__ import annotations

from dataclasses import replace

from data_tools.commands.flags import given, named_by_flags

METHOD_HELP = "icp: all weights 1; rho_c: contact only; rho_p: reliability only; full: both"


def add_track_flags(p) -> None:
    """The tracking flags of `mvcap track` and `mvcap run`; each is ``None`` when not given,
    so that :func:`track_settings` keeps the base value."""
    from data_tools.track.settings import BVH_UNITS, BVH_UP, TrackSettings
    from tracking.terms.data import METRICS
    from tracking.tracker import METHODS, PREDICTIONS

    defaults = TrackSettings()
    tracker = defaults.tracker
    p.add_argument(
        "--method", choices=list(METHODS), help=f"{METHOD_HELP} (default {tracker.method})"
    )
    reliability, weight = tracker.reliability, tracker.keypoints.weight
    keypoints = f"2D keypoints' weight against the surface, 0: meshes alone (default {weight:g})"
    for flag, metavar, text in (
        ("--alpha-c", "A", "rho_c steepness, 1/m (default 4 / tau_c)"),
        ("--tau-c", "T", "rho_c midpoint, metres (default: the model mesh's median edge)"),
        ("--alpha-p", "A", f"rho_p steepness per unit of ZNCC (default {reliability.alpha:g})"),
        ("--tau-p", "T", f"rho_p midpoint, a ZNCC value (default {reliability.tau:g})"),
        ("--keypoint-weight", "W", keypoints),
    ):
        p.add_argument(flag, type=float, metavar=metavar, help=text)
    p.add_argument(
        "--metric",
        choices=METRICS,
        help=f"ICP residual (default {tracker.metric}; point-to-point is the paper's)",
    )
    p.add_argument(
        "--predict",
        choices=PREDICTIONS,
        help="start each frame from a constant-velocity prediction or from the previous pose "
        f"(default {tracker.prediction}; previous is the paper's)",
    )
    p.add_argument(
        "--max-iterations",
        type=int,
        metavar="N",
        help="most correspondence updates per frame and level (default 30 for point-to-plane, "
        "100 for point-to-point)",
    )
    p.add_argument(
        "--fps",
        type=float,
        help="frame numbers per second for the outputs' timing (default: the capture's, "
        "CAPTURE/capture.json, which `mvcap ingest` writes from the videos; else 25)",
    )
    p.add_argument("--bvh-up", choices=BVH_UP, help=f"motion.bvh's up axis ({defaults.bvh_up})")
    p.add_argument("--bvh-units", choices=BVH_UNITS, help=f"its unit ({defaults.bvh_units})")
    p.add_argument(
        "--no-glb-zncc", action="store_true", default=None, help="no ZNCC colours in motion.glb"
    )


def track_settings(args, base=None):
    """``base`` (default: the defaults) with the flags of :func:`add_track_flags` applied."""
    from data_tools.track.settings import TrackSettings
    from tracking.solver import ConvergenceCriteria

    base = base or TrackSettings()
    tracker = base.tracker
    with named_by_flags():
        reliability = replace(
            tracker.reliability, **given({"alpha": args.alpha_p, "tau": args.tau_p})
        )
        chosen = {"method": args.method, "metric": args.metric, "prediction": args.predict}
        keypoints = replace(tracker.keypoints, **given({"weight": args.keypoint_weight}))
        tracker = replace(tracker, reliability=reliability, keypoints=keypoints, **given(chosen))
        if args.max_iterations is not None:
            criteria = tracker.criteria or ConvergenceCriteria.for_metric(tracker.metric)
            criteria = replace(criteria, max_iteration=args.max_iterations)
            tracker = replace(tracker, criteria=criteria)
        own = {"alpha_c": args.alpha_c, "tau_c": args.tau_c, "fps": args.fps}
        own |= {"bvh_up": args.bvh_up, "bvh_units": args.bvh_units}
        own["glb_zncc"] = None if args.no_glb_zncc is None else not args.no_glb_zncc
        return replace(base, tracker=tracker, **given(own))
