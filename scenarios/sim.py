"""Batched kinematic bicycle model (numpy only, no torch).

State arrays have shape ``(B, N)``: ``B`` parallel worlds, ``N`` vehicles each.

Units: positions, lengths, widths and wheelbases [m]; heading [rad],
counter-clockwise from +x and not wrapped; speed [m/s]; acceleration [m/s^2];
steering angle [rad]; time step [s].

Dynamics (seed paper Eq. 1), with ``(x, y)`` the centre of the rear axle and ``L``
the wheelbase::

    x' = v cos(theta)    y' = v sin(theta)    theta' = v tan(delta) / L    v' = a

Defaults: ``L = 2.8`` m (:data:`WHEELBASE`), ``dt = 0.02`` s (:data:`DT`).

Hot path: :func:`step_inplace` updates a :class:`BatchState` in place, allocating
nothing after the first call (scratch buffers live on the state). Collision,
off-road and region checks use :mod:`tsc_core.evaluation.geometry` on all footprints at once.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike, NDArray

from tsc_core.evaluation.geometry import box_overlap_margin, footprint_corners, rects_collide

__all__ = [
    "DEFAULT_LIMITS",
    "DT",
    "LENGTH",
    "WHEELBASE",
    "WIDTH",
    "BatchState",
    "VehicleLimits",
    "footprints",
    "in_box",
    "offroad",
    "pairwise_collisions",
    "step",
    "step_inplace",
]

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]

WHEELBASE: float = 2.8
"""Default wheelbase L [m]."""
DT: float = 0.02
"""Default integration time step [s]."""
LENGTH: float = 4.5
"""Default vehicle length [m]."""
WIDTH: float = 1.8
"""Default vehicle width [m]."""


@dataclass(frozen=True)
class VehicleLimits:
    """Actuator and speed limits; actions are clipped to them in :func:`step`.

    Attributes:
        a_min, a_max: acceleration range [m/s^2], ``a_min < a_max``.
        delta_max: steering angle bound [rad], steering is clipped to
            ``[-delta_max, delta_max]``, ``0 < delta_max < pi/2``.
        v_min, v_max: speed range [m/s], ``0 <= v_min <= v_max``.
    """

    a_min: float = -6.0
    a_max: float = 3.0
    delta_max: float = 0.5
    v_min: float = 0.0
    v_max: float = 40.0

    def __post_init__(self) -> None:
        values = (self.a_min, self.a_max, self.delta_max, self.v_min, self.v_max)
        if not all(isinstance(v, (int, float)) and math.isfinite(v) for v in values):
            raise ValueError(f"limits must be finite numbers: {self}")
        if not self.a_min < self.a_max:
            raise ValueError(f"need a_min < a_max, got {self.a_min}, {self.a_max}")
        if not 0.0 < self.delta_max < math.pi / 2:
            raise ValueError(f"need 0 < delta_max < pi/2, got {self.delta_max}")
        if not 0.0 <= self.v_min <= self.v_max:
            raise ValueError(
                f"need 0 <= v_min <= v_max, got {self.v_min}, {self.v_max}"
            )


DEFAULT_LIMITS = VehicleLimits()
"""The paper's limits: a in [-6, 3] m/s^2, |delta| <= 0.5 rad, v in [0, 40] m/s."""

_FIELDS = ("x", "y", "heading", "v", "length", "width", "wheelbase")


@dataclass(eq=False)
class BatchState:
    """State of ``N`` vehicles in each of ``B`` worlds; every field is float64 ``(B, N)``.

    Attributes:
        x, y: rear-axle centre [m].
        heading: yaw [rad], not wrapped.
        v: speed [m/s].
        length, width: footprint size [m] (defaults :data:`LENGTH`, :data:`WIDTH`).
        wheelbase: L [m] (default :data:`WHEELBASE`).

    The arrays are owned (copied on construction; a size that does not broadcast to
    ``x.shape`` raises ValueError) and mutated in place by
    :func:`step_inplace`. Scratch buffers for the step are private and not copied.
    """

    x: FloatArray
    y: FloatArray
    heading: FloatArray
    v: FloatArray
    length: FloatArray = None  # type: ignore[assignment]
    width: FloatArray = None  # type: ignore[assignment]
    wheelbase: FloatArray = None  # type: ignore[assignment]
    _scratch: tuple[FloatArray, FloatArray] | None = field(
        default=None, init=False, repr=False
    )

    def __post_init__(self) -> None:
        x = np.asarray(self.x, dtype=np.float64)
        if x.ndim != 2:
            raise ValueError(
                f"state arrays must have shape (B, N), got x.shape={x.shape}"
            )
        defaults = {"length": LENGTH, "width": WIDTH, "wheelbase": WHEELBASE}
        for name in _FIELDS:
            value = getattr(self, name)
            if value is None:
                value = defaults[name]
            arr = np.array(
                np.broadcast_to(np.asarray(value, dtype=np.float64), x.shape)
            )
            setattr(self, name, arr)
        if (
            np.any(self.wheelbase <= 0)
            or np.any(self.length <= 0)
            or np.any(self.width <= 0)
        ):
            raise ValueError("length, width and wheelbase must be positive")

    @classmethod
    def zeros(cls, B: int, N: int) -> BatchState:
        """All vehicles at the origin, heading 0, at rest, default sizes."""
        z = np.zeros((B, N))
        return cls(x=z, y=z, heading=z, v=z)

    @property
    def shape(self) -> tuple[int, int]:
        """``(B, N)``."""
        return self.x.shape  # type: ignore[return-value]

    def copy(self) -> BatchState:
        """Deep copy of the state arrays (scratch buffers are not shared)."""
        return BatchState(**{name: getattr(self, name) for name in _FIELDS})

    def select(self, index: ArrayLike | slice | int) -> BatchState:
        """Sub-batch of worlds: ``index`` is a ``(B,)`` boolean mask, integer indices or a
        slice over the batch axis. An integer keeps the batch axis (result ``(1, N)``).
        Returns a copy."""
        if isinstance(index, (int, np.integer)):
            index = [int(index)]
        return BatchState(**{name: getattr(self, name)[index] for name in _FIELDS})

    def footprints(self) -> FloatArray:
        """Footprint corners ``(B, N, 4, 2)`` [m]; see :func:`tsc_core.evaluation.geometry.footprint_corners`."""
        return footprint_corners(
            self.x, self.y, self.heading, self.length, self.width, self.wheelbase
        )

    def _buffers(self) -> tuple[FloatArray, FloatArray]:
        if self._scratch is None or self._scratch[0].shape != self.x.shape:
            self._scratch = (np.empty(self.x.shape), np.empty(self.x.shape))
        return self._scratch


def step(
    state: BatchState,
    accel: ArrayLike,
    steer: ArrayLike,
    dt: float = DT,
    limits: VehicleLimits = DEFAULT_LIMITS,
    out: BatchState | None = None,
) -> BatchState:
    """Advance every vehicle by one time step of the kinematic bicycle model.

    Actions are clipped first: ``a = clip(accel, a_min, a_max)`` [m/s^2],
    ``delta = clip(steer, -delta_max, delta_max)`` [rad]; both broadcast to ``(B, N)``.

    Integration scheme: explicit (forward) Euler of Eq. 1, every derivative taken at
    the current state, then the speed is clipped::

        x_next     = x + v cos(theta) dt
        y_next     = y + v sin(theta) dt
        theta_next = theta + v tan(delta) / L dt
        v_next     = clip(v + a dt, v_min, v_max)

    At ``dt = 0.02`` s its error is far below what the charts resolve (a constant-steer
    circle comes out with radius ``L / tan(delta)`` to a relative ``(omega dt)^2 / 24``),
    it is deterministic, and elementwise, so a batch of worlds equals separate runs bit
    for bit.

    Args:
        state: current state (not modified unless ``out is state``).
        accel, steer: actions, broadcastable to ``(B, N)``.
        dt: time step [s], > 0.
        limits: actuator and speed limits.
        out: state to write into (may be ``state`` itself); sizes are copied over.
            With ``out`` given nothing is allocated after the first call.

    Returns:
        ``out``, or a new :class:`BatchState` when ``out`` is None.
    """
    if out is None:
        out = state.copy()
    elif out is not state:
        if out.shape != state.shape:
            raise ValueError(f"out has shape {out.shape}, state has {state.shape}")
        np.copyto(out.length, state.length)
        np.copyto(out.width, state.width)
        np.copyto(out.wheelbase, state.wheelbase)
    rate, disp = out._buffers()
    x, y, heading, v = state.x, state.y, state.heading, state.v
    # Order matters when out is state: read x, y, heading, v before overwriting them.
    # np.maximum / np.minimum with out= equal np.clip bit for bit (and skip its Python wrapper)
    np.maximum(steer, -limits.delta_max, out=rate)
    np.minimum(rate, limits.delta_max, out=rate)
    np.tan(rate, out=rate)
    rate *= v
    rate /= state.wheelbase
    rate *= dt  # heading increment [rad]
    np.cos(heading, out=disp)
    disp *= v
    disp *= dt
    np.add(x, disp, out=out.x)
    np.sin(heading, out=disp)
    disp *= v
    disp *= dt
    np.add(y, disp, out=out.y)
    np.add(heading, rate, out=out.heading)
    np.maximum(accel, limits.a_min, out=disp)
    np.minimum(disp, limits.a_max, out=disp)
    disp *= dt
    np.add(v, disp, out=out.v)
    np.maximum(out.v, limits.v_min, out=out.v)
    np.minimum(out.v, limits.v_max, out=out.v)
    return out


def step_inplace(
    state: BatchState,
    accel: ArrayLike,
    steer: ArrayLike,
    dt: float = DT,
    limits: VehicleLimits = DEFAULT_LIMITS,
) -> None:
    """The hot path: :func:`step` with ``out=state``, updating ``state`` in place."""
    step(state, accel, steer, dt, limits, out=state)


def footprints(state: BatchState) -> FloatArray:
    """Footprint corners of all vehicles, ``(B, N, 4, 2)`` [m]."""
    return state.footprints()


def pairwise_collisions(state: BatchState) -> BoolArray:
    """``(B, N)``: vehicle's footprint interior overlaps some other vehicle's in its world.

    Each unordered pair is tested once: a bounding-circle broad phase (centre distance
    below the sum of half-diagonals) selects candidates, which are then tested
    exactly with :func:`tsc_core.evaluation.geometry.rects_collide` (equal to ``footprints_collide``; touching footprints
    do not collide).
    """
    B, N = state.shape
    if N < 2:
        return np.zeros((B, N), dtype=bool)
    i, j = np.triu_indices(N, k=1)
    corners = state.footprints()  # (B, N, 4, 2)
    centre = corners.mean(axis=-2)  # (B, N, 2)
    radius = 0.5 * np.hypot(state.length, state.width)  # (B, N)
    gap = np.linalg.norm(centre[:, i] - centre[:, j], axis=-1)  # (B, P)
    near = gap < radius[:, i] + radius[:, j]
    b, p = np.nonzero(near)
    pair = np.zeros(near.shape, dtype=bool)
    pair[b, p] = rects_collide(corners[b, i[p]], corners[b, j[p]])
    hit = np.zeros((B, N, N), dtype=bool)
    hit[:, i, j] = pair
    hit[:, j, i] = pair
    return hit.any(axis=-1)


def offroad(state: BatchState, y_min: float, y_max: float) -> BoolArray:
    """``(B, N)``: footprint not inside the road strip ``y_min <= y <= y_max`` [m].

    A footprint touching the edge from inside counts as on the road.
    """
    cy = state.footprints()[..., 1]
    return (cy.min(axis=-1) < y_min) | (cy.max(axis=-1) > y_max)


def in_box(state: BatchState, box: tuple[float, float, float, float]) -> BoolArray:
    """``(B, N)``: footprint interior overlaps the axis-aligned box
    ``(x_min, x_max, y_min, y_max)`` [m] (touching does not count)."""
    x_min, x_max, y_min, y_max = (float(b) for b in box)
    if not (x_min < x_max and y_min < y_max):
        raise ValueError(f"box must have x_min < x_max and y_min < y_max, got {box}")
    return box_overlap_margin(state.footprints(), x_min, x_max, y_min, y_max)[0]
