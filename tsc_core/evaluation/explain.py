"""Why a chart was violated: the failing node, the atom, the margin in units, the entities, the time.

:func:`explain` reads a :class:`~tsc_core.semantics.monitor.CheckResult` together with the trace it came
from and answers the question an engineer asks of a verdict:

- **violated for good** (``result.first_violation`` set): at the sample ``i`` where no
  continuation could satisfy the chart any more, which node's view made the difference. A node
  *matters* when flipping its view's value at that one sample (and nothing else) would have kept
  the chart satisfiable; nodes that fail there harmlessly (a queue that has not formed yet) are
  left out. If no single flip saves the chart, every node whose view fails at ``i`` is named.
- **pending at the end** (verdict ``violated`` but never violated for good: the trace stopped
  before the chart was complete): the nodes that, had their view held on a final stretch of the
  trace (the last 1, 2, 4, ... samples), would have made the chart hold; failing that, every
  node whose view fails at the last sample.

For each node that matters, its view is decomposed at that sample down to the atoms that
determine its value (``and`` that fails: every failing part; ``or`` that fails: every part;
``not``: the part, with the wanted value flipped; a view that holds: the part that decides its
margin). Each atom is reported with its signed margin (``tsc_core.syntax.views``: ``l < r`` has margin
``r - l``), the unit of that margin when the quantities share one (``m``, ``m/s``, ``rad``), the
values of the entity attributes it reads, and for position comparisons of two vehicles who is
behind whom::

    Q not reached (t = 40.00 s, the last sample): b.x < a.x - 5 fails by 7.3 m (b is 2.3 m behind a)
    NW broken at t = 17.54 s: overlaps(b, works) holds by 0.41 m (must not); b at x = 296.6 m, y = 1.9 m

The robustness is decomposed as well: the (node, sample, atom) whose margin equals the chart's
robustness value (among ties, a node that matters first, then the sample nearest the decisive one).

Only public results are used: the :class:`~tsc_core.semantics.monitor.CheckResult`, the compiled chart's
views and node names, :func:`~tsc_core.semantics.monitor.pack_letters` and an
:class:`~tsc_core.semantics.monitor.OnlineMonitor` (whose state is copied to test the flips). numpy only. The
records it returns (:class:`~tsc_core.evaluation.explain_records.Explanation` and its parts) are
:mod:`tsc_core.evaluation.explain_records`.
"""

from __future__ import annotations

import re
from collections.abc import Mapping

import numpy as np

from ..robust import RobustnessResult, robustness_result
from ..semantics.monitor import CheckResult, CompiledChart, OnlineMonitor, Status, end_times, pack_letters, run_states
from ..syntax.charts import PremiseConsequence
from ..syntax.view_syntax import And, Attr, BinOp, BoolConst, Compare, Func, Geo, Neg, Not, Num
from ..syntax.views import Evaluator, attr_refs, format_atom_text
from .explain_records import AtomFact, Explanation, NodeReason

__all__ = ["check_explained", "explain", "format_atom_text"]

#: Units of entity and region attributes (anything else has no known unit).
UNITS = {"x": "m", "y": "m", "length": "m", "width": "m", "wheelbase": "m", "x_min": "m", "x_max": "m",
         "y_min": "m", "y_max": "m", "v": "m/s", "heading": "rad", "a": "m/s²"}


# ---------------------------------------------------------------------------------------------
# Atom text, units and context

def _attrs(e, out: list) -> None:
    """Append the attribute references of ``e`` not yet in ``out`` (first-seen order)."""
    for a in attr_refs(e):
        if a not in out:
            out.append(a)


def _has_product(e) -> bool:
    if isinstance(e, BinOp):
        return e.op in "*/" and not (isinstance(e.right, Num) or isinstance(e.left, Num)) or \
            _has_product(e.left) or _has_product(e.right)
    if isinstance(e, Neg):
        return _has_product(e.arg)
    if isinstance(e, Func):
        return any(_has_product(a) for a in e.args if not isinstance(a, Attr))
    return False


def _unit(atom) -> str:
    if isinstance(atom, Geo):
        return "m"
    attrs: list = []
    _attrs(atom.left, attrs)
    _attrs(atom.right, attrs)
    if _has_product(atom.left) or _has_product(atom.right):
        return ""
    units = set()
    for a in attrs:
        if not a.attr:  # distance(p, q)
            units.add("m")
        else:
            units.add(UNITS.get(a.attr, "?"))
    return units.pop() if len(units) == 1 and "?" not in units else ""


def _at(arr, i: int) -> float:
    a = np.asarray(arr, dtype=float)
    return float(a) if a.ndim == 0 else float(a.reshape(-1)[i])


def _facts_context(atom, ev: Evaluator, i: int) -> tuple[dict[str, float], str]:
    values: dict[str, float] = {}
    if isinstance(atom, Geo):
        ents = [atom.entity] + ([] if atom.target_is_region else [atom.target])
        for e in ents:
            for k in ("x", "y"):
                try:
                    values[f"{e}.{k}"] = _at(ev.attr(e, k), i)
                except KeyError:
                    pass
        ctx = ", ".join(f"{e} at x = {values[f'{e}.x']:.1f} m, y = {values[f'{e}.y']:.1f} m"
                        for e in ents if f"{e}.x" in values and f"{e}.y" in values)
        return values, ctx
    attrs: list = []
    _attrs(atom.left, attrs)
    _attrs(atom.right, attrs)
    for a in attrs:
        if a.attr and not a.is_region:
            try:
                values[f"{a.owner}.{a.attr}"] = _at(ev.attr(a.owner, a.attr), i)
            except KeyError:
                pass
    ents = [a for a in attrs if not a.is_region and a.attr]
    owners = sorted({a.owner for a in ents}, key=[a.owner for a in ents].index)
    ctx = ""
    if len(owners) == 2 and {a.attr for a in ents} == {"x"}:  # a gap along the road
        p, q = owners
        d = values[f"{p}.x"] - values[f"{q}.x"]
        rel = "ahead of" if d > 0 else "behind"
        ctx = f"{p} is {abs(d):.1f} m {rel} {q}" if d != 0 else f"{p} is level with {q}"
    elif len(owners) == 2 and {a.attr for a in ents} == {"v"}:
        p, q = owners
        d = values[f"{p}.v"] - values[f"{q}.v"]
        ctx = f"{p} is {abs(d):.1f} m/s {'faster' if d > 0 else 'slower'} than {q}"
    elif len(values) <= 3:
        ctx = ", ".join(f"{k} = {v:.2f}" + (f" {UNITS[k.split('.')[1]]}" if k.split(".")[1] in UNITS else "")
                        for k, v in values.items())
        lanes = [r for r in ev.board.regions.values() if getattr(r, "kind", "") == "lane"]
        for key, v in values.items():  # a lateral position: name the lane it is in
            ent, attr = key.split(".")
            if attr == "y" and lanes:
                inside = [r.name for r in lanes if r.attribute("y_min") < v < r.attribute("y_max")]
                ctx += f", {ent} in {' and '.join(inside)}" if inside else f", {ent} on no lane"
    return values, ctx


# ---------------------------------------------------------------------------------------------
# Decomposing a view at one sample


def _value_at(expr, cache: dict, i: int) -> tuple[bool, float]:
    """(value, margin) of a boolean sub-expression at sample i, from the atom cache."""
    if isinstance(expr, (Compare, Geo)):
        v, m = cache[expr]
        return bool(np.asarray(v).reshape(-1)[i] if np.ndim(v) else v), _at(m, i)
    if isinstance(expr, BoolConst):
        return expr.value, np.inf if expr.value else -np.inf
    if isinstance(expr, Not):
        v, m = _value_at(expr.arg, cache, i)
        return not v, -m
    parts = [_value_at(a, cache, i) for a in expr.args]
    if isinstance(expr, And):
        return all(p[0] for p in parts), min(p[1] for p in parts)
    return any(p[0] for p in parts), max(p[1] for p in parts)


def _deciding(expr, cache: dict, i: int, wanted: bool = True) -> list[tuple[object, bool]]:
    """Atoms (with the value their node needed) that decide the expression's value at sample i."""
    if isinstance(expr, (Compare, Geo)):
        return [(expr, wanted)]
    if isinstance(expr, BoolConst):
        return []
    if isinstance(expr, Not):
        return _deciding(expr.arg, cache, i, not wanted)
    vals = [_value_at(a, cache, i) for a in expr.args]
    value = all(v for v, _ in vals) if isinstance(expr, And) else any(v for v, _ in vals)
    # the effective connective once `not`s are pushed in: And wanted true / Or wanted false = "all"
    conj = isinstance(expr, And) == wanted
    target = value == wanted  # does the sub-expression have the wanted value?
    out: list = []
    if target:  # it has the wanted value: the part closest to losing it decides the margin
        sign = 1 if wanted else -1
        k = min(range(len(vals)), key=lambda j: sign * vals[j][1]) if conj else \
            max(range(len(vals)), key=lambda j: sign * vals[j][1])
        return _deciding(expr.args[k], cache, i, wanted)
    for a, (v, _) in zip(expr.args, vals):
        if conj and v != wanted:  # every part that lacks the wanted value
            out += _deciding(a, cache, i, wanted)
        elif not conj:  # or-like and not met: every part fails
            out += _deciding(a, cache, i, wanted)
    return out


def _margin_atom(expr, cache: dict, i: int, sign: int = 1):
    """The atom whose margin equals the expression's margin at sample i (and its sign)."""
    if isinstance(expr, (Compare, Geo)):
        return expr, sign
    if isinstance(expr, BoolConst):
        return None, sign
    if isinstance(expr, Not):
        return _margin_atom(expr.arg, cache, i, -sign)
    vals = [_value_at(a, cache, i)[1] for a in expr.args]
    k = int(np.argmin(vals)) if isinstance(expr, And) else int(np.argmax(vals))
    return _margin_atom(expr.args[k], cache, i, sign)


# ---------------------------------------------------------------------------------------------
# Which nodes matter


def _tables(compiled: CompiledChart):
    """(transition table as lists, status per state, holds per state) when the compiled chart
    exposes them (scalar stepping, ~50x faster than a batch-of-one monitor); else None, and the
    public OnlineMonitor does the stepping."""
    tl, st, ho = (getattr(compiled, k, None) for k in ("table_list", "status", "holds"))
    return None if tl is None or st is None or ho is None else (tl, st, ho)


def _states_after(compiled: CompiledChart, letters: np.ndarray) -> np.ndarray:
    fast = _tables(compiled)
    if fast is not None:
        return np.asarray(run_states(fast[0], letters.tolist()), dtype=np.int64)
    mon = OnlineMonitor(compiled, 1)
    out = np.empty(len(letters), dtype=np.int64)
    for i, a in enumerate(letters.tolist()):
        mon.step_letters(np.array([a], dtype=letters.dtype))
        out[i] = mon.state[0]
    return out


def _run_from(compiled: CompiledChart, start_state: int, letters: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(status, holds) after each of a batch of letter rows (B, w), all started in one saved state."""
    fast = _tables(compiled)
    if fast is not None:
        tl, st, ho = fast
        final = []
        for row in letters.tolist():
            s = start_state
            for a in row:
                s = tl[s][a]
            final.append(s)
        idx = np.asarray(final, dtype=np.int64)
        return np.asarray(st)[idx], np.asarray(ho)[idx]
    mon = OnlineMonitor(compiled, letters.shape[0])
    mon.set_state({"state": np.full(letters.shape[0], start_state, dtype=np.int32)})
    for i in range(letters.shape[1]):
        mon.step_letters(letters[:, i])
    return mon.status, mon.holds


def _letters(values: list[np.ndarray], n: int) -> np.ndarray:
    if not values:
        return np.zeros(n, dtype=np.uint8)
    return np.broadcast_to(pack_letters(values), (n,)).copy()


def _mattering_at_violation(compiled, letters, states, i) -> list[int]:
    k = len(compiled.node_names)
    if k == 0:
        return []
    start = int(states[i - 1]) if i > 0 else 0
    rows = np.repeat(letters[i:i + 1][None, :], k, axis=0).astype(np.int64)
    for j in range(k):
        rows[j, 0] ^= 1 << j
    status, _ = _run_from(compiled, start, rows.astype(letters.dtype))
    saved = status != Status.VIOLATED
    return [j for j in range(k) if saved[j]]


def _in_progress(compiled, cause: str | None) -> list[int]:
    """Nodes named after "in progress:" in a pending cause (``check_trace``'s wording), if any."""
    if not cause or "in progress:" not in cause:
        return []
    text = cause.split("in progress:", 1)[1]
    return [j for j, name in enumerate(compiled.node_names)
            if re.search(rf"(?<![\w.]){re.escape(name)}(?![\w.])", text)]


def _mattering_at_end(compiled, letters, states, n, candidates: list[int]) -> list[int]:
    k = len(compiled.node_names)
    if not candidates:
        return []
    widths = []
    w = 1
    while w <= n:
        widths.append(w)
        w *= 2
    if widths[-1] != n:
        widths.append(n)
    for w in widths:  # the shortest final stretch on which some node's holding saves the chart
        start = int(states[n - w - 1]) if n - w - 1 >= 0 else 0
        rows = np.repeat(letters[n - w:][None, :], k, axis=0).astype(np.int64)
        for j in range(k):
            rows[j] |= 1 << j
        _, holds = _run_from(compiled, start, rows[candidates].astype(letters.dtype))
        ok = [j for j, h in zip(candidates, holds) if bool(h)]
        if ok:
            return ok
    return []


# ---------------------------------------------------------------------------------------------
# The entry point


def explain(
    compiled: CompiledChart,
    signals: Mapping[str, np.ndarray],
    times: np.ndarray,
    result: CheckResult,
    dt: float | None = None,
    atoms: Mapping | None = None,
) -> Explanation:
    """Explain ``result`` (from :func:`~tsc_core.semantics.monitor.check_trace` on the same signals and times).

    ``atoms``: atom -> (values, margins) per sample, already computed (an online run's, see
    :mod:`tsc_core.evaluation.recorded`); the views are then combined from them instead of evaluated again
    (``signals`` still give the attribute values quoted in the facts)."""
    times = np.asarray(times, dtype=float)
    n = len(times)
    tt = end_times(times, dt if dt is not None else compiled.dt)
    ev = Evaluator(compiled.board, signals)
    cache: dict = dict(atoms or {})
    values = []
    for v in compiled.views:
        b, _ = v.evaluate(signals, ev, cache)
        values.append(np.broadcast_to(np.asarray(b, dtype=bool), (n,)))
    letters = _letters(values, n)
    status = np.asarray(result.status)
    bad = np.flatnonzero(status == Status.VIOLATED)
    kind: str | None = None
    t_dec: float | None = None
    i = n - 1
    chosen: list[int] = []
    if result.verdict == "violated":
        states = _states_after(compiled, letters)
        if len(bad):
            kind, i = "violated", int(bad[0])
            t_dec = float(tt[i])
            chosen = _mattering_at_violation(compiled, letters, states, i)
        else:
            kind, i = "pending", n - 1
            t_dec = float(times[i])
            failing = [j for j in range(len(values)) if not values[j][i]]
            front = [j for j in _in_progress(compiled, result.cause) if j in failing]
            chosen = _mattering_at_end(compiled, letters, states, n, front or failing) or front
        if not chosen:
            chosen = [j for j in range(len(values)) if not values[j][i]]
    nodes = []
    for j in chosen:
        view = compiled.views[j]
        held = bool(values[j][i])
        wanted_view = not held if kind == "violated" else True
        facts = []
        for atom, wanted in _deciding(view.expr, cache, i, wanted_view):
            facts.append(_fact(compiled.node_names[j], atom, wanted, ev, cache, i, times))
        facts.sort(key=lambda f: (f.ok, -abs(f.margin) if np.isfinite(f.margin) else -np.inf))
        nodes.append(NodeReason(compiled.node_names[j], view.text.strip(), float(times[i]) if kind == "pending"
                                else float(tt[i]), i, held, "broken" if kind == "violated" else "not reached",
                                tuple(facts)))
    robust = robustness_result(compiled, signals, evaluator=ev, cache=cache, value=result.robustness)
    rob_atom, rob_sign = _robustness_atom(compiled, robust, cache, ev, times, chosen, i)
    return Explanation(compiled.name, result.verdict, kind, t_dec, tuple(nodes), float(result.robustness), rob_atom,
                       rob_sign, isinstance(compiled.chart, PremiseConsequence), robust)


def _fact(node: str, atom, wanted: bool, ev: Evaluator, cache: dict, i: int, times: np.ndarray) -> AtomFact:
    v, m = cache[atom] if atom in cache else ev.atom(atom)
    vals, ctx = _facts_context(atom, ev, i)
    holds = bool(np.asarray(v).reshape(-1)[i] if np.ndim(v) else v)
    return AtomFact(node, format_atom_text(atom), float(times[i]), i, holds, wanted, _at(m, i), _unit(atom), vals, ctx)


def _robustness_atom(compiled, robust: RobustnessResult, cache: dict, ev: Evaluator, times: np.ndarray,
                     prefer: list[int], near: int) -> tuple[AtomFact | None, int]:
    """The atom whose margin is the robustness: among the samples where a node's signed margin
    equals the value (``robust.hits``, from the same reading of the margins), a node that matters
    first, then the sample nearest ``near``."""
    best = None
    for (name, sign), hits in robust.hits.items():  # node order, then sign +1 before -1
        j = compiled.node_names.index(name)
        k = int(hits[np.argmin(np.abs(hits - near))])
        key = (j not in prefer, abs(k - near), j)
        if best is None or key < best[0]:
            best = (key, j, k, sign)
    if best is None:
        return None, 1
    _, j, k, node_sign = best
    atom, sign = _margin_atom(compiled.views[j].expr, cache, k)
    if atom is None:
        return None, 1
    return _fact(compiled.node_names[j], atom, sign > 0, ev, cache, k, times), node_sign


def check_explained(chart, trace) -> tuple[CheckResult, Explanation]:
    """:func:`tsc_core.check` (a chart file against a recorded trace) plus its :class:`Explanation`,
    compiling the chart once."""
    from ..semantics.monitor import check_trace
    from ..syntax.charts import has_durations

    keys = {f"{e}.{a}" for v in chart.views.values() for e, a in v.attributes()}
    needed = {k for k in keys if chart.board.entities[k.split(".")[0]].attributes.get(k.split(".")[1]) is None}
    trace.require(needed, durations=has_durations(chart.chart))
    dt = trace.dt
    compiled = chart.compile(dt)
    res = check_trace(compiled, trace.signals, trace.t, dt)
    return res, explain(compiled, trace.signals, trace.t, res, dt)
