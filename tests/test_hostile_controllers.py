"""Hostile controllers, exec and in-process: every fault is recorded, the run goes on, the report has
every episode, the exit status says what happened, and no process of a controller outlives the
run (issue 13). The controllers are in ``tests/hostile_controllers.py``.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from scenarios.external import ExecController, PythonController, load_python_spec
from scenarios.process import group_members
from tscbench.cli import main

ROOT = Path(__file__).resolve().parents[1]
HC = ROOT / "tests" / "hostile_controllers.py"
FAST = ["--agents", "builtin", "--param", "episode_time=0.4", "--quiet"]
HELLO = {"scenario": "t", "role": "b", "dt": 0.1, "observation_names": [], "action_low": [-1.0, -0.5],
         "action_high": [1.0, 0.5], "regions": {}}


@pytest.fixture(autouse=True)
def _plain_html(monkeypatch):
    """In-process runs: report.html without the per-episode figures (matplotlib takes ~1.5 s per
    episode, and these tests judge report.json); subprocess runs write the full report."""
    import functools

    import bench.report.document as report_mod

    monkeypatch.setattr(report_mod, "write_report", functools.partial(report_mod.write_report, max_detailed_episodes=0))


def alive(pids: list[int]) -> list[int]:
    """The pids that still run (a zombie counts as gone)."""
    out = []
    for p in pids:
        try:
            state = Path(f"/proc/{p}/stat").read_text().rsplit(")", 1)[1].split()[0]
        except (OSError, IndexError):
            continue
        if state != "Z":
            out.append(p)
    return out


def pids_in(pidfile: Path) -> list[int]:
    return [int(x) for x in pidfile.read_text().split()] if pidfile.exists() else []


def assert_none_left(pidfile: Path, expected_at_least: int) -> None:
    pids = pids_in(pidfile)
    assert len(pids) >= expected_at_least, pids
    deadline = time.monotonic() + 3.0
    while alive(pids) and time.monotonic() < deadline:
        time.sleep(0.05)
    assert not alive(pids), f"left running: {alive(pids)} of {pids}"


def report(out: Path) -> dict:
    return json.loads((out / "report.json").read_text())


def assert_complete(out: Path, episodes: int) -> dict:
    rep = report(out)
    assert [e["episode"] for e in rep["episodes"]] == list(range(episodes))
    assert not rep["run"].get("partial")
    assert (out / "report.html").is_file()
    return rep


def faults(rep: dict) -> list[list[str]]:
    return [[f["kind"] for f in e["faults"]] for e in rep["episodes"]]


def exec_spec(mode: str, pidfile: Path) -> str:
    return f"exec:{sys.executable} {HC} {mode} {pidfile}"


def tscbench(*args: str, timeout: float = 60) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "tscbench", *args], cwd=ROOT, capture_output=True, text=True,
                          timeout=timeout)


# ----------------------------------------------------------------------------- in-process


@pytest.mark.parametrize(
    "name, expect",
    [
        ("ExitInAct", [["exception"], []]),
        ("GeneratorExitInReset", [["exception"], ["exception"]]),
        ("SystemExitInInit", [["start_failed"], ["start_failed"]]),
        ("returns_garbage", [["malformed"], ["malformed"]]),
        ("returns_huge_int", [["non_finite"], ["non_finite"]]),
        ("returns_poisoned_list", [["malformed"], ["malformed"]]),
    ],
)
def test_in_process_base_exceptions_are_faults_and_the_run_goes_on(tmp_path, capsys, name, expect):
    out = tmp_path / "out"
    status = main(["run", "zipper_v1", "--controller", f"{HC}:{name}", "--episodes", "2", "--out", str(out), *FAST])
    assert status == 3
    printed = capsys.readouterr().out
    assert "exit status 3" in printed and f"report: {out}" in printed
    rep = assert_complete(out, 2)
    assert faults(rep) == expect
    if name == "ExitInAct":
        assert "SystemExit: 0" in rep["episodes"][0]["faults"][0]["message"]
        assert rep["episodes"][0]["faults"][0]["t"] > 0


@pytest.mark.parametrize(
    "body, needle",
    [
        ("import sys\nsys.exit(0)\n", "SystemExit: 0"),
        ("def broken(:\n", "SyntaxError"),
        ("raise KeyboardInterrupt\n", "KeyboardInterrupt"),
        ("class X(BaseException):\n    pass\nraise X('odd')\n", "X: odd"),
    ],
)
def test_module_that_fails_at_import_is_a_usage_error_before_any_episode(tmp_path, capsys, body, needle):
    """Issue 25 item 4: whatever a Python controller's import raises (sys.exit(), a SyntaxError,
    a KeyboardInterrupt of its own) is bad input: exit 2, one line naming the spec and the file,
    before any episode, and the report already in --out is kept."""
    mod = tmp_path / "ctrl.py"
    mod.write_text(body)
    out = tmp_path / "out"
    out.mkdir()
    (out / "report.json").write_text('{"old": true}')
    status = main(["run", "zipper_v1", "--controller", f"python:{mod}:Anything", "--episodes", "3",
                   "--out", str(out), *FAST])
    captured = capsys.readouterr()
    assert status == 2, captured.err
    err = captured.err.strip()
    assert len(err.splitlines()) == 1 and "Traceback" not in err, err
    assert f"python:{mod}:Anything" in err and needle in err and f"{mod}:" in err, err
    assert (out / "report.json").read_text() == '{"old": true}'
    assert not (out / "report.episodes.jsonl").exists() and not (out / ".tscbench.lock").exists()


def test_a_real_ctrl_c_during_the_import_still_interrupts(tmp_path, capsys):
    import signal

    mod = tmp_path / "slow.py"
    mod.write_text("import os, signal\nos.kill(os.getpid(), signal.SIGINT)\n")
    # Python turns SIGINT into KeyboardInterrupt only where its parent did not ignore it (a CI job
    # started in the background of a non-interactive shell inherits SIG_IGN): install the default
    # handler for this test, as an interactive terminal has it
    old = signal.signal(signal.SIGINT, signal.default_int_handler)
    try:
        status = main(["run", "zipper_v1", "--controller", f"python:{mod}:Anything", "--out", str(tmp_path / "o"), *FAST])
    finally:
        signal.signal(signal.SIGINT, old)
    assert status == 130 and "interrupted" in capsys.readouterr().err


def test_base_exception_in_end_and_close_is_contained():
    ctrl = load_python_spec(f"{HC}:BaseExceptionInEnd")
    ctrl.start(HELLO)
    for ep in range(2):
        ctrl.reset({"episode": ep, "seed": ep})
        assert ctrl.act([0.0], {"t": 0.0}).tolist() == [0.0, 0.0]
        ctrl.end(ep, {})
    ctrl.close()  # raises Weird inside: swallowed


def test_keyboard_interrupt_is_not_a_fault():
    def ctrl_c(observation, info):
        raise KeyboardInterrupt

    ctrl = PythonController(ctrl_c)
    ctrl.start(HELLO)
    ctrl.reset({"episode": 0})
    with pytest.raises(KeyboardInterrupt):
        ctrl.act([0.0], {"t": 0.0})


# ----------------------------------------------------------------------------- exec: process groups


@pytest.mark.parametrize(
    "mode, status, kinds, n_pids",
    [
        ("grandchild_close0", 1, [[], []], 2),
        ("crash_holding", 3, [["crash"], ["crash"]], 3),
        ("fork_bomb_lite", 3, [["timeout"], ["timeout"]], 12),
        ("stop_self", 3, [["timeout"], ["timeout"]], 2),
        ("exit0_child_holds", 3, [["early_exit"], ["early_exit"]], 4),
    ],
)
def test_no_process_of_the_group_outlives_the_run_in_process(tmp_path, capsys, mode, status, kinds, n_pids):
    pidfile = tmp_path / "pids"
    out = tmp_path / "out"
    assert main(["run", "zipper_v1", "--controller", exec_spec(mode, pidfile), "--episodes", "2",
                 "--out", str(out), *FAST]) == status
    assert f"exit status {status}" in capsys.readouterr().out
    rep = assert_complete(out, 2)
    assert faults(rep) == kinds
    if mode == "crash_holding":
        msg = rep["episodes"][0]["faults"][0]["message"]
        assert "exited with status 1" in msg
    assert_none_left(pidfile, n_pids)


def test_crash_while_a_grandchild_holds_the_pipes_is_a_crash_not_a_timeout(tmp_path):
    pidfile = tmp_path / "pids"
    ctrl = ExecController([sys.executable, str(HC), "crash_holding", str(pidfile)], step_timeout=5.0)
    assert ctrl.start(HELLO)
    ctrl.reset({"episode": 0, "seed": 0})
    t0 = time.monotonic()
    for k in range(3):
        ctrl.act([0.0], {"t": 0.1 * k})
    assert time.monotonic() - t0 < 2.0  # noticed at once, not after the 5 s step timeout
    assert [f.kind for f in ctrl.episode_faults()] == ["crash"]
    pgid = pids_in(pidfile)[0]
    ctrl.close()
    assert_none_left(pidfile, 2)
    assert not group_members(pgid)


def test_group_is_killed_at_close_even_after_the_leader_exited(tmp_path):
    pidfile = tmp_path / "pids"
    ctrl = ExecController([sys.executable, str(HC), "grandchild_close0", str(pidfile)])
    assert ctrl.start(HELLO)
    ctrl.reset({"episode": 0, "seed": 0})
    ctrl.act([0.0], {"t": 0.0})
    ctrl.end(0, {})
    ctrl.close()
    assert_none_left(pidfile, 2)


def test_setsid_escapee_is_killed_by_the_command(tmp_path):
    pidfile = tmp_path / "pids"
    out = tmp_path / "out"
    proc = tscbench("run", "zipper_v1", "--controller", exec_spec("setsid_escapee", pidfile), "--episodes", "2",
                    "--out", str(out), *FAST)
    assert proc.returncode == 1, proc.stderr
    assert_complete(out, 2)
    assert_none_left(pidfile, 2)


# ----------------------------------------------------------------------------- signals


def wait_for(cond, timeout: float = 60.0) -> None:
    deadline = time.monotonic() + timeout
    while not cond():
        assert time.monotonic() < deadline, "timed out waiting"
        time.sleep(0.05)


def default_signals() -> None:
    """In the child: the dispositions of an interactive terminal. tscbench keeps a signal that its
    parent ignores ignored (as under nohup), and a test runner started in the background (``cmd &``,
    ``nohup``) passes SIGINT / SIGHUP down ignored, so the run under test must get them back."""
    for s in (signal.SIGINT, signal.SIGHUP, signal.SIGTERM):
        signal.signal(s, signal.SIG_DFL)


def episodes_in(out: Path) -> int:
    try:
        return len(report(out)["episodes"])
    except (OSError, ValueError):
        return 0


@pytest.mark.parametrize(("sig", "status", "name"), [(signal.SIGTERM, 143, "SIGTERM"), (signal.SIGHUP, 129, "SIGHUP"),
                                                     (signal.SIGINT, 130, "interrupted")])
def test_signals_keep_the_partial_report_and_kill_the_controller(tmp_path, sig, status, name):
    pidfile = tmp_path / "pids"
    out = tmp_path / "out"
    proc = subprocess.Popen(
        [sys.executable, "-m", "tscbench", "run", "zipper_v1", "--controller", exec_spec("slow", pidfile),
         "--episodes", "50", "--out", str(out), *FAST], cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
        text=True, preexec_fn=default_signals,
    )
    try:
        wait_for(lambda: episodes_in(out) >= 1)
        proc.send_signal(sig)
        _, err = proc.communicate(timeout=60)  # generous: the partial report is written first, on a loaded machine too
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == status, err
    assert name in err and "Traceback" not in err
    rep = report(out)
    assert rep["run"]["partial"] is True and 1 <= len(rep["episodes"]) < 50
    assert [e["episode"] for e in rep["episodes"]] == list(range(len(rep["episodes"])))
    assert_none_left(pidfile, 1)


def test_sigterm_with_workers_kills_every_controller(tmp_path):
    pidfile = tmp_path / "pids"
    out = tmp_path / "out"
    proc = subprocess.Popen(
        [sys.executable, "-m", "tscbench", "run", "zipper_v1", "--controller", exec_spec("ignore_term", pidfile),
         "--episodes", "50", "--workers", "2", "--out", str(out), *FAST], cwd=ROOT, stdout=subprocess.PIPE,
        stderr=subprocess.PIPE, text=True, preexec_fn=default_signals,
    )
    try:
        wait_for(lambda: len(pids_in(pidfile)) >= 2, timeout=120)  # one controller per worker
        time.sleep(0.3)
        proc.send_signal(signal.SIGTERM)
        _, err = proc.communicate(timeout=30)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 143, err
    assert_none_left(pidfile, 2)
    assert not os.path.exists(out / "report.json") or report(out)["run"]["partial"] is True
