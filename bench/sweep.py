"""Parameter sweeps and full-rate traces for the bench (``tscbench run --param ... --traces``).

Sweeps: ``--param NAME=V1,V2,...`` (a comma list) or ``--param NAME=LO:HI:STEP`` (LO, LO+STEP, ...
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
import math
import os
from collections.abc import Mapping, Sequence
from dataclasses import replace
from pathlib import Path
from typing import Any

__all__ = ["cell_configs", "parse_params", "trace_path", "write_trace"]

#: Most cells one run may have (a typo such as 0:1000:0.001 should not start a million runs).
MAX_CELLS = 10_000


class SweepError(ValueError):
    """A malformed --param value (the bench turns it into exit status 2)."""


def _value(v: str) -> Any:
    from agents.run_options import parse_value as _parse_value

    return _parse_value(v.strip())


def _range(name: str, text: str) -> list[Any]:
    parts = text.split(":")
    try:
        lo, hi, step = (float(p) for p in parts)
    except ValueError:
        raise SweepError(f"--param {name}={text}: LO:HI:STEP needs three numbers") from None
    if not all(math.isfinite(x) for x in (lo, hi, step)) or step <= 0 or hi < lo:
        raise SweepError(f"--param {name}={text}: need finite LO <= HI and STEP > 0")
    span = (hi - lo) / step  # may overflow to inf (0:1e308:1e-308): checked as a float, before int()
    if not math.isfinite(hi - lo) or not span + 1 <= MAX_CELLS:
        what = "more than 10**308" if not math.isfinite(span) else f"{math.floor(span + 1e-9) + 1:,}"
        raise SweepError(f"--param {name}={text}: {what} values (at most {MAX_CELLS:,} cells)")
    count = int(math.floor(span + 1e-9)) + 1
    vals = [lo + i * step for i in range(count)]
    if len(set(vals)) < count:  # a STEP below the precision of LO: the values would repeat
        raise SweepError(f"--param {name}={text}: STEP {step:g} is too small to change LO {lo:g} (values repeat)")
    vals = [round(v, 12) for v in vals]
    if all(float(p).is_integer() for p in parts):
        return [int(v) for v in vals]
    return vals


def parse_params(items: Sequence[str]) -> tuple[dict[str, Any], dict[str, list[Any]]]:
    """``--param`` items -> (fixed values, swept values) (see the module docstring)."""
    fixed: dict[str, Any] = {}
    swept: dict[str, list[Any]] = {}
    for item in items:
        k, sep, v = item.partition("=")
        k = k.strip()
        if not sep or not k:
            raise SweepError(f"--param needs NAME=VALUE, NAME=V1,V2,... or NAME=LO:HI:STEP, got {item!r}")
        if k in fixed or k in swept:
            raise SweepError(f"--param {k} is given twice")
        if "," in v:
            vals = [p for p in v.split(",")]
            if any(not p.strip() for p in vals):
                raise SweepError(f"--param {item}: an empty value in the comma list")
            swept[k] = [_value(p) for p in vals]
        elif v.count(":") == 2:
            swept[k] = _range(k, v)
        else:
            fixed[k] = _value(v)
    n = math.prod(len(vs) for vs in swept.values()) if swept else 1
    if n > MAX_CELLS:
        raise SweepError(f"the sweep has {n} cells (at most {MAX_CELLS})")
    return fixed, swept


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

    from tsc_core.atomic import atomic_path
    from tsc_core.trace import write_csv

    path = trace_path(out_dir, rec.episode)
    path.parent.mkdir(parents=True, exist_ok=True)
    n = len(rec.t)
    signals = {f"{e}.{a}": np.broadcast_to(np.asarray(v, dtype=float), (n,))
               for e, attrs in rec.states.items() for a, v in attrs.items()}
    with atomic_path(path) as tmp:
        write_csv(tmp, rec.t, signals)
    return path
