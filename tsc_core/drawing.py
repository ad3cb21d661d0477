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
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from xml.sax.saxutils import escape, quoteattr

from shapely.geometry import LineString, box

from . import views as V
from .chartfile import ChartFile
from .charts import Chart, Choice, Concurrent, Node, Not, PremiseConsequence, Seq, TrueChart, label
from .world import BulletinBoard

__all__ = ["ViewLayout", "analyse_view", "draw_chart", "save_drawing"]

# ---------------------------------------------------------------------------------------------
# Style

FONT = "DejaVu Sans, Verdana, Arial, sans-serif"
MONO = "DejaVu Sans Mono, Menlo, Consolas, monospace"
#: Entity colours in bulletin-board order; scenarios.render uses the same palette for roles.
PALETTE = ("#d62728", "#1f77b4", "#2ca02c", "#9467bd", "#ff7f0e", "#8c564b", "#e377c2", "#17becf")
SOMEWHERE = "#2e9e44"  # dashed green border of somewhere boxes (paper, sec. 2.1)
ROAD = "#d9d9d9"
AREA = "#f2a33a"
HIGHLIGHT = "#d62728"
PX_PER_M = 11.0  # lateral scale [px/m]
MAX_ROAD_PX = 130.0


def _tw(text: str, size: float) -> float:
    """Estimated rendered width of ``text`` at font ``size`` (DejaVu Sans averages ~0.6 em)."""
    return 0.6 * size * len(text)


def _num(v: float) -> str:
    return f"{v:g}" if math.isfinite(v) else ("∞" if v > 0 else "−∞")


# ---------------------------------------------------------------------------------------------
# View analysis: which atoms the layout can show


@dataclass(frozen=True)
class Landmark:
    """A longitudinal reference: a region edge (``works.x_min``) or a number (``x = 100``)."""

    key: str
    value: float
    region: str | None = None


@dataclass
class _Interval:
    """Bounds on a difference ``d`` (strict flags), with the atoms that gave them."""

    lo: float | None = None
    lo_strict: bool = False
    hi: float | None = None
    hi_strict: bool = False
    atoms: list = field(default_factory=list)

    lo_sym: dict | None = None  # the bound in terms of attributes with defaults, e.g. {"a.length": 1}
    hi_sym: dict | None = None

    def add(self, lower: bool, value: float, strict: bool, atom, sym: dict | None = None) -> None:
        if lower:
            if self.lo is None or value > self.lo or (value == self.lo and strict):
                self.lo, self.lo_strict, self.lo_sym = value, strict, sym
        elif self.hi is None or value < self.hi or (value == self.hi and strict):
            self.hi, self.hi_strict, self.hi_sym = value, strict, sym
        if atom is not None and atom not in self.atoms:
            self.atoms.append(atom)


@dataclass(frozen=True)
class Relation:
    """``ahead`` is in front of ``behind`` (entities or landmark keys); ``text`` is its bound."""

    behind: str
    ahead: str
    text: str | None  # e.g. "> 50 m"; None when only the order is constrained


@dataclass
class ViewLayout:
    """What a view's atoms say, in the form the drawing shows.

    ``lateral``: entity -> (y_lo, y_hi) it must stay within (None: laterally free);
    ``columns``: left-to-right columns of entities / landmark keys (longitudinal order);
    ``long_free``: drawn entities without any longitudinal constraint;
    ``relations``: ordered pairs, with the distance annotation where bounded;
    ``areas``: box regions placed by their edges (region -> (x_min key, x_max key));
    ``text``: the view's remaining constraints as text; ``unconstrained``: entities not mentioned.
    """

    lateral: dict[str, tuple[float, float] | None] = field(default_factory=dict)
    columns: list[list[str]] = field(default_factory=list)
    long_free: list[str] = field(default_factory=list)
    relations: list[Relation] = field(default_factory=list)
    landmarks: dict[str, Landmark] = field(default_factory=dict)
    areas: dict[str, tuple[str, str]] = field(default_factory=dict)
    text: list[str] = field(default_factory=list)
    unconstrained: list[str] = field(default_factory=list)


def _linear(expr) -> dict | None:
    """``expr`` as {term: coefficient} (term ``None`` = constant), or None if not linear."""
    if isinstance(expr, V.Num):
        return {None: expr.value}
    if isinstance(expr, V.Attr):
        return {(expr.owner, expr.attr, expr.is_region): 1.0}
    if isinstance(expr, V.Neg):
        inner = _linear(expr.arg)
        return None if inner is None else {k: -c for k, c in inner.items()}
    if isinstance(expr, V.BinOp):
        a, b = _linear(expr.left), _linear(expr.right)
        if a is None or b is None:
            return None
        if expr.op in "+-":
            s = 1.0 if expr.op == "+" else -1.0
            out = dict(a)
            for k, c in b.items():
                out[k] = out.get(k, 0.0) + s * c
            return out
        if expr.op == "*":
            if set(a) == {None}:
                a, b = b, a
            if set(b) != {None}:
                return None
            return {k: c * b[None] for k, c in a.items()}
        if set(b) != {None} or b[None] == 0:
            return None
        return {k: c / b[None] for k, c in a.items()}
    return None


def _fmt_num(expr) -> str:
    if isinstance(expr, V.Num):
        return _num(expr.value)
    if isinstance(expr, V.Attr):
        return f"{expr.owner}.{expr.attr}" if expr.attr else expr.owner
    if isinstance(expr, V.Neg):
        return f"-{_fmt_num(expr.arg)}"
    if isinstance(expr, V.BinOp):

        def side(e, right: bool) -> str:
            s = _fmt_num(e)
            weaker = isinstance(e, V.BinOp) and (e.op in "+-" and (expr.op in "*/" or (right and expr.op == "-")))
            return f"({s})" if weaker else s

        return f"{side(expr.left, False)} {expr.op} {side(expr.right, True)}"
    return f"{expr.name}({', '.join(_fmt_num(a) for a in expr.args)})"


def format_bool(expr) -> str:
    """Readable text of a view (sub)expression, e.g. ``not overlaps(a, works)``."""
    if isinstance(expr, V.Compare):
        return f"{_fmt_num(expr.left)} {expr.op} {_fmt_num(expr.right)}"
    if isinstance(expr, V.Geo):
        return f"{expr.pred}({expr.entity}, {expr.target})"
    if isinstance(expr, V.BoolConst):
        return "true" if expr.value else "false"
    if isinstance(expr, V.Not):
        inner = format_bool(expr.arg)
        return f"not ({inner})" if isinstance(expr.arg, (V.And, V.Or)) else f"not {inner}"
    sep = " and " if isinstance(expr, V.And) else " or "
    return sep.join(f"({format_bool(a)})" if isinstance(a, (V.And, V.Or)) else format_bool(a) for a in expr.args)


def _conjuncts(expr, out: list) -> None:
    if isinstance(expr, V.And):
        for a in expr.args:
            _conjuncts(a, out)
    elif not (isinstance(expr, V.BoolConst) and expr.value):
        out.append(expr)


def _mentioned(expr, out: set) -> None:
    if isinstance(expr, V.Compare):
        s: set = set()
        V._num_attrs(expr.left, s)
        V._num_attrs(expr.right, s)
        out.update(e for e, _ in s)
    elif isinstance(expr, V.Geo):
        out.add(expr.entity)
        if not expr.target_is_region:
            out.add(expr.target)
    elif isinstance(expr, (V.And, V.Or)):
        for a in expr.args:
            _mentioned(a, out)
    elif isinstance(expr, V.Not):
        _mentioned(expr.arg, out)


def _fmt_sym(value: float, sym: dict | None) -> str:
    """``2 m``, or a bound with attribute terms such as ``a.length + 2 m``."""
    terms = {k: c for k, c in (sym or {}).items() if c != 0 and k is not None}
    if not terms:
        return f"{_num(value)} m"
    out = ""
    for name, c in sorted(terms.items()):
        mag = "" if abs(c) == 1 else f"{_num(abs(c))}·"
        out += (" - " if c < 0 else " + ") if out else ("-" if c < 0 else "")
        out += mag + name
    const = (sym or {}).get(None, 0.0)
    if const:
        out += f" {'-' if const < 0 else '+'} {_num(abs(const))} m"
    return out


def _neg_sym(sym: dict | None) -> dict | None:
    return None if sym is None else {k: -c for k, c in sym.items()}


def _bound_text(lo, lo_strict, hi, hi_strict, lo_sym=None, hi_sym=None) -> str | None:
    parts = []
    if lo is not None and (lo > 0 or lo_sym):
        parts.append(f"{'>' if lo_strict else '≥'} {_fmt_sym(lo, lo_sym)}")
    if hi is not None and math.isfinite(hi):
        parts.append(f"{'<' if hi_strict else '≤'} {_fmt_sym(hi, hi_sym)}")
    return ", ".join(parts) or None


def analyse_view(view: V.View) -> ViewLayout:
    """Split a parsed view into what the drawing shows and what it lists as text."""
    board: BulletinBoard = view.board
    out = ViewLayout()
    conj: list = []
    _conjuncts(view.expr, conj)
    y_bounds: dict[str, _Interval] = {}
    pairs: dict[tuple[str, str], _Interval] = {}  # (p, q) sorted: bounds on p.x - q.x
    marks: dict[tuple[str, str], _Interval] = {}  # (entity, landmark): bounds on e.x - L
    text: list[str] = []

    def landmark(region: str | None, attr: str | None, value: float) -> str:
        key = f"{region}.{attr}" if region is not None else f"x = {_num(value)}"
        out.landmarks.setdefault(key, Landmark(key, value, region))
        return key

    def add_mark(ent, region, attr, value: float, lower: bool, off: float, strict, atom, sym=None) -> None:
        key = landmark(region, attr, value)
        marks.setdefault((ent, key), _Interval()).add(lower, off, strict, atom, sym)

    for c in conj:
        if isinstance(c, V.Geo):
            reg = board.regions.get(c.target) if c.target_is_region else None
            if c.pred == "inside" and reg is not None and reg.kind in ("lane", "box"):
                iv = y_bounds.setdefault(c.entity, _Interval())
                iv.add(True, reg.attribute("y_min"), True, c)
                iv.add(False, reg.attribute("y_max"), True, c)
                if reg.kind == "box":
                    add_mark(c.entity, reg.name, "x_min", reg.attribute("x_min"), True, 0.0, False, c)
                    add_mark(c.entity, reg.name, "x_max", reg.attribute("x_max"), False, 0.0, False, c)
                continue
            text.append(format_bool(c))
            continue
        if not isinstance(c, V.Compare):
            text.append(format_bool(c))
            continue
        lin_l, lin_r = _linear(c.left), _linear(c.right)
        if lin_l is None or lin_r is None:
            text.append(format_bool(c))
            continue
        # normalise to f > 0 (or >= 0)
        sign = 1.0 if c.op in (">", ">=") else -1.0
        f: dict = {}
        for k, v in lin_l.items():
            f[k] = f.get(k, 0.0) + sign * v
        for k, v in lin_r.items():
            f[k] = f.get(k, 0.0) - sign * v
        f = {k: v for k, v in f.items() if v != 0.0 or k is None}
        strict = c.op in ("<", ">")
        k0 = f.pop(None, 0.0)
        ents = {(k[0], k[1]): v for k, v in f.items() if not k[2]}
        regs = {(k[0], k[1]): v for k, v in f.items() if k[2]}
        # attributes with a world-model default (length, width, ...) count as constants at their
        # default for placement; distance annotations keep them by name (e.g. "> a.length")
        sym: dict = {}
        k_num = k0
        for (e, a), coef in list(ents.items()):
            default = board.entities[e].attributes.get(a)
            if a not in ("x", "y") and default is not None:
                del ents[(e, a)]
                k0 += coef * default
                sym[f"{e}.{a}"] = coef
        reg_vals = {k: board.regions[k[0]].attribute(k[1]) for k in regs}
        if any(not math.isfinite(v) for v in reg_vals.values()):
            text.append(format_bool(c))
            continue
        if len(ents) == 1:
            (ent, attr), coef = next(iter(ents.items()))
            if attr == "y" and all(a in ("y_min", "y_max") for _, a in regs):
                const = k0 + sum(coef_r * reg_vals[k] for k, coef_r in regs.items())
                y_bounds.setdefault(ent, _Interval()).add(coef > 0, -const / coef + 0.0, strict, c)
                continue
            if attr == "x" and not regs and not sym:
                # coef * e.x + k0 > 0
                add_mark(ent, None, None, -k0 / coef, coef > 0, 0.0, strict, c)
                continue
            if attr == "x" and len(regs) == 1:
                (rname, rattr), rcoef = next(iter(regs.items()))
                if rattr in ("x_min", "x_max") and math.isclose(rcoef, -coef):
                    # coef * (e.x - R) + k0 > 0  ->  e.x - R > -k0/coef (coef > 0) or < (coef < 0)
                    bsym = {k: -v / coef for k, v in {**sym, None: k_num}.items()} if sym else None
                    add_mark(ent, rname, rattr, reg_vals[(rname, rattr)], coef > 0, -k0 / coef, strict, c, bsym)
                    continue
        if len(ents) == 2 and not regs:
            (ka, ca), (kb, cb) = ents.items()
            if ka[1] == kb[1] == "x" and math.isclose(ca, -cb):
                # ca * (a.x - b.x) + k0 > 0
                a, b = ka[0], kb[0]
                lower, bound = ca > 0, -k0 / ca
                bsym = {k: -v / ca for k, v in {**sym, None: k_num}.items()} if sym else None
                if a > b:  # canonical order: bounds on p.x - q.x with p < q by name
                    a, b, lower, bound, bsym = b, a, not lower, -bound, _neg_sym(bsym)
                pairs.setdefault((a, b), _Interval()).add(lower, bound, strict, c, bsym)
                continue
        text.append(format_bool(c))

    # lateral ranges
    for ent, iv in y_bounds.items():
        lo = -math.inf if iv.lo is None else iv.lo
        hi = math.inf if iv.hi is None else iv.hi
        if lo < hi:
            out.lateral[ent] = (lo, hi)
        else:
            text.extend(format_bool(a) for a in iv.atoms)
            text.append(f"(no lateral room for {ent}: the bounds on {ent}.y contradict each other)")

    # longitudinal order: edges behind -> ahead with annotation
    edges: list[Relation] = []

    def resolve(x: str, y: str, iv: _Interval) -> bool:
        """iv bounds x - y (x, y positions). Adds the relation if it fixes an order."""
        if (
            iv.lo is not None
            and iv.hi is not None
            and (iv.lo > iv.hi or (iv.lo == iv.hi and (iv.lo_strict or iv.hi_strict)))
        ):
            text.append(f"(the bounds on {x}.x - {y}.x contradict each other)")
            text.extend(format_bool(a) for a in iv.atoms)
            return False
        if iv.lo is not None and iv.lo >= 0:
            edges.append(Relation(y, x, _bound_text(iv.lo, iv.lo_strict, iv.hi, iv.hi_strict, iv.lo_sym, iv.hi_sym)))
            return True
        if iv.hi is not None and iv.hi <= 0:
            lo = None if iv.lo is None else -iv.lo
            edges.append(
                Relation(
                    x, y, _bound_text(-iv.hi, iv.hi_strict, lo, iv.lo_strict, _neg_sym(iv.hi_sym), _neg_sym(iv.lo_sym))
                )
            )
            return True
        text.extend(format_bool(a) for a in iv.atoms if format_bool(a) not in text)
        return False

    for (p, q), iv in pairs.items():
        resolve(p, q, iv)
    for (ent, key), iv in marks.items():
        lm = out.landmarks[key]
        ordered = (iv.lo is not None and iv.lo >= 0) or (iv.hi is not None and iv.hi <= 0)
        empty = iv.lo is not None and iv.hi is not None and iv.lo >= iv.hi
        if not (ordered or empty or iv.lo_sym or iv.hi_sym) and lm.region is not None:
            # a bound that straddles a region edge (a.x >= works.x_min - 4): order the entity
            # against a derived mark at the bound instead
            for off, behind in ((iv.lo, True), (iv.hi, False)):
                if off is None:
                    continue
                mark = f"{key} {'+' if off > 0 else '−'} {_num(abs(off))} m"
                out.landmarks.setdefault(mark, Landmark(mark, lm.value + off, None))
                edges.append(Relation(mark, ent, None) if behind else Relation(ent, mark, None))
            continue
        resolve(ent, key, iv)

    # regions drawn as areas: every box region whose edge is referenced, with both edges
    for key in list(out.landmarks):
        lm = out.landmarks[key]
        if lm.region is not None and board.regions[lm.region].kind != "lane":
            reg = board.regions[lm.region]
            k0 = landmark(lm.region, "x_min", reg.attribute("x_min"))
            k1 = landmark(lm.region, "x_max", reg.attribute("x_max"))
            out.areas[lm.region] = (k0, k1)
    # landmarks in numeric order; equal values share a column
    lms = sorted(out.landmarks.values(), key=lambda m: m.value)
    for m0, m1 in zip(lms, lms[1:]):
        if m1.value > m0.value:
            edges.append(Relation(m0.key, m1.key, None))

    nodes: list[str] = []
    for e in edges:
        for n in (e.behind, e.ahead):
            if n not in nodes:
                nodes.append(n)
    for m in lms:
        if m.key not in nodes:
            nodes.append(m.key)
    same = {}  # equal-valued landmarks -> representative
    for m0, m1 in zip(lms, lms[1:]):
        if m1.value == m0.value:
            same[m1.key] = same.get(m0.key, m0.key)
    rank = _ranks(nodes, [(same.get(e.behind, e.behind), same.get(e.ahead, e.ahead)) for e in edges], same)
    if rank is None:
        text.append("(the longitudinal constraints are contradictory)")
        for iv in list(pairs.values()) + list(marks.values()):
            text.extend(format_bool(a) for a in iv.atoms)
        edges = []
        rank = {m.key: i for i, m in enumerate(lms)}
    by_rank: dict[int, list[str]] = {}
    for n, r in rank.items():
        by_rank.setdefault(r, []).append(n)
    for r in sorted(by_rank):
        col = by_rank[r]
        lm_col = [n for n in col if n in out.landmarks]
        ent_col = [n for n in col if n not in out.landmarks]
        out.columns.extend(c for c in (ent_col, lm_col) if c)  # no order between them: entities first
    out.relations = [e for e in edges if not (e.behind in out.landmarks and e.ahead in out.landmarks)]

    placed = {n for col in out.columns for n in col if n not in out.landmarks}
    for ent in board.entities:
        if ent in placed and ent not in out.lateral:
            out.lateral[ent] = None
        elif ent in out.lateral and ent not in placed:
            out.long_free.append(ent)
    # keep the board's entity order
    out.lateral = {e: out.lateral[e] for e in board.entities if e in out.lateral}
    mentioned: set = set()
    _mentioned(view.expr, mentioned)
    out.unconstrained = [e for e in board.entities if e not in mentioned]
    # in the view's order; notes on contradictions last
    order = {}
    for i, c in enumerate(conj):
        order.setdefault(format_bool(c), i)
    seen: list[str] = []
    for t in text:
        if t not in seen:
            seen.append(t)
    out.text = sorted(seen, key=lambda t: order.get(t, len(conj)))
    return out


def _ranks(nodes: list[str], edges: list[tuple[str, str]], same: dict) -> dict[str, int] | None:
    """Longest-path ranks of a DAG (None on a cycle); ``same`` maps aliases to representatives."""
    reps = [n for n in nodes if n not in same]
    succ: dict[str, list[str]] = {n: [] for n in reps}
    indeg = {n: 0 for n in reps}
    for a, b in edges:
        if a == b:
            return None
        succ[a].append(b)
        indeg[b] += 1
    rank = {n: 0 for n in reps}
    queue = [n for n in reps if indeg[n] == 0]
    done = 0
    while queue:
        n = queue.pop(0)
        done += 1
        for m in succ[n]:
            rank[m] = max(rank[m], rank[n] + 1)
            indeg[m] -= 1
            if indeg[m] == 0:
                queue.append(m)
    if done != len(reps):
        return None
    for alias, rep in same.items():
        rank[alias] = rank[rep]
    return rank


# ---------------------------------------------------------------------------------------------
# SVG builder


class _Svg:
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


# ---------------------------------------------------------------------------------------------
# Blocks: laid out sizes and a draw function at an origin


@dataclass
class _Block:
    """A laid-out part: size, the height of its horizontal axis (where seq arrows meet it) and a
    draw function ``draw(svg, x, y, h)``; ``h >= self.h`` lets node frames stretch to align."""

    w: float
    h: float
    draw: Callable[[_Svg, float, float, float], None]
    axis: float | None = None
    stretch: bool = False  # a node or true frame: may grow to align with its seq neighbours

    def __post_init__(self) -> None:
        if self.axis is None:
            self.axis = self.h / 2

    def place(self, svg: _Svg, x: float, y: float, h: float | None = None) -> None:
        self.draw(svg, x, y, self.h if h is None else max(h, self.h))


class _Drawer:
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

    # -- chart structure ----------------------------------------------------------------------

    def block(self, c: Chart) -> _Block:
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

    def seq_block(self, parts: list[_Block], gap: float = 34.0) -> _Block:
        if len(parts) == 1:
            return parts[0]
        w = sum(p.w for p in parts) + gap * (len(parts) - 1)
        axis = max(p.axis for p in parts)
        below = max(p.h - p.axis for p in parts)
        frames = [p.h - p.axis for p in parts if p.stretch]
        frame_below = max(frames) if frames else 0.0
        h = axis + below

        def draw(svg: _Svg, x: float, y: float, _h: float) -> None:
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

        return _Block(w, h, draw, axis)

    def stack_block(self, parts: list[_Block], kind: str) -> _Block:
        pad, gap = 8.0, 14.0
        bar = 22.0 if kind == "choice" else 0.0
        inner_w = max(p.w for p in parts)
        w = inner_w + 2 * pad + bar
        h = sum(p.h for p in parts) + gap * (len(parts) - 1) + 2 * pad + 12

        def draw(svg: _Svg, x: float, y: float, _h: float) -> None:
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

        return _Block(w, h, draw)

    def not_block(self, part: _Block) -> _Block:
        panel, pad = 24.0, 8.0
        w, h = part.w + panel + 2 * pad, part.h + 2 * pad

        def draw(svg: _Svg, x: float, y: float, _h: float) -> None:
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

        return _Block(w, h, draw, pad + part.axis)

    def true_block(self) -> _Block:
        w, h = 70.0, 22.0 + self.road_h + 18
        axis = 22.0 + self.road_h / 2

        def draw(svg: _Svg, x: float, y: float, hh: float) -> None:
            svg.open("g", cls="tsc-true")
            svg.rect(x, y, w, hh, fill="#fff", stroke="#222", stroke_width=1.6)
            svg.hatch(x, y, w, hh, step=8, stroke="#bbb", stroke_width=1)
            svg.rect(x + w / 2 - 14, y + axis - 10, 28, 18, fill="#fff", stroke="none")
            svg.text(x + w / 2, y + axis + 4, "true", size=11, anchor="middle", font_style="italic")
            svg.close("g")

        return _Block(w, h, draw, axis, stretch=True)

    def pc_block(self, c: PremiseConsequence) -> _Block:
        hist, fut, cons = self.block(c.history), self.block(c.future), self.block(c.consequence)
        pad, title, mid = 10.0, 18.0, 26.0
        pw = hist.w + fut.w + mid + 2 * pad
        ph = max(hist.h, fut.h) + 2 * pad + title + 12
        cw = cons.w + 2 * pad
        ch = cons.h + 2 * pad + title
        gap = 56.0
        w, h = pw + gap + cw, max(ph, ch)

        def draw(svg: _Svg, x: float, y: float, _h: float) -> None:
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

        return _Block(w, h, draw)

    # -- invariant nodes ----------------------------------------------------------------------

    def node_block(self, n: Node) -> _Block:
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

        def draw(svg: _Svg, x: float, y: float, hh: float) -> None:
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

        return _Block(w, h, draw, head + self.road_h / 2, stretch=True)

    def draw_road(self, svg: _Svg, x: float, y: float, length: float) -> None:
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

    def draw_view(self, svg: _Svg, lay: ViewLayout, rx, ry, road_len, xs, widths, index) -> None:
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

    def draw_car(self, svg: _Svg, ent: str, cx: float, cy: float) -> None:
        ln, wd = self.car_len(ent), self.car_wid(ent)
        col = self.colours[ent]
        svg.open("g", cls="tsc-vehicle", data_entity=ent)
        svg.rect(cx - ln / 2, cy - wd / 2, ln, wd, fill=col, stroke="#111", stroke_width=0.8, rx=4)
        # windscreen towards the driving direction (+x, to the right)
        svg.rect(cx + ln / 2 - 9, cy - wd / 2 + 2, 4, wd - 4, fill="#e8f0ff", opacity="0.85", rx=1)
        svg.text(cx - 4, cy + 3.2, ent, size=9, anchor="middle", fill="#fff", font_weight="bold")
        svg.close("g")

    # -- bulletin board -----------------------------------------------------------------------

    def board_block(self) -> _Block:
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

        def draw(svg: _Svg, x: float, y: float, _h: float) -> None:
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

        return _Block(w, h, draw)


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


# ---------------------------------------------------------------------------------------------
# Public API


def draw_chart(chart_file: ChartFile, highlight: set[str] | None = None, title: str | None = None) -> str:
    """The chart file as a TSC diagram, SVG text. ``highlight``: node names to mark (red frame)."""
    dr = _Drawer(chart_file, set(highlight or ()))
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
    svg = _Svg()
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
