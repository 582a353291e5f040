"""`mvcap view`: a run as a Rerun recording (``.rrd``), frame by frame on one timeline.

What it holds, in mvcap's world (metres, +Z up): ``world/mesh``, each frame's mesh coloured by
ZNCC as in the report (red -1, blue +1, grey where fewer than two cameras see a vertex);
``world/skeleton/<track>``, the bones and joints of OUT/track.json and of every method track
(e.g. plain ICP from `mvcap eval --methods icp`) and the ground truth where eval.json names it;
``world/cameras/<name>``, each camera's pose and pinhole with its image of the frame (JPEG; the
lens distortion is not modelled). Timelines: ``frame`` (the frame number) and ``time`` (seconds,
from the capture's frame rate). rerun-sdk is the ``view`` extra.
"""

from __future__ import annotations

import shutil
import subprocess
import sys
from pathlib import Path

import cv2
import numpy as np

from data_tools.capture.selection import select
from data_tools.capture.timing import DEFAULT_FPS, FRAME_RATES
from data_tools.errors import CaptureError
from data_tools.evaluation.measures import views_of
from data_tools.files.atomic import temporary_path
from data_tools.files.jsonio import read_json
from data_tools.files.track import Track, read_track
from data_tools.pipeline.derived import made_from_meshes
from data_tools.pipeline.outdir import check_recording_path, locked
from data_tools.report.inputs import Run, load_run, recorded_capture
from data_tools.report.zncc_meshes import zncc_colours

TRACK_COLOURS = {"track": (230, 90, 30), "truth": (40, 170, 60), "icp": (60, 110, 230)}
OTHER_COLOUR = (150, 80, 200)
JPEG_QUALITY = 85


def write_recording(
    out: Path, path: Path, capture: Path | None = None, frames: str | None = None
) -> str:
    """Write the recording of run ``out`` to ``path`` (atomically, under OUT's lock);
    returns what to print."""
    rr = _rerun()
    out = Path(out)
    capture = capture or recorded_capture(out)
    check_recording_path(Path(path), out, capture)
    with locked(out):
        said = _written(rr, out, Path(path), capture, frames)
        made_from_meshes(out)
    return said


def _written(rr, out: Path, path: Path, capture: Path | None, frames: str | None) -> str:
    run = load_run(out, capture)
    _add_method_tracks(run)
    shown = select(_frames_of(run), frames, "--frames")
    fps = _fps(run)
    recording = rr.RecordingStream("mvcap", recording_id=str(out.resolve()))
    tmp = temporary_path(Path(path))
    try:
        recording.save(tmp)
        recording.log("world", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
        if run.capture:
            _log_cameras(rr, recording, run)
        for frame in shown:
            recording.set_time("frame", sequence=int(frame))
            recording.set_time("time", duration=(int(frame) - int(shown[0])) / fps)
            _log_frame(rr, recording, run, frame)
        recording.flush()
        recording.disconnect()
        tmp.replace(path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    size = Path(path).stat().st_size / 2**20
    return "\n".join(
        [
            f"recording    {path} ({size:.1f} MiB, {len(shown)} frames: "
            f"{'mesh, ' if run.frames else ''}{', '.join(run.tracks) or 'no'} skeletons, "
            f"{len(run.capture.cameras) if run.capture else 0} cameras)",
            f"open it with {' '.join(viewer())} {path}",
        ]
    )


def viewer() -> list[str]:
    """The command that starts the Rerun viewer: ``rerun`` on PATH, else the one installed
    beside this Python (a virtual environment's bin/), else this Python's ``-m rerun``."""
    if shutil.which("rerun"):
        return ["rerun"]
    beside = shutil.which("rerun", path=str(Path(sys.executable).parent))
    return [beside] if beside else [sys.executable, "-m", "rerun"]


def open_viewer(path: Path) -> None:
    """Start the Rerun viewer on ``path`` (needs a display)."""
    subprocess.Popen([*viewer(), str(path)])


def _rerun():
    try:
        import rerun
    except ImportError:
        raise CaptureError(
            "mvcap view needs rerun-sdk: pip install 'mvcap[view]' (or pip install rerun-sdk)"
        ) from None
    return rerun


def _add_method_tracks(run: Run) -> None:
    """OUT/methods/<name>/track.json (`mvcap eval --methods`) that eval.json does not list."""
    for path in sorted((run.out / "methods").glob("*/track.json")):
        run.tracks.setdefault(path.parent.name, read_track(path))
    if run.truth is not None:
        run.tracks["truth"] = run.truth


def _frames_of(run: Run) -> list[str]:
    frames = set(run.frames).union(*(track.frames for track in run.tracks.values()))
    if not frames:
        raise CaptureError(f"{run.out}: nothing to show: no meshes/ and no track.json")
    return sorted(frames, key=int)


def _fps(run: Run) -> float:
    """Frame numbers per second: track.json's (the rate its motion files use), else the
    capture's, else the default."""
    path = run.out / "track.json"
    data = read_json(path) if path.is_file() else None
    fps = data.get("fps") if isinstance(data, dict) else None
    if FRAME_RATES.holds(fps):
        return float(fps)
    return run.capture.fps if run.capture else DEFAULT_FPS


def _log_cameras(rr, recording, run: Run) -> None:
    for cam in run.capture.cameras:
        entity = f"world/cameras/{cam.name}"
        recording.log(entity, rr.Transform3D(translation=cam.centre, mat3x3=cam.R.T), static=True)
        pinhole = rr.Pinhole(image_from_camera=cam.K, resolution=[cam.width, cam.height])
        recording.log(entity, pinhole, static=True)


def _log_frame(rr, recording, run: Run, frame: str) -> None:
    if frame in run.frames:
        mesh = run.mesh(frame)
        colours = None
        if "zncc" in mesh.attributes:
            colours = zncc_colours(np.asarray(mesh.attributes["zncc"]), views_of(mesh))
        recording.log(
            "world/mesh",
            rr.Mesh3D(
                vertex_positions=mesh.vertices,
                triangle_indices=mesh.faces,
                vertex_normals=mesh.normals,
                vertex_colors=None if colours is None else (255 * colours).astype(np.uint8),
            ),
        )
    for label, track in run.tracks.items():
        if frame in track.frames:
            _log_skeleton(rr, recording, label, track, frame)
    if run.capture and frame in run.capture.frames:
        for cam in run.capture.camera_names:
            image = cv2.cvtColor(run.capture.image(cam, frame), cv2.COLOR_RGB2BGR)
            _, jpeg = cv2.imencode(".jpg", image, [cv2.IMWRITE_JPEG_QUALITY, JPEG_QUALITY])
            entity = f"world/cameras/{cam}/image"
            recording.log(entity, rr.EncodedImage(contents=jpeg.tobytes(), media_type="image/jpeg"))


def _log_skeleton(rr, recording, label: str, track: Track, frame: str) -> None:
    joints = track.positions_of(frame)
    bones = [(p, j) for j, p in enumerate(track.parents) if p >= 0]
    colour = TRACK_COLOURS.get(label, OTHER_COLOUR)
    entity = f"world/skeleton/{label}"
    recording.log(
        f"{entity}/bones", rr.LineStrips3D([joints[[p, j]] for p, j in bones], colors=colour)
    )
    recording.log(
        f"{entity}/joints",
        rr.Points3D(joints, colors=colour, radii=0.012, labels=list(track.joints)),
    )
