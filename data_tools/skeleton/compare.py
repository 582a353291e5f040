"""The keypoints method's skeleton against the hull method's on a tight hull: which of the
two `mvcap skeleton` writes."""

from __future__ import annotations

from tracking.body_fit import rim_cost

# The hull method's skeleton replaces the detector's where its residual on a tight hull is
# smaller by more than this factor, and its body explains the silhouettes' outlines no worse.
# Measured (12 cameras, either template): at most 3 % smaller on five CMU windows and the
# humanoid; on 002_06's crouch, where the detector read 5 of 12 views and those only turned,
# 20.3 mm (0.6 cm from the true joints) against 31.3 mm (the detector's, 31 cm). The rims, for
# a hull with phantom parts: on 002_05 seen by six portrait cameras a wrong right arm in a
# phantom corner gave the hull method 15.8 mm against 18.6 (30 cm and 0.4 cm from the true
# hand), and rim costs of 0.23 against 0.0056.
WHOLE_BODY_TIE = 1.1


def preferred(fitted: tuple, other: tuple, rays: tuple, edge: float) -> tuple:
    """The keypoints method's ``fitted`` (start, skeleton, radii, record) or the hull method's
    ``other``, where that explains the tight hull clearly better (:data:`WHOLE_BODY_TIE`) and
    the rims (``rays``: origins and directions, spaced about ``edge`` metres) no worse; the
    record says which was taken (``hull_method``)."""
    ours, theirs = (_last_residual(f[3]) for f in (fitted, other))
    rims = [rim_cost(f[1], f[2], *rays, edge) for f in (fitted, other)]
    taken = theirs * WHOLE_BODY_TIE < ours and rims[1] <= rims[0]
    compared = {
        "taken": taken,
        "rms_m": theirs,
        "keypoints_rms_m": ours,
        "rim_cost": round(rims[1], 5),
        "keypoints_rim_cost": round(rims[0], 5),
    }
    if not taken:
        return *fitted[:3], fitted[3] | {"hull_method": compared}
    return *other[:3], other[3] | {"keypoints": fitted[3], "hull_method": compared}


def _last_residual(record: dict) -> float:
    """The hull residual (metres) of a fit's last round on the hull; a fit not refined there
    (its hull loose) explains it no better than any."""
    return record["refined"]["rms_m"][-1] if record["refined"] else float("inf")
