"""Scalar twins of the closed-form rectangle margins in :mod:`tsc_core.evaluation.geometry`, for one world.

Owns the per-rectangle Python-float kernels of the ``B = 1`` fast path: :func:`rect_axes`,
:func:`rect_margin` (:func:`tsc_core.evaluation.geometry.rect_overlap_margin` of one pair, before the
refinement), and :func:`box_margins` (:func:`tsc_core.evaluation.geometry.box_overlap_margin` of one box
against several rectangles in one call, the hot loop). Each performs the same IEEE operations in the same order as the numpy version, and
:func:`mn` / :func:`mx` pick the operand ``np.minimum`` / ``np.maximum`` pick (the second one on
ties, so even the sign of a zero agrees), so for finite inputs the results are bit for bit equal.
Margins within rounding of 0 (:func:`needs_refine`) must be redone by the caller with the exact
:func:`tsc_core.evaluation.geometry.overlap_margin`, as the numpy versions do. A degenerate rectangle
raises ``ZeroDivisionError`` (numpy would return nan): the caller falls back to numpy.
"""

from __future__ import annotations

from math import sqrt

from .geometry import _REFINE_REL

__all__ = ["box_consts", "box_margins", "extents", "mn", "mx", "needs_refine", "rect_axes",
           "rect_margin"]


def mn(a: float, b: float) -> float:
    """``np.minimum(a, b)`` for non-nan floats (``b`` on ties)."""
    return a if a < b else b


def mx(a: float, b: float) -> float:
    """``np.maximum(a, b)`` for non-nan floats (``b`` on ties)."""
    return a if a > b else b


def rect_axes(cx: list[float], cy: list[float]) -> tuple[float, ...]:
    """Centre, unit normals of the first two edges and half extents (``geometry._rect_axes``),
    then the normals' absolute values (which every box margin reads):
    ``(mx, my, u0x, u0y, u1x, u1y, h0, h1, |u0x|, |u0y|, |u1x|, |u1y|)``."""
    e0x = cx[1] - cx[0]
    e0y = cy[1] - cy[0]
    e1x = cx[2] - cx[1]
    e1y = cy[2] - cy[1]
    n0 = sqrt(e0x * e0x + e0y * e0y)
    n1 = sqrt(e1x * e1x + e1y * e1y)
    u0x, u0y, u1x, u1y = e0y / n0, -e0x / n0, e1y / n1, -e1x / n1
    return (0.5 * (cx[0] + cx[2]), 0.5 * (cy[0] + cy[2]), u0x, u0y, u1x, u1y, 0.5 * n1, 0.5 * n0,
            abs(u0x), abs(u0y), abs(u1x), abs(u1y))


def rect_margin(ax: tuple[float, ...], bx: tuple[float, ...]) -> float:
    """Closed-form overlap margin [m] of two rectangles given by their :func:`rect_axes`, as
    :func:`tsc_core.evaluation.geometry.rect_overlap_margin` before refinement."""
    amx, amy, a0x, a0y, a1x, a1y, ah0, ah1, _, _, _, _ = ax
    bmx, bmy, b0x, b0y, b1x, b1y, bh0, bh1, _, _, _, _ = bx
    dx, dy = amx - bmx, amy - bmy
    margin = 0.0
    for k, (ux, uy, h_own, ex0, ey0, ex1, ey1, h0, h1) in enumerate((
        (a0x, a0y, ah0, b0x, b0y, b1x, b1y, bh0, bh1),
        (a1x, a1y, ah1, b0x, b0y, b1x, b1y, bh0, bh1),
        (b0x, b0y, bh0, a0x, a0y, a1x, a1y, ah0, ah1),
        (b1x, b1y, bh1, a0x, a0y, a1x, a1y, ah0, ah1),
    )):
        other = h0 * abs(ex0 * ux + ey0 * uy) + h1 * abs(ex1 * ux + ey1 * uy)
        o = h_own + other - abs(dx * ux + dy * uy)
        margin = o if k == 0 else mn(margin, o)
    return margin


def needs_refine(margin: float, scale: float) -> bool:
    """True where the numpy versions redo a margin exactly (``geometry._refine``)."""
    return not (abs(margin) >= _REFINE_REL * (1.0 + scale))


def box_consts(box: tuple[float, float, float, float]) -> tuple[float, ...]:
    """``(x_min, x_max, y_min, y_max, centre x, centre y, half width, half height, scale)`` of a box
    for :func:`box_margins` (the constants :func:`tsc_core.evaluation.geometry.box_overlap_margin` derives)."""
    x_min, x_max, y_min, y_max = box
    return (x_min, x_max, y_min, y_max, 0.5 * (x_min + x_max), 0.5 * (y_min + y_max), 0.5 * (x_max - x_min),
            0.5 * (y_max - y_min), max(abs(x_min), abs(x_max), abs(y_min), abs(y_max)))


def extents(cx: list[float], cy: list[float]) -> tuple[float, float, float, float]:
    """``(min x, max x, min y, max y)`` of the corners, as numpy's ``min`` / ``max`` over them."""
    c0, c1, c2, c3 = cx
    hi = c0 if c0 > c1 else c1
    hi = hi if hi > c2 else c2
    hi = hi if hi > c3 else c3
    lo = c0 if c0 < c1 else c1
    lo = lo if lo < c2 else c2
    lo = lo if lo < c3 else c3
    c0, c1, c2, c3 = cy
    yhi = c0 if c0 > c1 else c1
    yhi = yhi if yhi > c2 else c2
    yhi = yhi if yhi > c3 else c3
    ylo = c0 if c0 < c1 else c1
    ylo = ylo if ylo < c2 else c2
    ylo = ylo if ylo < c3 else c3
    return lo, hi, ylo, yhi


def box_margins(ext: list, axes: list, ents: list[int], k: tuple[float, ...],
                thr: float) -> tuple[list[float], bool]:
    """Closed-form overlap margins [m] (:func:`tsc_core.evaluation.geometry.box_overlap_margin`) of the rectangles ``ents`` (indices into ``ext`` / ``axes``: their
    :func:`extents` and :func:`rect_axes`) against one box ``k`` (:func:`box_consts`), in one call
    (the same operations; the per-rectangle and per-box parts computed once); and whether one of them is within ``thr`` of 0
    (``not abs(m) >= thr``: the caller redoes those exactly, as ``geometry._refine`` does)."""
    x_min, x_max, y_min, y_max, bx, by, hx, hy, _ = k
    out = []
    refine = False
    for e in ents:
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
            refine = True
        out.append(m)
    return out, refine
