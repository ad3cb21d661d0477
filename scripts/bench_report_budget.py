"""Benchmark: report.html of a 1,000-cell sweep of failing cells within the page's 3 MiB (issue 25).

Runs ``tscbench run zipper_v1 --controller compliant --agents builtin --episodes 1 --param
episode_time=1 --param obs_range=1000:1000+CELLS-1:1`` in this process (every 1 s cell fails: the
rule chart is still pending at the end), repeats the records ``--repeat`` times as that many cells,
and renders the page as ``tscbench run`` does (records and chart files), twice in this process:

- *after*: the page now (the whole page within ``MAX_PAGE_BYTES``, palette PNGs);
- *before-like*: the figure budget alone and full-colour PNGs (the page before stop 32, except
  that the figure which would pass the budget is left out, where the old page kept it).

Prints each page's size, its figures' bytes, the rest, the episodes with plots and the render CPU.

    .venv/bin/python scripts/bench_report_budget.py [--cells 20] [--repeat 50] [--out DIR]
"""

from __future__ import annotations

import argparse
import base64
import io
import re
import tempfile
import time
from dataclasses import replace
from pathlib import Path

from bench_report_size import run_sweep  # this folder's sibling (scripts/ comes first on sys.path)


def describe(name: str, html: str, cpu: float) -> None:
    size = len(html.encode("utf-8"))
    figs = re.findall(r"src='(data:[^']*)'", html)
    fig_bytes = sum(map(len, figs))
    print(f"{name}: report.html {size:,} B ({size / 2**20:.2f} MiB); figures {fig_bytes:,} B in {len(figs)} images;"
          f" all but figures {size - fig_bytes:,} B; episodes with plots {html.count(chr(39).join(['class=', 'plot-trajectory']))},"
          f" animations {html.count(chr(39).join(['class=', 'anim']))}; render {cpu:.1f} s CPU", flush=True)


def main() -> None:
    import bench.report.plots as plots
    from bench.report.document import build_report
    from bench.report.page import render_html

    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--cells", type=int, default=20)
    ap.add_argument("--repeat", type=int, default=50)
    ap.add_argument("--out", help="folder for the sweep's report (default: a temporary one)")
    args = ap.parse_args()
    out = Path(args.out) if args.out else Path(tempfile.mkdtemp(prefix="tscbench-report-budget-"))
    t0 = time.perf_counter()
    records, meta, chart_files = run_sweep(args.cells, 1.0, out, controller="compliant", param="obs_range", first=1000)
    cap = {"records": records, "meta": meta, "chart_files": chart_files}
    failing = sum(not r.compliant for r in cap["records"])
    print(f"sweep: {args.cells} cells, {failing} failing, {time.perf_counter() - t0:.0f} s wall", flush=True)
    records = [replace(r, episode=i, cell=i) for i, r in enumerate(cap["records"] * args.repeat)]
    doc = build_report(records, cap["meta"], cap["chart_files"], 10)
    palette = plots._png

    def full_colour(fig) -> str:  # the PNG writer before stop 32
        buf = io.BytesIO()
        fig.savefig(buf, format="png", dpi=plots._DPI, metadata={"Software": None})
        return "data:image/png;base64," + base64.b64encode(buf.getvalue()).decode("ascii")

    for name, png, kw in (("after (page budget, palette PNGs)", palette, {}),
                          ("before-like (figure budget only, full-colour PNGs)", full_colour, {"max_page_bytes": None})):
        plots._png = png
        try:
            c0 = time.process_time()
            html = render_html(doc, records, cap["chart_files"], max_detailed_episodes=50, plots="failing", **kw)
            describe(name, html, time.process_time() - c0)
        finally:
            plots._png = palette


if __name__ == "__main__":
    main()
