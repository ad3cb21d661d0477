"""The bench apart from training (issue 23): ``bench/`` may use the policies, the shield and the shared
option parsers of ``agents/``, never the training itself; one parser reads ``--param`` for every command.

The import rules are read from the static import graph of scripts/import_cycles.py (lazy imports
count), so a lazy ``from agents.train import ...`` inside a bench function fails here too.
"""

from __future__ import annotations

import importlib.util
import tomllib
from pathlib import Path

import pytest

from agents.run_options import MAX_CELLS, ParamError, param_values, parse_params

ROOT = Path(__file__).resolve().parents[1]
_spec = importlib.util.spec_from_file_location("import_cycles", ROOT / "scripts" / "import_cycles.py")
ic = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(ic)

#: the training proper: what the bench must not reach, directly or through another module
TRAINING = {"agents.train", "agents.train_state", "agents.sac", "agents.torchrl_env"}


def _reach(graph: dict[str, set[str]], start: str) -> set[str]:
    seen, todo = set(), [start]
    while todo:
        for m in graph[todo.pop()] - seen:
            seen.add(m)
            todo.append(m)
    return seen


def test_the_bench_never_reaches_the_training():
    graph = ic.import_graph(ic.module_names())
    bench = [m for m in graph if m == "bench" or m.startswith("bench.")]
    assert {"bench.config", "bench.run", "bench.report.document", "bench.falsify.search"} <= set(bench)
    reached = {m: sorted(_reach(graph, m) & TRAINING) for m in bench}
    assert {m: r for m, r in reached.items() if r} == {}


def test_training_uses_the_bench_only_for_its_reward_check():
    graph = ic.import_graph(ic.module_names())
    edges = {(a, b) for a, bs in graph.items() if a.startswith("agents") for b in bs if b.startswith("bench")}
    assert edges == {("agents.train", "bench.reward_check")}


def test_the_wheel_holds_the_bench():
    conf = tomllib.loads((ROOT / "pyproject.toml").read_text(encoding="utf-8"))
    include = conf["tool"]["setuptools"]["packages"]["find"]["include"]
    assert "bench*" in include and "agents*" in include
    for pkg in ("bench", "bench/report", "bench/falsify"):
        assert (ROOT / pkg / "__init__.py").is_file(), pkg


def test_one_param_parser_one_value_per_name():
    assert param_values(["a=1", "b=2.5", "c=true", "d=x,y", "a=3"]) == {"a": 3, "b": 2.5, "c": True, "d": "x,y"}
    for bad in ("noequals", "=3", " =3"):
        with pytest.raises(ParamError, match=r"--transfer '.*': expected NAME=VALUE"):
            param_values([bad], "--transfer")


def test_one_param_parser_with_sweeps():
    fixed, swept = parse_params(["episode_time=20", "works_x=100,120", "v=0:1:0.5"])
    assert fixed == {"episode_time": 20} and swept == {"works_x": [100, 120], "v": [0.0, 0.5, 1.0]}
    with pytest.raises(ParamError, match="given twice"):
        parse_params(["a=1", "a=2"])
    with pytest.raises(ParamError, match=f"at most {MAX_CELLS:,} cells"):
        parse_params(["a=0:1e6:1"])
