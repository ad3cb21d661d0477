"""``--lockstep K`` (bench.lockstep): K episodes in one batched core give the records of K
sequential episodes bit for bit (report.json apart from times): builtin, in-process Python and
exec controllers, scripted and checkpoint traffic (with its shield), episodes that end early
(a collision, a crash, a timeout, an exception) and cells of different lengths."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np
import pytest
from report_compare import without_times

from bench.config import BenchConfig, BenchError
from bench.run import run_bench

ROOT = Path(__file__).resolve().parents[1]
FAULTY = ROOT / "examples" / "faulty_controllers.py"
SHORT = {"episode_time": 3.0}

PY_CONTROLLER = """
class Jerky:
    def reset(self, info):
        self.episode, self.n = info["episode"], 0

    def act(self, observation, info):
        self.n += 1
        if self.episode == 1 and self.n == 20:
            raise RuntimeError("episode 1 fails at its 20th step")
        v = info["state"]["b"]["v"]
        return [3.0 if (self.n + self.episode) % 9 < 4 else -2.0, 0.02 * (v - 10.0) * (self.episode % 2)]
"""




def report(tmp_path: Path, name: str, lockstep: int, controller: str, episodes: int = 4, sweep=None, **kw) -> dict:
    cfg = BenchConfig(scenario=kw.pop("scenario", "zipper_v1"), controller=controller, episodes=episodes, seed=11,
                      params=kw.pop("params", SHORT), agents=kw.pop("agents", "builtin"), lockstep=lockstep, **kw)
    out = tmp_path / name
    run_bench(cfg, out, quiet=True, sweep=sweep, plots="none")
    return json.loads((out / "report.json").read_text())


def same(tmp_path: Path, controller: str, ks=(1, 3), **kw) -> dict:
    docs = [report(tmp_path, f"k{k}", k, controller, **kw) for k in ks]
    first = without_times(docs[0])
    for k, doc in zip(ks[1:], docs[1:]):
        assert without_times(doc) == first, f"--lockstep {k} differs from --lockstep {ks[0]}"
    return docs[0]


def test_builtin_controller_and_scripted_traffic(tmp_path):
    doc = same(tmp_path, "builtin:cut_in", ks=(1, 3), episodes=5)
    assert [e["episode"] for e in doc["episodes"]] == list(range(5))


def test_python_controller_exception_ends_its_episode_and_the_others_go_on(tmp_path):
    path = tmp_path / "jerky.py"
    path.write_text(PY_CONTROLLER)
    doc = same(tmp_path, f"{path}:Jerky", ks=(1, 3), episodes=4)
    reasons = [e["terminated_reason"] for e in doc["episodes"]]
    assert reasons[1] == "fault" and reasons.count("fault") == 1, reasons
    samples = [e["samples"] for e in doc["episodes"]]
    assert samples[1] == 20 and len(set(samples)) == 3, samples  # a fault, a collision, the time limit


@pytest.mark.parametrize("mode", ["crash", "hang"])
def test_exec_controller_crash_or_timeout_is_recorded_and_the_others_go_on(tmp_path, mode):
    # generous timeouts: on a loaded machine a late answer of a sound step would be a timeout in one run only
    timeout = 5.0 if mode == "crash" else 1.0
    doc = same(tmp_path, f"exec:{sys.executable} {FAULTY} {mode}", ks=(1, 3), episodes=3, step_timeout=timeout)
    first, *rest = doc["episodes"]
    assert first["terminated_reason"] == "fault" and first["faults"][0]["kind"] == ("crash" if mode == "crash" else "timeout")
    assert all(e["faults"] == [] and e["terminated_reason"] != "fault" for e in rest)


def test_checkpoint_traffic_with_its_shield(tmp_path):
    # the shipped A and C (numpy forward pass, declared RSS shield): the batched forward pass is stacked per row
    same(tmp_path, "builtin:compliant", ks=(1, 4), episodes=4, agents=None)


def test_bundled_exec_controller_with_checkpoint_traffic(tmp_path):
    # issue 24's target case: the bundled exec program, the shipped A and C with their shield; K = 1 is the
    # single-world path (write-ahead, the scalar reward terms), K > 1 the batched core; 8 s episodes
    example = ROOT / "examples" / "zipper_b_controller.py"
    same(tmp_path, f"exec:{sys.executable} {example}", ks=(1, 3), episodes=3, agents=None,
         params={"episode_time": 8.0})


def test_sweep_cells_of_different_lengths(tmp_path):
    doc = same(tmp_path, "builtin:compliant", ks=(1, 2), episodes=3, params={}, sweep={"episode_time": [2.0, 3.0]})
    assert len(doc["episodes"]) == 6


def test_stacked_forward_pass_equals_single_rows():
    from agents.policy import NumpyPolicy
    from bench.lockstep import stacked_act

    pol = NumpyPolicy.load(ROOT / "agents" / "checkpoints" / "zipper_v1" / "a")
    rng = np.random.default_rng(0)
    obs = (rng.normal(size=(7, len(pol.meta.observation_names))) * 20).astype(np.float32)
    rows = np.array([pol.act(obs[b:b + 1])[0] for b in range(7)])
    assert np.array_equal(stacked_act(pol, obs), rows)
    assert np.array_equal(rows, np.array([pol.act_one(obs[b:b + 1]) for b in range(7)]))


def test_lockstep_out_of_range_is_a_usage_error(tmp_path):
    with pytest.raises(BenchError, match="--lockstep"):
        report(tmp_path, "bad", 0, "builtin:compliant")


def test_falsify_batches_in_lockstep_give_the_same_search_on_one_core(tmp_path, monkeypatch):
    # batches of 4, 4 and 1 points: --lockstep 3 runs groups of 3 and 1 and the last single point on
    # the one core it builds 3 worlds wide (its surplus worlds idle); every run builds one core (issue 23)
    import scenarios.base
    from tscbench.cli import main

    widths: list[int] = []
    real = scenarios.base.ScenarioCore.__init__

    def init(self, *a, **kw):
        real(self, *a, **kw)
        widths.append(self.batch_size)

    monkeypatch.setattr(scenarios.base.ScenarioCore, "__init__", init)
    docs, cores = [], []
    for k in (1, 3, 4):
        out = tmp_path / f"f{k}"
        widths.clear()
        main(["falsify", "zipper_v1", "--controller", "builtin:cut_in", "--agents", "builtin", "--param", "episode_time=3",
              "--budget", "9", "--popsize", "4", "--seed", "2", "--lockstep", str(k), "--out", str(out), "--quiet"])
        cores.append(list(widths))
        docs.append(without_times(json.loads((out / "falsify.json").read_text())))
    assert cores == [[1], [3], [4]]  # one core per process, min(K, batch) worlds wide
    assert docs[0]["evaluations"] == 9 and docs[0] == docs[1] == docs[2]
