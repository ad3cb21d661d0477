"""One sample of the batched core: footprints, safety flags, atom margins, letters, observations.

Owns the evaluation of the worlds' current state that :class:`scenarios.base.ScenarioCore` runs
at every sample (:func:`compute`): the footprint corners (as :func:`tsc_core.evaluation.geometry.footprint_corners`,
same operations in the same order), collisions (bounding-circle broad phase on the rear axles, the
exact rectangle test on candidates), leaving the road, blocked areas, the atoms / views / letters
of every chart (:class:`tsc_core.evaluation.letters.Letters`), and the clipped observations with their
out-of-bounds flag, written into preallocated work buffers (:class:`Scratch`).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from tsc_core.evaluation.geometry import overlap_margin, rects_collide

from .follower import follower_features

__all__ = ["PolyOverlap", "Scratch", "compute", "reduce_last"]


_U0 = np.array([-1.0, 1.0, 1.0, -1.0])  # footprint corners in (length/2, width/2) units: x
_U1 = np.array([-1.0, -1.0, 1.0, 1.0])  # and y (tsc_core.evaluation.geometry._UNIT_CORNERS)


class Scratch:
    """Work buffers of one sample evaluation for ``b`` worlds (reused every step for the full batch)."""

    def __init__(self, b: int, n: int, n_atoms: int, n_obs: int, n_extra: int = 0) -> None:
        self.c, self.s, self.h, self.lo = (np.empty((b, n)) for _ in range(4))
        self.bt = np.empty((b, n), dtype=bool)
        self.A, self.ly, self.t1 = (np.empty((b, n, 4)) for _ in range(3))
        self.corners = np.empty((b, n, 4, 2))
        self.cx, self.cy = self.corners[..., 0], self.corners[..., 1]
        if n >= 2:
            self.dd, self.dd2 = np.empty((b, n, n)), np.empty((b, n, n))
            self.near = np.empty((b, n, n), dtype=bool)
        else:
            self.dd = self.dd2 = self.near = None
        self.F = np.zeros((3, b, n), dtype=bool)  # collision, offroad, blocked
        self.M = np.zeros((b, n_atoms + 7 * n + n_extra))  # atom margins, the flat state, follower features
        self.values = np.empty((b, n_atoms), dtype=bool)
        self.raw, self.clip = np.empty((b, n_obs)), np.empty((b, n_obs))
        self.ob1, self.ob2 = np.empty((b, n_obs), dtype=bool), np.empty((b, n_obs), dtype=bool)
        self.oob = np.zeros(b, dtype=bool)
        self.any_n = np.zeros(b, dtype=bool)


def reduce_last(op: np.ufunc, a: np.ndarray, out: np.ndarray) -> np.ndarray:
    """``op.reduce(a, axis=-1, out=out)`` for an exact op (min, max, or): a reduce call for small
    batches, a chain of elementwise calls for large ones (numpy reduces a short last axis slowly)."""
    if a.shape[0] < max(64, 8 * a.shape[-1]) or a.shape[-1] < 2:
        return op.reduce(a, axis=-1, out=out)
    op(a[..., 0], a[..., 1], out=out)
    for k in range(2, a.shape[-1]):
        op(out, a[..., k], out=out)
    return out


class PolyOverlap:
    """Footprints overlapping a general convex region (:func:`tsc_core.evaluation.geometry.overlap_margin`)."""

    def __init__(self, poly: np.ndarray) -> None:
        self.poly = poly

    def __call__(self, corners: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return overlap_margin(corners, self.poly)


def compute(core: Any, buf: np.ndarray, S: Scratch) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Flags (into ``S.F``), margins (``S.M``), out-of-bounds (``S.oob``) of the worlds in ``buf``
    ``(b, 7, N)``; returns (view values, letters, observations float32 (b, d))."""
    x, y = buf[:, 0], buf[:, 1]
    # footprints, as tsc_core.evaluation.geometry.footprint_corners (same operations, same order)
    c, s_, A, ly, t1 = S.c, S.s, S.A, S.ly, S.t1
    np.cos(buf[:, 2], out=c)
    np.sin(buf[:, 2], out=s_)
    np.multiply(buf[:, 4], 0.5, out=S.h)
    np.multiply(S.h[..., None], _U0, out=A)
    np.multiply(buf[:, 6], 0.5, out=S.h)
    np.add(S.h[..., None], A, out=A)
    np.multiply(buf[:, 5], 0.5, out=S.h)
    np.multiply(S.h[..., None], _U1, out=ly)
    c4, s4 = c[..., None], s_[..., None]
    cx, cy = S.cx, S.cy
    np.multiply(c4, A, out=t1)
    np.add(x[..., None], t1, out=cx)
    np.multiply(s4, ly, out=t1)
    np.subtract(cx, t1, out=cx)
    np.multiply(s4, A, out=t1)
    np.add(y[..., None], t1, out=cy)
    np.multiply(c4, ly, out=t1)
    np.add(cy, t1, out=cy)
    corners, F = S.corners, S.F
    # collisions: bounding-circle broad phase on the rear axles, exact test on candidates
    F[0] = False
    if S.dd is not None:
        np.subtract(x[:, :, None], x[:, None, :], out=S.dd)
        np.subtract(y[:, :, None], y[:, None, :], out=S.dd2)
        np.hypot(S.dd, S.dd2, out=S.dd)
        np.less(S.dd, core._near_gap, out=S.near)
        S.near &= core._upper
        if S.near.any():
            w, i, j = np.nonzero(S.near)
            hit = rects_collide(corners[w, i], corners[w, j])
            F[0][w[hit], i[hit]] = True
            F[0][w[hit], j[hit]] = True
    # off the road
    y_min, y_max = core.scenario.road
    reduce_last(np.minimum, cy, S.lo)
    np.less(S.lo, y_min, out=F[1])
    reduce_last(np.maximum, cy, S.lo)
    np.greater(S.lo, y_max, out=S.bt)
    F[1] |= S.bt
    known = {}
    if core._blocked_fns:
        F[2] = False
        for name, fn in zip(core.scenario.blocked_regions, core._blocked_fns):
            known[("overlaps", name)] = ov = fn(corners)
            F[2] |= ov[0]
    lt = core._bundle.letters
    na = len(lt.atoms)
    flat = buf.reshape(buf.shape[0], -1)
    _, _, view_values, letters = lt.evaluate(flat, corners, core.signals, known, S.M[:, :na], S.values)
    # observations: margins and state columns (and follower features), clipped into the box
    S.M[:, na : na + flat.shape[1]] = flat
    if core._n_extra:
        feats = follower_features(cx, cy, y, buf[:, 2], buf[:, 3], core._followers, core.scenario.lanes)
        S.M[:, na + flat.shape[1] :] = feats.reshape(feats.shape[0], -1)
    raw = S.M.take(core._obs_all, axis=1, out=S.raw)
    np.less(raw, core._obs_lo, out=S.ob1)
    np.greater(raw, core._obs_hi, out=S.ob2)
    S.ob1 |= S.ob2
    reduce_last(np.logical_or, S.ob1, S.oob)
    np.maximum(raw, core._obs_lo, out=S.clip)
    np.minimum(S.clip, core._obs_hi, out=S.clip)
    return view_values, letters, S.clip.astype(np.float32)
