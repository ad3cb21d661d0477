"""One linear-form walk (tsc_core.syntax.linform.linear_terms) for the letter compiler and the drawing.

The two walks it replaced (the letters' column-indexed ``linear_terms`` and the drawing's
``linear_form``) were kept here as references until issue 23; what they pinned is recorded now
(tests/golden/linform.json, tests/golden_outputs.py: recorded while they still ran beside the new
walk and gave the same bits). On the shipped charts, the examples' and generated charts (nested +
and -, unary minus, constants on both sides, scaled attributes and regions, divisions by constants,
repeated attributes, non-linear parts):

- every coefficient and constant of both users' forms is a rounding of the exact rational one
  (Fraction arithmetic, :func:`exact_terms`), and the non-linear sides have no form;
- the compiled letters (margins, truth values, forms, atoms) and the SVG drawings are the recorded
  ones bit for bit.
"""

from __future__ import annotations

import json
from fractions import Fraction
from pathlib import Path

import golden_outputs as G
import numpy as np
import pytest
from golden_outputs import ENTS, gen_charts

import tsc_core.drawing.views as DV
import tsc_core.evaluation.letters as LT
from tsc_core.evaluation.letters import FIELD_INDEX, region_consts
from tsc_core.syntax import view_syntax as VS
from tsc_core.syntax import views as V
from tsc_core.syntax.linform import linear_form, linear_terms

ROOT = Path(__file__).resolve().parents[1]


# ----------------------------------------------------------------------------- the exact reference


def exact_terms(expr, absolute: bool = False):
    """Per-occurrence coefficients and the constant in exact rational arithmetic (None: not linear).
    ``absolute``: every number and every part of a sum taken by its size (no cancellation), a
    bound on the magnitudes a floating-point walk rounds."""
    def num(x):
        return abs(Fraction(x)) if absolute else Fraction(x)

    if isinstance(expr, VS.Num):
        return [], num(expr.value)
    if isinstance(expr, VS.Attr):
        return [((expr.owner, expr.attr, expr.is_region), Fraction(1))], Fraction(0)
    if isinstance(expr, VS.Neg):
        inner = exact_terms(expr.arg, absolute)
        s = 1 if absolute else -1
        return None if inner is None else ([(k, s * c) for k, c in inner[0]], s * inner[1])
    if isinstance(expr, VS.BinOp):
        a, b = exact_terms(expr.left, absolute), exact_terms(expr.right, absolute)
        if a is None or b is None:
            return None
        if expr.op in "+-":
            s = 1 if expr.op == "+" or absolute else -1
            return a[0] + [(k, s * c) for k, c in b[0]], a[1] + s * b[1]
        if expr.op == "*" and (not a[0] or not b[0]):
            (terms, const), f = (b, a[1]) if not a[0] else (a, b[1])
            return [(k, f * c) for k, c in terms], f * const
        if expr.op == "/" and not b[0] and b[1] != 0:
            return [(k, c / b[1]) for k, c in a[0]], a[1] / b[1]
    return None


# ----------------------------------------------------------------------------- generated charts


def sides(cf):
    for v in cf.views.values():
        for atom in v.atoms:
            if isinstance(atom, VS.Compare):
                yield atom.left
                yield atom.right


def col_of(owner: str, attr: str) -> int:
    return FIELD_INDEX[attr] * len(ENTS) + ENTS.index(owner)


# ----------------------------------------------------------------------------- tests

EPS = np.finfo(float).eps


def _rounds(got: float, want: Fraction, scale: Fraction) -> bool:
    """Is ``got`` a rounding of the exact ``want`` whose parts add up to at most ``scale`` in size?"""
    return abs(Fraction(got) - want) <= 64 * EPS * scale


def test_one_walk_for_both_users():
    assert LT.linear_terms is linear_terms
    assert DV.linear_form is linear_form
    text = ((ROOT / "tsc_core" / "evaluation" / "letters.py").read_text()
            + (ROOT / "tsc_core" / "drawing" / "views.py").read_text())
    assert "def linear_terms" not in text and "def linear_form" not in text


@pytest.mark.parametrize("seed", range(3))
def test_letters_terms_round_the_exact_ones(seed):
    """Per occurrence, in tree order: the column and a rounding of the exact coefficient; the constant too."""
    n_linear = 0
    for cf in gen_charts(seed, 400):
        for side in sides(cf):
            side = region_consts(side, cf.board)
            got, exact, size = linear_terms(side, col_of), exact_terms(side), exact_terms(side, absolute=True)
            assert (got is None) == (exact is None), side
            if got is None:
                continue
            n_linear += 1
            assert [c for c, _ in got[0]] == [col_of(o, a) for (o, a, _), _ in exact[0]], side
            for (_, k), (_, want), (_, scale) in zip(got[0], exact[0], size[0], strict=True):
                assert _rounds(k, want, scale), (side, k, float(want))
            assert _rounds(got[1], exact[1], size[1]), (side, got[1], float(exact[1]))
    assert n_linear > 1000  # the generator makes mostly linear sides


@pytest.mark.parametrize("seed", range(3))
def test_drawing_form_rounds_the_exact_one(seed):
    """Per attribute (repeated ones summed) and for the constant: a rounding of the exact value."""
    repeated_seen = 0
    for cf in gen_charts(100 + seed, 400):
        for side in sides(cf):
            got, exact, size = linear_form(side), exact_terms(side), exact_terms(side, absolute=True)
            assert (got is None) == (exact is None), side
            if got is None:
                continue
            want: dict = {}
            scale: dict = {}
            for (k, c), (_, m) in zip(exact[0], size[0], strict=True):
                want[k], scale[k] = want.get(k, 0) + c, scale.get(k, 0) + m
            repeated_seen += sum(1 for k in want if sum(kk == k for kk, _ in exact[0]) > 1)
            assert set(got) - {None} == set(want), side
            for k in want:
                assert _rounds(got[k], want[k], scale[k]), (side, k, got[k], float(want[k]))
            assert _rounds(got.get(None, 0.0), exact[1], size[1]), side
    assert repeated_seen > 50


def test_compiled_letters_are_the_recorded_ones():
    recorded = json.loads(G.LINFORM.read_text())["letters"]
    got = [G.letters_digest(cf) for cf in G.all_charts()]
    assert len(got) == len(recorded)
    assert [i for i, (a, b) in enumerate(zip(got, recorded)) if a != b] == []  # the charts that changed


def test_drawings_are_the_recorded_ones():
    recorded = json.loads(G.LINFORM.read_text())["drawings"]
    got = [G.drawing_digest(cf) for cf in G.all_charts()]
    assert len(got) == len(recorded)
    assert [i for i, (a, b) in enumerate(zip(got, recorded)) if a != b] == []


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
