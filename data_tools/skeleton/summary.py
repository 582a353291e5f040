"""What `mvcap skeleton` prints: one line saying what the fit did."""

from __future__ import annotations

from pathlib import Path

from data_tools.skeleton.arm_check import LOOSE_HULL


def skeleton_line(capture: Path, record: dict) -> str:
    """The line for the skeleton.json written into ``capture`` with its fit ``record``."""
    return (
        f"skeleton {capture / 'skeleton.json'}: frame {record['frame']}, {record['method']} on "
        f"{len(record['cameras'])} cameras{_found(record)}, {_moved(record)}; picture "
        f"{capture / 'skeleton.png'}"
    )


def _moved(record: dict) -> str:
    """How the method's joints were changed: by the fits, or by bone lengths over frames."""
    moved = 100 * max(record["moved_from_start_m"].values())
    if "lengths" in record:
        frames = max(v["frames"] for v in record["lengths"].values())
        return f"bone lengths from the keypoints of {frames} frames (joints moved {moved:.1f} cm)"
    fits = "fits to the silhouettes and the hull" if record["refined"] else "fit to the silhouettes"
    return f"joints moved up to {moved:.1f} cm by the {fits}"


def _found(record: dict) -> str:
    """What the method did besides its fit: views read turned, the hull method's skeleton
    taken instead of the detector's, the arms started again, or the hull too loose for
    either."""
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
    if record["hull_to_body"] >= LOOSE_HULL and "lengths" in record:
        return (
            f"{said}, the detector's joints kept (the hull is {record['hull_to_body']:.1f} times "
            "the body: too few cameras to fit it to)"
        )
    if record["hull_to_body"] >= LOOSE_HULL:
        checked = "arms not checked" if record["method"] == "keypoints" else "not refined"
        return f"{said}, {checked} (the hull is {record['hull_to_body']:.1f} times the body)"
    return said
