"""The branches of the lean B = 1 sample, each against the batched code bit for bit.

- atom values derived from margins (``OneWorld.margins`` / ``values_into`` / ``letters_of``) equal
  ``Letters.evaluate`` on a synthetic chart with mixed strictness, box atoms, a known group, a
  register program that divides by a state value and linear atoms that overflow; ``margins``
  refuses (None) or gives non-finite margins exactly where the caller must take the direct path;
- the lean sample's fallback to the direct atoms (forced) keeps every output equal;
- footprints: the lazy path (axes and extents only where used) and the eager one (positions
  beyond 1e9, footprints under 1 mm, zero dimensions: the batched path), dimensions changing
  between samples (the per-episode constants), headings with cos < 0 (the road test's other
  pair of corners), vehicles within the broad phase at huge positions, a state written between
  a sample and the next step (the step re-reads it: its checked copy is kept by bytes).
"""

from __future__ import annotations

import numpy as np
import pytest
from test_lean_step import compare, random_state, same

import scenarios
from scenarios.base import ScenarioCore

_BOXES = """
name: synthetic_box
description: box atoms, mixed strictness, a register program with a division, overflowing sides
entities: {a: vehicle, b: vehicle, c: vehicle}
regions:
  works: {x_min: 10.0, x_max: 30.0, y_min: 0.0, y_max: 4.0}
  strip: {x_min: -1000000.0, x_max: 1000000.0, y_min: -4.0, y_max: 0.0}
chart:
  seq:
    - node: P
      view: "a.x - b.x > 3 and a.y <= 1.5 or 2 * a.v + b.x / 4 - c.y >= c.x - 10"
    - node: Q
      view: "overlaps(a, works) and not overlaps(b, works) or overlaps(c, strip)"
    - node: R
      view: "a.v * a.v / 2 > b.x - a.x and a.x / b.v <= 3"
    - node: S
      view: "1e300 * a.x - 1e300 * b.x < 5 or max(a.v, b.v) >= 20 or a.y >= -0.0"
"""


def test_values_from_margins_equal_evaluate():
    from tsc_core.evaluation.geometry import box_overlap_margin, footprint_corners
    from tsc_core.evaluation.letters import Letters
    from tsc_core.evaluation.scalar_geometry import extents, rect_axes
    from tsc_core.syntax.chartfile import loads

    lt = Letters(("a", "b", "c"), [loads(_BOXES).compile(0.1)])
    one = lt.one
    assert one.derive and one._derive_mode == -1 and one._outs and one._slots  # every derived kind
    rng = np.random.default_rng(31)
    n_atoms = len(lt.atoms)
    seen = {"derived": 0, "refused": 0, "not finite": 0}
    letters_seen = set()
    for k in range(600):
        st = np.empty((1, 7, 3))
        st[0, 0] = rng.choice([0.0, -0.0, 10.0, 30.0, 5.5, 1e10, rng.uniform(-10, 45)], 3)
        st[0, 1] = rng.choice([0.0, -0.0, 1.5, -4.0, 4.0, -0.9, rng.uniform(-5, 5)], 3)
        st[0, 2] = rng.choice([0.0, -0.0, np.pi / 2, np.pi, rng.normal(0, 0.5)], 3)
        st[0, 3] = rng.choice([0.0, -0.0, 20.0, rng.uniform(0, 30), rng.uniform(0, 30), 7.5], 3)
        st[0, 4], st[0, 5], st[0, 6] = 4.5, 1.8, 2.8
        flat = st.reshape(1, -1)
        corners = footprint_corners(st[:, 0], st[:, 1], st[:, 2], st[:, 4], st[:, 5], st[:, 6])
        known = {}
        if k % 2:
            known[("overlaps", "works")] = box_overlap_margin(corners, 10.0, 30.0, 0.0, 4.0)
        with np.errstate(all="ignore"):
            m_ref, v_ref, vv_ref, lt_ref = lt.evaluate(flat, corners, {}, known)
        cl = corners[0].tolist()
        ext = [extents([p[0] for p in r], [p[1] for p in r]) for r in cl]
        axes = [rect_axes([p[0] for p in r], [p[1] for p in r]) for r in cl]
        kn = {key: (v[0].tolist(), m[0].tolist()) for key, (v, m) in known.items()}
        M = one.margins(flat, flat[0].tolist(), ext, axes, lambda c=corners: c, kn)
        if M is None:
            seen["refused"] += 1
            assert st[0, 3, 1] == 0.0  # only the division by b.v = 0 refuses
            continue
        if not np.isfinite(M).all():
            seen["not finite"] += 1  # the caller takes the direct path
            continue
        seen["derived"] += 1
        margins, values = np.array([M]), np.empty((1, n_atoms), dtype=bool)
        one.values_into(margins, values, M)
        vv, letters = one.letters_of(values)
        same(margins, m_ref, f"margins at {k}")
        same(values, v_ref, f"values at {k}")
        same(vv, vv_ref, f"view values at {k}")
        same(letters, lt_ref, f"letters at {k}")
        letters_seen.add(letters.tobytes())
    assert seen["refused"] >= 10 and seen["not finite"] >= 10 and seen["derived"] >= 200, seen
    assert len(letters_seen) > 8


@pytest.mark.filterwarnings("ignore::RuntimeWarning")  # the batched path's nan of degenerate footprints
@pytest.mark.parametrize("sid", sorted(scenarios.REGISTRY))
def test_lean_direct_atoms_fallback(sid):
    """Where margins() refuses or gives a non-finite margin, the lean sample evaluates the atoms
    directly (forced here every few samples): the outputs stay equal to the batched path's."""
    cls = scenarios.REGISTRY[sid]
    lean = ScenarioCore(cls, 1, lean=True)
    ref = ScenarioCore(cls, 1, lean=False)
    one = lean._lean._one
    real = one.margins
    calls = [0]

    def flaky(*args):
        calls[0] += 1
        if calls[0] % 3 == 0:
            return None
        M = real(*args)
        if M is not None and calls[0] % 3 == 1 and M:
            M = M.copy()
            M[len(M) // 2] = np.inf  # a non-finite margin: the direct path
        return M

    one.margins = flaky
    try:
        rng = np.random.default_rng(5 + sum(map(ord, sid)))
        n_ext = len(lean.external)
        for k in range(12):
            lean.reset(seed=k)
            ref.reset(seed=k)
            compare(lean, ref, f"{sid} reset {k}")
            for t in range(12):
                a = rng.uniform(-1, 1, (1, n_ext, 2)) * np.array([4.0, 0.3])
                lean.step(a)
                ref.step(a)
                compare(lean, ref, f"{sid} reset {k} step {t}")
    finally:
        del one.margins
    assert calls[0] > 30 or not lean._lean._derive


@pytest.mark.filterwarnings("ignore::RuntimeWarning")  # the batched path's nan of degenerate footprints
@pytest.mark.parametrize("sid", sorted(scenarios.REGISTRY))
def test_lean_footprint_paths(sid):
    """Huge positions, tiny / zero / changing dimensions, headings all round: lazy and eager
    footprints (and the batched fallback) equal the batched path."""
    cls = scenarios.REGISTRY[sid]
    lean = ScenarioCore(cls, 1, lean=True)
    ref = ScenarioCore(cls, 1, lean=False)
    lt = lean._bundle.letters
    boxes = [fn.box for fn in [g[0] for g in lt._geo] + list(lean._blocked_fns) if hasattr(fn, "box")]
    rng = np.random.default_rng(77 + sum(map(ord, sid)))
    n = len(lean.roles)
    n_ext = len(lean.external)
    kinds = set()
    for k in range(60):
        lean.reset(seed=k)
        ref.reset(seed=k)
        st = random_state(rng, lean, boxes)
        kind = k % 6
        if kind in (1, 5):  # beyond the lazy bound: eager footprints; some within the broad phase
            off = float(rng.choice([1e9, 3e9, 1e12, 1e15])) if kind == 1 else 1e15
            st[0] += off
            if (kind == 5 or rng.random() < 0.5) and n > 1:
                st[0, 1] = st[0, 0] + rng.choice([0.0, 4.5, 2.0])
                st[1, 1] = st[1, 0] + rng.choice([0.0, 1.8, 0.5])
        st[2] = np.where(rng.random(n) < 0.3, rng.choice([np.pi, -np.pi, 2.5, -2.0, np.pi / 2]), st[2])
        if kind == 5 and n > 1:  # degenerate at 1e15 (tiny, heading 0), two within the broad phase
            st[2] = 0.0
            st[0, 1], st[1, 1] = st[0, 0] + 2.0, st[1, 0]
        for c in (lean, ref):
            c._buf[0, :4] = st
            if kind in (2, 5):  # tiny footprints (eager; at 1e15 degenerate), the same in both
                c._buf[0, 4] = 5e-4
                c._buf[0, 5] = 2e-4
            elif kind == 3:  # other dimensions (the constants recomputed)
                c._buf[0, 4] = 3.0 + k * 0.25
                c._buf[0, 5] = 1.5 + (k % 3) * 0.1
                c._buf[0, 6] = 2.0 + (k % 5) * 0.2
            elif kind == 4:  # a zero dimension (degenerate: the batched path)
                c._buf[0, 5, k % n] = -0.0 if k % 2 else 0.0
            c._sample(None)
        lazy = lean._lean._dims_safe and float(np.abs(lean._buf[0]).sum()) < 1e9
        kinds.add((kind, lazy))
        compare(lean, ref, f"{sid} state {k} kind {kind}")
        for t in range(4):
            a = rng.uniform(-1, 1, (1, n_ext, 2)) * np.array([6.0, 0.5])
            if t == 1:  # the state written after the last sample: the next step must read it
                dv = float(rng.choice([1.0, -0.0, 1e120, np.nan]))
                for c in (lean, ref):
                    c._buf[0, 3, k % n] += dv
                    c._buf[0, 4, (k + 1) % n] += 0.5
            lean.step(a)
            ref.step(a)
            compare(lean, ref, f"{sid} state {k} kind {kind} step {t}")
    assert {(0, True), (1, False), (2, False), (3, True), (5, False)} <= kinds, kinds


@pytest.mark.filterwarnings("ignore::RuntimeWarning")  # 1e300 * 1e10 overflows on both paths
def test_linear_sides_equal_batched_sides():
    """OneWorld's linear sides (constant sides folded, the rest with the padded terms) equal the
    batched sides of Letters.eval_cmp bit for bit, signed zeros included (a constant -0.0 is not
    folded: the zero terms' signs show through it)."""
    from test_lean_step import SYNTHETIC

    from tsc_core.evaluation.letters import Letters
    from tsc_core.syntax.chartfile import loads

    rng = np.random.default_rng(41)
    for text in (_BOXES, SYNTHETIC, _BOXES.replace("a.y >= -0.0", "c.v * 0 + -0.0 >= a.y - 0.0")):
        lt = Letters(("a", "b", "c"), [loads(text).compile(0.1)])
        one, nc = lt.one, lt.n_cmp
        for _ in range(300):
            flat = rng.choice([0.0, -0.0, 1.0, -2.5, 1e10, rng.normal(0, 30)], (1, 21))
            g = flat[:, lt._side_idx]  # eval_cmp's sides
            side = g[:, :, 0] * lt._side_coef[:, 0]
            for k in range(1, g.shape[2]):
                side += g[:, :, k] * lt._side_coef[:, k]
            side += lt._side_const
            s = one._side_values(flat[0].tolist())
            got = [s[lo] for lo, _ in one._pairs] + [s[h] for _, h in one._pairs]
            same(np.array([got]), side[:, : 2 * nc], "linear sides")


def test_pairwise_min_max_picks_numpys_operand_on_signed_zero_ties():
    """lean.pairwise_min_max equals follower_features' np.minimum / np.maximum of pairs of pairs
    bit for bit, signed zeros included (a tie of +0.0 and -0.0 keeps numpy's pick). A break that
    picks the other operand on ties (``<=`` for ``<``) fails here; whole episodes rarely meet it."""
    import itertools

    from scenarios.lean import pairwise_min_max

    vals = [0.0, -0.0, 1.5, -1.5]
    for c in itertools.product(vals, repeat=4):
        a = np.array(c, dtype=np.float64)
        lo = np.minimum(np.minimum(a[0], a[1]), np.minimum(a[2], a[3]))
        hi = np.maximum(np.maximum(a[0], a[1]), np.maximum(a[2], a[3]))
        got = pairwise_min_max(c)
        assert np.float64(got[0]).tobytes() == lo.tobytes(), (c, got, lo)
        assert np.float64(got[1]).tobytes() == hi.tobytes(), (c, got, hi)
