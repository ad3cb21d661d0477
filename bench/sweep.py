"""Parameter sweeps and full-rate traces for the bench (``tscbench run --param ... --traces``).

Sweeps (the ``--param`` grammar is :func:`agents.run_options.parse_params`, the one parser of every
command): ``--param NAME=V1,V2,...`` (a comma list) or ``--param NAME=LO:HI:STEP`` (LO, LO+STEP, ...
up to and including HI) give several values for one scenario parameter; the bench runs the
cartesian product of all swept parameters, in the order given, as *cells*. Every cell plays the
same ``--episodes`` seeds (``seed .. seed + episodes - 1``: common random numbers, so cells
differ only by their parameters); episodes are numbered across the run (cell ``c`` holds
``c * episodes .. (c + 1) * episodes - 1``) and each records its cell in ``report.json``.
:func:`bench.report.summary.cell_rows` gives one summary row per cell: compliance ``k/n`` with its 95 % Wilson interval.

Traces: :func:`write_trace` writes an episode's full-rate trajectory as
``traces/episode-NNN.csv`` in the format ``tscbench check`` reads (:func:`tsc_core.read_csv`: a
column ``t`` [s], then one column ``entity.attribute`` for every attribute the bench records),
so a finished run can be re-checked against any chart: ``tscbench check my.yaml out/traces/*.csv``.
"""

from __future__ import annotations

import itertools
import os
from collections.abc import Mapping, Sequence
from dataclasses import replace
from pathlib import Path
from typing import Any

__all__ = ["cell_configs", "trace_path", "write_trace"]

def cell_configs(cfg, swept: Mapping[str, Sequence[Any]]) -> list:
    """One BenchConfig per cell of the cartesian product (just ``cfg`` when nothing is swept)."""
    if not swept:
        return [cfg]
    names = list(swept)
    out = []
    for c, combo in enumerate(itertools.product(*(swept[k] for k in names))):
        values = dict(zip(names, combo))
        out.append(replace(cfg, params={**dict(cfg.params), **values}, cell=c, episode_offset=c * cfg.episodes,
                           cell_params=values))
    return out


def trace_path(out_dir: str | os.PathLike, episode: int) -> Path:
    return Path(out_dir) / "traces" / f"episode-{episode:03d}.csv"


def write_trace(out_dir: str | os.PathLike, rec) -> Path:
    """Write ``rec``'s full-rate trajectory (every entity attribute) as traces/episode-NNN.csv, atomically."""
    import numpy as np

    from tsc_core.io.atomic import atomic_path
    from tsc_core.io.trace import write_csv

    path = trace_path(out_dir, rec.episode)
    path.parent.mkdir(parents=True, exist_ok=True)
    n = len(rec.t)
    signals = {f"{e}.{a}": np.broadcast_to(np.asarray(v, dtype=float), (n,))
               for e, attrs in rec.states.items() for a, v in attrs.items()}
    with atomic_path(path) as tmp:
        write_csv(tmp, rec.t, signals)
    return path
