"""The single-world pieces of the reward engine: views as flat trees, tables as bound getters.

Owns what :meth:`scenarios.reward_terms.RewardTerms._levels_one` reads per step on Python floats:

- :func:`view_tree` turns a view's expression into a tree over positions in the atom lists, with
  nested conjunctions (disjunctions) of conjunctions (disjunctions) of atoms flattened into one
  conjunction (disjunction) of atoms. That is exact: ``np.minimum`` left to right picks the last of
  the equal smallest values (the second operand on ties, so ``+0.0`` / ``-0.0`` keep their order)
  and the first nan, and so does every grouping of the same operands in the same order; likewise
  ``np.maximum``, and ``and`` / ``or`` of bools. The zipper's views (``a and b and (c or d)`` style
  conjunctions of conjunctions) become one flat loop instead of a Python call per node.
- :class:`LazyViews` evaluates those trees only where a term reads them (a shaping term reads the
  margins of the views its state needs, a hold term the value of the latest node that holds, from
  the last one back), each view at most once per sample; a view's value and margin do not depend
  on which other views were evaluated, so the terms get the same floats.
- :func:`float_getter` / :func:`int_getter`: ``tab[k]`` of a table as a float / int, bound once
  (a list's ``__getitem__``; an on-demand table's ``at`` behind a memo of its Python scalars).

``tests/test_reward_levels_one.py`` compares the levels with the batched numpy code bit for bit on
seeded episodes and on generated margins (nan, -nan, inf, signed zeros, ties), and
``tests/test_reward_one.py`` the flat trees with the nested ones on generated expressions. numpy only.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from tsc_core.syntax.view_syntax import And, BoolConst, Not, Or

__all__ = ["LazyViews", "as_int_list", "as_list", "flatten", "float_getter", "int_getter", "view_one", "view_tree"]


def view_tree(expr: Any, pos: dict, flat: bool = True) -> tuple:
    """A view's expression as a tree over positions in the atom lists: ``(0, position)`` an atom,
    ``(1, value, margin)`` a constant, ``(2, child)`` a negation, ``(3, children)`` a conjunction,
    ``(4, children)`` a disjunction, ``(5, positions)`` / ``(6, positions)`` a conjunction /
    disjunction of atoms only. ``flat``: nested same-kind groups of atoms flattened (:func:`flatten`)."""
    if isinstance(expr, BoolConst):
        return (1, bool(expr.value), math.inf if expr.value else -math.inf)
    if isinstance(expr, Not):
        return (2, view_tree(expr.arg, pos, flat))
    if isinstance(expr, (And, Or)):
        if all(not isinstance(a, (BoolConst, Not, And, Or)) for a in expr.args):  # of atoms only
            return (5 if isinstance(expr, And) else 6, tuple(pos[a] for a in expr.args))
        tree = (3 if isinstance(expr, And) else 4, tuple(view_tree(a, pos, flat) for a in expr.args))
        return flatten(tree) if flat else tree
    return (0, pos[expr])


def flatten(tree: tuple) -> tuple:
    """A conjunction (disjunction) whose children are atoms and conjunctions (disjunctions) of atoms
    only, as one conjunction (disjunction) of those atoms in order; other trees as they are."""
    kind = tree[0]
    if kind not in (3, 4):
        return tree
    group = 5 if kind == 3 else 6
    out: list[int] = []
    for child in tree[1]:
        if child[0] == 0:
            out.append(child[1])
        elif child[0] == group:
            out.extend(child[1])
        else:
            return tree
    return (group, tuple(out))


def view_one(tree: tuple, vals: list, mars: list) -> tuple[bool, float]:
    """Value and margin of a view tree (:func:`view_tree`) for one world, as ``View.evaluate``
    combines them: and / or of the values, ``np.minimum`` / ``np.maximum`` of the margins left to
    right (the first operand if it is nan or strictly wins, else the second), negation."""
    kind = tree[0]
    if kind == 0:
        j = tree[1]
        return vals[j], mars[j]
    if kind >= 5:
        first, *rest = tree[1]
        v, m = vals[first], mars[first]
        if kind == 5:
            for j in rest:
                pm = mars[j]
                v = v and vals[j]
                m = m if (m < pm or m != m) else pm
        else:
            for j in rest:
                pm = mars[j]
                v = v or vals[j]
                m = m if (m > pm or m != m) else pm
        return v, m
    if kind == 1:
        return tree[1], tree[2]
    if kind == 2:
        b, m = view_one(tree[1], vals, mars)
        return not b, -m
    parts = tree[1]
    v, m = view_one(parts[0], vals, mars)
    if kind == 3:
        for p in parts[1:]:
            pv, pm = view_one(p, vals, mars)
            v = v and pv
            m = m if (m < pm or m != m) else pm
    else:
        for p in parts[1:]:
            pv, pm = view_one(p, vals, mars)
            v = v or pv
            m = m if (m > pm or m != m) else pm
    return v, m


class LazyViews:
    """One sample's views of one chart (its trees), each evaluated when first read."""

    __slots__ = ("trees", "vals", "mars", "memo")

    def __init__(self, trees: tuple, vals: list, mars: list) -> None:
        self.trees, self.vals, self.mars = trees, vals, mars
        self.memo: list = [None] * len(trees)

    def get(self, j: int) -> tuple[bool, float]:
        """``(value, margin)`` of view ``j``."""
        hit = self.memo[j]
        if hit is None:
            hit = self.memo[j] = view_one(self.trees[j], self.vals, self.mars)
        return hit


def float_getter(tab: Any):
    """``k -> tab[k]`` as a float64, as :func:`scenarios.reward_terms._at` reads it, bound once: a
    list's ``__getitem__``, an on-demand table's ``at`` behind a memo (its values never change),
    else the table indexed by an array."""
    if type(tab) is list:
        return tab.__getitem__
    if getattr(tab, "dtype", None) is np.float64 and hasattr(tab, "at"):  # tsc_core.evaluation.rewards.OnDemand
        return _memo_at(tab)
    return lambda k: float(np.asarray(tab[np.array([k])], dtype=np.float64)[0])


def int_getter(tab: Any):
    """``k -> tab[k]`` as an int (a list, an int64 on-demand table's ``at`` behind a memo, an int64 array)."""
    if type(tab) is list:
        return tab.__getitem__
    if getattr(tab, "dtype", None) is np.int64 and hasattr(tab, "at"):
        return _memo_at(tab)
    return lambda k: int(tab[np.array([k])][0])


def _memo_at(tab: Any):
    memo: dict = {}

    def at(k: int):
        v = memo.get(k)
        if v is None:
            v = memo[k] = tab.at(k)
        return v
    return at


def as_int_list(tab: Any) -> Any:
    """An int64 table as a list of ints (read as ``tab[k]``: the same int as
    ``int(tab[np.array([k])][0])``); other tables as they are."""
    if isinstance(tab, np.ndarray) and tab.dtype == np.int64 and tab.ndim == 1:
        return tab.tolist()
    return tab


def as_list(tab: Any) -> Any:
    """A float64 table as a list of floats (indexed by an int per step); other tables as they are."""
    if isinstance(tab, np.ndarray) and tab.dtype == np.float64 and tab.ndim == 1:
        return tab.tolist()
    return tab
