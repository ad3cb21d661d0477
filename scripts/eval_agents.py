"""Evaluate trained agents on held-out test seeds: a thin wrapper of ``tscbench eval`` (same
options, same JSON line; see :mod:`bench.eval`).

    .venv/bin/tscbench eval zipper_v1 --agents agents/checkpoints/zipper_v1 --driver b=late --success-chart zipper_script
"""

from __future__ import annotations

import sys

from tscbench.cli import main

if __name__ == "__main__":
    raise SystemExit(main(["eval", *sys.argv[1:]]))
