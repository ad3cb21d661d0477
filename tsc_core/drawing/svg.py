"""The SVG builder and the style of the chart drawing: colours, fonts, scale, primitives, blocks.

:class:`Svg` collects elements as text (attributes quoted and escaped, floats written with at
most two decimals so the output is stable); its primitives are the ones the TSC diagrams need
(text, rectangles, lines, polygons, arrow heads, diagonal hatching clipped without ``<pattern>``
so every renderer agrees). :class:`Block` is a laid-out part of a drawing: its size, the height
of its horizontal axis (where ``seq`` arrows meet it) and a function that draws it at an origin.
The entity colours are the one palette of :mod:`tsc_core.drawing.palette`. Uses shapely for hatching.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from xml.sax.saxutils import escape, quoteattr

from shapely.geometry import LineString, box

from .palette import PALETTE

__all__ = ["AREA", "FONT", "HIGHLIGHT", "MAX_ROAD_PX", "MONO", "PALETTE", "PX_PER_M", "ROAD", "SOMEWHERE", "Block",
           "Svg", "text_width"]

FONT = "DejaVu Sans, Verdana, Arial, sans-serif"
MONO = "DejaVu Sans Mono, Menlo, Consolas, monospace"
SOMEWHERE = "#2e9e44"  # dashed green border of somewhere boxes (paper, sec. 2.1)
ROAD = "#d9d9d9"
AREA = "#f2a33a"
HIGHLIGHT = "#d62728"  # frame and name of a highlighted (failed) node
PX_PER_M = 11.0  # lateral scale [px/m]
MAX_ROAD_PX = 130.0  # the road of a frame is at most this high [px]


def text_width(text: str, size: float) -> float:
    """Estimated rendered width of ``text`` at font ``size`` (DejaVu Sans averages ~0.6 em)."""
    return 0.6 * size * len(text)


class Svg:
    """SVG elements as text, in drawing order (``parts``)."""

    def __init__(self) -> None:
        self.parts: list[str] = []

    @staticmethod
    def _attrs(attrs: dict) -> str:
        out = []
        for k, v in attrs.items():
            if v is None:
                continue
            name = "class" if k == "cls" else k.replace("_", "-")
            if isinstance(v, float):
                v = f"{v:.2f}".rstrip("0").rstrip(".")
            out.append(f"{name}={quoteattr(str(v))}")
        return (" " + " ".join(out)) if out else ""

    def el(self, tag: str, text: str | None = None, **attrs) -> None:
        if text is None:
            self.parts.append(f"<{tag}{self._attrs(attrs)}/>")
        else:
            self.parts.append(f"<{tag}{self._attrs(attrs)}>{escape(text)}</{tag}>")

    def open(self, tag: str, **attrs) -> None:
        self.parts.append(f"<{tag}{self._attrs(attrs)}>")

    def close(self, tag: str) -> None:
        self.parts.append(f"</{tag}>")

    def text(self, x, y, s: str, size: float = 11, anchor: str = "start", **attrs) -> None:
        attrs.setdefault("fill", "#222")
        self.el("text", s, x=float(x), y=float(y), font_size=size, text_anchor=anchor, **attrs)

    def rect(self, x, y, w, h, **attrs) -> None:
        self.el("rect", x=float(x), y=float(y), width=float(max(w, 0)), height=float(max(h, 0)), **attrs)

    def line(self, x1, y1, x2, y2, **attrs) -> None:
        self.el("line", x1=float(x1), y1=float(y1), x2=float(x2), y2=float(y2), **attrs)

    def poly(self, pts, **attrs) -> None:
        self.el("polygon", points=" ".join(f"{x:.2f},{y:.2f}" for x, y in pts), **attrs)

    def hatch(self, x, y, w, h, step: float = 7.0, **attrs) -> None:
        """Diagonal hatching clipped to a rectangle (no <pattern>, so every renderer agrees)."""
        clip = box(x, y, x + w, y + h)
        k = -h
        while k < w:
            seg = LineString([(x + k, y + h), (x + k + h, y)]).intersection(clip)
            if not seg.is_empty and seg.geom_type == "LineString":
                (x1, y1), (x2, y2) = seg.coords[0], seg.coords[-1]
                self.line(x1, y1, x2, y2, **attrs)
            k += step

    def arrow_head(self, x, y, dx, size: float = 7.0, **attrs) -> None:
        """Filled head pointing in direction ``dx`` (+1 right, -1 left) with its tip at (x, y)."""
        self.poly([(x, y), (x - dx * size, y - size * 0.5), (x - dx * size, y + size * 0.5)], **attrs)

    def down_head(self, x, y, size: float = 7.0, **attrs) -> None:
        self.poly([(x, y), (x - size * 0.5, y - size), (x + size * 0.5, y - size)], **attrs)


@dataclass
class Block:
    """A laid-out part: size, the height of its horizontal axis (where seq arrows meet it) and a
    draw function ``draw(svg, x, y, h)``; ``h >= self.h`` lets node frames stretch to align."""

    w: float
    h: float
    draw: Callable[[Svg, float, float, float], None]
    axis: float | None = None
    stretch: bool = False  # a node or true frame: may grow to align with its seq neighbours

    def __post_init__(self) -> None:
        if self.axis is None:
            self.axis = self.h / 2

    def place(self, svg: Svg, x: float, y: float, h: float | None = None) -> None:
        self.draw(svg, x, y, self.h if h is None else max(h, self.h))


