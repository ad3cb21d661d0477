"""Spatial views: boolean expressions over entity attributes and static geometry.

A view is text such as ``other.x - ego.x > 50 and right_lane.y_min < ego.y < right_lane.y_max``.
It is parsed with Python's ``ast`` module in ``eval`` mode and then *whitelisted*: only the
constructs below are accepted, and the text is never passed to ``eval``.

Grammar (informally)::

    view    := view "and" view | view "or" view | "not" view | "(" view ")"
             | num (("<" | "<=" | ">" | ">=") num)+          # chained, as in -4 < ego.y < 0
             | "inside(" entity "," region ")"              # footprint inside the region
             | "overlaps(" entity "," region | entity ")"   # footprints/areas share interior
             | "true" | "false"
    num     := number | entity.attr | region.attr | num ("+" | "-" | "*" | "/") num | "-" num
             | "abs(" num ")" | "min(" num, ... ")" | "max(" num, ... ")"
             | "distance(" entity "," region | entity ")"   # Euclidean gap [m], 0 if touching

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

import ast
import functools
import math
from collections.abc import Callable, Iterator, Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from . import geometry
from .world import FOOTPRINT_ATTRIBUTES, REGION_ATTRIBUTES, BulletinBoard

Signals = Mapping[str, np.ndarray]

MAX_VIEW_CHARS = 262_144
"""The longest view text accepted [characters]; parsing is linear in the length."""
MAX_VIEW_DEPTH = 200
"""The deepest nesting of a view's expression tree (``a + b + ...`` nests once per ``+``)."""


class ViewError(ValueError):
    """A view does not parse or names something unknown. ``col`` is 1-based in the view text."""

    def __init__(self, message: str, col: int | None = None) -> None:
        super().__init__(message)
        self.message = message
        self.col = col

    def __str__(self) -> str:
        return self.message if self.col is None else f"column {self.col}: {self.message}"


# ---------------------------------------------------------------------------------------------
# Expression tree (frozen values)


@dataclass(frozen=True)
class Num:
    value: float


@dataclass(frozen=True)
class Attr:
    """``entity.attr`` (dynamic) or ``region.attr`` (static) reference."""

    owner: str
    attr: str
    is_region: bool


@dataclass(frozen=True)
class Neg:
    arg: NumExpr


@dataclass(frozen=True)
class BinOp:
    op: str  # + - * /
    left: NumExpr
    right: NumExpr


@dataclass(frozen=True)
class Func:
    name: str  # abs min max distance
    args: tuple


NumExpr = Num | Attr | Neg | BinOp | Func


@dataclass(frozen=True)
class Compare:
    """Atom ``left op right`` with op in < <= > >=."""

    op: str
    left: NumExpr
    right: NumExpr


@dataclass(frozen=True)
class Geo:
    """Atom ``inside(entity, region)`` or ``overlaps(entity, region|entity)``."""

    pred: str
    entity: str
    target: str
    target_is_region: bool


@dataclass(frozen=True)
class BoolConst:
    value: bool


@dataclass(frozen=True)
class And:
    args: tuple


@dataclass(frozen=True)
class Or:
    args: tuple


@dataclass(frozen=True)
class Not:
    arg: BoolExpr


BoolExpr = Compare | Geo | BoolConst | And | Or | Not
Atom = Compare | Geo

_CMP = {ast.Lt: "<", ast.LtE: "<=", ast.Gt: ">", ast.GtE: ">="}
_BIN = {ast.Add: "+", ast.Sub: "-", ast.Mult: "*", ast.Div: "/"}
_NUM_FUNCS = {"abs": (1, 1), "min": (2, None), "max": (2, None), "distance": (2, 2)}
_GEO_FUNCS = ("inside", "overlaps")


# ---------------------------------------------------------------------------------------------
# Parsing


def _col(node: ast.AST) -> int:
    return getattr(node, "col_offset", 0) + 1


class _Parser:
    def __init__(self, board: BulletinBoard) -> None:
        self.board = board

    def entity_or_region(self, node: ast.AST, allow_region: bool) -> tuple[str, bool]:
        if not isinstance(node, ast.Name):
            raise ViewError("expected an entity or region name", _col(node))
        if node.id in self.board.entities:
            return node.id, False
        if allow_region and node.id in self.board.regions:
            return node.id, True
        kinds = "entity or region" if allow_region else "entity"
        raise ViewError(f"unknown {kinds} {node.id!r}{self._known(allow_region)}", _col(node))

    def _known(self, regions: bool = True) -> str:
        names = list(self.board.entities) + (list(self.board.regions) if regions else [])
        return f" (known: {', '.join(names)})" if names else ""

    def boolean(self, node: ast.AST) -> BoolExpr:
        if isinstance(node, ast.BoolOp):
            args = tuple(self.boolean(v) for v in node.values)
            return And(args) if isinstance(node.op, ast.And) else Or(args)
        if isinstance(node, ast.UnaryOp) and isinstance(node.op, ast.Not):
            return Not(self.boolean(node.operand))
        if isinstance(node, ast.Compare):
            parts = [self.number(node.left)] + [self.number(c) for c in node.comparators]
            atoms = []
            for i, op in enumerate(node.ops):
                if type(op) not in _CMP:
                    sym = {ast.Eq: "==", ast.NotEq: "!="}.get(type(op), type(op).__name__)
                    raise ViewError(f"comparison {sym} is not supported: use < <= > >=", _col(node))
                atoms.append(Compare(_CMP[type(op)], parts[i], parts[i + 1]))
            return atoms[0] if len(atoms) == 1 else And(tuple(atoms))
        if isinstance(node, ast.Call) and isinstance(node.func, ast.Name) and node.func.id in _GEO_FUNCS:
            if len(node.args) != 2 or node.keywords:
                raise ViewError(f"{node.func.id}() takes an entity and a region", _col(node))
            ent, _ = self.entity_or_region(node.args[0], allow_region=False)
            tgt, is_region = self.entity_or_region(node.args[1], allow_region=True)
            if node.func.id == "inside" and not is_region:
                raise ViewError("inside() needs a region as its second argument", _col(node.args[1]))
            return Geo(node.func.id, ent, tgt, is_region)
        if isinstance(node, ast.Name) and node.id in ("true", "false", "True", "False"):
            return BoolConst(node.id in ("true", "True"))
        if isinstance(node, ast.Constant) and isinstance(node.value, bool):
            return BoolConst(node.value)
        raise ViewError(
            "expected a condition (a comparison, inside(...), overlaps(...), and/or/not)", _col(node)
        )

    def number(self, node: ast.AST) -> NumExpr:
        if isinstance(node, ast.Constant):
            if isinstance(node.value, bool) or not isinstance(node.value, (int, float)):
                raise ViewError(f"expected a number, got {node.value!r}", _col(node))
            try:
                value = float(node.value)
            except OverflowError:
                raise ViewError(f"the number {str(node.value)[:20]}... is too large", _col(node)) from None
            if not math.isfinite(value):  # 1e999 reads as inf
                raise ViewError("a number in a view must be finite (1e999 is too large for a double)", _col(node))
            return Num(value)
        if isinstance(node, ast.Attribute):
            owner, is_region = self.entity_or_region(node.value, allow_region=True)
            if is_region:
                if node.attr not in REGION_ATTRIBUTES:
                    raise ViewError(
                        f"unknown attribute {node.attr!r} of region {owner!r} (known: {', '.join(REGION_ATTRIBUTES)})",
                        _col(node) + len(owner) + 1,
                    )
            else:
                etype = self.board.entities[owner]
                if node.attr not in etype.attributes:
                    raise ViewError(
                        f"unknown attribute {node.attr!r} of {etype.name} {owner!r}"
                        f" (known: {', '.join(etype.attributes)})",
                        _col(node) + len(owner) + 1,
                    )
            return Attr(owner, node.attr, is_region)
        if isinstance(node, ast.UnaryOp) and isinstance(node.op, (ast.USub, ast.UAdd)):
            arg = self.number(node.operand)
            if isinstance(node.op, ast.UAdd):
                return arg
            return Num(-arg.value) if isinstance(arg, Num) else Neg(arg)
        if isinstance(node, ast.BinOp) and type(node.op) in _BIN:
            return BinOp(_BIN[type(node.op)], self.number(node.left), self.number(node.right))
        if isinstance(node, ast.Call) and isinstance(node.func, ast.Name):
            name = node.func.id
            if name not in _NUM_FUNCS:
                allowed = ", ".join(list(_NUM_FUNCS) + list(_GEO_FUNCS))
                raise ViewError(f"unknown function {name!r} (allowed: {allowed})", _col(node))
            lo, hi = _NUM_FUNCS[name]
            if node.keywords or len(node.args) < lo or (hi is not None and len(node.args) > hi):
                raise ViewError(f"wrong number of arguments to {name}()", _col(node))
            if name == "distance":
                a, _ = self.entity_or_region(node.args[0], allow_region=False)
                b, b_region = self.entity_or_region(node.args[1], allow_region=True)
                return Func(name, (Attr(a, "", False), Attr(b, "", b_region)))
            return Func(name, tuple(self.number(a) for a in node.args))
        if isinstance(node, ast.Name):
            if node.id in self.board.entities or node.id in self.board.regions:
                raise ViewError(f"{node.id!r} needs an attribute, such as {node.id}.x", _col(node))
            raise ViewError(f"unknown name {node.id!r}{self._known()}", _col(node))
        raise ViewError(f"{type(node).__name__} is not allowed in a view", _col(node))


def parse_view(text: str, board: BulletinBoard) -> View:
    """Parse and validate a view against a bulletin board; raises :class:`ViewError`."""
    if not isinstance(text, str) or not text.strip():
        raise ViewError("a view must be a non-empty string")
    if len(text) > MAX_VIEW_CHARS:
        raise ViewError(f"the view has {len(text):,} characters, more than the limit of {MAX_VIEW_CHARS:,}")
    body = text.strip()
    lead = len(text) - len(text.lstrip())  # columns count in the text as written
    try:
        tree = ast.parse(body, mode="eval")
    except SyntaxError as exc:
        col = exc.offset or None  # Python reports offset 0 for an unexpected end of input
        if col is None and "\n" not in body:
            col = len(body) + 1
        raise ViewError(f"syntax error: {exc.msg}", None if col is None else col + lead) from None
    except (RecursionError, MemoryError):  # Python's own parser gave up on the nesting
        raise ViewError(f"the view is nested too deeply to parse (at most {MAX_VIEW_DEPTH} levels)") from None
    except ValueError as exc:  # e.g. null bytes
        raise ViewError(f"cannot parse the view: {exc}") from None
    deep = _too_deep(tree.body, MAX_VIEW_DEPTH)
    if deep is not None:
        raise ViewError(f"the view is nested more than {MAX_VIEW_DEPTH} levels deep", _col(deep) + lead)
    try:
        expr = _Parser(board).boolean(tree.body)
    except ViewError as exc:
        if exc.col is not None and lead:
            raise ViewError(exc.message, exc.col + lead) from None
        raise
    except RecursionError:
        raise ViewError("the view is nested too deeply") from None
    return View(text, expr, board)


def _too_deep(root: ast.AST, limit: int) -> ast.AST | None:
    """The first node deeper than ``limit`` (iterative, linear), or None."""
    stack = [(root, 1)]
    while stack:
        node, depth = stack.pop()
        if depth > limit:
            return node
        if isinstance(node, ast.BoolOp):
            kids: Sequence[ast.AST] = node.values
        elif isinstance(node, ast.BinOp):
            kids = (node.left, node.right)
        elif isinstance(node, ast.UnaryOp):
            kids = (node.operand,)
        elif isinstance(node, ast.Compare):
            kids = [node.left, *node.comparators]
        elif isinstance(node, ast.Call):
            kids = node.args
        elif isinstance(node, ast.Attribute):
            kids = (node.value,)
        else:  # a leaf, or a construct the parser refuses before looking inside
            continue
        depth += 1
        stack.extend((k, depth) for k in kids)
    return None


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
    :mod:`tsc_core.explain` (units and values of an atom) both read the tree through it.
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
