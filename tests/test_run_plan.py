"""A bench run is resolved once (issue 23): one scenario core per process, the reward spec resolved
once and the parameters validated once, in the process that plans the run; a worker builds from
the plan (a pickled :class:`bench.plan.RunPlan`) and validates nothing again; no dry-run runner.

The counts are those of ``scripts/count_run_resolution.py``: constructions of
:class:`scenarios.base.ScenarioCore`, calls of :func:`bench.reward.reward_of` and of
``Params.from_kwargs``."""

from __future__ import annotations

import pickle
from collections import Counter

import pytest

import bench.pool
import bench.reward
import scenarios.base
from bench.config import BenchConfig, BenchError
from bench.plan import RunPlan, lockstep_width, plan_run
from bench.run import EpisodeRunner, run_bench
from scenarios.declaration import Params

SHORT = {"episode_time": 4.0}


@pytest.fixture
def counts(monkeypatch):
    n: Counter = Counter()
    real_init, real_reward, real_params = scenarios.base.ScenarioCore.__init__, bench.reward.reward_of, Params.from_kwargs.__func__

    def init(self, *a, **kw):
        n["cores"] += 1
        real_init(self, *a, **kw)

    def reward_of(*a, **kw):
        n["reward_resolutions"] += 1
        return real_reward(*a, **kw)

    def from_kwargs(cls, **kw):
        n["param_validations"] += 1
        return real_params(cls, **kw)

    monkeypatch.setattr(scenarios.base.ScenarioCore, "__init__", init)
    monkeypatch.setattr(bench.reward, "reward_of", reward_of)
    monkeypatch.setattr(Params, "from_kwargs", classmethod(from_kwargs))
    return n


def _cfg(**kw) -> BenchConfig:
    return BenchConfig(**{"scenario": "zipper_v1", "controller": "compliant", "agents": "builtin", "episodes": 2,
                          "params": SHORT, **kw})


def test_one_process_run_builds_one_core_and_resolves_once(tmp_path, counts):
    status, _ = run_bench(_cfg(), tmp_path / "out", quiet=True, plots="none")
    assert status in (0, 1)  # (4 s episodes: the merge may not have happened yet)
    assert dict(counts) == {"cores": 1, "reward_resolutions": 1, "param_validations": 1}


def test_workers_get_the_plan_and_build_one_core_each_without_a_dry_run(tmp_path, counts, monkeypatch):
    worker_counts = []

    def run_pool(factory, plan, ks, finished, workers):  # a worker, in this process: the plan crosses pickle
        assert isinstance(plan, RunPlan) and workers == 2
        main = dict(counts)
        counts.clear()
        runner = factory(pickle.loads(pickle.dumps(plan)))
        try:
            for k in ks:
                finished(runner.run(k))
        finally:
            runner.close()
        worker_counts.append(dict(counts))
        counts.clear()
        counts.update(main)

    monkeypatch.setattr(bench.pool, "run_pool", run_pool)
    status, _ = run_bench(_cfg(workers=2), tmp_path / "out", quiet=True, plots="none")
    assert status in (0, 1)  # (4 s episodes: the merge may not have happened yet)
    assert dict(counts) == {"cores": 1, "reward_resolutions": 1, "param_validations": 1}  # the main process: no dry run
    assert worker_counts == [{"cores": 1}]  # nothing resolved or validated again


def test_a_sweep_validates_every_cell_once_and_builds_a_core_per_cell(tmp_path, counts):
    status, _ = run_bench(_cfg(episodes=1), tmp_path / "out", quiet=True, plots="none",
                          sweep={"collision_penalty": [1.0, 2.0, 3.0]})
    assert status in (0, 1)  # (4 s episodes: the merge may not have happened yet)
    assert dict(counts) == {"cores": 3, "reward_resolutions": 1, "param_validations": 3}


def test_checkpoint_traffic_builds_one_core_too(tmp_path, counts):
    """The shipped checkpoints' reward specs are read without a probe core (stop 33: it was a second)."""
    status, _ = run_bench(_cfg(agents=None, episodes=1), tmp_path / "out", quiet=True, plots="none")
    assert status in (0, 1)
    assert counts["cores"] == 1 and counts["reward_resolutions"] == 1


def test_lockstep_runs_on_the_core_planning_built(tmp_path, counts):
    status, _ = run_bench(_cfg(episodes=3, lockstep=2), tmp_path / "out", quiet=True, plots="none")
    assert status in (0, 1)  # (4 s episodes: the merge may not have happened yet)
    assert dict(counts) == {"cores": 1, "reward_resolutions": 1, "param_validations": 1}


def test_a_lockstep_plan_is_as_wide_as_its_episodes_at_once():
    assert [lockstep_width(_cfg(episodes=n, lockstep=4)) for n in (1, 2, 9)] == [1, 2, 4]
    assert lockstep_width(_cfg(episodes=9, lockstep=4, workers=2)) == 1
    plan, built = plan_run(_cfg(episodes=3, lockstep=2), width=2)
    assert plan.width == 2 and built.core.batch_size == 2
    runner = EpisodeRunner(plan, *built.take())  # (a one-at-a-time runner refuses a wide core)
    try:
        with pytest.raises(ValueError, match="2 worlds"):
            runner.run(0)
    finally:
        runner.close()


def test_a_bad_cell_is_refused_before_any_core_naming_the_cell(tmp_path, counts):
    with pytest.raises(BenchError, match=r"--param cell 1 \("):
        run_bench(_cfg(), tmp_path / "out", quiet=True, sweep={"collision_penalty": [1.0, -2.0]})
    assert counts["cores"] == 0


def test_the_plan_pickles_by_scenario_id_and_holds_the_resolved_pieces():
    plan, built = plan_run(_cfg(reward_spec="delta"), {"collision_penalty": [1.0, 2.0]})
    built.close()
    assert [c.params.collision_penalty for c in plan.cells] == [1.0, 2.0]
    assert plan.controller.form == "builtin" and plan.reward.given == "delta"
    assert plan.reward_meta["given"] == "delta" and set(plan.described) == {"a", "c"}
    state = plan.__getstate__()
    assert state["sc"] == "zipper_v1"
    again = pickle.loads(pickle.dumps(plan.cell(1)))
    assert again.sc is plan.sc and again.cfg.cell == 1 and again.params == plan.cells[1].params
    with pytest.raises(ValueError, match="one cell"):
        EpisodeRunner(plan)
