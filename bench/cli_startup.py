"""Start-up of the command line: seconds and peak memory of `mvcap --help` and of
`mvcap CMD --help` for every subcommand, this checkout against a baseline checkout in the same
run (each measured ``--repeats`` times, interleaved, the median kept)::

    python -m bench cli_startup [--baseline DIR | --baseline-rev REV] [--repeats 5]

The baseline is a source tree run with ``PYTHONPATH=DIR`` (default: ``git archive`` of
``--baseline-rev``, the last commit before the lazy start-up). Results in
out/bench/cli_startup.json; the ratio is this checkout's median over the baseline's.
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import tarfile
import tempfile
import time
from pathlib import Path

from bench.common import save

ROOT = Path(__file__).resolve().parents[1]
BASELINE_REV = "f3cb920"  # the layout of issue 11, every subcommand imported up front
TARGET_S = 0.5


def measure(tree: Path, args: list[str]) -> tuple[float, float]:
    """Wall seconds and peak resident MiB of ``python -m data_tools.cli ARGS`` from ``tree``
    (run in ``tree``: ``-m`` puts the working directory first on the path)."""
    env = dict(os.environ, PYTHONPATH=str(tree))
    start = time.perf_counter()
    child = subprocess.Popen(
        [sys.executable, "-m", "data_tools.cli", *args],
        env=env,
        cwd=tree,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    _, status, usage = os.wait4(child.pid, 0)
    seconds = time.perf_counter() - start
    if os.waitstatus_to_exitcode(status) != 0:
        raise SystemExit(f"{tree}: mvcap {' '.join(args)} failed")
    return seconds, usage.ru_maxrss / 1024


def commands(tree: Path) -> list[str]:
    """The subcommands ``tree``'s `mvcap --help` lists."""
    env = dict(os.environ, PYTHONPATH=str(tree))
    text = subprocess.run(
        [sys.executable, "-m", "data_tools.cli", "--help"],
        env=env,
        cwd=tree,
        capture_output=True,
        text=True,
        check=True,
    ).stdout
    listing = text.split("COMMAND\n", 1)[1].split("\n\n", 1)[0]
    return [
        line.split()[0]
        for line in listing.splitlines()
        if line.startswith("    ") and line[4] != " "
    ]


def baseline_tree(rev: str, into: Path) -> Path:
    """The source of commit ``rev`` of this repository, unpacked under ``into``."""
    archive = into / "baseline.tar"
    with open(archive, "wb") as fh:
        subprocess.run(["git", "-C", str(ROOT), "archive", rev], stdout=fh, check=True)
    with tarfile.open(archive) as tar:
        tar.extractall(into / "tree", filter="data")
    return into / "tree"


def main(argv: list[str]) -> None:
    parser = argparse.ArgumentParser(prog="python -m bench cli_startup")
    parser.add_argument("--baseline", type=Path, help="baseline source tree (PYTHONPATH)")
    parser.add_argument("--baseline-rev", default=BASELINE_REV, help="or this commit")
    parser.add_argument("--repeats", type=int, default=5)
    args = parser.parse_args(argv)
    with tempfile.TemporaryDirectory() as tmp:
        old = args.baseline or baseline_tree(args.baseline_rev, Path(tmp))
        cases = [[]] + [[name] for name in commands(ROOT)]
        known = set(commands(old))
        results = {}
        for case in cases:
            trees = {"new": ROOT} | ({"old": old} if not case or case[0] in known else {})
            samples = {name: [] for name in trees}
            for _ in range(args.repeats):
                for name, tree in trees.items():
                    samples[name].append(measure(tree, [*case, "--help"]))
            label = " ".join(["mvcap", *case, "--help"])
            results[label] = {
                name: {
                    "seconds": round(statistics.median(s for s, _ in runs), 3),
                    "rss_mib": round(statistics.median(m for _, m in runs), 1),
                }
                for name, runs in samples.items()
            }
    print(f"{'':34}{'new s':>8}{'old s':>8}{'ratio':>7}{'new MiB':>9}{'old MiB':>9}")
    for label, row in results.items():
        new, old_row = row["new"], row.get("old")
        ratio = new["seconds"] / old_row["seconds"] if old_row else float("nan")
        row["ratio"] = round(ratio, 3)
        print(
            f"{label:34}{new['seconds']:8.2f}{old_row['seconds'] if old_row else float('nan'):8.2f}"
            f"{ratio:7.2f}{new['rss_mib']:9.0f}"
            f"{old_row['rss_mib'] if old_row else float('nan'):9.0f}"
        )
    slowest = max(row["new"]["seconds"] for row in results.values())
    print(f"slowest new start-up {slowest:.2f} s (target {TARGET_S} s)")
    path = save("cli_startup", {"baseline": str(args.baseline or args.baseline_rev), **results})
    print(f"results in {path}")
