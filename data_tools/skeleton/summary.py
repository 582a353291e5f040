"""What `mvcap skeleton` prints: one line saying what the fit did, and what the user should
check (views left out or running off their image, a hull too loose to check on)."""

from __future__ import annotations

from pathlib import Path

from data_tools.skeleton.arm_check import is_loose


def skeleton_line(capture: Path, record: dict) -> str:
    """The line for the skeleton.json written into ``capture`` with its fit ``record``
    (``; ``-separated notes after it)."""
    line = (
        f"skeleton {capture / 'skeleton.json'}: frame {record['frame']}, {record['method']} on "
        f"{len(record['cameras'])} cameras{_found(record)}, {_moved(record)}; picture "
        f"{capture / 'skeleton.png'}"
    )
    notes = [*_instead(record), *_sides(record), *_left_out(record), *_off_image(record)]
    return "; ".join([line, *notes])


def _instead(record: dict) -> list[str]:
    """Why the hull method fitted a skeleton the keypoints method was asked for."""
    why = record.get("keypoints_not_used")
    return [f"the hull method fitted it, not the keypoints: {why}"] if why else []


def _sides(record: dict) -> list[str]:
    """That left and right were exchanged because the frames after the fitted one said so."""
    votes = record.get("left_right", {})
    if not votes.get("fitted_frame_mirrored"):
        return []
    frames = votes["frames_mirrored"] + votes["frames_as_fitted"]
    return [
        f"left and right exchanged: most of the fitted frame's views read them mirrored, "
        f"{votes['frames_mirrored']} of the {frames} frames after it the other way"
    ]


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
    if is_loose(record):
        return f"{said}, {_loose(record)}"
    return said


def _loose(record: dict) -> str:
    """What a hull too loose to check the fit on means, and what to do."""
    if "lengths" in record:
        rims = " and ".join(record.get("from_rims", []))
        unchecked = "the detector's joints kept" + (f" ({rims} from the outlines)" if rims else "")
    elif record["method"] == "keypoints":
        unchecked = "the arms were not checked on the hull and are the detector's"
    else:
        unchecked = "the fit was not refined on the hull"
    away = record.get("hull_away_from_body", 0.0)
    parts = f", {100 * away:.0f} % of its surface away from the body" if away > 0.01 else ""
    return (
        f"{unchecked}: the hull is {record['hull_to_body']:.1f} times the body's volume{parts}, "
        "too loose to tell a limb from the room around it (few cameras, or masks wider than "
        "the body); check the limbs in skeleton.png, and score the track in a camera left out "
        "(--exclude, then `mvcap eval OUT --keypoints`)"
    )


def _left_out(record: dict) -> list[str]:
    return [f"left out: {why}" for why in record.get("left_out", [])]


def _off_image(record: dict) -> list[str]:
    """The views where the subject runs off the image, and what that does to the fit."""
    off = record.get("off_image", {})
    if not off:
        return []
    views = ", ".join(f"{camera} ({'/'.join(sides)})" for camera, sides in off.items())
    said = f"the subject runs off the image in {views}: those outlines were left out of the fit"
    if len(off) == len(record["cameras"]):
        said += (
            ", and as it does in every view, the body beyond is in no view nor in the hull: "
            "the fit may be far off there (check skeleton.png; a frame or cameras that see "
            "the whole subject fit it)"
        )
    return [said]
