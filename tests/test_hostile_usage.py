"""Hostile usage: bad arguments and output places are usage errors (exit 2) found before the first
episode, with one clear line and no traceback; internal errors exit 4 naming a log; --quiet still
says the result; the accepted spellings work (issue 13)."""

from __future__ import annotations

import errno
import functools
import json
import os
import re
import sys
from pathlib import Path

import pytest

from tsc_core.io import exitstatus as xs
from tscbench.cli import main

ROOT = Path(__file__).resolve().parents[1]
FAST = ["--agents", "builtin", "--param", "episode_time=0.2", "--episodes", "1"]


@pytest.fixture(autouse=True)
def _plain_html(monkeypatch):
    """report.html without per-episode figures (matplotlib is slow; these tests judge the statuses)."""
    import bench.report.document as report_mod

    monkeypatch.setattr(report_mod, "write_report", functools.partial(report_mod.write_report, max_detailed_episodes=0))


def run(capsys, *args: str) -> tuple[int, str, str]:
    status = main(["run", "zipper_v1", *args])
    out, err = capsys.readouterr()
    return status, out, err


@pytest.fixture
def no_episode(monkeypatch):
    """Fails the test if an episode starts: the error must come first."""
    import bench.run as bench

    def boom(self, k):
        raise AssertionError("an episode ran before the usage error was found")

    monkeypatch.setattr(bench.EpisodeRunner, "run", boom)


# ----------------------------------------------------------------------------- exit statuses


def test_exit_status_table_and_precedence():
    assert (xs.EXIT_OK, xs.EXIT_VIOLATED, xs.EXIT_USAGE, xs.EXIT_FAULT, xs.EXIT_INTERNAL, xs.EXIT_INVALID) == tuple(range(6))
    assert (xs.EXIT_SIGINT, xs.EXIT_SIGTERM, xs.EXIT_SIGHUP) == (130, 143, 129)
    assert xs.combine() == 0
    assert xs.combine(0, 5, 1) == 1 and xs.combine(1, 3) == 3 and xs.combine(3, 4) == 4 and xs.combine(4, 2, 0) == 2
    assert xs.combine(0, 5) == 5 and xs.combine(2, 143) == 143
    doc = (ROOT / "docs" / "exit-status.md").read_text()
    for status in xs.NAMES:
        assert re.search(rf"^\| {status} ", doc, flags=re.M), status
    assert "docs/exit-status.md" in (ROOT / "README.md").read_text()


# ----------------------------------------------------------------------------- arguments


@pytest.mark.parametrize(
    "args, needle",
    [
        (["--step-timeout", "0"], "--step-timeout must be"),
        (["--step-timeout", "-1"], "--step-timeout must be"),
        (["--step-timeout", "nan"], "--step-timeout must be"),
        (["--step-timeout", "inf"], "--step-timeout must be"),
        (["--step-timeout", "1e9"], "--step-timeout must be"),
        (["--seed", "-1"], "--seed must be"),
        (["--seed", str(2**64)], "--seed must be"),
        (["--episodes", "0"], "--episodes must be"),
        (["--workers", "0"], "--workers must be"),
        (["--param", "dt=1e-6", "--param", "episode_time=1e6"], "at most 200,000 are allowed"),
        (["--param", "episode_time=nan"], "episode_time"),
        (["--param", "dt"], "--param"),
        (["--param", "dt=0.02", "--param", "dt=0.01"], "given twice"),
        (["--param", "episode_time=0.2,1e6", "--param", "dt=1e-5"], "at most 200,000 are allowed"),
        (["--param", "warp=9"], "unknown parameter"),
        (["--role", "Z"], "no role 'Z'"),
        (["--out", ""], "--out is empty"),
        (["--out", "  "], "--out is empty"),
    ],
)
def test_bad_arguments_are_usage_errors_before_any_episode(capsys, tmp_path, no_episode, args, needle):
    short = [] if any("episode_time" in a for a in args) else ["--param", "episode_time=0.2"]
    full = ["--controller", "builtin:compliant", "--agents", "builtin", "--episodes", "1", *short,
            "--out", str(tmp_path / "o"), *args]
    status, out, err = run(capsys, *full)
    assert status == 2, (out, err)
    assert needle in err and "Traceback" not in err
    assert len(err.strip().splitlines()) == 1, err


@pytest.mark.parametrize(
    "spec, needle",
    [
        ('exec:python3 "unclosed', "No closing quotation"),
        ("exec:", "exec: needs a command"),
        ("exec:   ", "exec: needs a command"),
        ("builtin:nope", "no builtin driver 'nope'"),
        ("checkpoint:/nonexistent/policy.pt", "/nonexistent"),
        ("python:/nonexistent.py:X", "no such file"),
        ("json:NoSuchName", "has no attribute"),
        ("no_such_module_xyz:X", "cannot import module"),
        ("nonsense", "no builtin driver 'nonsense' for zipper_v1 role 'b'"),
        ("python:nonsense", "expected path/to/file.py:NAME or package.module:NAME"),
        ("my_controller.py", "'my_controller.py' is not a driver name"),
        ("my_controller.py:1x", "'1x' is not a Python name"),
        ("mix:compliant+late", "not a controller under test"),
        ("checkpoint:", "checkpoint: needs a folder"),
        (f"checkpoint:{ROOT / 'agents' / 'checkpoints' / 'zipper_v1' / 'a'}", "is for role 'a' of zipper_v1, not role 'b'"),
        (f"checkpoint:{ROOT / 'agents' / 'checkpoints' / 'overtaking_v0' / 'ego'}", "is for overtaking_v0 role 'ego'"),
        ("", "empty"),
    ],
)
def test_bad_controller_specs_are_usage_errors(capsys, tmp_path, no_episode, spec, needle):
    status, out, err = run(capsys, "--controller", spec, *FAST, "--out", str(tmp_path / "o"))
    assert status == 2, (out, err)
    assert needle in err and "Traceback" not in err


# ----------------------------------------------------------------------------- --out


def out_cases(tmp: Path) -> list[tuple[str, str]]:
    (tmp / "afile").write_text("x")
    (tmp / "clash" / "report.json").mkdir(parents=True)
    (tmp / "clash2").mkdir()
    os.symlink(tmp / "nowhere", tmp / "clash2" / "report.html")
    os.symlink(tmp / "loop_a", tmp / "loop_b")
    os.symlink(tmp / "loop_b", tmp / "loop_a")
    os.symlink(tmp / "nowhere", tmp / "dangling")
    return [
        (str(tmp / "afile"), "exists and is not a folder"),
        (str(tmp / "afile" / "sub"), "cannot create the folder"),
        (str(tmp / "clash"), "report.json exists and is not a regular file"),
        (str(tmp / "clash2"), "report.html exists and is not a regular file"),
        (str(tmp / "loop_a"), "cannot resolve the path"),
        (str(tmp / "loop_a" / "x"), "cannot"),
        (str(tmp / "dangling"), "dangling"),
        ("/dev/null", "exists and is not a folder"),
        ("/proc/self/no/such", "cannot create the folder"),
    ]


def test_bad_out_places_are_found_before_the_first_episode(capsys, tmp_path, no_episode):
    for out, needle in out_cases(tmp_path):
        status, _, err = run(capsys, "--controller", "builtin:compliant", *FAST, "--out", out)
        assert status == 2 and needle in err and "Traceback" not in err, (out, err)


@pytest.mark.skipif(os.geteuid() == 0, reason="root may write anywhere")
def test_unwritable_out(capsys, tmp_path, no_episode):
    ro = tmp_path / "ro"
    ro.mkdir()
    ro.chmod(0o555)
    status, _, err = run(capsys, "--controller", "builtin:compliant", *FAST, "--out", str(ro))
    assert status == 2 and "cannot write in the folder" in err


def test_full_disk_mid_run_keeps_the_finished_episodes(capsys, tmp_path, monkeypatch):
    import bench.report.document as report_mod

    real = report_mod.atomic_write
    calls = {"n": 0}

    def flaky(path, data):
        calls["n"] += 1
        if calls["n"] > 1:  # the first partial report.json is written, then the disk is full
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC), str(path))
        real(path, data)

    monkeypatch.setattr(report_mod, "atomic_write", flaky)
    out = tmp_path / "o"
    status, _, err = run(capsys, "--controller", "builtin:compliant", *FAST[:-1], "3", "--out", str(out))
    assert status == 2 and "No space left on device" in err and "Traceback" not in err
    kept = json.loads((out / "report.json").read_text())
    assert kept["run"]["partial"] is True and [e["episode"] for e in kept["episodes"]] == [0]
    assert not [p for p in out.iterdir() if p.name.endswith(".tmp")]  # no half-written file left


# ----------------------------------------------------------------------------- accepted spellings


def test_quiet_prints_the_result_line_and_the_report(capsys, tmp_path):
    out = tmp_path / "o"
    status, printed, err = run(capsys, "--controller", "builtin:compliant", *FAST, "--out", str(out), "--quiet")
    lines = printed.strip().splitlines()
    assert len(lines) == 2, printed
    assert lines[0].startswith("result: ") and f"exit status {status}" in lines[0]
    assert lines[1].startswith(f"report: {out}")
    assert err == ""


def test_role_is_case_insensitive_and_checkpoint_takes_the_file(capsys, tmp_path):
    ckpt = ROOT / "agents" / "checkpoints" / "zipper_v1" / "b"
    results = []
    for i, (role, spec) in enumerate([("b", f"checkpoint:{ckpt}"), ("B", f"checkpoint:{ckpt / 'policy.pt'}")]):
        out = tmp_path / f"o{i}"
        status, _, err = run(capsys, "--controller", spec, "--role", role, *FAST, "--out", str(out), "--quiet")
        assert status in (0, 1), err
        rep = json.loads((out / "report.json").read_text())
        assert rep["episodes"][0]["role_under_test"] == "b"
        results.append(rep["episodes"][0]["charts"])
    assert results[0] == results[1]


def test_examples_readme_python_forms_work(capsys, tmp_path):
    text = (ROOT / "examples" / "README.md").read_text()
    assert "python:path/to/file.py:NAME" in text and "python:package.module:NAME" in text
    mod = tmp_path / "ctrl.py"
    mod.write_text("def brake(observation, info):\n    return [-1.0, 0.0]\n")
    for spec in (f"python:{mod}:brake", f"{mod}:brake"):
        status, _, err = run(capsys, "--controller", spec, *FAST, "--out", str(tmp_path / "o"), "--quiet")
        assert status in (0, 1), err


# ----------------------------------------------------------------------------- internal errors


def test_internal_error_is_exit_4_with_one_line_and_a_log(capsys, tmp_path, monkeypatch):
    import tsc_core

    def bug(*a, **k):
        raise ZeroDivisionError("a planted bug")

    monkeypatch.setattr(tsc_core, "read_csv", bug)
    monkeypatch.setenv("TSCBENCH_LOG_DIR", str(tmp_path / "logs"))
    tr = tmp_path / "t.csv"
    tr.write_text("t,ego.x\n0,1\n")
    status = main(["check", "overtaking", str(tr)])
    _, err = capsys.readouterr()
    assert status == 4
    line = err.strip()
    assert len(line.splitlines()) == 1 and "internal error (a bug" in line and "ZeroDivisionError" in line
    log = Path(line.rsplit("traceback in ", 1)[1])
    assert log.parent == tmp_path / "logs" and "Traceback" in log.read_text() and "a planted bug" in log.read_text()


def test_system_exit_inside_a_command_is_not_success(capsys, monkeypatch, tmp_path):
    import tsc_core

    monkeypatch.setattr(tsc_core, "read_csv", lambda *a, **k: sys.exit(0))
    monkeypatch.setenv("TSCBENCH_LOG_DIR", str(tmp_path))
    tr = tmp_path / "t.csv"
    tr.write_text("t,ego.x\n0,1\n")
    assert main(["check", "overtaking", str(tr)]) == 4
    assert "SystemExit" in capsys.readouterr().err
