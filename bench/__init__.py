"""Benchmarks: speed and memory as ratios against baselines measured in the same run.

Each ``bench/<name>.py`` has a ``main(argv)``; ``python -m bench`` runs them all, ``python -m bench
NAME [args]`` one of them. Results are printed and written to ``out/bench/<name>.json``.
"""
