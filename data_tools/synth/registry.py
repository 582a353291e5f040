"""The scenes `mvcap synth` renders, by name; each is imported only when asked for, so that
listing them costs nothing."""

from __future__ import annotations

from typing import TYPE_CHECKING

from data_tools.errors import CaptureError

if TYPE_CHECKING:
    from data_tools.synth.scene import SynthScene

SCENES = {
    "paper-cg": "the paper's three-arm benchmark",
    "humanoid": "a 16-joint capsule human",
    "bvh": "the capsule human driven by a BVH motion-capture clip",
}


def make_scene(name: str, **options) -> SynthScene:
    """The scene ``name`` built with ``options`` (``seed``, ``n_cameras``, ``resolution``;
    for ``bvh`` also ``clip``, ``start``, ``stop``, ``step``)."""
    if name == "paper-cg":
        from data_tools.synth.paper_cg import make_paper_cg

        return make_paper_cg(**options)
    if name == "humanoid":
        from data_tools.synth.humanoid import make_humanoid

        return make_humanoid(**options)
    if name == "bvh":
        from data_tools.synth.bvh_scene import make_bvh_scene

        return make_bvh_scene(**options)
    raise CaptureError(f"unknown scene {name!r} (known: {', '.join(SCENES)})")
