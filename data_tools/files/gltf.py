"""glTF 2.0 binary (``.glb``): the skin-bone model as a skinned mesh with the tracked motion.

Written with pygltflib, in glTF's axes and units (+Y up, metres; see
:mod:`data_tools.files.motion`): one node per joint (the rest pose: translation from the parent,
no rotation), the mesh skinned to them (each vertex has weight 1 on the joint that starts its
bone, whose inverse bind matrix undoes the joint's rest position), and one animation: the root
node's translation and every joint node's rotation relative to its parent, one keyframe per
frame at the frame's time. A vertex colour (``COLOR_0``) can carry a per-vertex quantity.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pygltflib as gl
from scipy.spatial.transform import Rotation

from data_tools.files.atomic import write_bytes
from data_tools.files.motion import AXES, Motion, in_axes


@dataclass(frozen=True, eq=False)
class SkinnedMesh:
    """Attributes (mvcap's axes, metres, in the skeleton's reference pose):
    vertices, normals: ``(N, 3) float``; faces: ``(F, 3) int`` triangles.
    joints: ``(N,) int`` the joint each vertex moves with (the start of its bone).
    colours: ``(N, 3) float`` linear RGB in [0, 1], or ``None``.
    """

    vertices: np.ndarray
    normals: np.ndarray
    faces: np.ndarray
    joints: np.ndarray
    colours: np.ndarray | None = None


class _Blob:
    """The binary chunk: buffer views and accessors appended one array at a time."""

    def __init__(self, gltf: gl.GLTF2):
        self.gltf, self.data = gltf, bytearray()

    def add(self, array: np.ndarray, kind: str, target: int | None = None, bounds=False) -> int:
        """Append ``array`` (rows of ``kind``: SCALAR, VEC3, VEC4, MAT4); its accessor's index."""
        component = {
            np.dtype(np.float32): gl.FLOAT,
            np.dtype(np.uint32): gl.UNSIGNED_INT,
            np.dtype(np.uint16): gl.UNSIGNED_SHORT,
        }[array.dtype]
        self.data += b"\0" * (-len(self.data) % 4)
        view = gl.BufferView(
            buffer=0, byteOffset=len(self.data), byteLength=array.nbytes, target=target
        )
        self.data += np.ascontiguousarray(array).tobytes()
        self.gltf.bufferViews.append(view)
        rows = array.reshape(len(array), -1)
        accessor = gl.Accessor(
            bufferView=len(self.gltf.bufferViews) - 1,
            componentType=component,
            count=len(array),
            type=kind,
            min=rows.min(axis=0).tolist() if bounds else None,
            max=rows.max(axis=0).tolist() if bounds else None,
        )
        self.gltf.accessors.append(accessor)
        return len(self.gltf.accessors) - 1


def write_glb(path: Path, motion: Motion, mesh: SkinnedMesh) -> None:
    """Write ``motion`` (mvcap's axes, metres) and ``mesh`` skinned to it as one ``.glb`` file,
    through a temporary file and a rename."""
    motion = in_axes(motion, up="y")
    A = AXES["y"]
    sk = motion.skeleton
    gltf = gl.GLTF2(asset=gl.Asset(generator="mvcap", version="2.0"))
    blob = _Blob(gltf)
    for j, (name, parent) in enumerate(zip(sk.names, sk.parents)):
        offset = sk.positions[j] - (sk.positions[parent] if parent >= 0 else 0)
        children = np.flatnonzero(sk.parents == j).tolist()
        gltf.nodes.append(gl.Node(name=name, translation=offset.tolist(), children=children))
    attributes = gl.Attributes(
        POSITION=blob.add((mesh.vertices @ A.T).astype(np.float32), "VEC3", gl.ARRAY_BUFFER, True),
        NORMAL=blob.add((mesh.normals @ A.T).astype(np.float32), "VEC3", gl.ARRAY_BUFFER),
        JOINTS_0=blob.add(_one_joint(mesh.joints), "VEC4", gl.ARRAY_BUFFER),
        WEIGHTS_0=blob.add(_one_weight(len(mesh.joints)), "VEC4", gl.ARRAY_BUFFER),
    )
    if mesh.colours is not None:
        attributes.COLOR_0 = blob.add(mesh.colours.astype(np.float32), "VEC3", gl.ARRAY_BUFFER)
    faces = blob.add(mesh.faces.astype(np.uint32).ravel(), "SCALAR", gl.ELEMENT_ARRAY_BUFFER)
    material = gl.Material(
        pbrMetallicRoughness=gl.PbrMetallicRoughness(metallicFactor=0.0, roughnessFactor=0.9),
        doubleSided=True,
    )
    gltf.materials.append(material)
    gltf.meshes.append(
        gl.Mesh(
            name="model",
            primitives=[gl.Primitive(attributes=attributes, indices=faces, material=0)],
        )
    )
    inverse_bind = np.tile(np.eye(4, dtype=np.float32), (sk.n_joints, 1, 1))
    inverse_bind[:, :3, 3] = -sk.positions
    ibm = blob.add(np.swapaxes(inverse_bind, 1, 2).reshape(-1, 16), "MAT4")  # column-major
    gltf.skins.append(gl.Skin(inverseBindMatrices=ibm, joints=list(range(sk.n_joints)), skeleton=0))
    gltf.nodes.append(gl.Node(name="model", mesh=0, skin=0))
    gltf.scenes.append(gl.Scene(nodes=[0, sk.n_joints]))
    gltf.scene = 0
    gltf.animations.append(_animation(blob, motion))
    gltf.buffers.append(gl.Buffer(byteLength=len(blob.data)))
    gltf.set_binary_blob(bytes(blob.data))
    write_bytes(path, b"".join(gltf.save_to_bytes()))


def _animation(blob: _Blob, motion: Motion) -> gl.Animation:
    times = blob.add(motion.times.astype(np.float32), "SCALAR", bounds=True)
    animation = gl.Animation(name="track")

    def channel(node: int, path: str, values: np.ndarray, kind: str) -> None:
        output = blob.add(values.astype(np.float32), kind)
        animation.samplers.append(gl.AnimationSampler(input=times, output=output))
        target = gl.AnimationChannelTarget(node=node, path=path)
        animation.channels.append(
            gl.AnimationChannel(sampler=len(animation.samplers) - 1, target=target)
        )

    channel(0, "translation", motion.roots, "VEC3")
    for j in range(motion.skeleton.n_joints):
        channel(
            j, "rotation", _continuous(Rotation.from_matrix(motion.local[:, j]).as_quat()), "VEC4"
        )
    return animation


def _continuous(quaternions: np.ndarray) -> np.ndarray:
    """``(T, 4)`` with signs chosen so that each is within 90 degrees of the one before (the
    same rotations), so that players interpolate the short way."""
    out = quaternions.copy()
    for t in range(1, len(out)):
        if out[t] @ out[t - 1] < 0:
            out[t] = -out[t]
    return out


def _one_joint(joints: np.ndarray) -> np.ndarray:
    out = np.zeros((len(joints), 4), dtype=np.uint16)
    out[:, 0] = joints
    return out


def _one_weight(n: int) -> np.ndarray:
    out = np.zeros((n, 4), dtype=np.float32)
    out[:, 0] = 1.0
    return out
