"""Hostile inputs, stop 32 (issue 25): cases the other hostile suites do not cover, each found
breaking here first (docs/results.md, "Hostile inputs, stop 32").

- a checkpoint whose ``policy.pt`` is a FIFO blocked ``run``/``eval``/``stress`` for ever (the
  numpy twin's digest and torch.load read it); a folder in its place said only "Is a directory";
- a truncated ``policy.pt`` said "cannot load weights: Invalid argument" (torch's zip reader);
- ``check`` with a file name longer than the file system allows was an internal error (exit 4);
- a message that echoes a hostile input (a 100,000-character scenario name, ``--reward-spec``,
  path or option value) was written whole to stderr: 100 KB to 600 KB on one line.
"""

from __future__ import annotations

import os
import shutil
import threading
from pathlib import Path

import pytest

from tscbench.cli import MAX_MESSAGE_CHARS, main

ROOT = Path(__file__).resolve().parents[1]
ZIP = ROOT / "agents" / "checkpoints" / "zipper_v1"


def _run_in_thread(argv: list[str], timeout: float = 120.0) -> int:
    got: list[int] = []
    t = threading.Thread(target=lambda: got.append(main(argv)), daemon=True)
    t.start()
    t.join(timeout)
    if t.is_alive():
        pytest.fail(f"{argv[0]} blocked (still running after {timeout:g} s)")
    return got[0]


@pytest.mark.parametrize("kind", ["fifo", "folder"])
def test_a_checkpoint_file_that_is_not_a_regular_file_is_refused_without_blocking(tmp_path, capsys, kind):
    agents = tmp_path / "agents"
    shutil.copytree(ZIP, agents)
    for name in ("policy.pt", "policy.npz"):
        f = agents / "a" / name
        if f.exists():
            f.unlink()
        os.mkfifo(f) if kind == "fifo" else f.mkdir()
    status = _run_in_thread(["eval", "zipper_v1", "--agents", str(agents), "--episodes", "1", "--quiet",
                             "--param", "episode_time=0.2"])
    err = capsys.readouterr().err
    assert status == 2, err
    what = "a FIFO" if kind == "fifo" else "a folder"
    assert f"{agents / 'a' / 'policy.pt'}: cannot load weights: not a regular file but {what}" in err, err


def test_a_truncated_checkpoint_gets_one_line_of_ours(tmp_path):
    from agents.policy import CheckpointError, load_state_dict

    folder = tmp_path / "b"
    folder.mkdir()
    data = (ZIP / "b" / "policy.pt").read_bytes()
    (folder / "policy.pt").write_bytes(data[: len(data) // 2])
    with pytest.raises(CheckpointError) as err:
        load_state_dict(folder)
    assert str(err.value) == (f"{folder / 'policy.pt'}: cannot load weights: not a complete torch file (truncated or"
                              " corrupt: the zip archive cannot be read)")


def test_check_and_draw_with_a_file_name_too_long_exit_2_naming_it(tmp_path, capsys):
    long = str(tmp_path / ("d" * 5000))
    assert main(["check", long, "x.csv"]) == 2  # was exit 4: Path.exists() raised ENAMETOOLONG
    err = capsys.readouterr().err
    assert err.startswith(f"tscbench check: {long[:200]}") and "File name too long" in err, err[:300]
    chart = str(ROOT / "tsc_core" / "charts" / "zipper_rule.yaml")
    assert main(["check", chart, long + ".csv"]) == 2
    assert "cannot read the file: File name too long" in capsys.readouterr().err
    assert main(["draw", chart, "--out", long + ".svg"]) == 2
    assert "File name too long" in capsys.readouterr().err


@pytest.mark.parametrize("argv, start, end", [
    (["params", "z" * 100_000], "tscbench params: unknown scenario 'zzz", "(known: overtaking_oncoming_v0, overtaking_v0,"
                                                                         " zipper_v1)\n"),
    (["reward-spec", "zipper_v1", "b=" + "(" * 10_000 + "zipper_b" + ")" * 10_000], "tscbench reward-spec: ", ")\n"),
    (["stress", "zipper_v1", "--behaviour", "x" * 100_000], "tscbench stress: unknown behaviour(s) xxx", ")\n"),
    (["run", "zipper_v1", "--controller", "compliant", "--role", "r" * 100_000], "tscbench run: zipper_v1 has no role",
     "(roles: a, b, c)\n"),
], ids=["params", "reward-spec", "stress", "run"])
def test_a_message_that_echoes_a_huge_input_is_cut_in_its_middle(tmp_path, capsys, argv, start, end):
    assert main([*argv, *(["--out", str(tmp_path / "o")] if argv[0] in ("run", "stress") else [])]) == 2
    err = capsys.readouterr().err
    assert len(err) < MAX_MESSAGE_CHARS + 100, len(err)
    assert err.startswith(start) and err.endswith(end), (err[:100], err[-100:])
    assert " characters left out) ... " in err
    assert not (tmp_path / "o").exists()


def test_short_messages_are_untouched(capsys):
    assert main(["params", "nonesuch"]) == 2
    assert capsys.readouterr().err == ("tscbench params: unknown scenario 'nonesuch' (known: overtaking_oncoming_v0,"
                                       " overtaking_v0, zipper_v1)\n")


def test_a_trace_with_times_near_the_float_limit_is_refused_naming_the_row(tmp_path, capsys):
    """t = 5e307, 1.7e308: the monitors' step past the last sample overflowed ("the trace ends at
    t=inf s") and a 309-digit time was printed."""
    src = (ROOT / "examples" / "traces" / "overtaking_ok.csv").read_text().splitlines()
    rows = [",".join([t, *r.split(",")[1:]]) for t, r in zip(("5e307", "1.7e308"), src[1:3])]
    trace = tmp_path / "far.csv"
    trace.write_text("\n".join([src[0], *rows]) + "\n")
    assert main(["check", "overtaking", str(trace)]) == 2
    err = capsys.readouterr().err
    assert err == f"tscbench check: {trace}:2: column 't': a time of 5e+307 s: times must be within +-1e+09 s\n", err
