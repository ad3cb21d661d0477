"""Draw a chart file as a Traffic Sequence Chart diagram (SVG text; numpy and shapely only).

The drawing follows the conventions of the TSC literature (seed paper, Fig. 1 and 2):

- the *bulletin board* on the left lists each entity (type, colour) and each region;
- each invariant node is a framed *spatial view*: the road with its lanes and areas to a
  schematic scale, each vehicle the view constrains inside a dashed *somewhere box* that spans
  the lanes (or lateral range) the view allows, longitudinal order as left-to-right placement,
  distance bounds as arrows annotated with the bound (``> 50 m``), the node's name and its
  duration bound; an entity the view does not mention is not drawn (it is named as
  unconstrained), and an entity without a longitudinal constraint gets a box along the whole
  road;
- ``seq`` is left-to-right order with arrows, ``concurrent`` stacks its sub-charts separated
  by dashed lines, ``choice`` stacks them beside an "or" bar, ``not`` adds a "not" side panel
  and ``true`` is an empty hatched frame;
- a premise-consequence chart frames its premise (history, future) and draws the consequence
  beside it.

The spatial layout is *derived* from the view's atoms (:func:`analyse_view`), not hand-placed:
lateral bounds on ``e.y`` and ``inside(e, lane)``; longitudinal differences ``a.x - b.x > K``;
bounds of ``e.x`` against region edges (``e.x < works.x_min``) or numbers. Whatever the layout
cannot show (disjunctions, negations, speeds, ``overlaps``, ``distance``, unordered distance
windows, ...) is listed as text inside the frame (``class="tsc-atoms"``), never dropped.

Elements carry semantic classes so tests can count structure without looking at pixels:
``tsc-node`` (node frames, with ``data-node``), ``tsc-true``, ``tsc-arrow seq``, ``tsc-distance``,
``tsc-annotation``, ``tsc-somewhere``, ``tsc-vehicle``, ``tsc-area``, ``tsc-landmark``, ``tsc-atoms``,
``tsc-free`` (the unconstrained-entities note), ``tsc-node-name``, ``tsc-duration``,
``tsc-concurrent``, ``tsc-concurrent-sep``, ``tsc-choice``, ``tsc-or``, ``tsc-not``,
``tsc-premise``, ``tsc-consequence``, ``tsc-implies``, ``tsc-board``.

>>> from tsc_core import load, shipped_chart
>>> svg = draw_chart(load(shipped_chart("overtaking")))      # doctest: +SKIP

The drawing is made in four modules, each owning one part: :mod:`tsc_core.drawing.views`
(view analysis: which atoms the layout can show), :mod:`tsc_core.drawing.svg` (the SVG builder
and the style), :mod:`tsc_core.drawing.spatial` (node frames and the bulletin board) and
:mod:`tsc_core.drawing.layout` (the chart's structure). This module is the public API:
:func:`draw_chart` and :func:`save_drawing` (the view analysis and the palette are imported from
the modules that own them).
"""

from __future__ import annotations

from pathlib import Path

from ..syntax.chartfile import ChartFile
from ..syntax.charts import Choice, Concurrent, Seq, label
from .layout import ChartDrawer
from .svg import FONT, MONO, Svg
from .svg import text_width as _tw

__all__ = ["draw_chart", "save_drawing"]


def draw_chart(chart_file: ChartFile, highlight: set[str] | None = None, title: str | None = None) -> str:
    """The chart file as a TSC diagram, SVG text. ``highlight``: node names to mark (red frame)."""
    dr = ChartDrawer(chart_file, set(highlight or ()))
    board = dr.board_block()
    chart = dr.block(chart_file.chart)
    margin, gap = 16.0, 28.0
    head = 44.0
    caption = label(chart_file.chart)
    if isinstance(chart_file.chart, (Seq, Choice, Concurrent)) and len(chart_file.chart.parts) > 1:
        caption = caption[1:-1]  # label() wraps a multi-part top level in parentheses
    w = margin * 2 + board.w + gap + chart.w
    w = max(w, margin * 2 + _tw(caption, 10.5), margin * 2 + _tw(title or chart_file.name, 15))
    body_h = max(board.h, chart.h)
    h = margin + head + body_h + margin
    svg = Svg()
    svg.open(
        "svg",
        xmlns="http://www.w3.org/2000/svg",
        width=f"{w:.0f}",
        height=f"{h:.0f}",
        viewBox=f"0 0 {w:.0f} {h:.0f}",
        font_family=FONT,
        cls="tsc-chart",
        data_chart=chart_file.name,
    )
    svg.el("title", title or f"TSC {chart_file.name}")
    svg.rect(0, 0, w, h, fill="#ffffff")
    svg.text(margin, margin + 14, title or chart_file.name, size=15, font_weight="bold", cls="tsc-title")
    svg.text(margin, margin + 32, caption, size=10.5, fill="#555", font_family=MONO, cls="tsc-caption")
    top = margin + head
    board.place(svg, margin, top)
    chart.place(svg, margin + board.w + gap, top)
    svg.close("svg")
    return '<?xml version="1.0" encoding="UTF-8"?>\n' + "\n".join(svg.parts) + "\n"


def save_drawing(
    chart_file: ChartFile, path: str | Path, highlight: set[str] | None = None, title: str | None = None
) -> Path:
    """Write the drawing to ``path``: ``.svg``, or ``.png`` (needs the ``cairosvg`` package).

    Raises ValueError for another suffix, RuntimeError when PNG is asked for without cairosvg.
    """
    p = Path(path)
    suffix = p.suffix.lower()
    if suffix not in (".svg", ".png"):
        raise ValueError(f"cannot draw to {p.name!r}: use a .svg or .png file name")
    svg = draw_chart(chart_file, highlight, title)
    if suffix == ".svg":
        p.write_text(svg, encoding="utf-8")
        return p
    try:
        import cairosvg
    except ImportError:
        raise RuntimeError(
            "writing PNG needs the cairosvg package (pip install cairosvg); or write a .svg file instead"
        ) from None
    except OSError as exc:  # cairosvg installed but the cairo library is missing
        raise RuntimeError(f"writing PNG needs cairosvg with the cairo library ({exc}); or write a .svg") from None
    cairosvg.svg2png(bytestring=svg.encode("utf-8"), write_to=str(p), scale=2.0)
    return p
