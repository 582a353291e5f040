"""Run the benchmarks: ``python -m bench`` (all) or ``python -m bench NAME [ARGS...]``."""

from __future__ import annotations

import importlib
import pkgutil
import sys
from pathlib import Path


def _names() -> list[str]:
    here = Path(__file__).parent
    return sorted(m.name for m in pkgutil.iter_modules([str(here)]) if not m.name.startswith("_"))


def main(argv: list[str]) -> int:
    names = _names()
    if argv and argv[0] not in names:
        print(f"unknown benchmark {argv[0]!r}; available: {', '.join(names)}", file=sys.stderr)
        return 2
    selected = [argv[0]] if argv else names
    for name in selected:
        print(f"== bench {name}", flush=True)
        importlib.import_module(f"bench.{name}").main(argv[1:] if argv else [])
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
