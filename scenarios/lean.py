"""The lean ``B = 1`` step: one world's dynamics and sample in Python floats, equal to the batched path.

Owns :class:`LeanStep`, which :class:`scenarios.base.ScenarioCore` uses when it steps a single
world (the PettingZoo env): at ``B = 1`` a step of the batched path is about a hundred numpy
calls on arrays of two or three elements, so their fixed cost dominates. Here the kinematic
bicycle step, the footprint corners, collisions, leaving the road, blocked areas, the geometric
and the compiled non-linear atoms (:meth:`tsc_core.letters.Letters.evaluate_one`) and the
follower features are computed on Python floats with the same IEEE operations in the same order
as the numpy code (``np.minimum`` / ``np.maximum`` as :func:`tsc_core.scalar_geometry.mn` /
``mx``; square roots by ``math.sqrt``, correctly rounded as ``np.sqrt``); the transcendental
functions (cos, sin, tan) stay numpy calls on the same arrays as the batched path, and the linear
atoms, views, letters and observations keep their few vectorised numpy calls. Results are equal
to the batched path bit for bit (``tests/test_lean_step.py`` compares observations, rewards,
terms, flags, margins, letters, monitor states and verdicts over seeded episodes of every
registered scenario); where they could differ (a non-finite or huge state, a degenerate
footprint, a margin within rounding of 0) the step falls back to the batched code.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from tsc_core.geometry import _REFINE_REL, rects_collide
from tsc_core.letters import BoxOverlap
from tsc_core.scalar_geometry import box_consts, box_margin_pre, extents, mn, mx, needs_refine, rect_axes, rect_margin

from .follower import FEATURE_BOX, FEATURES, GAP_CAP
from .safety import LANE_OVERLAP
from .sample import reduce_last

__all__ = ["LeanStep"]

_HUGE = 1e100  # states beyond it (or non-finite) take the batched path
_F_LO = [FEATURE_BOX[f][0] for f in FEATURES]
_F_HI = [FEATURE_BOX[f][1] for f in FEATURES]


class LeanStep:
    """The ``B = 1`` fast path of one :class:`~scenarios.base.ScenarioCore` (built by the core)."""

    def __init__(self, core: Any) -> None:
        self.core = core
        self.n = len(core.roles)
        lim = core.limits
        self._lim = (float(lim.delta_max), float(lim.a_min), float(lim.a_max), float(lim.v_min), float(lim.v_max))
        self._dt = float(core.params.dt)
        self._repeat = int(core.params.action_repeat)
        self._road = tuple(float(v) for v in core.scenario.road)
        self._ng = float(core._near_gap)
        self._blocked = [box_consts(fn.box) if isinstance(fn, BoxOverlap) else None for fn in core._blocked_fns]
        self._lanes = [(float(a), float(b)) for a, b in core.scenario.lanes]
        self._centres = [0.5 * (a + b) for a, b in self._lanes]
        self._followers = [int(i) for i in core._followers]

    # -- dynamics -------------------------------------------------------------------------------

    def simulate(self) -> int:
        """Up to ``action_repeat`` steps of :func:`scenarios.sim.step` in place; returns how many
        were done (the caller runs the rest on the batched path: a non-finite or huge state)."""
        core = self.core
        buf = core._buf
        x, y, h, v = buf[0, :4].tolist()
        acts = core._act[0].tolist()
        if not self._finite(x, y, h, v, *acts):
            return 0
        d_max, a_min, a_max, v_min, v_max = self._lim
        dt = self._dt
        n = self.n
        rate = [mn(mx(a[1], -d_max), d_max) for a in acts]
        acc = [mn(mx(a[0], a_min), a_max) * dt for a in acts]
        tan = np.tan(np.array([rate])).tolist()[0]  # a (1, N) array, as the batched buffer
        wb = buf[0, 6].tolist()
        head = buf[:, 2]
        for rep in range(self._repeat):
            cos, sin = np.cos(head).tolist()[0], np.sin(head).tolist()[0]
            for i in range(n):
                vi = v[i]
                r = tan[i] * vi / wb[i] * dt
                x[i] = x[i] + cos[i] * vi * dt
                y[i] = y[i] + sin[i] * vi * dt
                h[i] = h[i] + r
                vi = vi + acc[i]
                v[i] = mn(mx(vi, v_min), v_max)
            buf[0, :4] = (x, y, h, v)
            if rep + 1 < self._repeat and not self._finite(x, y, h, v):
                return rep + 1
        return self._repeat

    @staticmethod
    def _finite(*rows) -> bool:
        tot = 0.0
        for row in rows:
            tot += sum(map(abs, row))
        return tot < _HUGE  # False for nan and inf too

    # -- one sample -----------------------------------------------------------------------------

    def compute(self, S) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
        """:func:`scenarios.sample.compute` of the single world into ``S``; None where the batched
        code must run instead."""
        core = self.core
        buf = core._buf
        flat = core._flat
        f = flat[0].tolist()
        n = self.n
        if not self._finite(f):
            return None
        x, y, h, v, ln, wd, wb = (f[k * n : (k + 1) * n] for k in range(7))
        np.cos(buf[:, 2], out=S.c)
        np.sin(buf[:, 2], out=S.s)
        cos, sin = S.c[0].tolist(), S.s[0].tolist()
        CX, CY = [], []
        for i in range(n):
            a0 = wb[i] * 0.5
            hl = ln[i] * 0.5
            hw = wd[i] * 0.5
            am, ap, lm = a0 + -hl, a0 + hl, -hw
            ci, si, xi, yi = cos[i], sin[i], x[i], y[i]
            CX.append([xi + ci * am - si * lm, xi + ci * ap - si * lm, xi + ci * ap - si * hw, xi + ci * am - si * hw])
            CY.append([yi + si * am + ci * lm, yi + si * ap + ci * lm, yi + si * ap + ci * hw, yi + si * am + ci * hw])
        arr = []

        def corners():
            if not arr:
                S.cx[0] = CX
                S.cy[0] = CY
                arr.append(S.corners)
            return arr[0]

        try:
            axes = [rect_axes(CX[i], CY[i]) for i in range(n)]
        except ZeroDivisionError:
            return None
        ext = [extents(CX[i], CY[i]) for i in range(n)]
        # collisions: the batched broad phase (rear axles), the exact test on candidates
        col = [False] * n
        ng = self._ng
        cand = [(i, j) for i in range(n) for j in range(i + 1, n) if math.hypot(x[i] - x[j], y[i] - y[j]) < ng]
        if cand:
            margins = [rect_margin(axes[i], axes[j]) for i, j in cand]
            scale = max(max(map(abs, CX[i] + CY[i])) for i, _ in cand) + max(max(map(abs, CX[j] + CY[j])) for _, j in cand)
            if any(needs_refine(m, scale) for m in margins):
                c = corners()
                ii = np.array([i for i, _ in cand])
                jj = np.array([j for _, j in cand])
                hits = rects_collide(c[0, ii], c[0, jj]).tolist()
            else:
                hits = [m > 0.0 for m in margins]
            for (i, j), hit in zip(cand, hits):
                if hit:
                    col[i] = col[j] = True
        y_min, y_max = self._road
        off = [e[2] < y_min or e[3] > y_max for e in ext]
        known = {}
        flags = [col, off]
        if self._blocked:
            blk = [False] * n
            for name, box, fn in zip(core.scenario.blocked_regions, self._blocked, core._blocked_fns):
                if box is None:
                    val, marg = fn(corners())
                    vals, margs = val[0].tolist(), marg[0].tolist()
                else:
                    thr = _REFINE_REL * (1.0 + box[8])
                    margs = []
                    for i in range(n):
                        m = box_margin_pre(ext[i], axes[i], box)
                        if not abs(m) >= thr:
                            m = float(fn(corners()[:, [i]])[1][0, 0])
                        margs.append(m)
                    vals = [m > 0.0 for m in margs]
                known[("overlaps", name)] = (vals, margs)
                blk = [a or b for a, b in zip(blk, vals)]
            flags.append(blk)
        S.F[: len(flags), 0] = flags
        lt = core._bundle.letters
        na = len(lt.atoms)
        view_values, letters = lt.evaluate_one(flat, f, ext, axes, corners, known, S.M[:, :na], S.values)
        S.M[:, na : na + flat.shape[1]] = flat
        if core._n_extra:
            S.M[0, na + flat.shape[1] :] = self._features(CX, CY, y, v, sin)
        raw = S.M.take(core._obs_all, axis=1, out=S.raw)
        np.less(raw, core._obs_lo, out=S.ob1)
        np.greater(raw, core._obs_hi, out=S.ob2)
        S.ob1 |= S.ob2
        reduce_last(np.logical_or, S.ob1, S.oob)
        np.maximum(raw, core._obs_lo, out=S.clip)
        np.minimum(S.clip, core._obs_hi, out=S.clip)
        return view_values, letters, S.clip.astype(np.float32)

    def _features(self, CX, CY, y, v, sin) -> list[float]:
        """:func:`scenarios.follower.follower_features` of the followers, flattened (R * 6)."""
        n = self.n
        lanes = self._lanes
        x_lo, x_hi, occ = [], [], []
        for j in range(n):
            c0, c1, c2, c3 = CX[j]
            x_lo.append(mn(mn(c0, c1), mn(c2, c3)))
            x_hi.append(mx(mx(c0, c1), mx(c2, c3)))
            c0, c1, c2, c3 = CY[j]
            ylo, yhi = mn(mn(c0, c1), mn(c2, c3)), mx(mx(c0, c1), mx(c2, c3))
            occ.append([mn(yhi, hi) - mx(ylo, lo) > LANE_OVERLAP for lo, hi in lanes])
        n_occ = [sum(o) for o in occ]
        out = []
        for i in self._followers:
            d = [abs(y[i] - c) for c in self._centres]
            own = min(range(len(d)), key=d.__getitem__)  # the first minimum, as argmin
            best = [(math.inf, -1), (math.inf, -1)]
            for j in range(n):
                if j == i:
                    continue
                g = x_lo[j] - x_hi[i]
                if not g > -1e-9:
                    continue
                in_own = occ[j][own]
                for k, hit in ((0, in_own), (1, n_occ[j] - in_own > 0)):
                    if hit and g < best[k][0]:
                        best[k] = (g, j)
            vi = v[i]
            for g, j in best:
                out += [g, vi - v[j]] if j >= 0 else [GAP_CAP, 0.0]
            j = best[1][1]
            if j >= 0:
                dy = y[j] - y[i]
                toward = -1.0 if dy > 0 else (1.0 if dy < 0 else -0.0)
                out += [abs(dy), toward * v[j] * sin[j]]
            else:
                out += [8.0, 0.0]
        R = len(self._followers)
        lo, hi = _F_LO * R, _F_HI * R
        return [mn(mx(a, b), c) for a, b, c in zip(out, lo, hi)]

