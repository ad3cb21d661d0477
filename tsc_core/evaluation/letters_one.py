"""One world's atoms, views and letters as one flat pass on Python floats (the ``B = 1`` letters path).

Owns :class:`OneWorld`, built by :class:`tsc_core.evaluation.letters.Letters` as its ``one`` (the lean step,
:mod:`scenarios.lean`, calls it). At ``B = 1`` every numpy call of the batched
:meth:`~tsc_core.evaluation.letters.Letters.evaluate` costs about a microsecond for two or three numbers, and
the view tree as closures costs a Python call per node. Here, compiled once per chart set:

- the linear sides of the comparison atoms are coefficient tuples over the flat state list, each
  distinct side computed once, with the batched path's padded terms and its order of operations
  (``((x0 * c0 + x1 * c1) + ...) + const``), so margins and values are equal bit for bit; a side
  without a non-zero coefficient whose constant is not ``-0.0`` is that constant, kept;
- geometric atoms against axis-aligned boxes use the scalar kernel of
  :mod:`tsc_core.evaluation.scalar_geometry` (``box_margins``) inline, one slot per atom in column order
  (margins within rounding of 0 are redone by the numpy function, as the batched path redoes
  them); known margins (the blocked areas the caller computed) are read; other geometric groups
  call their numpy function once;
- the non-linear comparisons (the RSS distances of the safe-distance charts) are one register
  program: each distinct subexpression ``(op, operand, operand)`` is one instruction, computed once,
  with the Evaluator's operations in its order. A division by zero or a non-finite register makes
  the step evaluate those atoms with the numpy closures instead (numpy gives inf / nan there, and
  ``min`` / ``max`` differ from numpy on nan);
- where every atom is such a comparison or a box atom (:attr:`OneWorld.derive`), the caller may
  take the margins alone (:meth:`OneWorld.margins`) and, where they are finite, the values from
  them in one numpy call (:meth:`OneWorld.values_into`: ``a < b`` is ``b - a > 0`` exactly for
  finite sides, a box atom is "margin > 0");
- views and letters are a function of the atom values only: they are looked up in a memo keyed by
  the tuple of atom values (or the bytes of the values array), filled on a miss by the batched
  :meth:`Letters.views_letters` (so they cannot differ from it), and emptied when it reaches
  :attr:`OneWorld.MEMO_MAX` entries.

Nothing is generated as source text and nothing is passed to eval: the program is tuples of
indices and operator functions. numpy and tsc_core only.
"""

from __future__ import annotations

import math
import operator
from collections import Counter
from collections.abc import Mapping
from typing import Any

import numpy as np

from ..syntax.view_syntax import Attr as _Attr
from ..syntax.view_syntax import BinOp, Func, Neg, Num
from .geometry import _REFINE_REL
from .scalar_geometry import mn, mx

__all__ = ["Fallbacks", "OneWorld", "register_program"]


class Fallbacks(Counter):
    """How often a ``B = 1`` scalar mirror handed work to the batched numpy code, by reason.

    A plain :class:`collections.Counter` (``fallbacks["sample"]``, ``fallbacks.total()``, 0 for a
    reason never seen) with :meth:`reset`. The results are the same either way (the mirror falls
    back exactly where its floats could differ from numpy's); a count that grows on ordinary
    episodes is a silent slowdown, which ``tests/test_fallbacks.py`` turns into a failure (the
    :attr:`PATH` reasons must stay 0, the :attr:`REFINE` ones rare). Every
    scenario core has one (``ScenarioCore.fallbacks``, one per core, never shared); the reasons:

    ==================  ==========================================================================
    reason              counted once each time ...
    ==================  ==========================================================================
    ``dynamics``        a decision's simulation steps (some of them) run on the batched step: a
                        non-finite or huge state or action, or a zero wheelbase
    ``sample``          a sample is evaluated by the batched code (a huge or non-finite state, a
                        degenerate footprint)
    ``collision``       a sample's collision candidates are decided by the numpy test (a margin
                        within rounding of 0)
    ``blocked``         a blocked-area margin is redone by its numpy function (within rounding of 0)
    ``box``             a box atom's margin is redone by its numpy function (within rounding of 0)
    ``program``         the non-linear comparisons run on their numpy closures (a division by
                        zero or a non-finite register in the register program)
    ``driver``          a scripted driver is called through the batched ``act_batch`` (a driver
                        without a single-world path, or whose ``act_one`` declined)
    ==================  ==========================================================================
    """

    #: a stage the mirror gave up on: on ordinary inputs these stay 0
    PATH = ("dynamics", "sample", "program", "driver")
    #: one margin within rounding of 0 redone exactly (the batched path redoes it the same way)
    REFINE = ("collision", "blocked", "box")

    def reset(self) -> None:
        """Set every count back to 0."""
        self.clear()

    def path(self) -> int:
        """How many stages the mirror gave up on (the :attr:`PATH` reasons)."""
        return sum(self[k] for k in self.PATH)


def _neg(a: float, _b: float) -> float:
    return -a


def _abs(a: float, _b: float) -> float:
    return abs(a)


_BINARY = {"+": operator.add, "-": operator.sub, "*": operator.mul, "/": operator.truediv}


class _Program:
    """Instructions ``(fn, a, b)`` over symbolic operands: ``("f", column)`` of the flat state,
    ``("c", k)`` a constant, ``("r", k)`` the result of instruction ``k``; each distinct
    instruction once (the same operation on the same operands gives the same float)."""

    def __init__(self) -> None:
        self.consts: list[float] = []
        self._const_of: dict = {}
        self.code: list[tuple] = []
        self._cse: dict = {}

    def const(self, v: float) -> tuple[str, int]:
        key = np.float64(v).tobytes()  # by the bits: 0.0 and -0.0 are different constants
        if key not in self._const_of:
            self._const_of[key] = len(self.consts)
            self.consts.append(float(v))
        return ("c", self._const_of[key])

    def emit(self, fn, a, b) -> tuple[str, int]:
        key = (fn, a, b)
        if key not in self._cse:
            self._cse[key] = ("r", len(self.code))
            self.code.append(key)
        return self._cse[key]


def _compile_num(expr: Any, board, col_of, prog: _Program, fields):
    """An operand for a numeric expression (the operations of
    :func:`tsc_core.evaluation.letters.num_closure_scalar`, in its order), or None if unsupported."""
    if isinstance(expr, Num):
        return prog.const(expr.value)
    if isinstance(expr, _Attr):
        if expr.is_region:
            return prog.const(board.regions[expr.owner].attribute(expr.attr))
        if expr.attr not in fields:
            return None
        return ("f", col_of(expr.owner, expr.attr))
    if isinstance(expr, Neg):
        a = _compile_num(expr.arg, board, col_of, prog, fields)
        return None if a is None else prog.emit(_neg, a, a)
    if isinstance(expr, BinOp):
        a = _compile_num(expr.left, board, col_of, prog, fields)
        b = _compile_num(expr.right, board, col_of, prog, fields)
        if a is None or b is None:
            return None
        return prog.emit(_BINARY[expr.op], a, b)
    if isinstance(expr, Func) and expr.name in ("abs", "min", "max"):
        args = [_compile_num(a, board, col_of, prog, fields) for a in expr.args]
        if any(a is None for a in args):
            return None
        if expr.name == "abs":
            return prog.emit(_abs, args[0], args[0])
        pick = mn if expr.name == "min" else mx
        out = args[0]
        for a in args[1:]:
            out = prog.emit(pick, out, a)
        return out
    return None


def register_program(atoms, n_inputs: int, col_of, fields) -> tuple[list[float], list[tuple], list[tuple]]:
    """Compile comparison atoms ``(column, Compare, board)`` into one register program.

    Returns ``(consts, code, outs)``: the registers are the ``n_inputs`` flat state values, then
    ``consts``, then one per instruction ``(fn, a, b)`` of ``code``, in order; ``outs`` lists per
    compiled atom ``(column, op, left register, right register)``. ``col_of(owner, attr)``: the
    flat column of a state attribute; ``fields``: the state attributes (others are unsupported).
    Atoms with a part outside the supported operations are left out (the caller evaluates them
    another way).
    """
    prog = _Program()
    pending = []
    for j, a, board in atoms:
        left = _compile_num(a.left, board, col_of, prog, fields)
        right = _compile_num(a.right, board, col_of, prog, fields)
        if left is not None and right is not None:
            pending.append((j, a.op, left, right))
    base = n_inputs + len(prog.consts)

    def reg(o: tuple[str, int]) -> int:
        kind, k = o
        return k if kind == "f" else (n_inputs + k if kind == "c" else base + k)

    code = [(fn, reg(a), reg(b)) for fn, a, b in prog.code]
    outs = [(j, op, reg(lo), reg(hi)) for j, op, lo, hi in pending]
    return prog.consts, code, outs


class OneWorld:
    """The atoms, views and letters of one :class:`~tsc_core.evaluation.letters.Letters` for a single world."""

    #: views-and-letters memo entries kept at most (distinct atom valuations met)
    MEMO_MAX = 1 << 14

    def __init__(self, lt: Any, slow_atoms: list[tuple[int, Any, Any]], n_flat: int, col_of, fields) -> None:
        self.lt = lt
        n_atoms = len(lt.atoms)
        nc = lt.n_cmp
        # linear sides: distinct (columns, coefficients, constant) with the batched padding
        K = lt._side_idx.shape[1]
        sides, pos = [], {}
        side_pos = []
        for s in range(lt._side_idx.shape[0] if nc else 0):
            key = (tuple(lt._side_idx[s].tolist()), tuple(np.float64(c).tobytes() for c in lt._side_coef[s]),
                   np.float64(lt._side_const[s]).tobytes())
            if key not in pos:
                pos[key] = len(sides)
                sides.append((*(x for t in zip(lt._side_idx[s].tolist(), lt._side_coef[s].tolist()) for x in t),
                              float(lt._side_const[s])))
            side_pos.append(pos[key])
        # constant sides (every coefficient zero, the constant finite and not -0.0): for a finite
        # state their terms are zeros, and ((+-0 + +-0) + c) is c (c != 0) or +0.0 (c = +0.0),
        # i.e. c: computed once, kept after the others (the pairs index the list s + consts)
        const = [i for i, t in enumerate(sides) if not any(t[1:-1:2]) and math.isfinite(t[-1])
                 and math.copysign(1.0, t[-1]) > 0.0]
        rest = [i for i in range(len(sides)) if i not in const]
        new_pos = {old: k for k, old in enumerate(rest + const)}
        side_pos = [new_pos[p] for p in side_pos]
        self._const_sides = [sides[i][-1] for i in const]
        sides = [sides[i] for i in rest]
        self._K = K
        self._sides = sides
        strict = lt._strict.tolist()
        self._pairs = [(side_pos[k], side_pos[nc + k]) for k in range(nc)]
        self._strict = strict
        self._strict_mode = 1 if all(strict) else (0 if not any(strict) else -1)
        self._triples = [(lo, h, st) for (lo, h), st in zip(self._pairs, strict)]  # (no zip per step)
        # geometric atoms, one slot each in column order: (group, entity, position in the group, box
        # constants or None, refinement threshold); per group (numpy fn, target, is_region, entity
        # array, known key, has a box)
        self._groups = []
        slots = []
        for g, (box, fn, tgt, is_region, ents, ent_list, key) in enumerate(lt._geo_one):
            self._groups.append((fn, tgt, is_region, ents, key, box is not None))
            thr = None if box is None else _REFINE_REL * (1.0 + box[8])
            cols = lt._geo[g][4].tolist()
            slots += [(col, g, e, k, box, thr) for k, (col, e) in enumerate(zip(cols, ent_list))]
        slots.sort()
        self._slots = [t[1:] for t in slots]
        self._group_keys = [grp[4] for grp in self._groups]
        self._all_box = all(grp[5] for grp in self._groups)
        geo_cols = [t[0] for t in slots]
        # the compiled non-linear comparisons as one register program (numpy closures as fallback)
        self._np_slow = list(lt._compiled_slow)
        self._consts, self._code, self._outs = register_program(slow_atoms, n_flat, col_of, fields)
        self._out_code = [(a, b, op in ("<", "<="), op in ("<", ">")) for _j, op, a, b in self._outs]
        done = {j for j, *_ in self._outs}
        self._np_only = [t for t in self._np_slow if t[0] not in done]
        self._np_compiled = [t for t in self._np_slow if t[0] in done]  # the program's fallback
        self._evaluator_cols = [j for j, *_ in lt._slow]
        # program order of the atoms -> atom order (None: already in order)
        order = list(range(nc)) + geo_cols + [j for j, *_ in self._outs]
        order += [j for j, *_ in self._np_only] + self._evaluator_cols
        assert sorted(order) == list(range(n_atoms)), "every atom is evaluated exactly once"
        inv = [0] * n_atoms
        for p, j in enumerate(order):
            inv[j] = p
        self._perm = None if inv == list(range(n_atoms)) else inv
        self._memo: dict = {}
        self._scratch = (np.zeros((1, n_atoms)), np.zeros((1, n_atoms), dtype=bool))
        # values from margins (:meth:`margins`, :meth:`values_into`): every atom a comparison whose
        # value is "margin > 0" (strict) or "margin >= 0", the margin being the exact difference
        # of its two sides (linear, register program) or a box margin (value: margin > 0)
        strict_of = strict + [True] * len(geo_cols) + [st for _a, _b, _less, st in self._out_code]
        self.derive = bool(self._all_box and not self._np_only and not self._evaluator_cols)
        strict_of = [strict_of[p] for p in inv] if self.derive else []
        self._derive_mode = 1 if all(strict_of) else (0 if not any(strict_of) else -1)
        ns = [j for j, st in enumerate(strict_of) if not st]
        self._ns_idx = ns
        self._ns_get = operator.itemgetter(*ns) if len(ns) > 1 else (lambda M, j=ns[0]: (M[j],)) if ns else None

    def _side_values(self, f: list) -> list[float]:
        """The distinct linear sides' values: the non-constant ones, then the constants."""
        K = self._K
        if K == 2:
            return [f[a] * b + f[c] * d + e for a, b, c, d, e in self._sides] + self._const_sides
        if K == 1:
            return [f[a] * b + e for a, b, e in self._sides] + self._const_sides
        if K == 3:
            return [f[a] * b + f[c] * d + f[g] * h + e for a, b, c, d, g, h, e in self._sides] + self._const_sides
        out = []
        for t in self._sides:
            s = f[t[0]] * t[1]
            for k in range(2, 2 * K, 2):
                s += f[t[k]] * t[k + 1]
            out.append(s + t[-1])
        return out + self._const_sides

    def atoms(self, flat: np.ndarray, f: list, ext: list, axes: list, corners,
              known: Mapping, tally: Fallbacks | None = None) -> tuple[list[float], list[bool]]:
        """Margins and values of all atoms (atom order, Python lists) of the flat state ``flat``
        ``(1, 7 N)`` (``f`` as a list), the footprints' extents ``ext`` and axes ``axes`` (None
        where not made), ``corners()`` the ``(1, N, 4, 2)`` corners on demand and ``known`` the
        caller's (values, margins) of some geometric groups. ``tally``: the caller's
        :class:`Fallbacks`, counting the numpy redos (``box``, ``program``)."""
        s = self._side_values(f)
        pairs = self._pairs
        M = [s[h] - s[lo] for lo, h in pairs]
        mode = self._strict_mode
        if mode == 1:
            V = [s[lo] < s[h] for lo, h in pairs]
        elif mode == 0:
            V = [s[lo] <= s[h] for lo, h in pairs]
        else:
            V = [s[lo] < s[h] if st else s[lo] <= s[h] for lo, h, st in self._triples]
        if self._slots:
            if known:
                ks = list(map(known.get, self._group_keys))
                ks_any = ks.count(None) < len(ks)
            else:
                ks_any = False
            if not self._all_box:  # groups without a scalar form: their numpy function, once
                res = []
                for g, (fn, tgt, is_region, ents, _key, is_box) in enumerate(self._groups):
                    if is_box or (ks_any and ks[g] is not None):
                        res.append(None)
                        continue
                    c = corners()
                    val, marg = fn(c[:, ents], tgt if is_region else c[:, tgt, None])
                    res.append((val[0].tolist(), marg[0].tolist()))
            else:
                res = None
            start = len(M)
            self._slot_margins(M, ext, axes, corners, ks if ks_any else None, res, tally)
            for (g, e, pos, box, _thr), m in zip(self._slots, M[start:]):
                if ks_any and ks[g] is not None:
                    V.append(ks[g][0][e])
                elif box is None:
                    V.append(res[g][0][pos])
                else:
                    V.append(m > 0.0)
        if self._outs:
            ok = True
            r = f + self._consts
            try:
                for fn, a, b in self._code:
                    r.append(fn(r[a], r[b]))
            except ZeroDivisionError:
                ok = False
            if ok:
                t = sum(r)
                ok = t - t == 0.0  # every register finite (nan and inf make it nan)
            if ok:
                for a, b, less, strict in self._out_code:
                    left, right = r[a], r[b]
                    if less:
                        M.append(right - left)
                        V.append(left < right if strict else left <= right)
                    else:
                        M.append(left - right)
                        V.append(left > right if strict else left >= right)
            else:
                if tally is not None:
                    tally["program"] += 1
                self._numpy_atoms(flat, self._np_compiled, M, V)
        if self._np_only:
            self._numpy_atoms(flat, self._np_only, M, V)
        if self._evaluator_cols:
            margins, values = self._scratch
            self.lt.eval_slow(flat, margins, values)
            cols = self._evaluator_cols
            M += margins[0, cols].tolist()
            V += values[0, cols].tolist()
        perm = self._perm
        if perm is not None:
            M = [M[p] for p in perm]
            V = [V[p] for p in perm]
        return M, V

    def _slot_margins(self, M: list, ext: list, axes: list, corners, ks: list | None, res: list | None,
                      tally: Fallbacks | None = None) -> None:
        """Append the geometric atoms' margins to ``M``, one per slot in column order: a known
        group's (``ks[g]``: the caller's (values, margins), ``ks`` None where none is known), a
        group without a box form from its numpy result ``res[g]``, a box atom by the scalar kernel
        (:func:`tsc_core.evaluation.scalar_geometry.box_margins`, inline: no call per slot on the hot path; within rounding of 0 the exact
        margin, as ``geometry._refine``). One call per sample, shared by :meth:`atoms` and
        :meth:`margins`."""
        for g, e, pos, box, thr in self._slots:
            if ks is not None and ks[g] is not None:
                M.append(ks[g][1][e])
                continue
            if box is None:
                M.append(res[g][1][pos])
                continue
            x_min, x_max, y_min, y_max, bx, by, hx, hy, _ = box
            lo, hi, ylo, yhi = ext[e]
            a, b = hi - x_min, x_max - lo
            m = a if a < b else b
            b = yhi - y_min
            m = m if m < b else b
            b = y_max - ylo
            m = m if m < b else b
            mx_, my_, u0x, u0y, u1x, u1y, h0, h1, a0x, a0y, a1x, a1y = axes[e]
            dx, dy = mx_ - bx, my_ - by
            b = h0 + hx * a0x + hy * a0y - abs(dx * u0x + dy * u0y)
            m = m if m < b else b
            b = h1 + hx * a1x + hy * a1y - abs(dx * u1x + dy * u1y)
            m = m if m < b else b
            if not abs(m) >= thr:
                if tally is not None:
                    tally["box"] += 1
                m = float(self._groups[g][0](corners()[:, [e]])[1][0, 0])
            M.append(m)

    def margins(self, flat: np.ndarray, f: list, ext: list, axes: list, corners,
                known: Mapping, tally: Fallbacks | None = None) -> list[float] | None:
        """The margins of :meth:`atoms` alone, where :attr:`derive` holds; None where the register
        program cannot run (its numpy fallback gives the values too: call :meth:`atoms`).

        Where all of them are finite, :meth:`values_into` gives the values from them exactly: for
        finite ``a``, ``b`` the rounded ``b - a`` has the sign of the exact difference and is 0 only
        where ``a == b``, so ``a < b`` is ``b - a > 0`` and ``a <= b`` is ``b - a >= 0``; a box
        atom's value is its margin > 0. (Known groups: the caller's margins and values agree so:
        the box margins of its blocked areas.)"""
        s = self._side_values(f)
        M = [s[h] - s[lo] for lo, h in self._pairs]
        if self._slots:
            if known:
                ks = list(map(known.get, self._group_keys))
                ks_any = ks.count(None) < len(ks)
            else:
                ks_any = False
            self._slot_margins(M, ext, axes, corners, ks if ks_any else None, None, tally)
        if self._outs:
            r = f + self._consts
            try:
                for fn, a, b in self._code:
                    r.append(fn(r[a], r[b]))
            except ZeroDivisionError:
                return None
            t = sum(r)
            if not t - t == 0.0:  # a register not finite (nan and inf make it nan)
                return None
            for a, b, less, _strict in self._out_code:
                M.append(r[b] - r[a] if less else r[a] - r[b])
        perm = self._perm
        if perm is not None:
            M = [M[p] for p in perm]
        return M

    def values_into(self, margins: np.ndarray, out: np.ndarray, M: list[float]) -> None:
        """The atom values ``out`` ``(1, n_atoms)`` from finite :meth:`margins`, as the array
        ``margins`` ``(1, n_atoms)`` and the list ``M`` (see there): ``margin > 0`` for strict
        comparisons and box atoms, ``margin >= 0`` for the others (which differs from ``> 0``
        only at a margin of +-0: those few are set true)."""
        if self._derive_mode == 0:
            np.greater_equal(margins, 0.0, out=out)
            return
        np.greater(margins, 0.0, out=out)
        if self._derive_mode == -1 and 0.0 in self._ns_get(M):  # (== : -0.0 too)
            for j in self._ns_idx:
                if M[j] == 0.0:
                    out[0, j] = True

    def letters_of(self, values: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """:meth:`letters` of the atom values ``values`` ``(1, n_atoms)`` (a bool array; the memo
        keyed by its bytes)."""
        key = values.tobytes()
        hit = self._memo.get(key)
        if hit is None:
            if len(self._memo) >= self.MEMO_MAX:
                self._memo.clear()
            hit = self._memo[key] = self.lt.views_letters(values.copy())
        return hit[0].copy(), hit[1].copy()

    def letters(self, V: list[bool]) -> tuple[np.ndarray, np.ndarray]:
        """View values ``(1, n_views)`` and letters ``(1, C)`` (new arrays) from the atom values,
        as :meth:`tsc_core.evaluation.letters.Letters.views_letters` gives them (a memo of its results)."""
        key = tuple(V)
        hit = self._memo.get(key)
        if hit is None:
            if len(self._memo) >= self.MEMO_MAX:
                self._memo.clear()
            hit = self._memo[key] = self.lt.views_letters(np.array([V], dtype=bool))
        return hit[0].copy(), hit[1].copy()

    def _numpy_atoms(self, flat: np.ndarray, items: list, M: list, V: list) -> None:
        """Compiled comparisons through their numpy closures (the batched path's operations)."""
        m, v = self._scratch
        with np.errstate(divide="ignore", invalid="ignore"):
            for j, op, fl, fr in items:
                self.lt._put_compare(j, op, fl(flat), fr(flat), m, v)
        for j, *_ in items:
            M.append(float(m[0, j]))
            V.append(bool(v[0, j]))
