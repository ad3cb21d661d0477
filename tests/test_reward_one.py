"""The reward engine's single-world views (``scenarios.reward_one``): the flat trees give the value
and the margin bit for bit of a plain numpy evaluation of the nested expression (``View.evaluate``'s
rules: and / or of the values, ``np.minimum`` / ``np.maximum`` of the margins left to right, negation),
on generated expressions and margins (nan, -nan, inf, signed zeros, ties), and so do the nested trees;
each view evaluated lazily gives what an eager evaluation gives; the bound table getters read what
the arrays hold."""

from __future__ import annotations

import math

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from scenarios.reward_one import LazyViews, float_getter, int_getter, view_one, view_tree
from tsc_core.evaluation.rewards import OnDemand
from tsc_core.syntax.view_syntax import And, BoolConst, Compare, Not, Num, Or

N_ATOMS = 6
ATOMS = [Compare("<", Num(float(i)), Num(0.0)) for i in range(N_ATOMS)]
POOL = [math.nan, -math.nan, math.inf, -math.inf, 0.0, -0.0, 0.5, -0.5, 1e-300, 3.0, -7.25, 0.5]
TIES = [math.nan, -math.nan, 0.0, -0.0, 1.0]  # where the order of the operands shows


def _exprs():
    leaf = st.sampled_from(ATOMS) | st.builds(BoolConst, st.booleans())
    return st.recursive(leaf, lambda kids: st.builds(And, st.lists(kids, min_size=1, max_size=4).map(tuple))
                        | st.builds(Or, st.lists(kids, min_size=1, max_size=4).map(tuple))
                        | st.builds(Not, kids), max_leaves=14)


def _reference(expr, vals: np.ndarray, mars: np.ndarray):
    """The nested expression on one-element numpy arrays (``View.evaluate``'s combination)."""
    if isinstance(expr, BoolConst):
        return np.array([expr.value]), np.array([math.inf if expr.value else -math.inf])
    if isinstance(expr, Not):
        v, m = _reference(expr.arg, vals, mars)
        return ~v, -m
    if isinstance(expr, (And, Or)):
        v, m = _reference(expr.args[0], vals, mars)
        for a in expr.args[1:]:
            pv, pm = _reference(a, vals, mars)
            v = (v & pv) if isinstance(expr, And) else (v | pv)
            m = np.minimum(m, pm) if isinstance(expr, And) else np.maximum(m, pm)
        return v, m
    j = ATOMS.index(expr)
    return vals[j : j + 1], mars[j : j + 1]


def _bits(x: float) -> bytes:
    return np.float64(x).tobytes()


@settings(max_examples=400, deadline=None)
@given(_exprs(), st.lists(st.sampled_from(POOL) | st.floats(-5, 5), min_size=N_ATOMS, max_size=N_ATOMS),
       st.lists(st.booleans(), min_size=N_ATOMS, max_size=N_ATOMS))
def test_flat_and_nested_trees_equal_numpy(expr, mars, vals):
    pos = {a: i for i, a in enumerate(ATOMS)}
    rv, rm = _reference(expr, np.array(vals), np.array(mars, dtype=np.float64))
    for flat in (True, False):
        v, m = view_one(view_tree(expr, pos, flat), vals, mars)
        assert bool(v) == bool(rv[0]), (flat, expr)
        assert _bits(m) == rm[0].tobytes(), (flat, expr, m, rm[0])


@settings(max_examples=400, deadline=None)
@given(st.lists(st.lists(st.sampled_from(ATOMS), min_size=1, max_size=4) | st.sampled_from(ATOMS), min_size=1, max_size=4),
       st.booleans(), st.lists(st.sampled_from(TIES), min_size=N_ATOMS, max_size=N_ATOMS))
def test_groups_of_groups_equal_numpy(groups, conj, mars):
    """The flattened shape (a conjunction or disjunction of groups of atoms and atoms) on margins
    with ties and nans of either sign, where the order of the operands decides the bits."""
    op = And if conj else Or
    expr = op(tuple(op(tuple(g)) if isinstance(g, list) else g for g in groups))
    vals = [True] * N_ATOMS
    pos = {a: i for i, a in enumerate(ATOMS)}
    rv, rm = _reference(expr, np.array(vals), np.array(mars, dtype=np.float64))
    v, m = view_one(view_tree(expr, pos), vals, mars)
    assert _bits(m) == rm[0].tobytes(), (expr, mars, m, rm[0])


def test_nested_groups_become_one_flat_group():
    a, b, c, d = ATOMS[:4]
    pos = {x: i for i, x in enumerate(ATOMS)}
    assert view_tree(And((And((a, b)), c, And((d, a)))), pos) == (5, (0, 1, 2, 3, 0))
    assert view_tree(Or((Or((a, b)), c)), pos) == (6, (0, 1, 2))
    assert view_tree(And((Or((a, b)), c)), pos)[0] == 3  # mixed: stays a tree
    assert view_tree(And((And((a, b)), c)), pos, flat=False)[0] == 3


@settings(max_examples=200, deadline=None)
@given(st.lists(_exprs(), min_size=1, max_size=5), st.data())
def test_lazy_views_equal_eager(exprs, data):
    pos = {a: i for i, a in enumerate(ATOMS)}
    mars = data.draw(st.lists(st.sampled_from(POOL), min_size=N_ATOMS, max_size=N_ATOMS))
    vals = data.draw(st.lists(st.booleans(), min_size=N_ATOMS, max_size=N_ATOMS))
    trees = tuple(view_tree(e, pos) for e in exprs)
    lazy = LazyViews(trees, vals, mars)
    order = data.draw(st.lists(st.integers(0, len(trees) - 1), max_size=10))
    for j in order:
        v, m = lazy.get(j)
        ev, em = view_one(trees[j], vals, mars)
        assert v == ev and _bits(m) == _bits(em)


def test_getters_read_the_tables():
    arr = np.array([0.25, -1.0, 0.1 + 0.2])
    assert [float_getter(arr.tolist())(k) for k in range(3)] == arr.tolist()
    assert [float_getter(arr)(k) for k in range(3)] == arr.tolist()
    calls = []
    table = OnDemand(lambda s: calls.append(s) or s * 0.1, np.float64)
    at = float_getter(table)
    assert [at(k) for k in (3, 3, 5)] == [table.at(3), table.at(3), table.at(5)] == [0.1 * 3, 0.1 * 3, 0.1 * 5]
    assert calls == [3, 5]
    ints = OnDemand(lambda s: s * 7, np.int64)
    assert int_getter(ints)(4) == 28 and type(int_getter(ints)(4)) is int
    assert int_getter(np.array([5, 9], dtype=np.int64))(1) == 9
