"""The lean ``B = 1`` step: one world's dynamics and sample in Python floats, equal to the batched path.

Owns :class:`LeanStep`, which :class:`scenarios.base.ScenarioCore` uses when it steps a single
world (the PettingZoo env): at ``B = 1`` a step of the batched path is about a hundred numpy
calls on arrays of two or three elements, so their fixed cost dominates. Here the kinematic
bicycle step, the footprint corners with their axes and extents (one loop per vehicle),
collisions, leaving the road, blocked areas, every atom, view and letter
(:class:`tsc_core.evaluation.letters_one.OneWorld`, one flat pass) and the follower features are computed on
Python floats with the same IEEE operations in the same order as the numpy code (``np.minimum`` /
``np.maximum`` as :func:`tsc_core.evaluation.scalar_geometry.mn` / ``mx``; square roots by ``math.sqrt``,
correctly rounded as ``np.sqrt``); the transcendental functions (cos, sin, tan) stay numpy calls
on the same arrays as the batched path (the sample's cos / sin of the headings are reused by the
next step's first simulation step when the headings' bytes are unchanged), and the observations
keep a few vectorised numpy calls. Work done once: the footprints' half-dimensions per vehicle
dimensions (an episode); work done only where used: a footprint's axes and extents, where no
footprint can be degenerate (positions below 1e9, footprints of at least 1 mm) and no box atom
or follower reads them; the atom values, from the margins where those are finite
(:meth:`tsc_core.evaluation.letters_one.OneWorld.margins`). Results are equal to the batched path bit for
bit (``tests/test_lean_step.py`` and ``tests/test_lean_sample_paths.py`` compare observations,
rewards, terms, flags, margins, letters, monitor states and verdicts over seeded episodes and
generated states and params of every registered scenario); where they could differ (a non-finite or huge state, a degenerate
footprint or zero wheelbase, a margin within rounding of 0) the step falls back to the batched
code, and counts it in the core's :class:`~tsc_core.evaluation.letters_one.Fallbacks` (``core.fallbacks``;
``tests/test_fallbacks.py`` holds it at 0 on seeded episodes). ``scripts/bench_lean.py`` times
both paths side by side.
"""

from __future__ import annotations

import math
from math import hypot
from typing import Any

import numpy as np

from tsc_core.evaluation.geometry import _REFINE_REL, rects_collide
from tsc_core.evaluation.letters import BoxOverlap
from tsc_core.evaluation.letters_one import Fallbacks
from tsc_core.evaluation.scalar_geometry import box_consts, box_margins, needs_refine, rect_margin
from tsc_core.evaluation.scalar_geometry import extents as _extents
from tsc_core.evaluation.scalar_geometry import rect_axes as _rect_axes

from .follower import FEATURE_BOX, FEATURES, GAP_CAP
from .safety import LANE_OVERLAP

__all__ = ["LeanStep", "pairwise_min_max"]

_HUGE = 1e100  # states beyond it (or non-finite) take the batched path
_SAFE = 1e9  # below it (and with footprints >= 1 mm) no footprint is degenerate
_SHORT_OBS = 40  # observations up to this many values are clipped on Python floats
_F_BOX = [(float(FEATURE_BOX[f][0]), float(FEATURE_BOX[f][1])) for f in FEATURES]
assert FEATURES == ("lead_gap", "lead_closing", "adj_gap", "adj_closing", "merge_dy", "merge_vy")


def _clip(values: list[float], box: list[tuple[float, float]]) -> list[float]:
    """np.clip on floats: maximum, then minimum (the bound on ties)."""
    out = []
    for a, (lo, hi) in zip(values, box):
        a = a if a > lo else lo
        out.append(a if a < hi else hi)
    return out


# the features of a follower without an own-lane / adjacent-lane leader, clipped
_NO_LEAD = _clip([GAP_CAP, 0.0], _F_BOX[:2])
_NO_ADJ = _clip([GAP_CAP, 0.0, 8.0, 0.0], _F_BOX[2:])


def pairwise_min_max(c: tuple[float, float, float, float]) -> tuple[float, float]:
    """Min and max of four corners in pairs of pairs (``follower_features``' order, which decides
    the sign of a zero on ties), each pick as ``np.minimum`` / ``np.maximum`` makes it."""
    c0, c1, c2, c3 = c
    a = c0 if c0 < c1 else c1
    b = c2 if c2 < c3 else c3
    lo = a if a < b else b
    a = c0 if c0 > c1 else c1
    b = c2 if c2 > c3 else c3
    return lo, (a if a > b else b)


class LeanStep:
    """The ``B = 1`` fast path of one :class:`~scenarios.base.ScenarioCore` (built by the core)."""

    def __init__(self, core: Any) -> None:
        self.core = core
        self.fallbacks: Fallbacks = core.fallbacks  # the core's (counted here, read there)
        self.n = len(core.roles)
        lim = core.limits
        self._lim = (float(lim.delta_max), float(lim.a_min), float(lim.a_max), float(lim.v_min), float(lim.v_max))
        self._dt = float(core.params.dt)
        self._repeat = int(core.params.action_repeat)
        self._road = tuple(float(v) for v in core.scenario.road)
        self._ng = float(core._near_gap)
        self._blocked = []  # (region, box constants or None, refinement threshold, numpy function)
        for name, fn in zip(core.scenario.blocked_regions, core._blocked_fns):
            box = box_consts(fn.box) if isinstance(fn, BoxOverlap) else None
            self._blocked.append((name, box, None if box is None else _REFINE_REL * (1.0 + box[8]), fn))
        # observation box lo <= hi: then a finite value is outside it exactly where clipping changes it
        n_obs = len(core._obs_all)
        lo, hi = (np.broadcast_to(np.asarray(b, dtype=float), (n_obs,)).tolist() for b in (core._obs_lo, core._obs_hi))
        self._ordered_box = all(a <= b for a, b in zip(lo, hi))
        # a short observation is clipped on Python floats (cheaper than five numpy calls)
        self._obs_spec = list(zip(np.asarray(core._obs_all).tolist(), lo, hi)) if n_obs <= _SHORT_OBS else None
        self._lanes = [(float(a), float(b)) for a, b in core.scenario.lanes]
        self._centres = [0.5 * (a + b) for a, b in self._lanes]
        self._followers = [int(i) for i in core._followers]
        self._pairs = [(i, j) for i in range(self.n) for j in range(i + 1, self.n)]
        self._all = list(range(self.n))
        self._others = [(i, [j for j in range(self.n) if j != i]) for i in self._followers]
        self._one = core._bundle.letters.one
        self._trig = None  # (headings' bytes, cos, sin) of the last sample, for the next step
        self._state4 = core._buf[0, :4].reshape(-1)  # x, y, heading, v of world 0, flat (a view)
        self._flat0 = core._flat[0]  # world 0's whole row (a view)
        self._act0 = core._act[0].reshape(-1)  # world 0's actions, flat (a view)
        self._head = core._buf[:, 2]  # the headings, (1, N) (a view)
        assert all(np.shares_memory(a, b) for a, b in ((self._state4, core._buf), (self._flat0, core._buf), (self._head, core._buf), (self._act0, core._act)))
        self._rate = np.zeros((1, self.n))  # the steering rates, (1, N), for np.tan
        self.next_row: list[float] | None = None  # world 0's row after simulate (for compute)
        self._S = core._S
        self._dims_key: list[float] | None = None  # the dimensions _half was computed for
        self._half: list[tuple[float, float, float]] = []
        self._dims_safe = False
        # axes of every footprint (box atoms, blocked areas), extents (those and the features)
        # per vehicle (lazy footprints): axes for box atoms and blocked areas, extents for those
        # and the follower features (every vehicle's)
        slot_ents = {t[1] for t in self._one._slots}
        self._axes_of = [bool(self._blocked) or i in slot_ents for i in range(self.n)]
        self._ext_of = [a or bool(self._followers) for a in self._axes_of]
        # atom values derived from their margins (OneWorld.margins; blocked areas: box margins)
        self._derive = self._one.derive and all(box is not None for _, box, _, _ in self._blocked)
        self._n_atoms = core._S.values.shape[1]
        self._atom_margins = core._S.M[:, : self._n_atoms]  # (a view)
        assert np.shares_memory(self._atom_margins, core._S.M)
        self._F0 = core._S.F[:, 0].reshape(-1)  # the flags of world 0, flat (a view)
        assert np.shares_memory(self._F0, core._S.F)

    # -- dynamics -------------------------------------------------------------------------------

    def simulate(self) -> int:
        """Up to ``action_repeat`` steps of :func:`scenarios.sim.step` in place; returns how many
        were done (the caller runs the rest on the batched path: a non-finite or huge state).

        After all of them, the world's new row (:attr:`next_row`, ``core._flat[0]`` as a list) is
        kept for the next :meth:`compute`, which takes it; the caller clears it where anything
        else could run in between (an exception: :meth:`SingleWorld._step_one`)."""
        f = self._flat0.tolist()  # x, y, heading, v, length, width, wheelbase of world 0, flat
        acts = self._act0.tolist()  # (accel, steer) per vehicle, flat
        n = self.n
        n4 = 4 * n
        wb = f[6 * n :]
        # one check of every value (a zero wheelbase: numpy gives inf / nan)
        if not sum(map(abs, f + acts)) < _HUGE or 0.0 in wb:  # False for nan and inf too
            self.fallbacks["dynamics"] += 1
            return 0
        x, y, h, v = f[:n], f[n : 2 * n], f[2 * n : 3 * n], f[3 * n : n4]
        d_max, a_min, a_max, v_min, v_max = self._lim
        dt = self._dt
        rate, acc = [], []
        for k in range(0, 2 * n, 2):  # np.clip as mn(mx(.)), inline
            r = acts[k + 1]
            r = r if r > -d_max else -d_max
            rate.append(r if r < d_max else d_max)
            r = acts[k]
            r = r if r > a_min else a_min
            acc.append((r if r < a_max else a_max) * dt)
        rb = self._rate
        rb[0] = rate
        tan = np.tan(rb).tolist()[0]  # a (1, N) array, as the batched buffer
        head = self._head
        trig = self._trig
        for rep in range(self._repeat):
            if rep == 0 and trig is not None and trig[0] == head.tobytes():
                cos, sin = trig[1], trig[2]  # the last sample's cos / sin of these headings
            else:
                cos, sin = np.cos(head).tolist()[0], np.sin(head).tolist()[0]
            for i in range(n):
                vi = v[i]
                r = tan[i] * vi / wb[i] * dt
                x[i] = x[i] + cos[i] * vi * dt
                y[i] = y[i] + sin[i] * vi * dt
                h[i] = h[i] + r
                vi = vi + acc[i]
                vi = vi if vi > v_min else v_min
                v[i] = vi if vi < v_max else v_max
            s4 = x + y + h + v
            self._state4[:] = s4
            if rep + 1 < self._repeat and not self._finite(s4):
                self.fallbacks["dynamics"] += 1
                return rep + 1
        self.next_row = s4 + f[n4:]  # the floats just written: equal to the buffer's row
        return self._repeat

    @staticmethod
    def _finite(row) -> bool:
        return sum(map(abs, row)) < _HUGE  # False for nan and inf too

    # -- one sample -----------------------------------------------------------------------------

    def _set_dims(self, dims: list[float]) -> None:
        """The per-vehicle constants of the footprints (``sample.compute``'s ``wb / 2 - l / 2``,
        ``wb / 2 + l / 2``, ``w / 2``) for the dimensions ``dims`` (length, width, wheelbase rows),
        kept while they do not change (an episode). Dimensions with a zero (whose sign the
        products keep) are not kept."""
        n = self.n
        ln, wd, wb = dims[:n], dims[n : 2 * n], dims[2 * n :]
        half = []
        for i in range(n):
            a0 = wb[i] * 0.5
            hl = ln[i] * 0.5
            half.append((a0 + -hl, a0 + hl, wd[i] * 0.5))
        self._half = half
        self._dims_key = None if 0.0 in dims else dims
        # footprints at least 1 mm long and wide, all values below _SAFE: never degenerate (the
        # edges' lengths are within ~1e-5 of length and width, the rounding of numbers < 3e9)
        self._dims_safe = all(d >= 1e-3 for d in ln + wd)

    def compute(self, S) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
        """:func:`scenarios.sample.compute` of the single world into ``S``; None where the batched
        code must run instead."""
        core = self.core
        flat = core._flat
        f = self.next_row
        if f is None:
            f = self._flat0.tolist()
        else:
            self.next_row = None
        n = self.n
        tot = sum(map(abs, f))
        if not tot < _HUGE:  # False for nan and inf too
            self.fallbacks["sample"] += 1
            return None
        dims = f[4 * n :]
        if dims != self._dims_key:
            self._set_dims(dims)
        # lazy: footprints that cannot be degenerate; their axes and extents only where used
        lazy = self._dims_safe and tot < _SAFE
        all_axes = not lazy  # else those of _axes_of / _ext_of
        axes_of, ext_of = self._axes_of, self._ext_of
        x, y, v = f[:n], f[n : 2 * n], f[3 * n : 4 * n]
        head = self._head
        cos, sin = np.cos(head).tolist()[0], np.sin(head).tolist()[0]  # (S.c, S.s: the batched code's)
        self._trig = (head.tobytes(), cos, sin)
        # footprints (sample.compute's operations, each product once), their rect_axes and extents
        CX, CY, axes, ext = [], [], [], []
        y_min, y_max = self._road
        off = []
        for i, (am, ap, hw) in enumerate(self._half):
            ci, si, xi, yi = cos[i], sin[i], x[i], y[i]
            # c0 = xi + ci * am - si * lm with lm = -hw: si * lm is -(si * hw) exactly, and
            # a - (-b) is a + b; likewise d0 = yi + si * am + ci * lm = (yi + si * am) - ci * hw
            ca, cp, sw, sa, sp, cw = ci * am, ci * ap, si * hw, si * am, si * ap, ci * hw
            ta, tp, ua, up = xi + ca, xi + cp, yi + sa, yi + sp
            c0, c1, c2, c3 = ta + sw, tp + sw, tp - sw, ta - sw
            d0, d1, d2, d3 = ua - cw, up - cw, up + cw, ua + cw
            CX.append((c0, c1, c2, c3))
            CY.append((d0, d1, d2, d3))
            # leaving the road: min / max of the corners' y beyond it; rounding is monotonic, so
            # with cw >= 0 the lowest corner is d0 or d1 and the highest d2 or d3 (else reversed)
            if cw >= 0.0:
                off.append(d0 < y_min or d1 < y_min or d2 > y_max or d3 > y_max)
            else:
                off.append(d3 < y_min or d2 < y_min or d0 > y_max or d1 > y_max)
            if all_axes or axes_of[i]:
                try:
                    axes.append(_rect_axes(CX[i], CY[i]))
                except ZeroDivisionError:
                    self.fallbacks["sample"] += 1
                    return None  # a degenerate footprint (numpy gives nan there)
            else:
                axes.append(None)  # (not read)
            # numpy's min / max over the corners (the last extreme one on ties)
            ext.append(_extents(CX[i], CY[i]) if all_axes or ext_of[i] else None)  # (None: not read)
        arr = []

        def corners():
            if not arr:
                S.cx[0] = CX
                S.cy[0] = CY
                arr.append(S.corners)
            return arr[0]

        # collisions: the batched broad phase (rear axles), the exact test on candidates
        col = [False] * n
        ng = self._ng
        cand = [(i, j) for i, j in self._pairs if hypot(x[i] - x[j], y[i] - y[j]) < ng]
        if cand:
            # (lazy footprints: axes not computed above are made here; they cannot be degenerate)
            ax = {i: axes[i] or _rect_axes(CX[i], CY[i]) for pair in cand for i in pair}
            margins = [rect_margin(ax[i], ax[j]) for i, j in cand]
            scale = max(max(map(abs, CX[i] + CY[i])) for i, _ in cand) + max(max(map(abs, CX[j] + CY[j])) for _, j in cand)
            if any(needs_refine(m, scale) for m in margins):
                self.fallbacks["collision"] += 1
                c = corners()
                ii = np.array([i for i, _ in cand])
                jj = np.array([j for _, j in cand])
                hits = rects_collide(c[0, ii], c[0, jj]).tolist()
            else:
                hits = [m > 0.0 for m in margins]
            for (i, j), hit in zip(cand, hits):
                if hit:
                    col[i] = col[j] = True
        known = {}
        flags = [col, off]
        if self._blocked:
            blk = None
            for name, box, thr, fn in self._blocked:
                if box is None:
                    val, marg = fn(corners())
                    vals, margs = val[0].tolist(), marg[0].tolist()
                else:
                    margs, refine = box_margins(ext, axes, self._all, box, thr)
                    if refine:  # within rounding of 0: the exact margin, as geometry._refine
                        self.fallbacks["blocked"] += sum(not abs(m) >= thr for m in margs)
                        margs = [m if abs(m) >= thr else float(fn(corners()[:, [i]])[1][0, 0]) for i, m in enumerate(margs)]
                    vals = [m > 0.0 for m in margs]
                known[("overlaps", name)] = (vals, margs)
                blk = vals if blk is None else [a or b for a, b in zip(blk, vals)]
            flags.append(blk)
        if S is self._S:
            self._F0[: len(flags) * n] = col + off + blk if self._blocked else col + off
        else:
            S.F[: len(flags), 0] = flags
        one = self._one
        # the margins alone where the values follow from them (finite margins), else both
        tally = self.fallbacks
        M = one.margins(flat, f, ext, axes, corners, known, tally) if self._derive else None
        if M is not None:
            t = sum(M)
            derived = finite = t - t == 0.0  # the margins (and so every observed value) finite
        if M is None or not derived:
            M, V = one.atoms(flat, f, ext, axes, corners, known, tally)
            S.values[0] = V
            view_values, letters = one.letters(V)
            t = sum(M)
            finite = t - t == 0.0
            derived = False
        M += f
        if core._n_extra:
            M += self._features(CX, CY, ext, y, v, sin)
        S.M[0] = M
        if derived:
            values = S.values
            one.values_into(self._atom_margins if S is self._S else S.M[:, : self._n_atoms], values, M)
            view_values, letters = one.letters_of(values)
        if finite and self._obs_spec is not None:  # a short observation: clipped on floats
            out = []
            bad = False
            for k, lo, hi in self._obs_spec:
                a = M[k]
                if a < lo or a > hi:
                    bad = True
                a = a if a > lo else lo  # np.maximum, then np.minimum (the second operand on ties)
                out.append(a if a < hi else hi)
            S.oob[0] = bad
            return view_values, letters, np.array([out], dtype=np.float32)
        clean = finite and self._ordered_box  # then the bounds check below is exact
        raw = S.M.take(core._obs_all, axis=1, out=S.raw)
        clip = S.clip
        np.maximum(raw, core._obs_lo, out=clip)
        np.minimum(clip, core._obs_hi, out=clip)
        if clean and clip.tobytes() == raw.tobytes():  # finite values, none changed: none outside
            S.oob[0] = False
        else:
            if clean:  # finite values: outside the box exactly where clipping changed them
                np.not_equal(clip, raw, out=S.ob1)
            else:
                np.less(raw, core._obs_lo, out=S.ob1)
                np.greater(raw, core._obs_hi, out=S.ob2)
                S.ob1 |= S.ob2
            np.logical_or.reduce(S.ob1, axis=1, out=S.oob)
        return view_values, letters, clip.astype(np.float32)

    def _features(self, CX, CY, ext, y, v, sin) -> list[float]:
        """:func:`scenarios.follower.follower_features` of the followers, flattened (R * 6).

        The corners' extents there are minima / maxima of pairs of pairs; ``ext`` (sequential) has
        the same values, and the same bits unless the value is a zero (whose sign may depend on the
        order on ties): those are redone in the pairwise order."""
        n = self.n
        lanes = self._lanes
        two = len(lanes) == 2
        if two:
            (lo0, hi0), (lo1, hi1) = lanes
        x_lo, x_hi, occ, n_occ = [], [], [], []
        for j in range(n):
            xl, xh, ylo, yhi = ext[j]
            if xl == 0.0 or xh == 0.0:
                xl, xh = pairwise_min_max(CX[j])
            if ylo == 0.0 or yhi == 0.0:
                ylo, yhi = pairwise_min_max(CY[j])
            x_lo.append(xl)
            x_hi.append(xh)
            if two:
                o0 = (yhi if yhi < hi0 else hi0) - (ylo if ylo > lo0 else lo0) > LANE_OVERLAP
                o1 = (yhi if yhi < hi1 else hi1) - (ylo if ylo > lo1 else lo1) > LANE_OVERLAP
                occ.append((o0, o1))
                n_occ.append(o0 + o1)
            else:
                o = [(yhi if yhi < hi else hi) - (ylo if ylo > lo else lo) > LANE_OVERLAP for lo, hi in lanes]
                occ.append(o)
                n_occ.append(sum(o))
        res = []
        (lb0, ub0), (lb1, ub1), (lb2, ub2), (lb3, ub3), (lb4, ub4), (lb5, ub5) = _F_BOX  # (lower, upper) bounds
        no_lead, no_adj = _NO_LEAD, _NO_ADJ
        centres = self._centres
        for i, others in self._others:
            yi = y[i]
            if two:  # argmin: the first minimum
                own = 1 if abs(yi - centres[1]) < abs(yi - centres[0]) else 0
            else:
                d = [abs(yi - c) for c in centres]
                own = min(range(len(d)), key=d.__getitem__)
            g_own = g_adj = math.inf
            j_own = j_adj = -1
            xh = x_hi[i]
            for j in others:
                g = x_lo[j] - xh
                if not g > -1e-9:
                    continue
                in_own = occ[j][own]
                if in_own and g < g_own:
                    g_own, j_own = g, j
                if n_occ[j] - in_own > 0 and g < g_adj:
                    g_adj, j_adj = g, j
            # the six features (FEATURES order), each clipped as np.clip: maximum, then minimum
            vi = v[i]
            if j_own >= 0:
                a = g_own if g_own > lb0 else lb0
                b = vi - v[j_own]
                b = b if b > lb1 else lb1
                res += [a if a < ub0 else ub0, b if b < ub1 else ub1]
            else:
                res += no_lead
            if j_adj >= 0:
                dy = y[j_adj] - yi
                toward = -1.0 if dy > 0 else (1.0 if dy < 0 else -0.0)
                a = g_adj if g_adj > lb2 else lb2
                b = vi - v[j_adj]
                b = b if b > lb3 else lb3
                c = abs(dy)
                c = c if c > lb4 else lb4
                d = toward * v[j_adj] * sin[j_adj]
                d = d if d > lb5 else lb5
                res += [a if a < ub2 else ub2, b if b < ub3 else ub3, c if c < ub4 else ub4, d if d < ub5 else ub5]
            else:
                res += no_adj
        return res
