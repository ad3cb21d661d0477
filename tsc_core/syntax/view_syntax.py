"""The syntax of a spatial view: its text parsed into a frozen expression tree, whitelisted.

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

Every node is checked against the grammar and the bulletin board (entities, regions, attributes)
before the tree is built; a refusal is a :class:`ViewError` with its column in the text. The
limits :data:`MAX_VIEW_CHARS` and :data:`MAX_VIEW_DEPTH` keep parsing linear. :mod:`tsc_core.syntax.views`
binds a tree to its board (:class:`tsc_core.syntax.views.View`) and evaluates it.
"""

from __future__ import annotations

import ast
import math
from collections.abc import Sequence
from dataclasses import dataclass

from .world import REGION_ATTRIBUTES, BulletinBoard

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


def literals(expr: BoolExpr, sign: int = 1) -> list[tuple[Atom, int]] | None:
    """The literals ``(atom, sign)`` of a view that is a conjunction of literals, split through
    ``and`` (and through ``or`` under a ``not``); ``sign`` -1: the atom appears negated. None where
    the view is not such a conjunction. The falsifier's per-atom objective
    (:mod:`bench.falsify.objective`) and the ``:adversary`` reward (:mod:`scenarios.reward_adversary`)
    both split a node's view with it."""
    if isinstance(expr, (Compare, Geo)):
        return [(expr, sign)]
    if isinstance(expr, BoolConst):
        return []
    if isinstance(expr, Not):
        return literals(expr.arg, -sign)
    if (isinstance(expr, And) and sign > 0) or (isinstance(expr, Or) and sign < 0):
        out: list[tuple[Atom, int]] = []
        for a in expr.args:
            sub = literals(a, sign)
            if sub is None:
                return None
            out += sub
        return out
    return None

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


def parse_expr(text: str, board: BulletinBoard) -> BoolExpr:
    """The expression tree of a view's text, validated against a bulletin board; raises
    :class:`ViewError` (with the column in ``text`` where it can tell). :func:`tsc_core.syntax.views.parse_view`
    binds it to the board as a :class:`tsc_core.syntax.views.View`."""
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
    return expr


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
