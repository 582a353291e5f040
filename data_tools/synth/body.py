"""An articulated body of textured capsules, one per bone of a skeleton."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from data_tools.synth.texture import FaceTexture, SolidTexture
from recon.mesh import Mesh
from tracking.capsules import capsule_mesh, nearest_on_segment, segment_distance
from tracking.kinematics import bone_transforms, joint_positions
from tracking.skeleton import Skeleton


@dataclass(frozen=True)
class Pose:
    """Root joint position ``(3,)`` (metres) and world joint rotations ``(J, 3, 3)``."""

    root: np.ndarray
    rotations: np.ndarray


@dataclass(frozen=True, eq=False)
class CapsuleBody:
    """Capsules around the bones of ``skeleton`` (its reference pose), one texture per bone.

    Attributes:
        skeleton: the reference pose in which the textures are defined.
        radii: ``(B,)`` capsule radius per bone, metres.
        textures: one texture per bone (:class:`SolidTexture`, or the head's
            :class:`FaceTexture`), in reference coordinates.
        reach: ``(B,)`` metres each capsule's axis goes on past its bone's child joint (a
            hand beyond the palm's centre); ``None``: it ends there.
    """

    skeleton: Skeleton
    radii: np.ndarray
    textures: tuple[SolidTexture | FaceTexture, ...]
    reach: np.ndarray | None = None

    @property
    def segments(self) -> np.ndarray:
        """``(B, 2, 3)`` reference end points of each capsule's axis."""
        return self._reaching(self.skeleton.positions[self.skeleton.bones])

    def _reaching(self, segments: np.ndarray) -> np.ndarray:
        if self.reach is None:
            return segments
        axis = segments[:, 1] - segments[:, 0]
        axis /= np.maximum(np.linalg.norm(axis, axis=1, keepdims=True), 1e-12)
        return np.stack([segments[:, 0], segments[:, 1] + self.reach[:, None] * axis], axis=1)

    def transforms(self, pose: Pose) -> tuple[np.ndarray, np.ndarray]:
        return bone_transforms(self.skeleton, pose.root, pose.rotations)

    def joints(self, pose: Pose) -> np.ndarray:
        """``(J, 3)`` posed joint positions, metres."""
        return joint_positions(self.skeleton, pose.root, pose.rotations)

    def posed_segments(self, pose: Pose) -> np.ndarray:
        """``(B, 2, 3)`` posed end points of each capsule's axis."""
        return self._reaching(self.joints(pose)[self.skeleton.bones])

    def reference_meshes(self, edge: float) -> list[tuple[np.ndarray, np.ndarray]]:
        """One closed capsule mesh per bone in reference coordinates, edges about ``edge``."""
        return [capsule_mesh(a, b, r, edge) for (a, b), r in zip(self.segments, self.radii)]

    def signed_distance(self, points: np.ndarray, pose: Pose) -> np.ndarray:
        """``(N,)`` signed distance (metres, negative inside) from posed points to the body."""
        return self.part_distances(points, pose).min(axis=1)

    def part_distances(self, points: np.ndarray, pose: Pose) -> np.ndarray:
        """``(N, B)`` signed distance from each point to each posed capsule."""
        segments = self.posed_segments(pose)
        return np.stack(
            [segment_distance(points, a, b) - r for (a, b), r in zip(segments, self.radii)], axis=1
        )

    def reference_normals(self, points: np.ndarray, bone: int) -> np.ndarray:
        """Outward unit normals ``(N, 3)`` of capsule ``bone`` at reference points near it."""
        a, b = self.segments[bone]
        n = points - nearest_on_segment(points, a, b)
        return n / np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-12)

    def surface_mesh(self, pose: Pose, edge: float) -> Mesh:
        """The posed outer surface: each capsule's triangles that reach outside all the others.

        Triangles that straddle the intersection of two capsules are kept, so the surface has
        no gaps along the seams (at the price of slivers up to one edge deep inside the other
        capsule). Vertices carry their bone in the ``part`` attribute and exact capsule normals.
        """
        R, t = self.transforms(pose)
        vertices, faces, normals, parts, offset = [], [], [], [], 0
        for bone, (v, f) in enumerate(self.reference_meshes(edge)):
            vertices.append(v @ R[bone].T + t[bone])
            normals.append(self.reference_normals(v, bone) @ R[bone].T)
            faces.append(f + offset)
            parts.append(np.full(len(v), bone, dtype=np.int32))
            offset += len(v)
        mesh = Mesh(
            np.vstack(vertices),
            np.vstack(faces),
            np.vstack(normals),
            {"part": np.concatenate(parts)},
        )
        distances = self.part_distances(mesh.vertices, pose)
        distances[np.arange(mesh.n_vertices), mesh.attributes["part"]] = np.inf
        outside = distances.min(axis=1) > 0
        return mesh.submesh(outside[mesh.faces].any(axis=1))
