"""Benchmark: the cost of explaining a verdict (tsc_core.evaluation.explain) next to the offline check itself.

Plays one zipper episode for each of the three violating B controllers of
``tests/report_b_controllers.py`` (they stop, cut in, drive into the works; A and C scripted),
then times, on each recorded trace and for each of the scenario's five charts,
``check_trace`` (what the bench already runs) and ``explain`` (what it adds), best of
``--repeat``. Prints both totals and their ratio, once with the scalar fast path and once with
the public-OnlineMonitor fallback (what explain uses when a compiled chart hides its tables).

    .venv/bin/python scripts/bench_explain.py [--repeat 3]
"""

from __future__ import annotations

import argparse
import time


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args()

    import tsc_core.evaluation.explain as X
    from bench.config import BenchConfig
    from bench.run import EpisodeRunner
    from tsc_core.semantics.monitor import check_trace

    cases = []
    for name in ("Stopper", "CutIn", "IntoWorks"):
        cfg = BenchConfig("zipper_v1", f"tests/report_b_controllers.py:{name}", episodes=1, agents="builtin")
        runner = EpisodeRunner(cfg)
        rec = runner.run(0)
        runner.close()
        sig = {f"{e}.{a}": v for e, d in rec.states.items() for a, v in d.items()}
        for c in rec.charts:
            cases.append((runner.core.compiled[c], sig, rec.t, rec.dt))
    samples = sum(len(t) for _, _, t, _ in cases) // 5

    def best(fn) -> float:
        out = []
        for _ in range(args.repeat):
            t0 = time.perf_counter()
            fn()
            out.append(time.perf_counter() - t0)
        return min(out)

    results = [check_trace(c, s, t, dt) for c, s, t, dt in cases]
    t_check = best(lambda: [check_trace(c, s, t, dt) for c, s, t, dt in cases])
    t_fast = best(lambda: [X.explain(c, s, t, r, dt) for (c, s, t, dt), r in zip(cases, results)])
    tables = X._tables
    X._tables = lambda compiled: None
    try:
        t_slow = best(lambda: [X.explain(c, s, t, r, dt) for (c, s, t, dt), r in zip(cases, results)])
    finally:
        X._tables = tables
    print(f"{len(cases)} chart checks on 3 traces ({samples} samples in all), best of {args.repeat}")
    print(f"check_trace                 {t_check:8.3f} s")
    print(f"explain (tables)            {t_fast:8.3f} s   ratio to check_trace {t_fast / t_check:6.2f}")
    print(f"explain (OnlineMonitor)     {t_slow:8.3f} s   ratio to check_trace {t_slow / t_check:6.2f}")


if __name__ == "__main__":
    main()
