"""The B = 1 scalar mirror's fallback counter (``ScenarioCore.fallbacks``, issue 23).

Where the lean path (scenarios.lean, scenarios.single_world, tsc_core.evaluation.letters_one) cannot be exact
on Python floats it hands the work to the batched numpy code; the results stay equal, only slower.
Checked here: on seeded episodes of every shipped scenario (the PettingZoo env: its default
drivers, the agents on seeded random actions in their action box, and every role on its compliant
driver) no stage falls back (``Fallbacks.PATH``: dynamics, sample, register program; drivers on
the env), and margins redone near 0 (``Fallbacks.REFINE``) are rare; a forced fallback (a state
beyond the mirror's range, a driver without a single-world path) is counted, so the test can fail.
"""

from __future__ import annotations

import numpy as np
import pytest

import scenarios
from scenarios.base import ScenarioCore
from scenarios.drivers import single_world_path
from tsc_core.evaluation.letters_one import Fallbacks

SHIPPED = ("zipper_v1", "overtaking_v0", "overtaking_oncoming_v0")


def test_every_shipped_scenario_is_covered():
    assert set(SHIPPED) <= set(scenarios.ids())


@pytest.mark.parametrize("sid", SHIPPED)
def test_no_fallback_on_seeded_env_episodes(sid):
    env = scenarios.make(sid)
    rng = np.random.default_rng(23)
    decisions = 0
    for seed in range(3):
        env.reset(seed=seed)
        while env.agents:
            acts = {}
            for a in env.agents:
                sp = env.action_space(a)
                acts[a] = rng.uniform(sp.low, sp.high).astype(sp.dtype)
            env.step(acts)
            decisions += 1
    fb = env.core.fallbacks
    assert decisions > 100
    assert fb.path() == 0, dict(fb)
    assert sum(fb[k] for k in Fallbacks.REFINE) <= decisions // 100, dict(fb)


@pytest.mark.parametrize("sid", SHIPPED)
def test_no_fallback_with_compliant_drivers(sid):
    sc = scenarios.get(sid)
    core = ScenarioCore(sc, 1, drivers={r: "compliant" for r in sc.agent_roles})
    decisions = 0
    for seed in range(2):
        core.reset(seed=seed)
        while True:
            res = core.step()
            decisions += 1
            if res.terminated[0] or res.truncated[0]:
                break
    fb = core.fallbacks
    assert decisions > 100
    assert fb["dynamics"] == fb["sample"] == fb["program"] == 0, dict(fb)
    # drivers: the overtaking and zipper ones have a single-world path for every branch; the
    # oncoming ego's waits (its IDM stop) on the batched one, so that counts "driver"
    has_path = [single_world_path(d) is not None for d in core.drivers.values()]
    if sid in ("overtaking_v0", "zipper_v1"):
        assert all(has_path) and fb["driver"] == 0, dict(fb)
    else:
        assert fb["driver"] > 0, dict(fb)
    assert sum(fb[k] for k in Fallbacks.REFINE) <= decisions // 100, dict(fb)


def test_a_forced_fallback_is_counted_and_reset():
    core = ScenarioCore(scenarios.get("overtaking_v0"), 1)
    core.reset(seed=0)
    core.step(np.zeros((1, 1, 2)))
    assert core.fallbacks.total() == 0
    core.state.x[0, 1] = 1e200  # a vehicle's x beyond what the mirror takes on floats
    core.step(np.zeros((1, 1, 2)))
    assert core.fallbacks["dynamics"] == 1 and core.fallbacks["sample"] >= 1
    assert core.fallbacks.path() >= 2
    core.fallbacks.reset()
    assert core.fallbacks.total() == 0


def test_a_driver_without_a_single_world_path_is_counted():
    class Batched:  # act_batch only: the core has to call it at B = 1 too
        def act_batch(self, world, role):
            return np.zeros((world.batch_size, 2))

    core = ScenarioCore(scenarios.get("overtaking_v0"), 1, drivers={"other": Batched()})
    core.reset(seed=0)
    for _ in range(5):
        core.step(np.zeros((1, 1, 2)))
    assert core.fallbacks["driver"] == 5


def test_a_batched_core_has_an_empty_counter():
    core = ScenarioCore(scenarios.get("zipper_v1"), 4, drivers={r: "compliant" for r in ("a", "b", "c")})
    core.reset(seed=0)
    core.step()
    assert isinstance(core.fallbacks, Fallbacks) and core.fallbacks.total() == 0
