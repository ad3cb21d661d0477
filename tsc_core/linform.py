"""Linear forms of view expressions: ``2 * (a.x - b.x) + 3`` as ``{a.x: 2, b.x: -2, None: 3}``.

A numeric view expression (:mod:`tsc_core.views`) built from numbers, attributes, ``+``, ``-``,
unary minus and products / quotients by constants is linear in its attributes. The chart drawing
(:mod:`tsc_core.drawing_views`) reads distance bounds and lateral ranges off these forms.
Each term is keyed by ``(owner, attr, is_region)`` of the :class:`~tsc_core.views.Attr`; the
constant is keyed by ``None``. Coefficients are summed in the expression's tree order, so the
same expression always gives the same floats. Anything else (``abs``, ``min``, ``max``,
``distance``, a product of two attributes, a quotient by zero) has no linear form: ``None``.

The scenarios' letter compiler has its own column-indexed variant (a list of terms in tree
order, region attributes refused); both belong here once it moves to ``tsc_core``.
"""

from __future__ import annotations

from . import views as V

__all__ = ["linear_form"]


def linear_form(expr) -> dict | None:
    """``expr`` as {term: coefficient} (term ``None`` = constant), or None if not linear."""
    if isinstance(expr, V.Num):
        return {None: expr.value}
    if isinstance(expr, V.Attr):
        return {(expr.owner, expr.attr, expr.is_region): 1.0}
    if isinstance(expr, V.Neg):
        inner = linear_form(expr.arg)
        return None if inner is None else {k: -c for k, c in inner.items()}
    if isinstance(expr, V.BinOp):
        a, b = linear_form(expr.left), linear_form(expr.right)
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
