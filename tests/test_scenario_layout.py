"""Each scenario is one package that declares its pieces (issue 23): chart files from a declared
mapping, cached per class (a class registered again under its id with ``replace=True`` gets its own
charts, not the old ones), the stress suite and training mixes in the declaration."""

from __future__ import annotations

import importlib

import pytest

import scenarios
from scenarios import registry
from tsc_core import shipped_chart


@pytest.fixture()
def clean_registry():
    saved = dict(registry.REGISTRY)
    yield registry.REGISTRY
    registry.REGISTRY.clear()
    registry.REGISTRY.update(saved)


def test_a_replaced_class_gets_its_own_charts(clean_registry, tmp_path):
    base = scenarios.get("overtaking_v0")
    text = shipped_chart("overtaking").read_text(encoding="utf-8")
    assert "> 50" in text
    (tmp_path / "closer.yaml").write_text(text.replace("> 50", "> 40"), encoding="utf-8")

    first = type("Mine", (base,), {"id": "mine_v0"})
    scenarios.register(first)
    old = scenarios.make_batched("mine_v0", 1).observation_names("ego")
    assert "margin[(other.x - ego.x) > 50]" in old
    second = type("Mine", (base,), {"id": "mine_v0", "chart_paths": {"overtaking": str(tmp_path / "closer.yaml")}})
    scenarios.register(second, replace=True)
    new = scenarios.make_batched("mine_v0", 1).observation_names("ego")
    assert "margin[(other.x - ego.x) > 40]" in new and "margin[(other.x - ego.x) > 50]" not in new
    assert first.chart_files()["overtaking"].chart != second.chart_files()["overtaking"].chart
    # and the first class, still in use elsewhere, keeps its charts
    assert scenarios.ScenarioCore(first, 1, first.params_cls()).observation_names("ego") == old


def test_chart_files_come_from_the_declared_mapping():
    for sid in scenarios.ids():
        sc = scenarios.get(sid)
        files = sc.chart_files()
        assert set(sc.chart_paths) <= set(files), sid
        assert files is not sc.chart_files() and files == sc.chart_files()  # a copy of one cached load
    z = scenarios.get("zipper_v1")
    assert list(z.chart_files()) == ["zipper_rule", "zipper_script", "zipper_a", "zipper_b", "zipper_c",
                                     "zipper_safe_a", "zipper_safe_c", "zipper_flow_a", "zipper_flow_c",
                                     "zipper_speed_a", "zipper_speed_c", "zipper_resume_a", "zipper_resume_c",
                                     "zipper_pace_a", "zipper_pace_c", "zipper_gap_a", "zipper_gap_c",
                                     "zipper_a_own", "zipper_c_own", "zipper_safe_b", "zipper_gap_b", "zipper_lane_b",
                                     "zipper_pace_b"]
    with pytest.raises(ValueError, match=r"chart_paths\['x'\]"):
        type("Bad", (z,), {"chart_paths": {"x": ""}}).chart_files()


@pytest.mark.parametrize("sid", ["overtaking_v0", "overtaking_oncoming_v0", "zipper_v1"])
def test_each_builtin_scenario_is_one_package(sid):
    sc = scenarios.get(sid)
    pkg = importlib.import_module(sc.__module__)
    assert pkg.__name__ == f"scenarios.{sid.rsplit('_v', 1)[0]}" and pkg.__file__.endswith("__init__.py")
    assert pkg.__doc__.startswith(f"``{sid}``")  # the doc page
    drivers = importlib.import_module(f"{pkg.__name__}.drivers")
    own = {type(d).__module__ for table in sc.drivers.values() for d in table.values()}
    assert drivers.__name__ in own  # its heuristics live in the package
    assert all(m.startswith(("scenarios.overtaking", "scenarios.zipper")) for m in own), own
    for name, spec in sc.stress_behaviours.items():  # declared by spec; each resolves to a class of the package
        mod, _, cls = spec.partition(":")
        assert mod.startswith(pkg.__name__ + ".") and isinstance(getattr(importlib.import_module(mod), cls), type), name
    for role, names in sc.training_mixes.items():
        assert all(n in sc.drivers[role] for n in names)
