"""A wide *training* distribution of B behaviours for the zipper (driver ``b=wide``).

The traffic (a and c) is trained against it, so that it copes with any B, not just the scripted
ones. It is **not** the stress suite (held-out behaviours, owned by the bench); the two are written
independently. Per world, at each reset, :class:`WideB` draws a *program* from its own generator
(seeded by ``seed``; same seed, same programs):

=============  ================================================================================
program        behaviour of b
=============  ================================================================================
compliant      the scripted compliant b (merges into the gap in the last 100 m)
early          merges as soon as the gaps open (merge zone 300 m)
late           merges in the last ``U[5, 40]`` m before the works only
aborted        starts its merge at a random time, steers back to the left lane after
               ``U[0.5, 2]`` s, later merges as the compliant b
stop_works     never merges; stops ``U[0, 40]`` m before the works and stays
never          never merges, drives into the works
cut_in         the scripted cut_in b (overtakes a, merges ahead of it)
crawl          merges early and drives at ``U[1, 4]`` m/s
weave          the compliant b plus a lateral sine of amplitude ``U[0.5, 3]`` m, period ``U[3, 10]`` s
random         random accelerations (a random walk in [-6, 3] m/s^2) and lateral targets
behind         first slows to ``U[0, 4]`` m/s for ``U[4, 15]`` s (falls behind c), then compliant
=============  ================================================================================

On top of every program: ``0-3`` braking events at times ``U[0, 38]`` s, each at ``U[1, 6]``
m/s^2 for ``U[0.5, 8]`` s (many end in a stop, in the lane, beside it or in the middle of a
merge), with probability 0.15 a stop for good from a random time on, and Gaussian noise on the
acceleration (0.3 m/s^2). Program weights: ``weights`` (default: compliant 3, others 1 each).

``wide_stops`` is the same distribution with the stop for good at probability ``stop_prob = 0.5``
(issue 21): a B that stops for good in the lane of a follower is rare in ``wide`` (about 1 world in
80 for an early merge), and traffic trained on ``wide`` drives into it there (81 of 100 such
worlds for stop 32's chart-taught ``ctm`` checkpoints, docs/results.md). Neither is the stress suite.

``wide_drift`` (stop 38, issue 21) is ``wide_blocks`` whose stops for good leave the lane in half of
the worlds (``drift_prob = 0.5``): ``U[1, 4]`` s before it starts braking for good, b steers towards
a lateral position ``U[-1.5, 1.5]`` m around the lane line (0) and stops there, partly in both lanes.
Stop 37's traffic failed only at such a car (docs/results.md): a b of the other programs stands across
the line only when a braking event or its stop falls during a weave or a merge. With this program
the stress suite's ``straddle_stop`` is no longer outside the training distribution; results that use
``wide_drift`` say so.

:func:`standing_probe` (stop 39, issue 21) is not a training mix: it draws the validation worlds of
``tscbench train --keep traffic+probe`` (``ZipperScenario.keep_probe``), in which b stands for good
(the degenerate ``stand`` driver) in the right lane anywhere before the works, and c comes
up behind it from a gap it can stop in. Stop 38's traffic stopped behind such a car and then crept
into it after about 20 s in some evaluated policies and not in others, and the traffic rule's
validation worlds did not tell them apart (docs/results.md); so the rule can see it.
"""

from __future__ import annotations

import numpy as np

from ..drivers import LEFT, RIGHT, Driver, lane_steer, stack_actions
from .drivers import ZipperB

__all__ = ["PROGRAMS", "WideB", "standing_probe"]

PROGRAMS = ("compliant", "early", "late", "aborted", "stop_works", "never", "cut_in", "crawl", "weave",
            "random", "behind")
_MAX_EVENTS = 3


class WideB(Driver):
    """b: a random program per world plus random braking (see the module docstring)."""

    def __init__(self, seed: int = 0, weights: dict[str, float] | None = None, accel_noise: float = 0.3,
                 stop_prob: float = 0.15, hold_max: float = 0.0, drift_prob: float = 0.0) -> None:
        w = {p: 1.0 for p in PROGRAMS}
        w["compliant"] = 3.0
        w.update(weights or {})
        unknown = set(w) - set(PROGRAMS)
        if unknown:
            raise ValueError(f"WideB weights: unknown programs {sorted(unknown)} (known: {', '.join(PROGRAMS)})")
        self.p = np.array([w[p] for p in PROGRAMS], dtype=float)
        self.p /= self.p.sum()
        if not 0.0 <= stop_prob <= 1.0:
            raise ValueError(f"WideB stop_prob: {stop_prob} is not a probability in [0, 1]")
        if not 0.0 <= hold_max <= 1e4:
            raise ValueError(f"WideB hold_max: {hold_max} s is not in [0, 10000]")
        if not 0.0 <= drift_prob <= 1.0:
            raise ValueError(f"WideB drift_prob: {drift_prob} is not a probability in [0, 1]")
        self.seed, self.accel_noise, self.stop_prob, self.hold_max = seed, accel_noise, stop_prob, hold_max
        self.drift_prob = drift_prob
        self.base = {
            "compliant": ZipperB("compliant"),
            "early": ZipperB("compliant", merge_zone=300.0),
            "never": ZipperB("never"),
            "cut_in": ZipperB("cut_in"),
        }
        self._state: dict[int, _State] = {}  # per world batch (core), created at its full reset

    def reset_batch(self, world, role: str, mask: np.ndarray) -> None:
        B = len(world.t)
        st = self._state.get(id(world))
        if st is None or len(st.prog) != B or np.all(mask):
            st = self._state[id(world)] = _State(B, self.seed)
        w = np.flatnonzero(mask)
        n = len(w)
        if not n:
            return
        r = st.rng
        st.prog[w] = r.choice(len(PROGRAMS), size=n, p=self.p)
        draws = {
            "late_zone": r.uniform(5, 40, n), "t_abort": r.uniform(2, 20, n), "d_abort": r.uniform(0.5, 2, n),
            "stop_at": r.uniform(0, 40, n), "crawl_v": r.uniform(1, 4, n), "amp": r.uniform(0.5, 3, n),
            "period": r.uniform(3, 10, n), "phase": r.uniform(0, 2 * np.pi, n), "slow_v": r.uniform(0, 4, n),
            "slow_t": r.uniform(4, 15, n), "stop_t": np.where(r.random(n) < self.stop_prob, r.uniform(0, 38, n), np.inf),
            "rw": r.uniform(-3, 1, n),
        }
        for k, val in draws.items():
            st.u[k][w] = val
        k_ev = r.integers(0, _MAX_EVENTS + 1, n)
        ev = np.stack([r.uniform(0, 38, (n, _MAX_EVENTS)), r.uniform(1, 6, (n, _MAX_EVENTS)),
                       r.uniform(0.5, 8, (n, _MAX_EVENTS))], axis=-1)
        ev[np.arange(_MAX_EVENTS)[None, :] >= k_ev[:, None], 0] = np.inf
        st.ev[w] = ev
        if self.hold_max > 0:  # a b that starts standing stays for U[0, hold_max] s (one more draw per world)
            i = world.role_index[role]
            st.u["hold_t"][w] = np.where(world.v[w, i] == 0.0, r.uniform(0, self.hold_max, n), 0.0)
        if self.drift_prob > 0:  # the stop for good leaves the lane (three more draws per world)
            drift = r.random(n) < self.drift_prob
            lead = r.uniform(1, 4, n)
            st.u["drift_t"][w] = np.where(drift, st.u["stop_t"][w] - lead, np.inf)
            st.u["drift_y"][w] = r.uniform(-1.5, 1.5, n)

    def act_batch(self, world, role: str) -> np.ndarray:
        st = self._state.get(id(world))
        if st is None:
            raise RuntimeError("WideB: reset_batch was not called for this world batch")
        i = world.role_index[role]
        t, x, v = world.t, world.x[:, i], world.v[:, i]
        u, prog = st.u, st.prog
        name = np.array(PROGRAMS)[prog]
        acts = {k: d.act_batch(world, role) for k, d in self.base.items()}
        out = acts["compliant"].copy()
        for k in ("early", "never", "cut_in"):
            out = np.where((name == k)[:, None], acts[k], out)
        works = float(world.regions["works"].attribute("x_min"))
        # late: keep the left lane until the last late_zone m, then the compliant merge
        late = (name == "late") & (world.y[:, i] > 0) & (x < works - u["late_zone"])
        # aborted: back to the left lane for d_abort s after t_abort
        abort = (name == "aborted") & (t > u["t_abort"]) & (t < u["t_abort"] + u["d_abort"])
        keep_left = late | abort | (name == "stop_works")
        out[:, 1] = np.where(keep_left, lane_steer(world, i, LEFT), out[:, 1])
        acc = out[:, 0]
        stop_gap = works - u["stop_at"] - (x + 3.65)
        acc = np.where(name == "stop_works", np.minimum(acc, _stop_accel(v, stop_gap)), acc)
        # crawl: early merge (the "early" base) at a crawl
        acc = np.where(name == "crawl", np.minimum(acts["early"][:, 0], 1.0 * (u["crawl_v"] - v)), acc)
        out[:, 1] = np.where(name == "crawl", acts["early"][:, 1], out[:, 1])
        # weave: the compliant target plus a sine
        wy = np.where(world.y[:, i] > 0, LEFT, RIGHT) + u["amp"] * np.sin(2 * np.pi * t / u["period"] + u["phase"])
        wy = np.clip(wy, -3.0, 3.0)
        out[:, 1] = np.where(name == "weave", lane_steer(world, i, wy), out[:, 1])
        # random: a random walk of the acceleration, a random lateral target
        rnd = name == "random"
        if rnd.any():
            u["rw"] = np.where(rnd, np.clip(u["rw"] + st.rng.normal(0, 0.5, len(t)), -6, 3), u["rw"])
            ry = np.clip(2.0 + 2.5 * np.sin(2 * np.pi * t / (2 * u["period"]) + u["phase"]), -3.0, 3.0)
            acc = np.where(rnd, u["rw"], acc)
            out[:, 1] = np.where(rnd, lane_steer(world, i, ry), out[:, 1])
        # behind: slow first
        acc = np.where((name == "behind") & (t < u["slow_t"]), np.clip(1.5 * (u["slow_v"] - v), -6, 3), acc)
        # braking events and stops for good, on top of any program
        ev = st.ev
        active = (t[:, None] >= ev[..., 0]) & (t[:, None] < ev[..., 0] + ev[..., 2])
        brake = np.where(active, ev[..., 1], 0.0).max(axis=1)
        acc = np.where(brake > 0, np.minimum(acc, -brake), acc)
        acc = np.where(t >= u["stop_t"], -4.0, acc)
        out[:, 1] = np.where(t >= u["drift_t"], lane_steer(world, i, u["drift_y"]), out[:, 1])
        acc = np.where(t < u["hold_t"], -4.0, acc)
        acc = acc + st.rng.normal(0.0, self.accel_noise, len(t))
        return stack_actions(np.clip(acc, -6.0, 3.0), out[:, 1])


class _State:
    """The programs of one world batch: per-world draws and the batch's generator."""

    def __init__(self, B: int, seed: int) -> None:
        self.rng = np.random.default_rng([seed, 11])
        self.prog = np.zeros(B, dtype=np.int64)
        self.u = {k: np.zeros(B) for k in ("late_zone", "t_abort", "d_abort", "stop_at", "crawl_v", "amp",
                                            "period", "phase", "slow_v", "slow_t", "stop_t", "rw", "hold_t")}
        self.u["drift_t"] = np.full(B, np.inf)  # no drift unless drift_prob draws one
        self.u["drift_y"] = np.zeros(B)
        self.ev = np.zeros((B, _MAX_EVENTS, 3))  # start, decel, duration


def _stop_accel(v: np.ndarray, gap: np.ndarray) -> np.ndarray:
    """Braking that stops within ``gap`` [m] (constant deceleration, at most 6 m/s^2)."""
    need = v * v / (2.0 * np.maximum(gap, 0.5))
    return np.where(gap > v * v / 4.0 + 5.0, 3.0, -np.minimum(need, 6.0))


def standing_probe(n: int, seed: int) -> tuple[dict[str, str], list[dict[str, float]]]:
    """``n`` worlds with b standing for good in c's lane (``keep_probe`` of ``zipper_v1``).

    Per world (one generator, ``seed``): b's rear axle at ``x ~ U[100, 290]`` m, ``y ~ U[-2.3, -1.0]``
    m (in the right lane, up to 1 m off its centre towards the line), heading ``U[-0.1, 0.1]`` rad,
    ``v = 0``; c comes up behind it at ``v ~ U[0, 14]`` m/s from a bumper gap ``U[v^2 / 6 + 3, 60]`` m
    (it can stop at 3 m/s^2 with 3 m to spare) on the right lane (``y ~ -2 + U[-0.3, 0.3]`` m, heading
    0); a drives ahead of b on the right lane, ``U[40, 150]`` m in front of it at ``U[8, 15]`` m/s. The
    worlds run for the episode time of the parameters they are rolled out with."""
    rng = np.random.default_rng(seed)
    points = []
    for _ in range(n):
        bx, by, bh = rng.uniform(100.0, 290.0), rng.uniform(-2.3, -1.0), rng.uniform(-0.1, 0.1)
        v = rng.uniform(0.0, 14.0)
        gap = rng.uniform(v * v / 6.0 + 3.0, 60.0)
        ahead, va = rng.uniform(40.0, 150.0), rng.uniform(8.0, 15.0)
        ya, yc = -2.0 + rng.uniform(-0.3, 0.3, size=2)
        pt = {"b.x": bx, "b.y": by, "b.heading": bh, "b.v": 0.0,
              "c.x": bx - 4.5 - gap, "c.y": yc, "c.heading": 0.0, "c.v": v,  # 4.5 m cars (experiments/standing_car.py)
              "a.x": bx + ahead, "a.y": ya, "a.heading": 0.0, "a.v": va}
        points.append({k: float(x) for k, x in pt.items()})
    return {"b": "stand"}, points
