"""``tscbench train --keep``: which evaluated policy a run keeps, and the phantom stops that
``--keep traffic`` counts (issue 21, stop 37)."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import scenarios
from agents.evaluate import evaluate, traffic_metrics
from scenarios.blame import scenario_geometry
from scenarios.safety import phantom_stops

ROOT = Path(__file__).resolve().parents[1]


def _stand(obs: np.ndarray) -> np.ndarray:
    return np.tile([-6.0, 0.0], (len(obs), 1))


def _drive(obs: np.ndarray) -> np.ndarray:
    return np.tile([0.5, 0.0], (len(obs), 1))


def _reference_stops(policies: dict, params: dict, n: int, seed: int) -> list[int]:
    """Phantom stops per world from a trace recorded by a plain loop over the core (as the bench's
    judge reads a trajectory), one sample per decision."""
    sc = scenarios.get("zipper_v1")
    roles = tuple(policies)
    core = scenarios.ScenarioCore(sc, n, sc.params_cls.from_kwargs(**params), drivers={}, external=roles)
    core.reset(seed=seed)
    fields = ("x", "y", "heading", "v", "length", "width")
    rec = [{f: np.array(getattr(core.state, f)) for f in fields}]
    times = [np.array(core.t)]
    alive, end, k = np.ones(n, bool), np.zeros(n, int), 0
    while alive.any():
        res = core.step(np.stack([policies[r](core.obs[r]) for r in roles], axis=1))
        k += 1
        rec.append({f: np.array(getattr(core.state, f)) for f in fields})
        times.append(np.array(core.t))
        ended = alive & (res.terminated | res.truncated)
        end[ended] = k
        alive &= ~ended
    lanes, blocked = scenario_geometry(core.regions, sc.blocked_regions, sc.lanes)
    out = []
    for b in range(n):
        m = end[b] + 1
        states = {r: {f: np.array([rec[i][f][b, j] for i in range(m)]) for f in fields} for j, r in enumerate(core.roles)}
        out.append(len(phantom_stops(states, np.array([times[i][b] for i in range(m)]), ["a", "c"], lanes, blocked)))
    return out


@pytest.mark.parametrize("c_policy", [_stand, _drive])
def test_evaluate_counts_the_phantom_stops_of_the_bench_rule(c_policy):
    """evaluate(phantom_roles=...) gives per world the stops that scenarios.safety.phantom_stops finds
    on the trace of a plain loop: a c that stands from the start on a free way stops (at least once
    in some world), one that drives does not, and b standing in the way is not a phantom stop."""
    params = {"episode_time": 12.0}
    pols = {"a": _drive, "b": _stand, "c": c_policy}
    res = evaluate("zipper_v1", pols, {}, params, 12, seed=40, phantom_roles=("a", "c"))
    ref = _reference_stops(pols, params, 12, 40)
    assert res.phantom_stops.tolist() == ref
    assert (sum(ref) > 0) == (c_policy is _stand)
    summary = res.summary(())
    assert summary["phantom_stops"] == sum(ref) and summary["phantom_stop_worlds"] == sum(x > 0 for x in ref)
    m = traffic_metrics(res, {"success_rate": 0.5, "episodes": 12})
    failed = res.collision | res.offroad | res.blocked
    assert not (res.caused & ~failed).any() and m["traffic/failed_worlds"] == failed.sum()
    assert m["traffic/missed_successes"] == 6 and m["traffic_score"] == -(sum(ref) + res.caused.sum() + 6)
    assert "phantom_stops" not in evaluate("zipper_v1", pols, {}, params, 2, seed=40).summary(())
    with pytest.raises(ValueError, match="phantom_roles"):
        traffic_metrics(evaluate("zipper_v1", pols, {}, params, 2, seed=40), {"success_rate": 0.5, "episodes": 2})


def _train(tmp_path, keep: str):
    out = tmp_path / keep
    proc = subprocess.run([sys.executable, "-m", "tscbench", "train", "zipper_v1", "--role", "a", "--role", "c", "--driver", "b=mix:compliant+wide_blocks",
               "--eval-driver", "b=compliant", "--steps", "3840", "--eval-every", "1280", "--eval-episodes", "6",
               "--final-episodes", "4", "--lateral", "lane", "--reward", "progress", "--param", "spawn_blocking=0.5",
               "--param", "episode_time=12", "--keep", keep, "--reward-check", "off", "--out", str(out),
               "--seed", "3", "--num-envs", "4", "--updates-per-batch", "4",
               *(["--probe-episodes", "4"] if keep == "traffic+probe" else [])],
                          cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr[-2000:]
    return json.loads((out / "eval.json").read_text()), out


@pytest.mark.parametrize("keep", ["traffic", "traffic+probe", "last"])
def test_train_keeps_the_policy_its_rule_names(tmp_path, keep):
    """--keep traffic keeps the evaluation of the highest traffic_score (the latest of tied ones),
    --keep last the last evaluation; eval.json names the rule, the score and the step, and the kept
    role folders hold that step's snapshot."""
    ev, out = _train(tmp_path, keep)
    evals = ev["during_training"]
    assert len(evals) >= 3
    if keep.startswith("traffic"):
        assert ev["selected_by"] == "traffic_score"
        for e in evals:
            probe = e["traffic/probe_stops"] + e["traffic/probe_caused"] if keep == "traffic+probe" else 0
            assert ("traffic/probe_caused" in e) == (keep == "traffic+probe")
            assert e["traffic_score"] == -(e["traffic/phantom_stops"] + e["traffic/caused_worlds"]
                                       + round((1 - e["success_rate"]) * e["episodes"]) + probe)
        best = max(e["traffic_score"] for e in evals)
        want = max(e["env_steps"] for e in evals if e["traffic_score"] == best)
        assert ev["selected_score"] == best
    else:
        assert ev["selected_by"] == "last" and "traffic_score" not in evals[0]
        want = evals[-1]["env_steps"]
    assert ev["selected_at_step"] == want
    assert ev["selected_validation_success"] == next(e["success_rate"] for e in evals if e["env_steps"] == want)
    for r in ("a", "c"):
        assert (out / r / "policy.npz").read_bytes() == (out / "snapshots" / str(want) / r / "policy.npz").read_bytes()
    meta = json.loads((out / "a" / "meta.json").read_text())
    assert meta["training"]["teacher"] == "charts"  # design.md sec. 8, written by the trainer
    assert "no scripted driver acting for a/c" in meta["training"]["taught_by"]
    assert "b=mix:compliant+wide_blocks" in meta["training"]["taught_by"]


def test_taught_by_names_every_teacher():
    from agents.train_options import taught_by

    base = {"reward": {"text": "a=zipper_a"}, "trained_roles": ["a"], "drivers": {"b": "compliant"}, "guide": None,
            "training_shield": None}
    assert taught_by(base)["teacher"] == "charts"
    guide = {"drivers": {"a": "compliant"}, "steps": 40000, "behaviour_cloning": True, "bc_weight": 0.2,
             "relabel": True, "clone_only": False}
    t = taught_by({**base, "guide": guide, "training_shield": 10.0})
    assert t["teacher"] == "charts+demonstrations+training_shield"
    assert "scripted a=compliant" in t["taught_by"] and "weight 0.2" in t["taught_by"] and "penalty 10.0" in t["taught_by"]
    assert "no demonstration" not in t["taught_by"]
