"""The shared scenario machinery: params, the batched core, and the PettingZoo env (a batch of one).

A scenario is a small declaration (a :class:`Scenario` subclass: roles, chart files, reward charts
per role, spawn distribution, a frozen :class:`Params` subclass). :class:`ScenarioCore` owns the
loop for ``B`` worlds at once (a leading batch axis on every array, no Python loop over worlds or
vehicles in a step): dynamics (:mod:`scenarios.sim`), collisions, leaving the road, blocked areas,
one exact DFA monitor per chart, named reward terms per role, observations per role, termination
and truncation. :class:`TscParallelEnv` is the core with ``B = 1`` behind PettingZoo's
``ParallelEnv`` API.

Time. The simulation steps by ``dt`` [s]; an env step applies its action for ``action_repeat``
simulation steps. Charts are sampled once per env step (the trace's sample period is
``dt * action_repeat``), at reset (sample 0) and after every step; collisions, leaving the road
and blocked areas are checked at the same samples. An episode is truncated after
``round(episode_time / (dt * action_repeat))`` env steps (2000 at the paper's 40 s, 0.02 s).

Rewards per role: one named term per reward chart of the role, plus safety terms, summed
explicitly. A chart term is Eq. 3 of the seed paper (``tsc_core.rewards.paper_reward``, memoryless)
for a chart that is a sequence of nodes when ``reward_mode == "paper"``, and otherwise the monitor's
progress reward (``tsc_core.rewards.progress_reward``; always for premise-consequence charts). Chart
terms are paid on every ``reward_period``-th env step (the paper: every 5th) and are 0 on the other
steps. Safety terms are paid on the step the event happens (and that step ends the episode):
``collision`` (``-collision_penalty``), ``offroad`` (``-offroad_penalty``), and where the scenario
has blocked areas ``blocked_area`` (``-blocked_penalty``).

Observation per role (seed sec. 4.4): the margin of every distinct comparison or geometric atom of
the role's reward charts, then the role's own heading [rad] and speed [m/s] (and, for the roles in
``Scenario.followers``, the follower features of :mod:`scenarios.follower`), as float32. With
``obs_dedupe = "atoms"`` atoms whose margins are equal or opposite (``ego.y < 0`` and ``0 < ego.y``)
appear once; with ``"quantities"`` atoms that measure the same linear quantity up to a constant
and sign appear once (``other.x - ego.x > 50`` and ``other.x - ego.x < -50``). Names come from
:meth:`ScenarioCore.observation_names`, e.g. ``"margin[(other.x - ego.x) > 50]"``, ``"ego.heading"``.

Termination (per world, for all roles at once): a collision, a footprint leaving the road, a
footprint in a blocked area (``terminate_on_blocked``), an observation leaving its box (margins
beyond ``+-obs_range`` [m], heading beyond ``+-pi``, speed outside the vehicle limits; the returned
observation is clipped into the box), or, with ``end_when_decided``, every reward chart of the
agents either violated for good or holding on ``[0, now]``.

Letters fast path. ``CompiledChart.letters`` walks each view's expression tree per call (about
75 us per step for the overtaking chart at ``B = 1``, the largest cost of a step). The core instead
compiles every comparison atom into two linear forms over the state buffer, every geometric atom
into one vectorized call per (predicate, region), and every view into a truth table over its
atoms, so all letters of all charts cost a handful of numpy calls. Values agree with the
reference evaluator (exactly for the atom forms used by the shipped charts; in general up to
rounding of re-associated sums within an ulp of an atom's boundary); the tests compare them.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np

from tsc_core import ChartFile, CompiledChart, OnlineMonitor, Status
from tsc_core.geometry import (
    axis_aligned_box,
    box_overlap_margin,
    inside_margin,
    overlap_margin,
    rect_overlap_margin,
    rects_collide,
)
from tsc_core.rewards import paper_stage_values, progress_table
from tsc_core.views import And, BinOp, BoolConst, Compare, Evaluator, Func, Geo, Neg, Not, Num, Or, format_atom
from tsc_core.views import Attr as _Attr

from .follower import FEATURE_BOX, FEATURES, follower_features
from .sim import DEFAULT_LIMITS, LENGTH, WHEELBASE, WIDTH, BatchState, VehicleLimits, step_inplace

__all__ = ["MonitorBank", "Params", "ParamsError", "Scenario", "ScenarioCore", "TscParallelEnv"]

_FIELDS = ("x", "y", "heading", "v", "length", "width", "wheelbase")
_FIELD = {f: i for i, f in enumerate(_FIELDS)}


# ---------------------------------------------------------------------------------------------
# Params


class ParamsError(ValueError):
    """An unknown, mistyped or out-of-range scenario parameter."""


@dataclass(frozen=True)
class Params:
    """Parameters shared by every scenario (subclasses add their own, with units).

    Attributes:
        dt: simulation step [s], in (0, 0.5].
        action_repeat: simulation steps per env step, >= 1.
        episode_time: truncation time [s], > 0 (40 s in the paper).
        reward_period: chart reward terms are paid every this many env steps (paper: 5), >= 1.
        reward_mode: "paper" (Eq. 3 for charts that are sequences of nodes) or "progress".
        collision_penalty, offroad_penalty, blocked_penalty: size of the safety terms, >= 0.
        obs_range: observation box half-width for margins [m], > 0; beyond it the episode ends.
        obs_dedupe: "atoms" or "quantities" (see the module docstring).
        end_when_decided: end an episode once every agent's reward chart is decided.
        terminate_on_blocked: a footprint in a blocked area ends the episode.
    """

    dt: float = 0.02
    action_repeat: int = 1
    episode_time: float = 40.0
    reward_period: int = 5
    reward_mode: str = "paper"
    collision_penalty: float = 1.0
    offroad_penalty: float = 1.0
    blocked_penalty: float = 1.0
    obs_range: float = 250.0
    obs_dedupe: str = "atoms"
    end_when_decided: bool = False
    terminate_on_blocked: bool = True

    def __post_init__(self) -> None:
        for f in dataclasses.fields(self):
            value = getattr(self, f.name)
            default = f.default
            if isinstance(default, bool):
                ok = isinstance(value, (bool, np.bool_))
            elif isinstance(default, int):
                ok = isinstance(value, (int, np.integer)) and not isinstance(value, bool)
            elif isinstance(default, float):
                ok = isinstance(value, (int, float, np.integer, np.floating)) and not isinstance(value, bool)
                ok = ok and math.isfinite(value)
            else:
                ok = isinstance(value, type(default))
            if not ok:
                raise ParamsError(f"{type(self).__name__}.{f.name} must be a {type(default).__name__}, got {value!r}")
        self.validate()

    def validate(self) -> None:
        """Range checks; subclasses extend it (call ``super().validate()``)."""
        self._range("dt", 0.0, 0.5, lo_open=True)
        self._range("action_repeat", 1, 1000)
        self._range("episode_time", 0.0, 1e6, lo_open=True)
        self._range("reward_period", 1, 10**6)
        self._choice("reward_mode", ("paper", "progress"))
        self._choice("obs_dedupe", ("atoms", "quantities"))
        for name in ("collision_penalty", "offroad_penalty", "blocked_penalty"):
            self._range(name, 0.0, 1e6)
        self._range("obs_range", 0.0, 1e6, lo_open=True)
        if self.max_steps < 1:
            raise ParamsError("episode_time must last at least one env step (dt * action_repeat)")

    def _range(self, name: str, lo: float, hi: float, lo_open: bool = False) -> None:
        v = getattr(self, name)
        if v < lo or v > hi or (lo_open and v == lo):
            left = "(" if lo_open else "["
            raise ParamsError(f"{type(self).__name__}.{name} = {v!r} is outside {left}{lo}, {hi}]")

    def _choice(self, name: str, allowed: tuple[str, ...]) -> None:
        v = getattr(self, name)
        if v not in allowed:
            raise ParamsError(f"{type(self).__name__}.{name} = {v!r}: expected one of {', '.join(allowed)}")

    @property
    def step_dt(self) -> float:
        """Env step [s] = dt * action_repeat (the charts' sample period)."""
        return self.dt * self.action_repeat

    @property
    def max_steps(self) -> int:
        """Env steps until truncation."""
        return int(round(self.episode_time / self.step_dt))

    @classmethod
    def from_kwargs(cls, **kwargs: Any) -> Params:
        """Build from keyword arguments; an unknown name raises ParamsError listing the known ones."""
        known = [f.name for f in dataclasses.fields(cls)]
        unknown = sorted(set(kwargs) - set(known))
        if unknown:
            raise ParamsError(f"unknown parameter(s) {', '.join(unknown)} for {cls.__name__} (known: {', '.join(known)})")
        return cls(**kwargs)


# ---------------------------------------------------------------------------------------------
# Scenario declaration


class Scenario:
    """A scenario declaration (subclass it; no state, no loop).

    Class attributes:
        id: registry id with version, e.g. ``"zipper_v0"``.
        params_cls: the frozen Params subclass.
        roles: vehicle names (chart entities), in state-column order.
        agent_roles: roles that act through ``step`` by default (the others use ``default_drivers``).
        drivers: role -> {name: scripted driver} (objects with ``act_batch(world, role)``, see
            :mod:`scenarios.drivers`): what ``builtin:NAME``, ``--guide ROLE=NAME`` and
            ``scenarios.drivers.lookup`` find; every role ships ``"compliant"``, the role under
            test also at least one violator.
        default_drivers: role -> name in ``drivers[role]`` for the roles that are not agents.
        role_under_test: the role the bench hands to the controller under test by default.
        reward_charts: role -> names of the charts that give its reward terms.
        rule_charts: names of the charts a compliance report judges (the role under test's rules).
        script_charts: names of charts a report shows beside the rule without judging by them
            (e.g. the scenario's script: a car that merges and then blocks the lane satisfies the
            rule alone).
        road: (y_min, y_max) of the road [m]; a footprint beyond it is off the road.
        blocked_regions: names of chart regions no footprint may overlap.
        lanes: the lane bands ``(y_min, y_max)`` [m] (for the follower observations).
        followers: roles whose observation ends with the follower features of
            :mod:`scenarios.follower` (gaps and closing speeds to the leaders in the own and the
            adjacent lane band, the lateral state of a merging car), after heading and speed.
    """

    id: ClassVar[str]
    params_cls: ClassVar[type[Params]] = Params
    roles: ClassVar[tuple[str, ...]]
    agent_roles: ClassVar[tuple[str, ...]]
    drivers: ClassVar[Mapping[str, Mapping[str, Any]]] = {}
    default_drivers: ClassVar[Mapping[str, str]] = {}
    role_under_test: ClassVar[str | None] = None
    reward_charts: ClassVar[Mapping[str, tuple[str, ...]]]
    rule_charts: ClassVar[tuple[str, ...]]
    script_charts: ClassVar[tuple[str, ...]] = ()
    road: ClassVar[tuple[float, float]] = (-4.0, 4.0)
    blocked_regions: ClassVar[tuple[str, ...]] = ()
    lanes: ClassVar[tuple[tuple[float, float], ...]] = ()
    followers: ClassVar[tuple[str, ...]] = ()
    vehicle_size: ClassVar[tuple[float, float, float]] = (LENGTH, WIDTH, WHEELBASE)

    @classmethod
    def chart_files(cls) -> dict[str, ChartFile]:
        """Every monitored chart by name (built once per process)."""
        raise NotImplementedError

    @classmethod
    def spawn(cls, rng: np.random.Generator, params: Params) -> np.ndarray:
        """Initial ``(N, 4)`` array ``[x, y, heading, v]`` per role for one world."""
        raise NotImplementedError


# ---------------------------------------------------------------------------------------------
# Compiled bundle: charts, fast letters, reward tables (built once per scenario and sample period)


def _linear(expr: Any, col_of) -> tuple[list[tuple[int, float]], float] | None:
    """(terms in tree order, constant) of a linear numeric expression, or None."""
    if isinstance(expr, Num):
        return [], expr.value
    if isinstance(expr, _Attr):
        if expr.is_region:
            return None
        return [(col_of(expr.owner, expr.attr), 1.0)], 0.0
    if isinstance(expr, Neg):
        inner = _linear(expr.arg, col_of)
        return None if inner is None else ([(c, -k) for c, k in inner[0]], -inner[1])
    if isinstance(expr, BinOp):
        a, b = _linear(expr.left, col_of), _linear(expr.right, col_of)
        if a is None or b is None:
            return None
        if expr.op in "+-":
            s = 1.0 if expr.op == "+" else -1.0
            return a[0] + [(c, s * k) for c, k in b[0]], a[1] + s * b[1]
        if expr.op == "*" and (not a[0] or not b[0]):
            (terms, const), f = (b, a[1]) if not a[0] else (a, b[1])
            return [(c, f * k) for c, k in terms], f * const
        if expr.op == "/" and not b[0] and b[1] != 0:
            return [(c, k / b[1]) for c, k in a[0]], a[1] / b[1]
    return None


def _region_consts(expr: Any, board) -> Any:
    """Replace region attributes by numbers (they are static)."""
    if isinstance(expr, _Attr) and expr.is_region:
        return Num(board.regions[expr.owner].attribute(expr.attr))
    if isinstance(expr, Neg):
        return Neg(_region_consts(expr.arg, board))
    if isinstance(expr, BinOp):
        return BinOp(expr.op, _region_consts(expr.left, board), _region_consts(expr.right, board))
    return expr


def _truth(expr: Any, value: Mapping[Any, bool]) -> bool:
    if isinstance(expr, (Compare, Geo)):
        return value[expr]
    if isinstance(expr, BoolConst):
        return expr.value
    if isinstance(expr, Not):
        return not _truth(expr.arg, value)
    if isinstance(expr, And):
        return all(_truth(a, value) for a in expr.args)
    assert isinstance(expr, Or)
    return any(_truth(a, value) for a in expr.args)


def _num_closure(expr: Any, board, col_of):
    """``flat (B, 7N) -> value`` for a numeric expression of state columns, region attributes,
    constants, + - * /, abs, min, max (None for anything else); the Evaluator's operations."""
    if isinstance(expr, Num):
        v = expr.value
        return lambda flat: v
    if isinstance(expr, _Attr):
        if expr.is_region:
            v = board.regions[expr.owner].attribute(expr.attr)
            return lambda flat: v
        if expr.attr not in _FIELD:
            return None
        c = col_of(expr.owner, expr.attr)
        return lambda flat: flat[:, c]
    if isinstance(expr, Neg):
        f = _num_closure(expr.arg, board, col_of)
        return None if f is None else (lambda flat: -f(flat))
    if isinstance(expr, BinOp):
        fa, fb = _num_closure(expr.left, board, col_of), _num_closure(expr.right, board, col_of)
        if fa is None or fb is None:
            return None
        op = {"+": np.add, "-": np.subtract, "*": np.multiply, "/": np.divide}[expr.op]

        return lambda flat: op(fa(flat), fb(flat))  # called under errstate(divide, invalid ignored)
    if isinstance(expr, Func) and expr.name in ("abs", "min", "max"):
        fs = [_num_closure(a, board, col_of) for a in expr.args]
        if any(f is None for f in fs):
            return None
        if expr.name == "abs":
            return lambda flat: np.abs(fs[0](flat))
        red = np.minimum if expr.name == "min" else np.maximum

        def reduce(flat):
            out = fs[0](flat)
            for f in fs[1:]:
                out = red(out, f(flat))
            return out

        return reduce
    return None


class _Letters:
    """Vectorized atoms -> views -> letters of several charts over one state buffer ``(B, 7, N)``."""

    MAX_VIEW_ATOMS = 16

    def __init__(self, roles: Sequence[str], charts: Sequence[CompiledChart]) -> None:
        n = len(roles)
        ridx = {r: i for i, r in enumerate(roles)}

        def col_of(owner: str, attr: str) -> int:
            return _FIELD[attr] * n + ridx[owner]

        views: list = []  # unique view expressions
        view_key: dict = {}
        atoms: list = []  # unique atoms
        atom_board: dict = {}
        for c in charts:
            for v in c.views:
                if v.expr not in view_key:
                    view_key[v.expr] = len(views)
                    views.append(v)
                for a in v.atoms:
                    if a not in atom_board:
                        atom_board[a] = v.board
                        atoms.append(a)
        cmp_atoms, geo_atoms, slow_atoms, sides = [], [], [], []
        for a in atoms:
            if isinstance(a, Compare):
                board = atom_board[a]
                lo, hi = (a.left, a.right) if a.op in ("<", "<=") else (a.right, a.left)
                flo = _linear(_region_consts(lo, board), col_of)
                fhi = _linear(_region_consts(hi, board), col_of)
                if flo is not None and fhi is not None and all(math.isfinite(f[1]) for f in (flo, fhi)):
                    cmp_atoms.append(a)
                    sides.append((flo, fhi, a.op in ("<", ">")))
                    continue
            if isinstance(a, Geo):
                geo_atoms.append(a)
            else:
                slow_atoms.append(a)
        self.atoms = tuple(cmp_atoms + geo_atoms + slow_atoms)
        self.atom_index = {a: i for i, a in enumerate(self.atoms)}
        self.n_cmp = len(cmp_atoms)
        # linear sides: (2 * n_cmp, K) column indices and coefficients, constants
        k_max = max([1] + [max(len(lo[0]), len(hi[0])) for lo, hi, _ in sides])
        forms = [lo for lo, _, _ in sides] + [hi for _, hi, _ in sides]
        self._side_idx = np.zeros((len(forms), k_max), dtype=np.intp)
        self._side_coef = np.zeros((len(forms), k_max))
        self._side_const = np.array([f[1] for f in forms], dtype=float)
        for s, (terms, _) in enumerate(forms):
            for k, (c, coef) in enumerate(terms):
                self._side_idx[s, k], self._side_coef[s, k] = c, coef
        self._strict = np.array([st for _, _, st in sides], dtype=bool)
        self.linear_form = {}  # atom -> (dense margin coefficients over the buffer, constant)
        for a, (lo, hi, _) in zip(cmp_atoms, sides):
            w = np.zeros(7 * n)
            for c, k in hi[0]:
                w[c] += k
            for c, k in lo[0]:
                w[c] -= k
            self.linear_form[a] = (w, hi[1] - lo[1])
        # geometric atoms grouped by (predicate, target)
        groups: dict = {}
        for a in geo_atoms:
            groups.setdefault((a.pred, a.target, a.target_is_region), []).append(a)
        self._geo = []
        for (pred, target, is_region), members in groups.items():
            board = atom_board[members[0]]
            tgt = board.regions[target].vertices if is_region else ridx[target]
            box = axis_aligned_box(tgt) if is_region else None
            if pred == "inside":
                fn = inside_margin
            elif box is not None:
                fn = _BoxOverlap(box)
            else:
                fn = overlap_margin if is_region else rect_overlap_margin  # footprints are rectangles
            cols = np.array([self.atom_index[a] for a in members])
            ents = np.array([ridx[a.entity] for a in members])
            self._geo.append((fn, tgt, is_region, ents, cols, (pred, target) if is_region else None))
        self._slow = [(self.atom_index[a], a, atom_board[a]) for a in slow_atoms]
        # non-linear comparisons (products, quotients, abs/min/max of state columns, e.g. the RSS
        # distance of the safe-distance charts) compiled into closures over the flat buffer: the
        # same numpy operations in the same order as the Evaluator, without its per-call tree walk
        self._compiled_slow = []
        for j, a, board in self._slow:
            if isinstance(a, Compare):
                fl, fr = _num_closure(a.left, board, col_of), _num_closure(a.right, board, col_of)
                if fl is not None and fr is not None:
                    self._compiled_slow.append((j, a.op, fl, fr))
        done = {j for j, *_ in self._compiled_slow}
        self._slow = [t for t in self._slow if t[0] not in done]
        # the slow atoms read their signals from the buffer they are given (a masked reset passes a
        # subset of the worlds): signal name -> flat column
        self._sig_cols = [(f"{r}.{f}", _FIELD[f] * n + i) for i, r in enumerate(roles) for f in _FIELDS]
        # views: truth tables over their atoms
        n_atoms = len(self.atoms)
        self.views = tuple(views)
        self._w = np.zeros((n_atoms, len(views)), dtype=np.int64)
        tables, offsets = [], []
        off = 0
        for j, v in enumerate(views):
            va = v.atoms
            if len(va) > self.MAX_VIEW_ATOMS:
                raise ValueError(f"view {v.text!r} has {len(va)} atoms; the table path supports {self.MAX_VIEW_ATOMS}")
            for pos, a in enumerate(va):
                self._w[self.atom_index[a], j] += 1 << pos
            tab = np.array(
                [_truth(v.expr, {a: bool(bits >> p & 1) for p, a in enumerate(va)}) for bits in range(1 << len(va))]
            )
            tables.append(tab)
            offsets.append(off)
            off += len(tab)
        self._table = np.concatenate(tables) if tables else np.zeros(1, dtype=bool)
        self._view_off = np.array(offsets, dtype=np.int64)
        self._view_idx = _BitProduct(self._w, self._view_off)
        # charts: letter weights (n_views, n_charts)
        self.chart_views = []  # per chart: global view index of each bit
        self._lw = np.zeros((len(views), len(charts)), dtype=np.int64)
        for ci, c in enumerate(charts):
            idx = [view_key[v.expr] for v in c.views]
            self.chart_views.append(np.array(idx, dtype=np.intp))
            for bit, j in enumerate(idx):
                self._lw[j, ci] += 1 << bit
        self._letter_idx = _BitProduct(self._lw, np.zeros(len(charts), dtype=np.int64))
        self._all_strict = bool(self._strict.all())

    def evaluate(
        self,
        flat: np.ndarray,
        corners: np.ndarray,
        signals: Mapping[str, np.ndarray],
        known=None,
        margins: np.ndarray | None = None,
        values: np.ndarray | None = None,
    ):
        """Atom margins and values ``(B, n_atoms)``, view values ``(B, n_views)``, letters ``(B, C)``.

        ``known``: ``{("overlaps", region): (value, margin)}`` of shape (B, N) already computed.
        ``margins`` / ``values``: optional output buffers ``(B, n_atoms)`` (float64 / bool).
        """
        B = flat.shape[0]
        n_atoms = len(self.atoms)
        if margins is None:
            margins = np.empty((B, n_atoms))
        if values is None:
            values = np.empty((B, n_atoms), dtype=bool)
        nc = self.n_cmp
        if nc:
            g = flat[:, self._side_idx]  # (B, 2 n_cmp, K)
            side = g[:, :, 0] * self._side_coef[:, 0]
            for k in range(1, g.shape[2]):
                side += g[:, :, k] * self._side_coef[:, k]
            side += self._side_const
            lo, hi = side[:, :nc], side[:, nc:]
            np.subtract(hi, lo, out=margins[:, :nc])
            if self._all_strict:
                np.less(lo, hi, out=values[:, :nc])
            else:
                values[:, :nc] = np.where(self._strict, lo < hi, lo <= hi)
        for fn, tgt, is_region, ents, cols, key in self._geo:
            if known and key in known:
                val, marg = known[key][0][:, ents], known[key][1][:, ents]
            else:
                val, marg = fn(corners[:, ents], tgt if is_region else corners[:, tgt, None])
            values[:, cols] = val
            margins[:, cols] = marg
        if self._compiled_slow:
            with np.errstate(divide="ignore", invalid="ignore"):
                for j, op, fl, fr in self._compiled_slow:
                    left, right = fl(flat), fr(flat)
                    if op in ("<", "<="):
                        margins[:, j] = np.subtract(right, left)
                        values[:, j] = np.less(left, right) if op == "<" else np.less_equal(left, right)
                    else:
                        margins[:, j] = np.subtract(left, right)
                        values[:, j] = np.greater(left, right) if op == ">" else np.greater_equal(left, right)
        if self._slow:
            ev = None
            signals = {name: flat[:, col] for name, col in self._sig_cols}
            for j, atom, board in self._slow:
                ev = Evaluator(board, signals) if ev is None or ev.board is not board else ev
                val, marg = ev.atom(atom)
                values[:, j] = val
                margins[:, j] = marg
        view_values = self._table[self._view_idx(values)]
        letters = self._letter_idx(view_values)
        return margins, values, view_values, letters


class _BoxOverlap:
    """``overlaps(entity, box region)`` in closed form (:func:`tsc_core.geometry.box_overlap_margin`)."""

    def __init__(self, box: tuple[float, float, float, float]) -> None:
        self.box = box

    def __call__(self, corners: np.ndarray, _target: Any = None) -> tuple[np.ndarray, np.ndarray]:
        return box_overlap_margin(corners, *self.box)


class _BitProduct:
    """``bools (B, n) -> bools.astype(int64) @ W + off``, exactly, via packed bytes and per-byte tables.

    (An integer matmul costs ~1 ns per multiply-add and BLAS is not exact-friendly; a byte of 8
    bools indexes a precomputed row of its weighted sum, so the product is ceil(n / 8) row gathers.)
    """

    def __init__(self, w: np.ndarray, off: np.ndarray) -> None:
        n, m = w.shape
        self.n_bytes = nb = max(1, -(-n // 8))
        wp = np.zeros((nb * 8, m), dtype=np.int64)
        wp[:n] = w
        bits = (np.arange(256)[:, None] >> np.arange(8)) & 1  # (256, 8)
        tab = np.einsum("vb,qbm->qvm", bits, wp.reshape(nb, 8, m))  # (nb, 256, m)
        tab[0] += off
        dtype = np.int32 if np.abs(tab).sum(axis=0).max() < 2**31 else np.int64
        self.tab = np.ascontiguousarray(tab.reshape(nb * 256, m), dtype=dtype)
        self.byte_off = (256 * np.arange(nb)).astype(np.intp)
        self.n = n

    def __call__(self, values: np.ndarray) -> np.ndarray:
        if self.n == 0:
            return np.repeat(self.tab[:1], len(values), axis=0)
        packed = np.packbits(values, axis=1, bitorder="little")  # (B, n_bytes) uint8
        if self.n_bytes == 1:
            return self.tab[packed[:, 0]]
        rows = self.tab[packed + self.byte_off]  # (B, n_bytes, m)
        out = rows[:, 0]
        for q in range(1, self.n_bytes):
            out += rows[:, q]
        return out


class MonitorBank:
    """One exact online monitor per chart, stepped together (one table lookup per sample).

    Equivalent to one :class:`tsc_core.monitor.OnlineMonitor` per chart (same DFA states, same
    Status codes; :meth:`monitor` returns one with the current state of a chart). ``state`` is
    ``(B, C)`` int32 (DFA state of chart ``c`` in world ``b``), ``first_violation`` ``(B, C)`` the
    sample index at which the chart became violated for good (-1: not yet), ``samples`` ``(B,)``.
    """

    def __init__(self, charts: Sequence[CompiledChart], batch_size: int) -> None:
        self.charts = tuple(charts)
        self.batch_size = batch_size
        # charts too large for a full table are stepped on their lazy automaton (a one-state dummy
        # region in the flat table keeps the fast path branch-free); their info lives after the tables
        self._lazy = [c for c, ch in enumerate(charts) if not ch.uses_table]
        tables = [ch.dfa if ch.uses_table else None for ch in charts]
        sizes = [1 if t is None else t.n_states for t in tables]
        self._off = np.cumsum([0] + sizes[:-1]).astype(np.int64)
        width = max([1] + [t.table.shape[1] for t in tables if t is not None])
        table = np.zeros((sum(sizes) or 1, width), dtype=np.int32)
        for t, o in zip(tables, self._off):
            if t is not None:
                table[o : o + t.table.shape[0], : t.table.shape[1]] = t.table
        self._tab = table

        def arr(name: str, dummy) -> list:
            return [getattr(ch, name) if ch.uses_table else np.array([dummy]) for ch in charts]

        self._status = np.concatenate(arr("status", Status.PENDING) or [np.zeros(1)]).astype(np.int64)
        self._holds = np.concatenate(arr("holds", False) or [np.zeros(1, bool)])
        self._can_hold = np.concatenate(arr("can_hold", True) or [np.zeros(1, bool)])
        self._width = width
        self._flat_tab = table.ravel()
        self._violated = self._status == Status.VIOLATED
        # (global state, 3): status, holds, can_hold as ints (one gather for an info dict)
        self._info = np.stack([self._status, self._holds, self._can_hold], axis=1).astype(np.int64)
        self._info_lazy: tuple = ()
        self.state = np.zeros((batch_size, len(charts)), dtype=np.int32)
        self.first_violation = np.full((batch_size, len(charts)), -1, dtype=np.int64)
        self.samples = np.zeros(batch_size, dtype=np.int64)

    def reset(self, mask: np.ndarray | None = None) -> None:
        sel = slice(None) if mask is None else mask
        self.state[sel] = 0
        self.first_violation[sel] = -1
        self.samples[sel] = 0

    def step(self, letters: np.ndarray, mask: np.ndarray | None = None) -> None:
        """Advance every chart of every world (or of the worlds in ``mask``) by one sample."""
        if self._lazy:
            return self._step_lazy(letters, mask)
        g = self.state + self._off
        g *= self._width
        g += letters
        nxt = self._flat_tab[g]
        if mask is None:
            self.state[...] = nxt
        else:
            self.state[mask] = nxt[mask]
        np.add(self.state, self._off, out=g)
        newly = self._violated[g]
        newly &= self.first_violation < 0
        if mask is not None:
            newly &= mask[:, None]
        if newly.any():
            self.first_violation[newly] = np.broadcast_to(self.samples[:, None], newly.shape)[newly]
        if mask is None:
            self.samples += 1
        else:
            self.samples[mask] += 1

    def _step_lazy(self, letters: np.ndarray, mask: np.ndarray | None) -> None:
        """:meth:`step` with some charts on their lazy automaton (vectorised lookup of seen cells)."""
        lz = self._lazy
        g = self.state + self._off
        g *= self._width
        g += letters
        g[:, lz] = self._off[lz] * self._width  # the lazy charts' dummy rows
        nxt = self._flat_tab[g]
        for c in lz:
            nxt[:, c] = self.charts[c].lazy_table.step(self.state[:, c], letters[:, c])
        if mask is None:
            self.state[...] = nxt
        else:
            self.state[mask] = nxt[mask]
        newly = self.status == Status.VIOLATED
        newly &= self.first_violation < 0
        if mask is not None:
            newly &= mask[:, None]
        if newly.any():
            self.first_violation[newly] = np.broadcast_to(self.samples[:, None], newly.shape)[newly]
        if mask is None:
            self.samples += 1
        else:
            self.samples[mask] += 1

    def _lazy_info(self) -> tuple[np.ndarray, np.ndarray]:
        """Info rows of the lazy charts' states seen so far, after the tables, and their offsets."""
        sizes = tuple(self.charts[c].auto.n_states for c in self._lazy)
        if not self._info_lazy or self._info_lazy[0] != sizes:
            rows, offs, at = [self._info], [], len(self._info)
            for c, n in zip(self._lazy, sizes):
                ch, states = self.charts[c], np.arange(n)
                rows.append(np.stack([ch.status_of(states), ch.holds_of(states), ch.can_hold_of(states)], axis=1))
                offs.append(at)
                at += n
            self._info_lazy = (sizes, np.concatenate(rows).astype(np.int64), np.array(offs, dtype=np.int64))
        return self._info_lazy[1], self._info_lazy[2]

    @property
    def info_table(self) -> np.ndarray:
        """``(global state, 3)``: status, holds, can_hold as ints (index with :meth:`global_states`)."""
        return self._lazy_info()[0] if self._lazy else self._info

    def global_states(self) -> np.ndarray:
        """``(B, C)`` index of each chart's current state in :attr:`info_table`."""
        g = self.state + self._off
        if self._lazy:
            g[:, self._lazy] = self.state[:, self._lazy] + self._lazy_info()[1]
        return g

    def _column(self, k: int) -> np.ndarray:
        """Column k (status, holds, can_hold) per world and chart, table charts and lazy ones."""
        g = self.state + self._off
        g[:, self._lazy] = self._off[self._lazy]  # their dummy rows; overwritten below
        out = (self._status, self._holds, self._can_hold)[k][g]
        for c in self._lazy:
            ch = self.charts[c]
            out[:, c] = (ch.status_of, ch.holds_of, ch.can_hold_of)[k](self.state[:, c])
        return out

    @property
    def status(self) -> np.ndarray:
        """``(B, C)`` Status codes."""
        return self._column(0) if self._lazy else self._status[self.state + self._off]

    @property
    def holds(self) -> np.ndarray:
        return self._column(1) if self._lazy else self._holds[self.state + self._off]

    @property
    def can_hold(self) -> np.ndarray:
        return self._column(2) if self._lazy else self._can_hold[self.state + self._off]

    def monitor(self, c: int) -> OnlineMonitor:
        """A standalone OnlineMonitor for chart ``c`` holding the current state (a copy)."""
        m = OnlineMonitor(self.charts[c], self.batch_size)
        m.state[...] = self.state[:, c]
        m.samples[...] = self.samples
        m.first_violation[...] = self.first_violation[:, c]
        return m


@dataclass(eq=False)
class _Bundle:
    """Everything compiled for one scenario and sample period (immutable after construction)."""

    names: tuple[str, ...]
    files: dict[str, ChartFile]
    compiled: tuple[CompiledChart, ...]
    letters: _Letters
    paper_ok: tuple[bool, ...]
    progress: tuple[Any, ...]
    regions: dict[str, Any]


_BUNDLES: dict[tuple[str, float], _Bundle] = {}


def _bundle(scenario: type[Scenario], sample_dt: float) -> _Bundle:
    key = (scenario.id, round(sample_dt, 12))
    hit = _BUNDLES.get(key)
    if hit is None:
        files = scenario.chart_files()
        names = tuple(files)
        compiled = tuple(files[n].compile(sample_dt) for n in names)
        paper_ok = []
        for c in compiled:
            try:
                paper_stage_values(c)
                paper_ok.append(True)
            except ValueError:
                paper_ok.append(False)
        regions: dict[str, Any] = {}
        for f in files.values():
            regions.update(f.board.regions)
        hit = _Bundle(
            names,
            files,
            compiled,
            _Letters(scenario.roles, compiled),
            tuple(paper_ok),
            tuple(progress_table(c) if c.uses_table else None for c in compiled),  # None: built when asked
            regions,
        )
        _BUNDLES[key] = hit
    return hit


# ---------------------------------------------------------------------------------------------
# The batched core

_U0 = np.array([-1.0, 1.0, 1.0, -1.0])  # footprint corners in (length/2, width/2) units: x
_U1 = np.array([-1.0, -1.0, 1.0, 1.0])  # and y (tsc_core.geometry._UNIT_CORNERS)


class _Scratch:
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


def _reduce_last(op: np.ufunc, a: np.ndarray, out: np.ndarray) -> np.ndarray:
    """``op.reduce(a, axis=-1, out=out)`` for an exact op (min, max, or): a reduce call for small
    batches, a chain of elementwise calls for large ones (numpy reduces a short last axis slowly)."""
    if a.shape[0] < max(64, 8 * a.shape[-1]) or a.shape[-1] < 2:
        return op.reduce(a, axis=-1, out=out)
    op(a[..., 0], a[..., 1], out=out)
    for k in range(2, a.shape[-1]):
        op(out, a[..., k], out=out)
    return out


class _PolyOverlap:
    """Footprints overlapping a general convex region (:func:`tsc_core.geometry.overlap_margin`)."""

    def __init__(self, poly: np.ndarray) -> None:
        self.poly = poly

    def __call__(self, corners: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return overlap_margin(corners, self.poly)


def _paper_table(compiled: CompiledChart) -> np.ndarray:
    """Eq. 3 per letter of a sequence-of-nodes chart: ``tab[letter] == paper_reward(views of letter)``."""
    bits, stage = paper_stage_values(compiled)
    letters = np.arange(1 << len(compiled.views), dtype=np.int64)
    out = np.full(len(letters), -1.0)
    for b, value in zip(bits, stage):  # later nodes overwrite earlier ones, as paper_reward
        out = np.where(letters >> b & 1, value, out)
    return out



@dataclass
class StepResult:
    """What :meth:`ScenarioCore.step` returns; arrays have the batch axis first.

    ``obs[role]`` (B, d) float32, ``reward[role]`` (B,), ``terms[role][name]`` (B,),
    ``terminated`` / ``truncated`` (B,) bool (for every role of the world).
    """

    obs: dict[str, np.ndarray]
    reward: dict[str, np.ndarray]
    terms: dict[str, dict[str, np.ndarray]]
    terminated: np.ndarray
    truncated: np.ndarray


class ScenarioCore:
    """``B`` worlds of one scenario, stepped together.

    Args:
        scenario: the Scenario subclass.
        batch_size: ``B``.
        params: its Params (default: the defaults).
        drivers: role -> scripted batched driver (a name in ``scenario.drivers[role]`` or an object with
            ``act_batch(core, role) -> (B, 2)``); roles not in ``agent_roles`` get their default.
        external: roles whose actions ``step`` receives, in order (default: the agent roles
            without a driver).

    Attributes (arrays are views of live buffers; copy what you keep):
        roles, external, drivers, params, batch_size, dt (env step [s]), max_steps
        state: BatchState (B, N); x, y, heading, v, length, width: (B, N) [m, rad, m/s]
        t: (B,) time [s]; steps: (B,) env steps since reset
        collision, offroad, blocked: (B, N) bool at the last sample; out_of_bounds (B,)
        chart_names; monitors: MonitorBank (status (B, C) etc.); margins (B, n_atoms); view_values
        obs, reward, terms, terminated, truncated: the last step's outputs
    """

    def __init__(
        self,
        scenario: type[Scenario],
        batch_size: int = 1,
        params: Params | None = None,
        drivers: Mapping[str, Any] | None = None,
        external: Sequence[str] | None = None,
        limits: VehicleLimits = DEFAULT_LIMITS,
    ) -> None:
        from .drivers import lookup

        if not isinstance(batch_size, (int, np.integer)) or batch_size < 1:
            raise ValueError(f"batch_size must be a positive int, got {batch_size!r}")
        self.scenario = scenario
        self.params = params if params is not None else scenario.params_cls()
        if not isinstance(self.params, scenario.params_cls):
            raise ParamsError(f"{scenario.id} needs {scenario.params_cls.__name__}, got {type(self.params).__name__}")
        self.batch_size = B = int(batch_size)
        self.roles = tuple(scenario.roles)
        self.role_index = {r: i for i, r in enumerate(self.roles)}
        N = len(self.roles)
        self.limits = limits
        drivers = dict(drivers or {})
        for r in drivers:
            if r not in self.role_index:
                raise ValueError(f"unknown role {r!r} for {scenario.id} (roles: {', '.join(self.roles)})")
        if external is None:
            external = [r for r in scenario.agent_roles if r not in drivers]
        self.external = tuple(external)
        for r in self.roles:
            if r not in self.external and r not in drivers:
                if r in scenario.default_drivers:
                    drivers[r] = scenario.default_drivers[r]
                else:
                    raise ValueError(f"role {r!r} of {scenario.id} needs a driver or must be external")
        self.drivers = {}
        for r, d in drivers.items():
            if r in self.external:
                raise ValueError(f"role {r!r} is both external and driven")
            if isinstance(d, str):
                d = lookup(scenario, r, d)
            if not hasattr(d, "act_batch"):
                raise TypeError(f"driver for {r!r} must have act_batch(core, role)")
            self.drivers[r] = d
        self._ext_idx = np.array([self.role_index[r] for r in self.external], dtype=np.intp)

        p = self.params
        self.dt = p.step_dt
        self.max_steps = p.max_steps
        b = self._bundle = _bundle(scenario, p.step_dt)
        self.chart_names = b.names
        self.chart_index = {n: i for i, n in enumerate(b.names)}
        self.compiled = dict(zip(b.names, b.compiled))
        self.regions = b.regions
        self.monitors = MonitorBank(b.compiled, B)

        # state buffer (B, 7, N): BatchState fields are views into it
        self._buf = np.zeros((B, len(_FIELDS), N))
        self.state = BatchState.zeros(B, N)
        for k, f in enumerate(_FIELDS):
            setattr(self.state, f, self._buf[:, k, :])
        ln, wd, wb = scenario.vehicle_size
        self._buf[:, 4], self._buf[:, 5], self._buf[:, 6] = ln, wd, wb
        self._flat = self._buf.reshape(B, -1)
        self.signals = {f"{r}.{f}": self._buf[:, k, i] for k, f in enumerate(_FIELDS) for i, r in enumerate(self.roles)}
        self._act = np.zeros((B, N, 2))
        self.t = np.zeros(B)
        self.steps = np.zeros(B, dtype=np.int64)
        self._rngs = [np.random.default_rng() for _ in range(B)]
        self._blocked_polys = [b.regions[n].vertices for n in scenario.blocked_regions]
        self._blocked_fns = []
        for poly in self._blocked_polys:
            box = axis_aligned_box(poly)
            self._blocked_fns.append(_BoxOverlap(box) if box is not None else _PolyOverlap(poly))
        i, j = np.triu_indices(N, k=1)
        self._pairs = (i, j)
        self._upper = np.triu(np.ones((N, N), dtype=bool), k=1)
        self._radius = 0.5 * math.hypot(ln, wd)
        self._near_gap = 2 * self._radius + 2 * WHEELBASE  # rear axles: centres lie wheelbase/2 ahead
        self._accel, self._steer = self._act[:, :, 0], self._act[:, :, 1]
        n_ext = len(self.external)
        self._act_shape = (B, n_ext, 2)
        self._ext_slice = slice(0, n_ext) if list(self._ext_idx) == list(range(n_ext)) else None
        self._driver_list = [(r, self.role_index[r], d) for r, d in self.drivers.items()]

        self._build_rewards()
        self._build_observations()
        self._S = _Scratch(B, N, len(b.letters.atoms), len(self._obs_all), self._n_extra)
        F = self._S.F  # (3, B, N) live flags
        self.collision, self.offroad, self.blocked = F[0], F[1], F[2]
        self.out_of_bounds = self._S.oob
        self.margins = self._S.M[:, : len(b.letters.atoms)]
        self.letters = np.zeros((B, len(b.names)), dtype=np.int64)
        self.view_values = np.zeros((B, len(b.letters.views)), dtype=bool)
        self._obs_arr = np.zeros((B, len(self._obs_all)), dtype=np.float32)
        self._sampled = False
        self.terminated = np.zeros(B, dtype=bool)
        self.truncated = np.zeros(B, dtype=bool)
        self.obs: dict[str, np.ndarray] = {}
        self.reward: dict[str, np.ndarray] = {}
        self.terms: dict[str, dict[str, np.ndarray]] = {}

    # -- declaration-derived tables ---------------------------------------------------------------

    def _build_rewards(self) -> None:
        sc, p, b = self.scenario, self.params, self._bundle
        self._reward_spec: dict[str, list[tuple[str, int, str]]] = {}
        for r in self.roles:
            spec = []
            for name in sc.reward_charts.get(r, ()):
                c = self.chart_index[name]
                mode = "paper" if (p.reward_mode == "paper" and b.paper_ok[c]) else "progress"
                spec.append((name, c, mode))
            self._reward_spec[r] = spec
        self._safety = [("collision", p.collision_penalty), ("offroad", p.offroad_penalty)]
        if sc.blocked_regions:
            self._safety.append(("blocked_area", p.blocked_penalty))
        # vectorized layout: one row per (role, term), role-major, in term_names order
        layout, chart_rows, saf_rows, saf_src, saf_pen, segments = {}, {}, [], [], [], []
        row = 0
        for r in self.roles:
            names, start = [], row
            for name, c, mode in self._reward_spec[r]:
                chart_rows.setdefault((c, mode), []).append(row)
                names.append((name, row))
                row += 1
            for s_i, (name, penalty) in enumerate(self._safety):
                saf_rows.append(row)
                saf_src.append((s_i, self.role_index[r]))
                saf_pen.append(-penalty)
                names.append((name, row))
                row += 1
            layout[r] = names
            segments.append(list(range(start, row)))
        self._n_terms = row
        self._term_layout = layout
        self._role_rows = segments
        self._chart_terms = []
        for (c, mode), rows in chart_rows.items():
            if mode == "paper":
                tab = np.asarray(_paper_table(b.compiled[c]), dtype=np.float64)
            else:  # a chart without a full table: per-state values on demand (indexable like an array)
                tab = b.progress[c].value if b.progress[c] is not None else progress_table(b.compiled[c]).value
            self._chart_terms.append((c, mode == "paper", tab, rows))
        self._saf_rows = np.array(saf_rows, dtype=np.intp)
        self._saf_s = np.array([a for a, _ in saf_src], dtype=np.intp)
        self._saf_i = np.array([i for _, i in saf_src], dtype=np.intp)
        self._saf_pen = np.array(saf_pen, dtype=np.float64)[:, None]
        self._n_flags = 3 if p.terminate_on_blocked else 2

    def term_names(self, role: str) -> tuple[str, ...]:
        """Reward term names of a role: its reward charts, then the safety terms."""
        return tuple(n for n, _, _ in self._reward_spec[role]) + tuple(n for n, _ in self._safety)

    def _build_observations(self) -> None:
        lt = self._bundle.letters
        n_atoms = len(lt.atoms)
        p = self.params
        N = len(self.roles)
        self._obs_cols: dict[str, np.ndarray] = {}
        self._obs_names: dict[str, tuple[str, ...]] = {}
        followers = tuple(self.scenario.followers)
        for r in followers:
            if r not in self.role_index:
                raise ValueError(f"{self.scenario.id}: follower {r!r} is not a role")
        if followers and not self.scenario.lanes:
            raise ValueError(f"{self.scenario.id}: followers need the scenario's lanes")
        self._followers = np.array([self.role_index[r] for r in followers], dtype=np.intp)
        self._n_extra = len(FEATURES) * len(followers)
        lo, hi, cols_all, slices = [], [], [], {}
        for r in self.roles:
            seen, cols, names = set(), [], []
            for name in self.scenario.reward_charts.get(r, ()):
                c = self.compiled[name]
                for v in c.views:
                    for a in v.atoms:
                        key = self._atom_key(a, lt, p.obs_dedupe)
                        if key is None or key in seen:
                            continue
                        seen.add(key)
                        cols.append(lt.atom_index[a])
                        names.append(f"margin[{format_atom(a)}]")
            k = len(cols)
            i = self.role_index[r]
            cols += [n_atoms + _FIELD["heading"] * N + i, n_atoms + _FIELD["v"] * N + i]
            names += [f"{r}.heading", f"{r}.v"]
            lo += [-p.obs_range] * k + [-math.pi, self.limits.v_min]
            hi += [p.obs_range] * k + [math.pi, self.limits.v_max]
            if r in followers:
                f0 = n_atoms + len(_FIELDS) * N + len(FEATURES) * followers.index(r)
                cols += list(range(f0, f0 + len(FEATURES)))
                names += [f"{r}.{f}" for f in FEATURES]
                lo += [FEATURE_BOX[f][0] for f in FEATURES]
                hi += [FEATURE_BOX[f][1] for f in FEATURES]
            slices[r] = slice(len(cols_all), len(cols_all) + len(cols))
            cols_all += cols
            self._obs_names[r] = tuple(names)
        self._obs_all = np.array(cols_all, dtype=np.intp)
        self._obs_lo = np.array(lo)
        self._obs_hi = np.array(hi)
        self._obs_slices = slices

    @staticmethod
    def _atom_key(atom, lt: _Letters, mode: str):
        if atom not in lt.linear_form:
            return ("atom", atom)
        w, c = lt.linear_form[atom]
        nz = np.flatnonzero(w)
        if len(nz) == 0:
            return None  # a constant atom carries no information
        s = 1.0 if w[nz[0]] > 0 else -1.0
        if mode == "quantities":
            return ("q", tuple(np.round(s * w, 12)))
        return ("m", tuple(np.round(s * w, 12)), round(s * c, 12))

    def observation_names(self, role: str) -> tuple[str, ...]:
        """Names of the observation entries of a role, in order."""
        return self._obs_names[role]

    def observation_bounds(self, role: str) -> tuple[np.ndarray, np.ndarray]:
        """(low, high) float32 of a role's observation box."""
        sl = self._obs_slices[role]
        return self._obs_lo[sl].astype(np.float32), self._obs_hi[sl].astype(np.float32)

    # -- world view for drivers -------------------------------------------------------------------

    @property
    def x(self) -> np.ndarray:
        return self.state.x

    @property
    def y(self) -> np.ndarray:
        return self.state.y

    @property
    def heading(self) -> np.ndarray:
        return self.state.heading

    @property
    def v(self) -> np.ndarray:
        return self.state.v

    @property
    def length(self) -> np.ndarray:
        return self.state.length

    @property
    def width(self) -> np.ndarray:
        return self.state.width

    # -- reset / step -----------------------------------------------------------------------------

    def reset(self, seed: int | Sequence[int] | None = None, mask: np.ndarray | None = None) -> dict[str, np.ndarray]:
        """Respawn all worlds (or those in ``mask``); returns the observations of all worlds.

        ``seed``: an int seeds world ``b`` with ``seed + b`` (so world 0 of a batch equals a
        ``B = 1`` run with the same seed); a sequence gives one seed per reset world; None keeps
        each world's generator running.
        """
        B = self.batch_size
        sel = np.ones(B, dtype=bool) if mask is None else np.asarray(mask, dtype=bool).reshape(B)
        worlds = np.flatnonzero(sel)
        if seed is not None:
            if isinstance(seed, (int, np.integer)):
                seeds = [int(seed) + int(w) for w in worlds]
            else:
                seeds = [int(s) for s in seed]
                if len(seeds) != len(worlds):
                    raise ValueError(f"got {len(seeds)} seeds for {len(worlds)} worlds")
            for w, s in zip(worlds, seeds):
                self._rngs[w] = np.random.default_rng(s)
        for w in worlds:
            init = np.asarray(self.scenario.spawn(self._rngs[w], self.params), dtype=float)
            self._buf[w, :4, :] = init.T
        self.t[sel] = 0.0
        self.steps[sel] = 0
        for r, d in self.drivers.items():
            if hasattr(d, "reset_batch"):
                d.reset_batch(self, r, sel)
        self.monitors.reset(sel)
        self._sample(None if mask is None else sel)
        zero = np.zeros(B)
        self.terms = {r: dict.fromkeys(self.term_names(r), zero) for r in self.roles}
        self.reward = dict.fromkeys(self.roles, zero)
        self._term_values = np.zeros((self._n_terms, B))
        self._reward_values = np.zeros((len(self.roles), B))
        self.terminated = np.zeros(B, dtype=bool)
        self.truncated = np.zeros(B, dtype=bool)
        return self.obs

    def step(self, actions: np.ndarray | None = None) -> StepResult:
        """Advance every world by one env step. ``actions``: (B, len(external), 2) [m/s^2, rad]."""
        act = self._act
        if self._ext_idx.size:
            a = np.asarray(actions, dtype=np.float64)
            if a.shape != self._act_shape:
                raise ValueError(f"actions must have shape {self._act_shape}, got {a.shape}")
            if self._ext_slice is not None:
                act[:, self._ext_slice] = a
            else:
                act[:, self._ext_idx] = a
        for r, i, d in self._driver_list:
            act[:, i] = d.act_batch(self, r)
        p = self.params
        for _ in range(p.action_repeat):
            step_inplace(self.state, self._accel, self._steer, p.dt, self.limits)
        self.steps += 1
        np.multiply(self.steps, self.dt, out=self.t)
        self._sample(None)
        self._rewards()
        F = self._S.F
        done = self.out_of_bounds.copy()
        for k in range(self._n_flags):
            done |= _reduce_last(np.logical_or, F[k], self._S.any_n)
        if p.end_when_decided:
            done |= self._decided()
        self.terminated = done
        trunc = self.steps >= self.max_steps
        trunc &= ~done
        self.truncated = trunc
        return StepResult(self.obs, self.reward, self.terms, done, trunc)

    def _sample(self, mask: np.ndarray | None) -> None:
        """Evaluate the current sample: safety flags, atoms, letters, monitors, observations.

        With ``mask`` (a masked reset) only the worlds in it are evaluated (the others' state has
        not changed since their last sample) and only their monitors step.
        """
        if mask is None or not self._sampled:
            view_values, letters, obs = self._compute(self._buf, self._S)
            self.view_values, self.letters = view_values, letters
            self._sampled = True
        else:
            idx = np.flatnonzero(mask)
            if not len(idx):
                return
            sub = _Scratch(len(idx), len(self.roles), self.margins.shape[1], self._obs_arr.shape[1], self._n_extra)
            view_values, letters, obs_sub = self._compute(self._buf[idx], sub)
            S = self._S
            S.F[:, idx] = sub.F
            S.oob[idx] = sub.oob
            S.M[idx] = sub.M
            self.view_values[idx] = view_values
            self.letters[idx] = letters
            obs = self._obs_arr.copy()  # the arrays returned before stay as they were
            obs[idx] = obs_sub
        self._obs_arr = obs
        self.obs = {r: obs[:, sl] for r, sl in self._obs_slices.items()}
        self.monitors.step(self.letters, mask)

    def _compute(self, buf: np.ndarray, S: _Scratch) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Flags (into ``S.F``), margins (``S.M``), out-of-bounds (``S.oob``) of the worlds in ``buf``
        ``(b, 7, N)``; returns (view values, letters, observations float32 (b, d))."""
        x, y = buf[:, 0], buf[:, 1]
        # footprints, as tsc_core.geometry.footprint_corners (same operations, same order)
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
            np.less(S.dd, self._near_gap, out=S.near)
            S.near &= self._upper
            if S.near.any():
                w, i, j = np.nonzero(S.near)
                hit = rects_collide(corners[w, i], corners[w, j])
                F[0][w[hit], i[hit]] = True
                F[0][w[hit], j[hit]] = True
        # off the road
        y_min, y_max = self.scenario.road
        _reduce_last(np.minimum, cy, S.lo)
        np.less(S.lo, y_min, out=F[1])
        _reduce_last(np.maximum, cy, S.lo)
        np.greater(S.lo, y_max, out=S.bt)
        F[1] |= S.bt
        known = {}
        if self._blocked_fns:
            F[2] = False
            for name, fn in zip(self.scenario.blocked_regions, self._blocked_fns):
                known[("overlaps", name)] = ov = fn(corners)
                F[2] |= ov[0]
        lt = self._bundle.letters
        na = len(lt.atoms)
        flat = buf.reshape(buf.shape[0], -1)
        _, _, view_values, letters = lt.evaluate(flat, corners, self.signals, known, S.M[:, :na], S.values)
        # observations: margins and state columns (and follower features), clipped into the box
        S.M[:, na : na + flat.shape[1]] = flat
        if self._n_extra:
            feats = follower_features(cx, cy, y, buf[:, 2], buf[:, 3], self._followers, self.scenario.lanes)
            S.M[:, na + flat.shape[1] :] = feats.reshape(feats.shape[0], -1)
        raw = S.M.take(self._obs_all, axis=1, out=S.raw)
        np.less(raw, self._obs_lo, out=S.ob1)
        np.greater(raw, self._obs_hi, out=S.ob2)
        S.ob1 |= S.ob2
        _reduce_last(np.logical_or, S.ob1, S.oob)
        np.maximum(raw, self._obs_lo, out=S.clip)
        np.minimum(S.clip, self._obs_hi, out=S.clip)
        return view_values, letters, S.clip.astype(np.float32)

    def _rewards(self) -> None:
        paid = self.steps % self.params.reward_period == 0
        T = np.empty((self._n_terms, self.batch_size))
        state = self.monitors.state
        for c, is_paper, tab, rows in self._chart_terms:
            v = tab[(self.letters if is_paper else state)[:, c]]
            for row in rows:
                np.multiply(v, paid, out=T[row])
        if len(self._saf_rows):
            T[self._saf_rows] = self._S.F[self._saf_s, :, self._saf_i] * self._saf_pen
        R = np.empty((len(self.roles), self.batch_size))
        for k, rows in enumerate(self._role_rows):
            np.add(T[rows[0]], 0.0, out=R[k])  # 0.0 + first term, then left to right
            for row in rows[1:]:
                np.add(R[k], T[row], out=R[k])
        self._term_values, self._reward_values = T, R
        self.terms = {r: {name: T[row] for name, row in names} for r, names in self._term_layout.items()}
        self.reward = {r: R[k] for k, r in enumerate(self.roles)}

    def _decided(self) -> np.ndarray:
        cols = sorted({c for r in self.external for _, c, _ in self._reward_spec[r]})
        if not cols:
            return np.zeros(self.batch_size, dtype=bool)
        st = self.monitors.status[:, cols]
        return ((st == Status.VIOLATED) | (st == Status.HOLDS) | (st == Status.SATISFIED)).all(axis=1)

    # -- reporting --------------------------------------------------------------------------------

    def verdicts(self) -> dict[str, np.ndarray]:
        """Verdict per chart of each world's trace so far: "satisfied" | "violated" | "vacuous"."""
        out = {}
        for c, name in enumerate(self.chart_names):
            comp = self.compiled[name]
            acc = comp.accept_of(self.monitors.state[:, c])
            if comp.is_pc:
                v = np.where(acc[:, 1], "violated", np.where(acc[:, 0], "satisfied", "vacuous"))
            else:
                v = np.where(acc[:, 0], "satisfied", "violated")
            out[name] = v
        return out

    def world_state(self, b: int = 0) -> dict[str, dict[str, float]]:
        """``{role: {"x", "y", "heading", "v", "length", "width"}}`` of world ``b`` (floats)."""
        vals = self._buf[b].tolist()
        return {r: {f: vals[k][i] for k, f in enumerate(_FIELDS[:6])} for i, r in enumerate(self.roles)}


# ---------------------------------------------------------------------------------------------
# PettingZoo ParallelEnv: the core with B = 1


#: Status member per integer code, for the info dicts.
_STATUS_BY_CODE = {int(st): st for st in Status}


def _parallel_base():
    from pettingzoo import ParallelEnv

    return ParallelEnv


class TscParallelEnv(_parallel_base()):
    """PettingZoo ``ParallelEnv`` of a scenario (one world). See the scenario module for its page.

    ``controllers``: role -> a driver name (driven inside the core, fast), a Controller
    (``reset(info)``/``act(observation, info)``), a batched driver or a plain callable. Those roles
    leave ``agents``. ``infos[agent]["tsc"]`` is a flat dict with keys fixed from reset on:
    ``reward/<term>``, ``<chart>/status`` (a :class:`tsc_core.Status` member, e.g. ``Status.ACTIVE``;
    an IntEnum, so it equals its code; the flat layout keeps the plain int), ``<chart>/holds`` and ``<chart>/can_hold``
    (0/1) for every chart of the scenario, ``collision``, ``offroad``, [``blocked_area``],
    ``out_of_bounds`` (0/1, the agent's own vehicle; out of bounds for the world) and ``t`` [s].
    ``info_layout="flat"`` puts the same values at the top level as ``infos[agent]["tsc/<key>"]``:
    TorchRL's PettingZooWrapper needs every info value to be a number (a nested dict fails).
    """

    metadata = {"render_modes": ["rgb_array"], "is_parallelizable": True, "render_fps": 25}

    def __init__(
        self,
        scenario: type[Scenario],
        render_mode: str | None = None,
        controllers: Mapping[str, Any] | None = None,
        info_layout: str = "nested",
        **params: Any,
    ) -> None:
        from gymnasium import spaces

        from .controllers import as_controller

        self.scenario = scenario
        self.metadata = dict(self.metadata, name=scenario.id)
        if render_mode not in (None, "rgb_array"):
            raise ValueError(f"render_mode must be None or 'rgb_array', got {render_mode!r}")
        self.render_mode = render_mode
        if info_layout not in ("nested", "flat"):
            raise ValueError(f"info_layout must be 'nested' or 'flat', got {info_layout!r}")
        self.info_layout = info_layout
        self.params = scenario.params_cls.from_kwargs(**params)
        controllers = dict(controllers or {})
        for r in controllers:
            if r not in scenario.roles:
                raise ValueError(f"unknown role {r!r} for {scenario.id} (roles: {', '.join(scenario.roles)})")
        core_drivers = {r: c for r, c in controllers.items() if isinstance(c, str)}
        self._controllers = {r: as_controller(c) for r, c in controllers.items() if not isinstance(c, str)}
        self.possible_agents = [r for r in scenario.agent_roles if r not in controllers]
        external = self.possible_agents + list(self._controllers)
        self.core = ScenarioCore(scenario, 1, self.params, drivers=core_drivers, external=external)
        self.agents: list[str] = []
        lim = self.core.limits
        act_space = spaces.Box(
            np.array([lim.a_min, -lim.delta_max], dtype=np.float32),
            np.array([lim.a_max, lim.delta_max], dtype=np.float32),
            dtype=np.float32,
        )
        self.action_spaces = {r: act_space for r in self.possible_agents}
        self.observation_spaces = {}
        for r in self.possible_agents:
            lo, hi = self.core.observation_bounds(r)
            self.observation_spaces[r] = spaces.Box(lo, hi, dtype=np.float32)
        self._actions = np.zeros((1, len(external), 2))
        self._info_keys = {r: self._keys(r) for r in self.possible_agents}
        self._n_flag_keys = 3 if scenario.blocked_regions else 2
        self._info_rows = {}
        for r in self.possible_agents:
            rows = [row for _, row in self.core._term_layout[r]]
            assert rows == list(range(rows[0], rows[0] + len(rows)))
            self._info_rows[r] = (self.core.role_index[r], rows[0], rows[0] + len(rows))
        if info_layout == "flat":
            self._info_keys = {r: [f"tsc/{k}" for k in ks] for r, ks in self._info_keys.items()}
        self._done = True
        self._renderer = None

    def observation_space(self, agent: str):
        return self.observation_spaces[agent]

    def action_space(self, agent: str):
        return self.action_spaces[agent]

    def observation_names(self, agent: str) -> tuple[str, ...]:
        return self.core.observation_names(agent)

    # -- infos ------------------------------------------------------------------------------------

    def _keys(self, r: str) -> list[str]:
        keys = [f"reward/{t}" for t in self.core.term_names(r)]
        for n in self.core.chart_names:
            keys += [f"{n}/status", f"{n}/holds", f"{n}/can_hold"]
        keys += ["collision", "offroad"] + (["blocked_area"] if self.scenario.blocked_regions else [])
        return keys + ["out_of_bounds", "t"]

    def _infos(self) -> dict[str, dict]:
        core = self.core
        m = core.monitors
        charts = m.info_table[m.global_states()[0]].ravel().tolist()
        if self.info_layout != "flat":  # named statuses (Status is an IntEnum: still == the int)
            charts[0::3] = [_STATUS_BY_CODE[c] for c in charts[0::3]]
        flags = core._S.F[: self._n_flag_keys, 0].T.astype(np.int64).tolist()  # per vehicle
        tail = [int(core.out_of_bounds[0]), float(core.t[0])]
        terms = core._term_values[:, 0].tolist()
        flat = self.info_layout == "flat"
        out = {}
        for r in self.agents:
            i, lo, hi = self._info_rows[r]
            d = dict(zip(self._info_keys[r], terms[lo:hi] + charts + flags[i] + tail))
            out[r] = d if flat else {"tsc": d}
        return out

    def controller_info(self, role: str) -> dict:
        """The info dict a Controller of ``role`` receives (see scenarios.controllers)."""
        core = self.core
        return {
            "t": float(core.t[0]),
            "role": role,
            "dt": core.dt,
            "roles": core.roles,
            "state": core.world_state(0),
            "regions": core.regions,
            "params": self.params,
        }

    # -- API --------------------------------------------------------------------------------------

    def reset(self, seed: int | None = None, options: dict | None = None):
        obs = self.core.reset(seed=seed)
        self.agents = list(self.possible_agents)
        self._done = False
        for r, c in self._controllers.items():
            c.reset(self.controller_info(r))
        return {r: obs[r][0].copy() for r in self.agents}, self._infos()

    def step(self, actions: Mapping[str, np.ndarray]):
        if self._done:
            raise RuntimeError("the episode has ended: call reset()")
        buf = self._actions
        for k, r in enumerate(self.possible_agents):
            if r not in actions:
                raise KeyError(f"missing action for agent {r!r}")
            buf[0, k] = actions[r]
        n = len(self.possible_agents)
        for k, (r, c) in enumerate(self._controllers.items()):
            buf[0, n + k] = c.act(self.core.obs[r][0], self.controller_info(r))
        res = self.core.step(buf)
        term, trunc = bool(res.terminated[0]), bool(res.truncated[0])
        agents = self.agents
        obs = {r: res.obs[r][0] for r in agents}
        rewards = self.core._reward_values[:, 0].tolist()
        rew = {r: rewards[self.core.role_index[r]] for r in agents}
        infos = self._infos()
        terms = dict.fromkeys(agents, term)
        truncs = dict.fromkeys(agents, trunc)
        if term or trunc:
            self.agents = []
            self._done = True
        return obs, rew, terms, truncs, infos

    def render(self):
        if self.render_mode != "rgb_array":
            return None
        return self.render_frame()

    def render_frame(self) -> np.ndarray:
        """A top-down RGB frame (needs scenarios.render and matplotlib)."""
        try:
            from .render import TopDownRenderer
        except ImportError as exc:  # pragma: no cover - depends on the installation
            raise RuntimeError(f"rgb_array rendering needs scenarios.render and matplotlib: {exc}") from None
        if self._renderer is None:
            self._renderer = TopDownRenderer()
        st = self.core.world_state(0)
        vehicles = [dict(st[r], name=r) for r in self.core.roles]
        title = f"{self.scenario.id}  t = {self.core.t[0]:.2f} s"
        return self._renderer.render(self.core.regions, vehicles, labels=self.current_nodes(), title=title)

    def current_nodes(self) -> dict[str, str]:
        """Per role, the node(s) of its first reward chart in progress whose view holds now (``A2``,
        ``B1``; all nodes in progress if none holds), ``done`` once the chart holds and ``violated``
        once it cannot hold any more."""
        core, out = self.core, {}
        for r in core.roles:
            charts = self.scenario.reward_charts.get(r, ())
            if not charts:
                continue
            name = charts[0]
            comp, c = core.compiled[name], core.chart_index[name]
            state = int(core.monitors.state[0, c])
            if not comp.can_hold_of(state):
                out[r] = f"{name}: violated"
            elif comp.holds_of(state):
                out[r] = f"{name}: done"
            else:
                front = comp.front_of(state)
                values, _ = comp.view_values({k: v[:1] for k, v in core.signals.items()})
                nodes = [n for j, n in enumerate(comp.node_names) if front >> j & 1]
                holding = [n for j, n in enumerate(comp.node_names) if front >> j & 1 and bool(values[j][0])]
                out[r] = "|".join(holding or nodes) or name
        return out

    def close(self) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None
