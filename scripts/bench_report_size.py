"""Benchmark: the size of ``report.html`` of a sweep of failing cells, with and without the page's
figure budget (issue 25: a 100-cell report.html was 14 MB).

Runs ``tscbench run zipper_v1 --controller never --agents builtin --param collision_penalty=0:N-1:1
--episodes 1`` in this process (N cells of one episode each, every one violating the rule: the
``never`` driver does not merge), keeps the records, then renders the page from the same
records and the same report document two ways, in the same process:

- *before*: no figure budget and every chart drawing inline in every episode (the page as it was
  before the budget, :data:`bench.report.page.MAX_FIGURE_BYTES`, and the shared drawings);
- *after*: the page ``tscbench run`` writes now.

Prints each page's size, the bytes of its figures and drawings, the number of episodes with
plots, the render time, and the ratio before / after. report.json is written once and is the
same for both (the budget only changes report.html).

    .venv/bin/python scripts/bench_report_size.py [--cells 100] [--episode-time 30] [--out DIR]

``--repeat K`` renders the page for the sweep's records repeated K times (renumbered as episodes
and cells ``0 .. cells * K - 1``): the page of a ``cells * K``-cell sweep of failing episodes at
the cost of ``cells`` episodes (``--cells 50 --repeat 20``: 1,000 cells). ``--after-only`` skips
the *before* render.

With ``--cells`` 10, 100 and 1000 the *after* size is bounded: above the budget (about 3 MiB of
figures) it grows only by each episode's table row and its text details (at most 50 detailed
episodes), while *before* grows with every detailed episode's figures.
"""

from __future__ import annotations

import argparse
import contextlib
import io
import re
import tempfile
import time
from pathlib import Path


def run_sweep(cells: int, episode_time: float, out: Path, controller: str = "never",
              param: str = "collision_penalty", first: int = 0) -> tuple[list, dict, dict]:
    """The records, the meta and the chart files of a sweep of ``cells`` cells over ``param``
    (``first``, ``first + 1``, ...) with ``controller`` as b (its own report written with no figures;
    scripts/bench_report_budget.py reuses it)."""
    import bench.report.document as report_mod
    from bench.config import BenchConfig
    from bench.run import run_bench

    captured: dict = {}
    real = report_mod.write_report

    def capture(out_dir, records, meta, **kw):
        captured.update(records=list(records), meta=dict(meta), chart_files=kw.get("chart_files"))
        return real(out_dir, records, meta, chart_files=kw.get("chart_files"), max_detailed_episodes=0)

    report_mod.write_report = capture
    try:
        cfg = BenchConfig(scenario="zipper_v1", controller=controller, agents="builtin", episodes=1,
                          params={"episode_time": episode_time})
        with contextlib.redirect_stdout(io.StringIO()):
            run_bench(cfg, out, quiet=True, sweep={param: list(range(first, first + cells))})
    finally:
        report_mod.write_report = real
    return captured["records"], captured["meta"], captured["chart_files"]


class _NeverSeen(dict):
    """A ``drawn`` table that never holds a drawing: every episode draws its charts inline (before)."""

    def __contains__(self, key: object) -> bool:
        return False


def render(records: list, meta: dict, chart_files: dict, before: bool) -> tuple[str, float]:
    import bench.report.page as page
    from bench.report.document import build_report

    doc = build_report(records, meta, chart_files, 10)
    real = page.SharedFigures

    class Unshared(real):  # the old page: no budget, no shared drawings
        def __init__(self, budget):
            super().__init__(None)
            self.drawn = _NeverSeen()

    if before:
        page.SharedFigures = Unshared
    try:
        t0 = time.process_time()
        html = page.render_html(doc, records, chart_files, max_detailed_episodes=50, plots="failing")
        return html, time.process_time() - t0
    finally:
        page.SharedFigures = real


def describe(name: str, html: str, cpu: float) -> int:
    size = len(html.encode("utf-8"))
    figures = sum(len(m) for m in re.findall(r"src='data:[^']*'", html))
    svgs = sum(len(m) for m in re.findall(r"<svg.*?</svg>", html, flags=re.S))
    plotted = html.count("class='plot-trajectory'")
    print(f"{name}: report.html {size / 1e6:.2f} MB (figures {figures / 1e6:.2f} MB, chart drawings {svgs / 1e6:.2f} MB,"
          f" {plotted} episode(s) with plots, {html.count('class=' + chr(39) + 'anim')} animation(s)); render {cpu:.1f} s CPU")
    return size


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--cells", type=int, default=100)
    ap.add_argument("--episode-time", type=float, default=30.0, help="seconds per episode (the violation comes by ~20 s)")
    ap.add_argument("--out", help="folder for the sweep's report (default: a temporary one)")
    ap.add_argument("--repeat", type=int, default=1, help="render the records repeated this many times")
    ap.add_argument("--after-only", action="store_true", help="render only the page tscbench run writes now")
    args = ap.parse_args()
    out = Path(args.out) if args.out else Path(tempfile.mkdtemp(prefix="tscbench-report-size-"))
    t0 = time.perf_counter()
    records, meta, charts = run_sweep(args.cells, args.episode_time, out)
    failing = sum(1 for r in records if not r.compliant)
    print(f"{args.cells} cells, {failing} failing; the sweep took {time.perf_counter() - t0:.1f} s;"
          f" report.json {(out / 'report.json').stat().st_size / 1e6:.2f} MB")
    if args.repeat > 1:
        from dataclasses import replace

        records = [replace(r, episode=i, cell=i) for i, r in enumerate(records * args.repeat)]
        print(f"rendering {len(records)} episodes: the {args.cells} records repeated {args.repeat} times")
    new = describe("after (this branch)", *render(records, meta, charts, False))
    if not args.after_only:
        old = describe("before (no budget, drawings per episode)", *render(records, meta, charts, True))
        print(f"ratio before / after: {old / new:.2f}")


if __name__ == "__main__":
    main()
