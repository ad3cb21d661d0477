"""Hostile input to the newer commands and APIs (issue 25): ``stress``, ``eval``, ``train``, sweeps,
``bench.report.api``, scenario plugins, checkpoints, chart limits and every JSON output.

Each bad input is a usage error (exit 2) found before any work, with one line that names the
option or file and the limit; outputs are checked before the first episode and kept as work
finishes; no JSON file or line holds a non-finite number. Every case is small (tiny episodes,
no training step runs).
"""

from __future__ import annotations

import functools
import json
import math
import os
import signal
import sys
import threading
from pathlib import Path

import pytest

from tsc_core.io.strictjson import NOTES, dumps_strict, loads_strict, number, sanitize
from tscbench.cli import main

ROOT = Path(__file__).resolve().parents[1]
ZIP = ROOT / "agents" / "checkpoints" / "zipper_v1"
FAST = ["--agents", "builtin", "--param", "episode_time=0.2", "--episodes", "1"]
ROOT_USER = os.geteuid() == 0


@pytest.fixture(autouse=True)
def _plain_html(monkeypatch):
    """report.html without per-episode figures (matplotlib is slow; these tests judge statuses and files)."""
    import bench.report.document as report_mod

    monkeypatch.setattr(report_mod, "write_report", functools.partial(report_mod.write_report, max_detailed_episodes=0))


@pytest.fixture
def no_episode(monkeypatch):
    """Fails the test if an episode starts (run, stress) or an evaluation batch runs (eval, train)."""
    import agents.evaluate as evaluate
    import bench.run as bench

    def boom(*a, **k):
        raise AssertionError("work started before the usage error was found")

    monkeypatch.setattr(bench.EpisodeRunner, "run", boom)
    monkeypatch.setattr(evaluate, "evaluate", boom)


@pytest.fixture
def no_training(monkeypatch):
    import agents.sac as sac

    def boom(*a, **k):
        raise AssertionError("training started before the usage error was found")

    monkeypatch.setattr(sac, "train", boom)


def cli(capsys, *args: str) -> tuple[int, str, str]:
    status = main(list(args))
    out, err = capsys.readouterr()
    return status, out, err


def usage(capsys, *args: str, needle: str | tuple[str, ...]) -> str:
    status, _, err = cli(capsys, *args)
    needles = (needle,) if isinstance(needle, str) else needle
    assert status == 2, (args, status, err)
    assert all(n in err for n in needles), (args, err)
    assert "Traceback" not in err and len(err.strip().splitlines()) == 1, err
    return err


# ----------------------------------------------------------------------------- one argument layer


HUGE = str(2**70)


@pytest.mark.parametrize(
    "args, needle",
    [
        (["run", "zipper_v1", "--controller", "compliant", *FAST, "--seed", HUGE], ("--seed", "9223372036854775807", "2**70")),
        (["run", "zipper_v1", "--controller", "compliant", *FAST, "--episodes", "100000000"], "--episodes must be an integer between 1 and 10,000,000"),
        (["run", "zipper_v1", "--controller", "compliant", *FAST, "--workers", "100000"], "--workers must be"),
        (["stress", "zipper_v1", "--agents", "builtin", "--episodes", "1", "--seed", "-1"], "--seed must be an integer from 0"),
        (["stress", "zipper_v1", "--agents", "builtin", "--episodes", "1", "--seed", HUGE], ("--seed", "2**70")),
        (["stress", "zipper_v1", "--agents", "builtin", "--episodes", "0"], "--episodes must be an integer between 1"),
        (["stress", "zipper_v1", "--agents", "builtin", "--episodes", "1", "--workers", "0"], "--workers must be"),
        (["stress", "zipper_v1", "--agents", "builtin", "--episodes", "1",
          "--reward-spec", "b=zipper_b*1e308;b=zipper_b@1e308,1"], ("--reward-spec", "at most 1e+06")),
        (["eval", "zipper_v1", "--agents", str(ZIP), "--episodes", "100000000"], "--episodes must be an integer between 1 and 100,000"),
        (["eval", "zipper_v1", "--agents", str(ZIP), "--episodes", "1", "--param", "dt=1e-6", "--param", "episode_time=1e6"],
         "at most 200,000 are allowed"),
        (["eval", "zipper_v1", "--agents", str(ZIP), "--episodes", "1",
          "--reward-spec", "b=zipper_b*1e308;b=zipper_b@1e308,1"], ("--reward-spec", "at character 12", "at most 1e+06")),
        (["run", "zipper_v1", "--controller", "compliant", *FAST,
          "--reward-spec", "b=zipper_b*1e308;b=zipper_b@1e308,1"], ("--reward-spec", "at most 1e+06")),
        (["run", "zipper_v1", "--controller", "compliant", *FAST, "--reward-spec", "delta@1e300,1"], "at most 1e+06"),
        (["run", "zipper_v1", "--controller", "compliant", *FAST, "--reward-spec", "b=zipper_b!-1e9"], "violated value"),
        (["demo", "--episodes", "1", "--seed", HUGE], ("--seed", "2**70")),
        (["demo", "--episodes", "0"], "--episodes must be an integer between 1"),
        (["demo", "--episodes", "1", "--workers", "0"], "--workers must be"),
    ],
)
def test_arguments_are_checked_by_one_layer_before_any_work(capsys, tmp_path, no_episode, args, needle):
    extra = [] if args[0] == "eval" else ["--out", str(tmp_path / "o")]
    usage(capsys, *args, *extra, needle=needle)


@pytest.mark.parametrize(
    "param, needle",
    [
        ("collision_penalty=0:1e308:1e-308", "more than 10**308 values (at most 10,000 cells)"),
        ("collision_penalty=-1e308:1e308:1", "at most 10,000 cells"),
        ("collision_penalty=0:1:1e-300", "values (at most 10,000 cells)"),
        ("collision_penalty=1e16:1.0000000000000004e16:1", "too small to change LO"),
        ("collision_penalty=0:nan:1", "need finite LO <= HI"),
        ("collision_penalty=0:1:0", "STEP > 0"),
    ],
)
def test_sweep_range_arithmetic_is_a_usage_error(capsys, tmp_path, no_episode, param, needle):
    usage(capsys, "run", "zipper_v1", "--controller", "compliant", *FAST, "--param", param,
          "--out", str(tmp_path / "o"), needle=needle)


def test_the_layer_is_public_and_names_option_and_limit():
    from agents import argcheck as ac

    with pytest.raises(ac.ArgError, match=r"--seed must be an integer from 0 to 9223372036854775797 .*got 2\*\*70"):
        ac.check_seed("--seed", 2**70, 11)
    with pytest.raises(ac.ArgError, match=r"--n must be an integer between 1 and 5, got an integer of 40 digits"):
        ac.check_int("--n", 3 * 10**39, 1, 5)
    with pytest.raises(ac.ArgError, match=r"--x must be a finite number > 0 and <= 1, got nan"):
        ac.check_number("--x", math.nan, 0, 1, lo_open=True)
    with pytest.raises(ac.ArgError):
        ac.check_number("--x", True, 0, 1)
    assert ac.check_seed("--seed", ac.MAX_SEED) == ac.MAX_SEED
    with pytest.raises(ac.ArgError):
        ac.check_number("--x", 2**2000)  # an int too large for a float is not finite


# ----------------------------------------------------------------------------- falsify, reward-check, params


FALS = ["falsify", "zipper_v1", "--controller", "compliant", "--agents", "builtin", "--budget", "2", "--quiet"]
RCHK = ["reward-check", "zipper_v1", "--role", "b", "--episodes", "1", "--no-progress", "--param", "episode_time=0.2"]


@pytest.mark.parametrize(
    "args, needle",
    [
        (["--budget", "0"], "--budget must be an integer between 1 and 1,000,000 (episodes), got 0"),
        (["--budget", HUGE], ("--budget must be", "2**70")),
        (["--seed", "-1"], "--seed must be an integer from 0 to 9223372036854775807"),
        (["--seed", HUGE], ("--seed must be an integer from 0", "got 2**70")),
        (["--workers", "0"], "--workers must be an integer between 1 and 1,024"),
        (["--workers", "100000"], "--workers must be an integer between 1 and 1,024"),
        (["--step-timeout", "nan"], "--step-timeout must be a finite number > 0 and <= 3600"),
        (["--step-timeout", "0"], "--step-timeout must be"),
        (["--popsize", "3"], "--popsize must be an integer between 4 and 10,000 (CMA-ES needs 4)"),
        (["--popsize", "1", "--method", "random"], "--popsize must be an integer between 2 and 10,000, got 1"),
        (["--popsize", "100000000"], "--popsize must be an integer between 4 and 10,000"),
        (["--sigma0", "1e300"], "--sigma0 must be a finite number > 0 and <= 10"),
        (["--sigma0", "nan"], "--sigma0 must be"),
        (["--cluster-radius", "-1"], "--cluster-radius must be a finite number >= 0"),
        (["--cluster-radius", "inf"], "--cluster-radius must be"),
        (["--range", "a.x=-1e308:1e308"], ("--range", "a.x", "at most 1e+06 in magnitude")),
        (["--range", "a.x=0:inf"], ("--range", "a.x", "need finite LO <= HI")),
        (["--range", "a.x=5:1"], "need finite LO <= HI"),
        (["--fix", "a.v0=1e300"], ("--fix", "a.v0", "at most 1e+06 in magnitude")),
        (["--fix", "a.x=nan"], ("--fix", "a.x")),
        (["--param", "dt=1e-6", "--param", "episode_time=1e6"], "at most 200,000 are allowed"),
    ],
)
def test_falsify_arguments_are_checked_by_the_layer_before_any_work(capsys, tmp_path, no_episode, args, needle):
    usage(capsys, *FALS, *args, "--out", str(tmp_path / "o"), needle=needle)


def test_falsify_out_places_and_lock_are_checked_before_work(capsys, tmp_path, no_episode):
    places = out_places(tmp_path)
    (tmp_path / "fclash" / "falsify.json").mkdir(parents=True)
    (tmp_path / "cxfile").mkdir()
    (tmp_path / "cxfile" / "counterexamples").write_text("a file where the folder goes")
    places = [(o, n) for o, n in places if "stress.json" not in n]
    places += [(str(tmp_path / "fclash"), "falsify.json exists and is not a regular file"),
               (str(tmp_path / "cxfile"), "counterexamples/: exists and is not a folder")]
    for out, needle in places:
        usage(capsys, *FALS, "--out", out, needle=needle)
    busy = tmp_path / "busy"
    busy.mkdir()
    (busy / ".tscbench.lock").write_text(f"{os.getppid()}\ntscbench falsify\n")
    usage(capsys, *FALS, "--out", str(busy), needle=f"in use by another live run (PID {os.getppid()}")
    assert not (busy / "falsify.json").exists()


def test_falsify_controller_that_exits_at_import_is_a_usage_error(capsys, tmp_path, no_episode):
    mod = tmp_path / "bye.py"
    mod.write_text("raise SystemExit(7)\n")
    spec = f"python:{mod}:Ctrl"
    args = [a if a != "compliant" else spec for a in FALS]
    usage(capsys, *args, "--out", str(tmp_path / "o"), needle=(spec, "SystemExit: 7"))
    assert not (tmp_path / "o" / "falsify.json").exists()


def test_a_missing_agents_folder_is_refused_before_the_output_is_touched(capsys, tmp_path, no_episode):
    """Found by this suite: run and falsify found a bad --agents only after the progress bar and the
    report journal had started. (eval runs every role scripted, with a note, for a folder without
    checkpoints: tests rely on it.)"""
    nope = str(tmp_path / "nope")
    for cmd in (["run", "zipper_v1", "--controller", "compliant", "--episodes", "1"], FALS):
        out = tmp_path / cmd[0]
        args = [a for a in cmd if a not in ("--agents", "builtin")]
        usage(capsys, *args, "--agents", nope, "--out", str(out), needle=(f"--agents {nope}", "no checkpoint for role"))
        assert [p for p in out.rglob("*") if not p.is_dir()] == []  # no file (falsify checked counterexamples/)


def test_a_point_value_is_bounded(capsys, tmp_path, no_episode):
    usage(capsys, "run", "zipper_v1", "--controller", "compliant", *FAST, "--at", "a.x=1e300", "--out",
          str(tmp_path / "o"), needle=("--at: a.x = 1e+300", "at most 1e+06 in magnitude"))


def test_falsify_optimiser_seed_takes_every_seed():
    from bench.falsify.search import optimiser_seed

    assert [optimiser_seed(s) for s in (0, 1, 2**32 - 1)] == [0, 1, 2**32 - 1]  # unchanged: old runs replay
    big = {optimiser_seed(s) for s in (2**32, 2**40, 2**63 - 1)}
    assert len(big) == 3 and all(0 <= s < 2**32 for s in big)


def test_falsify_keeps_every_finished_evaluation_and_writes_strict_json(capsys, tmp_path, monkeypatch):
    """Each batch's evaluations go to falsify.evaluations.jsonl as they finish (O(1) each, kept by a
    crash or SIGKILL); the journal is removed once falsify.json is written; both parse strictly."""
    import bench.falsify.search as falsify

    out = tmp_path / "ok"
    status, _, err = cli(capsys, *FALS, "--param", "episode_time=0.2", "--out", str(out))
    assert status in (0, 1), err
    doc = loads_strict((out / "falsify.json").read_text())
    assert doc["evaluations"] == 2 and not (out / "falsify.evaluations.jsonl").exists()
    calls = []
    real = falsify.Evaluator.__call__

    def crash_on_second_batch(self, points):
        calls.append(1)
        if len(calls) == 2:
            raise RuntimeError("a bug in the second batch")
        return real(self, points)

    monkeypatch.setattr(falsify.Evaluator, "__call__", crash_on_second_batch)
    out = tmp_path / "crash"
    status, _, err = cli(capsys, *[a if a != "2" else "4" for a in FALS], "--method", "random", "--popsize", "2", "--param", "episode_time=0.2",
                         "--out", str(out))
    assert status == 4 and "a bug in the second batch" in err
    lines = (out / "falsify.evaluations.jsonl").read_text().splitlines()
    assert [loads_strict(ln)["index"] for ln in lines] == [0, 1]
    assert loads_strict((out / "falsify.json").read_text())["partial"] is True


def test_reward_check_json_is_strict(capsys):
    status, out, err = cli(capsys, *RCHK, "--json")
    assert status in (0, 1), err
    assert loads_strict(out)["scenario"] == "zipper_v1"


@pytest.mark.parametrize(
    "args, needle",
    [
        (["--episodes", "0"], "--episodes must be an integer between 1 and 100,000, got 0"),
        (["--episodes", "100000000"], "--episodes must be an integer between 1 and 100,000"),
        (["--episodes", "50000"], ("--episodes 50000", "worlds in one batch", "at most 100,000")),
        (["--seed", "-1"], "--seed must be an integer between 0 and"),
        (["--seed", HUGE], ("--seed must be an integer between 0 and", "test seed", "got 2**70")),
        (["--param", "dt=1e-6", "--param", "episode_time=1e6"], "at most 200,000 are allowed"),
        (["--param", "episode_time=nan"], "episode_time"),
        (["--reward-spec", "b=zipper_b*1e308"], ("--reward-spec", "at most 1e+06")),
        (["--role", "zz"], "--role zz"),
    ],
)
def test_reward_check_arguments_are_checked_before_any_episode(capsys, no_episode, args, needle):
    usage(capsys, *RCHK, *args, needle=needle)


@pytest.mark.parametrize(
    "args, needle",
    [
        (["--param", "dt=1e-6", "--param", "episode_time=1e6"], "at most 200,000 are allowed"),
        (["--param", "episode_time=nan"], "episode_time"),
        (["--param", "collision_penalty=0:1:0.5"], "no sweeps"),
        (["--param", "x"], "--param needs NAME=VALUE"),
        (["--param", "nosuch=1"], "nosuch"),
    ],
)
def test_params_arguments_are_checked_by_the_same_layer(capsys, args, needle):
    usage(capsys, "params", "zipper_v1", *args, needle=needle)


def test_params_json_is_strict(capsys):
    status, out, _ = cli(capsys, "params", "zipper_v1", "--json")
    assert status == 0 and loads_strict(out)["scenario"] == "zipper_v1"


# ----------------------------------------------------------------------------- train


TRAIN = ["train", "zipper_v1", "--steps", "10", "--num-envs", "1", "--eval-episodes", "1", "--final-episodes", "1"]


@pytest.mark.parametrize(
    "args, needle",
    [
        (["--final-episodes", "0"], "--final-episodes must be an integer between 1"),
        (["--guide-noise", "nan,nan"], "--guide-noise must be two finite numbers"),
        (["--guide-noise", "0.1"], "--guide-noise must be two finite numbers"),
        (["--updates-per-batch", "-1"], "--updates-per-batch must be an integer between 1"),
        (["--steps", "0"], "--steps must be an integer between 1"),
        (["--steps", "-5"], "--steps must be"),
        (["--num-envs", "0"], "--num-envs must be"),
        (["--eval-every", "0"], "--eval-every must be"),
        (["--gamma", "1"], "--gamma must be a finite number > 0 and < 1"),
        (["--gamma", "nan"], "--gamma must be"),
        (["--guide-floor", "2"], "--guide-floor must be"),
        (["--bc-weight", "inf"], "--bc-weight must be"),
        (["--actor-lr", "-1"], "--actor-lr must be"),
        (["--heading-scale", "0"], "--heading-scale must be"),
        (["--seed", "-1"], "--seed must be an integer from 0"),
        (["--shaping-scale", "0"], "--shaping-scale must be"),
        (["--violated-reward=-1e300"], "--violated-reward must be"),
        (["--param", "noequals"], "--param 'noequals': expected NAME=VALUE"),
        (["--param", "dt=1e-6", "--param", "episode_time=1e6"], "at most 200,000 are allowed"),
        (["--transfer", "episode_time=nan"], "--transfer episode_time=nan"),
        (["--transfer", "noequals"], "--transfer 'noequals': expected NAME=VALUE"),
        (["--reward-spec", "a=zipper_a*1e308"], "at most 1e+06"),
    ],
)
def test_train_options_are_usage_errors_before_training(capsys, tmp_path, no_training, args, needle):
    err = usage(capsys, *TRAIN, "--out", str(tmp_path / "o"), *args, needle=needle)
    assert "SACConfig" not in err
    assert not (tmp_path / "o").exists()  # a bad option leaves no folder behind


def test_train_out_places_are_checked_before_training(capsys, tmp_path, no_training):
    (tmp_path / "afile").write_text("x")
    os.symlink(tmp_path / "loop_a", tmp_path / "loop_b")
    os.symlink(tmp_path / "loop_b", tmp_path / "loop_a")
    (tmp_path / "clash" / "eval.json").mkdir(parents=True)
    (tmp_path / "rolefile").mkdir()
    (tmp_path / "rolefile" / "a").write_text("not a folder")
    for out, needle in [(tmp_path / "afile", "exists and is not a folder"), (tmp_path / "loop_a", "cannot resolve"),
                        (tmp_path / "clash", "eval.json exists and is not a regular file"),
                        (tmp_path / "rolefile", "a/: exists and is not a folder")]:
        usage(capsys, *TRAIN, "--out", str(out), needle=("--out", needle))


def test_train_out_in_use_is_refused_naming_the_pid(capsys, tmp_path, no_training):
    out = tmp_path / "o"
    out.mkdir()
    (out / ".tscbench.lock").write_text(f"{os.getppid()}\ntscbench train\n")
    usage(capsys, *TRAIN, "--out", str(out), needle=f"in use by another live run (PID {os.getppid()}")


# ----------------------------------------------------------------------------- outputs first


def out_places(tmp: Path) -> list[tuple[str, str]]:
    (tmp / "afile").write_text("x")
    os.symlink(tmp / "loop_a", tmp / "loop_b")
    os.symlink(tmp / "loop_b", tmp / "loop_a")
    os.symlink(tmp / "nowhere", tmp / "dangling")
    (tmp / "clash" / "stress.json").mkdir(parents=True)
    return [(str(tmp / "afile"), "exists and is not a folder"), (str(tmp / "afile" / "sub"), "cannot create"),
            (str(tmp / "loop_a"), "cannot resolve"), (str(tmp / "dangling"), "dangling"),
            (str(tmp / "clash"), "stress.json exists and is not a regular file"), ("", "--out is empty")]


def test_stress_out_is_checked_before_the_first_episode(capsys, tmp_path, no_episode):
    for out, needle in out_places(tmp_path):
        usage(capsys, "stress", "zipper_v1", "--agents", "builtin", "--episodes", "1", "--out", out, needle=needle)


@pytest.mark.skipif(ROOT_USER, reason="root may write anywhere")
def test_stress_unwritable_out(capsys, tmp_path, no_episode):
    ro = tmp_path / "ro"
    ro.mkdir()
    ro.chmod(0o555)
    usage(capsys, "stress", "zipper_v1", "--agents", "builtin", "--episodes", "1", "--out", str(ro),
          needle="cannot write in the folder")


def test_run_traces_folder_is_checked_before_work(capsys, tmp_path, no_episode):
    out = tmp_path / "o"
    out.mkdir()
    (out / "traces").write_text("a file where the folder goes")
    usage(capsys, "run", "zipper_v1", "--controller", "compliant", *FAST, "--traces", "--out", str(out),
          needle="traces/: exists and is not a folder")
    assert not (out / "report.json").exists()


def test_an_out_in_use_by_a_live_run_is_refused_naming_its_pid(capsys, tmp_path, no_episode):
    out = tmp_path / "o"
    out.mkdir()
    (out / ".tscbench.lock").write_text(f"{os.getppid()}\ntscbench run\n")
    for cmd in (["run", "zipper_v1", "--controller", "compliant", *FAST],
                ["stress", "zipper_v1", "--agents", "builtin", "--episodes", "1"]):
        usage(capsys, *cmd, "--out", str(out), needle=f"PID {os.getppid()}")
    assert (out / ".tscbench.lock").read_text().split()[0] == str(os.getppid())  # not taken


def test_a_lock_that_cannot_be_read_or_removed(capsys, tmp_path, no_episode):
    out = tmp_path / "o"
    (out / ".tscbench.lock").mkdir(parents=True)  # a folder where the lock goes: not ours to remove
    usage(capsys, "run", "zipper_v1", "--controller", "compliant", *FAST, "--out", str(out),
          needle="exists and is not a regular file")
    from agents.argcheck import OutLock

    out2 = tmp_path / "o2"
    out2.mkdir()
    (out2 / ".tscbench.lock").write_text("garbage\n")
    with OutLock(out2, "test") as lock:
        assert lock.held and (out2 / ".tscbench.lock").read_text().split()[0] == str(os.getpid())
        with OutLock(out2, "test"):  # the same process again (a command calling another): allowed
            pass
        assert (out2 / ".tscbench.lock").exists()  # still held by the outer one
    assert not (out2 / ".tscbench.lock").exists()
    assert "unreadable" in capsys.readouterr().err


def test_a_stale_lock_is_taken_over_with_a_warning(capsys, tmp_path):
    import subprocess

    gone = subprocess.Popen([sys.executable, "-c", "pass"])
    gone.wait()
    out = tmp_path / "o"
    out.mkdir()
    (out / ".tscbench.lock").write_text(f"{gone.pid}\ntscbench run\n")
    status, _, err = cli(capsys, "run", "zipper_v1", "--controller", "compliant", *FAST, "--quiet", "--out", str(out))
    assert status in (0, 1) and "taking over a stale lock" in err and f"PID {gone.pid} is gone" in err
    assert not (out / ".tscbench.lock").exists()  # released at the end
    assert not (out / "report.episodes.jsonl").exists()  # the journal goes once report.json is complete


def test_run_keeps_every_finished_episode_when_stopped(capsys, tmp_path, monkeypatch):
    import bench.run as bench
    from tsc_core.io.exitstatus import Interrupted

    real = bench.EpisodeRunner.run

    def stop_at_3(self, k):
        if k == 3:
            raise Interrupted(signal.SIGTERM)
        return real(self, k)

    monkeypatch.setattr(bench.EpisodeRunner, "run", stop_at_3)
    out = tmp_path / "o"
    status, _, err = cli(capsys, "run", "zipper_v1", "--controller", "compliant", *FAST[:-1], "6", "--quiet",
                         "--out", str(out))
    assert status == 143 and "SIGTERM" in err
    rep = loads_strict((out / "report.json").read_text())
    assert rep["run"]["partial"] is True and [e["episode"] for e in rep["episodes"]] == [0, 1, 2]
    lines = [loads_strict(x) for x in (out / "report.episodes.jsonl").read_text().splitlines()]
    assert [e["episode"] for e in lines] == [0, 1, 2] and lines == rep["episodes"]
    assert not (out / ".tscbench.lock").exists()


def test_stress_writes_each_behaviour_as_it_finishes_and_keeps_it_on_sigterm(capsys, tmp_path, monkeypatch):
    from dataclasses import replace

    import bench.stress as stress
    from tsc_core.io.exitstatus import Interrupted

    real, real_plan, calls = stress.run_episodes, stress.plan_run, []

    def second_is_killed(plan, *a, **k):
        calls.append(plan.cfg.controller)
        if len(calls) == 2:
            doc = loads_strict((tmp_path / "o" / "stress.json").read_text())  # written after the first behaviour
            assert doc["run"]["partial"] is True and len(doc["behaviours"]) == 1
            raise Interrupted(signal.SIGTERM)
        return real(plan, *a, **k)

    # short episodes (stress has no --param): the suite's one plan, which every behaviour runs with
    monkeypatch.setattr(stress, "plan_run", lambda cfg, *a, **k: real_plan(replace(cfg, params={"episode_time": 0.5}), *a, **k))
    monkeypatch.setattr(stress, "run_episodes", second_is_killed)
    status, _, err = cli(capsys, "stress", "zipper_v1", "--agents", "builtin", "--episodes", "1", "--quiet",
                         "--out", str(tmp_path / "o"))
    assert status == 143
    doc = loads_strict((tmp_path / "o" / "stress.json").read_text())
    assert doc["run"]["partial"] is True and list(doc["behaviours"]) == doc["run"]["behaviours_done"]
    assert len(doc["behaviours"]) == 1 and doc["behaviours"][doc["run"]["behaviours_done"][0]]["episodes"] == 1
    assert not (tmp_path / "o" / ".tscbench.lock").exists()


# ----------------------------------------------------------------------------- strict JSON


def test_the_strict_writer_turns_non_finite_numbers_into_null_with_the_reason():
    doc = {"a": math.inf, "b": [1.0, math.nan, [2.0, -math.inf]], "c": {"d": -math.inf}, "e": 1.5, "f": "inf"}
    text = dumps_strict(doc)
    back = loads_strict(text)
    assert back == {"a": None, "a_nonfinite": "inf", "a_note": NOTES["inf"], "b": [1.0, None, [2.0, None]],
                    "b_nonfinite": {"1": "nan", "2.1": "-inf"}, "b_note": {"nan": NOTES["nan"], "-inf": NOTES["-inf"]},
                    "c": {"d": None, "d_nonfinite": "-inf", "d_note": NOTES["-inf"]}, "e": 1.5, "f": "inf"}
    own = {"a": {"inf": "a is unbounded here"}}  # a caller's reason for a key; a note already there is kept
    assert sanitize({"a": math.inf, "g": math.nan, "g_note": "mine"}, own) == {
        "a": None, "a_nonfinite": "inf", "a_note": "a is unbounded here", "g": None, "g_nonfinite": "nan", "g_note": "mine"}
    for d in back, back["c"]:  # the reader's side: null + KEY_nonfinite is the number again
        for k in ("a", "d"):
            if k in d:
                assert number(d, k) == (math.inf if k == "a" else -math.inf)
    assert number({"x": None}, "x") is None and number({"x": 2.5}, "x") == 2.5
    clean = {"x": [1, 2.5, None], "y": {"z": "w"}}
    assert dumps_strict(clean, indent=1) == json.dumps(clean, indent=1)  # same bytes when all is finite
    assert sanitize(math.nan) is None
    with pytest.raises(ValueError):
        loads_strict('{"x": NaN}')


def test_report_and_checkpoint_meta_never_hold_non_finite_numbers(tmp_path):
    from agents.policy import CheckpointMeta
    from bench.report.document import dumps_report

    text = dumps_report({"schema": "s", "meta": {"w": math.inf}, "episodes": [{"r": [1.0, math.nan]}]})
    assert loads_strict(text)["meta"] == {"w": None, "w_nonfinite": "inf", "w_note": NOTES["inf"]}
    meta = CheckpointMeta(scenario="s", role="r", observation_names=[], action_low=[-1.0], action_high=[1.0],
                          hidden=[1], obs_scale=[], config={"noise": [math.nan, 0.1]}, evaluation={}, training={})
    assert loads_strict(meta.to_json())["config"]["noise_nonfinite"] == {"0": "nan"}


def test_every_output_parses_with_a_strict_parser(capsys, tmp_path):
    out = tmp_path / "run"
    status, _, _ = cli(capsys, "run", "zipper_v1", "--controller", "compliant", *FAST, "--quiet", "--out", str(out))
    assert status in (0, 1)
    loads_strict((out / "report.json").read_text())
    status, _, _ = cli(capsys, "stress", "zipper_v1", "--agents", "builtin", "--episodes", "1", "--quiet",
                       "--behaviour", "random_actions", "--out", str(tmp_path / "st"))
    loads_strict((tmp_path / "st" / "stress.json").read_text())
    status, line, err = cli(capsys, "eval", "zipper_v1", "--agents", str(ZIP), "--episodes", "1",
                            "--param", "episode_time=0.5", "--reward-spec", "b=zipper_b*1e6@1e6,1e-300")
    assert status == 0, err
    loads_strict(line)
    chart = ROOT / "tsc_core" / "charts" / "zipper_rule.yaml"
    status, _, _ = cli(capsys, "run", "zipper_v1", "--controller", "compliant", *FAST, "--quiet", "--traces",
                       "--out", str(tmp_path / "tr"))
    status, lines, _ = cli(capsys, "check", str(chart), str(tmp_path / "tr" / "traces" / "episode-000.csv"), "--json")
    for ln in lines.splitlines():
        loads_strict(ln)


# ----------------------------------------------------------------------------- plugins and drivers


def fake_plugin(site: Path, sid: str, body: str) -> None:
    mod = f"hostile_plugin_{sid}"
    (site / f"{mod}.py").write_text(body)
    info = site / f"hostile_{sid}-0.1.dist-info"
    info.mkdir(parents=True)
    (info / "METADATA").write_text(f"Metadata-Version: 2.1\nName: hostile-{sid}\nVersion: 0.1\n")
    (info / "entry_points.txt").write_text(f"[tscbench.scenarios]\n{sid} = {mod}:Thing\n")


@pytest.mark.parametrize(
    "sid, body, needle",
    [
        ("exit0_v0", "import sys\nsys.exit(0)\n", "SystemExit"),
        ("exit3_v0", "raise SystemExit('bye')\n", "SystemExit: bye"),
        ("kbint_v0", "raise KeyboardInterrupt\n", "KeyboardInterrupt"),
        ("genexit_v0", "raise GeneratorExit('odd')\n", "GeneratorExit"),
        ("syntax_v0", "def (:\n", "SyntaxError"),
        ("recurse_v0", "def f():\n    return f()\nf()\n", "RecursionError"),
    ],
)
def test_a_plugin_that_exits_or_interrupts_at_import_is_a_usage_error(capsys, tmp_path, monkeypatch, no_episode,
                                                                    sid, body, needle):
    from scenarios import registry

    saved = dict(registry.REGISTRY)
    fake_plugin(tmp_path, sid, body)
    monkeypatch.syspath_prepend(str(tmp_path))
    try:
        for cmd in (["run", sid, "--controller", "compliant", "--out", str(tmp_path / "o")],
                    ["eval", sid, "--agents", str(tmp_path)]):
            err = usage(capsys, *cmd, needle=(f"scenario plugin {sid!r} failed to load", f"entry point {sid}", needle))
            assert "internal error" not in err
    finally:
        registry.REGISTRY.clear()
        registry.REGISTRY.update(saved)
        sys.modules.pop(f"hostile_plugin_{sid}", None)


def test_a_driver_whose_constructor_exits_is_a_usage_error(capsys, tmp_path, no_episode):
    drv = tmp_path / "drv.py"
    drv.write_text("import sys\nclass D:\n    def __init__(self):\n        sys.exit(3)\n    def act_batch(self, w, r):\n"
                   "        return None\n")
    usage(capsys, "eval", "zipper_v1", "--agents", str(ZIP), "--episodes", "1", "--driver", f"b={drv}:D",
          needle=("drv.py:D", "constructing D failed: SystemExit"))


# ----------------------------------------------------------------------------- checkpoints


@pytest.mark.parametrize("kind", ["pickle", "garbage", "empty", "list"])
def test_a_bad_checkpoint_is_one_line_of_ours(capsys, tmp_path, no_episode, kind):
    import shutil

    import torch

    agents = tmp_path / "agents"
    for r in ("a", "b", "c"):
        shutil.copytree(ZIP / r, agents / r)
    pt = agents / "a" / "policy.pt"
    if kind == "pickle":
        torch.save({"w": functools.partial(print)}, pt)
    elif kind == "garbage":
        pt.write_bytes(b"\x80\x02garbage" * 50)
    elif kind == "empty":
        pt.write_bytes(b"")
    else:
        torch.save([1, 2, 3], pt)
    for cmd in (["run", "zipper_v1", "--controller", "compliant", "--agents", str(agents), "--episodes", "1",
                 "--quiet", "--out", str(tmp_path / "o")], ["eval", "zipper_v1", "--agents", str(agents), "--episodes", "1"]):
        err = usage(capsys, *cmd, needle=(str(pt), "cannot load weights"))
        assert "weights_only=False" not in err and "trust" not in err and len(err) < 400, err


@pytest.mark.parametrize("kind, needle", [
    ("deep", "nested more than"),
    ("fifo", "not a regular file"),
    ("huge_int", "4300 digits"),
    ("nan", "not strict JSON: NaN"),
    ("latin1", "UnicodeDecodeError"),
    ("list", "expected a JSON object, got list"),
    ("config_str", "field 'config' must be an object, got str"),
    ("hidden_bool", "field 'version' must be an integer, got bool"),
    ("dup", "duplicate key 'role'"),
])
def test_a_hostile_checkpoint_meta_json_is_one_line_of_ours(capsys, tmp_path, no_episode, kind, needle):
    """Found by this suite: a meta.json nested 100,000 deep or holding a 5,000-digit number was an
    internal error, and a FIFO in its place blocked run and eval for ever."""
    import shutil

    agents = tmp_path / "agents"
    for r in ("a", "b", "c"):
        shutil.copytree(ZIP / r, agents / r)
    meta = agents / "a" / "meta.json"
    good = json.loads(meta.read_text())
    meta.unlink()
    body = {"deep": "[" * 100_000 + "]" * 100_000, "huge_int": '{"version": 1' + "0" * 5000 + "}",
            "nan": json.dumps({**good, "version": math.nan}), "list": "[]",
            "config_str": json.dumps({**good, "config": "x"}), "hidden_bool": json.dumps({**good, "version": True}),
            "dup": '{"role": "a", "role": "b"}'}.get(kind)
    if kind == "fifo":
        os.mkfifo(meta)
    elif kind == "latin1":
        meta.write_bytes(json.dumps(good).encode()[:-1] + b', "note": "caf\xe9"}')  # Latin-1, not UTF-8
    else:
        meta.write_text(body)
    for cmd in (["run", "zipper_v1", "--controller", "compliant", "--agents", str(agents), "--episodes", "1",
                 "--quiet", "--out", str(tmp_path / "o")], ["eval", "zipper_v1", "--agents", str(agents), "--episodes", "1"]):
        usage(capsys, *cmd, needle=(str(meta), needle))


# ----------------------------------------------------------------------------- report_api


@pytest.fixture(scope="module")
def good_report(tmp_path_factory) -> dict:
    out = tmp_path_factory.mktemp("rep")
    import bench.report.document as report_mod

    real = report_mod.write_report
    report_mod.write_report = functools.partial(real, max_detailed_episodes=0)
    try:
        assert main(["run", "zipper_v1", "--controller", "late", "--agents", "builtin", "--param", "episode_time=3",
                     "--episodes", "2", "--quiet", "--out", str(out)]) in (0, 1)
    finally:
        report_mod.write_report = real
    return json.loads((out / "report.json").read_text())


def _set(doc: dict, path: str, value) -> dict:
    import copy

    d = copy.deepcopy(doc)
    keys = path.split("/")
    cur = d
    for k in keys[:-1]:
        cur = cur[int(k)] if isinstance(cur, list) else cur[k]
    last = keys[-1]
    if value is KeyError:
        del cur[last]
    elif isinstance(cur, list):
        cur[int(last)] = value
    else:
        cur[last] = value
    return d


CORRUPT = [
    ("summary", "x", "summary: must be an object"),
    ("summary/compliance", KeyError, "summary.compliance: is missing"),
    ("summary/compliance/ci95", [0.1], "ci95: must be two numbers"),
    ("summary/compliance/ci95", "wide", "ci95: must be a list"),
    ("summary/compliance/rate", "high", "rate: must be a number"),
    ("summary/episodes", "2", "summary.episodes: must be a number"),
    ("summary/exit_status", None, "summary.exit_status"),
    ("episodes", {"0": 1}, "episodes: must be a list"),
    ("episodes/0", [1, 2], "episodes[0]: must be an object"),
    ("episodes/0/episode", 1.5, "episodes[0].episode: must be a number"),
    ("episodes/0/compliant", "yes", "episodes[0].compliant: must be a boolean"),
    ("episodes/0/charts", [], "episodes[0].charts: must be an object"),
    ("episodes/0/charts/zipper_rule", 3, "episodes[0].charts.zipper_rule: must be an object"),
    ("episodes/0/charts/zipper_rule/verdict", 7, "charts.zipper_rule.verdict: must be a string"),
    ("episodes/0/charts/zipper_rule/robustness", "big", "robustness: must be a number"),
    ("episodes/0/charts/zipper_rule/failed_nodes", [1], "failed_nodes: must be a list of node names"),
    ("episodes/0/charts/zipper_rule/explanation", "why", "explanation: must be an object"),
    ("episodes/0/events", [5], "episodes[0].events[0]: must be an object"),
    ("episodes/0/faults", "none", "episodes[0].faults: must be a list"),
    ("episodes/0/min_gaps", [1], "episodes[0].min_gaps: must be an object"),
    ("episodes/0/returns", {"b": 1}, "episodes[0].returns.b: must be an object"),
    ("episodes/0/returns/b/terms", {"x": "y"}, "returns.b.terms.x: must be a number"),
    ("episodes/1/seed", None, "episodes[1].seed"),
    ("episodes/0/duration", [], "episodes[0].duration: must be a number"),
    ("meta", [], "meta: must be an object"),
    ("created", 5, "created: must be a string"),
]


@pytest.mark.parametrize("path, value, needle", CORRUPT)
def test_report_api_names_the_file_and_field_of_every_fault(tmp_path, good_report, path, value, needle):
    from bench.report.api import ReportError, load

    p = tmp_path / "report.json"
    p.write_text(json.dumps(_set(good_report, path, value)))
    with pytest.raises(ReportError) as info:
        load(p)
    assert str(p) in str(info.value) and needle in str(info.value), str(info.value)


def test_report_api_reads_the_good_report_and_refuses_other_files(tmp_path, good_report):
    from bench.report.api import ReportError, load

    p = tmp_path / "report.json"
    p.write_text(json.dumps(good_report))
    assert len(load(tmp_path).episodes) == 2
    bad = {
        "nan.json": json.dumps(good_report).replace('"robustness": ', '"robustness": NaN, "x": ', 1),
        "deep.json": '{"schema": "tscbench-report/4", "meta": ' + "[" * 5000 + "]" * 5000 + "}",
        "binary.json": b"\xff\xfe\x00garbage",
        "list.json": "[1, 2]",
        "empty.json": "",
    }
    for name, text in bad.items():
        f = tmp_path / name
        f.write_bytes(text if isinstance(text, bytes) else text.encode())
        with pytest.raises(ReportError, match=str(f)):
            load(f)
    with pytest.raises(ReportError, match="not a regular file"):
        load("/dev/zero")
    with pytest.raises(ReportError, match="cannot read"):
        load(tmp_path / "missing.json")


def test_report_api_refuses_a_fifo_without_blocking(tmp_path):
    from bench.report.api import ReportError, load

    fifo = tmp_path / "report.json"
    os.mkfifo(fifo)
    got: list = []
    t = threading.Thread(target=lambda: got.append(pytest.raises(ReportError, load, fifo)), daemon=True)
    t.start()
    t.join(10)
    if t.is_alive():  # unblock the reader so the test process can end
        fd = os.open(fifo, os.O_WRONLY | os.O_NONBLOCK)
        os.close(fd)
        pytest.fail("load() blocked on a FIFO")
    assert got and "not a regular file" in str(got[0].value)


# ----------------------------------------------------------------------------- chart limits


def polygon_chart(n: int) -> dict:
    pts = [[round(100 * math.cos(2 * math.pi * k / n), 9), round(100 * math.sin(2 * math.pi * k / n), 9)] for k in range(n)]
    return {"name": "big", "entities": {"ego": "vehicle"}, "regions": {"island": {"polygon": pts}},
            "chart": {"seq": [{"node": "slow", "view": "ego.v < 10"}]}}


def test_a_15000_vertex_polygon_counts_45000_nodes_in_yaml_and_json(tmp_path):
    import yaml

    from tsc_core import load

    doc = polygon_chart(15_000)
    (tmp_path / "c.json").write_text(json.dumps(doc))
    (tmp_path / "c.yaml").write_text(yaml.safe_dump(doc, default_flow_style=None))
    for name in ("c.json", "c.yaml"):
        assert load(str(tmp_path / name)).name == "big"



def test_yaml_node_count_is_exact(monkeypatch):
    import yaml

    from tsc_core.syntax import inputs
    monkeypatch.setattr(inputs, "MAX_YAML_NODES", 2_000)
    inputs.load_yaml(yaml.safe_dump({"a": [[k, k] for k in range(665)]}))  # mapping, key, list + 665 * 3 = 1,998
    with pytest.raises(inputs.InputError, match="more than 2,000 nodes"):
        inputs.load_yaml(yaml.safe_dump({"a": [[k, k] for k in range(667)]}))  # 2,004 nodes
    base = "a: &a [" + ", ".join(["x"] * 99) + "]\n"  # the list and its 99 items: 100 nodes, + the key
    inputs.load_yaml(base + "b: [" + ", ".join(["*a"] * 18) + "]\n")  # 1 + 101 + 1 + 1 + 1,800 = 1,904
    with pytest.raises(inputs.InputError, match="more than 2,000 nodes"):
        inputs.load_yaml(base + "b: [" + ", ".join(["*a"] * 19) + "]\n")  # 2,004


def test_a_duration_bound_longer_than_the_monitor_can_follow_is_refused_up_front(capsys, tmp_path):
    import time

    chart = tmp_path / "md.yaml"
    chart.write_text("name: g\nentities: {ego: vehicle}\nregions:\n  lane: {y_min: -4.0, y_max: 0.0}\nchart:\n  seq:\n"
                     "    - {node: slow, view: \"ego.v < 10\", min_duration: 1e6}\n    - {node: far, view: \"ego.x > 5\"}\n")
    trace = tmp_path / "t.csv"
    trace.write_text("t,ego.v,ego.x\n" + "".join(f"{i * 0.1:.1f},5,{i}\n" for i in range(50)))
    t0 = time.perf_counter()
    err = usage(capsys, "check", str(chart), str(trace),
                needle=("node 'slow'", "min_duration 1e+06 s is 10,000,000 samples", "at most 5,000"))
    assert time.perf_counter() - t0 < 30, err  # refused, not run (it took minutes and gigabytes)
    chart.write_text(chart.read_text().replace("1e6", "2"))
    status, out, _ = cli(capsys, "check", str(chart), str(trace))
    assert status in (0, 1) and "big" not in out
