"""tsc_core.evaluation.explain: the failing node, atom, margin, unit, entities and time of a verdict.

Hand-made traces with known answers, a zipper-shaped chart (a harmless pending node next to the
one that breaks), and generated random traces on which every reported fact is re-derived from
the views directly (the atom's value and margin, the flip that saves the chart).
"""

from __future__ import annotations

import numpy as np
import pytest

from tsc_core import loads
from tsc_core.evaluation.explain import explain, format_atom_text
from tsc_core.semantics.monitor import check_trace
from tsc_core.syntax.views import Evaluator, parse_view

ZIP = """
name: mini_zipper
entities: {a: vehicle, b: vehicle}
regions:
  works: {x_min: 100.0, x_max: 150.0, y_min: 0.0, y_max: 4.0}
chart:
  premise:
    history: {node: P, view: "b.x < a.x and a.x < 80"}
    future: {true: {}}
  consequence:
    concurrent:
      - seq: [{true: {}}, {node: Q, view: "b.y < 0 and b.x < a.x - 5"}]
      - {node: NW, view: "not overlaps(a, works) and not overlaps(b, works)"}
"""

SEQ = """
name: accel_then_cruise
entities: {ego: vehicle}
chart:
  seq:
    - {node: SLOW, view: "ego.v < 10"}
    - {node: FAST, view: "ego.v >= 10 and ego.v <= 20"}
"""


def _run(text, t, sig):
    cf = loads(text)
    comp = cf.compile(float(t[1] - t[0]))
    res = check_trace(comp, sig, t, comp.dt)
    return comp, res, explain(comp, sig, t, res, comp.dt)


def _zip_signals(n, b_x, b_y, a_x=None):
    t = np.arange(n) * 0.5
    a_x = np.linspace(40, 90, n) if a_x is None else a_x
    return t, {"a.x": a_x, "a.y": np.full(n, -2.0), "a.heading": np.zeros(n),
               "b.x": b_x, "b.y": b_y, "b.heading": np.zeros(n)}


def test_drive_into_works_names_nw_and_the_overlap_only():
    n = 40
    t, sig = _zip_signals(n, np.linspace(30, 110, n), np.full(n, 2.0))
    comp, res, ex = _run(ZIP, t, sig)
    assert res.verdict == "violated" and res.first_violation is not None
    assert ex.kind == "violated" and ex.t == pytest.approx(res.first_violation)
    assert ex.failed_nodes == ["NW"]  # Q fails there too, harmlessly: it is not named
    (nw,) = ex.nodes
    (fact,) = [f for f in nw.atoms if not f.ok]
    assert fact.atom == "overlaps(b, works)" and fact.holds and not fact.wanted and fact.unit == "m"
    i = nw.index
    front = sig["b.x"][i] + 2.8 + 0.85  # rear axle + wheelbase + front overhang ... > works.x_min
    assert sig["b.x"][i - 1] < 100 <= front or fact.margin > 0
    assert "b at x = " in fact.text() and ex.summary.startswith("NW broken at t = ")


def test_stopped_b_names_q_with_margin_and_who_is_behind():
    n = 30
    b_x = np.full(n, 50.0)  # b keeps its place, merges, but a never gets 5 m ahead
    a_x = np.linspace(52, 54.7, n)
    b_y = np.where(np.arange(n) > 10, -2.0, 2.0)
    t, sig = _zip_signals(n, b_x, b_y, a_x)
    comp, res, ex = _run(ZIP, t, sig)
    assert res.verdict == "violated" and res.first_violation is None
    assert ex.kind == "pending" and ex.failed_nodes == ["Q"]
    (fact,) = ex.nodes[0].atoms
    assert fact.atom == "b.x < a.x - 5" and fact.unit == "m"
    assert fact.margin == pytest.approx(54.7 - 5 - 50.0)  # fails by 0.3 m
    assert fact.context == "b is 4.7 m behind a"
    assert "Q not reached" in ex.summary and "fails by 0.3 m" in ex.summary
    # the robustness is the premise's or this atom's margin, and the decomposition says which
    ra = ex.robustness_atom
    assert ra is not None and abs(ra.margin) == pytest.approx(abs(res.robustness))


def test_basic_chart_max_speed_broken():
    t = np.arange(10) * 0.1
    v = np.array([5, 7, 9, 11, 14, 18, 22, 25, 20, 15], float)
    comp, res, ex = _run(SEQ, t, {"ego.v": v})
    assert res.verdict == "violated" and ex.kind == "violated"
    assert ex.failed_nodes == ["FAST"] and ex.nodes[0].index == 6
    (fact,) = ex.nodes[0].atoms
    assert fact.atom == "ego.v <= 20" and fact.margin == pytest.approx(-2.0) and fact.unit == "m/s"
    assert "fails by 2 m/s" in fact.text()


def test_satisfied_chart_has_only_the_robustness_atom():
    t = np.arange(6) * 0.1
    comp, res, ex = _run(SEQ, t, {"ego.v": np.array([5, 8, 12, 15, 16, 17], float)})
    assert res.verdict == "satisfied" and ex.kind is None and not ex.nodes
    ra = ex.robustness_atom
    assert ra is not None and ra.margin == pytest.approx(res.robustness)
    assert ex.summary.startswith("robustness ")
    d = ex.as_dict()
    assert d["kind"] is None and d["robustness_atom"]["atom"] == ra.atom


def test_atom_text_reads_like_the_view():
    cf = loads(ZIP)
    v = parse_view("b.x < a.x - 5 and (a.x - b.x) * 2 > 3 - (a.x - 1)", cf.board)
    assert [format_atom_text(a) for a in v.atoms] == ["b.x < a.x - 5", "(a.x - b.x) * 2 > 3 - (a.x - 1)"]


@pytest.mark.parametrize("seed", range(12))
def test_generated_traces_every_fact_rederived(seed):
    rng = np.random.default_rng(seed)
    n = int(rng.integers(5, 40))
    b_x = 30 + np.cumsum(rng.uniform(0, 6, n))
    b_y = np.where(rng.random(n) < 0.5, -2.0, 2.0)
    a_x = 40 + np.cumsum(rng.uniform(0, 5, n))
    t, sig = _zip_signals(n, b_x, b_y, a_x)
    comp, res, ex = _run(ZIP, t, sig)
    if res.verdict != "violated":
        assert ex.kind is None and not ex.nodes
        return
    assert ex.nodes, ex
    ev = Evaluator(comp.board, sig)
    for nr in ex.nodes:
        view = comp.views[comp.node_names.index(nr.node)]
        value, _ = view.evaluate(sig, ev, {})
        assert bool(np.broadcast_to(value, (n,))[nr.index]) == nr.view_holds
        for f in nr.atoms:
            atom = next(a for a in view.atoms if format_atom_text(a) == f.atom)
            val, m = ev.atom(atom)
            assert bool(np.broadcast_to(val, (n,))[f.index]) == f.holds
            assert float(np.broadcast_to(m, (n,))[f.index]) == pytest.approx(f.margin)
        assert any(not f.ok for f in nr.atoms) or nr.view_holds
    if ex.kind == "violated":  # flipping a named node's view at that sample saves the chart
        from tsc_core.semantics.monitor import OnlineMonitor, pack_letters

        values = [np.broadcast_to(comp.views[j].evaluate(sig, ev, {})[0], (n,)) for j in range(len(comp.views))]
        letters = np.broadcast_to(pack_letters(values), (n,)).astype(np.int64)
        for nr in ex.nodes:
            j = comp.node_names.index(nr.node)
            mon = OnlineMonitor(comp, 1)
            for i in range(nr.index + 1):
                a = letters[i] ^ (1 << j) if i == nr.index else letters[i]
                mon.step_letters(np.array([a]))
            assert not mon.violated[0]


def test_tscbench_check_prints_and_emits_the_explanation(tmp_path, capsys):
    import json

    from tsc_core import write_csv
    from tscbench.cli import main

    t = np.arange(8) * 0.5
    proper = {"ego.x": np.array([0, 30, 60, 90, 110, 140, 160, 180], float),
              "ego.y": np.array([-2, -2, 1, 2, 2, 1, -2, -2], float), "other.x": np.full(8, 100.0)}
    right, short = tmp_path / "right.csv", tmp_path / "short.csv"
    write_csv(right, t, {**proper, "ego.y": np.full(8, -2.0)})  # passes on the right lane
    write_csv(short, t[:4], {k: v[:4] for k, v in proper.items()})  # stops while still beside other
    assert main(["check", "overtaking", str(right), str(short)]) == 1
    out = capsys.readouterr().out
    assert f"{right}: B broken at t = 2.00 s: other.x - ego.x > 0 fails by 10.0 m (other is 10.0 m behind ego)" in out
    assert f"{short}: D not reached (t = 1.50 s, the last sample): other.x - ego.x < 0 fails by 10.0 m" in out
    assert main(["check", "overtaking", str(right), "--json"]) == 1
    d = json.loads(capsys.readouterr().out)
    assert d["explanation"]["kind"] == "violated" and d["explanation"]["nodes"][0]["node"] == "B"


@pytest.mark.parametrize("seed", range(6))
def test_public_monitor_fallback_gives_the_same_explanation(seed, monkeypatch):
    import tsc_core.evaluation.explain as X

    rng = np.random.default_rng(100 + seed)
    n = int(rng.integers(5, 40))
    t, sig = _zip_signals(n, 30 + np.cumsum(rng.uniform(0, 6, n)), np.where(rng.random(n) < 0.5, -2.0, 2.0),
                          40 + np.cumsum(rng.uniform(0, 5, n)))
    comp, res, fast = _run(ZIP, t, sig)
    monkeypatch.setattr(X, "_tables", lambda compiled: None)  # as if the compiled chart hid its tables
    slow = X.explain(comp, sig, t, res, comp.dt)
    assert slow.as_dict() == fast.as_dict()
