"""The spatial views of the chart drawing: node frames with the road, somewhere boxes, vehicles
and distance arrows, and the bulletin board.

:class:`SpatialDrawer` holds what every frame of one chart shares (the road's lateral extent and
scale, the lanes, the entity colours, the layouts of the views) and draws

- an invariant node (:meth:`SpatialDrawer.node_block`): its frame with name and duration bound,
  the road to a schematic scale, the box regions placed by their edges, each constrained entity
  in a dashed *somewhere box* over the lanes it may use, left-to-right in its longitudinal order,
  distance bounds as arrows annotated with the bound, and the atoms the layout cannot show as
  text (class ``tsc-atoms``);
- the bulletin board (:meth:`SpatialDrawer.board_block`): each entity with its colour, each region.

The chart structure around the frames (``seq``, ``concurrent``, ``choice``, ``not``,
premise-consequence) is :mod:`tsc_core.drawing.layout`; what a view constrains is
:mod:`tsc_core.drawing.views`.
"""

from __future__ import annotations

import math

from ..syntax.chartfile import ChartFile
from ..syntax.charts import Node
from .svg import AREA, HIGHLIGHT, MAX_ROAD_PX, MONO, PALETTE, PX_PER_M, ROAD, SOMEWHERE, Block, Svg
from .svg import text_width as _tw
from .views import ViewLayout, analyse_view
from .views import fmt_number as _num

__all__ = ["SpatialDrawer"]


class SpatialDrawer:
    """Node frames and the bulletin board of one chart file (``highlight``: node names framed in red)."""

    def __init__(self, cf: ChartFile, highlight: set[str]) -> None:
        self.cf = cf
        self.board = cf.board
        self.highlight = highlight
        self.colours = {e: PALETTE[i % len(PALETTE)] for i, e in enumerate(cf.board.entities)}
        ys = [
            (r.attribute("y_min"), r.attribute("y_max"))
            for r in cf.board.regions.values()
            if math.isfinite(r.attribute("y_min")) and math.isfinite(r.attribute("y_max"))
        ]
        lanes = [r for r in cf.board.regions.values() if r.kind == "lane"]
        if ys:
            self.y0, self.y1 = min(a for a, _ in ys), max(b for _, b in ys)
        else:
            self.y0, self.y1 = -4.0, 4.0
        self.lanes = sorted(lanes, key=lambda r: -r.attribute("y_max"))
        self.scale = min(PX_PER_M, MAX_ROAD_PX / (self.y1 - self.y0))
        self.road_h = (self.y1 - self.y0) * self.scale
        self._layouts: dict[str, ViewLayout] = {}

    def layout(self, name: str) -> ViewLayout:
        if name not in self._layouts:
            self._layouts[name] = analyse_view(self.cf.views[name])
        return self._layouts[name]

    def sy(self, y: float) -> float:
        """Screen offset (from the road's top edge) of world lateral coordinate y (y grows left = up)."""
        y = min(max(y, self.y0), self.y1)
        return (self.y1 - y) * self.scale

    def car_len(self, ent: str) -> float:
        return max(36.0, _tw(ent, 9) + 20)

    def car_wid(self, ent: str) -> float:
        width = self.board.entities[ent].attributes.get("width") or 1.8
        return max(12.0, min(width * self.scale, 22.0))

    # -- invariant nodes ----------------------------------------------------------------------

    def node_block(self, n: Node) -> Block:
        lay = self.layout(n.name)
        pad, head = 10.0, 22.0
        ent_w = {e: self.car_len(e) + 14 for e in lay.lateral}
        # column widths and the gaps before each column
        widths, gaps = [], []
        index = {}
        for i, col in enumerate(lay.columns):
            ents = [k for k in col if k not in lay.landmarks]
            lat = [lay.lateral.get(e) for e in ents]
            split = len(ents) > 1 and _any_overlap(lat, (self.y0, self.y1))
            if ents:
                widths.append(
                    sum(ent_w[e] for e in ents) + 6 * (len(ents) - 1) if split else max(ent_w[e] for e in ents)
                )
            else:
                widths.append(4.0)
            gaps.append(0.0 if i == 0 else 12.0)
            for k in col:
                index[k] = i
        for rel in lay.relations:
            i0, i1 = index[rel.behind], index[rel.ahead]
            if rel.text:
                # the annotation sits in the widest gap between the two columns: make it fit
                need = _tw(rel.text, 10) + 18
                j = max(range(i0 + 1, i1 + 1), key=lambda k: gaps[k])
                gaps[j] = max(gaps[j], need)
        for _, (k0, k1) in lay.areas.items():
            i0, i1 = index[k0], index[k1]
            span = sum(gaps[i0 + 1 : i1 + 1]) + sum(widths[i0 + 1 : i1])
            need = max(46.0, _tw(_area_label(_, k0), 9) + 10)
            if span < need:
                gaps[i1] += need - span
        lead = 16.0
        road_len = lead * 2 + sum(widths) + sum(gaps)
        free_len = sum(self.car_len(e) + 24 for e in lay.long_free)
        road_len = max(road_len, 150.0, free_len + 2 * lead)
        xs = []  # column left edges relative to the road start
        cx = lead + max(0.0, (road_len - 2 * lead - sum(widths) - sum(gaps)) / 2)
        for w_, g in zip(widths, gaps):
            cx += g
            xs.append(cx)
            cx += w_
        lines = _wrap_lines(lay.text, 46)
        notes = [f"unconstrained: {', '.join(lay.unconstrained)}"] if lay.unconstrained and lay.lateral else []
        if not lay.lateral and not lay.text:
            notes = ["(no constraint on any entity)"]
        text_h = (13.0 * len(lines) + 6 if lines else 0.0) + 12.0 * len(notes)
        dur = _duration_text(n)
        name_w = _tw(n.name, 13) + (_tw(dur, 10) + 16 if dur else 0)
        text_w = max([_tw(t, 9.5) for t in lines] + [_tw(t, 9) for t in notes] + [0])
        w = max(road_len, text_w, name_w) + 2 * pad
        h = head + self.road_h + 8 + text_h + pad
        hi = n.name in self.highlight

        def draw(svg: Svg, x: float, y: float, hh: float) -> None:
            svg.open("g", cls="tsc-node" + (" highlight" if hi else ""), data_node=n.name)
            svg.rect(
                x,
                y,
                w,
                hh,
                fill="#fff5f5" if hi else "#fff",
                stroke=HIGHLIGHT if hi else "#222",
                stroke_width=3.2 if hi else 1.6,
            )
            svg.text(
                x + 7,
                y + 16,
                n.name,
                size=13,
                font_weight="bold",
                cls="tsc-node-name",
                fill=HIGHLIGHT if hi else "#222",
            )
            if dur:
                svg.text(x + w - 7, y + 15, dur, size=10, anchor="end", cls="tsc-duration", fill="#444")
            rx = x + (w - road_len) / 2
            ry = y + head
            self.draw_road(svg, rx, ry, road_len)
            self.draw_view(svg, lay, rx, ry, road_len, xs, widths, index)
            ty = ry + self.road_h + 8
            if lines:
                svg.open(
                    "text",
                    cls="tsc-atoms",
                    x=float(x + pad),
                    y=float(ty + 10),
                    font_size=9.5,
                    font_family=MONO,
                    fill="#7a2e00",
                )
                for k, t in enumerate(lines):
                    svg.el("tspan", t, x=float(x + pad), dy="0" if k == 0 else "13", cls="tsc-atom")
                svg.close("text")
                ty += 13.0 * len(lines) + 6
            for t in notes:
                svg.text(x + pad, ty + 9, t, size=9, fill="#888", font_style="italic", cls="tsc-free")
                ty += 12
            svg.close("g")

        return Block(w, h, draw, head + self.road_h / 2, stretch=True)

    def draw_road(self, svg: Svg, x: float, y: float, length: float) -> None:
        svg.open("g", cls="tsc-road")
        svg.rect(x, y, length, self.road_h, fill=ROAD, stroke="none")
        svg.line(x, y, x + length, y, stroke="#555", stroke_width=1.4)
        svg.line(x, y + self.road_h, x + length, y + self.road_h, stroke="#555", stroke_width=1.4)
        edges = sorted({r.attribute("y_min") for r in self.lanes} | {r.attribute("y_max") for r in self.lanes})
        for yy in edges:
            if self.y0 < yy < self.y1:
                svg.line(
                    x,
                    y + self.sy(yy),
                    x + length,
                    y + self.sy(yy),
                    stroke="#fff",
                    stroke_width=1.6,
                    stroke_dasharray="9,7",
                )
        svg.close("g")

    def draw_view(self, svg: Svg, lay: ViewLayout, rx, ry, road_len, xs, widths, index) -> None:
        def col_span(key: str) -> tuple[float, float]:
            i = index[key]
            return rx + xs[i], rx + xs[i] + widths[i]

        def lm_x(key: str) -> float:
            a, b = col_span(key)
            return (a + b) / 2

        # areas (boxes) first, under the vehicles
        for reg, (k0, k1) in lay.areas.items():
            r = self.board.regions[reg]
            x0, x1 = lm_x(k0), lm_x(k1)
            top, bot = ry + self.sy(r.attribute("y_max")), ry + self.sy(r.attribute("y_min"))
            svg.open("g", cls="tsc-area", data_region=reg)
            svg.rect(x0, top, x1 - x0, bot - top, fill="#fde3bf", stroke=AREA, stroke_width=1.4)
            svg.hatch(x0, top, x1 - x0, bot - top, step=6, stroke=AREA, stroke_width=0.9)
            lab = _area_label(reg, k0)
            svg.rect(
                (x0 + x1) / 2 - _tw(lab, 9) / 2 - 2,
                (top + bot) / 2 - 7,
                _tw(lab, 9) + 4,
                12,
                fill="#fff",
                opacity="0.85",
            )
            svg.text((x0 + x1) / 2, (top + bot) / 2 + 3, lab, size=9, anchor="middle", fill="#8a4b00")
            svg.close("g")
        for key, lm in lay.landmarks.items():
            if lm.region is None:
                lx = lm_x(key)
                svg.line(
                    lx,
                    ry - 3,
                    lx,
                    ry + self.road_h + 3,
                    cls="tsc-landmark",
                    stroke="#8a4b00",
                    stroke_width=1.2,
                    stroke_dasharray="3,2",
                )
                svg.text(lx + 2, ry - 1, key, size=8, fill="#8a4b00")

        # somewhere boxes and vehicles
        boxes: dict[str, tuple[float, float, float, float]] = {}
        for col in lay.columns:
            ents = [k for k in col if k not in lay.landmarks]
            if not ents:
                continue
            c0, c1 = col_span(ents[0])
            lat = [lay.lateral.get(e) for e in ents]
            split = len(ents) > 1 and _any_overlap(lat, (self.y0, self.y1))
            cx = c0
            for e in ents:
                ew = self.car_len(e) + 14
                if split:
                    b0, b1 = cx, cx + ew
                    cx += ew + 6
                else:
                    b0, b1 = (c0 + c1) / 2 - ew / 2, (c0 + c1) / 2 + ew / 2
                boxes[e] = (b0, b1, *self._lat_px(lay.lateral.get(e), ry))
        n_free = len(lay.long_free)
        for e in lay.long_free:
            b0, b1 = rx + 4, rx + road_len - 4
            boxes[e] = (b0, b1, *self._lat_px(lay.lateral.get(e), ry))
        for e, (b0, b1, t, b) in boxes.items():
            svg.rect(
                b0,
                t,
                b1 - b0,
                b - t,
                cls="tsc-somewhere",
                data_entity=e,
                fill=SOMEWHERE,
                fill_opacity="0.07",
                stroke=SOMEWHERE,
                stroke_width=1.5,
                stroke_dasharray="5,3",
                rx=3,
            )
        for e, (b0, b1, t, b) in boxes.items():
            if e in lay.long_free:
                k = lay.long_free.index(e)
                cx = b0 + (b1 - b0) * (k + 1) / (n_free + 1)
            else:
                cx = (b0 + b1) / 2
            self.draw_car(svg, e, cx, (t + b) / 2)

        # distance arrows
        for rel in lay.relations:
            if rel.text is None:
                continue
            a = boxes.get(rel.behind)
            b = boxes.get(rel.ahead)
            xa = a[1] if a else lm_x(rel.behind)
            xb = b[0] if b else lm_x(rel.ahead)
            ya = (a[2], a[3]) if a else (ry, ry + self.road_h)
            yb = (b[2], b[3]) if b else (ry, ry + self.road_h)
            lo, hi = max(ya[0], yb[0]), min(ya[1], yb[1])
            yy = (lo + hi) / 2 if lo < hi else ry + self.road_h / 2
            svg.open("g", cls="tsc-distance", data_from=rel.behind, data_to=rel.ahead)
            svg.line(xa + 7, yy, xb - 7, yy, stroke="#111", stroke_width=1.3)
            svg.arrow_head(xa + 1, yy, -1, size=7, fill="#111")
            svg.arrow_head(xb - 1, yy, 1, size=7, fill="#111")
            svg.line(xa + 1, yy - 5, xa + 1, yy + 5, stroke="#111", stroke_width=1)
            svg.line(xb - 1, yy - 5, xb - 1, yy + 5, stroke="#111", stroke_width=1)
            tw = _tw(rel.text, 10)
            i0, i1 = index[rel.behind], index[rel.ahead]
            segs = [(rx + xs[k - 1] + widths[k - 1], rx + xs[k]) for k in range(i0 + 1, i1 + 1)]
            g0, g1 = max(segs, key=lambda g: g[1] - g[0]) if segs else (xa, xb)
            lx = (max(g0, xa) + min(g1, xb)) / 2
            svg.rect(lx - tw / 2 - 2, yy - 16, tw + 4, 12, fill="#fff", opacity="0.9", rx=2)
            svg.text(lx, yy - 6, rel.text, size=10, anchor="middle", cls="tsc-annotation", font_weight="bold")
            svg.close("g")

    def _lat_px(self, rng: tuple[float, float] | None, ry: float) -> tuple[float, float]:
        lo, hi = (self.y0, self.y1) if rng is None else rng
        t, b = ry + self.sy(hi), ry + self.sy(lo)
        if b - t < 8:
            m = (t + b) / 2
            t, b = m - 4, m + 4
        return t + 2, b - 2

    def draw_car(self, svg: Svg, ent: str, cx: float, cy: float) -> None:
        ln, wd = self.car_len(ent), self.car_wid(ent)
        col = self.colours[ent]
        svg.open("g", cls="tsc-vehicle", data_entity=ent)
        svg.rect(cx - ln / 2, cy - wd / 2, ln, wd, fill=col, stroke="#111", stroke_width=0.8, rx=4)
        # windscreen towards the driving direction (+x, to the right)
        svg.rect(cx + ln / 2 - 9, cy - wd / 2 + 2, 4, wd - 4, fill="#e8f0ff", opacity="0.85", rx=1)
        svg.text(cx - 4, cy + 3.2, ent, size=9, anchor="middle", fill="#fff", font_weight="bold")
        svg.close("g")

    # -- bulletin board -----------------------------------------------------------------------

    def board_block(self) -> Block:
        rows: list[tuple[str, str, str]] = []  # (kind, name, text)
        for e, t in self.board.entities.items():
            rows.append(("entity", e, f"{e} : {t.name}"))
        for name, r in self.board.regions.items():
            if r.kind == "lane":
                txt = f"{name} : lane, y ∈ ({_num(r.attribute('y_min'))}, {_num(r.attribute('y_max'))})"
            elif r.kind == "box":
                txt = (
                    f"{name} : area, x ∈ [{_num(r.attribute('x_min'))}, {_num(r.attribute('x_max'))}],"
                    f" y ∈ [{_num(r.attribute('y_min'))}, {_num(r.attribute('y_max'))}]"
                )
            else:
                txt = f"{name} : polygon area"
            rows.append((r.kind, name, txt))
        row_h = 24.0
        tw = max([_tw(t, 10) for _, _, t in rows] + [_tw("bulletin board", 12)])
        w = 16 + 44 + 8 + tw + 10
        h = 30 + row_h * len(rows) + 8

        def draw(svg: Svg, x: float, y: float, _h: float) -> None:
            svg.open("g", cls="tsc-board")
            svg.rect(x, y, w, h, fill="#fbfbf4", stroke="#222", stroke_width=1.6)
            svg.line(x, y + 24, x + w, y + 24, stroke="#222", stroke_width=0.8)
            svg.text(x + 8, y + 17, "bulletin board", size=12, font_weight="bold")
            cy = y + 30
            for kind, name, txt in rows:
                ix, iy = x + 12, cy + row_h / 2
                if kind == "entity":
                    ln, wd = 34.0, 14.0
                    svg.open("g", cls="tsc-board-entity", data_entity=name)
                    svg.rect(ix, iy - wd / 2, ln, wd, fill=self.colours[name], stroke="#111", stroke_width=0.8, rx=3)
                    svg.rect(ix + ln - 8, iy - wd / 2 + 2, 3.5, wd - 4, fill="#e8f0ff", opacity="0.85", rx=1)
                    svg.close("g")
                elif kind == "lane":
                    svg.open("g", cls="tsc-board-region", data_region=name)
                    svg.rect(ix - 2, iy - 8, 44, 16, fill=ROAD, stroke="#555", stroke_width=0.8)
                    svg.line(ix - 2, iy, ix + 42, iy, stroke="#fff", stroke_width=1.4, stroke_dasharray="6,4")
                    svg.close("g")
                else:
                    svg.open("g", cls="tsc-board-region", data_region=name)
                    svg.rect(ix, iy - 8, 38, 16, fill="#fde3bf", stroke=AREA, stroke_width=1.2)
                    svg.hatch(ix, iy - 8, 38, 16, step=5, stroke=AREA, stroke_width=0.8)
                    svg.close("g")
                svg.text(x + 16 + 44 + 4, iy + 3.5, txt, size=10)
                cy += row_h
            svg.close("g")

        return Block(w, h, draw)


def _area_label(region: str, key: str) -> str:
    return region


def _any_overlap(ranges: list, road: tuple[float, float]) -> bool:
    rs = [road if r is None else r for r in ranges]
    for i in range(len(rs)):
        for j in range(i + 1, len(rs)):
            if max(rs[i][0], rs[j][0]) < min(rs[i][1], rs[j][1]):
                return True
    return False


def _duration_text(n: Node) -> str:
    lo, hi = n.min_duration, n.max_duration
    if lo is None and hi is None:
        return ""
    if hi is None:
        return f"≥ {_num(lo)} s"
    if lo is None:
        return f"≤ {_num(hi)} s"
    return f"{_num(lo)}–{_num(hi)} s"


def _wrap_lines(items: list[str], width: int) -> list[str]:
    out: list[str] = []
    for item in items:
        words, line = item.split(" "), ""
        for wd in words:
            if line and len(line) + 1 + len(wd) > width:
                out.append(line)
                line = "  " + wd
            else:
                line = f"{line} {wd}" if line else wd
        out.append(line)
    return out


