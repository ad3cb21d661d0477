"""scenarios.sim: hand-computed steps, analytic trajectories, batching, collisions."""

from __future__ import annotations

import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from scenarios.sim import (
    DT,
    WHEELBASE,
    BatchState,
    VehicleLimits,
    footprints,
    in_box,
    offroad,
    pairwise_collisions,
    step,
    step_inplace,
)
from tsc_core.evaluation.geometry import footprints_collide


def single(x: float, y: float, heading: float, v: float, **kw: float) -> BatchState:
    return BatchState(
        x=[[x]],
        y=[[y]],
        heading=[[heading]],
        v=[[v]],
        **{k: [[val]] for k, val in kw.items()},
    )


def test_limits_validation() -> None:
    VehicleLimits()
    for bad in (
        {"a_min": 1.0, "a_max": 0.0},
        {"delta_max": 0.0},
        {"delta_max": 2.0},
        {"v_min": -1.0},
        {"v_min": 5.0, "v_max": 4.0},
        {"a_max": float("nan")},
    ):
        with pytest.raises(ValueError):
            VehicleLimits(**bad)
    with pytest.raises(AttributeError):
        VehicleLimits().a_max = 1.0  # type: ignore[misc]


def test_state_construction() -> None:
    s = BatchState.zeros(3, 2)
    assert s.shape == (3, 2)
    np.testing.assert_array_equal(s.length, 4.5)
    np.testing.assert_array_equal(s.width, 1.8)
    np.testing.assert_array_equal(s.wheelbase, 2.8)
    s.x[0, 0] = 1.0
    assert s.y[0, 0] == 0.0  # fields do not alias each other
    with pytest.raises(ValueError):
        BatchState(x=[1.0], y=[1.0], heading=[0.0], v=[0.0])
    with pytest.raises(ValueError):
        BatchState(x=[[1.0]], y=[[1.0]], heading=[[0.0]], v=[[0.0]], wheelbase=[[0.0]])


def test_copy_and_select() -> None:
    s = BatchState.zeros(4, 2)
    s.x[:] = np.arange(4)[:, None]
    c = s.copy()
    c.x += 10
    assert s.x[1, 0] == 1.0
    sub = s.select(np.array([True, False, True, False]))
    assert sub.shape == (2, 2)
    np.testing.assert_array_equal(sub.x[:, 0], [0, 2])
    assert s.select(3).shape == (1, 2) and s.select(3).x[0, 0] == 3
    np.testing.assert_array_equal(s.select([3, 1]).x[:, 0], [3, 1])
    sub.x += 100
    assert s.x[0, 0] == 0.0  # select copies


def test_hand_computed_step() -> None:
    s = single(1.0, 2.0, 0.3, 10.0)
    a, d, dt = 2.0, 0.1, 0.02
    n = step(s, [[a]], [[d]], dt)
    assert n.x[0, 0] == pytest.approx(1.0 + 10.0 * math.cos(0.3) * dt, abs=1e-14)
    assert n.y[0, 0] == pytest.approx(2.0 + 10.0 * math.sin(0.3) * dt, abs=1e-14)
    assert n.heading[0, 0] == pytest.approx(
        0.3 + 10.0 * math.tan(0.1) / WHEELBASE * dt, abs=1e-14
    )
    assert n.v[0, 0] == pytest.approx(10.0 + a * dt, abs=1e-14)
    assert s.x[0, 0] == 1.0  # input untouched
    # in place gives the same numbers bit for bit
    step_inplace(s, a, d, dt)
    for name in ("x", "y", "heading", "v"):
        assert getattr(s, name)[0, 0] == getattr(n, name)[0, 0]


def test_step_out_argument() -> None:
    rng = np.random.default_rng(0)
    s = BatchState(
        *(rng.uniform(0, 10, size=(3, 4)) for _ in range(4)),
        length=rng.uniform(3, 6, size=(3, 4)),
    )
    out = BatchState.zeros(3, 4)
    a, d = rng.normal(size=(3, 4)), rng.normal(size=(3, 4))
    ref = step(s, a, d)
    got = step(s, a, d, out=out)
    assert got is out
    for name in ("x", "y", "heading", "v", "length", "width", "wheelbase"):
        np.testing.assert_array_equal(getattr(out, name), getattr(ref, name))
    ids = [id(getattr(out, n)) for n in ("x", "y", "heading", "v")] + [
        id(b) for b in out._buffers()
    ]
    step(s, a, d, out=out)  # second call reuses every buffer
    assert ids == [id(getattr(out, n)) for n in ("x", "y", "heading", "v")] + [
        id(b) for b in out._buffers()
    ]


def test_straight_line() -> None:
    s = single(0.0, 1.0, math.pi / 4, 10.0)
    for _ in range(100):
        step_inplace(s, 0.0, 0.0)
    d = 10.0 * 100 * DT
    assert s.x[0, 0] == pytest.approx(d / math.sqrt(2), rel=1e-12)
    assert s.y[0, 0] == pytest.approx(1.0 + d / math.sqrt(2), rel=1e-12)
    assert s.heading[0, 0] == math.pi / 4 and s.v[0, 0] == 10.0


def test_constant_acceleration_distance() -> None:
    s = single(0.0, 0.0, 0.0, 0.0)
    n = 50
    for _ in range(n):
        step_inplace(s, 2.0, 0.0)
    assert s.v[0, 0] == pytest.approx(2.0 * n * DT, rel=1e-12)
    # explicit Euler: x_n = a dt^2 n (n - 1) / 2
    assert s.x[0, 0] == pytest.approx(2.0 * DT**2 * n * (n - 1) / 2, rel=1e-12)


@pytest.mark.parametrize("delta", [0.05, 0.2, 0.5])
def test_constant_steer_circle(delta: float) -> None:
    v = 8.0
    s = single(0.0, 0.0, 0.0, v)
    radius = WHEELBASE / math.tan(delta)
    steps = int(2 * math.pi * radius / (v * DT)) + 1  # one full lap
    pts = np.empty((steps, 2))
    for k in range(steps):
        step_inplace(s, 0.0, delta)
        pts[k] = s.x[0, 0], s.y[0, 0]
    # least-squares circle fit: x^2 + y^2 = 2 cx x + 2 cy y + c
    A = np.column_stack([2 * pts, np.ones(steps)])
    cx, cy, c = np.linalg.lstsq(A, (pts**2).sum(axis=1), rcond=None)[0]
    r_fit = math.sqrt(c + cx**2 + cy**2)
    spread = np.ptp(np.hypot(pts[:, 0] - cx, pts[:, 1] - cy))
    omega_dt = v * math.tan(delta) / WHEELBASE * DT
    # Euler steps are equal chords turning by omega dt: a regular polygon of
    # circumradius v dt / (2 sin(omega dt / 2)) = radius (1 + (omega dt)^2 / 24 + ...).
    assert r_fit == pytest.approx(v * DT / (2 * math.sin(omega_dt / 2)), rel=1e-9)
    assert r_fit == pytest.approx(radius, rel=omega_dt**2 / 20)
    assert spread < 1e-9 * radius
    assert s.heading[0, 0] == pytest.approx(steps * omega_dt, rel=1e-12)


def test_clipping() -> None:
    lim = VehicleLimits()
    s = BatchState(
        x=np.zeros((1, 4)),
        y=np.zeros((1, 4)),
        heading=np.zeros((1, 4)),
        v=[[10.0, 10.0, 0.05, 39.99]],
    )
    n = step(s, [[100.0, -100.0, -6.0, 3.0]], [[5.0, -5.0, 0.0, 0.0]], DT, lim)
    np.testing.assert_allclose(n.v[0], [10.0 + 3.0 * DT, 10.0 - 6.0 * DT, 0.0, 40.0])
    w = 10.0 * math.tan(0.5) / WHEELBASE * DT
    np.testing.assert_allclose(n.heading[0], [w, -w, 0.0, 0.0])
    slow = VehicleLimits(v_min=1.0, v_max=2.0, delta_max=0.1)
    m = step(s, 0.0, 1.0, DT, slow)
    np.testing.assert_allclose(m.v[0], [2.0, 2.0, 1.0, 2.0])
    np.testing.assert_allclose(m.heading[0, :2], 10.0 * math.tan(0.1) / WHEELBASE * DT)


def test_batch_equals_separate_runs_bitwise() -> None:
    rng = np.random.default_rng(42)
    B, N, T = 7, 5, 60
    init = [rng.uniform(-50, 50, size=(B, N)) for _ in range(3)] + [
        rng.uniform(0, 30, size=(B, N))
    ]
    sizes = {
        "length": rng.uniform(3, 6, (B, N)),
        "width": rng.uniform(1.5, 2.2, (B, N)),
        "wheelbase": rng.uniform(2, 3.5, (B, N)),
    }
    accel = rng.uniform(-10, 10, size=(T, B, N))
    steer = rng.uniform(-1, 1, size=(T, B, N))
    batch = BatchState(*init, **sizes)
    worlds = [batch.select(b) for b in range(B)]
    for t in range(T):
        step_inplace(batch, accel[t], steer[t])
        for b, w in enumerate(worlds):
            step_inplace(w, accel[t, b : b + 1], steer[t, b : b + 1])
    for b, w in enumerate(worlds):
        for name in ("x", "y", "heading", "v"):
            np.testing.assert_array_equal(getattr(batch, name)[b], getattr(w, name)[0])


def test_pairwise_collisions() -> None:
    # world 0: cars 0 and 1 overlap nose-to-tail, car 2 far away.
    # world 1: cars side by side with a 0.2 m gap, car 2 crossing car 1.
    x = np.array([[0.0, 4.0, 50.0], [0.0, 0.0, 1.4]])
    y = np.array([[0.0, 0.0, 0.0], [0.0, 2.0, 0.0]])
    h = np.array([[0.0, 0.0, 0.0], [0.0, 0.0, math.pi / 2]])
    s = BatchState(x, y, h, np.zeros((2, 3)))
    np.testing.assert_array_equal(
        pairwise_collisions(s), [[True, True, False], [True, True, True]]
    )
    s.y[1, 2] = -10.0
    np.testing.assert_array_equal(pairwise_collisions(s)[1], [False, False, False])
    # exactly touching (bumper to bumper) is not a collision
    t = BatchState([[0.0, 4.5]], [[0.0, 0.0]], [[0.0, 0.0]], [[0.0, 0.0]])
    assert not pairwise_collisions(t).any()
    assert pairwise_collisions(BatchState.zeros(3, 1)).shape == (3, 1)
    assert not pairwise_collisions(BatchState.zeros(3, 1)).any()


def test_pairwise_collisions_vs_all_pairs() -> None:
    """Broad phase + exact test agrees with the exact test on every ordered pair."""
    rng = np.random.default_rng(3)
    B, N = 200, 6
    s = BatchState(
        rng.uniform(0, 15, (B, N)),
        rng.uniform(0, 8, (B, N)),
        rng.uniform(-3, 3, (B, N)),
        np.zeros((B, N)),
        length=rng.uniform(2, 6, (B, N)),
        width=rng.uniform(1, 3, (B, N)),
    )
    c = s.footprints()
    full = footprints_collide(c[:, :, None], c[:, None, :])
    full[:, np.arange(N), np.arange(N)] = False
    expected = full.any(axis=-1)
    assert 0.2 < expected.mean() < 0.9  # both outcomes exercised
    np.testing.assert_array_equal(pairwise_collisions(s), expected)


def test_offroad_and_in_box() -> None:
    # width 1.8: a car at y = 0.9 heading 0 touches y = 0 from above.
    s = BatchState(
        [[0.0, 0.0, 0.0, 0.0]],
        [[0.9, 2.0, 0.5, 2.0]],
        [[0.0, 0.0, 0.0, math.pi / 2]],
        np.zeros((1, 4)),
    )
    np.testing.assert_array_equal(offroad(s, 0.0, 4.0), [[False, False, True, True]])
    c = footprints(s)
    assert c.shape == (1, 4, 4, 2)
    # car 3 points up: its front reaches y = 2 + 1.4 + 2.25 = 5.65
    assert c[0, 3, :, 1].max() == pytest.approx(5.65)
    # box in front of car 0: its front bumper is at x = 1.4 + 2.25 = 3.65
    np.testing.assert_array_equal(
        in_box(s, (3.0, 10.0, 0.0, 1.0)), [[True, False, True, False]]
    )
    np.testing.assert_array_equal(
        in_box(s, (3.65, 10.0, -10.0, 10.0)), [[False, False, False, False]]
    )
    with pytest.raises(ValueError):
        in_box(s, (1.0, 0.0, 0.0, 1.0))


def test_sim_does_not_import_torch() -> None:
    code = (
        "import sys, scenarios.sim; assert 'torch' not in sys.modules, 'torch imported'"
    )
    root = Path(__file__).resolve().parents[1]
    subprocess.run([sys.executable, "-c", code], check=True, cwd=root)
