"""View-to-letter compiler: atoms, views and letters of several charts over one state buffer, vectorized.

Owns the fast letters path of the online monitors. ``CompiledChart.letters`` walks each view's
expression tree per call (about 75 us per step for the overtaking chart at ``B = 1``). A
:class:`Letters` instead compiles every comparison atom into two linear forms over a state
buffer ``(B, 7, N)`` (fields :data:`STATE_FIELDS` of ``N`` entities, flattened to ``(B, 7N)``),
every geometric atom into one vectorized call per (predicate, region), non-linear comparisons of
state columns into closures with the Evaluator's operations in its order, and every view into a
truth table over its atoms; all letters of all charts then cost a handful of numpy calls
(:class:`BitProduct` packs bools and gathers per-byte weighted sums). Values agree with the
reference evaluator (:class:`tsc_core.syntax.views.Evaluator`; exactly for the atom forms used by the
shipped charts; in general up to rounding of re-associated sums within an ulp of an atom's
boundary); the tests compare them. A single world (``B = 1``) takes :attr:`Letters.one`
(:class:`tsc_core.evaluation.letters_one.OneWorld`): the same results in one flat pass on Python floats.

Helpers: :func:`linear_terms` (a numeric expression as linear terms over buffer columns),
:func:`region_consts`, :func:`truth` (a view's truth under atom values), :func:`num_closure` (a
numeric expression as a closure of numpy operations).
numpy/shapely and tsc_core only.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from ..semantics.compiled import CompiledChart
from ..syntax.linform import linear_terms  # the one linear-form walk (shared with the drawing)
from ..syntax.view_syntax import And, BinOp, BoolConst, Compare, Func, Geo, Neg, Not, Num, Or
from ..syntax.view_syntax import Attr as _Attr
from ..syntax.views import Evaluator
from .geometry import (
    axis_aligned_box,
    box_overlap_margin,
    inside_margin,
    overlap_margin,
    rect_overlap_margin,
)
from .letters_one import OneWorld
from .scalar_geometry import box_consts

__all__ = ["FIELD_INDEX", "STATE_FIELDS", "BitProduct", "BoxOverlap", "Letters", "linear_terms", "num_closure",
           "region_consts", "truth"]

#: Per-entity fields of the state buffer ``(B, 7, N)``, in row order.
STATE_FIELDS = ("x", "y", "heading", "v", "length", "width", "wheelbase")
FIELD_INDEX = {f: i for i, f in enumerate(STATE_FIELDS)}


def region_consts(expr: Any, board) -> Any:
    """Replace region attributes by numbers (they are static)."""
    if isinstance(expr, _Attr) and expr.is_region:
        return Num(board.regions[expr.owner].attribute(expr.attr))
    if isinstance(expr, Neg):
        return Neg(region_consts(expr.arg, board))
    if isinstance(expr, BinOp):
        return BinOp(expr.op, region_consts(expr.left, board), region_consts(expr.right, board))
    return expr


def truth(expr: Any, value: Mapping[Any, bool]) -> bool:
    if isinstance(expr, (Compare, Geo)):
        return value[expr]
    if isinstance(expr, BoolConst):
        return expr.value
    if isinstance(expr, Not):
        return not truth(expr.arg, value)
    if isinstance(expr, And):
        return all(truth(a, value) for a in expr.args)
    assert isinstance(expr, Or)
    return any(truth(a, value) for a in expr.args)


def truth_table(expr: Any, atoms: Sequence[Any]) -> np.ndarray:
    """``[truth(expr, atom p = bit p of bits) for bits in range(2 ** len(atoms))]`` as a bool array,
    evaluated once over all rows (numpy's not / and / or on the atoms' bit columns: the same
    booleans, without a dict and a tree walk per row)."""
    bits = np.arange(1 << len(atoms))
    cols = {a: (bits >> p & 1).astype(bool) for p, a in enumerate(atoms)}
    return np.array(_truth_rows(expr, cols, len(bits)), dtype=bool)


def _truth_rows(expr: Any, cols: Mapping[Any, np.ndarray], n: int) -> np.ndarray:
    if isinstance(expr, (Compare, Geo)):
        return cols[expr]
    if isinstance(expr, BoolConst):
        return np.full(n, bool(expr.value))
    if isinstance(expr, Not):
        return ~_truth_rows(expr.arg, cols, n)
    if isinstance(expr, And):
        out = np.ones(n, dtype=bool)
        for a in expr.args:
            out &= _truth_rows(a, cols, n)
        return out
    assert isinstance(expr, Or)
    out = np.zeros(n, dtype=bool)
    for a in expr.args:
        out |= _truth_rows(a, cols, n)
    return out


def num_closure(expr: Any, board, col_of):
    """``flat (B, 7N) -> value`` for a numeric expression of state columns, region attributes,
    constants, + - * /, abs, min, max (None for anything else); the Evaluator's operations."""
    if isinstance(expr, Num):
        v = expr.value
        return lambda flat: v
    if isinstance(expr, _Attr):
        if expr.is_region:
            v = board.regions[expr.owner].attribute(expr.attr)
            return lambda flat: v
        if expr.attr not in FIELD_INDEX:
            return None
        c = col_of(expr.owner, expr.attr)
        return lambda flat: flat[:, c]
    if isinstance(expr, Neg):
        f = num_closure(expr.arg, board, col_of)
        return None if f is None else (lambda flat: -f(flat))
    if isinstance(expr, BinOp):
        fa, fb = num_closure(expr.left, board, col_of), num_closure(expr.right, board, col_of)
        if fa is None or fb is None:
            return None
        op = {"+": np.add, "-": np.subtract, "*": np.multiply, "/": np.divide}[expr.op]

        return lambda flat: op(fa(flat), fb(flat))  # called under errstate(divide, invalid ignored)
    if isinstance(expr, Func) and expr.name in ("abs", "min", "max"):
        fs = [num_closure(a, board, col_of) for a in expr.args]
        if any(f is None for f in fs):
            return None
        if expr.name == "abs":
            return lambda flat: np.abs(fs[0](flat))
        red = np.minimum if expr.name == "min" else np.maximum

        def reduce(flat):
            out = fs[0](flat)
            for f in fs[1:]:
                out = red(out, f(flat))
            return out

        return reduce
    return None


class Letters:
    """Vectorized atoms -> views -> letters of several charts over one state buffer ``(B, 7, N)``."""

    MAX_VIEW_ATOMS = 16

    def __init__(self, roles: Sequence[str], charts: Sequence[CompiledChart]) -> None:
        n = len(roles)
        ridx = {r: i for i, r in enumerate(roles)}

        def col_of(owner: str, attr: str) -> int:
            return FIELD_INDEX[attr] * n + ridx[owner]

        views: list = []  # unique view expressions
        view_key: dict = {}
        atoms: list = []  # unique atoms
        atom_board: dict = {}
        for c in charts:
            for v in c.views:
                if v.expr not in view_key:
                    view_key[v.expr] = len(views)
                    views.append(v)
                for a in v.atoms:
                    if a not in atom_board:
                        atom_board[a] = v.board
                        atoms.append(a)
        cmp_atoms, geo_atoms, slow_atoms, sides = [], [], [], []
        for a in atoms:
            if isinstance(a, Compare):
                board = atom_board[a]
                lo, hi = (a.left, a.right) if a.op in ("<", "<=") else (a.right, a.left)
                flo = linear_terms(region_consts(lo, board), col_of)
                fhi = linear_terms(region_consts(hi, board), col_of)
                if flo is not None and fhi is not None and all(math.isfinite(f[1]) for f in (flo, fhi)):
                    cmp_atoms.append(a)
                    sides.append((flo, fhi, a.op in ("<", ">")))
                    continue
            if isinstance(a, Geo):
                geo_atoms.append(a)
            else:
                slow_atoms.append(a)
        self.atoms = tuple(cmp_atoms + geo_atoms + slow_atoms)
        self.atom_index = {a: i for i, a in enumerate(self.atoms)}
        self.n_cmp = len(cmp_atoms)
        # linear sides: (2 * n_cmp, K) column indices and coefficients, constants
        k_max = max([1] + [max(len(lo[0]), len(hi[0])) for lo, hi, _ in sides])
        forms = [lo for lo, _, _ in sides] + [hi for _, hi, _ in sides]
        self._side_idx = np.zeros((len(forms), k_max), dtype=np.intp)
        self._side_coef = np.zeros((len(forms), k_max))
        self._side_const = np.array([f[1] for f in forms], dtype=float)
        for s, (terms, _) in enumerate(forms):
            for k, (c, coef) in enumerate(terms):
                self._side_idx[s, k], self._side_coef[s, k] = c, coef
        self._strict = np.array([st for _, _, st in sides], dtype=bool)
        self.linear_form = {}  # atom -> (dense margin coefficients over the buffer, constant)
        for a, (lo, hi, _) in zip(cmp_atoms, sides):
            w = np.zeros(7 * n)
            for c, k in hi[0]:
                w[c] += k
            for c, k in lo[0]:
                w[c] -= k
            self.linear_form[a] = (w, hi[1] - lo[1])
        # geometric atoms grouped by (predicate, target)
        groups: dict = {}
        for a in geo_atoms:
            groups.setdefault((a.pred, a.target, a.target_is_region), []).append(a)
        self._geo = []
        for (pred, target, is_region), members in groups.items():
            board = atom_board[members[0]]
            tgt = board.regions[target].vertices if is_region else ridx[target]
            box = axis_aligned_box(tgt) if is_region else None
            if pred == "inside":
                fn = inside_margin
            elif box is not None:
                fn = BoxOverlap(box)
            else:
                fn = overlap_margin if is_region else rect_overlap_margin  # footprints are rectangles
            cols = np.array([self.atom_index[a] for a in members])
            ents = np.array([ridx[a.entity] for a in members])
            self._geo.append((fn, tgt, is_region, ents, cols, (pred, target) if is_region else None))
        self._slow = [(self.atom_index[a], a, atom_board[a]) for a in slow_atoms]
        # the B = 1 path: box groups in scalar form, the rest through their numpy function
        self._geo_one = []
        for fn, tgt, is_region, ents, _cols, key in self._geo:
            box = box_consts(fn.box) if isinstance(fn, BoxOverlap) else None
            self._geo_one.append((box, fn, tgt, is_region, ents, ents.tolist(), key))
        self._geo_cols = np.array([c for g in self._geo for c in g[4]], dtype=np.intp)
        # non-linear comparisons (products, quotients, abs/min/max of state columns, e.g. the RSS
        # distance of the safe-distance charts) compiled into closures over the flat buffer: the
        # same numpy operations in the same order as the Evaluator, without its per-call tree walk
        self._compiled_slow = []
        for j, a, board in self._slow:
            if isinstance(a, Compare):
                fl, fr = num_closure(a.left, board, col_of), num_closure(a.right, board, col_of)
                if fl is not None and fr is not None:
                    self._compiled_slow.append((j, a.op, fl, fr))
        done = {j for j, *_ in self._compiled_slow}
        self._slow = [t for t in self._slow if t[0] not in done]
        # the slow atoms read their signals from the buffer they are given (a masked reset passes a
        # subset of the worlds): signal name -> flat column
        self._sig_cols = [(f"{r}.{f}", FIELD_INDEX[f] * n + i) for i, r in enumerate(roles) for f in STATE_FIELDS]
        # views: truth tables over their atoms
        n_atoms = len(self.atoms)
        self.views = tuple(views)
        self._w = np.zeros((n_atoms, len(views)), dtype=np.int64)
        tables, offsets = [], []
        off = 0
        for j, v in enumerate(views):
            va = v.atoms
            if len(va) > self.MAX_VIEW_ATOMS:
                raise ValueError(f"view {v.text!r} has {len(va)} atoms; the table path supports {self.MAX_VIEW_ATOMS}")
            for pos, a in enumerate(va):
                self._w[self.atom_index[a], j] += 1 << pos
            tab = truth_table(v.expr, va)
            tables.append(tab)
            offsets.append(off)
            off += len(tab)
        self._table = np.concatenate(tables) if tables else np.zeros(1, dtype=bool)
        self._view_off = np.array(offsets, dtype=np.int64)
        self._view_idx = BitProduct(self._w, self._view_off)
        # charts: letter weights (n_views, n_charts)
        self.chart_views = []  # per chart: global view index of each bit
        self._lw = np.zeros((len(views), len(charts)), dtype=np.int64)
        for ci, c in enumerate(charts):
            idx = [view_key[v.expr] for v in c.views]
            self.chart_views.append(np.array(idx, dtype=np.intp))
            for bit, j in enumerate(idx):
                self._lw[j, ci] += 1 << bit
        self._letter_idx = BitProduct(self._lw, np.zeros(len(charts), dtype=np.int64))
        self._all_strict = bool(self._strict.all())
        # the B = 1 path: all of it as one flat pass on Python floats (tsc_core.evaluation.letters_one.OneWorld)
        compiled = {j for j, *_ in self._compiled_slow}
        self.one = OneWorld(self, [(j, a, atom_board[a]) for a in slow_atoms if (j := self.atom_index[a]) in compiled],
                             7 * n, col_of, FIELD_INDEX)

    def evaluate(
        self,
        flat: np.ndarray,
        corners: np.ndarray,
        signals: Mapping[str, np.ndarray],
        known=None,
        margins: np.ndarray | None = None,
        values: np.ndarray | None = None,
    ):
        """Atom margins and values ``(B, n_atoms)``, view values ``(B, n_views)``, letters ``(B, C)``.

        ``known``: ``{("overlaps", region): (value, margin)}`` of shape (B, N) already computed.
        ``margins`` / ``values``: optional output buffers ``(B, n_atoms)`` (float64 / bool).
        """
        B = flat.shape[0]
        n_atoms = len(self.atoms)
        if margins is None:
            margins = np.empty((B, n_atoms))
        if values is None:
            values = np.empty((B, n_atoms), dtype=bool)
        self.eval_cmp(flat, margins, values)
        for fn, tgt, is_region, ents, cols, key in self._geo:
            if known and key in known:
                val, marg = known[key][0][:, ents], known[key][1][:, ents]
            else:
                val, marg = fn(corners[:, ents], tgt if is_region else corners[:, tgt, None])
            values[:, cols] = val
            margins[:, cols] = marg
        if self._compiled_slow:
            with np.errstate(divide="ignore", invalid="ignore"):
                for j, op, fl, fr in self._compiled_slow:
                    self._put_compare(j, op, fl(flat), fr(flat), margins, values)
        self.eval_slow(flat, margins, values)
        view_values, letters = self.views_letters(values)
        return margins, values, view_values, letters

    @staticmethod
    def _put_compare(j: int, op: str, left, right, margins: np.ndarray, values: np.ndarray) -> None:
        if op in ("<", "<="):
            margins[:, j] = np.subtract(right, left)
            values[:, j] = np.less(left, right) if op == "<" else np.less_equal(left, right)
        else:
            margins[:, j] = np.subtract(left, right)
            values[:, j] = np.greater(left, right) if op == ">" else np.greater_equal(left, right)

    def eval_cmp(self, flat: np.ndarray, margins: np.ndarray, values: np.ndarray) -> None:
        """The linear comparison atoms (the first :attr:`n_cmp` columns) of ``flat`` ``(B, 7N)``."""
        nc = self.n_cmp
        if nc:
            g = flat[:, self._side_idx]  # (B, 2 n_cmp, K)
            side = g[:, :, 0] * self._side_coef[:, 0]
            for k in range(1, g.shape[2]):
                side += g[:, :, k] * self._side_coef[:, k]
            side += self._side_const
            lo, hi = side[:, :nc], side[:, nc:]
            np.subtract(hi, lo, out=margins[:, :nc])
            if self._all_strict:
                np.less(lo, hi, out=values[:, :nc])
            else:
                values[:, :nc] = np.where(self._strict, lo < hi, lo <= hi)

    def eval_slow(self, flat: np.ndarray, margins: np.ndarray, values: np.ndarray) -> None:
        """The atoms left to the Evaluator's tree walk (neither linear, geometric nor compiled)."""
        if self._slow:
            ev = None
            signals = {name: flat[:, col] for name, col in self._sig_cols}
            for j, atom, board in self._slow:
                ev = Evaluator(board, signals) if ev is None or ev.board is not board else ev
                val, marg = ev.atom(atom)
                values[:, j] = val
                margins[:, j] = marg

    def views_letters(self, values: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """View values ``(B, n_views)`` and letters ``(B, C)`` from atom values ``(B, n_atoms)``."""
        view_values = self._table[self._view_idx(values)]
        return view_values, self._letter_idx(view_values)

class BoxOverlap:
    """``overlaps(entity, box region)`` in closed form (:func:`tsc_core.evaluation.geometry.box_overlap_margin`)."""

    def __init__(self, box: tuple[float, float, float, float]) -> None:
        self.box = box

    def __call__(self, corners: np.ndarray, _target: Any = None) -> tuple[np.ndarray, np.ndarray]:
        return box_overlap_margin(corners, *self.box)


class BitProduct:
    """``bools (B, n) -> bools.astype(int64) @ W + off``, exactly, via packed bytes and per-byte tables.

    (An integer matmul costs ~1 ns per multiply-add and BLAS is not exact-friendly; a byte of 8
    bools indexes a precomputed row of its weighted sum, so the product is ceil(n / 8) row gathers.)
    """

    def __init__(self, w: np.ndarray, off: np.ndarray) -> None:
        n, m = w.shape
        self.n_bytes = nb = max(1, -(-n // 8))
        wp = np.zeros((nb * 8, m), dtype=np.int64)
        wp[:n] = w
        bits = (np.arange(256)[:, None] >> np.arange(8)) & 1  # (256, 8)
        tab = np.einsum("vb,qbm->qvm", bits, wp.reshape(nb, 8, m))  # (nb, 256, m)
        tab[0] += off
        dtype = np.int32 if np.abs(tab).sum(axis=0).max() < 2**31 else np.int64
        self.tab = np.ascontiguousarray(tab.reshape(nb * 256, m), dtype=dtype)
        self.byte_off = (256 * np.arange(nb)).astype(np.intp)
        self.n = n

    def __call__(self, values: np.ndarray) -> np.ndarray:
        if self.n == 0:
            return np.repeat(self.tab[:1], len(values), axis=0)
        packed = np.packbits(values, axis=1, bitorder="little")  # (B, n_bytes) uint8
        if self.n_bytes == 1:
            return self.tab[packed[:, 0]]
        rows = self.tab[packed + self.byte_off]  # (B, n_bytes, m)
        out = rows[:, 0]
        for q in range(1, self.n_bytes):
            out += rows[:, q]
        return out
