"""Benchmark: checking the overtaking chart, against the numpy atom floor and rtamt.

Prints, in one run on one machine:

- one 2,000-sample trace: our verdict path and our full offline check (verdict, exact
  robustness, witness, timeline), against rtamt's offline discrete-time monitor of the closest
  STL formula (``scripts/anchors.py``; ``pip install -r scripts/requirements-bench.txt``);
- a batch of 1,024 such traces: our batched verdict path (views, letters, one DFA lookup per
  sample) against the *atom floor*: evaluating the chart's eight distinct atoms alone with
  hand-written numpy (no views, no monitor).

Goals (issue 2): at least 100x faster than rtamt per sample; within 3x of the floor on the batch.

    .venv/bin/python scripts/bench_monitor.py [--repeat 5]
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from tsc_core import load, shipped_chart
from tsc_core.semantics.monitor import check_trace, final_states, verdict_of_state, verdicts_batch

DT = 0.02
N = 2000
BATCH = 1024


def overtaking_traces(batch: int, n: int, seed: int = 0) -> dict[str, np.ndarray]:
    """Ego passes a parked Other at x = 100 m with a lane change; some traces are perturbed."""
    rng = np.random.default_rng(seed)
    t = np.arange(n) * DT
    v = rng.uniform(5.0, 8.0, (batch, 1))
    ex = rng.uniform(0.0, 20.0, (batch, 1)) + v * t[None]
    out_at = rng.uniform(55.0, 75.0, (batch, 1))
    back_at = rng.uniform(110.0, 160.0, (batch, 1))
    ey = np.where((ex > out_at) & (ex < back_at), 2.0, -2.0) + rng.normal(0.0, 0.2, (batch, n))
    return {"ego.x": ex, "ego.y": ey, "other.x": np.full((batch, n), 100.0)}


def atom_floor(sig: dict[str, np.ndarray]) -> list[np.ndarray]:
    """The eight distinct atoms of Eq. 2, in plain numpy (what any monitor must at least do)."""
    d = sig["other.x"] - sig["ego.x"]
    y = sig["ego.y"]
    return [d > 50, d > 0, d < 0, d < -50, -4.0 < y, y < 0.0, 0.0 < y, y < 4.0]


def best_of(fn, repeat: int) -> tuple[float, object]:
    best, out = np.inf, None
    for _ in range(repeat):
        t0 = time.perf_counter()
        out = fn()
        best = min(best, time.perf_counter() - t0)
    return best, out


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--repeat", type=int, default=5)
    args = ap.parse_args()

    chart = load(shipped_chart("overtaking"))
    t_compile, compiled = best_of(lambda: chart.compile(DT), 1)
    print(f"overtaking chart: {compiled.dfa.n_states} DFA states, {len(compiled.node_names)} views;"
          f" compiled in {t_compile * 1e3:.1f} ms")

    batch = overtaking_traces(BATCH, N)
    single = {k: v[0] for k, v in batch.items()}
    times = np.arange(N) * DT

    # -- one trace ------------------------------------------------------------------------------
    def verdict_one():
        letters = compiled.letters(single)
        return verdict_of_state(compiled, int(verdicts_batch(compiled, letters[None])[0]))

    t_v1, verdict = best_of(verdict_one, args.repeat)
    t_full, res = best_of(lambda: check_trace(compiled, single, times, DT), args.repeat)
    print(f"\none trace, {N} samples: verdict {verdict}, robustness {res.robustness:.3f}")
    print(f"  tscbench verdict           {t_v1 * 1e3:9.2f} ms  ({t_v1 / N * 1e6:7.3f} us/sample)")
    print(f"  tscbench full check        {t_full * 1e3:9.2f} ms  ({t_full / N * 1e6:7.3f} us/sample)"
          "  verdict + exact robustness + witness + timeline")
    try:
        from anchors import bench_rtamt_overtaking
    except ImportError:
        bench_rtamt_overtaking = None
    rt = bench_rtamt_overtaking(single, DT) if bench_rtamt_overtaking else None
    if rt is None:
        print("  rtamt                      not installed: pip install -r scripts/requirements-bench.txt")
    else:
        print(f"  rtamt offline (STL)        {rt['seconds'] * 1e3:9.2f} ms  ({rt['per_sample_s'] * 1e6:7.3f} us/sample)")
        print(f"  ratio rtamt / tscbench verdict    {rt['seconds'] / t_v1:8.1f}x   (goal >= 100x)")
        print(f"  ratio rtamt / tscbench full check {rt['seconds'] / t_full:8.1f}x")

    # -- a batch --------------------------------------------------------------------------------
    def verdict_batch():
        return final_states(compiled, batch)

    t_floor, _ = best_of(lambda: atom_floor(batch), args.repeat)
    t_batch, states = best_of(verdict_batch, args.repeat)
    assert (states == verdicts_batch(compiled, compiled.letters(batch))).all()
    sat = int(np.count_nonzero(compiled.holds[states]))
    print(f"\nbatch of {BATCH} traces x {N} samples ({BATCH * N / 1e6:.2f} M samples): {sat} satisfied")
    print(f"  atom floor (numpy, 8 atoms) {t_floor * 1e3:9.2f} ms  ({t_floor / (BATCH * N) * 1e9:6.2f} ns/sample)")
    print(f"  tscbench batched verdicts   {t_batch * 1e3:9.2f} ms  ({t_batch / (BATCH * N) * 1e9:6.2f} ns/sample)")
    print(f"  ratio tscbench / floor      {t_batch / t_floor:9.2f}x   (goal <= 3x)")
    if rt is not None:
        print(f"  ratio rtamt / tscbench per sample (batched) {rt['per_sample_s'] / (t_batch / (BATCH * N)):9.0f}x")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
