"""A synthetic scene (body, motion, cameras) and how it is written as a capture."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from data_tools.capture.timing import write_fps
from data_tools.files.images import write_image
from data_tools.files.jsonio import write_json
from data_tools.files.skeleton import write_skeleton
from data_tools.files.track import Track, write_track
from data_tools.synth.body import CapsuleBody, Pose
from data_tools.synth.measure import part_gap, phantom_volume
from data_tools.synth.render import BodyRenderer, Lighting
from recon.calibration import write_colmap_text
from recon.camera import Camera
from recon.mesh_io import write_ply
from tracking.skeleton import Skeleton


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
) -> list[FrameStats]:
    """Render ``scene`` and write it as a capture in ``out`` (see docs/capture-format.md).

    Returns the per-frame ground-truth statistics, also saved in ``ground_truth/scene.json``.
    """
    out = Path(out)
    lighting = lighting or Lighting()
    rng = np.random.default_rng([seed, 1])
    renderer = BodyRenderer(scene.body)
    for sub in ("calibration", "ground_truth/meshes"):
        (out / sub).mkdir(parents=True, exist_ok=True)
    write_colmap_text(scene.cameras, out / "calibration")
    if scene.fps is not None:
        write_fps(out, scene.fps)
    stats = []
    for frame, pose in zip(scene.frame_ids, scene.poses):
        views = renderer.render(pose, scene.cameras, lighting, rng)
        for cam, (rgb, mask) in zip(scene.cameras, views):
            write_image(out / "images" / cam.name / f"{frame}.png", rgb)
            write_image(out / "masks" / cam.name / f"{frame}.png", mask.astype(np.uint8) * 255)
        write_ply(
            out / "ground_truth" / "meshes" / f"{frame}.ply",
            scene.body.surface_mesh(pose, mesh_edge),
        )
        masks = [mask for _, mask in views]
        gaps = [part_gap(scene.body, pose, a, b) for a, b in scene.non_adjacent]
        stats.append(
            FrameStats(
                frame,
                min(gaps) if gaps else float("inf"),
                1000 * phantom_volume(scene.body, pose, scene.cameras, masks),
            )
        )
        if progress:
            progress(frame)
    _write_ground_truth(scene, out, stats)
    return stats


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
