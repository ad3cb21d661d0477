"""Views (parsing, errors with columns, margins) and chart files (loading, round trips, errors)."""

from __future__ import annotations

import json

import numpy as np
import pytest
import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from tsc_core import shipped_chart
from tsc_core.syntax.chartfile import ChartFileError, from_chart, load, loads
from tsc_core.syntax.charts import PremiseConsequence, Seq, node, premise_consequence, seq
from tsc_core.syntax.view_syntax import And, Compare, Func, Geo, ViewError
from tsc_core.syntax.views import parse_view
from tsc_core.syntax.world import BulletinBoard

BOARD = BulletinBoard.from_specs(
    {"ego": "vehicle", "other": "vehicle"},
    {"right_lane": {"y_min": -4.0, "y_max": 0.0}, "box": {"x_min": 0.0, "x_max": 10.0, "y_min": -1.0, "y_max": 1.0}},
)
OVERTAKING = shipped_chart("overtaking")

# -- parsing ------------------------------------------------------------------------------------


def test_chained_comparison_is_a_conjunction():
    v = parse_view("right_lane.y_min < ego.y < right_lane.y_max", BOARD)
    assert isinstance(v.expr, And) and len(v.expr.args) == 2
    assert all(isinstance(a, Compare) and a.op == "<" for a in v.expr.args)
    assert v.attributes() == {("ego", "y")}


def test_functions_and_geometric_predicates_parse():
    v = parse_view("abs(ego.y) < 2 and min(ego.x, other.x, 3) <= max(1, 2) or distance(ego, other) > 5", BOARD)
    funcs = [a.left.name for a in v.atoms if isinstance(a, Compare) and isinstance(a.left, Func)]
    assert funcs == ["abs", "min", "distance"]
    g = parse_view("inside(ego, box) and not overlaps(ego, other)", BOARD)
    assert [(a.pred, a.target, a.target_is_region) for a in g.atoms if isinstance(a, Geo)] == [
        ("inside", "box", True),
        ("overlaps", "other", False),
    ]


@pytest.mark.parametrize(
    "text, col, words",
    [
        ("bus.x > 1", 1, "unknown entity or region 'bus'"),
        ("ego.x > 1 and 2 < bus.y", 19, "unknown entity or region 'bus'"),
        ("ego.speed > 1", 5, "unknown attribute 'speed'"),
        ("right_lane.width > 1", 12, "unknown attribute 'width' of region"),
        ("sqrt(ego.x) > 1", 1, "unknown function 'sqrt'"),
        ("ego.x == 1", 1, "== is not supported"),
        ("ego.x != 1", 1, "!= is not supported"),
        ("ego.x > > 1", 9, "syntax error"),
        ("ego.x > 1 and", 14, "syntax error"),  # unexpected end: the column after the text
        ("  ego.speed > 1", 7, "unknown attribute"),  # leading blanks count
        ("inside(ego, other)", 13, "needs a region"),
        ("ego > 1", 1, "needs an attribute"),
        ("ego.x", 1, "expected a condition"),
        ("ego.x > 'a'", 9, "expected a number"),
        ("1" * 400 + " > ego.x", 1, "too large"),
    ],
)
def test_view_errors_name_the_column(text, col, words):
    with pytest.raises(ViewError) as info:
        parse_view(text, BOARD)
    assert info.value.col == col
    assert words in info.value.message
    assert str(info.value).startswith(f"column {col}: ")


@pytest.mark.parametrize("text", ["", "   ", "ego.x > 1\0", "not " * 3000 + "ego.x > 1", "(" * 300 + "1 < ego.x" + ")" * 300])
def test_hopeless_views_are_view_errors(text):
    with pytest.raises(ViewError):
        parse_view(text, BOARD)


def test_never_evaluated():
    with pytest.raises(ViewError):
        parse_view("__import__('os').system('true') > 0", BOARD)
    with pytest.raises(ViewError):
        parse_view("(lambda: 1)() > 0", BOARD)


# -- evaluation ---------------------------------------------------------------------------------


def signals(**kw):
    return {k.replace("_", ".", 1): np.asarray(v, dtype=float) for k, v in kw.items()}


def test_comparison_margins():
    sig = signals(ego_x=[0.0, 50.0, 60.0], other_x=[100.0, 100.0, 100.0])
    val, marg = parse_view("other.x - ego.x > 50", BOARD).evaluate(sig)
    assert list(val) == [True, False, False]  # exactly 50 is not > 50 ...
    assert list(marg) == [50.0, 0.0, -10.0]  # ... and has margin 0
    val, marg = parse_view("other.x - ego.x >= 50", BOARD).evaluate(sig)
    assert list(val) == [True, True, False] and list(marg) == [50.0, 0.0, -10.0]
    val, marg = parse_view("ego.x < 55", BOARD).evaluate(sig)
    assert list(val) == [True, True, False] and list(marg) == [55.0, 5.0, -5.0]


def test_and_or_not_margins():
    sig = signals(ego_y=[-2.0, -0.5, 1.0])
    v = parse_view("right_lane.y_min < ego.y < right_lane.y_max", BOARD)
    val, marg = v.evaluate(sig)
    assert list(val) == [True, True, False]
    assert list(marg) == [2.0, 0.5, -1.0]  # min(y + 4, 0 - y)
    val, marg = parse_view("ego.y < -1 or ego.y > 0.5", BOARD).evaluate(sig)
    assert list(val) == [True, False, True] and list(marg) == [1.0, -0.5, 0.5]
    val, marg = parse_view("not ego.y < -1", BOARD).evaluate(sig)
    assert list(val) == [False, True, True] and list(marg) == [-1.0, 0.5, 2.0]
    val, marg = parse_view("abs(ego.y) < 1 and max(ego.y, 0) < 0.5", BOARD).evaluate(sig)
    assert list(val) == [False, True, False] and list(marg) == [-1.0, 0.5, -0.5]
    # values() (the boolean-only path) agrees
    assert list(v.values(sig)) == [True, True, False]


def test_geometric_margins():
    # ego footprint: 4.5 x 1.8 centred wheelbase/2 = 1.4 ahead of the rear axle, heading 0
    # at x=2: spans x in [1.15, 5.65], y in [-0.9, 0.9] -> inside box [0,10]x[-1,1] by min(1.15, 4.35, 0.1) = 0.1
    sig = signals(ego_x=[2.0, 20.0], ego_y=[0.0, 0.0], ego_heading=[0.0, 0.0], other_x=[30.0, 30.0],
                  other_y=[0.0, 0.0], other_heading=[0.0, 0.0])
    val, marg = parse_view("inside(ego, box)", BOARD).evaluate(sig)
    assert list(val) == [True, False]
    assert marg[0] == pytest.approx(0.1)
    # distance between ego at x=20 (front 24.55... no: 20 - 1.25 + 1.4 + 2.25 = 23.65) and other's rear 30 - 0.85 = 29.15
    d = parse_view("distance(ego, other) > 5", BOARD).evaluate(sig)[1] + 5
    assert d[1] == pytest.approx(5.5)
    val, marg = parse_view("overlaps(ego, other)", BOARD).evaluate(sig)
    assert list(val) == [False, False] and marg[1] == pytest.approx(-5.5)


# -- chart files --------------------------------------------------------------------------------


def test_overtaking_loads():
    cf = load(OVERTAKING)
    assert cf.name == "overtaking"
    assert isinstance(cf.chart, Seq) and [p.name for p in cf.chart.parts] == list("ABCDE")
    assert set(cf.views) == set("ABCDE")
    assert cf.compile(0.1).node_names == tuple("ABCDE")


def _pc_file():
    chart = premise_consequence(
        node("H", "ego.x < other.x", min_duration=0.5),
        seq(node("F", "inside(ego, box)", max_duration=2), node("G", "distance(ego, other) > 1")),
        ~node("K", "overlaps(ego, other)") | node("H", "ego.x < other.x"),
    )
    return from_chart("pc", {"ego": "vehicle", "other": "vehicle"}, {"box": {"polygon": [[0, 0], [4, 0], [0, 3]]}}, chart,
                      description="a rule: 'quoted' text: with colons")


@pytest.mark.parametrize("fmt", ["yaml", "json"])
@pytest.mark.parametrize("make", [lambda: load(OVERTAKING), _pc_file], ids=["overtaking", "pc"])
def test_lossless_round_trip(fmt, make):
    cf = make()
    text = cf.dumps(fmt)
    again = loads(text, f"x.{fmt}")
    assert again.to_dict() == cf.to_dict()
    assert again.chart == cf.chart
    assert again.dumps(fmt) == text
    if fmt == "json":
        json.loads(text)
    else:
        yaml.safe_load(text)


def test_round_trip_through_files(tmp_path):
    cf = _pc_file()
    assert isinstance(cf.chart, PremiseConsequence)
    for suffix in (".yaml", ".json"):
        p = tmp_path / f"c{suffix}"
        cf.dump(p)
        assert load(p).to_dict() == cf.to_dict()


BASE = OVERTAKING.read_text()


def mutate(old, new):
    assert old in BASE
    return BASE.replace(old, new, 1)


@pytest.mark.parametrize(
    "text, line, place, words",
    [
        (mutate("    - node: C\n", "    - node: C\n      colour: red\n"), 17, "chart.seq[2]", "unknown key 'colour'"),
        (mutate('      view: "left_lane.y_min < ego.y < left_lane.y_max"\n', ""), 17, "chart.seq[2]", "missing key 'view'"),
        (mutate("left_lane.y_min < ego.y", "left_lane.y_min < bus.y"), 18, "chart.seq[2].view", "unknown entity or region 'bus'"),
        (mutate("left_lane: {y_min: 0.0, y_max: 4.0}", "left_lane: {y_min: 4.0, y_max: 0.0}"), 10, "regions.left_lane",
         "must be less than"),
        (mutate("left_lane: {y_min: 0.0, y_max: 4.0}", "left_lane: {y_min: 0.0, z: 4.0}"), 10, "regions.left_lane",
         "unknown region keys"),
        (mutate("    - node: E\n", "    - true: 1\n    - node: E\n"), 21, "chart.seq[4].true", "true takes no arguments"),
        (mutate("    - node: E\n", "    - {true: {}, node: X, view: 'ego.x > 0'}\n    - node: E\n"), 21, "chart.seq[4]",
         "several chart keys"),
        (mutate("    - node: E\n", "    - premise: {history: {true: {}}, future: {true: {}}}\n      consequence: {true: {}}\n"
                "    - node: E\n"), 21, "chart.seq[4]", "only be the top-level chart"),
        (mutate("entities: {ego: vehicle, other: vehicle}", "entities: {ego: vehicle, other: bicycle}"), 7, "entities.other",
         "unknown entity type"),
        (mutate("entities: {ego: vehicle, other: vehicle}", "entities: {ego: [vehicle], other: vehicle}"), 7, "entities.ego",
         "unknown entity type"),
        (mutate("  seq:\n", "  sequence:\n"), 12, "chart", "no chart key"),
        (mutate("name: overtaking\n", "name: overtaking\nauthor: me\n"), 1, "", "unknown key 'author'"),
        (mutate("      view: \"other.x - ego.x > 50", "      min_duration: -1\n      view: \"other.x - ego.x > 50"), 14,
         "chart.seq[0].min_duration", "min_duration must be"),
    ],
)
def test_chart_file_errors(text, line, place, words):
    with pytest.raises(ChartFileError) as info:
        loads(text, "charts/x.yaml")
    e = info.value
    assert (e.path, e.line, e.place) == ("charts/x.yaml", line, place)
    assert words in e.message
    assert str(e).startswith(f"charts/x.yaml:{line}:")
    assert f": {place or '<document>'}: " in str(e) and words in str(e)


def test_view_error_column_points_into_the_file():
    text = mutate("left_lane.y_min < ego.y < left_lane.y_max", "left_lane.y_min < ego.q < left_lane.y_max")
    with pytest.raises(ChartFileError) as info:
        loads(text, "x.yaml")
    line = text.splitlines()[info.value.line - 1]
    assert line[info.value.col - 1 :].startswith("q < left_lane")
    assert "column 23 of the view" in info.value.message


def test_json_errors():
    with pytest.raises(ChartFileError) as info:
        loads('{"name": "x",', "c.json")
    assert info.value.line == 1 and "invalid JSON" in info.value.message
    with pytest.raises(ChartFileError) as info:
        loads(json.dumps({"name": "x", "entities": {}, "chart": {"node": "A", "view": "ego.x > 0"}}), "c.json")
    assert info.value.place == "chart.view" and "unknown" in info.value.message


def test_unreadable_files(tmp_path):
    with pytest.raises(ChartFileError, match="cannot read"):
        load(tmp_path / "missing.yaml")
    p = tmp_path / "bin.yaml"
    p.write_bytes(b"\xff\xfe\x00")
    with pytest.raises(ChartFileError, match="UTF-8"):
        load(p)


@st.composite
def mutated_documents(draw):
    """Random edits of a valid YAML chart file: delete, duplicate, replace or insert characters or lines."""
    text = BASE
    pieces = ["{", "}", "[", "]", ":", " ", "\n", "-", "'", '"', "true", "null", "1e999", "0", "not", "node", "seq",
              "premise", "view", "x", "&a", "*a", "!!python/object:os.system", "\t", "ego.", "\0", "==", "((", "#"]
    for _ in range(draw(st.integers(1, 4))):
        kind = draw(st.sampled_from(["del", "dup", "ins", "line_del", "line_dup", "swap"]))
        i = draw(st.integers(0, max(len(text) - 1, 0)))
        if kind == "del":
            j = draw(st.integers(i, min(len(text), i + 8)))
            text = text[:i] + text[j:]
        elif kind == "dup":
            j = draw(st.integers(i, min(len(text), i + 8)))
            text = text[:j] + text[i:j] + text[j:]
        elif kind == "ins":
            text = text[:i] + draw(st.sampled_from(pieces) | st.text(max_size=3)) + text[i:]
        else:
            lines = text.split("\n")
            k = draw(st.integers(0, len(lines) - 1))
            if kind == "line_del":
                del lines[k]
            elif kind == "line_dup":
                lines.insert(k, lines[k])
            else:
                m = draw(st.integers(0, len(lines) - 1))
                lines[k], lines[m] = lines[m], lines[k]
            text = "\n".join(lines)
    return text


@settings(max_examples=400, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(mutated_documents())
def test_fuzz_mutations_raise_only_chart_file_errors(text):
    try:
        cf = loads(text, "fuzz.yaml")
    except ChartFileError as e:
        assert str(e).startswith("fuzz.yaml")
        return
    # whatever loads must round-trip
    assert loads(cf.dumps("yaml"), "again.yaml").to_dict() == cf.to_dict()
    assert loads(cf.dumps("json"), "again.json").to_dict() == cf.to_dict()
