"""What the provenance of OUT's meshes costs: the digests a run computes per frame, against the
reconstruction of that frame, in one run.

    python -m bench provenance [--cameras 6] [--resolution 320x240] [--frames 0:8]
                               [--voxel 0.03] [--repeat 5]

Renders paper-cg (``--cameras``, ``--resolution``, ``--frames``) and reconstructs every frame
with `mvcap recon` in this process at ``--voxel`` (the baseline: seconds per frame). Then,
``--repeat`` times each and keeping the fastest, per frame: the digest of its inputs (every
camera's image and mask, the calibration, the options:
:func:`data_tools.reconstruction.provenance.frame_inputs`), the check that lets a frame be kept
(:func:`data_tools.reconstruction.files.frame_complete`: its record and the digests of its PLY
and visibility), and a whole `mvcap recon` that keeps every frame. The ratios to the
reconstruction are what a run pays for provenance: per frame reconstructed, the inputs digest
(its task computes it again for the record); per frame kept, the digest and the check.
"""

from __future__ import annotations

import argparse
import contextlib
import io
import statistics
import tempfile
import time
from dataclasses import replace
from pathlib import Path

from bench.common import save
from data_tools.capture.load import load_capture
from data_tools.cli import main as mvcap
from data_tools.reconstruction.files import frame_complete
from data_tools.reconstruction.options import ReconOptions
from data_tools.reconstruction.provenance import frame_inputs


def main(argv: list[str]) -> None:
    parser = argparse.ArgumentParser(prog="python -m bench provenance")
    parser.add_argument("--cameras", type=int, default=6)
    parser.add_argument("--resolution", default="320x240")
    parser.add_argument("--frames", default="0:8")
    parser.add_argument("--voxel", type=float, default=0.03)
    parser.add_argument("--repeat", type=int, default=5)
    args = parser.parse_args(argv)
    options = ReconOptions()
    options = replace(options, hull=replace(options.hull, voxel=args.voxel))
    with tempfile.TemporaryDirectory(prefix="bench-provenance-") as tmp:
        cap, out = Path(tmp) / "cap", Path(tmp) / "out"
        synth = ["synth", "paper-cg", str(cap), "--frames", args.frames, "--quiet"]
        with contextlib.redirect_stdout(io.StringIO()):
            assert (
                mvcap([*synth, "--cameras", str(args.cameras), "--resolution", args.resolution])
                == 0
            )
        capture = load_capture(cap)
        frames = list(capture.frames)
        argv_recon = ["recon", str(cap), str(out), "--voxel", str(args.voxel), "--quiet"]
        start = time.perf_counter()
        assert mvcap(argv_recon) == 0
        recon = (time.perf_counter() - start) / len(frames)
        assert all(frame_complete(out, f, frame_inputs(capture, f, options)) for f in frames)
        inputs = _fastest(args.repeat, lambda: [frame_inputs(capture, f, options) for f in frames])
        digests = [frame_inputs(capture, f, options) for f in frames]
        check = _fastest(
            args.repeat, lambda: [frame_complete(out, f, d) for f, d in zip(frames, digests)]
        )
        rerun = _fastest(args.repeat, lambda: mvcap(argv_recon))
        image_bytes = sum(
            p.stat().st_size
            for table in (capture.image_paths, capture.mask_paths)
            for files in table.values()
            for p in files.values()
        ) / len(frames)
    per_frame = {
        "recon_s": recon,
        "inputs_digest_s": inputs / len(frames),
        "keep_check_s": check / len(frames),
        "recon_all_kept_s": rerun / len(frames),
    }
    results = {
        "capture": {
            "cameras": args.cameras,
            "resolution": args.resolution,
            "frames": len(frames),
            "voxel": args.voxel,
            "image_and_mask_bytes_per_frame": int(image_bytes),
        },
        "per_frame": {k: round(v, 5) for k, v in per_frame.items()},
        "ratios_to_recon": {
            "inputs_digest_per_frame_done": round(per_frame["inputs_digest_s"] / recon, 4),
            "digest_and_check_per_frame_kept": round(
                (per_frame["inputs_digest_s"] + per_frame["keep_check_s"]) / recon, 4
            ),
            "recon_all_kept": round(per_frame["recon_all_kept_s"] / recon, 4),
        },
    }
    path = save("provenance", results)
    for key, value in {**results["per_frame"], **results["ratios_to_recon"]}.items():
        print(f"{key:34s} {value}")
    print(f"written {path}")


def _fastest(repeat: int, work) -> float:
    """The fastest of ``repeat`` timings of ``work()`` (seconds)."""
    times = []
    for _ in range(repeat):
        start = time.perf_counter()
        with contextlib.redirect_stdout(io.StringIO()):
            work()
        times.append(time.perf_counter() - start)
    return min(times) if times else statistics.nan
