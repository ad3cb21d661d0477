"""Benchmark: a long sweep runs at a constant time per cell (issue 25).

Runs ``tscbench run zipper_v0 --controller compliant --agents builtin --param episode_time=1
--param collision_penalty=0:N-1:1 --episodes 1`` in this process (N cells of one 1 s episode
each), times every cell from the moment its episode is handed to the report writer, and prints
the mean time per cell of the first 100 and of the last 100 cells and their ratio (1.0: constant;
the target is at most 1.5). With ``--legacy`` the same sweep runs a second time, in the same
process, with the report kept the old way (the whole partial ``report.json`` rewritten after
every episode, the callback given every finished record each time) as the baseline.

    .venv/bin/python scripts/bench_sweep_growth.py [--cells 1000] [--legacy] [--out DIR]

Also prints the size of the final report.json, report.html and the time of the final write.
"""

from __future__ import annotations

import argparse
import contextlib
import io
import tempfile
import time
from pathlib import Path


def sweep(cells: int, out: Path, legacy: bool) -> tuple[list[float], float]:
    import agents.bench as bench
    import agents.report as report_mod
    from agents.bench import BenchConfig, run_bench
    from agents.report_stream import EpisodeJournal

    stamps: list[float] = []
    real_add = EpisodeJournal.add

    def add(self, ep, rewrite=True):
        if legacy:  # the old way: the whole partial report.json after every episode
            self.episodes[int(ep["episode"])] = ep
            eps = [self.episodes[k] for k in sorted(self.episodes)]
            report_mod.write_partial_json(self.path.parent, eps, self._meta())
        else:
            real_add(self, ep, rewrite)
        stamps.append(time.perf_counter())

    EpisodeJournal.add = add
    real_run_episodes = bench.run_episodes

    def run_episodes(cfg, progress=None, on_records=None, on_record=None):
        if not legacy:
            return real_run_episodes(cfg, progress, on_records, on_record)
        done: list = []

        def every(rec):  # the old callback got every finished record (sorted) each time
            done.append(rec)
            sorted(done, key=lambda r: r.episode)
            on_record(rec)

        return real_run_episodes(cfg, progress, None, every)

    bench.run_episodes = run_episodes
    try:
        cfg = BenchConfig(scenario="zipper_v0", controller="compliant", agents="builtin", episodes=1,
                          params={"episode_time": 1.0})
        t0 = time.perf_counter()
        with contextlib.redirect_stdout(io.StringIO()):
            run_bench(cfg, out, quiet=True, sweep={"collision_penalty": list(range(cells))})
        total = time.perf_counter() - t0
    finally:
        EpisodeJournal.add = real_add
        bench.run_episodes = real_run_episodes
    final = total - (stamps[-1] - t0)
    return [b - a for a, b in zip([t0] + stamps[:-1], stamps)], final


def report(name: str, per_cell: list[float], final: float, out: Path) -> float:
    k = min(100, len(per_cell) // 2)
    first, last = sum(per_cell[:k]) / k, sum(per_cell[-k:]) / k
    print(f"{name}: {len(per_cell)} cells; mean per cell: first {k} {1000 * first:.1f} ms, last {k}"
          f" {1000 * last:.1f} ms, ratio last/first {last / first:.2f}; final report write {final:.1f} s;"
          f" report.json {(out / 'report.json').stat().st_size / 1e6:.1f} MB,"
          f" report.html {(out / 'report.html').stat().st_size / 1e6:.1f} MB")
    return last / first


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--cells", type=int, default=1000)
    ap.add_argument("--legacy", action="store_true", help="also run the old way, as the baseline")
    ap.add_argument("--out", help="folder for the reports (default: a temporary one)")
    args = ap.parse_args()
    base = Path(args.out) if args.out else Path(tempfile.mkdtemp(prefix="tscbench-sweep-"))
    new = report("journal (this branch)", *sweep(args.cells, base / "journal", False), base / "journal")
    if args.legacy:
        old = report("legacy (full rewrite per episode)", *sweep(args.cells, base / "legacy", True), base / "legacy")
        print(f"growth ratio legacy / journal: {old / new:.2f}")


if __name__ == "__main__":
    main()
