"""Benchmark: a long sweep runs at a constant time per cell (issue 25).

Runs ``tscbench run zipper_v1 --controller compliant --agents builtin --param episode_time=1
--param collision_penalty=0:N-1:1 --episodes 1`` in this process (N cells of one 1 s episode
each), times every cell from the moment its episode is handed to the report writer, and prints
the mean time per cell of the first 100 and of the last 100 cells and their ratio (1.0: constant;
the target is at most 1.5), both in wall time and in this process's CPU time (which the other
programs on a shared machine do not disturb). With ``--legacy`` the same sweep runs a second time, in the same
process, with the report kept the old way (the whole partial ``report.json`` rewritten after
every episode, the callback given every finished record each time) as the baseline.

    .venv/bin/python scripts/bench_sweep_growth.py [--cells 1000] [--window 100] [--legacy] [--figures] [--out DIR]

``--window K``: compare the first K cells (after cell 0) with the last K (default 100; for a
10,000-cell sweep, 1000). The per-cell times are also written to ``OUT/journal/per_cell.json``.

``--figures``: the final report.html with its per-episode figures (the default page; minutes for
1,000 episodes on a loaded machine); without it the page has none (as in the tests).

Also prints the size of the final report.json, report.html and the time of the final write.
"""

from __future__ import annotations

import argparse
import contextlib
import io
import tempfile
import time
from pathlib import Path


def sweep(cells: int, out: Path, legacy: bool, figures: bool) -> tuple[list[float], list[float], float]:
    import bench.report.document as report_mod
    import bench.run as bench
    from bench.config import BenchConfig
    from bench.report.stream import EpisodeJournal
    from bench.run import run_bench

    stamps: list[float] = []
    cpu: list[float] = []
    real_add = EpisodeJournal.add

    def add(self, ep, rewrite=True):
        if legacy:  # the old way: the whole partial report.json after every episode
            self.episodes[int(ep["episode"])] = ep
            eps = [self.episodes[k] for k in sorted(self.episodes)]
            report_mod.write_partial_json(self.path.parent, eps, self._meta())
        else:
            real_add(self, ep, rewrite)
        stamps.append(time.perf_counter())
        cpu.append(time.process_time())

    EpisodeJournal.add = add
    real_run_episodes = bench.run_episodes

    def run_episodes(cfg, progress=None, on_records=None, on_record=None, built=None):
        if not legacy:
            return real_run_episodes(cfg, progress, on_records, on_record, built=built)
        done: list = []

        def every(rec):  # the old callback got every finished record (sorted) each time
            done.append(rec)
            sorted(done, key=lambda r: r.episode)
            on_record(rec)

        return real_run_episodes(cfg, progress, None, every, built=built)

    bench.run_episodes = run_episodes
    real_write = report_mod.write_report
    if not figures:
        import functools

        report_mod.write_report = functools.partial(real_write, max_detailed_episodes=0)
    try:
        cfg = BenchConfig(scenario="zipper_v1", controller="compliant", agents="builtin", episodes=1,
                          params={"episode_time": 1.0})
        t0, c0 = time.perf_counter(), time.process_time()
        with contextlib.redirect_stdout(io.StringIO()):
            run_bench(cfg, out, quiet=True, sweep={"collision_penalty": list(range(cells))})
        total = time.perf_counter() - t0
    finally:
        EpisodeJournal.add = real_add
        bench.run_episodes = real_run_episodes
        report_mod.write_report = real_write
    final = total - (stamps[-1] - t0)
    def steps(xs: list[float], x0: float) -> list[float]:
        return [b - a for a, b in zip([x0] + xs[:-1], xs)]

    return steps(stamps, t0), steps(cpu, c0), final


def report(name: str, per_cell: list[float], per_cell_cpu: list[float], final: float, out: Path,
           window: int = 100) -> float:
    import json

    (out / "per_cell.json").write_text(json.dumps({"wall_s": per_cell, "cpu_s": per_cell_cpu, "final_write_s": final}))
    k = min(window, len(per_cell) // 2)
    ratios = []
    for what, xs in (("wall", per_cell), ("cpu", per_cell_cpu)):
        first, last = sum(xs[1:k + 1]) / k, sum(xs[-k:]) / k  # cell 0 also imports and compiles: left out
        ratios.append(last / first)
        print(f"{name}: {len(xs)} cells; {what} time per cell: cells 1-{k} {1000 * first:.1f} ms, last {k}"
              f" {1000 * last:.1f} ms, ratio last/first {last / first:.2f}")
    print(f"{name}: final report write {final:.1f} s; report.json {(out / 'report.json').stat().st_size / 1e6:.1f} MB,"
          f" report.html {(out / 'report.html').stat().st_size / 1e6:.1f} MB")
    return ratios[1]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--cells", type=int, default=1000)
    ap.add_argument("--window", type=int, default=100, help="cells compared at the start and the end")
    ap.add_argument("--legacy", action="store_true", help="also run the old way, as the baseline")
    ap.add_argument("--figures", action="store_true", help="the final page with its per-episode figures")
    ap.add_argument("--out", help="folder for the reports (default: a temporary one)")
    args = ap.parse_args()
    base = Path(args.out) if args.out else Path(tempfile.mkdtemp(prefix="tscbench-sweep-"))
    new = report("journal (this branch)", *sweep(args.cells, base / "journal", False, args.figures), base / "journal",
                 args.window)
    if args.legacy:
        old = report("legacy (full rewrite per episode)", *sweep(args.cells, base / "legacy", True, args.figures), base / "legacy",
                 args.window)
        print(f"growth ratio legacy / journal: {old / new:.2f}")


if __name__ == "__main__":
    main()
