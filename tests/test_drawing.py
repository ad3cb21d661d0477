"""tsc_core.drawing.chart: every shipped chart draws to valid SVG; golden structure counts (not pixels)."""

from __future__ import annotations

import subprocess
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest

from tsc_core import CHARTS_DIR, from_chart, load, shipped_chart
from tsc_core.drawing.chart import draw_chart, save_drawing
from tsc_core.drawing.views import analyse_view
from tsc_core.syntax.charts import TRUE, choice, concurrent, iter_nodes, neg, node, premise_consequence, seq
from tscbench.cli import main

SVG_NS = "{http://www.w3.org/2000/svg}"
ROOT = Path(__file__).resolve().parents[1]

LANES = {"right_lane": {"y_min": -4.0, "y_max": 0.0}, "left_lane": {"y_min": 0.0, "y_max": 4.0}}
ZIPPER_REGIONS = {**LANES, "works": {"x_min": 200.0, "x_max": 260.0, "y_min": 0.0, "y_max": 4.0}}
P_VIEW = (
    "inside(a, right_lane) and inside(c, right_lane) and inside(b, left_lane)"
    " and a.x - c.x > 0 and a.x < works.x_min and b.x < works.x_min and c.x < works.x_min"
)
Q_VIEW = (
    "inside(a, right_lane) and inside(b, right_lane) and inside(c, right_lane)"
    " and a.x - b.x > 5 and b.x - c.x > 5 and a.x < works.x_min"
)


def parse(svg: str) -> ET.Element:
    root = ET.fromstring(svg.encode("utf-8"))
    assert root.tag == f"{SVG_NS}svg"
    assert float(root.get("width")) > 0 and float(root.get("height")) > 0
    return root


def with_class(el: ET.Element, *classes: str) -> list[ET.Element]:
    return [e for e in el.iter() if set(classes) <= set((e.get("class") or "").split())]


def texts(el: ET.Element) -> list[str]:
    return ["".join(e.itertext()) for e in [el]]


def nodes_by_name(root: ET.Element) -> dict[str, ET.Element]:
    return {g.get("data-node"): g for g in with_class(root, "tsc-node")}


def zipper_rule():
    return from_chart(
        "zipper_like",
        {"a": "vehicle", "b": "vehicle", "c": "vehicle"},
        ZIPPER_REGIONS,
        premise_consequence(TRUE, node("P", P_VIEW), seq(TRUE, node("Q", Q_VIEW, min_duration=1.0))),
    )


def all_operators():
    return from_chart(
        "operators",
        {"a": "vehicle", "b": "vehicle", "c": "vehicle"},
        ZIPPER_REGIONS,
        seq(
            node("P", P_VIEW),
            concurrent(
                seq(node("A1", "a.x < works.x_min"), node("A2", "a.x > works.x_max")),
                node("B1", "inside(b, right_lane) and (b.v > 5 or b.v < 1)"),
                node("C1", "c.x > 150", max_duration=20),
            ),
            choice(node("Q", Q_VIEW), neg(node("N", "not overlaps(c, works)"))),
            TRUE,
        ),
    )


# ---------------------------------------------------------------------------------------------
# every shipped chart


@pytest.mark.parametrize("path", sorted(CHARTS_DIR.glob("*.yaml")), ids=lambda p: p.stem)
def test_every_shipped_chart_draws_valid_svg(path: Path) -> None:
    cf = load(path)
    root = parse(draw_chart(cf))
    assert root.get("data-chart") == cf.name
    n_nodes = sum(1 for _ in iter_nodes(cf.chart))
    assert len(with_class(root, "tsc-node")) == n_nodes
    assert len(with_class(root, "tsc-board")) == 1
    # each board entity and region is listed
    board = with_class(root, "tsc-board")[0]
    assert {e.get("data-entity") for e in with_class(board, "tsc-board-entity")} == set(cf.entities)
    assert {e.get("data-region") for e in with_class(board, "tsc-board-region")} == set(cf.regions)


# ---------------------------------------------------------------------------------------------
# golden structure: overtaking (seed paper Fig. 1)


def test_overtaking_golden_structure() -> None:
    cf = load(shipped_chart("overtaking"))
    root = parse(draw_chart(cf))
    frames = with_class(root, "tsc-node")
    assert [g.get("data-node") for g in frames] == ["A", "B", "C", "D", "E"]
    assert len(with_class(root, "tsc-arrow", "seq")) == 4
    assert len(with_class(root, "tsc-true")) == 0
    by = nodes_by_name(root)
    dist = {n: len(with_class(g, "tsc-distance")) for n, g in by.items()}
    assert dist == {"A": 1, "B": 0, "C": 0, "D": 0, "E": 1}
    notes = {n: [t.text for t in with_class(g, "tsc-annotation")] for n, g in by.items()}
    assert notes == {"A": ["> 50 m"], "B": [], "C": [], "D": [], "E": ["> 50 m"]}
    # A: Other ahead of Ego; E: Ego ahead of Other
    (da,) = with_class(by["A"], "tsc-distance")
    assert (da.get("data-from"), da.get("data-to")) == ("ego", "other")
    (de,) = with_class(by["E"], "tsc-distance")
    assert (de.get("data-from"), de.get("data-to")) == ("other", "ego")
    boxes = {n: sorted(b.get("data-entity") for b in with_class(g, "tsc-somewhere")) for n, g in by.items()}
    assert boxes == {
        "A": ["ego", "other"],
        "B": ["ego", "other"],
        "C": ["ego"],
        "D": ["ego", "other"],
        "E": ["ego", "other"],
    }
    assert with_class(root, "tsc-atoms") == []  # every atom of the overtaking chart is drawn
    assert [t.text for t in with_class(by["C"], "tsc-free")] == ["unconstrained: other"]


def test_overtaking_layout_follows_the_atoms() -> None:
    cf = load(shipped_chart("overtaking"))
    lay = {n: analyse_view(v) for n, v in cf.views.items()}
    assert lay["A"].lateral == {"ego": (-4.0, 0.0), "other": None}  # ego on the right lane
    assert lay["B"].lateral["ego"] == (-4.0, 4.0)  # either lane
    assert lay["C"].lateral == {"ego": (0.0, 4.0)}
    assert lay["C"].long_free == ["ego"]  # behind, next to or ahead of other
    assert lay["A"].columns == [["ego"], ["other"]]
    assert lay["B"].columns == [["ego"], ["other"]]
    assert lay["D"].columns == [["other"], ["ego"]]
    assert lay["E"].columns == [["other"], ["ego"]]
    assert [r.text for r in lay["B"].relations] == [None]  # order only, no distance arrow


def test_somewhere_boxes_span_the_allowed_lanes() -> None:
    cf = load(shipped_chart("overtaking"))
    by = nodes_by_name(parse(draw_chart(cf)))

    def box(n: str, e: str) -> tuple[float, float]:
        (r,) = [b for b in with_class(by[n], "tsc-somewhere") if b.get("data-entity") == e]
        return float(r.get("y")), float(r.get("height"))

    a_y, a_h = box("A", "ego")  # one lane
    b_y, b_h = box("B", "ego")  # two lanes
    c_y, c_h = box("C", "ego")  # the other lane, above the right lane
    assert b_h > 1.8 * a_h
    assert abs(a_h - c_h) < 1e-6 and c_y < a_y


# ---------------------------------------------------------------------------------------------
# golden structure: a zipper-like rule and every operator


def test_zipper_like_rule_golden_structure() -> None:
    root = parse(draw_chart(zipper_rule()))
    assert len(with_class(root, "tsc-premise")) == 1
    assert len(with_class(root, "tsc-consequence")) == 1
    assert len(with_class(root, "tsc-implies")) == 1
    assert [g.get("data-node") for g in with_class(root, "tsc-node")] == ["P", "Q"]
    assert len(with_class(root, "tsc-true")) == 2  # history, and the start of the consequence
    assert len(with_class(root, "tsc-arrow", "seq")) == 1  # true -> Q
    (premise,) = with_class(root, "tsc-premise")
    assert [g.get("data-node") for g in with_class(premise, "tsc-node")] == ["P"]
    (cons,) = with_class(root, "tsc-consequence")
    assert [g.get("data-node") for g in with_class(cons, "tsc-node")] == ["Q"]
    by = nodes_by_name(root)
    assert [a.get("data-region") for a in with_class(by["P"], "tsc-area")] == ["works"]
    assert [a.get("data-region") for a in with_class(by["Q"], "tsc-area")] == ["works"]
    assert len(with_class(by["P"], "tsc-somewhere")) == 3
    assert len(with_class(by["Q"], "tsc-somewhere")) == 3
    assert [t.text for t in with_class(by["P"], "tsc-annotation")] == []
    assert [t.text for t in with_class(by["Q"], "tsc-annotation")] == ["> 5 m", "> 5 m"]
    assert [t.text for t in with_class(by["Q"], "tsc-duration")] == ["≥ 1 s"]
    assert with_class(root, "tsc-atoms") == []


def test_zipper_like_layout() -> None:
    cf = zipper_rule()
    p, q = analyse_view(cf.views["P"]), analyse_view(cf.views["Q"])
    assert p.lateral == {"a": (-4.0, 0.0), "b": (0.0, 4.0), "c": (-4.0, 0.0)}
    # every car before the works; c behind a
    order = [x for col in p.columns for x in col]
    assert order.index("c") < order.index("a") < order.index("works.x_min") < order.index("works.x_max")
    assert order.index("b") < order.index("works.x_min")
    assert p.areas == {"works": ("works.x_min", "works.x_max")}
    # queued c, b, a on the right lane, a before the works
    assert q.columns[:3] == [["c"], ["b"], ["a"]]
    assert [(r.behind, r.ahead, r.text) for r in q.relations if r.text] == [("b", "a", "> 5 m"), ("c", "b", "> 5 m")]


def test_every_operator_has_its_shape() -> None:
    root = parse(draw_chart(all_operators()))
    assert len(with_class(root, "tsc-node")) == 7
    assert len(with_class(root, "tsc-concurrent")) == 1
    assert len(with_class(root, "tsc-concurrent-sep")) == 2  # three stacked lanes
    assert len(with_class(root, "tsc-choice")) == 1
    assert len(with_class(root, "tsc-or")) == 1
    assert len(with_class(root, "tsc-not")) == 1
    assert len(with_class(root, "tsc-true")) == 1
    assert len(with_class(root, "tsc-arrow", "seq")) == 3 + 1  # top level, and A1 -> A2
    (neg_panel,) = with_class(root, "tsc-not")
    assert [g.get("data-node") for g in with_class(neg_panel, "tsc-node")] == ["N"]
    by = nodes_by_name(root)
    # what the layout cannot show is listed, not dropped
    (b1,) = with_class(by["B1"], "tsc-atoms")
    assert "b.v > 5 or b.v < 1" in "".join(b1.itertext())
    (n,) = with_class(by["N"], "tsc-atoms")
    assert "not overlaps(c, works)" in "".join(n.itertext())
    # a numeric landmark is drawn as such
    assert len(with_class(by["C1"], "tsc-landmark")) == 1
    assert [t.text for t in with_class(by["C1"], "tsc-duration")] == ["≤ 20 s"]


def test_unlayoutable_atoms_are_listed() -> None:
    cf = from_chart(
        "odd",
        {"a": "vehicle", "b": "vehicle"},
        LANES,
        seq(
            node("X", "a.x - b.x > 0 and b.x - a.x > 0"),  # contradictory order
            node("Y", "-10 < a.x - b.x < 10 and distance(a, b) > 2 and a.y - b.y > 1"),
            node("Z", "a.x - b.x > b.length + 2 and abs(a.v - b.v) < 3"),
        ),
    )
    lay = {n: analyse_view(v) for n, v in cf.views.items()}
    assert any("contradict" in t for t in lay["X"].text)
    assert lay["X"].relations == []
    assert lay["Y"].text == ["-10 < a.x - b.x", "a.x - b.x < 10", "distance(a, b) > 2", "a.y - b.y > 1"]
    assert lay["Y"].columns == [] and lay["Y"].lateral == {}
    assert [r.text for r in lay["Z"].relations] == ["> b.length + 2 m"]
    assert lay["Z"].text == ["abs(a.v - b.v) < 3"]
    root = parse(draw_chart(cf))
    assert len(with_class(root, "tsc-atoms")) == 3


# ---------------------------------------------------------------------------------------------
# highlight, files, CLI


def test_highlight_marks_the_failed_node() -> None:
    cf = load(shipped_chart("overtaking"))
    root = parse(draw_chart(cf, highlight={"C"}, title="failed at C"))
    marked = with_class(root, "tsc-node", "highlight")
    assert [g.get("data-node") for g in marked] == ["C"]
    frame = marked[0].find(f"{SVG_NS}rect")
    assert frame.get("stroke") == "#d62728"
    assert [t.text for t in with_class(root, "tsc-title")] == ["failed at C"]
    assert with_class(parse(draw_chart(cf)), "highlight") == []


def test_save_svg_and_png(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    cf = load(shipped_chart("overtaking"))
    out = save_drawing(cf, tmp_path / "o.svg")
    parse(out.read_text(encoding="utf-8"))
    with pytest.raises(ValueError, match=r"\.svg or \.png"):
        save_drawing(cf, tmp_path / "o.pdf")
    try:
        import cairosvg  # noqa: F401
    except (ImportError, OSError):
        with pytest.raises(RuntimeError, match="cairosvg"):
            save_drawing(cf, tmp_path / "o.png")
    else:
        png = save_drawing(cf, tmp_path / "o.png")
        assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    monkeypatch.setitem(sys.modules, "cairosvg", None)  # as if not installed
    with pytest.raises(RuntimeError, match="pip install cairosvg"):
        save_drawing(cf, tmp_path / "o2.png")


def test_cli_draw_writes_a_file(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    out = tmp_path / "overtaking.svg"
    assert main(["draw", "overtaking", "--out", str(out), "--highlight", "A"]) == 0
    root = parse(out.read_text(encoding="utf-8"))
    assert [g.get("data-node") for g in with_class(root, "tsc-node", "highlight")] == ["A"]
    capsys.readouterr()
    assert main(["draw", str(shipped_chart("overtaking"))]) == 0  # SVG on stdout
    parse(capsys.readouterr().out)


def test_cli_draw_bad_input_exits_2(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    assert main(["draw", str(tmp_path / "missing.yaml")]) == 2
    assert "cannot read" in capsys.readouterr().err
    bad = tmp_path / "bad.yaml"
    bad.write_text("name: x\nentities: {ego: vehicle}\nchart: {node: A, view: 'ego.q > 1'}\n", encoding="utf-8")
    assert main(["draw", str(bad)]) == 2
    assert "unknown attribute" in capsys.readouterr().err
    assert main(["draw", "overtaking", "--out", str(tmp_path / "x.pdf")]) == 2
    assert main(["draw", "overtaking", "--highlight", "Z"]) == 2
    assert "no node 'Z'" in capsys.readouterr().err
    assert main(["draw"]) == 2  # usage


def test_cli_draw_never_imports_torch_or_matplotlib(tmp_path: Path) -> None:
    out = tmp_path / "o.svg"
    code = (
        "import sys\n"
        "from tscbench.cli import main\n"
        f"rc = main(['draw', 'overtaking', '--out', {str(out)!r}])\n"
        "bad = [m for m in ('torch', 'matplotlib') if m in sys.modules]\n"
        "assert not bad, bad\n"
        "sys.exit(rc)\n"
    )
    res = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert res.returncode == 0, res.stderr
    assert out.exists()


@pytest.mark.skipif(not (CHARTS_DIR / "zipper_rule.yaml").exists(), reason="zipper_rule.yaml not shipped yet")
def test_shipped_zipper_rule_golden_structure() -> None:
    root = parse(draw_chart(load(shipped_chart("zipper_rule"))))
    (premise,) = with_class(root, "tsc-premise")
    (cons,) = with_class(root, "tsc-consequence")
    assert len(with_class(root, "tsc-implies")) == 1
    assert [g.get("data-node") for g in with_class(premise, "tsc-node")] == ["P"]
    assert [g.get("data-node") for g in with_class(cons, "tsc-node")] == ["Q", "NW"]
    by = nodes_by_name(root)
    # P: a, b, c approach the works (b on the left lane between them), a at least 20 m before it
    assert sorted(b.get("data-entity") for b in with_class(by["P"], "tsc-somewhere")) == ["a", "b", "c"]
    assert [a.get("data-region") for a in with_class(by["P"], "tsc-area")] == ["works"]
    assert [t.text for t in with_class(by["P"], "tsc-annotation")] == ["> 20 m"]
    # Q: queued c, b, a on the right lane, 5 m apart
    assert [t.text for t in with_class(by["Q"], "tsc-annotation")] == ["> 5 m", "> 5 m"]
    # NW: "no car overlaps the works" cannot be laid out, so it is listed
    (nw,) = with_class(by["NW"], "tsc-atoms")
    assert "not overlaps(b, works)" in "".join(nw.itertext())
