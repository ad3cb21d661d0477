"""The bench's offline checks reuse the core's atom values, margins and letters (tsc_core.evaluation.recorded):
same verdicts, robustness, witnesses, timelines and explanations as evaluating every view again
(tsc_core.semantics.monitor.check_trace + tsc_core.evaluation.explain.explain on the recorded signals), on seeded
episodes of every registered scenario and every declared driver of its role under test, on stress
behaviours, and on generated traces of every shipped chart."""

from __future__ import annotations

import dataclasses
import zlib

import numpy as np
import pytest

import scenarios
from scenarios.drivers import DRIVERS
from tsc_core import CHARTS_DIR, shipped_chart
from tsc_core.evaluation.explain import explain
from tsc_core.evaluation.recorded import AtomRecord, check_recorded, explain_recorded
from tsc_core.semantics.monitor import check_trace
from tsc_core.syntax.chartfile import load
from tsc_core.syntax.views import Evaluator


def assert_same(a, b, where: str = "") -> None:
    """Equal JSON-like values; floats to 1e-12 (relative). The core computes an overlap with a box
    region in closed form (``tsc_core.evaluation.geometry.box_overlap_margin``) and the evaluator through the
    general polygon routine (``overlap_margin``): the margins agree to rounding, so a robustness
    decided by such an atom can differ in its last bits (seen: 1.064660771966676 vs ...759)."""
    if isinstance(a, dict):
        assert isinstance(b, dict) and a.keys() == b.keys(), where
        for k in a:
            assert_same(a[k], b[k], f"{where}.{k}")
    elif isinstance(a, (list, tuple)):
        assert isinstance(b, (list, tuple)) and len(a) == len(b), where
        for i, (x, y) in enumerate(zip(a, b)):
            assert_same(x, y, f"{where}[{i}]")
    elif isinstance(a, float) and isinstance(b, float):
        assert a == b or abs(a - b) <= 1e-12 * max(1.0, abs(a), abs(b)), f"{where}: {a!r} != {b!r}"
    else:
        assert a == b, f"{where}: {a!r} != {b!r}"


def _compare(runner, k: int) -> list[str]:
    """Run episode k through the bench, recompute its checks the old way, compare the report JSON."""
    from bench.report.episode import episode_to_json

    rec = runner.run(k)
    core = runner.core
    signals = {f"{r}.{a}": np.asarray(arr) for r, d in rec.states.items() for a, arr in d.items()}
    old = {name: check_trace(core.compiled[name], signals, rec.t, core.dt) for name in core.chart_names}
    why = {name: explain(core.compiled[name], signals, rec.t, res, core.dt).as_dict() for name, res in old.items()}
    for name in core.chart_names:
        assert np.array_equal(rec.charts[name].status, old[name].status), name
    ref = dataclasses.replace(rec, charts=old, explanations=why, wall_s=rec.wall_s)
    assert_same(episode_to_json(rec), episode_to_json(ref))
    return [rec.charts[n].verdict for n in core.chart_names]


def _runner(scenario: str, controller: str):
    from bench.config import BenchConfig
    from bench.run import EpisodeRunner

    return EpisodeRunner(BenchConfig(scenario=scenario, controller=controller, episodes=1))


@pytest.mark.parametrize("scenario", scenarios.ids())
def test_bench_checks_from_the_core_equal_the_slow_checks(scenario):
    sc = scenarios.get(scenario)
    role = sc.role_under_test
    verdicts = set()
    for k, name in enumerate(DRIVERS[scenario][role]):
        runner = _runner(scenario, f"builtin:{name}")
        try:
            verdicts.update(_compare(runner, k))
        finally:
            runner.close()
    assert "violated" in verdicts and "satisfied" in verdicts  # both kinds of explanation were compared


@pytest.mark.parametrize("behaviour", ["CutInUnsafe", "WeaveAcross", "StraddleStop", "RandomActions"])
def test_bench_checks_from_the_core_on_stress_behaviours(behaviour):
    runner = _runner("zipper_v1", f"scenarios.zipper.stress:{behaviour}")
    try:
        _compare(runner, 3)
    finally:
        runner.close()


def _random_signals(rng, n: int, entities: list[str]) -> dict[str, np.ndarray]:
    """Cars on a two-lane road (lane centres y = -1.75, 1.75) that change lanes at random samples
    and pass each other at random speeds; half of the traces start in the zipper's approach
    order (alternating lanes, x descending in board order, or ascending), so premises, orders and
    lane changes all occur; plateaus of x make margins tie."""
    out = {}
    canonical = rng.random() < 0.5
    order = 1 if rng.random() < 0.5 else -1
    x0 = rng.uniform(120, 300)
    for k, e in enumerate(entities):
        lane = (1.75 if k % 2 else -1.75) if canonical else rng.choice([-1.75, 1.75])
        y = np.full(n, lane)
        for _ in range(int(rng.integers(0, 3))):  # up to two lane changes
            at = int(rng.integers(0, n))
            y[at:] = -y[at]
        y = y + rng.normal(0, 0.3, n)
        start = x0 - order * 25.0 * k if canonical else x0 + rng.uniform(-80, 80)
        v = np.clip(rng.uniform(3, 25) + np.cumsum(rng.normal(0, 0.5, n)), 0, 30)
        x = start + np.cumsum(v * 0.1)
        if rng.random() < 0.3:  # plateaus: repeated values give equal margins
            x = np.round(x / 5) * 5
        out[f"{e}.x"], out[f"{e}.y"], out[f"{e}.v"] = x, y, v
        out[f"{e}.heading"] = rng.normal(0, 0.03, n)
        out[f"{e}.length"], out[f"{e}.width"] = np.full(n, 4.5), np.full(n, 1.8)
    return out


@pytest.mark.parametrize("stem", sorted(p.stem for p in CHARTS_DIR.glob("*.yaml")))
def test_recorded_checks_equal_check_trace_on_generated_traces(stem):
    cf = load(shipped_chart(stem))
    rng = np.random.default_rng(zlib.crc32(stem.encode()))
    for trial in range(12):
        n = int(rng.integers(1, 120))
        compiled = cf.compile(0.1)
        signals = _random_signals(rng, n, list(cf.board.entities))
        times = np.arange(n) * 0.1
        ev = Evaluator(compiled.board, signals)
        atoms = list(dict.fromkeys(a for v in compiled.views for a in v.atoms))
        rec = AtomRecord(atoms, 1, n)
        cols = [ev.atom(a) for a in atoms]
        for i in range(n):
            vals = [np.broadcast_to(v, (n,))[i] for v, _ in cols]
            mars = [np.broadcast_to(m, (n,))[i] for _, m in cols]
            rec.add(np.array(vals, dtype=bool), np.array(mars, dtype=float), np.zeros(1))
        cache = rec.atom_cache()
        old = check_trace(compiled, signals, times, 0.1)
        new = check_recorded(compiled, cache, times, 0.1)
        assert new.as_dict() == old.as_dict(), (stem, trial)
        assert np.array_equal(new.status, old.status)
        assert explain_recorded(compiled, cache, signals, times, new, 0.1).as_dict() == \
            explain(compiled, signals, times, old, 0.1).as_dict()


def test_recorded_checks_name_a_missing_atom():
    cf = load(shipped_chart("overtaking"))
    compiled = cf.compile(0.1)
    atoms = list(dict.fromkeys(a for v in compiled.views for a in v.atoms))
    rec = AtomRecord(atoms[1:], 1, 3)
    with pytest.raises(KeyError, match="overtaking.*no column for atom"):
        check_recorded(compiled, rec.atom_cache(), np.arange(0) * 0.1, 0.1)


def test_recorded_checks_take_the_runs_letters():
    """The letters given are the ones checked: all-ones letters give the statuses of views that all
    hold at every sample, not those of the recorded atoms."""
    from tsc_core.semantics.monitor import check_views

    cf = load(shipped_chart("overtaking"))
    compiled = cf.compile(0.1)
    rng = np.random.default_rng(5)
    n = 50
    signals = _random_signals(rng, n, list(cf.board.entities))
    ev = Evaluator(compiled.board, signals)
    cache = {a: tuple(np.broadcast_to(x, (n,)) for x in ev.atom(a)) for v in compiled.views for a in v.atoms}
    times = np.arange(n) * 0.1
    good = check_recorded(compiled, cache, times, 0.1)
    k = len(compiled.views)
    ones = check_recorded(compiled, cache, times, 0.1, letters=np.full(n, (1 << k) - 1))
    true = check_views(compiled, [np.ones(n, dtype=bool)] * k, [np.zeros(n)] * k, times, 0.1)
    assert np.array_equal(ones.status, true.status)
    assert not np.array_equal(good.status, true.status)
