"""The report's sections of pictures: meshes coloured by ZNCC, the skeleton over the images,
the mesh re-projected onto the masks, the camera layout."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from data_tools.evaluation.options import SurfaceOptions
from data_tools.report import camera_layout, reprojection, skeleton_overlay, zncc_meshes
from data_tools.report.choose import (
    error_note,
    mesh_frames_to_show,
    skeleton_frames_to_show,
    skeletons_at,
)
from data_tools.report.inputs import Run
from data_tools.report.options import ReportOptions
from data_tools.report.page import Section, figure, note
from data_tools.report.style import track_label
from recon.mesh import Mesh

MAX_LAYOUT_POINTS = 20000


def zncc_section(run: Run, folder: Path, options: ReportOptions) -> Section:
    section = Section("Meshes coloured by ZNCC", "zncc")
    if not run.frames:
        section.blocks.append(note("No meshes to render."))
        return section
    cameras = list(run.capture.cameras) if run.capture else []
    wrong = run.result["options"]["wrong_beyond_m"] if run.result else SurfaceOptions().wrong_beyond
    for frame, reason in mesh_frames_to_show(run, options.frames):
        mesh = run.mesh(frame)
        if "zncc" not in mesh.attributes:
            section.blocks.append(note(f"{frame}: the mesh has no zncc property."))
            continue
        up, views = _views(mesh, cameras, options.render.elevation)
        distances = run.distances(frame)
        name = zncc_meshes.mesh_figure(
            mesh,
            views,
            up,
            f"frame {frame}: {reason}",
            folder,
            f"zncc_{frame}.png",
            distances=distances,
            vmax=2 * wrong,
            options=options.render,
        )
        caption = (
            "Blue: the cameras agree (photo-consistent); red: they do not; grey: fewer than two "
            "cameras see the vertex, the surface the tracker's rho_p distrusts."
        )
        if distances is not None:
            caption += f" Right: distance to the true surface, saturating at {200 * wrong:g} cm."
        section.blocks.append(figure(name, f"mesh of frame {frame} coloured by ZNCC", caption))
    return section


def skeleton_section(run: Run, folder: Path, options: ReportOptions) -> Section:
    section = Section("Skeleton over the images", "skeleton")
    label = run.main_track
    if label is None or run.capture is None or not run.tracks[label].frames:
        section.blocks.append(note("Needs a track with frames and the capture's images."))
        return section
    cameras = skeleton_overlay.pick_cameras(list(run.capture.cameras), options.skeleton_cameras)
    for frame, reason in skeleton_frames_to_show(run, label, options.frames):
        images = [
            (
                cam,
                run.capture.image(cam.name, frame),
                run.capture.mask(cam.name, frame) if run.capture.has_masks else None,
            )
            for cam in cameras
        ]
        name = skeleton_overlay.skeleton_figure(
            images,
            skeletons_at(run, label, frame),
            f"frame {frame} ({reason}){error_note(run, label, frame)}",
            folder,
            f"skeleton_{frame}.png",
        )
        section.blocks.append(
            figure(
                name,
                f"skeleton of frame {frame} over the images",
                f"Joints of {track_label(label, run.method(label))} projected into "
                f"{len(cameras)} cameras (lens distortion included), cropped to the subject.",
            )
        )
    return section


def calibration_section(run: Run, folder: Path, options: ReportOptions) -> Section:
    section = Section("Calibration check: the mesh re-projected", "calibration")
    if run.capture is None or not run.frames or not run.capture.has_masks:
        section.blocks.append(note("Needs the capture with masks and at least one mesh."))
        return section
    frame = run.frames[0]
    cameras = list(run.capture.cameras)
    rendered = reprojection.silhouettes(run.mesh(frame), cameras)
    masks = [run.capture.mask(cam.name, frame) for cam in cameras]
    ious = np.array([reprojection.iou(r, m) for r, m in zip(rendered, masks)])
    chosen = skeleton_overlay.pick_cameras(list(range(len(cameras))), options.overlay_cameras)
    views = [
        (cameras[i], run.capture.image(cameras[i].name, frame), masks[i], rendered[i])
        for i in chosen
    ]
    name = reprojection.overlay_figure(
        views, f"frame {frame}: the mesh ray cast into the cameras", folder, f"overlay_{frame}.png"
    )
    section.blocks.append(
        figure(
            name,
            f"mesh of frame {frame} re-projected",
            "The mesh's silhouette in each camera against the mask: a calibration error shows "
            "as a band of one colour along one side; a visual hull is a little larger than "
            "the object everywhere (red rim), and a missed part shows blue.",
        )
    )
    name = reprojection.mismatch_figure([c.name for c in cameras], ious, frame, folder)
    section.blocks.append(
        figure(
            name,
            "silhouette mismatch per camera",
            "One minus the intersection over union of the mesh's silhouette and the mask, for "
            f"every camera (median IoU {np.median(ious):.3f}).",
        )
    )
    return section


def layout_section(run: Run, folder: Path, options: ReportOptions) -> Section:
    section = Section("Camera layout", "layout")
    if run.capture is None:
        section.blocks.append(note("Needs the capture's calibration."))
        return section
    cameras = list(run.capture.cameras)
    if run.frames:
        points = run.mesh(run.frames[0]).vertices
    elif run.capture.skeleton is not None:
        points = run.capture.skeleton.positions
    else:
        points = np.array([cam.centre for cam in cameras]).mean(axis=0, keepdims=True)
    step = max(1, len(points) // MAX_LAYOUT_POINTS)
    up = camera_layout.scene_up(cameras)
    name = camera_layout.layout_figure(cameras, points[::step], up, folder)
    section.blocks.append(
        figure(
            name,
            "camera layout",
            "Camera centres with their optical axes, and the subject (first mesh), from above "
            "(along the normal of the plane the cameras lie in) and from the side.",
        )
    )
    return section


def _views(
    mesh: Mesh, cameras: list, elevation: float
) -> tuple[np.ndarray, list[zncc_meshes.View]]:
    """The world up and two views of ``mesh``; without cameras, +Z up and views along +-X."""
    centre = (mesh.vertices.min(axis=0) + mesh.vertices.max(axis=0)) / 2
    if cameras:
        up = camera_layout.scene_up(cameras)
        facing = zncc_meshes.broadside(mesh.vertices)
        return up, zncc_meshes.opposite_views(cameras, centre, up, elevation, facing)
    up = np.array([0.0, 0.0, 1.0])
    tilt = np.deg2rad(elevation)
    return up, [
        zncc_meshes.View("above +x", np.array([np.cos(tilt), 0, np.sin(tilt)])),
        zncc_meshes.View("below -x", np.array([-np.cos(tilt), 0, -np.sin(tilt)])),
    ]
