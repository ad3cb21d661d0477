"""Benchmark: loading hostile chart files is linear and bounded (issue 13).

Prints, in one run on one machine:

- a chart whose one view is an ``and`` of n atoms, for n = 1,750, 3,500 and 7,000: the time to
  load it (parse, validate, collect atoms) and to check a 3-sample trace, with the ratio of each
  time to the time at n / 2 (about 2 means linear, about 4 quadratic); and the old way of
  collecting distinct atoms (list membership, quadratic) on the same view, as the baseline;
- the 433-byte YAML alias bomb of the issue (10^6 nodes once expanded) and a 10,000-deep
  nesting: the time to refuse each.

    .venv/bin/python scripts/bench_hostile_inputs.py [--repeat 3]
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from tsc_core import ChartFileError, check, loads
from tsc_core.io.trace import Trace
from tsc_core.syntax.view_syntax import And, Compare, Geo, Not, Or


def chart_text(n: int) -> str:
    view = " and ".join(f"ego.x > {-i}" for i in range(n))
    return f'name: big\nentities: {{ego: vehicle}}\nchart: {{node: n, view: "{view}"}}\n'


def old_atoms(expr) -> list:
    """The collection before issue 13: recursive, with list membership (quadratic)."""
    out: list = []

    def walk(e) -> None:
        if isinstance(e, (Compare, Geo)):
            if e not in out:
                out.append(e)
        elif isinstance(e, (And, Or)):
            for a in e.args:
                walk(a)
        elif isinstance(e, Not):
            walk(e.arg)

    walk(expr)
    return out


def best(fn, repeat: int) -> float:
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return min(times)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args()
    trace = Trace(np.arange(3.0) * 0.1, {"ego.x": np.full(3, 10.0)})
    prev = None
    print(f"{'atoms':>6}  {'bytes':>8}  {'load [s]':>9}  {'x prev':>6}  {'check [s]':>9}  {'x prev':>6}  "
          f"{'old atoms [s]':>13}  {'x prev':>6}")
    for n in (1750, 3500, 7000):
        text = chart_text(n)
        t_load = best(lambda text=text: loads(text, "big.yaml"), args.repeat)
        cf = loads(text, "big.yaml")
        t_check = best(lambda text=text: check(loads(text, "big.yaml"), trace), args.repeat) - t_load
        t_old = best(lambda cf=cf: old_atoms(cf.views["n"].expr), 1)
        row = (t_load, t_check, t_old)
        ratios = ["-" if prev is None else f"{a / b:.2f}" for a, b in zip(row, prev or row)]
        print(f"{n:>6}  {len(text):>8}  {t_load:>9.3f}  {ratios[0]:>6}  {t_check:>9.3f}  {ratios[1]:>6}  "
              f"{t_old:>13.3f}  {ratios[2]:>6}")
        prev = row
    bomb = "name: x\nentities: {ego: vehicle}\nchart: {true: {}}\nregions:\n  a0: &a0 [x, x, x, x, x, x, x, x, x, x]\n"
    for i in range(1, 6):
        bomb += f"  a{i}: &a{i} [" + ", ".join([f"*a{i - 1}"] * 10) + "]\n"
    deep = "name: x\nentities: {ego: vehicle}\nchart: " + "[" * 10_000 + "]" * 10_000 + "\n"
    for label, text in (("alias bomb (10^6 nodes)", bomb), ("10,000-deep nesting", deep)):
        t0 = time.perf_counter()
        try:
            loads(text, "hostile.yaml")
            msg = "loaded (unexpected)"
        except ChartFileError as exc:
            msg = exc.message
        print(f"{label}: {len(text)} bytes, refused in {time.perf_counter() - t0:.4f} s: {msg}")


if __name__ == "__main__":
    main()
