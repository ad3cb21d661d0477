"""The lean B = 1 step (scenarios.lean) equals the batched path bit for bit, for every scenario.

Two B = 1 cores of the same scenario, one on the lean path and one on the batched path, get the
same seeds and actions (random, some extreme, some non-finite) and the same state perturbations
(vehicles teleported next to each other, onto the road edge and into blocked areas, so that
collisions, refinements near 0 and the fallbacks run); every output is compared as raw bytes.
"""

from __future__ import annotations

import numpy as np
import pytest

import scenarios
from scenarios.base import ScenarioCore


def same(a, b, what):
    a, b = np.asarray(a), np.asarray(b)
    assert a.dtype == b.dtype and a.shape == b.shape, what
    assert a.tobytes() == b.tobytes(), f"{what}: {a} != {b}"


def compare(lean: ScenarioCore, ref: ScenarioCore, where: str) -> None:
    for r in lean.roles:
        same(lean.obs[r], ref.obs[r], f"{where} obs[{r}]")
        same(lean.reward[r], ref.reward[r], f"{where} reward[{r}]")
        for name in lean.terms[r]:
            same(lean.terms[r][name], ref.terms[r][name], f"{where} term {r}/{name}")
    for name in ("_buf", "margins", "view_values", "letters", "terminated", "truncated", "t", "steps", "out_of_bounds"):
        same(getattr(lean, name), getattr(ref, name), f"{where} {name}")
    same(lean.flags, ref.flags, f"{where} flags")
    same(lean._S.values, ref._S.values, f"{where} atom values")
    same(lean._S.M, ref._S.M, f"{where} margins + state + features")
    same(lean.monitors.state, ref.monitors.state, f"{where} monitor states")
    same(lean.monitors.first_violation, ref.monitors.first_violation, f"{where} first violations")
    for name, v in lean.verdicts().items():
        same(v, ref.verdicts()[name], f"{where} verdict {name}")


def _perturb(rng, core_a, core_b):
    """The same random teleport in both cores: a vehicle next to another, on an edge, or anywhere."""
    n = len(core_a.roles)
    buf = core_a._buf[0, :4].copy()
    i = int(rng.integers(n))
    kind = rng.integers(4)
    if kind == 0 and n > 1:  # touching or overlapping another vehicle
        j = (i + 1 + int(rng.integers(n - 1))) % n
        buf[0, i] = buf[0, j] + rng.choice([-4.5, -4.4, 0.0, 4.4, 4.5, 4.500000000000001])
        buf[1, i] = buf[1, j] + rng.choice([0.0, 1.8, -1.8, 1.7999999999999998, 0.5])
        buf[2, i] = rng.choice([0.0, buf[2, j], 0.3])
    elif kind == 1:  # on the road edge / a lane boundary
        buf[1, i] = rng.choice([-4.0 + 0.9, 4.0 - 0.9, 0.0, 0.9, -0.9, 3.0])
        buf[2, i] = rng.choice([0.0, -0.0, 1e-17])
    elif kind == 2:
        buf[0, i] += rng.normal(0, 30)
        buf[1, i] += rng.normal(0, 1.5)
    else:
        buf[3, i] = rng.choice([0.0, 30.0, rng.uniform(0, 20)])
    for c in (core_a, core_b):
        c._buf[0, :4] = buf
        c._sample(None)


@pytest.mark.parametrize("sid", sorted(scenarios.REGISTRY))
def test_lean_equals_batched(sid):
    cls = scenarios.REGISTRY[sid]
    lean = ScenarioCore(cls, 1, lean=True)
    ref = ScenarioCore(cls, 1, lean=False)
    assert lean._lean is not None and ref._lean is None
    rng = np.random.default_rng(sum(map(ord, sid)))
    n_ext = len(lean.external)
    steps = 0
    for episode in range(60):
        if steps >= 400:
            break
        seed = 100 + episode
        lean.reset(seed=seed)
        ref.reset(seed=seed)
        compare(lean, ref, f"{sid} reset {seed}")
        for t in range(150):
            a = rng.uniform(-1, 1, (1, n_ext, 2)) * np.array([4.0, 0.2])
            if rng.random() < 0.05:
                a *= 100.0  # beyond the actuator limits
            if rng.random() < 0.01:
                a[0, 0, 0] = np.nan  # the fallback path
            lean.step(a)
            ref.step(a)
            steps += 1
            where = f"{sid} episode {episode} step {t}"
            compare(lean, ref, where)
            if rng.random() < 0.1:
                _perturb(rng, lean, ref)
                compare(lean, ref, where + " (perturbed)")
            if lean.terminated[0] or lean.truncated[0]:
                break
    assert steps >= 400


@pytest.mark.parametrize("sid", sorted(scenarios.REGISTRY))
def test_env_lean_equals_batched(sid):
    """The PettingZoo env (lean by default) gives the batched env's observations, rewards and infos."""
    env_a = scenarios.make(sid)
    env_b = scenarios.make(sid)
    env_b.core._lean = None
    assert env_a.core._lean is not None
    rng = np.random.default_rng(7)
    for seed in (0, 1):
        oa, ia = env_a.reset(seed=seed)
        ob, ib = env_b.reset(seed=seed)
        assert ia == ib
        for _ in range(120):
            acts = {a: rng.uniform(-1, 1, 2).astype(np.float32) * np.float32(3.0) for a in env_a.agents}
            ra = env_a.step(acts)
            rb = env_b.step(acts)
            for k in (0, 1, 2, 3, 4):
                assert ra[k].keys() == rb[k].keys()
            for r in ra[0]:
                assert ra[0][r].tobytes() == rb[0][r].tobytes()
            assert ra[1:] == rb[1:]
            if not env_a.agents:
                break


def test_lean_needs_one_world():
    with pytest.raises(ValueError, match="lean path steps one world"):
        ScenarioCore(scenarios.REGISTRY["overtaking_v0"], 2, lean=True)
    assert ScenarioCore(scenarios.REGISTRY["overtaking_v0"], 2)._lean is None


@pytest.mark.parametrize("sid", sorted(scenarios.REGISTRY))
def test_bank_single_world_equals_batched(sid):
    """MonitorBank's B = 1 step on Python ints equals world 0 of the batched step (random letters)."""
    from tsc_core.semantics.bank import MonitorBank

    core = ScenarioCore(scenarios.REGISTRY[sid], 1)
    charts = [c for c in core.compiled.values() if c.uses_table]
    one, many = MonitorBank(charts, 1), MonitorBank(charts, 3)
    rng = np.random.default_rng(3)
    width = np.array([1 << len(c.views) for c in charts])
    for t in range(400):
        if t % 97 == 0:
            one.reset()
            many.reset()
        letters = (rng.random((3, len(charts))) * width).astype(np.int64)
        if rng.random() < 0.5:  # long runs of one letter reach the absorbing states
            letters[:] = letters[:1]
        one.step(letters[:1])
        many.step(letters)
        same(one.state[0], many.state[0], f"{sid} state at {t}")
        same(one.first_violation[0], many.first_violation[0], f"{sid} first violation at {t}")
        same(one.samples, many.samples[:1], "samples")
        same(one.status, many.status[:1], "status")
    assert (many.first_violation >= 0).any()


# -- generated cases: random params, random whole states, random expressions, random rectangles ----


def _random_params(cls, rng):
    """Scenario params off the defaults: action repeat, a small observation box (observations
    leave it: the out-of-bounds check), the other observation layout, and the scenario's own knobs."""
    import dataclasses

    names = {f.name for f in dataclasses.fields(cls.params_cls)}
    kw = {"action_repeat": int(rng.integers(1, 4)), "obs_range": float(rng.choice([15.0, 60.0, 1000.0])),
          "obs_dedupe": str(rng.choice(["atoms", "quantities"]))}
    if "spawn_spread" in names:
        kw["spawn_spread"] = float(rng.uniform(0.0, 2.0))
    if "other_speed" in names:
        kw["other_speed"] = float(rng.uniform(0.0, 10.0))
    if "no_oncoming" in names:
        kw["no_oncoming"] = float(rng.choice([0.0, 1.0]))
    return cls.params_cls(**kw)


def random_state(rng, core, boxes):
    """x, y, heading, v of every vehicle: clustered (collisions), on lane / box edges, signed zeros."""
    n = len(core.roles)
    st = core._buf[0, :4].copy()
    base_x = float(rng.uniform(-50, 400))
    for i in range(n):
        kind = rng.integers(5)
        if kind == 0:  # a cluster: overlapping / touching footprints
            st[0, i] = base_x + rng.choice([0.0, 4.5, -4.5, 2.0, rng.uniform(-6, 6)])
            st[1, i] = rng.choice([0.0, 1.8, -1.8, rng.uniform(-3, 3)])
        elif kind == 1 and boxes:  # a footprint edge on a box edge
            x0, x1, y0, y1 = boxes[int(rng.integers(len(boxes)))]
            st[0, i] = rng.choice([x0, x1, x0 - 4.5, x1 - 4.5, x0 + 0.5]) + rng.choice([0.0, 1e-12, -1e-12])
            st[1, i] = rng.choice([y0, y1, y0 - 0.9, y1 + 0.9, y0 + 0.9])
        elif kind == 2:  # signed zeros
            st[0, i] = rng.choice([0.0, -0.0])
            st[1, i] = rng.choice([0.0, -0.0, -4.0 + 0.9])
        else:
            st[0, i] = rng.uniform(-100, 700)
            st[1, i] = rng.uniform(-5, 5)
        st[2, i] = rng.choice([0.0, -0.0, rng.normal(0, 0.3), np.pi / 2, -np.pi, 1e-17])
        st[3, i] = rng.choice([0.0, -0.0, rng.uniform(0, 35), 1e3])
    return st


@pytest.mark.filterwarnings("ignore::RuntimeWarning")  # the batched path's nan of degenerate footprints
@pytest.mark.parametrize("sid", sorted(scenarios.REGISTRY))
def test_lean_equals_batched_generated(sid):
    """Random params, random whole states (set directly, then sampled and stepped), memo clearing."""
    cls = scenarios.REGISTRY[sid]
    rng = np.random.default_rng(1000 + sum(map(ord, sid)))
    for trial in range(3):
        params = _random_params(cls, rng)
        lean = ScenarioCore(cls, 1, params=params, lean=True)
        ref = ScenarioCore(cls, 1, params=params, lean=False)
        lt = lean._bundle.letters
        boxes = [fn.box for fn in [g[0] for g in lt._geo] + list(lean._blocked_fns) if hasattr(fn, "box")]
        memo_max = lt.one.MEMO_MAX
        lt.one.MEMO_MAX = 4 if trial == 1 else memo_max  # the memo emptied every few letters
        try:
            n_ext = len(lean.external)
            for k in range(40):
                lean.reset(seed=trial * 100 + k)
                ref.reset(seed=trial * 100 + k)
                st = random_state(rng, lean, boxes)
                if rng.random() < 0.05:  # a degenerate footprint: the batched path
                    i = int(rng.integers(len(lean.roles)))
                    for c in (lean, ref):
                        c._buf[0, 4, i] = c._buf[0, 6, i] = 0.0
                for c in (lean, ref):
                    c._buf[0, :4] = st
                    c._sample(None)
                compare(lean, ref, f"{sid} trial {trial} state {k}")
                for t in range(5):
                    a = rng.uniform(-1, 1, (1, n_ext, 2)) * np.array([6.0, 0.5])
                    lean.step(a)
                    ref.step(a)
                    compare(lean, ref, f"{sid} trial {trial} state {k} step {t}")
        finally:
            lt.one.MEMO_MAX = memo_max


def _random_expr(rng, depth, owners):
    from tsc_core.syntax.view_syntax import Attr, BinOp, Func, Neg, Num

    if depth == 0 or rng.random() < 0.25:
        if rng.random() < 0.3:
            return Num(float(rng.choice([0.0, -0.0, 0.5, 1.0, 3.0, -2.25, 8.0, 1e-3])))
        return Attr(str(rng.choice(owners)), str(rng.choice(["x", "y", "v", "heading", "length"])), False)
    k = rng.integers(6)
    if k == 0:
        return Neg(_random_expr(rng, depth - 1, owners))
    if k == 1:
        return Func(str(rng.choice(["abs", "min", "max"])) if rng.random() < 0.7 else "abs",
                    tuple(_random_expr(rng, depth - 1, owners) for _ in range(int(rng.integers(1, 4)))))
    return BinOp(str(rng.choice(list("+-*/"))), _random_expr(rng, depth - 1, owners), _random_expr(rng, depth - 1, owners))


def test_register_program_equals_numpy_closures():
    """Generated numeric expressions: the register program (shared subexpressions, Python floats)
    gives num_closure's numpy results bit for bit wherever it runs (finite registers)."""
    from tsc_core.evaluation.letters import FIELD_INDEX, num_closure
    from tsc_core.evaluation.letters_one import register_program
    from tsc_core.syntax.view_syntax import Compare, Func

    rng = np.random.default_rng(11)
    owners = ["a", "b", "c"]
    n = len(owners)

    def col_of(owner, attr):
        return FIELD_INDEX[attr] * n + owners.index(owner)

    checked = 0
    for _trial in range(300):
        atoms = []
        for j in range(int(rng.integers(1, 5))):
            left, right = _random_expr(rng, 3, owners), _random_expr(rng, 3, owners)
            if isinstance(left, Func) and left.name in ("min", "max") and len(left.args) == 1:
                left = Func("abs", left.args)
            atoms.append((j, Compare(str(rng.choice(["<", "<=", ">", ">="])), left, right), None))
        consts, code, outs = register_program(atoms, 7 * n, col_of, FIELD_INDEX)
        assert [o[0] for o in outs] == [j for j, *_ in atoms]
        for _ in range(5):
            f = rng.choice([0.0, -0.0, 1.0, -1.0, 2.5], size=7 * n) if rng.random() < 0.3 else rng.normal(0, 10, 7 * n)
            flat = np.asarray(f, dtype=float)[None]
            r = flat[0].tolist() + consts
            try:
                for fn, a, b in code:
                    r.append(fn(r[a], r[b]))
            except ZeroDivisionError:
                continue
            if not np.isfinite(r).all():
                continue
            for (_j, atom, _), (_, op, lr, rr) in zip(atoms, outs):
                with np.errstate(all="ignore"):
                    want_l = np.asarray(num_closure(atom.left, None, col_of)(flat), dtype=float)
                    want_r = np.asarray(num_closure(atom.right, None, col_of)(flat), dtype=float)
                assert op == atom.op
                assert np.float64(r[lr]).tobytes() == np.broadcast_to(want_l, (1,))[0].tobytes(), (atom.left, f)
                assert np.float64(r[rr]).tobytes() == np.broadcast_to(want_r, (1,))[0].tobytes(), (atom.right, f)
                checked += 1
    assert checked > 500


def test_box_margins_equal_numpy():
    """scalar_geometry.box_margins equals geometry.box_overlap_margin on random rectangles (where
    no refinement is due; the callers redo those with the numpy function)."""
    from tsc_core.evaluation.geometry import box_overlap_margin, footprint_corners
    from tsc_core.evaluation.scalar_geometry import box_consts, box_margins, extents, rect_axes

    rng = np.random.default_rng(5)
    m = 400
    x = rng.choice([0.0, -0.0, 300.0, 360.0], m) + rng.choice([0.0, 1.0], m) * rng.normal(300, 40, m)
    y = rng.choice([0.0, -0.0, 4.0, rng.uniform(-4, 4)], m)
    h = rng.choice([0.0, -0.0, np.pi / 2, rng.normal(0, 1)], m)
    c = footprint_corners(x, y, h, np.full(m, 4.5), np.full(m, 1.8), np.full(m, 2.8))
    cl = c.tolist()
    ext = [extents([p[0] for p in r], [p[1] for p in r]) for r in cl]
    axes = [rect_axes([p[0] for p in r], [p[1] for p in r]) for r in cl]
    n_same = 0
    for box in ((300.0, 360.0, 0.0, 4.0), (-1e3, 1e3, -4.0, 0.0), (-0.5, 0.5, -0.25, 0.25)):
        k = box_consts(box)
        thr = 1e-9 * (1.0 + k[8])
        got, _ = box_margins(ext, axes, list(range(m)), k, thr)
        _, want = box_overlap_margin(c, *box)
        for g, w in zip(got, want.tolist()):
            if abs(g) >= thr:
                assert np.float64(g).tobytes() == np.float64(w).tobytes()
                n_same += 1
    assert n_same > 1000


SYNTHETIC = """
name: synthetic
description: every kind of atom the letters compiler knows, for the single-world path
entities: {a: vehicle, b: vehicle, c: vehicle}
regions:
  works: {x_min: 10.0, x_max: 30.0, y_min: 0.0, y_max: 4.0}
  tri: {polygon: [[0.0, -4.0], [40.0, -4.0], [20.0, 2.0]]}
  lane: {y_min: -4.0, y_max: 0.0}
chart:
  seq:
    - node: P
      view: "a.x - b.x > 3 and a.y <= 1.5 or 2 * a.v + b.x / 4 - c.y >= c.x - 10"
    - node: Q
      view: "overlaps(a, works) and not overlaps(b, tri) or overlaps(a, b)"
    - node: R
      view: "inside(c, lane) and a.v * a.v / 2 > b.x - a.x"
    - node: S
      view: "abs(a.y - b.y) < 1 or max(a.v, b.v, c.v) > 20 or min(a.x, b.x) - 3 < -a.x"
    - node: T
      view: "distance(a, b) > 5 and -(c.v - a.v) <= lane.y_max + 2 and works.x_max - c.x >= 0"
"""


def test_one_world_equals_evaluate_every_atom_kind():
    """OneWorld on a synthetic chart with every atom kind (mixed strictness, a three-term linear
    side, box / polygon / lane / entity-entity overlaps, non-linear atoms, an Evaluator atom, a
    known group) equals Letters.evaluate bit for bit on random states."""
    from tsc_core.evaluation.geometry import box_overlap_margin, footprint_corners
    from tsc_core.evaluation.letters import Letters
    from tsc_core.evaluation.scalar_geometry import extents, rect_axes
    from tsc_core.syntax.chartfile import loads

    roles = ("a", "b", "c")
    lt = Letters(roles, [loads(SYNTHETIC).compile(0.1)])
    one = lt.one
    assert lt._slow and one._outs and not one._all_box and one._K == 3 and one._strict_mode == -1  # every path
    seen = set()
    rng = np.random.default_rng(21)
    for k in range(400):
        st = np.empty((1, 7, 3))
        st[0, 0] = rng.choice([0.0, -0.0, 10.0, 30.0, 5.5, rng.uniform(-10, 45)], 3)
        st[0, 1] = rng.choice([0.0, -0.0, 1.5, -4.0 + 0.9, 2.0, rng.uniform(-5, 5)], 3)
        st[0, 2] = rng.choice([0.0, -0.0, np.pi / 2, rng.normal(0, 0.5)], 3)
        st[0, 3] = rng.choice([0.0, 20.0, rng.uniform(0, 30)], 3)
        st[0, 4], st[0, 5], st[0, 6] = 4.5, 1.8, 2.8
        flat = st.reshape(1, -1)
        corners = footprint_corners(st[:, 0], st[:, 1], st[:, 2], st[:, 4], st[:, 5], st[:, 6])
        known = {}
        if k % 2:
            known[("overlaps", "works")] = box_overlap_margin(corners, 10.0, 30.0, 0.0, 4.0)
        m_ref, v_ref, vv_ref, lt_ref = lt.evaluate(flat, corners, {}, known)
        cl = corners[0].tolist()
        ext = [extents([p[0] for p in r], [p[1] for p in r]) for r in cl]
        axes = [rect_axes([p[0] for p in r], [p[1] for p in r]) for r in cl]
        kn = {key: (v[0].tolist(), m[0].tolist()) for key, (v, m) in known.items()}
        M, V = one.atoms(flat, flat[0].tolist(), ext, axes, lambda c=corners: c, kn)
        margins, values = np.array([M]), np.array([V], dtype=bool)
        vv, letters = one.letters(V)
        same(margins, m_ref, f"margins at {k}")
        same(values, v_ref, f"values at {k}")
        same(vv, vv_ref, f"view values at {k}")
        same(letters, lt_ref, f"letters at {k}")
        seen.add(letters.tobytes())
    assert len(seen) > 8
