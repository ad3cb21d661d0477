"""Free-start parts without duration bounds (tsc_core.robust_nfa): offline and online.

- The automaton's transfer against the max over every start of tests/reference.py's value.
- Charts with a concurrency of sequences (or a choice inside one) between other parts, which the
  pass used to leave to the bisection: the pass against the reference (short traces) and the
  bisection (1 Hz to 1 kHz, bounds in seconds on the other parts), online after every sample.
- zipper_script (the literal Fig. 2b) on generated zipper traces (irregular sample times too)
  and on episodes of the simulator: the pass, the check and the online value equal the bisection.
- Premise-consequence online (TrackedPC): a future of unbounded parts and a consequence of
  unbounded nodes and negated unbounded parts under choice and concurrency, after every sample, against the reference, the
  offline pass and the bisection.
- The blocked layout: robust_scan.scan_low_rows against the plain clamp loop (1 to 70,000
  columns), the transfer at block lengths 1 to 40 against one block.
- Premise-consequence online with a bounded window as the consequence beside a free future
  (BoundedPC): after every sample against the reference and the offline pass.
"""

from __future__ import annotations

import functools

import numpy as np
import pytest
import reference as ref
from abstract_trace import BOARD, NAMES, anode
from hypothesis import HealthCheck, given, reject, settings
from hypothesis import strategies as st
from test_lazy_monitor import zipper_traces
from test_robust_pass import DURS, MARGIN, walks

from tsc_core import CHARTS_DIR, load_chart
from tsc_core import robust as R
from tsc_core import robust_meet as M
from tsc_core import robust_nfa as N
from tsc_core import robust_online as RO
from tsc_core import robust_online_pc as ROP
from tsc_core import robust_scan as RS
from tsc_core.semantics.automata import TooLargeError
from tsc_core.semantics.monitor import OnlineMonitor, check_trace, compile_chart, robustness
from tsc_core.syntax.charts import TRUE, Choice, Concurrent, Not, PremiseConsequence, Seq

SETTINGS = dict(deadline=None, suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much])


def _compiled(chart, dt):
    try:
        return compile_chart(chart, BOARD, dt)
    except TooLargeError:
        reject()


def free_parts(names, leaves=5):
    """Parts without duration bounds or not: what the automaton covers."""
    leaf = st.sampled_from([anode(n) for n in names]) | st.just(TRUE) | st.just(anode(names[0], 0.0))
    return st.recursive(
        leaf,
        lambda inner: st.builds(lambda xs: Seq(tuple(xs)), st.lists(inner, min_size=2, max_size=3))
        | st.builds(lambda xs: Choice(tuple(xs)), st.lists(inner, min_size=2, max_size=2))
        | st.builds(lambda xs: Concurrent(tuple(xs)), st.lists(inner, min_size=2, max_size=3)),
        max_leaves=leaves,
    )


@st.composite
def timed(draw, names):
    lo = draw(st.sampled_from(DURS))
    hi = draw(st.sampled_from([d for d in DURS if d is None or lo is None or d >= lo]))
    return anode(draw(st.sampled_from(names)), lo, hi)


@st.composite
def free_start_charts(draw):
    """seq(X, concurrent(S1, S2, ..), Y[, Z]) with the concurrency's parts free (sequences and
    choices of unbounded nodes), X / Y / Z nodes with bounds in seconds or free parts."""
    names = NAMES[: draw(st.sampled_from([2, 3, 4]))]
    parts = draw(st.lists(free_parts(names, 4), min_size=2, max_size=3))
    conc = Concurrent(tuple(parts))
    outer = timed(names) | free_parts(names, 2) | st.just(TRUE)
    chain = [draw(outer), conc] + draw(st.lists(outer, min_size=0, max_size=2))
    return Seq(tuple(chain))


@settings(max_examples=150, **SETTINGS)
def reference_transfer(x, margins: dict, w, n: int, dt: float = 0.1) -> np.ndarray:
    """The plain definition of a part's transfer from weighted starts: at every end ``e`` the max
    over the starts ``b < e`` of ``min(w[b], rho(x, [b, e)))``, with ``rho`` from tests/reference.py
    (``-inf`` where no start reaches)."""
    key = ref.truth_key(margins)
    want = np.full(n + 1, -np.inf)
    for e in range(1, n + 1):
        for b in range(e):
            want[e] = max(want[e], min(w[b], ref.robustness_on(x, key, b, e, dt)))
    return want


@given(st.data())
def test_transfer_equals_every_start(data):
    names = NAMES[: data.draw(st.sampled_from([1, 2, 3]))]
    x = data.draw(free_parts(names, 6))
    assert N.nfa_ok(x)
    n = data.draw(st.integers(1, 8))
    margins = {k: data.draw(st.lists(MARGIN, min_size=n, max_size=n)) for k in names}
    w = np.array(data.draw(st.lists(MARGIN, min_size=n, max_size=n)))
    want = reference_transfer(x, margins, w, n)
    got = N.nfa_transfer(x, {k: np.asarray(v, dtype=float) for k, v in margins.items()}, w)
    assert np.array_equal(got, want), (x, got, want)


@settings(max_examples=60, **SETTINGS)
@given(st.data())
def test_meet_equals_the_transfer_against_end_weights(data):
    """``nfa_meet`` (the automaton split in a forward and a backward half, issue 26 stop 33) equals
    ``max_e min(nfa_transfer(x, w)[e], z[e])``: ties and infinities at a few samples, random walks
    up to 300 samples (blocks of 8, carries scanned), starts and ends cut to ``-inf`` at both sides."""
    names = NAMES[: data.draw(st.sampled_from([1, 2, 3]))]
    x = data.draw(free_parts(names, 7))
    assert N.nfa_ok(x)
    mode = data.draw(st.sampled_from(["ties", "walks", "persist"]))
    if mode == "ties":
        n = data.draw(st.integers(1, 8))
        margins = {k: np.array(data.draw(st.lists(MARGIN, min_size=n, max_size=n))) for k in names}
        w = np.array(data.draw(st.lists(MARGIN, min_size=n, max_size=n)))
        z = np.array(data.draw(st.lists(MARGIN, min_size=n + 1, max_size=n + 1)))
    else:
        n = data.draw(st.integers(1, 300) if mode == "walks" else st.integers(100, 300))
        m = data.draw(walks(len(names) + 2, n + 1))
        margins = {k: m[j][:n] for j, k in enumerate(names)}
        w, z = m[-2][:n].copy(), m[-1].copy()
        b = data.draw(st.integers(0, n - 1))
        w[:b] = -np.inf
        z[n + 1 - data.draw(st.integers(0, n)) :] = -np.inf
        if mode == "persist":  # one early start, high margins, the last ends: across many blocks
            b = min(b, 9)
            w = np.full(n, -np.inf)
            w[b] = m[-2][b]
            z = m[-1].copy()
            z[: n + 1 - data.draw(st.integers(1, 3))] = -np.inf
            for k in names:
                margins[k] = margins[k] + 100.0 * (np.arange(n) > b)
    want = float(np.minimum(N.nfa_transfer(x, margins, w), z).max())
    assert M.nfa_meet(x, margins, w, z) == want, x


def _clamp_loop(L, H):
    """The plain sequential clamp scan: y = min(max(y, L[:, j]), H[:, j]) from -inf."""
    y, out = np.full(L.shape[0], -np.inf), np.empty_like(L)
    for j in range(L.shape[1]):
        y = np.minimum(np.maximum(y, L[:, j]), H[:, j])
        out[:, j] = y
    return out


@settings(max_examples=10, **SETTINGS)
@given(st.integers(1, 4), st.sampled_from([1, 9, 17, 100, 1025, 5000, 9000, 70000]), st.integers(0, 2**32 - 1))
def test_scan_low_rows_equals_the_plain_loop(rows, k, seed):
    """Every block length scan_low_rows picks (8 up to 64 columns), carries recursing, ties and
    infinities included."""
    rng = np.random.default_rng(seed)
    x = rng.normal(size=(rows, k)).round(1)
    u = rng.normal(size=(rows, k)).round(1)
    u[rng.random((rows, k)) < 0.1] = -np.inf
    x[rng.random((rows, k)) < 0.02] = np.inf
    L = np.minimum(u, x)
    assert np.array_equal(RS.scan_low_rows(L, x), _clamp_loop(L, x))


@settings(max_examples=30, **SETTINGS)
@given(st.data())
def test_transfer_in_every_block_length(data):
    """The blocked transfer with blocks of 1 to 40 samples (the default: 8) equals the one with a
    single block, which is the plain column loop."""
    names = NAMES[: data.draw(st.sampled_from([1, 2, 3]))]
    x = data.draw(free_parts(names, 6))
    n = data.draw(st.integers(1, 90))
    m = data.draw(walks(len(names) + 1, n))
    margins = {k: m[j] for j, k in enumerate(names)}
    w = m[-1].copy()
    w[: data.draw(st.integers(0, n - 1))] = -np.inf
    old = N.block_len
    try:
        N.block_len = lambda k: k
        want = N.nfa_transfer(x, margins, w)
        for D in (1, 2, 3, 7, 40):
            N.block_len = lambda k, D=D: min(k, D)
            assert np.array_equal(N.nfa_transfer(x, margins, w), want), D
    finally:
        N.block_len = old


@settings(max_examples=80, **SETTINGS)
@given(free_start_charts(), st.integers(1, 9), st.sampled_from([0.5, 1.0, 0.3]), st.data())
def test_free_start_concurrency_equals_reference_and_bisection(chart, n, dt, data):
    assert R.plan(chart) in ("forward", "backward")
    c = _compiled(chart, dt)
    if not c.node_names:  # no views: no margins to read (the check decides by the verdict)
        return
    margins = {k: data.draw(st.lists(MARGIN, min_size=n, max_size=n)) for k in c.node_names}
    want = ref.robustness(chart, margins, n, dt)
    marg = [np.asarray(margins[k], dtype=float) for k in c.node_names]
    assert R.robustness_value(c, marg) == want == robustness(c, marg)


@settings(max_examples=40, **SETTINGS)
@given(free_start_charts(), st.sampled_from([1.0, 10.0, 50.0, 200.0, 1000.0]), st.integers(1, 150), st.data())
def test_free_start_concurrency_at_rates_and_online(chart, hz, n, data):
    """Long traces at 1 Hz to 1 kHz against the bisection; online after every sample, the pass."""
    c = _compiled(chart, 1.0 / hz)
    k = len(c.node_names)
    if not k:
        return
    m = data.draw(walks(k, n))
    rows = [m[j] for j in range(k)]
    try:
        want = robustness(c, rows)
    except TooLargeError:
        reject()
    assert R.robustness_value(c, rows) == want
    if R.plan(chart) != "forward":
        return
    on = RO.OnlineRobustness(c)
    for i in range(n):
        assert on.step(m[:, i].tolist()) == R.robustness_value(c, [r[: i + 1] for r in rows]), i
    assert on.value == want


# -- zipper_script -------------------------------------------------------------------------------


@functools.lru_cache(maxsize=2)
def script(dt):
    return load_chart(CHARTS_DIR / "zipper_script.yaml").compile(dt)


def _margins(c, sig):
    _, margins = c.view_values(sig)
    n = len(next(iter(sig.values())))
    return [np.broadcast_to(np.asarray(m, dtype=float), (n,)) for m in margins]


@settings(max_examples=25, **SETTINGS)
@given(zipper_traces(), st.integers(0, 2**32 - 1))
def test_zipper_script_pass_equals_bisection_on_generated_traces(trace, seed):
    sig, t = trace
    c = script(0.1)
    assert R.plan(c.chart) == "forward"
    marg = _margins(c, sig)
    want = robustness(c, marg)
    assert R.robustness_value(c, marg) == want
    res = check_trace(c, sig, t, 0.1)
    assert res.robustness == want
    irregular = np.cumsum(np.random.default_rng(seed).uniform(0.02, 0.2, len(t)))
    assert check_trace(c, sig, irregular, 0.1).robustness == want  # bounds count samples; there are none
    assert R.robustness_result(c, sig, robustness).method == "pass"


@functools.lru_cache(maxsize=1)
def sim_traces():
    """Whole zipper_v1 episodes of the scripted drivers (compliant, and b cutting in / merging
    late), each world's signals up to its end."""
    import scenarios

    out = []
    for b in ("compliant", "cut_in", "late"):
        core = scenarios.make_batched("zipper_v1", 2, drivers={"a": "compliant", "b": b, "c": "compliant"})
        core.reset(seed=100)
        rows = [{k: np.array(v) for k, v in core.signals.items()}]
        done, ends = np.zeros(2, dtype=bool), np.zeros(2, dtype=int)
        while not done.all():
            r = core.step(np.zeros((2, len(core.external), 2)))
            rows.append({k: np.array(v) for k, v in core.signals.items()})
            end = (r.terminated | r.truncated) & ~done
            ends[end] = len(rows)
            done |= end
        for w in range(2):
            out.append((b, core.dt, {k: np.array([row[k][w] for row in rows[: ends[w]]]) for k in rows[0]}))
    return out


@pytest.mark.parametrize("case", range(6))
def test_zipper_script_on_simulated_episodes(case):
    """Offline: the pass, the check and the bisection agree; online (OnlineMonitor, robustness=True)
    the running value equals the pass on prefixes and the bisection at the end."""
    driver, dt, sig = sim_traces()[case]
    c = script(dt)
    marg = _margins(c, sig)
    n = len(marg[0])
    want = robustness(c, marg)
    assert R.robustness_value(c, marg) == want
    assert check_trace(c, sig, np.arange(n) * dt, dt).robustness == want
    mon = OnlineMonitor(c, 1, robustness=True)
    for i in range(n):
        mon.step({k: v[i : i + 1] for k, v in sig.items()})
        if i % 97 == 0:
            assert mon.robustness[0] == R.robustness_value(c, [m[: i + 1] for m in marg]), (driver, i)
    assert mon.robustness[0] == want
    if driver != "compliant":
        assert want < 0


# -- premise-consequence online beyond a true future ---------------------------------------------


@st.composite
def tracked_pc_charts(draw):
    """History: any chart the forward pass reads (bounds in seconds); future: a free part
    (true included); consequence: unbounded nodes, true and not (a free part) under choice and
    concurrency."""
    names = NAMES[: draw(st.sampled_from([1, 2, 3]))]
    leaf = st.sampled_from([anode(n) for n in names]) | st.just(TRUE) | st.builds(Not, free_parts(names, 3))
    cons = st.recursive(leaf, lambda inner: st.builds(lambda xs: Choice(tuple(xs)), st.lists(inner, min_size=2,
                                                                                               max_size=3))
                        | st.builds(lambda xs: Concurrent(tuple(xs)), st.lists(inner, min_size=2, max_size=3)),
                        max_leaves=6)
    hist = timed(names) | free_parts(names, 3) | st.builds(lambda a, b: Seq((a, b)), timed(names), timed(names))
    chart = PremiseConsequence(draw(hist.filter(R.supported)), draw(free_parts(names, 4)), draw(cons))
    if ROP.neg_clauses(chart.consequence) is None:
        reject()
    assert RO.online_pc_supported(chart)
    return chart


@settings(max_examples=100, **SETTINGS)
@given(tracked_pc_charts(), st.sampled_from([0.1, 0.25, 0.5]), st.integers(1, 9), st.data())
def test_tracked_pc_equals_reference_on_every_prefix(chart, dt, n, data):
    c = _compiled(chart, dt)
    margins = {k: data.draw(st.lists(MARGIN, min_size=n, max_size=n)) for k in c.node_names}
    on = RO.OnlineRobustness(c)
    for i in range(n):
        v = on.step([margins[k][i] for k in c.node_names])
        want = ref.robustness(chart, {k: margins[k][: i + 1] for k in c.node_names}, i + 1, dt)
        assert v == want, (i, v, want)


@settings(max_examples=40, **SETTINGS)
@given(tracked_pc_charts(), st.sampled_from([1.0, 10.0, 50.0, 200.0, 1000.0]), st.integers(1, 120), st.data())
def test_tracked_pc_equals_pass_and_bisection_at_rates(chart, hz, n, data):
    c = _compiled(chart, 1.0 / hz)
    k = len(c.node_names)
    if not k:
        return
    m = data.draw(walks(k, n))
    rows = [m[j] for j in range(k)]
    on = RO.OnlineRobustness(c)
    for i in range(n):
        v = on.step(m[:, i].tolist())
        assert v == R.robustness_value(c, [r[: i + 1] for r in rows], robustness), i
    try:
        assert v == robustness(c, rows)
    except TooLargeError:
        reject()


def test_neg_clauses_and_what_stays_outside():
    a, b, c = anode("p0"), anode("p1"), anode("p2")
    none = frozenset()
    assert ROP.neg_clauses(Choice((a, Concurrent((b, c))))) == [(frozenset({"p0", "p1"}), none),
                                                               (frozenset({"p0", "p2"}), none)]
    assert ROP.neg_clauses(Concurrent((a, Choice((a, b))))) == [(frozenset({"p0"}), none)]  # {p0, p1}: no larger
    assert ROP.neg_clauses(Choice((a, TRUE))) == []
    assert ROP.neg_clauses(Choice((a, Not(Seq((b, c)))))) == [(frozenset({"p0"}), frozenset({Seq((b, c))}))]
    assert ROP.neg_clauses(Choice((a, anode("p1", 0.2)))) is None
    assert ROP.neg_clauses(Not(anode("p1", 0.2))) is None
    assert ROP.neg_clauses(Seq((a, b))) is None
    for chart in (PremiseConsequence(a, anode("p1", 0.2), c), PremiseConsequence(a, TRUE, Seq((a, b))),
                  PremiseConsequence(a, b, Not(Seq((anode("p1", 0.2), c)))),
                  PremiseConsequence(a, b, Concurrent((c, Not(anode("p1", 0.2))))),
                  PremiseConsequence(a, b, Choice((a, anode("p1", 0.2))))):
        assert not RO.online_pc_supported(chart)
    assert RO.online_pc_supported(PremiseConsequence(a, b, anode("p1", 0.2, 0.5)))  # BoundedPC
    assert RO.online_pc_supported(PremiseConsequence(a, b, Not(anode("p1", 0.2))))  # BoundedPC, negated


@st.composite
def bounded_pc_charts(draw):
    """History: any chart the forward pass reads; future: a free part (true included);
    consequence: a window with duration bounds in seconds (a node, true, or a concurrency of
    them), or its negation (stop 32), which TrackedPC leaves (BoundedPC: the starts in bands by
    age)."""
    names = NAMES[: draw(st.sampled_from([1, 2, 3]))]
    window = timed(names) | st.builds(lambda a, b: Concurrent((a, b)), timed(names), timed(names) | st.just(TRUE))
    window = window | st.builds(Not, window)
    hist = timed(names) | free_parts(names, 3) | st.builds(lambda a, b: Seq((a, b)), timed(names), timed(names))
    chart = PremiseConsequence(draw(hist.filter(R.supported)), draw(free_parts(names, 4)), draw(window))
    assert RO.online_pc_supported(chart)
    return chart


@settings(max_examples=30, **SETTINGS)
@given(bounded_pc_charts(), st.sampled_from([0.01, 0.05, 0.1, 0.25]), st.integers(1, 12), st.data())
def test_bounded_pc_equals_reference_on_every_prefix(chart, dt, n, data):
    c = _compiled(chart, dt)
    margins = {k: data.draw(st.lists(MARGIN, min_size=n, max_size=n)) for k in c.node_names}
    on = RO.OnlineRobustness(c)
    for i in range(n):
        v = on.step([margins[k][i] for k in c.node_names])
        want = ref.robustness(chart, {k: margins[k][: i + 1] for k in c.node_names}, i + 1, dt)
        assert v == want, (i, v, want)


@settings(max_examples=25, **SETTINGS)
@given(bounded_pc_charts(), st.sampled_from([10.0, 50.0, 200.0, 1000.0]), st.integers(1, 150), st.data())
def test_bounded_pc_equals_pass_at_rates(chart, hz, n, data):
    """Bounds of up to hundreds of samples, so the bands fill, flip and pass starts on."""
    c = _compiled(chart, 1.0 / hz)
    k = len(c.node_names)
    m = data.draw(walks(k, n))
    rows = [m[j] for j in range(k)]
    on = RO.OnlineRobustness(c)
    for i in range(n):
        v = on.step(m[:, i].tolist())
        assert v == R.robustness_value(c, [r[: i + 1] for r in rows], robustness), i


@settings(max_examples=25, **SETTINGS)
@given(st.data())
def test_bounded_pc_negated_window_takes_the_band(data):
    """A consequence ``not W`` (W a window with bounds) beside a future other than true: the
    negated BoundedPC (before stop 32 refused online), after every sample against the reference
    and, on longer traces at 10 Hz to 1 kHz, against the offline pass."""
    names = NAMES[: data.draw(st.sampled_from([2, 3]))]
    w = data.draw(timed(names) | st.builds(lambda a, b: Concurrent((a, b)), timed(names), timed(names)))
    fut = data.draw(free_parts(names, 3).filter(lambda f: not isinstance(f, type(TRUE))))
    hist = data.draw(timed(names) | free_parts(names, 2))
    chart = PremiseConsequence(hist, fut, Not(w))
    if not R.supported(hist):
        reject()
    hz = data.draw(st.sampled_from([10.0, 50.0, 1000.0]))
    c = _compiled(chart, 1.0 / hz)
    on = RO.OnlineRobustness(c)
    if not ROP.tracked_ok(chart):  # W unbounded: TrackedPC's negated clause
        assert isinstance(on._root, RO.BoundedPC) and on._root.negated
    k, n = len(c.node_names), data.draw(st.integers(1, 40))
    m = data.draw(walks(k, n))
    for i in range(n):
        v = on.step(m[:, i].tolist())
        assert v == R.robustness_value(c, [m[j, : i + 1] for j in range(k)], robustness), i
        if i < 6:
            want = ref.robustness(chart, {nm: list(m[j, : i + 1]) for j, nm in enumerate(c.node_names)}, i + 1, 1.0 / hz)
            assert v == want, (i, v, want)


@settings(max_examples=25, **SETTINGS)
@given(st.data())
def test_meet_in_every_block_length_on_kept_buffers(data):
    """``nfa_meet`` with blocks of 1 to 9 samples (issue 26 stop 34: the kept buffers, the carries'
    scan on the rows laid end to end) equals the transfer's value; each block length sees two traces
    of one length and then one of another length with the same number of blocks, so the buffers a
    call finds were written by a call on other data (nothing may carry over)."""
    names = NAMES[: data.draw(st.sampled_from([1, 2, 3]))]
    x = data.draw(free_parts(names, 7))
    n = data.draw(st.integers(2, 120))
    traces = []
    for _ in range(3):
        m = data.draw(walks(len(names) + 2, n + 1))
        margins = {k: m[j][:n] for j, k in enumerate(names)}
        w, z = m[-2][:n].copy(), m[-1].copy()
        w[: data.draw(st.integers(0, n // 3))] = -np.inf
        z[n + 1 - data.draw(st.integers(0, n // 3)) :] = -np.inf
        traces.append((margins, w, z))
    old = M.block_len
    try:
        for D in range(1, 10):
            M.block_len = lambda k, D=D: D
            for i, (margins, w, z) in enumerate(traces):
                if i == 2:  # one sample less: the same blocks unless a block boundary is crossed
                    margins, w, z = {k: v[1:] for k, v in margins.items()}, w[1:], z[1:]
                want = float(np.minimum(N.nfa_transfer(x, margins, w), z).max())
                assert M.nfa_meet(x, margins, w, z) == want, (x, D, i)
    finally:
        M.block_len = old


def test_meet_buffers_are_counted_before_they_are_built():
    """``meet_fits`` decides by ``buffer_bytes`` (the buffers' size without building them): it is the size
    of the buffers built, for the zipper script's automaton and a small one."""
    script = load_chart(CHARTS_DIR / "zipper_script.yaml").chart.parts[1]
    for x in (script, Concurrent((anode(NAMES[0]), Seq((anode(NAMES[1]), anode(NAMES[2])))))):
        lay = M.meet_layout(x)
        for D, nb in ((1, 1), (4, 3), (8, 100)):
            assert M.MeetBuffers(lay, D, nb).nbytes == M.buffer_bytes(lay, D, nb)
    assert M.meet_fits(script, 600) and not M.meet_fits(script, 10**6)
