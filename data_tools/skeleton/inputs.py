"""What a skeleton fit read, as skeleton_fit.json records it (``"inputs"``): the digests of
the calibration, of the fitted frame's image and mask in every camera and of the template. A
skeleton.json kept while the capture's frame was ingested again says so when it is refused."""

from __future__ import annotations

from pathlib import Path

from data_tools.capture.load import Capture, load_capture
from data_tools.errors import CaptureError
from data_tools.files.digest import calibration_digest, file_digest, value_digest
from data_tools.files.jsonio import read_json
from data_tools.files.skeleton import skeleton_to_dict
from tracking.skeleton import Skeleton

FIT_RECORD = "skeleton_fit.json"
_COMPARED = ("calibration", "files")


def skeleton_digest(skeleton: Skeleton) -> str:
    """The digest of ``skeleton`` that skeleton_fit.json records (``"skeleton"``), by which a
    run knows the skeleton.json it reads is the one that fit wrote."""
    return value_digest(skeleton_to_dict(skeleton))


def fit_inputs(capture: Capture, frame: str, template: Path | None) -> dict:
    """The digests of what the fit of ``frame`` reads."""
    tables = {"images": capture.image_paths, "masks": capture.mask_paths or {}}
    return {
        "calibration": calibration_digest(capture.cameras),
        "files": {
            f"{kind}/{cam}/{table[cam][frame].name}": file_digest(table[cam][frame])
            for kind, table in tables.items()
            for cam in capture.camera_names
            if cam in table
        },
        "template": file_digest(template) if template is not None else None,
    }


def changed_since(root: Path) -> str:
    """``"; it was fitted to other ..."`` when the capture's images, masks or calibration of
    the fitted frame are not those skeleton_fit.json records, else ``""``."""
    try:
        record = read_json(Path(root) / FIT_RECORD)
        kept = record["inputs"]
        now = fit_inputs(load_capture(root, with_skeleton=False), record["frame"], None)
    except (CaptureError, KeyError, TypeError):
        return ""
    if all(kept.get(key) == now[key] for key in _COMPARED):
        return ""
    return (
        f"; it was fitted to other images, masks or calibration than frame {record['frame']} "
        "has now"
    )
