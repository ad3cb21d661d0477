"""``tscbench draw CHART [--out FILE.svg|FILE.png]``: a chart file as a TSC diagram.

Loads only tsc_core (numpy, shapely, yaml); PNG output additionally needs ``cairosvg``.
"""

from __future__ import annotations

import argparse
import sys

from tsc_core.io.exitstatus import EXIT_OK, EXIT_USAGE


def cmd_draw(args: argparse.Namespace) -> int:
    from tsc_core.drawing.chart import draw_chart, save_drawing

    from .cli import load_chart_or_exit

    chart = load_chart_or_exit(args.chart, "draw")
    if chart is None:
        return EXIT_USAGE
    highlight = set(getattr(args, "highlight", None) or ())
    unknown = sorted(highlight - set(chart.views))
    if unknown:
        known = ", ".join(chart.views)
        print(
            f"tscbench draw: no node {', '.join(map(repr, unknown))} in {chart.name} (nodes: {known})", file=sys.stderr
        )
        return EXIT_USAGE
    title = getattr(args, "title", None)
    out = getattr(args, "out", None)
    if not out:
        sys.stdout.write(draw_chart(chart, highlight, title))
        return EXIT_OK
    try:
        path = save_drawing(chart, out, highlight, title)
    except (ValueError, RuntimeError) as exc:
        print(f"tscbench draw: {exc}", file=sys.stderr)
        return EXIT_USAGE
    except OSError as exc:
        print(f"tscbench draw: cannot write {out}: {exc.strerror or exc}", file=sys.stderr)
        return EXIT_USAGE
    print(f"wrote {path}", file=sys.stderr)
    return EXIT_OK
