"""The reconstruction flags of `mvcap recon` and `mvcap run`."""

from __future__ import annotations

from dataclasses import replace

from data_tools.commands.flags import given, named_by_flags
from data_tools.errors import CaptureError


def add_recon_flags(p) -> None:
    """The reconstruction flags of `mvcap recon` and `mvcap run`; each is ``None`` when not
    given, so that :func:`recon_options` keeps the base value."""
    from recon.visual_hull import HullOptions

    defaults = HullOptions()
    p.add_argument(
        "--voxel",
        help="voxel size in metres, or auto: 3 pixels of the median camera footprint "
        f"at the subject (default {defaults.voxel}; about 1 cm on paper-cg)",
    )
    p.add_argument("--no-refine", action="store_true", default=None, help="keep the visual hull")
    p.add_argument(
        "--max-misses",
        type=int,
        help="silhouettes a point may fall outside, for noisy masks "
        f"(default {defaults.max_misses})",
    )


def recon_options(args, base=None):
    """``base`` (default: the defaults) with the flags of :func:`add_recon_flags` applied."""
    from data_tools.reconstruction.options import ReconOptions

    base = base or ReconOptions()
    voxel = None if args.voxel is None else _voxel(args.voxel)
    with named_by_flags():
        hull = replace(base.hull, **given({"voxel": voxel, "max_misses": args.max_misses}))
        refine = base.refine if args.no_refine is None else not args.no_refine
        return replace(base, hull=hull, refine=refine)


def _voxel(text: str) -> float | str:
    if text == "auto":
        return text
    try:
        return float(text)
    except ValueError:
        raise CaptureError(f"--voxel {text!r}: expected a size in metres or auto") from None
