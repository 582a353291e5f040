"""Run inside Blender's Python (``bpy``): import a BVH or glTF file with Blender's own importer
and print the world position of every joint at every imported frame, as JSON on the last line.

    python probe.py SPEC.json

SPEC: ``{"path": FILE, "format": "bvh" | "glb", "options": {importer keywords},
"joints": [[bone name, "head" | "tail"], ...], "fps": N}``; a joint is the head of its bone,
or the tail of its parent's bone (a BVH End Site).
"""

from __future__ import annotations

import json
import sys

import bpy


def keyframes(armature) -> list[float]:
    """The frames that hold keys of the armature's action, in order."""
    action = armature.animation_data.action
    frames = set()
    for curve in _fcurves(action, armature):
        frames.update(round(point.co[0], 4) for point in curve.keyframe_points)
    return sorted(frames)


def _fcurves(action, armature):
    """An action's curves: ``action.fcurves`` before Blender 4.4, channelbag layers since."""
    if hasattr(action, "fcurves") and len(action.fcurves):
        return list(action.fcurves)
    curves = []
    for layer in action.layers:
        for strip in layer.strips:
            slot = armature.animation_data.action_slot
            bag = strip.channelbag(slot) if slot is not None else None
            curves.extend(bag.fcurves if bag is not None else [])
    return curves


def main(spec_path: str) -> None:
    with open(spec_path, encoding="utf-8") as fh:
        spec = json.load(fh)
    bpy.ops.wm.read_factory_settings(use_empty=True)
    scene = bpy.context.scene
    scene.render.fps = int(spec["fps"])
    if spec["format"] == "bvh":
        bpy.ops.import_anim.bvh(filepath=spec["path"], **spec["options"])
    else:
        bpy.ops.import_scene.gltf(filepath=spec["path"], **spec["options"])
    armature = next(o for o in scene.objects if o.type == "ARMATURE")
    frames = keyframes(armature)
    positions = []
    for frame in frames:
        whole = int(frame // 1)
        scene.frame_set(whole, subframe=frame - whole)
        bones = armature.pose.bones
        world = armature.matrix_world
        positions.append([list(world @ getattr(bones[name], end)) for name, end in spec["joints"]])
    print(json.dumps({"version": bpy.app.version_string, "frames": frames, "positions": positions}))


if __name__ == "__main__":
    main(sys.argv[1])
