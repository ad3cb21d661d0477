"""The bench: compliant B passes, violators fail on the intended chart, faults are exit 3, reports
are reproducible and do not depend on where episodes ran."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from bench.config import BenchConfig
from bench.run import run_bench

ROOT = Path(__file__).resolve().parents[1]
EXAMPLE = ROOT / "examples" / "zipper_b_controller.py"
FAULTY = ROOT / "examples" / "faulty_controllers.py"
# short episodes keep the suite fast; the queue forms well before 30 s with the scripted a and c
FAST = {"episode_time": 30.0}


def bench(tmp_path: Path, controller: str, episodes: int = 2, plots: str = "none", **kw) -> tuple[int, dict, dict]:
    """One zipper bench run; ``plots`` "none" by default (tests/test_report.py covers the plots: here
    they would only cost the suite about a second per violated episode)."""
    cfg = BenchConfig(scenario="zipper_v1", controller=controller, role="b", episodes=episodes, seed=3,
                      params=kw.pop("params", FAST), agents=kw.pop("agents", "builtin"), **kw)
    out = tmp_path / "report"
    status, summary = run_bench(cfg, out, quiet=True, plots=plots)
    doc = json.loads((out / "report.json").read_text())
    return status, summary, doc


def deterministic(doc: dict) -> dict:
    return {k: v for k, v in doc.items() if k not in ("created", "run")}


def test_compliant_b_passes_with_a_clean_report(tmp_path):
    status, summary, doc = bench(tmp_path, "builtin:compliant", plots="failing")
    assert status == 0
    assert summary["compliance"]["k"] == 2 and summary["faults"] == 0
    for ep in doc["episodes"]:
        assert ep["charts"]["zipper_rule"]["verdict"] == "satisfied"
        assert ep["faults"] == [] and ep["events"] == []
    assert (tmp_path / "report" / "report.html").exists()


@pytest.mark.parametrize("violator", ["late", "never", "cut_in"])
def test_each_scripted_violator_fails_the_rule_with_time_and_cause(tmp_path, violator):
    status, summary, doc = bench(tmp_path, f"builtin:{violator}", episodes=1)
    assert status == 1
    rule = doc["episodes"][0]["charts"]["zipper_rule"]
    assert rule["verdict"] == "violated"
    assert rule["cause"]  # names the chart and the nodes in progress
    if violator in ("late", "never"):  # drives into the works: NW fails at a definite time
        assert rule["first_violation"] is not None
        assert "NW" in rule["failed_nodes"]


@pytest.mark.parametrize("controller, status", [
    ("builtin:compliant", 0), ("builtin:late", 1), ("builtin:cut_in", 1),
    (f"checkpoint:{ROOT / 'agents' / 'checkpoints' / 'zipper_v1' / 'b'}", 0),  # the shipped reference B
])
def test_shipped_trained_a_and_c_drive_by_default(tmp_path, controller, status):
    """Without --agents the shipped checkpoints drive a and c (40 s episodes, as trained): a compliant
    B (scripted or the trained reference B) passes, a violator fails the rule, and nobody collides."""
    got, summary, doc = bench(tmp_path, controller, episodes=2, params={}, agents=None)
    assert got == status
    for ep in doc["episodes"]:
        assert set(ep["policies"]) == {"a", "c"}
        assert all(p.startswith("checkpoint:") for p in ep["policies"].values())
        assert not [e for e in ep["events"] if e["kind"] == "collision"]
        assert ep["charts"]["zipper_rule"]["verdict"] == ("satisfied" if status == 0 else "violated")


def test_exec_example_controller_complies(tmp_path):
    status, summary, doc = bench(tmp_path, f"exec:{sys.executable} {EXAMPLE}")
    assert status == 0, [e["charts"]["zipper_rule"]["cause"] for e in doc["episodes"]]


@pytest.mark.parametrize("mode", ["crash", "hang", "garbage"])
def test_faulty_controllers_get_exit_3_and_every_episode_is_reported(tmp_path, mode):
    status, summary, doc = bench(tmp_path, f"exec:{sys.executable} {FAULTY} {mode}", episodes=2, step_timeout=0.3)
    assert status == 3
    assert [e["episode"] for e in doc["episodes"]] == [0, 1]
    first, second = doc["episodes"]
    assert first["faults"] and first["terminated_reason"] == "fault"  # the example misbehaves in episode 0 only
    assert second["faults"] == [] and second["terminated_reason"] != "fault"  # restarted, runs on


def test_same_seed_same_report_and_workers_do_not_change_it(tmp_path):
    _, _, one = bench(tmp_path / "a", "builtin:compliant", episodes=3)
    _, _, again = bench(tmp_path / "b", "builtin:compliant", episodes=3)
    _, _, two = bench(tmp_path / "c", "builtin:compliant", episodes=3, workers=2)
    assert deterministic(one) == deterministic(again)
    assert deterministic(one) == deterministic(two)


def test_ray_gives_the_same_report(tmp_path, monkeypatch):
    pytest.importorskip("ray")
    monkeypatch.setenv("RAY_worker_niceness", "0")  # Ray's default (15) starves its workers on a busy machine (98 s)
    _, _, one = bench(tmp_path / "a", "builtin:compliant", episodes=2)
    _, _, ray = bench(tmp_path / "b", "builtin:compliant", episodes=2, ray="")
    assert deterministic(one) == deterministic(ray)


def test_cli_usage_errors_exit_2(tmp_path):
    def run(*args: str) -> subprocess.CompletedProcess:
        return subprocess.run([sys.executable, "-m", "tscbench", *args], cwd=ROOT, capture_output=True, text=True,
                              timeout=120)

    for args in (
        ("run", "nope_v0", "--controller", "builtin:compliant"),
        ("run", "zipper_v1", "--controller", "builtin:nope", "--agents", "builtin"),
        ("run", "zipper_v1", "--controller", "missing_file.py:X", "--agents", "builtin"),
        ("run", "zipper_v1", "--controller", "builtin:compliant", "--param", "bogus=1", "--agents", "builtin"),
    ):
        proc = run(*args, "--out", str(tmp_path / "r"))
        assert proc.returncode == 2, (args, proc.stderr)
        assert "Traceback" not in proc.stderr


def test_overtaking_bench_with_the_shipped_agent_as_controller(tmp_path):
    """Any scenario runs on the bench; checkpoint:PATH drives the role under test."""
    ckpt = ROOT / "agents" / "checkpoints" / "overtaking_v0" / "ego"
    if not (ckpt / "policy.pt").exists():
        pytest.skip("no shipped overtaking agent")
    cfg = BenchConfig(scenario="overtaking_v0", controller=f"checkpoint:{ckpt}", episodes=2, seed=0,
                      params={"action_repeat": 5, "other_speed": 10.0})
    status, summary = run_bench(cfg, tmp_path / "r", quiet=True)
    assert status == 0, summary
    doc = json.loads((tmp_path / "r" / "report.json").read_text())
    assert doc["episodes"][0]["policies"] == {"other": "builtin:compliant"}
    assert doc["episodes"][0]["charts"]["overtaking"]["verdict"] == "satisfied"


def test_an_interrupted_run_keeps_every_finished_episode(tmp_path, monkeypatch):
    import bench.run as bench_mod

    real_run = bench_mod.EpisodeRunner.run

    def run(self, k):
        if k == 2:
            raise KeyboardInterrupt  # the user stops the run during episode 2
        return real_run(self, k)

    monkeypatch.setattr(bench_mod.EpisodeRunner, "run", run)
    cfg = BenchConfig(scenario="zipper_v1", controller="builtin:compliant", episodes=4, params=FAST, agents="builtin")
    with pytest.raises(KeyboardInterrupt):
        run_bench(cfg, tmp_path / "r", quiet=True)
    doc = json.loads((tmp_path / "r" / "report.json").read_text())
    assert doc["run"]["partial"] is True
    assert [e["episode"] for e in doc["episodes"]] == [0, 1]
    assert doc["summary"]["episodes"] == 2
