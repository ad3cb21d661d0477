"""Benchmark: how the cost of a check grows with the chart (issue 12), next to rtamt.

For each shape and size ``k`` (number of views) it times, in one process on one core, a fresh
``compile_chart`` plus the first ``check_trace`` (verdict, exact robustness, witness, switching
points, timeline) of a 2,000-sample trace, and rtamt's offline discrete-time monitor of the
closest STL formula over the same trace (parse excluded). Shapes:

- ``seq``: seq(p0, ..., pk-1), each view true on its own segment and a few samples around it;
- ``conc``: concurrent of k/2 two-node sequences seq(p2j, p2j+1), each with its own switching point;
- ``seq-conc``: seq(P, concurrent(k-2 nodes), Q) (the paper's Fig. 2b shape);
- ``pc-dur``: "after overtaking, keep 20 m for 2 s": premise-consequence with history
  seq(true, O), future true, consequence seq(K for at least 2.0 s, true), at 10 / 50 / 100 Hz
  (an event every 10 s: O for 0.5 s, then K for 3 s), so the duration is 20 / 100 / 200 samples.

Targets: every shape at k = 16 within 0.5 s, at k = 24 within 2 s, at least as fast as rtamt at
k = 16; the 100 Hz duration case within 2x of the 10 Hz one. Last, the small timed chart whose
progress search exceeded the lazy path's work budget: the lazy online monitor with the search
alone (refused, as before issue 15) and with the full table answering a refused search.

    .venv/bin/python scripts/bench_chart_size.py [--ks 2,4,...,24] [--no-rtamt] [--repeat 3]
"""

from __future__ import annotations

import argparse
import importlib.util
import time

import numpy as np

from tsc_core.semantics import automata as A
from tsc_core.semantics.monitor import OnlineMonitor, check_trace, compile_chart
from tsc_core.syntax.charts import TRUE, Choice, Concurrent, Node, Not, PremiseConsequence, Seq, concurrent, seq
from tsc_core.syntax.world import VEHICLE, BulletinBoard

N = 2000


def board(k: int) -> BulletinBoard:
    return BulletinBoard({f"e{i}": VEHICLE for i in range(k)}, {})


def node(i: int, **kw) -> Node:
    return Node(f"p{i}", f"e{i}.v > 0", **kw)


def margins_from(truth: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """Margins whose sign is the truth: |margin| in [0.5, 2)."""
    mag = rng.uniform(0.5, 2.0, truth.shape)
    return np.where(truth, mag, -mag)


def shape_seq(k: int, rng):
    truth = np.zeros((k, N), dtype=bool)
    edges = np.linspace(0, N, k + 1).astype(int)
    for i in range(k):
        truth[i, max(0, edges[i] - 5) : min(N, edges[i + 1] + 5)] = True
    return seq(*(node(i) for i in range(k))), truth


def shape_conc(k: int, rng):
    k -= k % 2
    truth = np.zeros((k, N), dtype=bool)
    for j in range(k // 2):
        m = int(rng.integers(200, N - 200))
        truth[2 * j, : m + 3] = True
        truth[2 * j + 1, m - 3 :] = True
    return concurrent(*(seq(node(2 * j), node(2 * j + 1)) for j in range(k // 2))), truth


def shape_seq_conc(k: int, rng):
    truth = np.zeros((k, N), dtype=bool)
    truth[0, :120] = True  # P
    for i in range(1, k - 1):
        truth[i, int(rng.integers(60, 110)) : N - int(rng.integers(60, 110))] = True
    truth[k - 1, N - 120 :] = True  # Q
    return seq(node(0), concurrent(*(node(i) for i in range(1, k - 1))), node(k - 1)), truth


def shape_pc_dur(hz: float, rng):
    dt = 1.0 / hz
    t = np.arange(N) * dt
    phase = t % 10.0
    overtaken = (phase >= 2.0) & (phase < 2.5)
    keep = (phase >= 2.0) & (phase < 5.5) | (rng.uniform(size=N) < 0.3)
    chart = PremiseConsequence(
        seq(TRUE, node(0)), TRUE, seq(node(1, min_duration=2.0), TRUE)
    )
    return chart, np.stack([overtaken, keep]), dt


# -- rtamt: the closest STL formulas -----------------------------------------------------------


def stl_seq(names: list[str]) -> str:
    """p0 and (p0 until (p1 and (p1 until ... (pk-1 and always pk-1))))."""
    out = f"(always ({names[-1]} > 0))"
    for a, b in zip(names[-2::-1], names[:0:-1]):
        out = f"(({a} > 0) until (({b} > 0) and {out}))"
    return f"(({names[0]} > 0) and {out})" if len(names) > 1 else out


def stl_for(shape: str, k: int) -> str:
    names = [f"v{i}" for i in range(k)]
    if shape == "seq":
        return stl_seq(names)
    if shape == "conc":
        k -= k % 2
        return " and ".join(f"({stl_seq(names[2 * j : 2 * j + 2])})" for j in range(k // 2))
    if shape == "seq-conc":
        mid = " and ".join(f"({n} > 0)" for n in names[1:-1])
        return f"((v0 > 0) and ((v0 > 0) until (({mid}) and (({mid}) until ((v{k - 1} > 0) and always (v{k - 1} > 0))))))"
    raise ValueError(shape)


def rtamt_seconds(formula: str, margins: np.ndarray, dt: float) -> float | None:
    if importlib.util.find_spec("rtamt") is None:
        return None
    import rtamt

    spec = rtamt.StlDiscreteTimeOfflineSpecification()
    for i in range(margins.shape[0]):
        spec.declare_var(f"v{i}", "float")
    spec.spec = formula
    spec.parse()
    spec.set_sampling_period(max(1, round(dt * 1000)), "ms", 0.1)
    data = {"time": (np.arange(margins.shape[1]) * dt).tolist()}
    data.update({f"v{i}": margins[i].tolist() for i in range(margins.shape[0])})
    t0 = time.perf_counter()
    spec.evaluate(data)
    return time.perf_counter() - t0


def states_of(auto) -> int:
    """Automaton states: the symbolic states of a clocked automaton (durations), else all states."""
    return auto.n_symbolic


def ours(chart, k: int, margins: np.ndarray, dt: float) -> tuple[float, str, int, int]:
    signals = {f"e{i}.v": margins[i] for i in range(margins.shape[0])}
    times = np.arange(margins.shape[1]) * dt
    t0 = time.perf_counter()
    c = compile_chart(chart, board(k), dt, name="bench")
    res = check_trace(c, signals, times, dt)
    sec = time.perf_counter() - t0
    return sec, res.verdict, states_of(c.auto), c.auto.n_states


def found_chart() -> PremiseConsequence:
    """The small timed chart clean-ci found (3 views, 2,304 table states at dt = 1/3 s) whose
    progress-distance search exceeds the lazy path's work budget (tests/test_search_fallback.py)."""
    side = Concurrent((Choice((Not(node(2, min_duration=1.0)), node(1))), Not(Seq((TRUE, node(0, max_duration=1.0))))))
    then = Seq((Seq((Concurrent((node(0, min_duration=0.5), node(0))), node(1, min_duration=0.5))),
                node(0, min_duration=2.0, max_duration=3.0)))
    return PremiseConsequence(side, side, then)


def lazy_online(table_answer: bool, letters: np.ndarray) -> tuple[str, float]:
    """Fresh compile + the lazy online monitor (table switched off) reading ``letters`` (B, n) with
    its progress distance after every sample; the table's answer on a search refusal or not."""
    t0 = time.perf_counter()
    c = compile_chart(found_chart(), board(3), 1 / 3)
    c.table = None
    if not table_answer:
        c.states.table_answer = None
    mon = OnlineMonitor(c, letters.shape[0])
    try:
        for i in range(letters.shape[1]):
            mon.step_letters(letters[:, i])
            _ = mon.distance
    except A.TooLargeError:
        return "refused", time.perf_counter() - t0
    return "answered", time.perf_counter() - t0


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--ks", default=",".join(str(k) for k in range(2, 25, 2)))
    ap.add_argument("--no-rtamt", action="store_true")
    ap.add_argument("--repeat", type=int, default=3, help="duration case: best of this many fresh runs")
    args = ap.parse_args()
    ks = [int(x) for x in args.ks.split(",")]
    rng = np.random.default_rng(0)
    shapes = {"seq": shape_seq, "conc": shape_conc, "seq-conc": shape_seq_conc}
    print(f"compile + first check of a {N}-sample trace [s]; rtamt offline STL (evaluate only) [s]")
    print(f"{'shape':9s} {'k':>3s} {'verdict':>10s} {'states':>7s} {'ours':>8s} {'rtamt':>8s} {'rtamt/ours':>10s}")
    for name, make in shapes.items():
        for k in ks:
            if name != "seq" and k < 3:
                continue
            chart, truth = make(k, rng)
            margins = margins_from(truth, rng)
            sec, verdict, states, _ = ours(chart, truth.shape[0], margins, 0.1)
            rt = None if args.no_rtamt else rtamt_seconds(stl_for(name, truth.shape[0]), margins, 0.1)
            ratio = f"{rt / sec:9.1f}x" if rt else "-"
            rts = f"{rt:8.3f}" if rt else "-"
            print(f"{name:9s} {truth.shape[0]:3d} {verdict:>10s} {states:7d} {sec:8.3f} {rts:>8s} {ratio:>10s}", flush=True)
    print("\npremise-consequence 'after overtaking (O), keep 20 m (K) for 2 s', min_duration 2.0 s")
    print("(states: symbolic states of the clocked automaton; configs: symbolic state + clock values seen)")
    print(f"{'rate':>6s} {'2 s =':>8s} {'verdict':>10s} {'states':>7s} {'configs':>7s} {'ours':>8s} {'rtamt':>8s} {'vs 10 Hz':>9s}")
    base = None
    secs = {}
    for hz in (10.0, 50.0, 100.0):
        chart, truth, dt = shape_pc_dur(hz, rng)
        margins = margins_from(truth, rng)
        sec = min(ours(chart, 2, margins, dt)[0] for _ in range(args.repeat))  # best of, each a fresh compile
        _, verdict, states, configs = ours(chart, 2, margins, dt)
        secs[hz] = sec
        base = base or sec
        rt = None
        if not args.no_rtamt:  # always (O -> next always[0, 2 s - dt] K), bounds in seconds
            rt = rtamt_seconds(f"always((v0 > 0) -> (next (always[0:{2.0 - dt:.2f}] (v1 > 0))))", margins, dt)
        rts = f"{rt:8.3f}" if rt else "-"
        print(f"{hz:4.0f} Hz {round(2.0 / dt):4d} smp {verdict:>10s} {states:7d} {configs:7d} {sec:8.3f} {rts:>8s}"
              f" {sec / base:8.2f}x", flush=True)
    print(f"100 Hz / 10 Hz: {secs[100.0] / secs[10.0]:.2f}x (target: within 2x)")
    letters = np.random.default_rng(0).integers(0, 8, size=(6, 13))
    print("\nsearch-heavy small chart (clean-ci's, 3 views, 2,304 table states): lazy online monitor, 6 traces x 13"
          " samples, progress distance after each (fresh compile each)")
    for label, on in (("search only (before)", False), ("table answer on refusal", True)):
        outcome, sec = lazy_online(on, letters)
        print(f"  {label:24s} {outcome:>9s} {sec:8.3f} s", flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
