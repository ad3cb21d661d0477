"""Scenario registration: declarations, register(), the tscbench.scenarios entry points, broken plugins.

The plugin under test is examples/scenario_plugin, pip-installed (no deps, no index) into a temp
folder that only these tests put on the path; fake distributions for the broken cases are written
by hand (a ``*.dist-info`` folder with an ``entry_points.txt``).
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import scenarios
from scenarios import registry
from scenarios.drivers import DRIVERS, lookup

ROOT = Path(__file__).resolve().parents[1]
PLUGIN_ID = "example_road_v0"


@pytest.fixture()
def clean_registry():
    saved = dict(registry.REGISTRY)
    yield registry.REGISTRY
    registry.REGISTRY.clear()
    registry.REGISTRY.update(saved)
    for name in [m for m in sys.modules if m.startswith(("tscbench_example_road", "broken_plugin_mod"))]:
        del sys.modules[name]


@pytest.fixture(scope="module")
def plugin_site(tmp_path_factory) -> Path:
    """examples/scenario_plugin installed with pip into a temp folder (built from a copy)."""
    import shutil

    src = tmp_path_factory.mktemp("src") / "scenario_plugin"
    shutil.copytree(ROOT / "examples" / "scenario_plugin", src)
    site = tmp_path_factory.mktemp("site")
    subprocess.run(
        [sys.executable, "-m", "pip", "install", "-q", "--no-deps", "--no-build-isolation", "--no-index",
         "--target", str(site), str(src)],
        check=True, capture_output=True, text=True,
    )
    assert (site / "tscbench_example_road" / "example_road.yaml").exists()
    return site


def fake_dist(site: Path, name: str, entry: str) -> None:
    info = site / f"{name}-0.1.dist-info"
    info.mkdir(parents=True)
    (info / "METADATA").write_text(f"Metadata-Version: 2.1\nName: {name}\nVersion: 0.1\n")
    (info / "entry_points.txt").write_text(f"[tscbench.scenarios]\n{entry}\n")


def test_builtin_declarations():
    for sid in ("overtaking_v0", "overtaking_oncoming_v0", "zipper_v1"):
        cls = scenarios.get(sid)
        registry.check_declaration(cls)
        assert "compliant" in cls.drivers[cls.role_under_test]
        assert len(cls.drivers[cls.role_under_test]) >= 2  # a violator too
        files = cls.chart_files()
        assert set(cls.rule_charts) <= set(files)
        assert {c for cs in cls.reward_charts.values() for c in cs} <= set(files)
    assert scenarios.get("zipper_v1").role_under_test == "b"
    assert scenarios.get("overtaking_oncoming_v0").role_under_test == "ego"


def test_drivers_table_reads_the_declarations():
    assert DRIVERS["zipper_v1"]["b"]["late"] is scenarios.get("zipper_v1").drivers["b"]["late"]
    assert set(DRIVERS) >= {"overtaking_v0", "overtaking_oncoming_v0", "zipper_v1"}
    assert DRIVERS.get("nope_v0", {}) == {}
    assert lookup(scenarios.get("overtaking_v0"), "ego", "never_rejoins") is lookup("overtaking_v0", "ego", "never_rejoins")
    with pytest.raises(ValueError, match="known: compliant, impatient, never_rejoins"):
        lookup("overtaking_oncoming_v0", "ego", "reckless")
    with pytest.raises(ValueError, match="unknown scenario 'nope_v0'"):
        lookup("nope_v0", "ego", "compliant")


def test_bench_role_under_test_comes_from_the_declaration(clean_registry):
    from bench.config import BenchConfig, scenario_role

    assert scenario_role(BenchConfig("overtaking_oncoming_v0", "builtin:compliant"))[1] == "ego"
    assert scenario_role(BenchConfig("zipper_v1", "builtin:compliant"))[1] == "b"

    class Swapped(scenarios.get("zipper_v1")):
        id = "zipper_swapped_v0"
        role_under_test = "c"

    scenarios.register(Swapped)
    assert scenario_role(BenchConfig("zipper_swapped_v0", "builtin:compliant"))[1] == "c"


def test_register_checks_the_declaration(clean_registry):
    base = scenarios.get("overtaking_v0")

    def variant(**attrs):
        return type("Variant", (base,), {"id": "variant_v0", **attrs})

    scenarios.register(variant())
    assert scenarios.get("variant_v0").id == "variant_v0"
    with pytest.raises(ValueError, match="already registered"):
        scenarios.register(variant())
    scenarios.register(variant(), replace=True)
    for attrs, match in [
        ({"id": "Bad Id"}, "must look like 'name_v0'"),
        ({"id": "noversion"}, "must look like"),
        ({"role_under_test": "pedestrian"}, "role_under_test must be one of its roles"),
        ({"role_under_test": None}, "role_under_test"),
        ({"default_drivers": {"other": "sleepy"}}, "default driver 'sleepy'"),
        ({"drivers": {"ego": {"compliant": object()}}}, "no act_batch"),
        ({"drivers": {"truck": {}}}, "unknown role 'truck'"),
        ({"rule_charts": ()}, "rule_charts"),
        ({"roles": ("ego", "ego")}, "repeat"),
        ({"agent_roles": ("pilot",)}, "agent_roles"),
        ({"chart_paths": {}}, "no chart files: declare chart_paths"),
        ({"chart_paths": {"overtaking": 3}}, "chart_paths must map"),
        ({"chart_paths": {"fig1": "overtaking"}}, r"rule/reward chart\(s\) overtaking not in chart_paths \(fig1\)"),
        ({"training_mixes": {"ego": ("wide",)}}, r"training_mixes\['ego'\]"),
        ({"training_mixes": {"ego": "compliant"}}, "must be a tuple"),
        ({"stress_behaviours": {"brake": "not a spec"}}, "package.module:Class"),
        ({"stress_behaviours": {"Brake Hard": "pkg.mod:Brake"}}, r"stress_behaviours\['Brake Hard'\]"),
    ]:
        with pytest.raises(ValueError, match=match):
            scenarios.register(variant(**{"id": "variant2_v0", **attrs}))
    with pytest.raises(TypeError, match="not a subclass"):
        scenarios.register(dict)
    assert "variant2_v0" not in scenarios.REGISTRY


def test_registered_scenario_runs_everywhere(clean_registry):
    """A scenario registered at run time is found by make, make_batched, the drivers and ids()."""

    class Faster(scenarios.get("overtaking_v0")):
        id = "overtaking_fast_v0"

    scenarios.register(Faster)
    assert "overtaking_fast_v0" in scenarios.ids()
    env = scenarios.make("overtaking_fast_v0", controllers={"other": "compliant"})
    obs, _ = env.reset(seed=1)
    assert env.possible_agents == ["ego"]
    core = scenarios.make_batched("overtaking_fast_v0", 2, drivers={"ego": "never_rejoins"})
    core.reset(seed=0)
    core.step()


def test_plugin_entry_point_is_loaded_lazily(clean_registry, plugin_site, monkeypatch):
    monkeypatch.syspath_prepend(str(plugin_site))
    assert PLUGIN_ID in scenarios.ids()
    assert PLUGIN_ID not in scenarios.REGISTRY and "tscbench_example_road" not in sys.modules  # listed, not loaded
    cls = scenarios.get(PLUGIN_ID)
    assert cls.__module__ == "tscbench_example_road" and scenarios.REGISTRY[PLUGIN_ID] is cls
    env = scenarios.make(PLUGIN_ID)
    obs, _ = env.reset(seed=0)
    for _ in range(20):
        obs, rew, term, trunc, infos = env.step({"car": np.zeros(2, dtype=np.float32)})
    assert "example_road" in infos["car"]["tsc"] or any("example_road" in k for k in infos["car"]["tsc"])
    assert DRIVERS[PLUGIN_ID]["car"]["drifts"] is cls.drivers["car"]["drifts"]


def _tscbench(args, site: Path, cwd: Path) -> subprocess.CompletedProcess:
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(site), str(ROOT)])}
    return subprocess.run([sys.executable, "-m", "tscbench", *args], cwd=cwd, env=env, capture_output=True,
                          text=True, timeout=300)


def test_tscbench_run_finds_an_installed_plugin(plugin_site, tmp_path):
    ok = _tscbench(["run", PLUGIN_ID, "--controller", "builtin:compliant", "--episodes", "2", "--quiet",
                    "--out", str(tmp_path / "ok")], plugin_site, tmp_path)
    assert ok.returncode == 0, ok.stderr
    assert (tmp_path / "ok" / "report.json").exists()
    bad = _tscbench(["run", PLUGIN_ID, "--controller", "builtin:drifts", "--episodes", "2", "--quiet",
                     "--out", str(tmp_path / "bad")], plugin_site, tmp_path)
    assert bad.returncode == 1, bad.stderr  # its rule chart judged the violator


@pytest.mark.parametrize(
    "entry, match",
    [
        ("broken_v0 = broken_plugin_mod_missing:Thing", r"failed to load: .*broken 0\.1.*ModuleNotFoundError"),
        ("broken_v0 = scenarios.base:Params", r"is not a valid scenario: .*not a subclass of scenarios\.Scenario"),
        ("broken_v0 = scenarios.overtaking:OvertakingScenario", r"declares id 'overtaking_v0'.*must be the id"),
    ],
)
def test_broken_plugins_are_reported_clearly(clean_registry, tmp_path, monkeypatch, entry, match):
    fake_dist(tmp_path, "broken", entry)
    monkeypatch.syspath_prepend(str(tmp_path))
    assert "broken_v0" in scenarios.ids()
    with pytest.raises(scenarios.ScenarioPluginError, match=match):
        scenarios.get("broken_v0")
    assert scenarios.get("zipper_v1")  # the others are unaffected
    assert "broken_v0" not in scenarios.REGISTRY


def test_broken_plugin_on_the_command_line_is_a_usage_error(tmp_path):
    fake_dist(tmp_path / "site", "broken", "broken_v0 = broken_plugin_mod_missing:Thing")
    res = _tscbench(["run", "broken_v0", "--controller", "builtin:compliant", "--episodes", "1", "--quiet",
                     "--out", str(tmp_path / "out")], tmp_path / "site", tmp_path)
    assert res.returncode == 2
    assert "scenario plugin 'broken_v0' failed to load" in res.stderr and "No module named" in res.stderr
    unknown = _tscbench(["run", "nope_v0", "--controller", "builtin:compliant", "--quiet"], tmp_path / "site", tmp_path)
    assert unknown.returncode == 2 and "unknown scenario 'nope_v0'" in unknown.stderr and "broken_v0" in unknown.stderr


def test_retired_zipper_v0_is_refused_with_the_new_id():
    import scenarios
    from scenarios.registry import UnknownScenario

    with pytest.raises(UnknownScenario, match=r"'zipper_v0' is retired: it is zipper_v1"):
        scenarios.get("zipper_v0")
    assert "zipper_v0" not in scenarios.registry.ids()


def test_retired_id_on_the_command_line_is_a_usage_error(capsys):
    from tscbench.cli import main

    assert main(["params", "zipper_v0"]) == 2
    assert "zipper_v1" in capsys.readouterr().err


def test_a_retired_checkpoint_names_its_successor(tmp_path, capsys):
    import json
    import shutil

    from tscbench.cli import main

    src = Path(__file__).resolve().parent.parent / "agents" / "checkpoints" / "zipper_v1"
    for r in ("a", "c"):
        shutil.copytree(src / r, tmp_path / r)
        meta = json.loads((tmp_path / r / "meta.json").read_text())
        meta["scenario"] = "zipper_v0"
        (tmp_path / r / "meta.json").write_text(json.dumps(meta))
    assert main(["run", "zipper_v1", "--controller", "compliant", "--agents", str(tmp_path), "--episodes", "1",
                 "--out", str(tmp_path / "out"), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert "checkpoint is for zipper_v0" in err and "it is zipper_v1 since stop 32" in err
