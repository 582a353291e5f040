"""The summary `mvcap info` (and `mvcap synth`) print of a capture."""

from __future__ import annotations

import numpy as np

from data_tools.capture.load import Capture


def capture_summary(capture: Capture) -> str:
    cams = capture.cameras
    sizes = sorted({f"{c.width}x{c.height}" for c in cams})
    centres = np.stack([c.centre for c in cams])
    spread = np.linalg.norm(centres - centres.mean(axis=0), axis=1)
    lines = [
        f"capture      {capture.root}",
        f"calibration  {capture.calibration_source} ({len(cams)} cameras"
        f"{', with lens distortion' if any(c.is_distorted for c in cams) else ''})",
        f"cameras      {_names(capture.camera_names)}",
        f"resolution   {', '.join(sizes)}",
        f"camera ring  {spread.min():.2f}-{spread.max():.2f} m from the rig centre, "
        f"heights {centres[:, 2].min():.2f}-{centres[:, 2].max():.2f} m",
        f"frames       {len(capture.frames)} ({capture.frames[0]} .. {capture.frames[-1]})",
        f"frame rate   {_rate(capture)}",
        f"masks        {'yes' if capture.has_masks else 'no (run mvcap ingest)'}",
    ]
    if capture.pending:
        lines.append(
            f"left out     {len(capture.pending)} frame(s) `mvcap ingest` has not finished "
            f"({_names(list(capture.pending))}): run it again"
        )
    sk = capture.skeleton
    if sk is None:
        lines.append("skeleton     none (skeleton.json missing: tracking needs one)")
    else:
        lengths = np.linalg.norm(
            sk.positions[sk.bones[:, 1]] - sk.positions[sk.bones[:, 0]], axis=1
        )
        lines.append(
            f"skeleton     {sk.n_joints} joints, {len(lengths)} bones "
            f"({lengths.min():.2f}-{lengths.max():.2f} m), root {sk.names[0]!r}"
        )
    lines.append(f"ground truth {'yes' if capture.ground_truth else 'no'}")
    return "\n".join(lines)


def _rate(capture: Capture) -> str:
    """The frame rate and where it comes from; frames every k numbers are fps / k per second."""
    numbers = np.array([int(f) for f in capture.frames])
    step = int(np.median(np.diff(numbers))) if len(numbers) > 1 else 1
    source = "capture.json" if capture.declared_fps is not None else "default: no capture.json"
    every = f", frames every {step} numbers: {capture.fps / step:g} per second" if step > 1 else ""
    return f"{capture.fps:g} frame numbers per second ({source}){every}"


def _names(names: list[str], shown: int = 6) -> str:
    if len(names) <= shown:
        return ", ".join(names)
    return ", ".join(names[: shown // 2]) + ", ..., " + ", ".join(names[-(shown // 2) :])
