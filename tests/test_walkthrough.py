"""docs/new-scenario.md runs as written, in a short form: a scenario with no driver, from its chart to
a trained agent that the monitors judge.

The commands are read from the page's ```bash blocks (so the page and this test cannot drift) and
run in order in a temporary folder: the plugin ``examples/lane_change_plugin`` is pip-installed
(from a copy) into a temporary site that ``export PYTHONPATH=...`` names, and every
``.venv/bin/tscbench ...`` line runs as ``python -m tscbench ...`` with the step and episode counts
cut down (:data:`SHORT`). What is asserted: the reward check's verdict (exit status, the table's
rows, flags and notes, and the flag rule recomputed from its ``--json`` report), that training
writes a checkpoint, and that the monitors judge the result: ``tscbench eval``'s verdict counts add
up and agree with its rates, and the bench's verdict of each episode is the offline monitor's
(``tscbench check``) on the trace the bench wrote. Whether the tiny run learns the task is not
asserted (it does not); the real run's numbers are in docs/results.md.
"""

from __future__ import annotations

import json
import os
import re
import shlex
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from bench.reward_check import DEGENERATE, earns_half

ROOT = Path(__file__).resolve().parents[1]
PAGE = ROOT / "docs" / "new-scenario.md"
SCENARIO = "lane_change_v0"
CHART = "examples/lane_change_plugin/tscbench_lane_change/lane_change.yaml"

#: option -> the short form's value, per subcommand (options the page does not give are added)
SHORT = {
    "train": {"--steps": "2560", "--eval-every": "1280", "--eval-episodes": "4", "--final-episodes": "8",
              "--num-envs": "8"},
    "eval": {"--episodes": "8"},
    "reward-check": {"--episodes": "4"},
    "run": {"--episodes": "3", "--plots": "none"},  # no matplotlib figures: the verdicts are what is tested
}


def page_commands() -> list[str]:
    """Every line of the page's ```bash blocks (comments and blank lines dropped, ``\\`` joined)."""
    text = PAGE.read_text(encoding="utf-8")
    out: list[str] = []
    for block in re.findall(r"```bash\n(.*?)```", text, flags=re.S):
        for line in block.replace("\\\n", " ").splitlines():
            line = line.split(" #")[0].strip()
            if line and not line.startswith("#"):
                out.append(line)
    return out


def shorten(sub: str, args: list[str]) -> list[str]:
    want = dict(SHORT.get(sub, {}))
    out = []
    i = 0
    while i < len(args):
        a = args[i]
        if a in want and i + 1 < len(args):
            out += [a, want.pop(a)]
            i += 2
            continue
        out.append(a)
        i += 1
    for k, v in want.items():  # the options the page leaves at their defaults
        out += [k, v]
    return out


def _table_rows(stdout: str) -> dict[str, list[str]]:
    """behaviour -> its cells, from reward-check's table (the last table printed)."""
    rows = {}
    for line in stdout.splitlines():
        cells = line.split()
        if len(cells) > 3 and cells[1] in ("=", "*") and cells[2] in ("candidate", "degenerate", "scripted"):
            rows[cells[0]] = [cells[0] + " " + cells[1], *cells[2:]]
        elif len(cells) > 3 and cells[1] in ("candidate", "degenerate", "scripted"):
            rows[cells[0]] = cells
    return rows


@pytest.fixture(scope="module")
def walk(tmp_path_factory):
    """Runs the page's commands in order; returns (command, args, CompletedProcess) per command."""
    work = tmp_path_factory.mktemp("walk")
    src = work / "src" / "lane_change_plugin"
    shutil.copytree(ROOT / "examples" / "lane_change_plugin", src,
                    ignore=shutil.ignore_patterns("build", "*.egg-info", "__pycache__"))
    (work / "examples").mkdir()
    (work / "examples" / "lane_change_plugin").symlink_to(src, target_is_directory=True)
    env = dict(os.environ)
    done = []
    for line in page_commands():
        if line.startswith("export "):
            name, _, value = line[len("export "):].partition("=")
            assert name == "PYTHONPATH", line
            site = work / "site"
            env["PYTHONPATH"] = os.pathsep.join([str(site), str(ROOT)])
            assert value.startswith("/tmp/"), line
            done.append(("export", [value], None))
            continue
        words = shlex.split(line)
        if words[:4] == [".venv/bin/python", "-m", "pip", "install"]:
            args = list(words[4:])
            t = args.index("--target")
            args[t + 1] = str(work / "site")
            cmd = [sys.executable, "-m", "pip", "install", "-q", "--no-index", *args]
            proc = subprocess.run(cmd, cwd=work, capture_output=True, text=True, timeout=900)
            assert proc.returncode == 0, (line, proc.stderr)
            done.append(("pip", args, proc))
            continue
        assert words[0] == ".venv/bin/tscbench", f"docs/new-scenario.md: a command this test cannot run: {line}"
        sub = words[1]
        args = shorten(sub, words[2:])
        proc = subprocess.run([sys.executable, "-m", "tscbench", sub, *args], cwd=work, env=env,
                              capture_output=True, text=True, timeout=900)
        assert proc.returncode in (0, 1), (line, proc.returncode, proc.stdout[-3000:], proc.stderr[-3000:])
        done.append((sub, args, proc))
    return work, env, done


def _runs(done, sub):
    return [(args, proc) for s, args, proc in done if s == sub]


def test_the_page_goes_from_a_chart_to_a_judged_agent(walk):
    _, _, done = walk
    subs = [s for s, _, _ in done]
    assert subs[:2] == ["pip", "export"]
    for sub in ("params", "reward-check", "train", "eval", "run", "check"):
        assert sub in subs, sub
    assert subs.index("reward-check") < subs.index("train") < subs.index("eval")
    train = " ".join(_runs(done, "train")[0][0])
    for taught in ("--guide", "--bc", "--relabel", "--clone-only", "--driver"):  # chart rewards only
        assert taught not in train.split(), train
    assert "docs/new-scenario.md" in (ROOT / "README.md").read_text()
    assert "new-scenario.md" in (ROOT / "docs" / "scenarios.md").read_text()


def test_the_plugin_declares_no_driver(walk):
    _, _, done = walk
    args, proc = _runs(done, "params")[0]
    assert proc.returncode == 0 and "car.y" in proc.stdout, proc.stderr
    import importlib.util

    name = "_walkthrough_lane_change"
    spec = importlib.util.spec_from_file_location(
        name, ROOT / "examples" / "lane_change_plugin" / "tscbench_lane_change" / "__init__.py")
    mod = importlib.util.module_from_spec(spec)
    sys.modules[name] = mod  # dataclasses look their module up there
    try:
        spec.loader.exec_module(mod)
        assert mod.LaneChangeScenario.drivers == {} and mod.LaneChangeScenario.default_drivers == {}
    finally:
        del sys.modules[name]


def test_the_reward_check_before_training_has_no_reference(walk):
    _, _, done = walk
    args, proc = _runs(done, "reward-check")[0]
    assert "--candidate" not in args
    assert proc.returncode == 0, proc.stdout + proc.stderr
    out = proc.stdout
    assert "reference: none" in out and "no compliant reference" in out
    assert f"reward-check {SCENARIO}: ok (0 flag(s))" in out
    rows = _table_rows(out)
    assert sorted(rows) == sorted(DEGENERATE), rows
    for name in DEGENERATE:
        assert rows[name][1] == "degenerate" and rows[name][7] == "0%"  # none of them succeeds


def test_training_writes_a_checkpoint_after_the_check(walk):
    work, _, done = walk
    args, proc = _runs(done, "train")[0]
    assert proc.returncode == 0, proc.stderr[-3000:]
    out = Path(work, args[args.index("--out") + 1])
    for name in ("policy.pt", "meta.json"):
        assert (out / "car" / name).is_file(), name
    meta = json.loads((out / "car" / "meta.json").read_text())
    assert meta["config"].get("guide") in (None, {}, []), meta["config"].get("guide")
    assert f"reward-check {SCENARIO} role car" in proc.stdout  # the check's table came first
    assert (out / "eval.json").is_file()


def _eval_line(proc) -> dict:
    return json.loads(proc.stdout.strip().splitlines()[-1])


def test_eval_verdicts_add_up(walk):
    _, _, done = walk
    args, proc = _runs(done, "eval")[0]
    assert proc.returncode == 0, proc.stderr
    ev = _eval_line(proc)
    n = ev["episodes"]
    assert n == int(SHORT["eval"]["--episodes"]) and ev["agents"] == ["car"] and ev["drivers"] == []
    sat, vio, vac = (ev[f"lane_change/final_{k}"] for k in ("satisfied", "violated", "vacuous"))
    assert sat + vio + vac == n and vac == 0  # a basic chart: held or not on the whole trace
    done_rate = ev["lane_change/completed_rate"]  # the chart held on [0, t] at some sample t
    assert abs(done_rate * n - round(done_rate * n)) < 1e-9
    assert sat / n <= done_rate + 1e-12  # satisfied at the end: held on [0, end]
    assert ev["success_rate"] <= done_rate + 1e-12  # a success completes the chart ...
    assert ev["success_rate"] <= 1 - max(ev["offroad_rate"], ev["collision_rate"]) + 1e-12  # ... on the road
    assert set(ev["returns"]["car"]["terms"]) == {"lane_change", "collision", "offroad"}


def test_the_reward_check_with_the_trained_candidate(walk):
    work, env, done = walk
    args, proc = _runs(done, "reward-check")[-1]
    assert any(a.startswith("checkpoint:") for a in args), args
    rows = _table_rows(proc.stdout)
    cand = [k for k, r in rows.items() if r[1] == "candidate"]
    assert len(cand) == 1 and rows[cand[0]][0].endswith("="), rows  # the candidate is the reference
    flagged = sorted(k for k, r in rows.items() if r[0].endswith("*"))
    assert (proc.returncode == 1) == bool(flagged) == ("FLAG:" in proc.stdout), (proc.returncode, proc.stdout)
    # the same check as JSON: the flag rule recomputed from the returns
    rep = subprocess.run([sys.executable, "-m", "tscbench", "reward-check", *args, "--json", "--no-progress"],
                         cwd=work, env=env, capture_output=True, text=True, timeout=900)
    assert rep.returncode == proc.returncode, rep.stderr
    mix = json.loads(rep.stdout)["roles"]["car"]["mixes"]["compliant"]
    by = {b["behaviour"]: b for b in mix["behaviours"]}
    ref = by[mix["reference"]]["discounted"]["mean"]
    want = sorted(b for b in DEGENERATE if earns_half(by[b]["discounted"]["mean"], ref) and by[b]["success_rate"] < 0.5)
    assert want == flagged


def test_the_monitors_judge_the_bench_run_as_the_offline_check_does(walk):
    work, _, done = walk
    args, proc = _runs(done, "run")[0]
    report = json.loads(Path(work, args[args.index("--out") + 1], "report.json").read_text())
    eps = report["episodes"]
    assert len(eps) == int(SHORT["run"]["--episodes"])
    verdicts = [e["charts"]["lane_change"]["verdict"] for e in eps]
    assert set(verdicts) <= {"satisfied", "violated"}
    assert proc.returncode == (0 if all(v == "satisfied" for v in verdicts) else 1), proc.stdout
    checks = _runs(done, "check")
    assert checks and all(CHART in a for a, _ in checks)
    for a, p in checks:
        trace = Path(work, a[-1])
        k = int(re.search(r"episode-(\d+)\.csv", trace.name).group(1))
        assert (p.returncode == 0) == (verdicts[k] == "satisfied"), p.stdout
        offline = subprocess.run([sys.executable, "-m", "tscbench", "check", "--json", CHART, str(trace)], cwd=work,
                                 capture_output=True, text=True, timeout=900)
        got = json.loads(offline.stdout.splitlines()[0])
        assert got["verdict"] == verdicts[k]
        assert got["robustness"] == pytest.approx(eps[k]["charts"]["lane_change"]["robustness"], abs=1e-5)
