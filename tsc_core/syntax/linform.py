"""Linear forms of view expressions: ``2 * (a.x - b.x) + 3`` as terms ``[(a.x, 2), (b.x, -2)]`` and ``3``.

A numeric view expression (:mod:`tsc_core.syntax.views`) built from numbers, attributes, ``+``, ``-``,
unary minus and products / quotients by constants is linear in its attributes. This module owns
the one walk that finds that form, :func:`linear_terms`, and its two readings:

- the letter compiler (:class:`tsc_core.evaluation.letters.Letters`) numbers the state attributes by their
  buffer column (``col_of``) and evaluates an atom's side as ``sum(coef * column) + constant``
  over the terms *in tree order*, one term per attribute occurrence (``a.x + a.x`` is two terms):
  those floats are the atoms' margins, so the order and the products here are part of the env's
  bit-for-bit contract;
- the chart drawing (:mod:`tsc_core.drawing.views`) reads distance bounds and lateral ranges off
  :func:`linear_form`, the same terms keyed by ``(owner, attr, is_region)`` of the
  :class:`~tsc_core.syntax.view_syntax.Attr` with the coefficients of one attribute summed in tree order, and
  the constant keyed by ``None``.

Anything else (``abs``, ``min``, ``max``, ``distance``, a product of two attributes, a quotient by
zero or by an attribute) has no linear form: ``None``.
"""

from __future__ import annotations

from collections.abc import Callable, Hashable

from . import view_syntax as V

__all__ = ["linear_form", "linear_terms"]


def linear_terms(
    expr, col_of: Callable[[str, str], Hashable] | None = None
) -> tuple[list[tuple[Hashable, float]], float] | None:
    """``(terms, constant)`` of a linear numeric expression, terms ``(key, coefficient)`` in tree order.

    With ``col_of(owner, attr)`` a term's key is the state attribute's column and a region
    attribute is refused (it has no column: replace it by its number first,
    :func:`tsc_core.evaluation.letters.region_consts`); without it the key is ``(owner, attr, is_region)``.
    None if the expression is not linear.
    """
    if isinstance(expr, V.Num):
        return [], expr.value
    if isinstance(expr, V.Attr):
        if col_of is None:
            return [((expr.owner, expr.attr, expr.is_region), 1.0)], 0.0
        if expr.is_region:
            return None
        return [(col_of(expr.owner, expr.attr), 1.0)], 0.0
    if isinstance(expr, V.Neg):
        inner = linear_terms(expr.arg, col_of)
        return None if inner is None else ([(c, -k) for c, k in inner[0]], -inner[1])
    if isinstance(expr, V.BinOp):
        a, b = linear_terms(expr.left, col_of), linear_terms(expr.right, col_of)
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


def linear_form(expr) -> dict | None:
    """``expr`` as {(owner, attr, is_region): coefficient, None: constant}, or None if not linear.

    The coefficients of an attribute that occurs more than once are summed in tree order."""
    lt = linear_terms(expr)
    if lt is None:
        return None
    terms, const = lt
    out: dict = {}
    for key, c in terms:
        out[key] = out[key] + c if key in out else c
    out[None] = const
    return out
