"""`mvcap synth`: a named scene rendered into a new capture directory."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

from checks.numbers import counts, within
from data_tools.capture.load import load_capture
from data_tools.capture.selection import select
from data_tools.capture.summary import capture_summary
from data_tools.errors import CaptureError
from data_tools.files.atomic import replaced_folder
from data_tools.synth.registry import make_scene
from data_tools.synth.scene import stats_table, write_scene


def synthesise(
    name: str,
    out: Path,
    options: dict,
    frames: str | None = None,
    force: bool = False,
    progress: Callable[[str, int, int], None] = lambda frame, done, total: None,
    workers: int | None = 1,
    scheduler: str | None = None,
) -> str:
    """Render scene ``name`` built with ``options`` (``seed``, ``n_cameras``, ``resolution``)
    into ``out``, which is replaced only once complete; ``frames``: the scene's frames by
    number (:func:`~data_tools.capture.selection.select`); ``workers``, ``scheduler``: where
    the frames render (:func:`data_tools.parallel.runner.run_frames`). Returns the capture's
    summary and its ground-truth statistics."""
    if not 2 <= options["n_cameras"] <= 200:
        raise CaptureError(f"--cameras {options['n_cameras']}: use 2 to 200 cameras")
    within("--seed", options["seed"], counts(0, 2**32 - 1), CaptureError)
    scene = make_scene(name, **options)
    picked = [scene.frame_ids.index(f) for f in select(scene.frame_ids, frames)]
    step = picked[1] - picked[0] if len(picked) > 1 else 1
    scene = scene.select(slice(picked[0], picked[-1] + 1, step))
    done, notes = [0], []

    def rendered(frame: str) -> None:
        done[0] += 1
        progress(frame, done[0], len(scene.frame_ids))

    with replaced_folder(out, force) as tmp:
        stats = write_scene(
            scene,
            tmp,
            seed=options["seed"],
            progress=rendered,
            workers=workers,
            scheduler=scheduler,
            on_workers=notes.append,
        )
    summary = [*(f"workers      {note}" for note in notes), capture_summary(load_capture(out))]
    return "\n".join([*summary, stats_table(stats)])
