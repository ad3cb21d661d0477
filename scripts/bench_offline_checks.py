"""Benchmark: the bench's offline checks per episode, from the core's recorded atoms and letters
(:mod:`tsc_core.evaluation.recorded`, what ``bench.run`` does now) against evaluating every view again from
the recorded signals (``check_trace`` + ``explain``, what it did before), in the same run.

For each scenario, ``--episodes`` seeded bench episodes of the role under test driven by its
``builtin:compliant`` driver (the traffic: the shipped checkpoints) run once; each episode's
offline part is then timed both ways (``--repeat`` times, best of) on the same record, and the
results are compared (they must be equal). Prints per scenario: the whole episode's wall time,
the offline part both ways [ms], and the ratio.

    .venv/bin/python scripts/bench_offline_checks.py [--episodes 3] [--repeat 3]
"""

from __future__ import annotations

import argparse
import time

import numpy as np


def _timed(repeat: int, fn, *args) -> tuple[float, object]:
    best, out = float("inf"), None
    for _ in range(repeat):
        t0 = time.perf_counter()
        out = fn(*args)
        best = min(best, time.perf_counter() - t0)
    return best, out


def same(a, b) -> bool:
    """Equal JSON-like values, floats to 1e-12 relative (the core's closed-form box overlaps and the
    evaluator's polygon routine agree to rounding: a robustness can differ in its last bits)."""
    if isinstance(a, dict):
        return isinstance(b, dict) and a.keys() == b.keys() and all(same(a[k], b[k]) for k in a)
    if isinstance(a, (list, tuple)):
        return isinstance(b, (list, tuple)) and len(a) == len(b) and all(same(x, y) for x, y in zip(a, b))
    if isinstance(a, float) and isinstance(b, float):
        return a == b or abs(a - b) <= 1e-12 * max(1.0, abs(a), abs(b))
    return a == b


def views_again(core, signals: dict, t: np.ndarray) -> tuple[dict, dict]:
    """The old offline part: every view evaluated from the signals, for the checks and again for the explanations."""
    from tsc_core.evaluation.explain import explain
    from tsc_core.semantics.monitor import check_trace

    res = {c: check_trace(core.compiled[c], signals, t, core.dt) for c in core.chart_names}
    return res, {c: explain(core.compiled[c], signals, t, r, core.dt).as_dict() for c, r in res.items()}


def recorded(core, atoms: dict, letters: np.ndarray, signals: dict, t: np.ndarray) -> tuple[dict, dict]:
    """The bench's offline part now: the core's recorded atoms and letters."""
    from tsc_core.evaluation.recorded import check_recorded, explain_recorded

    res = {c: check_recorded(core.compiled[c], atoms, t, core.dt, letters=letters[:, j])
           for j, c in enumerate(core.chart_names)}
    return res, {c: explain_recorded(core.compiled[c], atoms, signals, t, r, core.dt).as_dict() for c, r in res.items()}


def main(argv: list[str] | None = None) -> int:
    import scenarios
    from bench.config import BenchConfig
    from bench.run import EpisodeRunner

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--episodes", type=int, default=3, help="episodes per scenario [3]")
    ap.add_argument("--repeat", type=int, default=3, help="timings per episode and path, best of [3]")
    ap.add_argument("--scenario", action="append", help="scenario id (repeatable) [every registered one]")
    args = ap.parse_args(argv)
    print(f"{'scenario':<24} {'episode [ms]':>13} {'views again [ms]':>17} {'recorded [ms]':>14} {'ratio':>7}")
    for sid in args.scenario or scenarios.ids():
        runner = EpisodeRunner(BenchConfig(scenario=sid, controller="builtin:compliant", episodes=args.episodes))
        core = runner.core
        wall, old_t, new_t = [], [], []
        try:
            for k in range(args.episodes):
                t0 = time.perf_counter()
                rec = runner.run(k)
                wall.append(time.perf_counter() - t0)
                n = len(rec.t)
                signals = {f"{r}.{a}": np.asarray(v) for r, d in rec.states.items() for a, v in d.items()}
                atoms = runner._rec.atom_cache()
                letters = runner._rec.letters[:n]

                t_old, (r_old, w_old) = _timed(args.repeat, views_again, core, signals, rec.t)
                t_new, (r_new, w_new) = _timed(args.repeat, recorded, core, atoms, letters, signals, rec.t)
                ok = all(same(r_old[c].as_dict(), r_new[c].as_dict()) for c in core.chart_names) and same(w_old, w_new)
                if not ok or any(not np.array_equal(r_old[c].status, r_new[c].status) for c in core.chart_names):
                    raise SystemExit(f"{sid} episode {k}: the two paths disagree")
                old_t.append(t_old)
                new_t.append(t_new)
        finally:
            runner.close()
        o, nw = 1e3 * float(np.mean(old_t)), 1e3 * float(np.mean(new_t))
        print(f"{sid:<24} {1e3 * float(np.mean(wall)):>13.1f} {o:>17.1f} {nw:>14.1f} {o / nw:>6.1f}x")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
