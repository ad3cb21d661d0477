"""One linear-form walk (tsc_core.syntax.linform.linear_terms) for the letter compiler and the drawing.

The two walks it replaced (the letters' column-indexed ``linear_terms`` and the drawing's
``linear_form``) are kept here as references. On the shipped charts and on generated charts
(nested + and -, unary minus, constants on both sides, scaled attributes and regions, divisions by
constants, repeated attributes, non-linear parts):

- the letters' terms, and so every compiled array and margin, are bit for bit the old ones;
- the drawing's form is the old one bit for bit for every attribute that occurs once; an attribute
  that occurs more than once now has its occurrences' coefficients summed in tree order (the
  letters' order) where the old walk summed per subtree and then scaled: both are roundings of the
  same exact rational coefficient (checked against Fraction arithmetic), and the SVG drawings are
  identical.
"""

from __future__ import annotations

import random
from fractions import Fraction
from pathlib import Path

import numpy as np
import pytest

import tsc_core.drawing.views as DV
import tsc_core.evaluation.letters as LT
from tsc_core import load, loads
from tsc_core.drawing.chart import draw_chart
from tsc_core.evaluation.letters import FIELD_INDEX, Letters, region_consts
from tsc_core.syntax import view_syntax as VS
from tsc_core.syntax import views as V
from tsc_core.syntax.chartfile import ChartFileError
from tsc_core.syntax.linform import linear_form, linear_terms

ROOT = Path(__file__).resolve().parents[1]
CHART_FILES = sorted((ROOT / "tsc_core" / "charts").glob("*.yaml")) + sorted(
    (ROOT / "examples").rglob("*.yaml"))


# ----------------------------------------------------------------------------- the old walks


def old_letters_terms(expr, col_of):
    """tsc_core.evaluation.letters.linear_terms before issue 15."""
    if isinstance(expr, VS.Num):
        return [], expr.value
    if isinstance(expr, VS.Attr):
        if expr.is_region:
            return None
        return [(col_of(expr.owner, expr.attr), 1.0)], 0.0
    if isinstance(expr, VS.Neg):
        inner = old_letters_terms(expr.arg, col_of)
        return None if inner is None else ([(c, -k) for c, k in inner[0]], -inner[1])
    if isinstance(expr, VS.BinOp):
        a, b = old_letters_terms(expr.left, col_of), old_letters_terms(expr.right, col_of)
        if a is None or b is None:
            return None
        if expr.op in "+-":
            s = 1.0 if expr.op == "+" else -1.0
            return a[0] + [(c, s * k) for c, k in b[0]], a[1] + s * b[1]
        if expr.op == "*" and (not a[0] or not b[0]):
            (terms, const), f = (b, a[1]) if not a[0] else (a, b[1])
            return [(c, f * k) for c, k in terms], f * const
        if expr.op == "/" and not b[0] and b[1] != 0:
            return [(c, k / b[1]) for c, k in a[0]], a[1] / b[1]
    return None


def old_drawing_form(expr):
    """tsc_core.syntax.linform.linear_form before issue 15 (per-subtree sums)."""
    if isinstance(expr, VS.Num):
        return {None: expr.value}
    if isinstance(expr, VS.Attr):
        return {(expr.owner, expr.attr, expr.is_region): 1.0}
    if isinstance(expr, VS.Neg):
        inner = old_drawing_form(expr.arg)
        return None if inner is None else {k: -c for k, c in inner.items()}
    if isinstance(expr, VS.BinOp):
        a, b = old_drawing_form(expr.left), old_drawing_form(expr.right)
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


def exact_terms(expr):
    """Per-occurrence coefficients and the constant in exact rational arithmetic (None: not linear)."""
    if isinstance(expr, VS.Num):
        return [], Fraction(expr.value)
    if isinstance(expr, VS.Attr):
        return [((expr.owner, expr.attr, expr.is_region), Fraction(1))], Fraction(0)
    if isinstance(expr, VS.Neg):
        inner = exact_terms(expr.arg)
        return None if inner is None else ([(k, -c) for k, c in inner[0]], -inner[1])
    if isinstance(expr, VS.BinOp):
        a, b = exact_terms(expr.left), exact_terms(expr.right)
        if a is None or b is None:
            return None
        if expr.op in "+-":
            s = 1 if expr.op == "+" else -1
            return a[0] + [(k, s * c) for k, c in b[0]], a[1] + s * b[1]
        if expr.op == "*" and (not a[0] or not b[0]):
            (terms, const), f = (b, a[1]) if not a[0] else (a, b[1])
            return [(k, f * c) for k, c in terms], f * const
        if expr.op == "/" and not b[0] and b[1] != 0:
            return [(k, c / b[1]) for k, c in a[0]], a[1] / b[1]
    return None


# ----------------------------------------------------------------------------- generated charts

ENTS = ("ego", "other", "third")
ATTRS = ("x", "y", "v", "heading", "length", "width")
REGS = ("works.x_min", "works.x_max", "works.y_min", "works.y_max", "lane.y_min", "lane.y_max")
CONSTS = (0.5, 1.0, 2.0, 3.0, 7.25, 100.0, 0.1, 0.3, 0.7, 1e-3, 3.0e5, 1.1, 0.2, 50.0)
FACTORS = (2.0, 0.5, -3.0, 4.0, 0.1, 0.3, 1.1, 3.0, -0.7)
HEAD = """name: gen
entities: {ego: vehicle, other: vehicle, third: vehicle}
regions:
  lane: {y_min: -4.0, y_max: 0.0}
  works: {x_min: 10.0, x_max: 60.0, y_min: 0.0, y_max: 4.0}
chart:
  seq:
"""


def gen_num(rng: random.Random, pool: list[str], depth: int = 0) -> str:
    r = rng.random()
    if depth > 3 or r < 0.3:
        c = rng.random()
        return rng.choice(pool) if c < 0.5 else rng.choice(REGS) if c < 0.7 else repr(rng.choice(CONSTS))
    if r < 0.6:
        return f"({gen_num(rng, pool, depth + 1)} {rng.choice('+-')} {gen_num(rng, pool, depth + 1)})"
    if r < 0.7:
        return f"-({gen_num(rng, pool, depth + 1)})"
    if r < 0.93:
        k, inner = rng.choice(FACTORS), gen_num(rng, pool, depth + 1)
        return rng.choice([f"({k} * {inner})", f"({inner} * {k})", f"({inner} / {k})"])
    if r < 0.96:
        return f"({gen_num(rng, pool, depth + 1)} * {gen_num(rng, pool, depth + 1)})"
    return f"abs({gen_num(rng, pool, depth + 1)})"


def gen_charts(seed: int, n: int):
    """Chart files of 1-3 nodes, each an ``and`` of 1-3 comparisons over 1-3 attributes (repeats likely)."""
    rng, out = random.Random(seed), []
    while len(out) < n:
        nodes = []
        for k in range(rng.choice([1, 2, 3])):
            atoms = []
            for _ in range(rng.choice([1, 2, 3])):
                pool = [f"{rng.choice(ENTS)}.{rng.choice(ATTRS)}" for _ in range(rng.choice([1, 2, 3]))]
                atoms.append(f"{gen_num(rng, pool)} {rng.choice(['<', '<=', '>=', '>'])} {gen_num(rng, pool)}")
            nodes.append((f"N{k}", " and ".join(atoms)))
        try:
            out.append(loads(HEAD + "".join(f'    - node: {a}\n      view: "{v}"\n' for a, v in nodes)))
        except ChartFileError:  # e.g. a literal division by zero: refused at load, not what is tested
            continue
    return out


def sides(cf):
    for v in cf.views.values():
        for atom in v.atoms:
            if isinstance(atom, VS.Compare):
                yield atom.left
                yield atom.right


def hexed(terms):
    return None if terms is None else ([(c, float(k).hex()) for c, k in terms[0]], float(terms[1]).hex())


def col_of(owner: str, attr: str) -> int:
    return FIELD_INDEX[attr] * len(ENTS) + ENTS.index(owner)


def all_charts():
    return [load(p) for p in CHART_FILES] + gen_charts(15, 300)


# ----------------------------------------------------------------------------- tests


def test_one_walk_for_both_users():
    assert LT.linear_terms is linear_terms
    assert DV.linear_form is linear_form
    text = (ROOT / "tsc_core" / "evaluation" / "letters.py").read_text() + (ROOT / "tsc_core" / "drawing" / "views.py").read_text()
    assert "def linear_terms" not in text and "def linear_form" not in text


@pytest.mark.parametrize("seed", range(3))
def test_letters_terms_are_the_old_ones_bit_for_bit(seed):
    n_linear = 0
    for cf in gen_charts(seed, 400):
        for side in sides(cf):
            side = region_consts(side, cf.board)
            new, old = linear_terms(side, col_of), old_letters_terms(side, col_of)
            assert hexed(new) == hexed(old), side
            n_linear += new is not None
    assert n_linear > 1000  # the generator makes mostly linear sides


def test_compiled_letters_are_the_old_ones_bit_for_bit(monkeypatch):
    def arrays(cf):
        roles = tuple(cf.board.entities)
        lt = Letters(roles, [cf.compile(0.1)])
        flat = np.random.default_rng(0).normal(0.0, 30.0, (32, 7 * len(roles)))
        m, v = np.zeros((32, len(lt.atoms))), np.zeros((32, len(lt.atoms)), dtype=bool)
        lt.eval_cmp(flat, m, v)
        forms = [(w.tobytes(), float(c).hex()) for w, c in lt.linear_form.values()]
        return [lt._side_idx.tobytes(), lt._side_coef.tobytes(), lt._side_const.tobytes(), m.tobytes(), v.tobytes(),
                forms, [str(a) for a in lt.atoms]]

    charts = all_charts()
    new = [arrays(cf) for cf in charts]
    monkeypatch.setattr(LT, "linear_terms", old_letters_terms)
    old = [arrays(cf) for cf in charts]
    assert new == old


@pytest.mark.parametrize("seed", range(3))
def test_drawing_form_differs_from_the_old_one_only_by_rounding_of_repeated_attributes(seed):
    eps = np.finfo(float).eps
    repeated_seen = 0
    for cf in gen_charts(100 + seed, 400):
        for side in sides(cf):
            new, old, exact = linear_form(side), old_drawing_form(side), exact_terms(side)
            assert (new is None) == (old is None) == (exact is None), side
            if new is None:
                continue
            assert new.get(None, 0.0) == old.get(None, 0.0)  # the constant (up to the sign of a zero)
            assert set(new) - {None} == set(old) - {None}
            count: dict = {}
            for k, _ in exact[0]:
                count[k] = count.get(k, 0) + 1
            for k in count:
                if count[k] == 1:
                    assert new[k] == old[k], (side, k)
                    continue
                repeated_seen += 1
                want = sum(c for kk, c in exact[0] if kk == k)
                scale = sum(abs(c) for kk, c in exact[0] if kk == k)
                for got in (new[k], old[k]):  # both round the same exact coefficient
                    assert abs(Fraction(got) - want) <= 64 * eps * scale, (side, k, got, float(want))
    assert repeated_seen > 50


def test_drawings_are_the_old_ones(monkeypatch):
    charts = all_charts()
    new = [draw_chart(cf) for cf in charts]
    monkeypatch.setattr(DV, "linear_form", old_drawing_form)
    old = [draw_chart(cf) for cf in charts]
    assert new == old


@pytest.mark.parametrize("text", ["ego.x * other.x", "abs(ego.x)", "distance(ego, other)", "ego.x / (other.x - other.x + 2)",
                                  "max(ego.x, 3)", "ego.x / lane.y_max"])
def test_what_is_not_linear_has_no_form(text):
    side = V.parse_view(f"{text} > 1", cf_board()).atoms[0].left
    assert linear_terms(side) is None and linear_form(side) is None


def test_region_attributes_have_no_column():
    side = V.parse_view("ego.x - works.x_min > 1", cf_board()).atoms[0].left
    assert linear_terms(side, col_of) is None
    assert linear_terms(side) == ([(("ego", "x", False), 1.0), (("works", "x_min", True), -1.0)], 0.0)
    assert linear_terms(region_consts(side, cf_board()), col_of) == ([(col_of("ego", "x"), 1.0)], -10.0)


def cf_board():
    return gen_charts(0, 1)[0].board
