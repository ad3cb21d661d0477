"""View analysis for the chart drawing: which of a view's atoms the spatial layout can show.

:func:`analyse_view` splits a parsed view (:mod:`tsc_core.syntax.views`) into what a node frame of the
drawing shows and what it lists as text (:class:`ViewLayout`): lateral ranges of each entity
(``inside(e, lane)``, bounds on ``e.y``), the left-to-right order of entities and landmarks
(region edges such as ``works.x_min``, or numbers) from linear comparisons of ``x``
(:func:`tsc_core.syntax.linform.linear_form`), the distance bounds to annotate (``> 50 m``, or with
attribute terms such as ``> a.length + 2 m``), the box regions placed by their edges, and the
entities the view does not mention. Contradictory bounds are named in the text, never dropped.
:func:`format_bool` is the readable text of a view expression that the frames list.

Pure functions of the view and its bulletin board (no drawing); the SVG comes from
:mod:`tsc_core.drawing.spatial` and :mod:`tsc_core.drawing.layout`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from ..syntax import view_syntax as V
from ..syntax.linform import linear_form
from ..syntax.views import View
from ..syntax.world import BulletinBoard

__all__ = ["Landmark", "Relation", "ViewLayout", "analyse_view", "format_bool", "fmt_number"]


def fmt_number(v: float) -> str:
    """A number as the drawing writes it: ``50``, ``2.5``, ``∞``."""
    return f"{v:g}" if math.isfinite(v) else ("∞" if v > 0 else "−∞")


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


def _fmt_num(expr) -> str:
    if isinstance(expr, V.Num):
        return fmt_number(expr.value)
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


def _fmt_sym(value: float, sym: dict | None) -> str:
    """``2 m``, or a bound with attribute terms such as ``a.length + 2 m``."""
    terms = {k: c for k, c in (sym or {}).items() if c != 0 and k is not None}
    if not terms:
        return f"{fmt_number(value)} m"
    out = ""
    for name, c in sorted(terms.items()):
        mag = "" if abs(c) == 1 else f"{fmt_number(abs(c))}·"
        out += (" - " if c < 0 else " + ") if out else ("-" if c < 0 else "")
        out += mag + name
    const = (sym or {}).get(None, 0.0)
    if const:
        out += f" {'-' if const < 0 else '+'} {fmt_number(abs(const))} m"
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


def analyse_view(view: View) -> ViewLayout:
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
        key = f"{region}.{attr}" if region is not None else f"x = {fmt_number(value)}"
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
        lin_l, lin_r = linear_form(c.left), linear_form(c.right)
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
                mark = f"{key} {'+' if off > 0 else '−'} {fmt_number(abs(off))} m"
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
    mentioned = {e for e, _ in view.attributes()}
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

