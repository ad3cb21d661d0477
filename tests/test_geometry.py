"""tsc_core.evaluation.geometry against shapely on generated polygons, plus hand-computed cases."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from shapely.geometry import Point, Polygon

from tsc_core.evaluation.geometry import (
    axis_aligned_box,
    box_overlap_margin,
    convex_polygon,
    footprint_corners,
    footprints_collide,
    inside_margin,
    overlap_margin,
    point_signed_distance,
    polygon_distance,
    rect_overlap_margin,
    rects_collide,
)

TOL = 1e-9
coord = st.floats(-20.0, 20.0, allow_nan=False)
size = st.floats(0.2, 10.0, allow_nan=False)
angle = st.floats(-math.pi, math.pi, allow_nan=False)


@st.composite
def rectangles(draw: st.DrawFn) -> np.ndarray:
    return footprint_corners(
        draw(coord),
        draw(coord),
        draw(angle),
        draw(size),
        draw(size),
        draw(st.floats(0.0, 4.0)),
    )


@st.composite
def convex_polys(draw: st.DrawFn) -> np.ndarray:
    """Random convex polygon: sorted angles on an ellipse, rotated and shifted."""
    n = draw(st.integers(3, 8))
    gaps = np.array(draw(st.lists(st.floats(0.2, 1.0), min_size=n, max_size=n)))
    theta = np.cumsum(gaps / gaps.sum() * 2.0 * math.pi) + draw(angle)
    ax, ay = draw(size), draw(size)
    pts = np.stack([ax * np.cos(theta), ay * np.sin(theta)], axis=-1) + [
        draw(coord),
        draw(coord),
    ]
    return convex_polygon(pts)


polys = st.one_of(rectangles(), convex_polys())
fast = settings(max_examples=150, deadline=None, database=None)


# --- footprint_corners -------------------------------------------------------------


def test_footprint_axis_aligned_hand_computed() -> None:
    c = footprint_corners(0.0, 0.0, 0.0, 4.0, 2.0, wheelbase=2.0)
    # centre at (1, 0): x in [-1, 3], y in [-1, 1]; CCW from rear-right.
    np.testing.assert_allclose(c, [[-1, -1], [3, -1], [3, 1], [-1, 1]])


def test_footprint_rotated_quarter_turn() -> None:
    c = footprint_corners(1.0, 2.0, math.pi / 2, 4.0, 2.0, wheelbase=2.0)
    # centre (1, 3); forward is +y, right is +x.
    np.testing.assert_allclose(c, [[2, 1], [2, 5], [0, 5], [0, 1]], atol=1e-12)


def test_footprint_batch_shape_and_ccw() -> None:
    rng = np.random.default_rng(0)
    shape = (3, 5)
    c = footprint_corners(*(rng.normal(size=shape) for _ in range(3)), 4.5, 1.8)
    assert c.shape == (3, 5, 4, 2)
    e = np.roll(c, -1, axis=-2) - c
    area = 0.5 * np.sum(
        c[..., 0] * np.roll(c[..., 1], -1, -1) - np.roll(c[..., 0], -1, -1) * c[..., 1],
        -1,
    )
    np.testing.assert_allclose(area, 4.5 * 1.8)
    np.testing.assert_allclose(np.linalg.norm(e[..., 0, :], axis=-1), 4.5)


# --- convex_polygon ----------------------------------------------------------------


def test_convex_polygon_normalizes() -> None:
    cw_closed = [[0, 0], [0, 1], [1, 1], [1, 0], [0, 0]]
    p = convex_polygon(cw_closed)
    assert p.shape == (4, 2)
    assert Polygon(p).exterior.is_ccw
    # collinear midpoint and duplicate are dropped
    p2 = convex_polygon([[0, 0], [0.5, 0], [1, 0], [1, 0], [1, 1], [0, 1]])
    assert p2.shape == (4, 2)


@pytest.mark.parametrize(
    "bad",
    [
        [[0, 0], [1, 0]],  # too few
        [[0, 0], [1, 0], [2, 0]],  # collinear
        [[0, 0], [0, 0], [0, 0]],  # coincident
        [[0, 0], [2, 0], [1, 0.2], [2, 2], [0, 2]],  # concave
        [[0, 0], [1, 1], [1, 0], [0, 1]],  # bow tie
        [
            [math.cos(4 * math.pi * k / 5), math.sin(4 * math.pi * k / 5)]
            for k in range(5)
        ],  # pentagram
        [[0, 0], [1, 0], [np.nan, 1]],
        [0, 1, 2],
    ],
)
def test_convex_polygon_rejects(bad: list) -> None:
    with pytest.raises(ValueError):
        convex_polygon(bad)


@fast
@given(convex_polys())
def test_convex_polygon_idempotent(p: np.ndarray) -> None:
    np.testing.assert_array_equal(convex_polygon(p), p)
    assert Polygon(p).is_valid and Polygon(p).exterior.is_ccw


# --- point_signed_distance / inside_margin -----------------------------------------


def test_signed_distance_hand_computed() -> None:
    sq = convex_polygon([[0, 0], [2, 0], [2, 2], [0, 2]])
    pts = np.array([[1, 1], [0.5, 1], [3, 1], [3, 3], [2, 1], [0, 0]])
    np.testing.assert_allclose(
        point_signed_distance(pts, sq), [1, 0.5, -1, -math.sqrt(2), 0, 0]
    )


@fast
@given(polys, coord, coord)
def test_signed_distance_vs_shapely(poly: np.ndarray, px: float, py: float) -> None:
    shp = Polygon(poly)
    pt = Point(px, py)
    d = shp.exterior.distance(pt)
    expected = d if shp.contains(pt) else -d
    assert point_signed_distance(np.array([px, py]), poly) == pytest.approx(
        expected, abs=TOL
    )


@fast
@given(rectangles(), polys)
def test_inside_margin_vs_shapely(rect: np.ndarray, poly: np.ndarray) -> None:
    inside, margin = inside_margin(rect, poly)
    shp, r = Polygon(poly), Polygon(rect)
    d = np.array([shp.exterior.distance(Point(c)) for c in rect])
    signs = np.array([1.0 if shp.contains(Point(c)) else -1.0 for c in rect])
    assert float(margin) == pytest.approx(float(np.min(signs * d)), abs=TOL)
    if abs(float(margin)) > TOL:
        assert bool(inside) == r.within(shp)


def test_inside_margin_hand_computed() -> None:
    road = convex_polygon([[-100, -2], [100, -2], [100, 2], [-100, 2]])
    car = footprint_corners(
        np.array([0.0, 0.0, 0.0]), np.array([0.0, 1.1, 1.5]), 0.0, 4.0, 1.8
    )
    inside, margin = inside_margin(car, road)
    np.testing.assert_allclose(margin, [1.1, 0.0, -0.4], atol=1e-12)
    np.testing.assert_array_equal(inside, [True, True, False])


# --- overlap_margin / footprints_collide / polygon_distance ------------------------


def test_overlap_margin_hand_computed() -> None:
    a = footprint_corners(0.0, 0.0, 0.0, 4.0, 2.0, wheelbase=0.0)  # x in [-2, 2]
    cases = {3.0: 1.0, 4.0: 0.0, 5.5: -1.5}  # shift in x -> margin
    for dx, expected in cases.items():
        b = a + [dx, 0.0]
        hit, m = overlap_margin(a, b)
        assert float(m) == pytest.approx(expected)
        assert bool(hit) == (expected > 0)
    # different vertex counts, batch broadcasting against a single triangle
    tri = convex_polygon([[1, -5], [10, -5], [1, 5]])
    hit, m = overlap_margin(np.stack([a, a - [4, 0]]), tri)
    np.testing.assert_allclose(m, [1.0, -3.0])
    np.testing.assert_array_equal(hit, [True, False])


@fast
@given(rectangles(), polys)
def test_overlap_vs_shapely(rect: np.ndarray, poly: np.ndarray) -> None:
    hit, margin = overlap_margin(rect, poly)
    ra, pb = Polygon(rect), Polygon(poly)
    truth = ra.intersects(pb) and ra.intersection(pb).area > 1e-12
    if abs(float(margin)) > 1e-7:
        assert bool(hit) == truth
    dist = pb.distance(ra)
    if margin < 0:
        # SAT gap is a lower bound on the Euclidean distance.
        assert -float(margin) <= dist + TOL
    else:
        assert dist <= TOL
    assert bool(footprints_collide(rect, poly)) == bool(hit)


@fast
@given(polys, polys)
def test_polygon_distance_vs_shapely(a: np.ndarray, b: np.ndarray) -> None:
    assert float(polygon_distance(a, b)) == pytest.approx(
        Polygon(a).distance(Polygon(b)), abs=TOL
    )
    assert float(polygon_distance(b, a)) == pytest.approx(
        Polygon(a).distance(Polygon(b)), abs=TOL
    )


def test_polygon_distance_hand_computed() -> None:
    a = convex_polygon([[0, 0], [1, 0], [1, 1], [0, 1]])
    assert float(polygon_distance(a, a + [3, 0])) == pytest.approx(2.0)
    assert float(polygon_distance(a, a + [4, 5])) == pytest.approx(5.0)
    assert float(polygon_distance(a, a + [0.5, 0.5])) == 0.0
    assert float(polygon_distance(a, a + [1, 0])) == 0.0  # touching


def test_batched_equals_elementwise() -> None:
    rng = np.random.default_rng(1)
    shape = (4, 6)
    ca = footprint_corners(
        *(rng.uniform(-5, 5, size=shape) for _ in range(3)), 4.5, 1.8
    )
    cb = footprint_corners(
        *(rng.uniform(-5, 5, size=shape) for _ in range(3)), 4.5, 1.8
    )
    hit, m = overlap_margin(ca, cb)
    d = polygon_distance(ca, cb)
    assert hit.shape == m.shape == d.shape == shape
    for idx in np.ndindex(*shape):
        h1, m1 = overlap_margin(ca[idx], cb[idx])
        assert m[idx] == m1 and hit[idx] == h1
        assert d[idx] == pytest.approx(
            float(polygon_distance(ca[idx], cb[idx])), abs=1e-12
        )
        assert hit[idx] == (
            Polygon(ca[idx]).intersection(Polygon(cb[idx])).area > 1e-12
        )


# --- fast special cases: rectangle vs box, rectangle vs rectangle ------------------------------


@st.composite
def boxes(draw: st.DrawFn) -> tuple[float, float, float, float]:
    x0, y0 = draw(coord), draw(coord)
    return x0, x0 + draw(size), y0, y0 + draw(size)


def _box_poly(b):
    x_min, x_max, y_min, y_max = b
    return np.array([[x_min, y_min], [x_max, y_min], [x_max, y_max], [x_min, y_max]])


@fast
@given(rectangles(), boxes())
def test_box_overlap_equals_general_and_shapely(rect: np.ndarray, box) -> None:
    hit, margin = box_overlap_margin(rect, *box)
    hit_g, margin_g = overlap_margin(rect, _box_poly(box))
    assert bool(hit) == bool(hit_g)  # exactly, also at the boundary
    assert float(margin) == pytest.approx(float(margin_g), abs=1e-9)
    ra, pb = Polygon(rect), Polygon(_box_poly(box))
    if abs(float(margin)) > 1e-7:
        assert bool(hit) == (ra.intersects(pb) and ra.intersection(pb).area > 1e-12)


@fast
@given(rectangles(), rectangles())
def test_rect_overlap_equals_general_and_shapely(a: np.ndarray, b: np.ndarray) -> None:
    hit, margin = rect_overlap_margin(a, b)
    hit_g, margin_g = overlap_margin(a, b)
    assert bool(hit) == bool(hit_g)
    assert float(margin) == pytest.approx(float(margin_g), abs=1e-9)
    assert bool(rects_collide(a, b)) == bool(footprints_collide(a, b))
    ra, rb = Polygon(a), Polygon(b)
    if abs(float(margin)) > 1e-7:
        assert bool(hit) == (ra.intersects(rb) and ra.intersection(rb).area > 1e-12)


@fast
@given(rectangles(), st.sampled_from([0.0, 1.0, -1.0, 2.5]), st.integers(0, 3))
def test_fast_paths_exact_at_touching(rect: np.ndarray, gap: float, side: int) -> None:
    """Boxes and rectangles placed exactly touching (or overlapping / apart by ``gap``)."""
    xs, ys = rect[:, 0], rect[:, 1]
    w = 3.0
    box = [
        (xs.max() - gap, xs.max() - gap + w, -5.0, 5.0),
        (xs.min() + gap - w, xs.min() + gap, -5.0, 5.0),
        (-30.0, 30.0, ys.max() - gap, ys.max() - gap + w),
        (-30.0, 30.0, ys.min() + gap - w, ys.min() + gap),
    ][side]
    assert bool(box_overlap_margin(rect, *box)[0]) == bool(overlap_margin(rect, _box_poly(box))[0])
    other = rect + [[xs.max() - xs.min() - gap, 0.0]]
    assert bool(rect_overlap_margin(rect, other)[0]) == bool(overlap_margin(rect, other)[0])


def test_fast_paths_batched_and_broadcasting() -> None:
    rng = np.random.default_rng(3)
    shape = (64, 3)
    ca = footprint_corners(*(rng.uniform(-6, 6, size=shape) for _ in range(3)), 4.5, 1.8)
    cb = footprint_corners(*(rng.uniform(-6, 6, size=shape) for _ in range(3)), 4.5, 1.8)
    hit, m = rect_overlap_margin(ca, cb)
    hit_g, m_g = overlap_margin(ca, cb)
    np.testing.assert_array_equal(hit, hit_g)
    np.testing.assert_allclose(m, m_g, atol=1e-12)
    hit, m = rect_overlap_margin(ca, cb[:1, :1])  # broadcasting
    np.testing.assert_array_equal(hit, overlap_margin(ca, cb[:1, :1])[0])
    box = (-1.0, 2.0, -0.5, 3.0)
    hit, m = box_overlap_margin(ca, *box)
    hit_g, m_g = overlap_margin(ca, _box_poly(box))
    assert hit.shape == shape
    np.testing.assert_array_equal(hit, hit_g)
    np.testing.assert_allclose(m, m_g, atol=1e-12)
    for idx in np.ndindex(*shape):  # batched equals elementwise, bit for bit
        assert box_overlap_margin(ca[idx], *box)[1] == m[idx]


def test_axis_aligned_box_detection() -> None:
    sq = _box_poly((0.0, 2.0, -1.0, 1.0))
    assert axis_aligned_box(sq) == (0.0, 2.0, -1.0, 1.0)
    assert axis_aligned_box(sq[::-1]) == (0.0, 2.0, -1.0, 1.0)
    assert axis_aligned_box(sq[[0, 2, 1, 3]]) is None  # not a cycle of edges
    assert axis_aligned_box(convex_polygon([[0, 0], [2, 0], [2, 1], [0, 2]])) is None
    assert axis_aligned_box(convex_polygon([[1, 0], [2, 1], [1, 2], [0, 1]])) is None
    assert axis_aligned_box(convex_polygon([[0, 0], [1, 0], [0, 1]])) is None
