"""The scenario engine's layout: what each import loads, and the old import names after the split."""

from __future__ import annotations

import ast
import subprocess
import sys

import pytest

_PROBE = "import sys, {mod}; print(sorted(m for m in ('pettingzoo', 'gymnasium', 'torch', 'scenarios', 'agents') if m in sys.modules))"


@pytest.mark.parametrize(
    ("mod", "allowed"),
    [
        ("scenarios.sim", {"scenarios"}),
        ("scenarios.base", {"scenarios"}),
        ("scenarios", {"scenarios"}),
        ("tsc_core.evaluation.letters", set()),
        ("tsc_core.semantics.bank", set()),
        ("scenarios.parallel_env", {"scenarios", "pettingzoo", "gymnasium"}),
    ],
)
def test_import_loads_only_its_layer(mod, allowed):
    out = subprocess.run([sys.executable, "-c", _PROBE.format(mod=mod)], capture_output=True, text=True, check=True)
    loaded = set(ast.literal_eval(out.stdout))
    assert loaded <= allowed, f"import {mod} loaded {sorted(loaded - allowed)}"
    if mod == "scenarios.parallel_env":
        assert "pettingzoo" in loaded  # the probe can see a heavy import


def test_old_import_names_resolve():
    import scenarios
    import scenarios.base as base
    from scenarios.parallel_env import TscParallelEnv
    from tsc_core.semantics.bank import MonitorBank

    assert scenarios.TscParallelEnv is TscParallelEnv
    assert not hasattr(base, "TscParallelEnv")  # the env imports the core, the core not the env (no circle)
    assert base.MonitorBank is MonitorBank  # (the letters' old private aliases are gone: issue 23, no shims)
    assert base.Params is scenarios.Params and base.Scenario is scenarios.Scenario
    with pytest.raises(AttributeError):
        base.NoSuchName  # noqa: B018


def test_env_reads_the_core_through_accessors():
    import scenarios

    env = scenarios.make("zipper_v1")
    env.reset(seed=3)
    for _ in range(7):
        obs, rew, term, trunc, infos = env.step({a: [0.5, 0.0] for a in env.agents})
    core = env.core
    for r in env.possible_agents:
        rows = core.term_rows(r)
        names = core.term_names(r)
        assert rows.stop - rows.start == len(names)
        for name, value in zip(names, core.term_values[rows, 0]):
            assert infos[r]["tsc"][f"reward/{name}"] == value
        assert rew[r] == core.reward_values[core.role_index[r], 0]
        i = core.role_index[r]
        assert infos[r]["tsc"]["collision"] == int(core.flags[0, 0, i])
