"""The report of one run: what it reads (OUT/meshes, OUT/track.json, OUT/eval.json, the capture),
which frames it shows, and the sections of the page. Each section says what it cannot show."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from data_tools.capture import Capture, load_capture
from data_tools.errors import CaptureError
from data_tools.evaluate import (
    SurfaceOptions,
    comparison_rows,
    mesh_frames,
    read_recon_records,
    track_seconds,
)
from data_tools.jsonio import read_json
from data_tools.outdir import fresh_output
from data_tools.report import (
    camera_layout,
    curves,
    reprojection,
    skeleton_overlay,
    timings,
    zncc_meshes,
)
from data_tools.report.page import Section, figure, listing, note, paragraph, table, write_page
from data_tools.report.style import METHOD_COLOURS, TRUTH_COLOUR, track_label
from data_tools.track_io import Track, read_track
from recon.mesh import Mesh
from recon.mesh_io import read_ply
from recon.metrics import distance_to_mesh

ESTIMATE_COLOUR = "#00d5ff"
MAX_LAYOUT_POINTS = 20000


@dataclass(frozen=True)
class ReportOptions:
    """What the report shows.

    Attributes:
        frames: frames per kind of frame figure (meshes, skeletons), worst first (default 3).
        skeleton_cameras: cameras per skeleton figure, spread around the rig (default 4).
        overlay_cameras: cameras in the re-projection figure (default 6).
        render: how the meshes are ray cast.
    """

    frames: int = 3
    skeleton_cameras: int = 4
    overlay_cameras: int = 6
    render: zncc_meshes.RenderOptions = field(default_factory=zncc_meshes.RenderOptions)


@dataclass
class Run:
    """Everything the report reads about one run; ``None`` or empty where a file is absent.

    Attributes:
        result: OUT/eval.json; ``capture``: the capture; ``frames``: the frames with a mesh;
        recon: their ``<frame>.json`` records; tracks: OUT/track.json as ``"track"`` and the
        methods eval.json lists; truth: the true joints; missing: what could not be had, why.
    """

    out: Path
    result: dict | None
    capture: Capture | None
    frames: list[str]
    recon: dict[str, dict]
    tracks: dict[str, Track]
    truth: Track | None
    missing: list[str]
    meshes: dict[str, Mesh] = field(default_factory=dict)

    def mesh(self, frame: str) -> Mesh:
        if frame not in self.meshes:
            self.meshes[frame] = read_ply(self.out / "meshes" / f"{frame}.ply")
        return self.meshes[frame]

    def truth_mesh(self, frame: str) -> Mesh | None:
        gt = self.result and self.result.get("ground_truth")
        path = Path(gt) / "meshes" / f"{frame}.ply" if gt else None
        return read_ply(path) if path and path.is_file() else None

    @property
    def main_track(self) -> str | None:
        """The label of the track drawn and timed: OUT/track.json, else the full method."""
        return next(
            (k for k in ("track", "full") if k in self.tracks), next(iter(self.tracks), None)
        )


def load_run(out: Path, capture: Path | None) -> Run:
    """Read what exists of a run; the capture from ``capture`` or the one eval.json names."""
    out = Path(out)
    missing = []
    result = read_eval(out / "eval.json") if (out / "eval.json").is_file() else None
    if result is None:
        missing.append(
            f"no {out / 'eval.json'}: scores against ground truth need "
            f"`mvcap eval {out} --gt CAPTURE/ground_truth`"
        )
    capture = capture or (Path(result["capture"]) if result and result.get("capture") else None)
    if capture is None:
        missing.append("no capture (give --capture): no images, cameras or re-projection")
    frames = mesh_frames(out / "meshes") if (out / "meshes").is_dir() else []
    if not frames:
        missing.append(f"no meshes in {out / 'meshes'}")
    tracks = {}
    paths = {"track": out / "track.json"}
    if result:
        paths.update({k: out / t["path"] for k, t in result["tracks"].items() if k != "track"})
    for label, path in paths.items():
        if path.is_file():
            tracks[label] = read_track(path)
    if not tracks:
        missing.append(f"no {out / 'track.json'}: run `mvcap track CAPTURE {out}`")
    truth_path = (
        Path(result["ground_truth"]) / "joints.json" if result and result["ground_truth"] else None
    )
    truth = read_track(truth_path) if truth_path and truth_path.is_file() else None
    return Run(
        out,
        result,
        load_capture(capture) if capture else None,
        frames,
        read_recon_records(out / "meshes", frames),
        tracks,
        truth,
        missing,
    )


def read_eval(path: Path) -> dict:
    """OUT/eval.json, checked for the keys the report reads."""
    result = read_json(path)
    keys = ("frames", "scene", "tracks", "reconstruction", "skipped", "options", "ground_truth")
    if not isinstance(result, dict) or any(key not in result for key in keys):
        raise CaptureError(f"{path}: not an eval.json of this mvcap (rerun `mvcap eval`)")
    return result


def write_report(out: Path, capture: Path | None, options: ReportOptions) -> Path:
    """Write OUT/report/ (index.html and its PNGs), replacing an earlier report once complete."""
    run = load_run(out, capture)
    with fresh_output(Path(out) / "report", force=True) as folder:
        sections = [
            make(run, folder, options)
            for make in (
                joint_section,
                reconstruction_section,
                timing_section,
                zncc_section,
                skeleton_section,
                calibration_section,
                layout_section,
            )
        ]
        write_page(folder / "index.html", f"mvcap report: {Path(out).name}", intro(run), sections)
    return Path(out) / "report" / "index.html"


def intro(run: Run) -> list[str]:
    """What the run is, and what the report could not find."""
    facts = [f"Run: {run.out}"]
    if run.capture:
        cams = run.capture.cameras
        facts.append(
            f"Capture: {run.capture.root} ({len(cams)} cameras, {cams[0].width}x{cams[0].height})"
        )
    if run.frames:
        count = f"{len(run.frames)} frame{'s' if len(run.frames) > 1 else ''}"
        facts.append(f"Meshes: {count} ({run.frames[0]} .. {run.frames[-1]})")
    label = run.main_track
    if label:
        track = run.tracks[label]
        facts.append(
            f"Track: {track_label(label, _method(run, label))}, {len(track.frames)} frames"
        )
    skipped = list(run.missing)
    if run.result:
        skipped += [f"eval: {part}: {why}" for part, why in run.result["skipped"].items()]
    blocks = [listing(facts)]
    if skipped:
        blocks += [paragraph("Not shown, and why:"), listing(skipped)]
    return blocks


# ------------------------------------------------------------------ sections


def joint_section(run: Run, folder: Path, options: ReportOptions) -> Section:
    section = Section("Joint errors", "joints")
    result = run.result
    name = curves.joint_error_figure(result, folder) if result else None
    if name is None:
        section.blocks.append(
            note("No joint errors: they need eval.json with ground-truth joints.")
        )
        return section
    section.blocks.append(
        figure(
            name,
            "joint error per frame",
            "Mean distance between estimated and true joints per frame, one line per tracker "
            "(the paper's Fig. 8). Shaded: the frames the scene notes as phantom volume or "
            "contact. The dotted line is the reconstruction's voxel size.",
        )
    )
    rows = comparison_rows(result)
    notes = list(result["scene"])
    header = ["track", "mean (cm)", "median (cm)", "worst (cm)", "worst frame"]
    header += [f"mean over {n.replace('_', ' ')} (cm)" for n in notes]
    header.append("median s / frame")
    section.blocks.append(
        table(
            header,
            [
                [
                    track_label(r["track"], r["method"]),
                    r["mean_cm"],
                    r["median_cm"],
                    r["worst_cm"],
                    r["worst_frame"],
                    *[r[f"{n}_mean_cm"] for n in notes],
                    r["median_seconds"],
                ]
                for r in rows
            ],
        )
    )
    return section


def reconstruction_section(run: Run, folder: Path, options: ReportOptions) -> Section:
    section = Section("Reconstruction against ground truth", "reconstruction")
    result = run.result
    name = curves.reconstruction_figure(result, folder) if result else None
    if name is None:
        section.blocks.append(note("No surface scores: they need eval.json with true meshes."))
        return section
    section.blocks.append(
        figure(
            name,
            "reconstruction scores per frame",
            "Top: distance from the reconstructed vertices to the true surface. Middle: share "
            "of the true surface the reconstruction passes near. Bottom: how well a low ZNCC "
            "singles out the wrong vertices (ROC AUC; 0.5 is chance).",
        )
    )
    keys = [
        ("frame", "frame"),
        ("vertices", "vertices"),
        ("accuracy_mean_cm", "mean distance (cm)"),
        ("accuracy_p90_cm", "90th pct (cm)"),
        ("completeness_pct", "complete (%)"),
        ("zncc_auc", "AUC of -ZNCC"),
        ("zncc_median_right", "median ZNCC, right vertices"),
        ("wrong_vertices", "wrong vertices"),
        ("unseen_vertices", "seen by < 2 cameras"),
    ]
    rows = [[r.get(k) for k, _ in keys] for r in result["reconstruction"]]
    section.blocks.append(table([h for _, h in keys], rows))
    return section


def timing_section(run: Run, folder: Path, options: ReportOptions) -> Section:
    section = Section("Time per frame", "timings")
    recon = {f: r["seconds"] for f, r in run.recon.items()}
    label = run.main_track
    tracking = track_seconds(run.tracks[label]) if label else {}
    stages = timings.stage_table(recon, tracking)
    name = timings.timing_figure(stages, folder)
    if name is None:
        section.blocks.append(note("No timings: no <frame>.json from recon and no track.json."))
        return section
    section.blocks.append(
        figure(name, "seconds per frame and stage", "Seconds per frame, stacked by stage.")
    )
    rows = [
        [stage, float(np.median(seconds)), float(np.sum(seconds))]
        for stage, seconds in stages["stages"].items()
    ]
    section.blocks.append(table(["stage", "median s / frame", "total s"], rows))
    return section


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
        truth = run.truth_mesh(frame)
        distances = distance_to_mesh(truth, mesh.vertices) if truth is not None else None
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
            f"frame {frame} ({reason}){_error_note(run, label, frame)}",
            folder,
            f"skeleton_{frame}.png",
        )
        section.blocks.append(
            figure(
                name,
                f"skeleton of frame {frame} over the images",
                f"Joints of {track_label(label, _method(run, label))} projected into "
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


# ------------------------------------------------------------------ choices


def mesh_frames_to_show(run: Run, count: int) -> list[tuple[str, str]]:
    """Frames to render, worst first, each with why it was picked: the worst reconstruction
    (largest 90th-percentile error, or without ground truth the lowest mean ZNCC), the worst
    joint error, then the first frame."""
    picks = []
    rows = run.result["reconstruction"] if run.result else []
    if rows:
        worst = max(rows, key=lambda r: r["accuracy_p90_cm"])
        picks.append(
            (worst["frame"], f"worst reconstruction (90th pct {worst['accuracy_p90_cm']:.1f} cm)")
        )
    else:
        scored = [
            (f, r["mean_zncc"]) for f, r in run.recon.items() if r.get("mean_zncc") is not None
        ]
        if scored:
            frame, value = min(scored, key=lambda fv: fv[1])
            picks.append((frame, f"lowest mean ZNCC ({value:.2f})"))
    errors = _errors(run, run.main_track)
    if errors:
        frame = max(errors, key=errors.get)
        picks.append((frame, f"worst joint error ({errors[frame]:.1f} cm)"))
    picks.append((run.frames[0], "first frame"))
    return _unique(picks, set(run.frames), count)


def skeleton_frames_to_show(run: Run, label: str, count: int) -> list[tuple[str, str]]:
    """The worst frames of the track (by joint error; by fit residual without ground truth),
    the worst of each noted set (phantom, contact), then a typical (median) frame."""
    errors = _errors(run, label)
    track = run.tracks[label]
    if errors:
        ranked = sorted(errors, key=errors.get, reverse=True)
        picks = [(ranked[0], "worst joint error")]
        for key, frames in run.result["scene"].items():
            inside = [f for f in ranked if f in frames]
            if inside:
                name = key.replace("_frames", "").replace("_", " ")
                picks.append((inside[0], f"worst {name} frame"))
        typical = ranked[len(ranked) // 2]
        picks.append((typical, "typical frame"))
    else:
        rms = {f: e["rms_m"] for f, e in zip(track.frames, track.extras) if "rms_m" in e}
        picks = [
            (f, f"largest fit residual ({100 * rms[f]:.1f} cm)")
            for f in sorted(rms, key=rms.get, reverse=True)
        ]
        picks.append((track.frames[-1], "last frame"))
    return _unique(picks, set(track.frames) & set(run.capture.frames), count)


def skeletons_at(run: Run, label: str, frame: str) -> list[skeleton_overlay.Skeleton2D]:
    """What to draw at ``frame``: the truth (widest, underneath), the track, and ICP dashed on
    top when eval ran it, so that every one stays visible where they agree."""
    skeletons = []
    if run.truth is not None and frame in run.truth.frames:
        skeletons.append(
            skeleton_overlay.Skeleton2D(
                "ground truth",
                "truth",
                run.truth.positions_of(frame),
                run.truth.parents,
                TRUTH_COLOUR,
                width=7,
                truth=True,
            )
        )
    track = run.tracks[label]
    skeletons.append(
        skeleton_overlay.Skeleton2D(
            track_label(label, _method(run, label)),
            "track" if label == "track" else label,
            track.positions_of(frame),
            track.parents,
            ESTIMATE_COLOUR,
            width=2.5,
        )
    )
    icp = run.tracks.get("icp")
    if icp is not None and label != "icp" and frame in icp.frames:
        skeletons.append(
            skeleton_overlay.Skeleton2D(
                track_label("icp", "icp"),
                "ICP",
                icp.positions_of(frame),
                icp.parents,
                METHOD_COLOURS["icp"],
                width=2.5,
                dashed=True,
            )
        )
    return skeletons


def _errors(run: Run, label: str | None) -> dict[str, float]:
    """Frame to mean joint error (cm) of a track, from eval.json; empty without."""
    track = run.result["tracks"].get(label, {}) if run.result and label else {}
    errors = track.get("errors")
    return dict(zip(errors["frames"], errors["mean_cm"])) if errors else {}


def _error_note(run: Run, label: str, frame: str) -> str:
    """ ", mean joint error: track 0.3 cm, ICP 0.8 cm" for the tracks drawn at ``frame``."""
    drawn = [(label, "track" if label == "track" else label)]
    if label != "icp":
        drawn.append(("icp", "ICP"))
    parts = []
    for name, short in drawn:
        error = _errors(run, name).get(frame)
        if error is not None:
            parts.append(f"{short} {error:.1f} cm")
    return f"\nmean joint error: {', '.join(parts)}" if parts else ""


def _method(run: Run, label: str) -> str | None:
    if run.result and label in run.result["tracks"]:
        return run.result["tracks"][label]["method"]
    return label if label != "track" else None


def _unique(picks: list[tuple[str, str]], allowed: set[str], count: int) -> list[tuple[str, str]]:
    """The first ``count`` distinct allowed frames; reasons of a repeated frame are joined."""
    reasons: dict[str, list[str]] = {}
    for frame, reason in picks:
        if frame in allowed:
            reasons.setdefault(frame, []).append(reason)
    return [(frame, "; ".join(why)) for frame, why in list(reasons.items())[:count]]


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
