"""The pieces several modules share, each written once: the atomic write (tsc_core.io.atomic), the
attribute walker (tsc_core.syntax.views.attr_refs), the linear form (tsc_core.syntax.linform), the palette
(tsc_core.drawing.palette), the exit statuses the report names (tsc_core.io.exitstatus), and the split
report and drawing modules (each small, each with its own docstring, the old names re-exported).

Walker and linear form are checked against plain recursive references on generated expressions."""

from __future__ import annotations

import importlib
import os
import random
from pathlib import Path

import numpy as np
import pytest

from tsc_core.io.atomic import atomic_path, atomic_write
from tsc_core.syntax.linform import linear_form
from tsc_core.syntax.view_syntax import Attr, BinOp, Compare, Func, Neg
from tsc_core.syntax.views import Evaluator, attr_refs, parse_view
from tsc_core.syntax.world import FOOTPRINT_ATTRIBUTES, BulletinBoard

ROOT = Path(__file__).resolve().parents[1]

# ----------------------------------------------------------------------------- atomic writes


def test_atomic_write_replaces_and_leaves_nothing_behind(tmp_path):
    p = tmp_path / "out.json"
    atomic_write(p, b"old")
    atomic_write(p, b"new")
    assert p.read_bytes() == b"new"
    assert [q.name for q in tmp_path.iterdir()] == ["out.json"]
    assert (p.stat().st_mode & 0o777) == 0o644  # readable, where mkstemp alone gives 0600


def test_atomic_write_failing_rename_keeps_the_old_file(tmp_path, monkeypatch):
    p = tmp_path / "out.json"
    atomic_write(p, b"old")

    def full_disk(src, dst):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(os, "replace", full_disk)
    with pytest.raises(OSError, match="No space"):
        atomic_write(p, b"new")
    assert p.read_bytes() == b"old"
    assert [q.name for q in tmp_path.iterdir()] == ["out.json"]


def test_atomic_path_error_in_the_writer_removes_the_temporary_file(tmp_path):
    p = tmp_path / "anim.gif"
    with pytest.raises(RuntimeError):
        with atomic_path(p, suffix=".gif") as tmp:
            assert tmp.suffix == ".gif" and tmp.parent == tmp_path
            tmp.write_bytes(b"half")
            raise RuntimeError("writer broke")
    assert list(tmp_path.iterdir()) == []
    with atomic_path(p, suffix=".gif") as tmp:
        tmp.write_bytes(b"GIF89a")
    assert p.read_bytes() == b"GIF89a" and list(tmp_path.iterdir()) == [p]


def test_report_and_stress_write_through_the_one_function():
    import bench.report.document as report
    import bench.stress as stress

    assert report.atomic_write is atomic_write and stress.atomic_write is atomic_write
    for mod in ("bench/stress.py", "bench/report/document.py", "agents/policy.py", "bench/sweep.py", "scenarios/render.py"):
        text = (ROOT / mod).read_text(encoding="utf-8")
        assert "os.replace(" not in text and "mkstemp(" not in text, mod


# ----------------------------------------------------------------------------- generated views

BOARD = BulletinBoard.from_specs(
    {"ego": "vehicle", "other": "vehicle", "third": "vehicle"},
    {"lane": {"y_min": -4.0, "y_max": 0.0}, "works": {"x_min": 10.0, "x_max": 60.0, "y_min": 0.0, "y_max": 4.0}},
)
ENTS = ("ego", "other", "third")
ATTRS = ("x", "y", "v", "heading", "length", "width")


def gen_num(rng: random.Random, depth: int = 0, linear_only: bool = False) -> str:
    r = rng.random()
    if depth > 3 or r < 0.3:
        return rng.choice([f"{rng.choice(ENTS)}.{rng.choice(ATTRS)}", f"works.{rng.choice(['x_min', 'x_max'])}",
                           "lane.y_max", repr(rng.choice([0.5, 1.0, 2.0, 3.0, 7.25, 100.0]))])
    if r < 0.6:
        return f"({gen_num(rng, depth + 1, linear_only)} {rng.choice('+-')} {gen_num(rng, depth + 1, linear_only)})"
    if r < 0.7:
        return f"-({gen_num(rng, depth + 1, linear_only)})"
    if r < 0.85 or linear_only:
        k = rng.choice([2.0, 0.5, -3.0, 4.0])
        inner = gen_num(rng, depth + 1, linear_only)
        return rng.choice([f"({k} * {inner})", f"({inner} * {k})", f"({inner} / {k})"])
    if r < 0.93:
        return f"({gen_num(rng, depth + 1)} * {gen_num(rng, depth + 1)})"
    if r < 0.97:
        return f"abs({gen_num(rng, depth + 1)})" if rng.random() < 0.5 else f"max({gen_num(rng, depth + 1)}, 2.0)"
    return f"distance({rng.choice(ENTS)}, {rng.choice(ENTS + ('works',))})"


def gen_views(seed: int, n: int, linear_only: bool = False) -> list:
    rng = random.Random(seed)
    out = []
    while len(out) < n:
        text = f"{gen_num(rng, 0, linear_only)} {rng.choice(['<', '>=', '>'])} {gen_num(rng, 0, linear_only)}"
        try:
            out.append(parse_view(text, BOARD))
        except Exception:  # e.g. distance(ego, ego) or a literal division by zero: not what is tested here
            continue
    return out


def ref_attrs(e, out: list) -> None:
    """The recursive walk explain.py and views.py each had before they shared attr_refs."""
    if isinstance(e, Attr):
        out.append(e)
    elif isinstance(e, Neg):
        ref_attrs(e.arg, out)
    elif isinstance(e, BinOp):
        ref_attrs(e.left, out)
        ref_attrs(e.right, out)
    elif isinstance(e, Func):
        for a in e.args:
            ref_attrs(a, out)


def ref_reads(e, out: set) -> None:
    if isinstance(e, Attr):
        if not e.is_region:
            out.add((e.owner, e.attr))
    elif isinstance(e, Neg):
        ref_reads(e.arg, out)
    elif isinstance(e, BinOp):
        ref_reads(e.left, out)
        ref_reads(e.right, out)
    elif isinstance(e, Func):
        if e.name == "distance":
            out.update((a.owner, f) for a in e.args if not a.is_region for f in FOOTPRINT_ATTRIBUTES)
        else:
            for a in e.args:
                ref_reads(a, out)


@pytest.mark.parametrize("seed", range(4))
def test_attr_refs_is_the_reading_order_walk(seed):
    for view in gen_views(seed, 60):
        for atom in view.atoms:
            if not isinstance(atom, Compare):
                continue
            for side in (atom.left, atom.right):
                want: list = []
                ref_attrs(side, want)
                assert list(attr_refs(side)) == want
        reads: set = set()
        for atom in view.atoms:
            ref_reads(atom.left, reads)
            ref_reads(atom.right, reads)
        assert view.attributes() == reads, view.text


def test_attr_refs_names_distance_arguments_without_attribute():
    v = parse_view("distance(ego, works) + other.x > 2 * lane.y_max", BOARD)
    refs = [(a.owner, a.attr, a.is_region) for s in (v.atoms[0].left, v.atoms[0].right) for a in attr_refs(s)]
    assert refs == [("ego", "", False), ("works", "", True), ("other", "x", False), ("lane", "y_max", True)]
    assert v.attributes() == {("ego", f) for f in FOOTPRINT_ATTRIBUTES} | {("other", "x")}


# ----------------------------------------------------------------------------- linear forms


def eval_form(form: dict, ev: Evaluator):
    total = form.get(None, 0.0)
    for key, c in form.items():
        if key is not None:
            owner, attr, is_region = key
            total = total + c * ev.number(Attr(owner, attr, is_region))
    return total


@pytest.mark.parametrize("seed", range(4))
def test_linear_form_agrees_with_the_evaluator(seed):
    rng = np.random.default_rng(seed)
    signals = {f"{e}.{a}": rng.normal(0.0, 20.0, 16) for e in ENTS for a in ATTRS}
    ev = Evaluator(BOARD, signals)
    linear = gen_views(100 + seed, 80, linear_only=True)
    for view in linear:
        for side in (view.atoms[0].left, view.atoms[0].right):
            form = linear_form(side)
            assert form is not None, view.text
            np.testing.assert_allclose(np.broadcast_to(eval_form(form, ev), (16,)),
                                       np.broadcast_to(ev.number(side), (16,)), rtol=1e-9, atol=1e-6)
    for view in gen_views(200 + seed, 80):
        for side in (view.atoms[0].left, view.atoms[0].right):
            form = linear_form(side)
            if form is not None:  # whatever has a form must mean the same number
                np.testing.assert_allclose(np.broadcast_to(eval_form(form, ev), (16,)),
                                           np.broadcast_to(ev.number(side), (16,)), rtol=1e-9, atol=1e-6)


@pytest.mark.parametrize("text", ["ego.x * other.x > 1", "abs(ego.x) > 1", "distance(ego, other) > 1",
                                  "ego.x / (other.x - other.x + 2) > 1", "max(ego.x, 3) > 1"])
def test_no_linear_form_for_what_is_not_linear(text):
    assert linear_form(parse_view(text, BOARD).atoms[0].left) is None


# ----------------------------------------------------------------------------- palette, exit statuses


def test_one_palette_everywhere():
    import bench.report.plots as plots
    import scenarios.render as render
    import tsc_core.drawing.svg as drawing
    from tsc_core.drawing.palette import PALETTE

    assert drawing.PALETTE is PALETTE and render.ROLE_COLORS is PALETTE and plots.ROLE_COLORS is PALETTE
    first_two = f'"{PALETTE[0]}", "{PALETTE[1]}"'
    holders = [str(p.relative_to(ROOT)) for d in ("agents", "bench", "scenarios", "tsc_core", "tscbench")
               for p in (ROOT / d).rglob("*.py") if first_two in p.read_text(encoding="utf-8")]
    assert holders == ["tsc_core/drawing/palette.py"]


def test_the_report_names_every_exit_status_a_bench_run_ends_with():
    from bench.report.text import RESULT_WORDS
    from tsc_core.io import exitstatus as X
    assert set(RESULT_WORDS) == {X.EXIT_OK, X.EXIT_VIOLATED, X.EXIT_FAULT, X.EXIT_INVALID}


# ----------------------------------------------------------------------------- the split modules
# (their size and opening docstrings: tests/test_module_size.py, over the whole tree)


def test_the_drawing_names_are_importable():
    drawing = importlib.import_module("tsc_core.drawing.chart")
    for name in drawing.__all__:
        assert hasattr(drawing, name), name
