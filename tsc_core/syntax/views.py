"""Spatial views: a view's expression tree bound to its bulletin board, evaluated per sample.

A view is text such as ``other.x - ego.x > 50 and right_lane.y_min < ego.y < right_lane.y_max``;
its grammar and parser are :mod:`tsc_core.syntax.view_syntax` (whitelisted, never ``eval``). This module
binds the tree to its board (:func:`parse_view`, :class:`View`), evaluates it on signals
(:class:`Evaluator`) and writes its atoms back as text (:func:`format_atom`, :func:`format_atom_text`).

Each comparison and each geometric predicate is an *atom* with a boolean value and a signed
margin (its robustness) per sample: ``l < r`` and ``l <= r`` have margin ``r - l``; ``l > r`` and
``l >= r`` have margin ``l - r``; ``inside`` has the smallest signed distance of a footprint
corner to the region boundary (positive inside); ``overlaps`` the separating-axis overlap depth
(positive) or gap (negative). ``and`` is the minimum of margins, ``or`` the maximum and ``not``
the negation; ``true``/``false`` have margin +inf/-inf. The margin's sign agrees with the
boolean value wherever the margin is not zero (on the boundary of a strict comparison the
boolean is false and the margin 0).
"""

from __future__ import annotations

import functools
from collections.abc import Callable, Iterator, Mapping
from dataclasses import dataclass

import numpy as np

from ..evaluation import geometry
from .view_syntax import (
    And,
    Atom,
    Attr,
    BinOp,
    BoolConst,
    BoolExpr,
    Compare,
    Func,
    Geo,
    Neg,
    Not,
    Num,
    NumExpr,
    Or,
    parse_expr,
)
from .world import FOOTPRINT_ATTRIBUTES, BulletinBoard

Signals = Mapping[str, np.ndarray]


def parse_view(text: str, board: BulletinBoard) -> View:
    """Parse and validate a view against a bulletin board; raises :class:`tsc_core.syntax.view_syntax.ViewError`."""
    return View(text, parse_expr(text, board), board)


# ---------------------------------------------------------------------------------------------
# Evaluation


def _atoms(expr: BoolExpr, out: list, seen: set | None = None) -> None:
    """The distinct atoms of ``expr`` in first-seen order (linear: a set, not list membership)."""
    seen = set(out) if seen is None else seen
    stack = [expr]
    while stack:
        e = stack.pop()
        if isinstance(e, (Compare, Geo)):
            if e not in seen:
                seen.add(e)
                out.append(e)
        elif isinstance(e, (And, Or)):
            stack.extend(reversed(e.args))
        elif isinstance(e, Not):
            stack.append(e.arg)


def attr_refs(expr: NumExpr) -> Iterator[Attr]:
    """Every attribute reference of a numeric expression in reading order (left to right, repeats
    included). ``distance(p, q)`` contributes its two arguments as references with ``attr == ""``.

    The one walker over numeric expressions: :meth:`View.attributes` (what a view reads) and
    :mod:`tsc_core.evaluation.explain` (units and values of an atom) both read the tree through it.
    """
    stack: list = [expr]
    while stack:
        e = stack.pop()
        if isinstance(e, Attr):
            yield e
        elif isinstance(e, Neg):
            stack.append(e.arg)
        elif isinstance(e, BinOp):
            stack += (e.right, e.left)
        elif isinstance(e, Func):
            stack.extend(reversed(e.args))


def _num_attrs(expr: NumExpr, out: set) -> None:
    """Add the (entity, attribute) pairs ``expr`` reads to ``out``; ``distance`` reads footprints."""
    for a in attr_refs(expr):
        if a.is_region:
            continue
        if a.attr:
            out.add((a.owner, a.attr))
        else:  # an argument of distance(p, q): the whole footprint
            out.update((a.owner, f) for f in FOOTPRINT_ATTRIBUTES)


def _format_num(expr: NumExpr) -> str:
    if isinstance(expr, Num):
        return repr(expr.value) if expr.value != int(expr.value) else str(int(expr.value))
    if isinstance(expr, Attr):
        return f"{expr.owner}.{expr.attr}" if expr.attr else expr.owner
    if isinstance(expr, Neg):
        return f"-({_format_num(expr.arg)})"
    if isinstance(expr, BinOp):
        return f"({_format_num(expr.left)} {expr.op} {_format_num(expr.right)})"
    return f"{expr.name}({', '.join(_format_num(a) for a in expr.args)})"


def format_atom(atom: Atom) -> str:
    """Canonical text of an atom, e.g. ``(other.x - ego.x) > 50``."""
    if isinstance(atom, Compare):
        return f"{_format_num(atom.left)} {atom.op} {_format_num(atom.right)}"
    return f"{atom.pred}({atom.entity}, {atom.target})"


class Evaluator:
    """Evaluates numeric expressions and atoms on signals (``"entity.attr"`` -> array).

    Entity attributes with a world-model default may be missing from ``signals``.
    """

    def __init__(self, board: BulletinBoard, signals: Signals) -> None:
        self.board = board
        self.signals = signals
        self._corners: dict[str, np.ndarray] = {}
        self._numbers: dict = {}  # shared numeric sub-expressions (e.g. other.x - ego.x)

    def attr(self, owner: str, attr: str) -> np.ndarray | float:
        key = f"{owner}.{attr}"
        if key in self.signals:
            return self.signals[key]
        default = self.board.entities[owner].attributes.get(attr)
        if default is None:
            raise KeyError(key)
        return default

    def corners(self, entity: str) -> np.ndarray:
        c = self._corners.get(entity)
        if c is None:
            x, y, h, ln, w, wb = (self.attr(entity, a) for a in FOOTPRINT_ATTRIBUTES)
            c = geometry.footprint_corners(x, y, h, ln, w, wb)
            self._corners[entity] = c
        return c

    def number(self, expr: NumExpr) -> np.ndarray | float:
        if isinstance(expr, Num):
            return expr.value
        if isinstance(expr, Attr):
            if expr.is_region:
                return self.board.regions[expr.owner].attribute(expr.attr)
            return self.attr(expr.owner, expr.attr)
        if isinstance(expr, Neg):
            return -self.number(expr.arg)
        if isinstance(expr, BinOp):
            hit = self._numbers.get(expr)
            if hit is None:
                hit = self._numbers[expr] = self._binop(expr)
            return hit
        return self._func(expr)

    def _binop(self, expr: BinOp) -> np.ndarray | float:
        a, b = self.number(expr.left), self.number(expr.right)
        with np.errstate(divide="ignore", invalid="ignore"):
            if expr.op == "+":
                return a + b
            if expr.op == "-":
                return a - b
            if expr.op == "*":
                return a * b
            return np.divide(a, b)

    def _func(self, expr: Func) -> np.ndarray | float:
        if expr.name == "abs":
            return np.abs(self.number(expr.args[0]))
        if expr.name in ("min", "max"):
            fn = np.minimum if expr.name == "min" else np.maximum
            vals = [self.number(a) for a in expr.args]
            out = vals[0]
            for v in vals[1:]:
                out = fn(out, v)
            return out
        a, b = expr.args
        ca = self.corners(a.owner)
        cb = self.board.regions[b.owner].vertices if b.is_region else self.corners(b.owner)
        return geometry.polygon_distance(ca, cb)

    def atom_value(self, atom: Atom, out: np.ndarray | None = None) -> np.ndarray:
        """Boolean value of one atom (no margin: the cheap path for monitors)."""
        if isinstance(atom, Compare):
            left, right = self.number(atom.left), self.number(atom.right)
            with np.errstate(invalid="ignore"):
                if out is None:
                    return _CMP_FUNCS[atom.op](left, right)
                return _CMP_FUNCS[atom.op](left, right, out=out)
        value = self.atom(atom)[0]
        if out is not None:
            out[...] = value
            return out
        return value

    def atom(self, atom: Atom) -> tuple[np.ndarray, np.ndarray]:
        """Boolean value and signed margin of one atom."""
        if isinstance(atom, Compare):
            left, right = self.number(atom.left), self.number(atom.right)
            with np.errstate(invalid="ignore"):
                if atom.op in ("<", "<="):
                    margin = np.subtract(right, left)
                    value = np.less(left, right) if atom.op == "<" else np.less_equal(left, right)
                else:
                    margin = np.subtract(left, right)
                    value = np.greater(left, right) if atom.op == ">" else np.greater_equal(left, right)
            return value, margin
        corners = self.corners(atom.entity)
        if atom.target_is_region:
            target = self.board.regions[atom.target].vertices
        else:
            target = self.corners(atom.target)
        if atom.pred == "inside":
            return geometry.inside_margin(corners, target)
        return geometry.overlap_margin(corners, target)


@dataclass(frozen=True, eq=False)
class View:
    """A parsed, validated view bound to its bulletin board."""

    text: str
    expr: BoolExpr
    board: BulletinBoard

    @functools.cached_property
    def atoms(self) -> tuple[Atom, ...]:
        out: list = []
        _atoms(self.expr, out)
        return tuple(out)

    def attributes(self) -> set[tuple[str, str]]:
        """The (entity, attribute) pairs the view reads."""
        out: set = set()
        for atom in self.atoms:
            if isinstance(atom, Compare):
                _num_attrs(atom.left, out)
                _num_attrs(atom.right, out)
            else:
                out.update((atom.entity, f) for f in FOOTPRINT_ATTRIBUTES)
                if not atom.target_is_region:
                    out.update((atom.target, f) for f in FOOTPRINT_ATTRIBUTES)
        return out

    def values(self, signals: Signals, evaluator: Evaluator | None = None, atom_cache: dict | None = None) -> np.ndarray:
        """Boolean value of the view per sample, without margins."""
        ev = evaluator if evaluator is not None or atom_cache else Evaluator(self.board, signals)
        cache = {} if atom_cache is None else atom_cache
        return _eval_value(self.expr, ev, cache)

    def evaluate(
        self, signals: Signals, evaluator: Evaluator | None = None, atom_cache: dict | None = None
    ) -> tuple[np.ndarray, np.ndarray]:
        """Boolean value and margin of the view per sample (shape of the signals)."""
        ev = evaluator or Evaluator(self.board, signals)
        cache = {} if atom_cache is None else atom_cache
        return _eval_bool(self.expr, ev, cache)


_CMP_FUNCS = {"<": np.less, "<=": np.less_equal, ">": np.greater, ">=": np.greater_equal}


def _eval_value(expr: BoolExpr, ev: Evaluator, cache: dict) -> np.ndarray:
    if isinstance(expr, (Compare, Geo)):
        hit = cache.get(expr)
        if hit is None:
            hit = ev.atom_value(expr)
            cache[expr] = hit
        return hit
    if isinstance(expr, BoolConst):
        return np.bool_(expr.value)
    if isinstance(expr, Not):
        return np.logical_not(_eval_value(expr.arg, ev, cache))
    parts = [_eval_value(a, ev, cache) for a in expr.args]
    combine: Callable = np.logical_and if isinstance(expr, And) else np.logical_or
    v = parts[0]
    for pv in parts[1:]:
        v = combine(v, pv)
    return v


def _eval_bool(expr: BoolExpr, ev: Evaluator, cache: dict) -> tuple[np.ndarray, np.ndarray]:
    if isinstance(expr, (Compare, Geo)):
        hit = cache.get(expr)
        if hit is None:
            hit = ev.atom(expr)
            cache[expr] = hit
        return hit
    if isinstance(expr, BoolConst):
        return np.bool_(expr.value), np.float64(np.inf if expr.value else -np.inf)
    if isinstance(expr, Not):
        v, m = _eval_bool(expr.arg, ev, cache)
        return np.logical_not(v), np.negative(m)
    parts = [_eval_bool(a, ev, cache) for a in expr.args]
    combine_v: Callable = np.logical_and if isinstance(expr, And) else np.logical_or
    combine_m: Callable = np.minimum if isinstance(expr, And) else np.maximum
    v, m = parts[0]
    for pv, pm in parts[1:]:
        v = combine_v(v, pv)
        m = combine_m(m, pm)
    return v, m


# ---------------------------------------------------------------------------------------------
# Atom text (as a person writes it; the explanation, the report and the robustness result use it)

_PREC = {"+": 1, "-": 1, "*": 2, "/": 2}


def _num_text(e, parent: int = 0, right: bool = False) -> str:
    if isinstance(e, Num):
        v = e.value
        return str(int(v)) if v == int(v) and abs(v) < 1e15 else repr(v)
    if isinstance(e, Attr):
        return f"{e.owner}.{e.attr}" if e.attr else e.owner
    if isinstance(e, Neg):
        return f"-{_num_text(e.arg, 3)}"
    if isinstance(e, BinOp):
        p = _PREC[e.op]
        s = f"{_num_text(e.left, p)} {e.op} {_num_text(e.right, p, True)}"
        return f"({s})" if p < parent or (right and p == parent) else s
    return f"{e.name}({', '.join(_num_text(a) for a in e.args)})"


def format_atom_text(atom) -> str:
    """An atom as a person writes it: ``b.x < a.x - 5``, ``overlaps(b, works)``."""
    if isinstance(atom, Compare):
        return f"{_num_text(atom.left)} {atom.op} {_num_text(atom.right)}"
    return f"{atom.pred}({atom.entity}, {atom.target})"
