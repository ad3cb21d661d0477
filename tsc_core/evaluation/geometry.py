"""Vectorized vehicle-footprint geometry (numpy only).

Units: every coordinate, length and distance is in metres [m]; headings are in
radians [rad], measured counter-clockwise from the +x axis.

Every function accepts arrays with an arbitrary leading batch shape ``...`` that
broadcast against each other, and works without Python loops over samples.
Polygons are arrays ``[..., m, 2]`` of vertices in counter-clockwise order with no
repeated closing vertex (see :func:`convex_polygon`); the functions assume convex
polygons and do not re-check convexity on the hot path.

Sign conventions (robustness margins):

- :func:`point_signed_distance`: exact Euclidean distance to the boundary,
  positive inside, negative outside, zero on the boundary.
- :func:`inside_margin`: min over the footprint's corners of that signed distance.
- :func:`overlap_margin`: separating-axis margin, positive = minimal overlap depth
  over the edge normals of both polygons, negative = minus the largest gap.
- :func:`polygon_distance`: exact Euclidean distance between two polygons.

Fast special cases (hot paths): :func:`box_overlap_margin` (a rectangle against an axis-aligned
box) and :func:`rect_overlap_margin` / :func:`rects_collide` (rectangle against rectangle) are
closed forms of :func:`overlap_margin` for rectangles: four separating axes instead of eight and
no matrix products. Their boolean ``overlap`` equals :func:`overlap_margin`'s exactly: where the
closed-form margin lies within a relative 1e-9 of 0 (or is not finite) those entries are recomputed
with :func:`overlap_margin`; elsewhere the margin agrees with it up to rounding.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = [
    "axis_aligned_box",
    "box_overlap_margin",
    "convex_polygon",
    "footprint_corners",
    "footprints_collide",
    "inside_margin",
    "overlap_margin",
    "point_signed_distance",
    "polygon_distance",
    "rect_overlap_margin",
    "rects_collide",
]

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]

# Rectangle corners in the vehicle frame (x forward, y left), in units of
# (length/2, width/2): rear-right, front-right, front-left, rear-left (CCW).
_UNIT_CORNERS = np.array([[-1.0, -1.0], [1.0, -1.0], [1.0, 1.0], [-1.0, 1.0]])


def footprint_corners(
    x: ArrayLike,
    y: ArrayLike,
    heading: ArrayLike,
    length: ArrayLike,
    width: ArrayLike,
    wheelbase: ArrayLike = 2.8,
) -> FloatArray:
    """Corners of vehicle rectangles.

    Args:
        x, y: position of the centre of the REAR AXLE [m].
        heading: yaw angle [rad], counter-clockwise from +x.
        length, width: rectangle size [m].
        wheelbase: distance rear axle to front axle [m]; the rectangle centre lies
            ``wheelbase / 2`` ahead of the rear axle along the heading.

    All arguments broadcast to a common shape ``...``.

    Returns:
        ``[..., 4, 2]`` corners, counter-clockwise, starting at rear-right
        (rear-right, front-right, front-left, rear-left).
    """
    x, y, heading, length, width, wheelbase = np.broadcast_arrays(
        *(
            np.asarray(a, dtype=np.float64)
            for a in (x, y, heading, length, width, wheelbase)
        )
    )
    c = np.cos(heading)[..., None]
    s = np.sin(heading)[..., None]
    half_wb = 0.5 * wheelbase[..., None]
    # Local corner offsets relative to the rectangle centre, shape [..., 4].
    lx = 0.5 * length[..., None] * _UNIT_CORNERS[:, 0]
    ly = 0.5 * width[..., None] * _UNIT_CORNERS[:, 1]
    out = np.empty(x.shape + (4, 2))
    out[..., 0] = x[..., None] + c * (half_wb + lx) - s * ly
    out[..., 1] = y[..., None] + s * (half_wb + lx) + c * ly
    return out


def convex_polygon(coords: ArrayLike, tol: float = 1e-12) -> FloatArray:
    """Validate and normalize a convex polygon.

    Drops a repeated closing vertex, repeated consecutive vertices and collinear
    (180 degree) vertices, and orders the vertices counter-clockwise.

    Args:
        coords: ``[m, 2]`` vertices [m], either orientation, optionally closed.
        tol: relative tolerance for repeated and collinear vertices.

    Returns:
        ``[m', 2]`` float64 vertices, counter-clockwise, not closed, ``m' >= 3``.

    Raises:
        ValueError: not an ``[m, 2]`` array of finite numbers, fewer than three
            distinct non-collinear vertices (degenerate), or not convex (including
            self-intersecting star polygons).
    """
    p = np.array(coords, dtype=np.float64)
    if p.ndim != 2 or p.shape[1] != 2:
        raise ValueError(f"polygon must have shape [m, 2], got {p.shape}")
    if not np.all(np.isfinite(p)):
        raise ValueError("polygon vertices must be finite")
    scale = float(np.max(np.abs(p - p.mean(axis=0)))) if len(p) else 0.0
    if scale == 0.0:
        raise ValueError("degenerate polygon: all vertices coincide")
    # Drop repeated consecutive vertices (including the closing one).
    keep = np.linalg.norm(p - np.roll(p, 1, axis=0), axis=1) > tol * scale
    p = p[keep]
    # Drop collinear vertices repeatedly until none are left.
    while len(p) >= 3:
        e_in = p - np.roll(p, 1, axis=0)
        e_out = np.roll(p, -1, axis=0) - p
        cross = e_in[:, 0] * e_out[:, 1] - e_in[:, 1] * e_out[:, 0]
        dot = np.sum(e_in * e_out, axis=1)
        straight = (np.abs(cross) <= tol * scale * scale) & (dot > 0)
        if not straight.any():
            break
        p = p[~straight]
    if len(p) < 3:
        raise ValueError("degenerate polygon: fewer than 3 non-collinear vertices")
    e_in = p - np.roll(p, 1, axis=0)
    e_out = np.roll(p, -1, axis=0) - p
    cross = e_in[:, 0] * e_out[:, 1] - e_in[:, 1] * e_out[:, 0]
    dot = np.sum(e_in * e_out, axis=1)
    if np.all(cross < 0):
        p = p[::-1].copy()
        cross = -cross
    elif not np.all(cross > 0):
        raise ValueError("polygon is not convex (or has a 180-degree reversal)")
    # All turns have the same sign; a simple convex polygon turns exactly once.
    turning = float(np.sum(np.arctan2(cross, dot)))
    if abs(turning - 2.0 * np.pi) > 1e-6:
        raise ValueError("polygon is self-intersecting (winds more than once)")
    return p


def _edges(poly: FloatArray) -> tuple[FloatArray, FloatArray]:
    """Start and end points ``[..., m, 2]`` of each polygon edge."""
    return poly, np.roll(poly, -1, axis=-2)


def _segment_distance(points: FloatArray, a: FloatArray, b: FloatArray) -> FloatArray:
    """Distances ``[..., p, e]`` from points ``[..., p, 2]`` to segments ``[..., e, 2]``."""
    ab = b - a  # [..., e, 2]
    ab2 = np.sum(ab * ab, axis=-1)  # [..., e]
    ap = points[..., :, None, :] - a[..., None, :, :]  # [..., p, e, 2]
    num = np.sum(ap * ab[..., None, :, :], axis=-1)
    safe = np.where(ab2 > 0.0, ab2, 1.0)[..., None, :]
    t = np.clip(num / safe, 0.0, 1.0)
    d = ap - t[..., None] * ab[..., None, :, :]
    return np.sqrt(np.sum(d * d, axis=-1))


def point_signed_distance(points: ArrayLike, poly: ArrayLike) -> FloatArray:
    """Exact signed Euclidean distance from points to a convex polygon's boundary.

    Args:
        points: ``[..., 2]`` points [m].
        poly: ``[m, 2]`` (or broadcastable ``[..., m, 2]``) convex CCW polygon [m].

    Returns:
        ``[...]`` distance [m]: positive inside, negative outside, 0 on the boundary.
    """
    pts = np.asarray(points, dtype=np.float64)
    poly = np.asarray(poly, dtype=np.float64)
    a, b = _edges(poly)
    dist = _segment_distance(pts[..., None, :], a, b)[..., 0, :].min(axis=-1)
    ab = b - a
    ap = pts[..., None, :] - a  # [..., m, 2]
    cross = ab[..., 0] * ap[..., 1] - ab[..., 1] * ap[..., 0]
    inside = np.all(cross >= 0.0, axis=-1)
    return np.where(inside, dist, -dist)


def inside_margin(corners: ArrayLike, poly: ArrayLike) -> tuple[BoolArray, FloatArray]:
    """Is a footprint entirely inside a convex polygon?

    Args:
        corners: ``[..., 4, 2]`` footprint corners [m] (any ``[..., k, 2]`` works).
        poly: ``[m, 2]`` (or broadcastable ``[..., m, 2]``) convex CCW polygon [m].

    Returns:
        ``(inside, margin)``, both ``[...]``: ``margin`` [m] is the minimum over the
        corners of :func:`point_signed_distance` (``> 0`` iff strictly inside), and
        ``inside = margin >= 0`` (all corners inside or on the boundary).
    """
    corners = np.asarray(corners, dtype=np.float64)
    poly = np.asarray(poly, dtype=np.float64)
    margin = point_signed_distance(corners, poly[..., None, :, :]).min(axis=-1)
    return margin >= 0.0, margin


def _unit_normals(poly: FloatArray) -> FloatArray:
    """Unit edge normals ``[..., m, 2]``; a zero-length edge gets the harmless axis (1, 0)."""
    a, b = _edges(poly)
    e = b - a
    n = np.stack([e[..., 1], -e[..., 0]], axis=-1)
    norm = np.sqrt(np.sum(n * n, axis=-1, keepdims=True))
    ok = norm > 0.0
    return np.where(ok, n / np.where(ok, norm, 1.0), np.array([1.0, 0.0]))


def overlap_margin(
    corners_a: ArrayLike, poly_b: ArrayLike
) -> tuple[BoolArray, FloatArray]:
    """Do two convex polygons' interiors overlap? Separating-axis theorem.

    Args:
        corners_a: ``[..., k, 2]`` convex polygon (e.g. a footprint) [m].
        poly_b: ``[..., m, 2]`` or ``[m, 2]`` convex polygon [m]; batch shapes broadcast.

    Returns:
        ``(overlap, margin)``, both ``[...]``. ``margin`` [m] is the minimum over the
        unit edge normals of both polygons of the projected-interval overlap: when
        positive it is the minimal overlap (penetration) depth, when negative it is
        minus the largest separating gap. ``overlap = margin > 0``.
    """
    pa = np.asarray(corners_a, dtype=np.float64)
    pb = np.asarray(poly_b, dtype=np.float64)
    axes = np.concatenate(
        _broadcast_pair(_unit_normals(pa), _unit_normals(pb)), axis=-2
    )  # [..., k+m, 2]
    axes_t = np.swapaxes(axes, -1, -2)  # [..., 2, k + m]
    proj_a = pa @ axes_t  # [..., k, k + m]
    proj_b = pb @ axes_t
    overlap = np.minimum(
        proj_a.max(axis=-2) - proj_b.min(axis=-2),
        proj_b.max(axis=-2) - proj_a.min(axis=-2),
    )
    margin = overlap.min(axis=-1)
    return margin > 0.0, margin


def _broadcast_pair(a: FloatArray, b: FloatArray) -> tuple[FloatArray, FloatArray]:
    """Broadcast the batch shapes of ``[..., k, 2]`` and ``[..., m, 2]`` arrays."""
    batch = np.broadcast_shapes(a.shape[:-2], b.shape[:-2])
    return np.broadcast_to(a, batch + a.shape[-2:]), np.broadcast_to(
        b, batch + b.shape[-2:]
    )


def polygon_distance(corners_a: ArrayLike, poly_b: ArrayLike) -> FloatArray:
    """Exact Euclidean distance between two convex polygons (0 when they intersect).

    Computed as the minimum over vertex-to-edge distances in both directions, and 0
    where the separating-axis test finds the closed polygons intersecting.

    Args:
        corners_a: ``[..., k, 2]`` convex polygon [m].
        poly_b: ``[..., m, 2]`` or ``[m, 2]`` convex polygon [m].

    Returns:
        ``[...]`` distance [m], ``>= 0``.
    """
    pa = np.asarray(corners_a, dtype=np.float64)
    pb = np.asarray(poly_b, dtype=np.float64)
    d_ab = _segment_distance(pa, *_edges(pb)).min(axis=(-2, -1))
    d_ba = _segment_distance(pb, *_edges(pa)).min(axis=(-2, -1))
    _, margin = overlap_margin(pa, pb)
    return np.where(margin >= 0.0, 0.0, np.minimum(d_ab, d_ba))


def footprints_collide(corners_a: ArrayLike, corners_b: ArrayLike) -> BoolArray:
    """Do two footprints' interiors overlap? ``[..., 4, 2]`` each, broadcasting; returns ``[...]``."""
    return overlap_margin(corners_a, corners_b)[0]


# --- fast special cases for rectangles -----------------------------------------------------------

_REFINE_REL = 1e-9  # closed-form margins this close to 0 (relative to the coordinates) are redone


def axis_aligned_box(poly: ArrayLike) -> tuple[float, float, float, float] | None:
    """``(x_min, x_max, y_min, y_max)`` [m] if ``poly`` ([m, 2]) is a finite axis-aligned
    rectangle with exactly four vertices, else None."""
    p = np.asarray(poly, dtype=np.float64)
    if p.shape != (4, 2) or not np.all(np.isfinite(p)):
        return None
    xs, ys = np.unique(p[:, 0]), np.unique(p[:, 1])
    if len(xs) != 2 or len(ys) != 2:
        return None
    corners = {(float(a), float(b)) for a, b in p}
    if corners != {(float(a), float(b)) for a in xs for b in ys}:
        return None
    step = p - np.roll(p, 1, axis=0)
    if not np.all((step[:, 0] == 0.0) != (step[:, 1] == 0.0)):  # a cycle of axis-parallel edges
        return None
    return float(xs[0]), float(xs[1]), float(ys[0]), float(ys[1])


def _box_poly(x_min: float, x_max: float, y_min: float, y_max: float) -> FloatArray:
    return np.array([[x_min, y_min], [x_max, y_min], [x_max, y_max], [x_min, y_max]], dtype=np.float64)


def _rect_axes(c: FloatArray) -> tuple[FloatArray, ...]:
    """Centre, unit normals of the first two edges and half extents along them, ``[...]`` each."""
    e0x = c[..., 1, 0] - c[..., 0, 0]
    e0y = c[..., 1, 1] - c[..., 0, 1]
    e1x = c[..., 2, 0] - c[..., 1, 0]
    e1y = c[..., 2, 1] - c[..., 1, 1]
    n0 = np.sqrt(e0x * e0x + e0y * e0y)
    n1 = np.sqrt(e1x * e1x + e1y * e1y)
    with np.errstate(divide="ignore", invalid="ignore"):
        u0x, u0y = e0y / n0, -e0x / n0  # normal of edge 0 (along edge 1)
        u1x, u1y = e1y / n1, -e1x / n1  # normal of edge 1 (along edge 0)
    mx = 0.5 * (c[..., 0, 0] + c[..., 2, 0])
    my = 0.5 * (c[..., 0, 1] + c[..., 2, 1])
    return mx, my, u0x, u0y, u1x, u1y, 0.5 * n1, 0.5 * n0


def _refine(margin: FloatArray, scale: float, pa: FloatArray, pb: FloatArray) -> FloatArray:
    """Recompute with :func:`overlap_margin` where ``margin`` is within rounding of 0."""
    need = ~(np.abs(margin) >= _REFINE_REL * (1.0 + scale))
    if need.any():
        pa_b, pb_b = _broadcast_pair(pa, pb)
        margin[need] = overlap_margin(pa_b[need], pb_b[need])[1]
    return margin


def box_overlap_margin(
    corners: ArrayLike, x_min: float, x_max: float, y_min: float, y_max: float
) -> tuple[BoolArray, FloatArray]:
    """:func:`overlap_margin` of rectangles against one axis-aligned box, in closed form.

    Args:
        corners: ``[..., 4, 2]`` rectangles [m], consecutive corners (e.g. footprints from
            :func:`footprint_corners`); other quadrilaterals are not supported.
        x_min, x_max, y_min, y_max: the box [m], finite, ``x_min < x_max``, ``y_min < y_max``.

    Returns:
        ``(overlap, margin)``, both ``[...]``, as :func:`overlap_margin` (``overlap`` equal to it
        exactly, ``margin`` up to rounding): the separating-axis margin over the box axes and the
        rectangle's two edge normals [m].
    """
    c = np.asarray(corners, dtype=np.float64)
    cx, cy = c[..., 0], c[..., 1]
    margin = np.array(np.minimum(cx.max(axis=-1) - x_min, x_max - cx.min(axis=-1)), dtype=np.float64)
    np.minimum(margin, cy.max(axis=-1) - y_min, out=margin)
    np.minimum(margin, y_max - cy.min(axis=-1), out=margin)
    mx, my, u0x, u0y, u1x, u1y, h0, h1 = _rect_axes(c)
    bx, by = 0.5 * (x_min + x_max), 0.5 * (y_min + y_max)
    hx, hy = 0.5 * (x_max - x_min), 0.5 * (y_max - y_min)
    dx, dy = mx - bx, my - by
    for ux, uy, h in ((u0x, u0y, h0), (u1x, u1y, h1)):
        o = h + hx * np.abs(ux) + hy * np.abs(uy) - np.abs(dx * ux + dy * uy)
        np.minimum(margin, o, out=margin)
    scale = max(abs(x_min), abs(x_max), abs(y_min), abs(y_max))
    margin = _refine(margin, scale, c, _box_poly(x_min, x_max, y_min, y_max))
    return margin > 0.0, margin


def rect_overlap_margin(corners_a: ArrayLike, corners_b: ArrayLike) -> tuple[BoolArray, FloatArray]:
    """:func:`overlap_margin` of two rectangles ``[..., 4, 2]`` (broadcasting), in closed form.

    The rectangles' corners must be consecutive (e.g. footprints). Returns ``(overlap, margin)``,
    ``[...]``: ``overlap`` equal to :func:`overlap_margin`'s exactly, ``margin`` [m] up to rounding.
    """
    pa = np.asarray(corners_a, dtype=np.float64)
    pb = np.asarray(corners_b, dtype=np.float64)
    amx, amy, a0x, a0y, a1x, a1y, ah0, ah1 = _rect_axes(pa)
    bmx, bmy, b0x, b0y, b1x, b1y, bh0, bh1 = _rect_axes(pb)
    dx, dy = amx - bmx, amy - bmy
    margin = None
    for ux, uy, h_own, ex0, ey0, ex1, ey1, h0, h1 in (
        (a0x, a0y, ah0, b0x, b0y, b1x, b1y, bh0, bh1),
        (a1x, a1y, ah1, b0x, b0y, b1x, b1y, bh0, bh1),
        (b0x, b0y, bh0, a0x, a0y, a1x, a1y, ah0, ah1),
        (b1x, b1y, bh1, a0x, a0y, a1x, a1y, ah0, ah1),
    ):
        # the other rectangle's half extent along u: its half sides times |cos| to u
        other = h0 * np.abs(ex0 * ux + ey0 * uy) + h1 * np.abs(ex1 * ux + ey1 * uy)
        o = h_own + other - np.abs(dx * ux + dy * uy)
        margin = o if margin is None else np.minimum(margin, o)
    margin = np.array(margin, dtype=np.float64)
    scale = float(np.max(np.abs(pa), initial=0.0)) + float(np.max(np.abs(pb), initial=0.0))
    margin = _refine(margin, scale, pa, pb)
    return margin > 0.0, margin


def rects_collide(corners_a: ArrayLike, corners_b: ArrayLike) -> BoolArray:
    """:func:`footprints_collide` for rectangles (footprints), in closed form; equal to it exactly."""
    return rect_overlap_margin(corners_a, corners_b)[0]
