"""Benchmark: robustness per sample at 10 to 1,000 Hz, single pass against bisection (issue 26).

For each chart and rate it builds one 60 s trace (smooth margins: sinusoids plus noise, the same
signal at every rate), compiles the chart once, and times in this process, best of ``--repeat``:

- ``run``: the bare verdict from the views' values (letters packed, the lazy automaton run);
- ``check0``: the offline check without robustness (``check_views`` with no margins: verdict,
  per-sample status, first violation, witness, switching points, timeline);
- ``pass``: :func:`tsc_core.robust.robustness_value` from the views' margins (the single pass);
- ``bisect``: :func:`tsc_core.semantics.monitor.robustness` (the bisection over thresholds, the reference);
- ``rtamt``: rtamt 0.4.10's offline discrete-time STL monitor of the closest formula, evaluate only
  (when rtamt is installed: ``pip install -r scripts/requirements-bench.txt``).

Times are CPU time of this process (``time.process_time``) per call, a round of a trace under
12,000 samples making several calls (at 10 Hz 20), not wall time: on a shared machine a
run longer than a scheduler slice is preempted, which inflated the wall time of the longer traces
(the per-sample cost then seemed to grow with the number of samples). Each warm-up run is excluded (the automata explore their states on the first trace). The two
robustness values must be equal (the script stops otherwise). Charts:

- ``seq-dur``: seq(A for 1-3 s, B for 2-4 s, C);
- ``pc-dur``: the issue's rule: premise seq(true, A for 2-4 s), future true, consequence
  seq(B for 2-4 s, true);
- ``conc-dur``: concurrent(seq(A for 1-3 s, B), seq(C, D for at least 2 s));
- ``seq-open``: seq(A, B for 2-4 s, C): as ``seq-dur`` but A has no bound, so every start of B
  carries a weight (the pass cannot skip the starts that weigh ``-inf``, as it does after a
  bounded first part);
- ``pc-future``: premise seq(true, A for 2-4 s) then the future seq(B, true), consequence C (a
  future other than ``true``: online, :class:`tsc_core.robust_online_pc.TrackedPC`);
- ``pc-choice``: premise seq(true, A for 2-4 s), future true, consequence choice(B,
  concurrent(C, D)) (a choice in the consequence: online, ``TrackedPC``);
- ``script``: the shipped ``zipper_script`` (literal Fig. 2b, seq(P, concurrent(seq(A1, A2),
  seq(B1, .., B4), seq(C1, C2)), Q), no duration bounds: the pass's max-min automaton,
  :mod:`tsc_core.robust_nfa`) on a 60 s zipper trace: a, b, c at 10 m/s, b merging between a
  and c at 15-18 s, the lateral positions wobbling (so the margins move);
- ``seq-not``: seq(A, not (B for 2-4 s), C): a negated window after the first part, from weighted
  starts (:func:`tsc_core.robust_scan.window_not`; before issue 26's stop 31 the bisection);
- ``pc-bounded``: premise seq(true, A for 2-4 s), future seq(B, true), consequence C for 1-3 s (a
  bounded consequence beside a future other than ``true``: online,
  :class:`tsc_core.robust_online_band.BoundedPC`; before stop 31 refused online);
- ``pc-notband``: as ``pc-bounded`` with the consequence not (C for 1-3 s) (a negated bounded
  window beside such a future: online the negated ``BoundedPC``; before stop 32 refused online);
- ``conc-not``: seq(A for 1-4 s, concurrent(seq(B, C), not D), C for 1-3 s): a concurrency with a
  ``not`` inside, both ends free (the max-min automaton with ``not D`` as a factor, issue 26 stop 35;
  before, the bisection);
- ``pc-notfuture``: ``pc-future`` with the future seq(not B, true) (online ``TrackedPC`` with the
  negated factor, issue 26 stop 35; before, refused online);
- ``not-seq``: seq(A for 1-4 s, not seq(B, C), D for 1-3 s): a negated sequence with both ends free
  (four running maxima, :mod:`tsc_core.robust_notseq`, issue 26 stop 36; before, the bisection);
- ``conc-spread``: seq(A for 1-4 s, concurrent(seq(B for 1-2 s, true), C), D for 1-3 s): a bounded
  node inside a concurrency with both ends free (read as seq(A, concurrent(B, C), C, D) after
  :func:`tsc_core.robust_nnf.distribute`, issue 26 stop 36; before, the bisection);
- ``conc-bseq``: seq(A, concurrent(B for 1-3 s, seq(C, concurrent(D, A))), D): a bounded window
  beside a sequence, both ends free (two sliding max-min matrix products,
  :mod:`tsc_core.robust_bseq`, issue 26 stop 37; before, the bisection); A unbounded, so that every
  start carries a weight (as ``seq-open``: after a bounded A the pass reads only the samples its
  starts reach).
- ``conc-chain``: seq(A, concurrent(B for 1-3 s, seq(C, D, concurrent(A, C))), D): a bounded window
  beside a sequence of three parts (the 4-state chain's sliding products, :mod:`tsc_core.robust_chain`,
  issue 26 stop 38; before, the bisection);
- ``conc-seqnot``: seq(A, concurrent(seq(B, C), not (D for 1-3 s)), C): a sequence beside a negated
  bounded window (the chain with the hit of ``not D``, 5 states, :mod:`tsc_core.robust_chain`, stop 38;
  before, the bisection).

``vs 10 Hz`` divides a row's cost per sample by the chart's first row's; ``check0 vs 10 Hz`` the
same for the check without robustness. ``med p/r``: the median over the rounds of ``pass``'s time
over ``run``'s in the same round (issue 26 stop 33: a ratio that a load changing between rounds
does not move); ``fwd`` / ``med f/r``: the pass with the meet in the middle switched off
(:func:`forward_pass`, the stop-32 path), in the same process.

Then the verdict-only online monitor (:meth:`tsc_core.semantics.monitor.OnlineMonitor.step_letters`, B = 1,
the first 20 s) of every chart at every rate, with the path it steps (``table``: the full table,
whose states unroll the duration bounds, so it exists only while they are few; ``lazy``: the clocked
automaton's configurations, explored on demand) and its cost per sample against 10 Hz. Last,
online robustness: :class:`tsc_core.robust_online.OnlineRobustness` stepped sample by sample next to
the online monitor of one trace, over the first 20 s (every chart it covers: all four here).

``--parts`` (issue 26, stop 32) prints instead where the pass's time goes on ``script``: per rate
the bare run, the whole pass, its pieces (``plan``, the first part P from the single start, the
max-min automaton's transfer of the concurrency, the last part Q's final value), the number of
clamp calls the transfer makes (counted by wrapping :mod:`tsc_core.robust_scan`'s clamp for one
extra call) and the CPU time of one such call on a 4 x 8 array (the call's own cost, which does not
depend on the rate): ``clamps x call`` is a floor under the transfer that no rewrite of its numpy
code removes while it keeps a blocked scan per automaton level (and the other numpy calls of the
transfer (minima, maxima, gathers, copies), which the script does not count, come on top). Last, two measurements behind the layout the transfer
keeps (a column of every block one contiguous row): one clamp on a 4 x 10 array whose rows are
contiguous against one whose elements are 8 apart (a column of a (4, 10, 8) array), and the running
minimum down the 8 columns of an (8, 4, 7,500) array by ``np.minimum.accumulate(axis=0)`` against 7
``np.minimum`` calls, one per column; and the one behind stop 34's meet (every operand of its
calls one contiguous block): one ``np.minimum`` on 8 x 120 arrays whose rows lie apart (rows of a
larger array) against one on the same elements in one contiguous block.

    .venv/bin/python scripts/bench_robustness.py [--rates 10,50,100,200,1000] [--repeat 7] [--no-rtamt] [--rtamt-max-hz 200] [--charts seq-dur,...] [--online-only | --offline-only | --parts]
"""

from __future__ import annotations

import argparse
import importlib.util
import time

import numpy as np

from tsc_core import CHARTS_DIR, load_chart
from tsc_core.robust import plan, robustness_value
from tsc_core.robust_online import OnlineRobustness, online_pc_supported
from tsc_core.semantics.monitor import OnlineMonitor, check_views, compile_chart, pack_letters, robustness
from tsc_core.semantics.monitor import robustness as bisection
from tsc_core.syntax.charts import TRUE, Node, Not, PremiseConsequence, choice, concurrent, seq
from tsc_core.syntax.world import VEHICLE, BulletinBoard

SECONDS = 60.0
BOARD = BulletinBoard({f"e{i}": VEHICLE for i in range(4)}, {})


def nd(i: int, lo: float | None = None, hi: float | None = None) -> Node:
    return Node(f"p{i}", f"e{i}.v > 0", lo, hi)


CHARTS = {
    "seq-dur": seq(nd(0, 1.0, 3.0), nd(1, 2.0, 4.0), nd(2)),
    "pc-dur": PremiseConsequence(seq(TRUE, nd(0, 2.0, 4.0)), TRUE, seq(nd(1, 2.0, 4.0), TRUE)),
    "conc-dur": concurrent(seq(nd(0, 1.0, 3.0), nd(1)), seq(nd(2), nd(3, 2.0))),
    "seq-open": seq(nd(0), nd(1, 2.0, 4.0), nd(2)),
    "pc-future": PremiseConsequence(seq(TRUE, nd(0, 2.0, 4.0)), seq(nd(1), TRUE), nd(2)),
    "pc-choice": PremiseConsequence(seq(TRUE, nd(0, 2.0, 4.0)), TRUE, choice(nd(1), concurrent(nd(2), nd(3)))),
    "script": "zipper_script",
    "seq-not": seq(nd(0), Not(nd(1, 2.0, 4.0)), nd(2)),
    "pc-bounded": PremiseConsequence(seq(TRUE, nd(0, 2.0, 4.0)), seq(nd(1), TRUE), nd(2, 1.0, 3.0)),
    "pc-notband": PremiseConsequence(seq(TRUE, nd(0, 2.0, 4.0)), seq(nd(1), TRUE), Not(nd(2, 1.0, 3.0))),
    "conc-not": seq(nd(0, 1.0, 4.0), concurrent(seq(nd(1), nd(2)), Not(nd(3))), nd(2, 1.0, 3.0)),
    "pc-notfuture": PremiseConsequence(seq(TRUE, nd(0, 2.0, 4.0)), seq(Not(nd(1)), TRUE), nd(2)),
    "not-seq": seq(nd(0, 1.0, 4.0), Not(seq(nd(1), nd(2))), nd(3, 1.0, 3.0)),
    "conc-spread": seq(nd(0, 1.0, 4.0), concurrent(seq(nd(1, 1.0, 2.0), TRUE), nd(2)), nd(3, 1.0, 3.0)),
    "conc-bseq": seq(nd(0), concurrent(nd(1, 1.0, 3.0), seq(nd(2), concurrent(nd(3), nd(0)))), nd(3)),
    "conc-chain": seq(nd(0), concurrent(nd(1, 1.0, 3.0), seq(nd(2), nd(3), concurrent(nd(0), nd(2)))), nd(3)),
    "conc-seqnot": seq(nd(0), concurrent(seq(nd(1), nd(2)), Not(nd(3, 1.0, 3.0))), nd(2)),
}

#: STL for rtamt (bounds in seconds): the closest formula, not the same semantics.
STL = {
    "seq-dur": "(always[0:1] (v0 > 0)) and (eventually[1:3] ((always[0:2] (v1 > 0)) and eventually[2:4] (always (v2 > 0))))",
    "pc-dur": "always (((always[0:2] (v0 > 0))) -> (always[0:2] (v1 > 0)))",
    "conc-dur": "((v0 > 0) until (v1 > 0)) and ((v2 > 0) until (always[0:2] (v3 > 0)))",
    "seq-open": "(v0 > 0) until ((always[0:2] (v1 > 0)) and eventually[2:4] (always (v2 > 0)))",
}


def margins(k: int, hz: float, seed: int = 0) -> np.ndarray:
    """k smooth margin signals over SECONDS at ``hz`` (the same curves at every rate)."""
    rng = np.random.default_rng(seed)
    t = np.arange(int(SECONDS * hz)) / hz
    freq = rng.uniform(0.05, 0.4, (k, 1))
    phase = rng.uniform(0, 2 * np.pi, (k, 1))
    return np.sin(2 * np.pi * freq * t + phase) + 0.3 + 0.05 * rng.standard_normal((k, len(t)))


def zipper_signals(hz: float) -> dict[str, np.ndarray]:
    """A 60 s zipper trace at ``hz``: a, b, c at 10 m/s (b on the left lane between them, merging
    at 15-18 s), lateral positions wobbling by 0.3 m (the same curves at every rate)."""
    t = np.arange(int(SECONDS * hz)) / hz
    frac = np.clip((t - 15.0) / 3.0, 0.0, 1.0)
    wob = 0.3 * np.sin(2 * np.pi * 0.2 * t)
    return {"a.x": 80.37 + 10.0 * t, "b.x": 55.21 + 10.0 * t, "c.x": 30.13 + 10.0 * t,
            "a.y": -2.0 + wob, "c.y": -2.0 - wob, "b.y": 2.0 - 4.0 * frac + 0.5 * wob}


def case(name: str, hz: float, seconds: float = SECONDS):
    """The compiled chart at ``hz`` and its views' values and margins on the first ``seconds``."""
    chart = CHARTS[name]
    if isinstance(chart, str):
        c = load_chart(CHARTS_DIR / f"{chart}.yaml").compile(1.0 / hz)
        sig = {k: v[: int(seconds * hz)] for k, v in zipper_signals(hz).items()}
    else:
        c = compile_chart(chart, BOARD, 1.0 / hz, name=name)
        k = len(c.node_names)
        marg = margins(k, hz)[:, : int(seconds * hz)]
        sig = {f"e{j}.v": marg[j] for j in range(k)}
    n = len(next(iter(sig.values())))
    values, rows = c.view_values(sig)
    return c, values, [np.broadcast_to(np.asarray(r, dtype=float), (n,)) for r in rows], n


LAST: dict[str, list[float]] = {}  # the last rounds() call's seconds per call, round by round


def rounds(fns: dict, repeat: int, inner: int = 1) -> tuple[dict, dict]:
    """The best of ``repeat`` interleaved rounds per function (the machine is shared: the minimum is
    the least disturbed run), each round ``inner`` calls (seconds per call), and each one's last
    result. Every round's times stay in :data:`LAST` (for :func:`median_ratio`). Each timed batch
    follows one untimed call of the same function (stop 33): the calls before it, of another
    function, leave the allocator and the caches in their state (a function that frees large arrays
    makes the next one fault its pages in again), which moved one function's time by up to 40 %
    between two orders of the same functions."""
    secs = {k: [] for k in fns}
    out = {}
    for _ in range(repeat):
        for k, fn in fns.items():
            fn()
            t0 = time.process_time()
            for _ in range(inner):
                out[k] = fn()
            secs[k].append((time.process_time() - t0) / inner)
    LAST.clear()
    LAST.update(secs)
    return {k: min(v) for k, v in secs.items()}, out


def median_ratio(a: str, b: str) -> float:
    """The median over the last :func:`rounds` call's rounds of ``a``'s time over ``b``'s in the same
    round (the two ran one after the other, so a load that changes between rounds cancels)."""
    return float(np.median(np.array(LAST[a]) / np.array(LAST[b])))


def forward_pass(c, rows):
    """The pass with the meet in the middle switched off (:func:`tsc_core.robust_meet.nfa_meet`): an
    automaton part swept forward from its weighted starts (:func:`tsc_core.robust_nfa.nfa_transfer`),
    by setting ``tsc_core.robust_meet.MEET_MAX`` to -1 for the call (the path of traces whose meet
    buffers would not fit)."""
    from tsc_core import robust_meet

    keep = robust_meet.MEET_MAX
    robust_meet.MEET_MAX = -1
    try:
        return robustness_value(c, rows, bisection)
    finally:
        robust_meet.MEET_MAX = keep


def rtamt_seconds(formula: str, marg: np.ndarray, hz: float) -> float | None:
    import rtamt

    spec = rtamt.StlDiscreteTimeOfflineSpecification()
    for i in range(marg.shape[0]):
        spec.declare_var(f"v{i}", "float")
    spec.spec = formula
    spec.parse()
    ms = 1000.0 / hz
    spec.set_sampling_period(ms, "ms", 0.1)
    data = {"time": (np.arange(marg.shape[1]) * ms / 1000.0).tolist()}
    data.update({f"v{i}": marg[i].tolist() for i in range(marg.shape[0])})
    t0 = time.process_time()
    spec.evaluate(data)
    return time.process_time() - t0


def parts(rates: list[float], repeat: int) -> None:
    """Where the pass's time goes on ``script`` (see the module doc): CPU us per trace."""
    from tsc_core import robust_meet, robust_nfa, robust_scan
    from tsc_core.robust import RobustPass
    from tsc_core.robust_meet import nfa_meet

    print("script: CPU time per trace [us] (best of --repeat interleaved rounds, warm); clamps: calls of the"
          " clamp ufunc in one transfer; call: one clamp on a 4 x 8 array")
    print(f"{'rate':>7s} {'samples':>7s} {'run':>8s} {'pass':>8s} {'plan':>6s} {'P':>6s} {'transfer':>8s} {'Q':>6s}"
          f" {'clamps':>6s} {'call':>5s} {'clamps x call':>13s} {'pass/run':>8s} {'floor/run':>9s}"
          f" {'Z':>6s} {'meet':>8s} {'meet0':>6s} {'rounds':>6s} {'med pass/run':>12s} {'med fwd/run':>11s}")
    for hz in rates:
        c, values, rows, n = case("script", hz)
        ch = c.chart
        fwd = {name: rows[j] for j, name in enumerate(c.node_names)}
        p = RobustPass(fwd, c.dt, n)
        w = p.run(ch.parts[0], None)[:-1]
        conc_out = robust_nfa.nfa_transfer(ch.parts[1], fwd, w)
        z = p.backward(ch.parts[2:])
        counted = [0]
        real = robust_scan._clip

        def counting(*a, counted=counted, real=real, **k):
            counted[0] += 1
            return real(*a, **k)

        robust_scan._clip = robust_nfa._clip = counting
        try:
            robust_nfa.nfa_transfer(ch.parts[1], fwd, w)
        finally:
            robust_scan._clip = robust_nfa._clip = real
        a, b = np.zeros((8, 4, 8)), np.ones((8, 4, 8))
        ac, bc = list(a), list(b)
        fns = {
            "run": lambda c=c, values=values: c.auto.run(pack_letters(values).tolist()),
            "pass": lambda c=c, rows=rows: robustness_value(c, rows),
            "fwd": lambda c=c, rows=rows: forward_pass(c, rows),
            "plan": lambda ch=ch: plan(ch),
            "P": lambda p=p, ch=ch: p.run(ch.parts[0], None),
            "transfer": lambda ch=ch, fwd=fwd, w=w: robust_nfa.nfa_transfer(ch.parts[1], fwd, w),
            "Q": lambda p=p, ch=ch, o=conc_out: p.final(ch.parts[2], o[:-1]),
            "Z": lambda ch=ch, fwd=fwd, n=n, dt=c.dt: RobustPass(fwd, dt, n).backward(ch.parts[2:]),
            "meet": lambda ch=ch, fwd=fwd, w=w, z=z: nfa_meet(ch.parts[1], fwd, w, z),
            "meet0": lambda ch=ch, fwd=fwd, w=w, z=z: meet_without_rounds(ch.parts[1], fwd, w, z),
            "call": lambda ac=ac, bc=bc, real=real: [real(ac[j - 1], ac[j], bc[j], out=ac[j]) for j in range(1, 8)],
        }
        for fn in fns.values():
            fn()
        t, _ = rounds(fns, repeat, max(1, 12000 // n))
        t["call"] /= 7
        LAST["call"] = [v / 7 for v in LAST["call"]]
        us = {k: v * 1e6 for k, v in t.items()}
        floor = counted[0] * us["call"]
        print(f"{hz:5.0f}Hz {n:7d} {us['run']:8.0f} {us['pass']:8.0f} {us['plan']:6.1f} {us['P']:6.1f}"
              f" {us['transfer']:8.0f} {us['Q']:6.1f} {counted[0]:6d} {us['call']:5.2f} {floor:13.0f}"
              f" {t['pass'] / t['run']:7.2f}x {floor / us['run']:8.2f}x {us['Z']:6.1f} {us['meet']:8.0f}"
              f" {us['meet0']:6.0f} {len(robust_meet.meet_layout(ch.parts[1]).rounds):6d}"
              f" {median_ratio('pass', 'run'):11.2f}x {median_ratio('fwd', 'run'):10.2f}x", flush=True)
    real = robust_scan._clip
    y = np.random.default_rng(0).normal(size=(4, 10, 8))
    yc, hc = list(y.transpose(2, 0, 1)), list((y + 1).transpose(2, 0, 1))  # elements 8 apart
    c = np.ascontiguousarray(y.transpose(2, 0, 1))
    cc, dc = list(c), list(c + 1)
    acc = np.random.default_rng(1).normal(size=(8, 4, 7500))
    ac = list(acc)

    def column_loop():
        for j in range(1, 8):
            np.minimum(ac[j - 1], ac[j], out=ac[j])

    big = np.random.default_rng(2).normal(size=(20, 6, 120))
    rows3 = [big[2:10, j] for j in range(3)]  # (8, 120): rows 720 elements apart
    flat3 = [np.ascontiguousarray(r) for r in rows3]  # the same elements, one contiguous block
    fns = {"strided": lambda: real(yc[0], yc[1], hc[1], out=yc[1]),
           "contiguous": lambda: real(cc[0], cc[1], dc[1], out=cc[1]),
           "accumulate": lambda: np.minimum.accumulate(acc, axis=0, out=acc), "loop": column_loop,
           "rows": lambda: np.minimum(rows3[0], rows3[1], out=rows3[2]),
           "block": lambda: np.minimum(flat3[0], flat3[1], out=flat3[2])}
    t, _ = rounds(fns, repeat, 200)
    print(f"one clamp on 4 x 10: contiguous rows {t['contiguous'] * 1e6:.2f} us, elements 8 apart"
          f" {t['strided'] * 1e6:.2f} us ({t['strided'] / t['contiguous']:.1f}x); running min of (8, 4, 7500) down"
          f" axis 0: minimum.accumulate {t['accumulate'] * 1e6:.0f} us, column loop {t['loop'] * 1e6:.0f} us"
          f" ({t['accumulate'] / t['loop']:.1f}x); one minimum on 8 x 120 (stop 34): rows apart"
          f" {t['rows'] * 1e6:.2f} us, one contiguous block {t['block'] * 1e6:.2f} us ({t['rows'] / t['block']:.1f}x)")


def meet_without_rounds(x, fwd, w, z) -> float:
    """:func:`tsc_core.robust_meet.nfa_meet` with its rounds left out (its inputs copied, the states'
    margins and span minima made, the halves combined, no state computed): the meet's fixed part,
    for ``--parts``."""
    from tsc_core import robust_meet

    b0, e1 = robust_meet.live_span(w, z)
    D = robust_meet.block_len(e1 - b0)
    wk = robust_meet._work(robust_meet._layout(x), D, (e1 - b0) // D + 1)
    keep, wk.rounds = wk.rounds, []
    try:
        return robust_meet.nfa_meet(x, fwd, w, z)
    finally:
        wk.rounds = keep


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--rates", default="10,50,100,200,1000")
    ap.add_argument("--repeat", type=int, default=7)
    ap.add_argument("--no-rtamt", action="store_true")
    ap.add_argument("--rtamt-max-hz", type=float, default=200.0,
                    help="rtamt only up to this rate (its offline bounded operators cost O(window) per sample:"
                         " minutes per 60 s trace at 1 kHz)")
    ap.add_argument("--charts", default=",".join(CHARTS), help="comma-separated subset of " + ", ".join(CHARTS))
    ap.add_argument("--online-only", action="store_true", help="only the online tables")
    ap.add_argument("--offline-only", action="store_true", help="only the offline table")
    ap.add_argument("--parts", action="store_true", help="only where the pass's time goes on script (stop 32)")
    args = ap.parse_args()
    rates = [float(x) for x in args.rates.split(",")]
    wanted = args.charts.split(",")
    if not set(wanted) <= set(CHARTS):
        ap.error(f"--charts: unknown {sorted(set(wanted) - set(CHARTS))}; known: {', '.join(CHARTS)}")
    charts = {k: v for k, v in CHARTS.items() if k in wanted}
    if args.parts:
        parts(rates, args.repeat)
        return 0
    use_rtamt = not args.no_rtamt and importlib.util.find_spec("rtamt") is not None
    print(f"60 s traces, CPU time per sample [us] (best of {args.repeat} interleaved rounds, warm);"
          f" rtamt: {'yes' if use_rtamt else 'off (--no-rtamt)' if args.no_rtamt else 'not installed'}")
    print(f"{'chart':9s} {'rate':>7s} {'samples':>7s} {'run':>6s} {'check0':>7s} {'pass':>6s} {'bisect':>7s}"
          f" {'bisect/pass':>10s} {'pass/run':>8s} {'pass/check0':>9s} {'vs 10 Hz':>9s} {'check0 vs 10 Hz':>15s}"
          f" {'rtamt':>8s} {'med p/r':>8s} {'fwd':>6s} {'med f/r':>8s}")
    for name in charts if not args.online_only else ():
        base = base0 = None
        for hz in rates:
            dt = 1.0 / hz
            c, values, rows, n = case(name, hz)
            times = np.arange(n) * dt
            fns = {
                "run": lambda c=c, values=values: c.auto.run(pack_letters(values).tolist()),
                "check0": lambda c=c, values=values, times=times, dt=dt: check_views(c, values, [], times, dt),
                "pass": lambda c=c, rows=rows: robustness_value(c, rows, bisection),
                "fwd": lambda c=c, rows=rows: forward_pass(c, rows),
                "bisect": lambda c=c, rows=rows: robustness(c, rows),
            }
            for fn in fns.values():  # warm-up: the automata explore their states on the first trace
                fn()
            t, out = rounds(fns, args.repeat, max(1, 12000 // n))  # short traces: several calls per round
            if not out["pass"] == out["bisect"] == out["fwd"]:
                raise SystemExit(f"{name} at {hz} Hz: pass {out['pass']!r}, forward {out['fwd']!r},"
                                 f" bisection {out['bisect']!r}")
            per = 1e6 / n
            base = base or t["pass"] * per
            base0 = base0 or t["check0"] * per
            rt = rtamt_seconds(STL[name], np.array(rows), hz) if use_rtamt and hz <= args.rtamt_max_hz \
                and name in STL else None
            rts = f"{rt * per:8.2f}" if rt is not None else "-"
            print(f"{name:9s} {hz:5.0f}Hz {n:7d} {t['run'] * per:6.3f} {t['check0'] * per:7.3f} {t['pass'] * per:6.3f}"
                  f" {t['bisect'] * per:7.2f} {t['bisect'] / t['pass']:9.1f}x {t['pass'] / t['run']:7.2f}x"
                  f" {t['pass'] / t['check0']:8.2f}x {t['pass'] * per / base:9.2f}x"
                  f" {t['check0'] * per / base0:14.2f}x {rts:>8s} {median_ratio('pass', 'run'):7.2f}x"
                  f" {t['fwd'] * per:6.3f} {median_ratio('fwd', 'run'):7.2f}x"
                  f"  [{plan(c.chart)}; rob {out['pass']:.4g}]", flush=True)
    if args.offline_only:
        return 0
    print("\nverdict only, online, one trace: cost per sample [us] of OnlineMonitor.step_letters (B = 1),"
          " first 20 s, best of --repeat")
    print(f"{'chart':9s} {'rate':>7s} {'path':>5s} {'monitor':>8s} {'vs 10 Hz':>9s}")
    for name in charts:
        base = None
        for hz in rates:
            c, values, _, n = case(name, hz, 20.0)
            letters = np.asarray(pack_letters(values), dtype=np.int64).reshape(n, 1)

            def verdict(c=c, letters=letters):
                mon = OnlineMonitor(c, 1)
                for a in letters:
                    mon.step_letters(a)
                return int(mon.state[0])

            verdict()
            t, _ = rounds({"mon": verdict}, args.repeat)
            per = 1e6 / n
            base = base or t["mon"] * per
            print(f"{name:9s} {hz:5.0f}Hz {'table' if c.uses_table else 'lazy':>5s} {t['mon'] * per:8.2f}"
                  f" {t['mon'] * per / base:8.2f}x", flush=True)
    print("\nonline, one trace: cost per sample [us] of OnlineRobustness.step (running robustness) and of"
          " OnlineMonitor.step_letters (B = 1, verdict and status), first 20 s, best of --repeat")
    print(f"{'chart':9s} {'rate':>7s} {'robust':>8s} {'monitor':>8s} {'ratio':>6s} {'vs 10 Hz':>9s}")
    for name in charts:
        base = None
        for hz in rates:
            c, values, rows, n = case(name, hz, 20.0)
            if plan(c.chart) != "forward" and not online_pc_supported(c.chart):
                break
            per_sample = np.stack(rows, axis=1).tolist()
            letters = np.asarray(pack_letters(values), dtype=np.int64).reshape(n, 1)

            def online_rob(c=c, per_sample=per_sample):
                on = OnlineRobustness(c)
                for m in per_sample:
                    on.step(m)
                return on.value

            def online_mon(c=c, letters=letters):
                mon = OnlineMonitor(c, 1)
                for a in letters:
                    mon.step_letters(a)
                return mon.holds[0]

            online_mon()
            t, out = rounds({"rob": online_rob, "mon": online_mon}, args.repeat)
            if out["rob"] != robustness_value(c, rows, bisection):
                raise SystemExit(f"{name} at {hz} Hz: online {out['rob']!r} != offline")
            per = 1e6 / n
            base = base or t["rob"] * per
            path = type(OnlineRobustness(c)._root).__name__.strip("_")
            print(f"{name:9s} {hz:5.0f}Hz {t['rob'] * per:8.2f} {t['mon'] * per:8.2f} {t['rob'] / t['mon']:5.2f}x"
                  f" {t['rob'] * per / base:8.2f}x  [{path}]", flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
