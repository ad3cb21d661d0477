"""``ScenarioCore.drive_ahead`` (scenarios.single_world): the traffic's actions asked for before the
step, while the bench waits for an ``exec:`` program, give the step's own actions bit for bit, and
a reset or a changed state makes the step ask the drivers again."""

from __future__ import annotations

import numpy as np

from bench.config import BenchConfig
from bench.plan import build_core, plan_run


def _core(agents):
    plan, built = plan_run(BenchConfig(scenario="zipper_v1", controller="builtin:compliant", episodes=1, agents=agents))
    built.close()
    return build_core(plan)


def _episode(core, ahead: bool, seed: int, steps: int) -> list:
    core.reset(seed=seed)
    rng = np.random.default_rng(seed)
    rows = []
    for _ in range(steps):
        if ahead:
            core.drive_ahead()
        action = np.array([[[rng.uniform(-6, 3), rng.uniform(-0.2, 0.2)]]])
        end = core.step_world(action)
        rows.append((core._buf[0].tobytes(), core._act.tobytes(), end))
        if any(end):
            break
    return rows


def test_actions_asked_ahead_are_the_steps_own():
    for agents in (None, "builtin"):  # the shipped checkpoints with their shield; the scripted drivers
        plain, early = _core(agents), _core(agents)
        for seed in (0, 7):
            assert _episode(early, True, seed, 300) == _episode(plain, False, seed, 300)


def test_a_reset_or_another_state_forgets_them():
    core = _core("builtin")
    core.reset(seed=1)
    core.drive_ahead()
    assert core._ahead is not None
    core.reset(seed=2)
    assert core._ahead is None
    ref = _core("builtin")
    ref.reset(seed=2)
    core.drive_ahead()
    core._ahead = (core._ahead[0], [(9.0, 9.0)] * len(core._ahead[1]))  # answers of another state ...
    core._ahead[0][0][0] += 1.0  # ... (its state list differs): not used
    a = np.zeros((1, 1, 2))
    core.step_world(a)
    ref.step_world(a)
    assert core._act.tobytes() == ref._act.tobytes() and core._buf.tobytes() == ref._buf.tobytes()


def test_the_step_takes_them_on_the_same_state():
    core = _core(None)
    core.reset(seed=3)
    core.drive_ahead()
    assert len(core._ahead[1]) == len(core._driver_one) == 2  # both checkpoint drivers answered on floats
    core._ahead = (core._ahead[0], [(1.25, 0.0), (-2.5, 0.0)])
    core.step_world(np.zeros((1, 1, 2)))
    assert sorted(core._act[0, :, 0].tolist()) == [-2.5, 0.0, 1.25]
