"""Hostile chart files and traces: every one is refused with a located message (exit 2), quickly,
with bounded memory, or accepted where the issue says so (``1e3``, a BOM). Issue 13.

The generated cases (hypothesis) mutate a good chart file at random: whatever comes out must
load or raise ChartFileError, never anything else.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from tsc_core import ChartFileError, TraceError, load, loads, read_csv
from tsc_core.syntax import inputs as tinputs
from tsc_core.syntax.view_syntax import MAX_VIEW_CHARS, MAX_VIEW_DEPTH
from tscbench.cli import main

ROOT = Path(__file__).resolve().parents[1]
GOOD = textwrap.dedent("""\
    name: g
    entities: {ego: vehicle}
    regions:
      lane: {y_min: -4.0, y_max: 0.0}
    chart:
      seq:
        - {node: slow, view: "ego.v < 10"}
        - {node: far, view: "ego.x > 5", min_duration: 0.1}
""")


def tscbench(*args: str, timeout: float = 30, env: dict | None = None) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "tscbench", *args], cwd=ROOT, capture_output=True, text=True,
                          timeout=timeout, env={**os.environ, **(env or {})})


def write(tmp_path: Path, name: str, text: str) -> str:
    p = tmp_path / name
    p.write_text(text, encoding="utf-8")
    return str(p)


def chart_error(text: str, path: str = "c.yaml") -> ChartFileError:
    with pytest.raises(ChartFileError) as info:
        loads(text, path)
    return info.value


# ----------------------------------------------------------------------------- YAML structure


def billion_laughs(levels: int, width: int = 10) -> str:
    lines = ["regions:", "  lane: {y_min: -4.0, y_max: 0.0}", "junk:", f"  l0: &l0 [{', '.join(['x'] * width)}]"]
    for i in range(1, levels):
        lines.append(f"  l{i}: &l{i} [{', '.join([f'*l{i - 1}'] * width)}]")
    return "name: x\nentities: {ego: vehicle}\nchart: {node: n, view: 'ego.x > 0'}\n" + "\n".join(lines) + "\n"


@pytest.mark.parametrize("levels", [4, 6, 9])
def test_alias_bombs_are_refused_before_expansion(levels):
    text = billion_laughs(levels)
    assert len(text) < 1000
    if 10**levels <= tinputs.MAX_YAML_NODES:  # small enough: the (unknown) key is the problem
        assert "unknown key 'junk'" in str(chart_error(text))
        return
    err = chart_error(text)
    assert "expands to more than" in err.message and err.line is not None


def test_recursive_and_undefined_aliases():
    assert "recursive alias" in str(chart_error("name: &n [*n]\nentities: {}\nchart: {true: {}}\n"))
    err = chart_error("name: x\nentities: {ego: vehicle}\nchart: *nowhere\n")
    assert "alias" in err.message  # libyaml or our check: either names the alias problem


@pytest.mark.parametrize("fmt", ["yaml", "json"])
@pytest.mark.parametrize("depth", [tinputs.MAX_NESTING + 1, 10_000, 200_000])
def test_deep_nesting_is_a_located_error(fmt, depth):
    body = "[" * depth + "]" * depth
    if fmt == "json":
        text = '{"name": "x", "entities": {"ego": "vehicle"},\n "chart": ' + body + "}"
    else:
        text = "name: x\nentities: {ego: vehicle}\nchart: " + body + "\n"
    err = chart_error(text, f"deep.{fmt}")
    assert "nest" in err.message and err.line is not None, err
    assert f"deep.{fmt}:" in str(err)


def test_nesting_within_the_limit_loads():
    inner = {"node": "n", "view": "ego.x > 0"}
    for _ in range(20):  # 20 chart levels = 41 YAML levels
        inner = {"not": inner}
    loads(json.dumps({"name": "x", "entities": {"ego": "vehicle"}, "chart": inner}), "ok.json")


@pytest.mark.parametrize("fmt", ["yaml", "json"])
def test_duplicate_keys_name_both_lines(fmt):
    if fmt == "yaml":
        text = GOOD + "chart: {node: other, view: 'ego.x < 0'}\n"
        first, again = 5, len(GOOD.splitlines()) + 1
    else:
        text = ('{"name": "g",\n "entities": {"ego": "vehicle"},\n "chart": {"node": "n", "view": "ego.x > 0"},\n'
                ' "chart": {"node": "m", "view": "ego.x < 0"}}\n')
        first, again = 3, 4
    err = chart_error(text, f"dup.{fmt}")
    assert f"duplicate key 'chart' (first at line {first}, again at line {again})" in err.message
    assert err.line == again


@pytest.mark.parametrize(
    "text, key",
    [
        ("name: x\nentities: {ego: vehicle, ego: vehicle}\nchart: {true: {}}\n", "ego"),
        ("name: x\nentities: {ego: vehicle}\nchart: {node: n, view: 'ego.x > 0', view: 'ego.x < 0'}\n", "view"),
        ("name: x\nentities: {ego: vehicle}\nchart: {true: {}}\nname: y\n", "name"),
        ('name: x\nentities: {ego: vehicle}\nchart: {true: {}}\n"name": y\n', "name"),  # quoting is no escape
    ],
)
def test_nested_and_quoted_duplicate_keys(text, key):
    assert f"duplicate key {key!r}" in chart_error(text).message


def test_nested_json_duplicates_and_keys_in_strings():
    text = '{"name": "x", "entities": {"ego": "vehicle", "ego": "vehicle"}, "chart": {"true": {}}}'
    assert "duplicate key 'ego'" in chart_error(text, "d.json").message
    # a string value that looks like a key, and the same key in two different objects: fine
    ok = ('{"name": "\\"chart\\": {", "entities": {"ego": "vehicle"}, "regions": {"a": {"y_min": 0, "y_max": 1},'
          ' "b": {"y_min": 0, "y_max": 1}}, "chart": {"node": "n", "view": "ego.x > 0"}}')
    assert loads(ok, "ok.json").name == '"chart": {'


# ----------------------------------------------------------------------------- numbers


@pytest.mark.parametrize("text, value", [("1e3", 1000.0), ("2.5E-1", 0.25), ("-0e0", 0.0), ("1.5e+2", 150.0)])
def test_exponent_numbers_are_numbers(text, value):
    cf = loads(GOOD.replace("min_duration: 0.1", f"min_duration: {text}"), "e.yaml")
    assert cf.chart.parts[1].min_duration == value


@pytest.mark.parametrize("text", ["1.0e+308", "1e308", "1e7", ".inf", "1e999"])
def test_huge_durations_are_clear_errors(text):
    err = chart_error(GOOD.replace("min_duration: 0.1", f"min_duration: {text}"))
    assert err.place == "chart.seq[1].min_duration"
    assert "limit" in err.message or "finite" in err.message


@pytest.mark.parametrize(
    "view, status",
    [("ego.x > 1e308 * 10", 1), ("ego.x > -1e308 * 10", 0), ("ego.x > 1e999", 2), ("ego.x < -1e999 / 1e-300", 2),
     ("ego.x > 1" + "0" * 400, 2)],
)
def test_huge_constants_in_views_are_numbers_or_clear_errors(tmp_path, capsys, view, status):
    cf = write(tmp_path, "c.yaml", f"name: x\nentities: {{ego: vehicle}}\nchart: {{node: n, view: '{view}'}}\n")
    tr = write(tmp_path, "t.csv", "t,ego.x\n0,1\n0.1,2\n")
    assert main(["check", cf, tr]) == status
    err = capsys.readouterr().err
    if status == 2:
        assert "c.yaml:3:" in err and "chart.view" in err and ("finite" in err or "too large" in err), err


# ----------------------------------------------------------------------------- views


def test_long_and_is_parsed_and_checked(tmp_path):
    view = " and ".join(f"ego.x > {-i}" for i in range(7000))
    assert 100_000 < len(view) < MAX_VIEW_CHARS
    cf = write(tmp_path, "big.yaml", f'name: big\nentities: {{ego: vehicle}}\nchart: {{node: n, view: "{view}"}}\n')
    tr = write(tmp_path, "t.csv", "t,ego.x\n0,1\n0.1,2\n")
    assert len(load(cf).views["n"].atoms) == 7000
    assert main(["check", cf, tr]) == 0


def test_view_too_long_or_too_deep_is_located():
    long_view = "ego.x > 0 and " * (MAX_VIEW_CHARS // 14 + 10) + "ego.x > 0"
    err = chart_error(f'name: x\nentities: {{ego: vehicle}}\nchart: {{node: n, view: "{long_view}"}}\n')
    assert err.place == "chart.view" and "limit" in err.message
    for deep in ["(" * 1000 + "ego.x" + ")" * 1000 + " > 0",
                 " + ".join(["ego.x"] * (MAX_VIEW_DEPTH + 5)) + " > 0",
                 "not " * (MAX_VIEW_DEPTH + 5) + "ego.x > 0",
                 "-" * 5000 + "ego.x > 0"]:
        err = chart_error(f'name: x\nentities: {{ego: vehicle}}\nchart: {{node: n, view: "{deep}"}}\n')
        assert err.place == "chart.view" and err.line == 3, err
        assert "nest" in err.message or "syntax" in err.message, err


def test_sum_within_the_depth_limit_is_fine():
    view = " + ".join(["ego.x"] * (MAX_VIEW_DEPTH // 2)) + " > 0"
    loads(f'name: x\nentities: {{ego: vehicle}}\nchart: {{node: n, view: "{view}"}}\n')


# ----------------------------------------------------------------------------- files


def test_special_files_are_refused_without_blocking(tmp_path):
    fifo = tmp_path / "fifo"
    os.mkfifo(fifo)
    good = write(tmp_path, "g.yaml", GOOD)
    tr = write(tmp_path, "t.csv", "t,ego.v,ego.x\n0,1,6\n0.1,1,7\n")
    for args, needle in [
        (["check", str(fifo), tr], "FIFO"),
        (["check", good, str(fifo)], "FIFO"),
        (["check", "/dev/zero", tr], "character device"),
        (["check", good, "/dev/zero"], "character device"),
        (["check", good, str(tmp_path)], "folder"),
        (["draw", str(fifo)], "FIFO"),
        (["draw", "/dev/zero"], "character device"),
    ]:
        proc = tscbench(*args, timeout=20)  # a blocking read would run into the timeout
        assert proc.returncode == 2, (args, proc.stderr)
        assert needle in proc.stderr and "Traceback" not in proc.stderr, proc.stderr


def test_size_limits_are_configurable(tmp_path, monkeypatch):
    good = write(tmp_path, "g.yaml", GOOD)
    tr = write(tmp_path, "t.csv", "t,ego.v,ego.x\n" + "".join(f"{i / 10},1,{6 + i}\n" for i in range(100)))
    monkeypatch.setenv("TSCBENCH_MAX_CHART_BYTES", "100")
    with pytest.raises(ChartFileError, match="more than the limit of 100 .*TSCBENCH_MAX_CHART_BYTES"):
        load(good)
    monkeypatch.setenv("TSCBENCH_MAX_TRACE_BYTES", "200")
    with pytest.raises(TraceError, match="more than the limit of 200"):
        read_csv(tr)
    monkeypatch.delenv("TSCBENCH_MAX_CHART_BYTES")
    monkeypatch.delenv("TSCBENCH_MAX_TRACE_BYTES")
    assert len(read_csv(tr)) == 100
    with pytest.raises(TraceError, match="limit of 50"):
        read_csv(tr, max_bytes=50)


def test_bom_is_accepted_in_traces_and_chart_files(tmp_path):
    good = tmp_path / "g.yaml"
    good.write_text(GOOD, encoding="utf-8-sig")
    tr = tmp_path / "t.csv"
    tr.write_text("t,ego.v,ego.x\n0,1,6\n0.1,1,7\n", encoding="utf-8-sig")
    assert read_csv(tr).signals["ego.x"].tolist() == [6.0, 7.0]
    assert main(["check", str(good), str(tr)]) == 0


def test_check_keeps_good_verdicts_next_to_a_bad_trace(tmp_path, capsys):
    good = write(tmp_path, "g.yaml", GOOD)
    ok = write(tmp_path, "ok.csv", "t,ego.v,ego.x\n0,1,6\n0.1,1,7\n")
    bad = write(tmp_path, "bad.csv", "t,ego.v,ego.x\n0,1,6\n0.1,1,seven\n")
    missing = str(tmp_path / "missing.csv")
    assert main(["check", good, ok, bad, missing, ok]) == 2
    out, err = capsys.readouterr()
    assert out.count("ok.csv") >= 2 and "satisfied" in out
    assert "bad.csv:3: column 'ego.x': 'seven' is not a number" in err and "missing.csv" in err
    assert main(["check", good, bad, ok, "--json"]) == 2
    out, _ = capsys.readouterr()
    assert [json.loads(line)["verdict"] for line in out.splitlines()] == ["satisfied"]


def test_many_columns_are_read_in_linear_time(tmp_path):
    n = 20_000
    header = "t," + ",".join(f"e{i}.x" for i in range(n))
    tr = write(tmp_path, "wide.csv", header + "\n" + "0," + ",".join(["1"] * n) + "\n")
    assert len(read_csv(tr).signals) == n
    assert len(read_csv(tr, {"e5.x"}).signals) == 1


# ----------------------------------------------------------------------------- generated


_MUTATIONS = st.sampled_from([
    lambda s, i: s[:i] + s[i + 1:],                       # delete a character
    lambda s, i: s[:i] + s[i] * 50 + s[i + 1:],           # repeat one
    lambda s, i: s[:i] + "&a [*a, *a]" + s[i:],           # alias noise
    lambda s, i: s[:i] + "[" * 300 + s[i:],               # open brackets
    lambda s, i: s[:i] + "\n" + s[:i],                    # duplicate a prefix (duplicate keys)
    lambda s, i: s[:i] + "\x00" + s[i:],                  # a NUL
    lambda s, i: s[:i] + " !!python/object:os.system " + s[i:],
    lambda s, i: s[:i] + " 1e999 " + s[i:],
])


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.lists(st.tuples(_MUTATIONS, st.integers(0, 10_000)), min_size=1, max_size=4), st.booleans())
def test_mutated_chart_files_load_or_raise_chart_file_error(mutations, as_json):
    text = json.dumps(loads(GOOD).to_dict(), indent=1) if as_json else GOOD
    for mutate, i in mutations:
        text = mutate(text, i % max(1, len(text)))
    try:
        loads(text, "m.json" if as_json else "m.yaml")
    except ChartFileError as exc:
        assert str(exc).startswith("m.")


@pytest.mark.parametrize(
    "content, needle",
    [
        (b"t,ego.x\n0,1\n0.1,\x002\n", "is not a number"),
        (b"t,ego.x\n0," + b"9" * 200_000 + b"\n", "field larger than field limit"),
        (b"t,ego.x\n", "no samples"),
        (b"", "empty"),
        (b"t,ego.x\n0,1\n0.1,\xff\xfe\n", "not a readable CSV file"),
        (b"t,ego.x\n0,1\n0.1\n", "expected 2 fields, found 1"),
        (b"t,ego.x\n0,1\n0,2\n", "strictly increasing"),
        (b"t,ego.x\n0,1\nnan,2\n", "not a finite number"),
        (b"t,t\n0,1\n", "duplicate column"),
        (b"\xef\xbb\xbf\xef\xbb\xbft,ego.x\n0,1\n", "no column 't'"),  # two BOMs: the second is text
    ],
)
def test_hostile_traces_are_located_errors(tmp_path, capsys, content, needle):
    good = write(tmp_path, "g.yaml", "name: x\nentities: {ego: vehicle}\nchart: {node: n, view: 'ego.x > 0'}\n")
    tr = tmp_path / "t.csv"
    tr.write_bytes(content)
    assert main(["check", good, str(tr)]) == 2
    err = capsys.readouterr().err
    assert needle in err and str(tr) in err and "Traceback" not in err, err
