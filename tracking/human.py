"""mvcap's human skeleton: 16 joints, their tree, and a template body to start fits from.

The joints are those of the synthetic humanoid and of the BVH retargeting, placed as a
character rig places them (iClone's, CMU's, SMPL's): the pelvis (the root) just over the hips'
midpoint, 4 % of the way from the hips to the shoulders; the chest at the small of the back, 28 %
of the way up, where the spine bends (the bone from the pelvis to it is the lower torso, the
one from it to the neck the upper torso, rigid as the rib cage is); the neck at the base of the
neck, 30 % of the way from the shoulders to the head; the head's centre, shoulders, elbows,
hands (the palm's centre), hips, knees and ankles. The template stands upright along +Z,
facing -Y with its left on +X, in a relaxed A-pose (arms 40 degrees out from the vertical),
1.75 m tall, feet on z = 0.
"""

from __future__ import annotations

import numpy as np

from tracking.capsules import capsule_mesh, segment_distances
from tracking.skeleton import Skeleton

HEIGHT = 1.75  # metres: the template's height, from the soles to the top of the head

# name: (parent, template position (metres), radius of the bone ending here (metres))
TEMPLATE = {
    "pelvis": (None, (0.0, 0.0, 0.90), 0.0),
    "chest": ("pelvis", (0.0, 0.0, 1.03), 0.13),
    "neck": ("chest", (0.0, 0.0, 1.49), 0.11),
    "head": ("neck", (0.0, 0.0, 1.65), 0.10),
    "l_shoulder": ("chest", (0.19, 0.0, 1.42), 0.06),
    "l_elbow": ("l_shoulder", (0.383, 0.0, 1.190), 0.045),
    "l_hand": ("l_elbow", (0.601, 0.0, 0.930), 0.04),
    "r_shoulder": ("chest", (-0.19, 0.0, 1.42), 0.06),
    "r_elbow": ("r_shoulder", (-0.383, 0.0, 1.190), 0.045),
    "r_hand": ("r_elbow", (-0.601, 0.0, 0.930), 0.04),
    "l_hip": ("pelvis", (0.12, 0.0, 0.88), 0.08),
    "l_knee": ("l_hip", (0.12, 0.0, 0.47), 0.07),
    "l_ankle": ("l_knee", (0.12, 0.0, 0.06), 0.055),
    "r_hip": ("pelvis", (-0.12, 0.0, 0.88), 0.08),
    "r_knee": ("r_hip", (-0.12, 0.0, 0.47), 0.07),
    "r_ankle": ("r_knee", (-0.12, 0.0, 0.06), 0.055),
}
NAMES = tuple(TEMPLATE)
PARENTS = {name: parent for name, (parent, _, _) in TEMPLATE.items()}


def other_side(name: str) -> str:
    """The joint on the other side (``l_hand`` -> ``r_hand``); a joint of the midline itself."""
    side, _, part = name.partition("_")
    return {"l": f"r_{part}", "r": f"l_{part}"}.get(side, name) if part else name


# Each joint's index in the mirror image of mvcap's human (left and right exchanged).
MIRRORED = tuple(NAMES.index(other_side(name)) for name in NAMES)


def human_template(height: float = HEIGHT) -> tuple[Skeleton, np.ndarray]:
    """The template skeleton scaled to ``height`` (metres, feet on z = 0) and its ``(B,)``
    bone radii (metres), bones in :attr:`Skeleton.bones` order."""
    scale = height / HEIGHT
    positions = scale * np.array([p for _, p, _ in TEMPLATE.values()])
    parents = [-1 if p is None else NAMES.index(p) for p in PARENTS.values()]
    skeleton = Skeleton(NAMES, parents, positions)
    radii = scale * np.array([TEMPLATE[NAMES[c]][2] for _, c in skeleton.bones])
    return skeleton, radii


def capsule_surface(
    skeleton: Skeleton, radii: np.ndarray, edge: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The outer surface of a capsule per bone: ``vertices (N, 3)``, outward ``normals
    (N, 3)``, ``faces (F, 3)``, without the vertices inside another capsule (and the faces that
    use them), meshed at about ``edge`` metres."""
    segments = skeleton.positions[skeleton.bones]
    parts, offset = [], 0
    for b, ((a, c), radius) in enumerate(zip(segments, radii)):
        points, faces = capsule_mesh(a, c, radius, edge)
        others = np.delete(np.arange(len(radii)), b)
        keep = ~(segment_distances(points, segments[others]) < radii[others] - 1e-9).any(axis=1)
        axis = c - a
        along = np.clip((points - a) @ axis / (axis @ axis), 0, 1)
        outward = points - (a + along[:, None] * axis)
        outward /= np.linalg.norm(outward, axis=1, keepdims=True)
        remap = np.cumsum(keep) - 1 + offset
        parts.append((points[keep], outward[keep], remap[faces[keep[faces].all(axis=1)]]))
        offset += int(keep.sum())
    vertices, normals, faces = (np.concatenate(column) for column in zip(*parts))
    return vertices, normals, faces.reshape(-1, 3)
