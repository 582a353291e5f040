"""A synthetic scene (body, motion, cameras) and how it is written as a capture."""

from __future__ import annotations

import uuid
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from data_tools.capture.timing import write_fps
from data_tools.files.images import write_image
from data_tools.files.jsonio import write_json
from data_tools.files.skeleton import write_skeleton
from data_tools.files.track import Track, write_track
from data_tools.parallel.memory import worker_bytes
from data_tools.parallel.runner import run_frames
from data_tools.synth.body import CapsuleBody, Pose
from data_tools.synth.measure import part_gap, phantom_volume
from data_tools.synth.render import BodyRenderer, Lighting
from recon.calibration import write_colmap_text
from recon.camera import Camera
from recon.mesh_io import write_ply
from tracking.skeleton import Skeleton

# A rendering worker's resident memory on top of its libraries: 880 MiB in all for 15 cameras
# at 1024x768 (the cameras' pixel rays, the ray-cast buffers), about 40 bytes a camera pixel.
SYNTH_BYTES_PER_PIXEL = 40


@dataclass
class SynthScene:
    """Everything needed to render a synthetic capture.

    Attributes:
        non_adjacent: bone pairs whose gap is reported per frame (contact between body parts
            that are not joined).
        notes: what the scene is designed to show (e.g. the frames meant to be in contact).
        fps: frame numbers per second, declared in the capture's capture.json (``None``: the
            scene has no time base and declares none).
    """

    name: str
    body: CapsuleBody
    poses: list[Pose]
    cameras: list[Camera]
    frame_ids: list[str]
    non_adjacent: list[tuple[int, int]]
    notes: dict = field(default_factory=dict)
    fps: float | None = None

    def select(self, frames: slice) -> SynthScene:
        return SynthScene(
            self.name,
            self.body,
            self.poses[frames],
            self.cameras,
            self.frame_ids[frames],
            self.non_adjacent,
            self.notes,
            self.fps,
        )


@dataclass(frozen=True)
class FrameStats:
    """Ground truth of one rendered frame: the smallest gap between non-adjacent parts
    (metres, negative where they overlap) and the phantom volume (litres)."""

    frame: str
    min_gap: float
    phantom_litres: float


def stats_table(stats: list[FrameStats]) -> str:
    """The per-frame gaps and phantom volumes as a table for the terminal."""
    rows = [
        "frame   min gap between non-adjacent parts   phantom volume (outside the body,"
        " inside every silhouette)"
    ]
    rows += [
        f"{s.frame}  {100 * s.min_gap:8.2f} cm{'  (contact)' if s.min_gap < 0.01 else '':11}"
        f"          {s.phantom_litres:6.1f} L"
        for s in stats
    ]
    return "\n".join(rows)


def write_scene(
    scene: SynthScene,
    out: Path,
    seed: int = 0,
    lighting: Lighting | None = None,
    mesh_edge: float = 0.01,
    progress=None,
    workers: int | None = 1,
    scheduler: str | None = None,
    on_workers=lambda note: None,
) -> list[FrameStats]:
    """Render ``scene`` and write it as a capture in ``out`` (see docs/capture-format.md).

    Frames are rendered one task each (:func:`data_tools.parallel.runner.run_frames`:
    ``workers`` local processes, ``1`` in this process, or a Dask ``scheduler`` whose workers
    write ``out`` at the same path); each frame's noise comes from its own stream, seeded by
    ``seed`` and the frame id, so the images do not depend on how the frames are spread.
    ``progress(frame)`` is called as each frame is written; ``on_workers`` is told why
    fewer local workers start than asked for.

    Returns the per-frame ground-truth statistics, also saved in ``ground_truth/scene.json``.
    """
    out = Path(out)
    lighting = lighting or Lighting()
    for sub in ("calibration", "ground_truth/meshes"):
        (out / sub).mkdir(parents=True, exist_ok=True)
    write_colmap_text(scene.cameras, out / "calibration")
    if scene.fps is not None:
        write_fps(out, scene.fps)
    args = (scene, uuid.uuid4().hex, out, seed, lighting, mesh_edge)
    by_frame = {}
    pixels = sum(cam.width * cam.height for cam in scene.cameras)
    need = worker_bytes(pixels, SYNTH_BYTES_PER_PIXEL)
    frames = scene.frame_ids
    for stats in run_frames(
        _render_frame, frames, args, workers, scheduler, "synth", need, on_workers
    ):
        by_frame[stats.frame] = stats
        if progress:
            progress(stats.frame)
    stats = [by_frame[frame] for frame in scene.frame_ids]
    _write_ground_truth(scene, out, stats)
    return stats


def _render_frame(frame, scene, token, out, seed, lighting, mesh_edge) -> FrameStats:
    """One frame's images, masks and true mesh written into ``out``; its statistics."""
    renderer, cameras = _renderer(scene, token)
    pose = scene.poses[scene.frame_ids.index(frame)]
    rng = np.random.default_rng([seed, 1, *frame.encode()])
    views = renderer.render(pose, cameras, lighting, rng)
    for cam, (rgb, mask) in zip(cameras, views):
        write_image(out / "images" / cam.name / f"{frame}.png", rgb)
        write_image(out / "masks" / cam.name / f"{frame}.png", mask.astype(np.uint8) * 255)
    write_ply(
        out / "ground_truth" / "meshes" / f"{frame}.ply", scene.body.surface_mesh(pose, mesh_edge)
    )
    gaps = [part_gap(scene.body, pose, a, b) for a, b in scene.non_adjacent]
    masks = [mask for _, mask in views]
    return FrameStats(
        frame,
        min(gaps) if gaps else float("inf"),
        1000 * phantom_volume(scene.body, pose, cameras, masks),
    )


_RENDERERS: dict[str, tuple[BodyRenderer, list[Camera]]] = {}


def _renderer(scene: SynthScene, token: str) -> tuple[BodyRenderer, list[Camera]]:
    """The scene's renderer and cameras, kept per process for the frames of one
    :func:`write_scene` (``token``): the cameras cache their pixel rays, which take about as
    long as a frame."""
    if token not in _RENDERERS:
        _RENDERERS.clear()
        _RENDERERS[token] = (BodyRenderer(scene.body), list(scene.cameras))
    return _RENDERERS[token]


def _write_ground_truth(scene: SynthScene, out: Path, stats: list[FrameStats]) -> None:
    skeleton = scene.body.skeleton
    positions = np.stack([scene.body.joints(pose) for pose in scene.poses])
    write_skeleton(out / "skeleton.json", Skeleton(skeleton.names, skeleton.parents, positions[0]))
    track = Track(list(skeleton.names), skeleton.parents.tolist(), scene.frame_ids, positions)
    write_track(out / "ground_truth" / "joints.json", track)
    write_json(
        out / "ground_truth" / "scene.json",
        {
            "scene": scene.name,
            "units": "m",
            "bones": [[int(p), int(c)] for p, c in skeleton.bones],
            "radii": scene.body.radii.tolist(),
            "reference_joints": skeleton.positions.tolist(),
            "non_adjacent": [list(pair) for pair in scene.non_adjacent],
            "notes": scene.notes,
            "frames": [
                {
                    "frame": s.frame,
                    "root": pose.root.tolist(),
                    "rotations": pose.rotations.tolist(),
                    "min_gap_m": s.min_gap,
                    "phantom_litres": s.phantom_litres,
                }
                for s, pose in zip(stats, scene.poses)
            ],
        },
    )
