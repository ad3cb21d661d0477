"""More hostile input to every command (issue 25, item 8): odd ``--out`` targets, non-finite and
huge numbers, paths that are not what they claim, corrupted checkpoints and plugins that raise
at import, across run, stress, eval, train, falsify, reward-check, params, check and draw.

Each case is a usage error (exit 2) found before any work, one line naming the option or the
file; the fixtures fail a test whose command starts an episode, a batch, a training step, a
reward check or a falsify evaluation. The cases of ``tests/test_hostile_commands.py`` are not
repeated here: these are the ones found afterwards (several were exit 4, "internal error").
"""

from __future__ import annotations

import functools
import shutil
from pathlib import Path

import pytest

from tscbench.cli import main

ROOT = Path(__file__).resolve().parents[1]
ZIP = ROOT / "agents" / "checkpoints" / "zipper_v1"
RULE = ROOT / "tsc_core" / "charts" / "zipper_rule.yaml"


@pytest.fixture
def no_work(monkeypatch):
    import agents.evaluate as evaluate
    import agents.sac as sac
    import bench.falsify.search as falsify
    import bench.reward_check as reward_check
    import bench.run as bench

    def boom(*a, **k):
        raise AssertionError("work started before the usage error was found")

    monkeypatch.setattr(bench.EpisodeRunner, "run", boom)
    monkeypatch.setattr(evaluate, "evaluate", boom)
    monkeypatch.setattr(sac, "train", boom)
    monkeypatch.setattr(reward_check, "run_check", boom)
    monkeypatch.setattr(falsify.Evaluator, "__call__", boom)


def usage(capsys, *args, needle) -> str:
    status = main([str(a) for a in args])
    _, err = capsys.readouterr()
    needles = (needle,) if isinstance(needle, str) else needle
    assert status == 2, (args, status, err)
    assert all(n in err for n in needles), (needles, err)
    assert "Traceback" not in err and "internal error" not in err and len(err.strip().splitlines()) == 1, err
    return err


def commands_with_out(out) -> list[list]:
    return [
        ["run", "zipper_v1", "--controller", "compliant", "--agents", "builtin", "--episodes", "1", "--quiet", "--out", out],
        ["stress", "zipper_v1", "--agents", "builtin", "--episodes", "1", "--quiet", "--out", out],
        ["falsify", "zipper_v1", "--controller", "compliant", "--agents", "builtin", "--budget", "2", "--quiet", "--out", out],
        ["train", "zipper_v1", "--steps", "100", "--reward-check", "off", "--out", out],
    ]


def test_an_out_name_longer_than_the_file_system_allows(capsys, tmp_path, no_work):
    """Found here: a 300-character folder name (ENAMETOOLONG) was exit 4 in run, stress and falsify."""
    long = tmp_path / ("x" * 300)
    for cmd in commands_with_out(long):
        usage(capsys, *cmd, needle=("--out", "too long"))
    usage(capsys, "draw", RULE, "--out", str(long) + ".svg", needle=("cannot write", "too long"))


@pytest.mark.parametrize("target, needle", [
    ("/dev/null", "exists and is not a folder"),
    ("", "--out is empty"),
    ("   ", "--out is empty"),
])
def test_odd_out_targets_for_every_command(capsys, tmp_path, no_work, target, needle):
    for cmd in commands_with_out(target):
        usage(capsys, *cmd, needle=needle)


def test_an_out_below_a_file(capsys, tmp_path, no_work):
    f = tmp_path / "afile"
    f.write_text("x")
    for cmd in commands_with_out(f / "sub"):
        usage(capsys, *cmd, needle=("--out", "afile"))
    assert f.read_text() == "x"


def test_eval_agents_that_is_a_file_is_refused(capsys, tmp_path, no_work):
    """Found here: eval --agents /dev/null (or any file) ran every role scripted, as for a folder
    without checkpoints; a path that exists and is not a folder is a typo, refused."""
    f = tmp_path / "policy.pt"
    f.write_bytes(b"")
    for agents in ("/dev/null", f):
        usage(capsys, "eval", "zipper_v1", "--agents", agents, "--episodes", "1",
              needle=(f"--agents {agents}", "exists and is not a folder"))


@pytest.mark.parametrize("value", ["nan", "inf", "-inf"])
def test_non_finite_params_say_finite(capsys, no_work, value):
    for cmd in (["eval", "zipper_v1", "--agents", ZIP, "--episodes", "1"], ["params", "zipper_v1"],
                ["reward-check", "zipper_v1", "--episodes", "1"]):
        usage(capsys, *cmd, "--param", f"works_x={value}", needle=("works_x must be a finite float", value))


def test_draw_odd_targets(capsys, tmp_path):
    f = tmp_path / "afile"
    f.write_text("x")
    usage(capsys, "draw", RULE, "--out", tmp_path, needle="use a .svg or .png file name")
    usage(capsys, "draw", RULE, "--out", f / "x.svg", needle=("cannot write", "afile"))
    usage(capsys, "draw", tmp_path / "nope.yaml", needle=("nope.yaml", "No such file"))
    usage(capsys, "draw", "/dev/zero", needle=("/dev/zero", "not a regular file"))


def test_check_special_files(capsys, tmp_path):
    usage(capsys, "check", "/dev/null", "/dev/null", needle=("/dev/null", "not a regular file"))
    usage(capsys, "check", tmp_path, tmp_path, needle="not a regular file but a folder")


def test_train_out_empty_and_drivers_when_every_role_is_trained(capsys, tmp_path, no_work, monkeypatch):
    """Found here: ``train --out ''`` trained into the working folder (Path('') is '.'), and a
    --driver when every role is trained said "no role 'b' here (roles: )"."""
    monkeypatch.chdir(tmp_path)
    usage(capsys, "train", "zipper_v1", "--steps", "100", "--reward-check", "off", "--out", "", needle="--out is empty")
    assert list(tmp_path.iterdir()) == []
    usage(capsys, "train", "zipper_v1", "--steps", "100", "--reward-check", "off", "--driver", "b=compliant",
          "--out", tmp_path / "o", needle=("--driver 'b=compliant'", "every role of zipper_v1 is trained", "--role"))


@pytest.fixture
def pickled_a(tmp_path) -> Path:
    """A copy of the zipper checkpoints whose role a's policy.pt is a pickle (and no numpy twin)."""
    import torch

    agents = tmp_path / "agents"
    for r in ("a", "b", "c"):
        shutil.copytree(ZIP / r, agents / r)
    torch.save({"w": functools.partial(print)}, agents / "a" / "policy.pt")
    (agents / "a" / "policy.npz").unlink(missing_ok=True)
    return agents


def test_a_pickled_checkpoint_is_one_line_in_every_command_that_loads_one(capsys, tmp_path, no_work, pickled_a):
    pt = pickled_a / "a" / "policy.pt"
    ck = f"checkpoint:{pickled_a / 'a'}"
    for cmd in (
        ["stress", "zipper_v1", "--agents", pickled_a, "--episodes", "1", "--quiet", "--out", tmp_path / "s"],
        ["falsify", "zipper_v1", "--controller", "compliant", "--agents", pickled_a, "--budget", "2", "--quiet",
         "--out", tmp_path / "f"],
        ["train", "zipper_v1", "--role", "b", "--steps", "100", "--reward-check", "off", "--driver", f"a={ck}",
         "--driver", "c=compliant", "--out", tmp_path / "t"],
        ["reward-check", "zipper_v1", "--role", "a", "--candidate", ck, "--episodes", "1"],
        ["eval", "zipper_v1", "--agents", tmp_path / "none", "--driver", f"a={ck}", "--episodes", "1"],
    ):
        err = usage(capsys, *cmd, needle=(str(pt), "cannot load weights"))
        assert "weights_only=False" not in err
    assert not (tmp_path / "s" / "stress.json").exists() and not (tmp_path / "f" / "falsify.json").exists()


def fake_plugin(site: Path, sid: str, body: str) -> None:
    mod = f"hostile_edge_{sid}"
    (site / f"{mod}.py").write_text(body)
    info = site / f"hostile_edge_{sid}-0.1.dist-info"
    info.mkdir(parents=True)
    (info / "METADATA").write_text(f"Metadata-Version: 2.1\nName: hostile-edge-{sid}\nVersion: 0.1\n")
    (info / "entry_points.txt").write_text(f"[tscbench.scenarios]\n{sid} = {mod}:Thing\n")


@pytest.mark.parametrize("sid, body, needle", [
    ("edgeexit_v0", "import sys\nsys.exit(0)\n", "SystemExit: 0"),
    ("edgekb_v0", "raise KeyboardInterrupt\n", "KeyboardInterrupt"),
    ("edgemem_v0", "raise MemoryError\n", "MemoryError"),
    ("edgebase_v0", "class Odd(BaseException):\n    pass\nraise Odd('mine')\n", "Odd: mine"),
])
def test_a_plugin_raising_at_import_is_a_usage_error_in_every_command(capsys, tmp_path, monkeypatch, no_work,
                                                                       sid, body, needle):
    """tests/test_hostile_commands.py covers run and eval; here falsify, params, reward-check and train."""
    import sys

    from scenarios import registry

    saved = dict(registry.REGISTRY)
    fake_plugin(tmp_path, sid, body)
    monkeypatch.syspath_prepend(str(tmp_path))
    try:
        for cmd in (["falsify", sid, "--controller", "compliant", "--budget", "2", "--quiet", "--out", tmp_path / "f"],
                    ["params", sid], ["reward-check", sid, "--episodes", "1"],
                    ["train", sid, "--steps", "100", "--reward-check", "off", "--out", tmp_path / "t"]):
            usage(capsys, *cmd, needle=(f"scenario plugin {sid!r} failed to load", f"entry point {sid}", needle))
        # the shipped scenarios still load beside the broken plugin
        assert main(["params", "zipper_v1"]) == 0
        capsys.readouterr()
    finally:
        registry.REGISTRY.clear()
        registry.REGISTRY.update(saved)
        sys.modules.pop(f"hostile_edge_{sid}", None)


# ----------------------------------------------------------------------------- SIGTERM keeps what is done


def test_sigterm_in_falsify_keeps_the_finished_batches(capsys, tmp_path, monkeypatch):
    import signal

    import bench.falsify.search as falsify
    from tsc_core.io.exitstatus import Interrupted
    from tsc_core.io.strictjson import loads_strict

    real, calls = falsify.Evaluator.__call__, []

    def term_in_second_batch(self, points):
        calls.append(1)
        if len(calls) == 2:
            raise Interrupted(signal.SIGTERM)
        return real(self, points)

    monkeypatch.setattr(falsify.Evaluator, "__call__", term_in_second_batch)
    out = tmp_path / "f"
    status = main(["falsify", "zipper_v1", "--controller", "compliant", "--agents", "builtin", "--budget", "6",
                   "--method", "random", "--popsize", "2", "--param", "episode_time=0.2", "--quiet", "--out", str(out)])
    err = capsys.readouterr().err
    assert status == 143 and "SIGTERM" in err and "Traceback" not in err
    doc = loads_strict((out / "falsify.json").read_text())
    assert doc["partial"] is True and doc["evaluations"] == 2
    assert [loads_strict(x)["index"] for x in (out / "falsify.evaluations.jsonl").read_text().splitlines()] == [0, 1]
    assert not (out / ".tscbench.lock").exists()


def test_sigterm_in_train_keeps_the_saved_state_and_the_log(capsys, tmp_path, monkeypatch):
    import signal

    import agents.train_state as train_state
    from tsc_core.io.exitstatus import Interrupted
    from tsc_core.io.strictjson import loads_strict

    real = train_state.save_state

    def term_after_the_save(folder, state):
        real(folder, state)
        raise Interrupted(signal.SIGTERM)

    monkeypatch.setattr(train_state, "save_state", term_after_the_save)
    out = tmp_path / "t"
    status = main(["train", "overtaking_v0", "--steps", "1280", "--num-envs", "4", "--eval-every", "640",
                   "--eval-episodes", "1", "--updates-per-batch", "1", "--state-every", "640", "--reward-check", "off",
                   "--out", str(out)])
    err = capsys.readouterr().err
    assert status == 143 and "SIGTERM" in err and "Traceback" not in err
    assert (out / "state" / "state.pt").is_file()
    assert loads_strict((out / "state" / "state.json").read_text())["counters"]
    for ln in (out / "log.jsonl").read_text().splitlines():
        loads_strict(ln)
    assert not (out / ".tscbench.lock").exists() and not (out / "eval.json").exists()


@pytest.mark.parametrize("cmd", [
    ["eval", "zipper_v1", "--agents", str(ZIP), "--episodes", "1"],
    ["reward-check", "zipper_v1", "--role", "b", "--episodes", "1", "--json"],
])
def test_sigterm_in_eval_and_reward_check_prints_no_half_line(capsys, monkeypatch, cmd):
    """These two print one result at the end (a batch of worlds): stopped, they print nothing on
    stdout (no half JSON line a reader could take for a result) and exit 143."""
    import signal

    import agents.evaluate as evaluate
    from tsc_core.io.exitstatus import Interrupted

    def term(*a, **k):
        raise Interrupted(signal.SIGTERM)

    monkeypatch.setattr(evaluate, "evaluate", term)
    status = main(cmd)
    out, err = capsys.readouterr()
    assert status == 143 and out == "" and "SIGTERM" in err and "Traceback" not in err


# ----------------------------------------------------------------------------- progress of eval, reward-check


def test_eval_and_reward_check_show_progress_on_a_terminal_only(capsys, monkeypatch):
    """eval printed nothing until its one line at the end; now a bar over the batch's decisions on
    stderr, when stderr is a terminal and not --quiet (reward-check's bar likewise: TTY only)."""
    import agents.run_options as run_options

    ev = ["eval", "zipper_v1", "--agents", str(ZIP), "--episodes", "1", "--param", "episode_time=0.3"]
    rc = ["reward-check", "zipper_v1", "--role", "b", "--episodes", "1", "--param", "episode_time=0.2", "--json"]
    for cmd, bar in ((ev, "eval zipper_v1"), (rc, "reward-check zipper_v1")):
        assert main(cmd) in (0, 1)
        out, err = capsys.readouterr()
        assert "%|" not in err  # not a terminal (pytest's capture): no bar
        monkeypatch.setattr(run_options, "_stderr_is_tty", lambda: True)
        assert main(cmd) in (0, 1)
        out_tty, err = capsys.readouterr()
        assert f"{bar}" in err and "%|" in err and out_tty.strip() and "%|" not in out_tty  # the bar goes to stderr
        assert main([*cmd, "--quiet"]) in (0, 1)
        assert "%|" not in capsys.readouterr().err
        monkeypatch.setattr(run_options, "_stderr_is_tty", lambda: False)
