"""The layout of the chart drawing: the chart's structure as nested blocks around the node frames.

:class:`ChartDrawer` turns a :class:`~tsc_core.syntax.charts.Chart` into a :class:`~tsc_core.drawing.svg.Block`
following the TSC conventions (seed paper, Fig. 1 and 2): ``seq`` left to right with arrows
(node frames stretched to a common height so the arrows meet them on one axis), ``concurrent``
stacked with dashed separators, ``choice`` stacked beside an "or" bar, ``not`` with a "not" side
panel, ``true`` an empty hatched frame, and a premise-consequence chart as a dashed premise frame
(history, future) with a double arrow to its consequence. The frames themselves (road, vehicles,
distances) come from :class:`~tsc_core.drawing.spatial.SpatialDrawer`, which it extends.
"""

from __future__ import annotations

from ..syntax.charts import Chart, Choice, Concurrent, Node, Not, PremiseConsequence, Seq, TrueChart
from .spatial import SpatialDrawer
from .svg import Block, Svg

__all__ = ["ChartDrawer"]


class ChartDrawer(SpatialDrawer):
    """Blocks for every chart combinator; :meth:`block` is the entry point."""

    # -- chart structure ----------------------------------------------------------------------

    def block(self, c: Chart) -> Block:
        if isinstance(c, Node):
            return self.node_block(c)
        if isinstance(c, TrueChart):
            return self.true_block()
        if isinstance(c, Seq):
            return self.seq_block([self.block(p) for p in c.parts])
        if isinstance(c, Concurrent):
            return self.stack_block([self.block(p) for p in c.parts], "concurrent")
        if isinstance(c, Choice):
            return self.stack_block([self.block(p) for p in c.parts], "choice")
        if isinstance(c, Not):
            return self.not_block(self.block(c.part))
        if isinstance(c, PremiseConsequence):
            return self.pc_block(c)
        raise TypeError(f"not a chart: {c!r}")

    def seq_block(self, parts: list[Block], gap: float = 34.0) -> Block:
        if len(parts) == 1:
            return parts[0]
        w = sum(p.w for p in parts) + gap * (len(parts) - 1)
        axis = max(p.axis for p in parts)
        below = max(p.h - p.axis for p in parts)
        frames = [p.h - p.axis for p in parts if p.stretch]
        frame_below = max(frames) if frames else 0.0
        h = axis + below

        def draw(svg: Svg, x: float, y: float, _h: float) -> None:
            cx = x
            for i, p in enumerate(parts):
                p.place(svg, cx, y + axis - p.axis, p.axis + frame_below if p.stretch else None)
                cx += p.w
                if i < len(parts) - 1:
                    my = y + axis
                    svg.open("g", cls="tsc-arrow seq")
                    svg.line(cx + 4, my, cx + gap - 5, my, stroke="#333", stroke_width=1.6)
                    svg.arrow_head(cx + gap - 3, my, 1, size=8, fill="#333")
                    svg.close("g")
                    cx += gap

        return Block(w, h, draw, axis)

    def stack_block(self, parts: list[Block], kind: str) -> Block:
        pad, gap = 8.0, 14.0
        bar = 22.0 if kind == "choice" else 0.0
        inner_w = max(p.w for p in parts)
        w = inner_w + 2 * pad + bar
        h = sum(p.h for p in parts) + gap * (len(parts) - 1) + 2 * pad + 12

        def draw(svg: Svg, x: float, y: float, _h: float) -> None:
            svg.open("g", cls=f"tsc-{kind}")
            svg.rect(x, y, w, h, fill="none", stroke="#555", stroke_width=1.2, rx=6)
            svg.text(x + bar + 6, y + 11, kind, size=9, fill="#666", font_style="italic")
            if kind == "choice":
                svg.rect(x, y, bar, h, fill="#e8e8e8", stroke="#555", stroke_width=1.2, rx=6)
                svg.el(
                    "text",
                    "or",
                    x=x + bar / 2 + 4,
                    y=y + h / 2,
                    font_size=12,
                    font_weight="bold",
                    text_anchor="middle",
                    fill="#333",
                    transform=f"rotate(-90 {x + bar / 2 + 4:.1f} {y + h / 2:.1f})",
                )
            cy = y + pad + 12
            for i, p in enumerate(parts):
                p.place(svg, x + bar + pad + (inner_w - p.w) / 2, cy)
                cy += p.h
                if i < len(parts) - 1:
                    sy = cy + gap / 2
                    if kind == "concurrent":
                        svg.line(
                            x + bar + 3,
                            sy,
                            x + w - 3,
                            sy,
                            cls="tsc-concurrent-sep",
                            stroke="#555",
                            stroke_width=1.2,
                            stroke_dasharray="6,4",
                        )
                    else:
                        svg.open("g", cls="tsc-or")
                        svg.line(x + bar + 3, sy, x + w - 3, sy, stroke="#555", stroke_width=1.2)
                        svg.rect(x + (bar + w) / 2 - 16, sy - 7, 32, 14, fill="#fff", stroke="none")
                        svg.text(x + (bar + w) / 2, sy + 4, "or", size=10, anchor="middle", font_weight="bold")
                        svg.close("g")
                    cy += gap
            svg.close("g")

        return Block(w, h, draw)

    def not_block(self, part: Block) -> Block:
        panel, pad = 24.0, 8.0
        w, h = part.w + panel + 2 * pad, part.h + 2 * pad

        def draw(svg: Svg, x: float, y: float, _h: float) -> None:
            svg.open("g", cls="tsc-not")
            svg.rect(x, y, w, h, fill="none", stroke="#555", stroke_width=1.2, rx=6)
            svg.rect(x, y, panel, h, fill="#e8e8e8", stroke="#555", stroke_width=1.2, rx=6)
            cx, cy = x + panel / 2 + 4, y + h / 2
            svg.el(
                "text",
                "not",
                x=cx,
                y=cy,
                font_size=12,
                font_weight="bold",
                text_anchor="middle",
                fill="#333",
                transform=f"rotate(-90 {cx:.1f} {cy:.1f})",
            )
            part.place(svg, x + panel + pad, y + pad)
            svg.close("g")

        return Block(w, h, draw, pad + part.axis)

    def true_block(self) -> Block:
        w, h = 70.0, 22.0 + self.road_h + 18
        axis = 22.0 + self.road_h / 2

        def draw(svg: Svg, x: float, y: float, hh: float) -> None:
            svg.open("g", cls="tsc-true")
            svg.rect(x, y, w, hh, fill="#fff", stroke="#222", stroke_width=1.6)
            svg.hatch(x, y, w, hh, step=8, stroke="#bbb", stroke_width=1)
            svg.rect(x + w / 2 - 14, y + axis - 10, 28, 18, fill="#fff", stroke="none")
            svg.text(x + w / 2, y + axis + 4, "true", size=11, anchor="middle", font_style="italic")
            svg.close("g")

        return Block(w, h, draw, axis, stretch=True)

    def pc_block(self, c: PremiseConsequence) -> Block:
        hist, fut, cons = self.block(c.history), self.block(c.future), self.block(c.consequence)
        pad, title, mid = 10.0, 18.0, 26.0
        pw = hist.w + fut.w + mid + 2 * pad
        ph = max(hist.h, fut.h) + 2 * pad + title + 12
        cw = cons.w + 2 * pad
        ch = cons.h + 2 * pad + title
        gap = 56.0
        w, h = pw + gap + cw, max(ph, ch)

        def draw(svg: Svg, x: float, y: float, _h: float) -> None:
            py = y + (h - ph) / 2
            svg.open("g", cls="tsc-premise")
            svg.rect(x, py, pw, ph, fill="#fafafa", stroke="#333", stroke_width=1.5, stroke_dasharray="8,4", rx=10)
            svg.text(x + 10, py + 14, "premise", size=11, font_weight="bold")
            iy = py + title + 12 + pad
            ax_in = max(hist.axis, fut.axis)
            svg.text(x + pad + hist.w / 2, iy - 4, "history", size=9, anchor="middle", fill="#666", font_style="italic")
            svg.text(
                x + pad + hist.w + mid + fut.w / 2,
                iy - 4,
                "future",
                size=9,
                anchor="middle",
                fill="#666",
                font_style="italic",
            )
            svg.open("g", cls="tsc-history")
            hist.place(svg, x + pad, iy + ax_in - hist.axis)
            svg.close("g")
            dx = x + pad + hist.w + mid / 2
            svg.line(
                dx,
                py + title + 4,
                dx,
                py + ph - 4,
                cls="tsc-premise-sep",
                stroke="#777",
                stroke_width=1.2,
                stroke_dasharray="4,3",
            )
            svg.open("g", cls="tsc-future")
            fut.place(svg, x + pad + hist.w + mid, iy + ax_in - fut.axis)
            svg.close("g")
            svg.close("g")
            # implication
            ax, ay = x + pw + 6, y + h / 2
            svg.open("g", cls="tsc-implies")
            svg.line(ax, ay - 3, ax + gap - 16, ay - 3, stroke="#222", stroke_width=1.6)
            svg.line(ax, ay + 3, ax + gap - 16, ay + 3, stroke="#222", stroke_width=1.6)
            svg.arrow_head(ax + gap - 8, ay, 1, size=12, fill="#222")
            svg.close("g")
            cx, cy = x + pw + gap, y + (h - ch) / 2
            svg.open("g", cls="tsc-consequence")
            svg.rect(cx, cy, cw, ch, fill="#fff", stroke="#222", stroke_width=1.8, rx=10)
            svg.text(cx + 10, cy + 14, "consequence", size=11, font_weight="bold")
            cons.place(svg, cx + pad, cy + title + pad)
            svg.close("g")

        return Block(w, h, draw)

