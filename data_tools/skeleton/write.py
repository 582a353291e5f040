"""`mvcap skeleton`: CAPTURE/skeleton.json for the fitted frame, a picture of it in every camera
(CAPTURE/skeleton.png) and what the fit measured (CAPTURE/skeleton_fit.json)."""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from data_tools.capture.load import load_capture
from data_tools.detect.mediapipe_models import DetectorMissing
from data_tools.errors import CaptureError
from data_tools.files.images import write_image
from data_tools.files.jsonio import write_json
from data_tools.files.skeleton import read_skeleton, write_skeleton
from data_tools.skeleton.arm_check import hull_looseness, is_loose, refit_arms
from data_tools.skeleton.compare import preferred
from data_tools.skeleton.frame import FrameViews, fit_views, frame_hull, frame_views
from data_tools.skeleton.hull_fit import HullFitOptions, fit_template, template_radii, up_direction
from data_tools.skeleton.inputs import FIT_RECORD, changed_since, fit_inputs, skeleton_digest
from data_tools.skeleton.keypoints import (
    KeypointsUnusable,
    loose_hull_skeleton,
    tight_hull_keypoints,
)
from data_tools.skeleton.overlay import overlay_mosaic
from data_tools.skeleton.refine import refined
from data_tools.skeleton.rims import border_sides, rim_rays
from recon.mesh import Mesh
from tracking.body_fit import BodyFitOptions, fit_body_to_rims
from tracking.human import NAMES, human_template
from tracking.model import mesh_resolution
from tracking.skeleton import Skeleton

METHODS = ("keypoints", "hull")


@dataclass(frozen=True)
class SkeletonOptions:
    """Attributes:
    method: ``keypoints`` (a 2D pose detector, the ``pose`` extra) or ``hull`` (a template
        fitted to the visual hull by the tracker). Where the keypoints cannot place a
        skeleton (no detector, a person in fewer than two views, a joint no two views agree
        on, a template other than mvcap's human) the hull method fits it, and the record
        says why (``keypoints_not_used``).
    frame: the frame to fit (``None``: the capture's first, where tracking starts).
    template: ``None`` (mvcap's human) or a skeleton.json, standing along its own +Z, with
        rough bone lengths: the hull method fits it; the keypoints method (which needs mvcap's
        16 human joints) places the pelvis, chest and neck as it has them.
    exclude: cameras left out of the fit (to score the result on them).
    hull: the hull method's starts; ``body``: the final fit of joints and radii to the
        silhouettes' rims.
    length_frames: on a loose hull (few cameras) the keypoints method makes each bone as long
        as the median of its lengths in the keypoints of this many frames from the fitted one
        (default 30, a second at 30 frames per second), instead of fitting the rims; on a
        tight one left and right and the hands and ankles, from up to ten of them
        (:data:`~data_tools.skeleton.keypoints.EXTREMITY_FRAMES`).
    """

    method: str = "keypoints"
    frame: str | None = None
    template: Path | None = None
    exclude: tuple[str, ...] = ()
    hull: HullFitOptions = field(default_factory=HullFitOptions)
    body: BodyFitOptions = field(default_factory=BodyFitOptions)
    length_frames: int = 30

    def __post_init__(self):
        if self.method not in METHODS:
            raise CaptureError(f"method {self.method!r}: expected one of {', '.join(METHODS)}")
        if not 1 <= self.length_frames <= 10_000:
            raise CaptureError(f"length_frames {self.length_frames!r}: expected 1 to 10000")


def make_skeleton(root: Path, options: SkeletonOptions, force: bool = False) -> dict:
    """Fit, then write skeleton.json, skeleton.png and skeleton_fit.json into ``root``;
    returns the record written (refused without ``force`` when skeleton.json exists)."""
    root = Path(root)
    target = root / "skeleton.json"
    if target.exists() and not force:
        raise CaptureError(f"{target}: exists (--force replaces it{changed_since(root)})")
    capture = load_capture(root, with_skeleton=False)
    everything = frame_views(capture, options.frame)
    views = fit_views(everything, options.exclude)
    used = capture.without(options.exclude)
    mesh = frame_hull(views)
    edge = mesh_resolution(mesh.vertices, mesh.faces)
    rays = rim_rays(views.cameras, views.masks, mesh.vertices.mean(axis=0), edge)
    at = capture.frames.index(views.frame)
    window = list(capture.frames[at : at + options.length_frames])
    options = replace(options, frame=views.frame)
    try:
        fitted = _fitted(views, mesh, edge, rays, options, (used, window))
    except (KeypointsUnusable, DetectorMissing) as why:
        options = replace(options, method="hull")
        fitted = _fitted(views, mesh, edge, rays, options, (used, window))
        fitted[3]["keypoints_not_used"] = str(why)
    if options.method == "keypoints" and fitted[3]["refined"] is not None:
        other = _fitted(views, mesh, edge, rays, replace(options, method="hull"), None)
        fitted = preferred(fitted, other, rays, edge)
        fitted = _extremities(fitted, (used, window), options.template, edge)
    start, skeleton, radii, record = fitted
    record |= {
        "method": options.method,
        "frame": views.frame,
        "cameras": [cam.name for cam in views.cameras],
        "excluded": list(options.exclude),
        "left_out": list(views.left_out),
        "off_image": _off_image(views),
        "hull_edge_m": edge,
        "radii_m": [round(float(r), 4) for r in radii],
        "moved_from_start_m": _moves(start, skeleton),
        "inputs": fit_inputs(capture, views.frame, options.template),
        "skeleton": skeleton_digest(skeleton),
    }
    picture = overlay_mosaic(skeleton, everything.cameras, everything.images)
    write_skeleton(target, skeleton)
    write_image(root / "skeleton.png", picture)
    write_json(root / FIT_RECORD, record)
    return record


def _fitted(views, mesh: Mesh, edge: float, rays: tuple, options: SkeletonOptions, frames):
    """The method's start, its skeleton fitted to the rims and checked on the hull (of edge
    ``edge`` metres), the skeleton's radii and what was measured; ``frames``: the capture
    without the cameras left out and the frames whose keypoints the keypoints method reads.
    On a loose hull the keypoints method keeps the keypoints' joints, each bone as long as
    they make it over those frames: the rims of a few views moved joints up to 11-14 cm from
    the detector's on both real recordings, and a camera held out sees the detector's
    (uu, cam2: 5.0 px against 2.3, docs/tracking.md): :func:`loose_hull_skeleton`."""
    start, start_radii, record = _start(views, mesh, rays, options, frames)
    if options.method == "keypoints":
        looseness = hull_looseness(mesh, start, start_radii)
        if is_loose(looseness):
            template = template_body(options.template)[0]
            fit = (start_radii, rays, edge, options.body)
            start, skeleton, kept = loose_hull_skeleton(start, *fit, frames, template)
            checked = looseness | {"arms_started_again": [], "refined": None}
            return start, skeleton, start_radii, record | checked | kept
    skeleton, radii = fit_body_to_rims(start, start_radii, *rays, edge, options.body)
    body = start_radii * skeleton.stature / start.stature
    skeleton, radii, checked = _checked_on_hull(
        skeleton, radii, body, mesh, edge, views, rays, options
    )
    return start, skeleton, radii, record | checked


def _extremities(fitted: tuple, frames: tuple, template: Path | None, edge: float) -> tuple:
    """A tight hull's fit (start, skeleton, radii, record) checked against the keypoints of
    ``frames`` (the capture, the window's frames): :func:`tight_hull_keypoints`."""
    start, skeleton, radii, record = fitted
    human = template_body(template)[0]
    skeleton, radii, checked = tight_hull_keypoints(skeleton, radii, *frames, human, 2 * edge)
    return start, skeleton, radii, record | checked


def _checked_on_hull(skeleton, radii, body_radii, mesh, edge, views, rays, options):
    """The skeleton fitted to the rims, its pose and proportions then found again on the
    hull in turn (:func:`refined`), and a human one's arms started again on the hull
    (:func:`refit_arms`; where one moved, fitted to the rims and refined again); none of it
    on a loose hull (:func:`is_loose`, around the body's capsules at ``body_radii``: the
    template's, at the skeleton's stature), which has room for limbs where there are none
    (``edge``: the hull's, metres). Returns its joints, radii and what was
    done."""
    record = hull_looseness(mesh, skeleton, body_radii) | {"arms_started_again": []}
    if is_loose(record):
        return skeleton, radii, record | {"refined": None}
    up = up_direction(mesh, views.cameras, options.hull.up)
    result = refined(skeleton, radii, mesh, up, rays, edge, options.body)
    if not _is_human(skeleton):
        return result.skeleton, result.radii, record | {"refined": result.record()}
    arms, record["arms_started_again"] = refit_arms(result.skeleton, result.radii, mesh, up, rays)
    if record["arms_started_again"]:
        skeleton, radii = fit_body_to_rims(arms, result.radii, *rays, edge, options.body)
        result = refined(skeleton, radii, mesh, up, rays, edge, options.body)
    return result.skeleton, result.radii, record | {"refined": result.record()}


def _off_image(views: FrameViews) -> dict[str, list[str]]:
    """The sides of each view's image the subject runs off (its rims there are left out)."""
    sides = {cam.name: border_sides(mask) for cam, mask in zip(views.cameras, views.masks)}
    return {name: touched for name, touched in sides.items() if touched}


def _start(views: FrameViews, mesh: Mesh, rays: tuple, options: SkeletonOptions, frames):
    """The skeleton the body fit starts from, its radii and what the method measured (the
    hull method compares its fits by how well they explain the rim ``rays``)."""
    template, radii = template_body(options.template)
    if options.method == "keypoints":
        from data_tools.skeleton.keypoints import keypoint_skeleton, stored_detections

        if not _is_human(template):
            raise KeypointsUnusable(
                f"--template {options.template} has other joints than mvcap's 16 human ones "
                f"({', '.join(NAMES)}), which the keypoints method needs"
            )
        detections = stored_detections(*frames)
        skeleton, result = keypoint_skeleton(
            views.cameras, detections, template=template, masks=views.masks
        )
        radii = radii * skeleton.stature / template.stature
        errors = np.where(result.inliers, result.errors, np.nan)
        return (
            skeleton,
            radii,
            {
                "mirrored_views": [c.name for c, s in zip(views.cameras, result.swapped) if s],
                "views_found_turned": [
                    c.name for c, t in zip(views.cameras, detections.turns) if t
                ],
                "median_reprojection_px": {
                    c.name: _rounded(_median(e)) for c, e in zip(views.cameras, errors)
                },
            },
        )
    up = up_direction(mesh, views.cameras, options.hull.up)
    fit = fit_template(template, radii, mesh, up, options.hull, rays)
    scale = fit.skeleton.stature / max(template.stature, 1e-9)
    return (
        fit.skeleton,
        radii * scale,
        {
            "up": up.round(4).tolist(),
            "heading_deg": fit.heading,
            "start": fit.start,
            "rms_m_by_start": fit.rms_by_start,
            "rim_cost_by_start": fit.rim_cost_by_start,
        },
    )


def template_body(path: Path | None) -> tuple[Skeleton, np.ndarray]:
    """The template skeleton and its ``(B,)`` bone radii (metres): mvcap's human; or the
    skeleton.json at ``path``, whose radii are the human's scaled to its stature when it has
    mvcap's human joints (a body's thickness is not a share of its bones: the BVH rigs' chest
    sits 11 cm above the pelvis), else a share of each bone's length."""
    if path is None:
        return human_template()
    template = read_skeleton(path)
    if not _is_human(template):
        return template, template_radii(template)
    human, radii = human_template()
    return template, radii * template.stature / human.stature


def _is_human(skeleton: Skeleton) -> bool:
    human, _ = human_template()
    return list(skeleton.names) == list(NAMES) and list(skeleton.parents) == list(human.parents)


def _moves(a: Skeleton, b: Skeleton) -> dict[str, float]:
    moved = np.linalg.norm(a.positions - b.positions, axis=1)
    return {name: round(float(m), 4) for name, m in zip(a.names, moved)}


def _median(values: np.ndarray) -> float:
    values = values[np.isfinite(values)]
    return float(np.median(values)) if values.size else float("nan")


def _rounded(value) -> float | None:
    return None if not np.isfinite(value) else round(float(value), 2)
