"""``tscbench train --resume DIR`` (issue 21 item 3): a run stopped after its first save and resumed
ends with the same networks, log, evaluations and snapshots, bit for bit, as the run that was never
stopped; a resumed command with other options, or a folder with no saved state, is refused (exit 2)."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import pytest
import torch

import agents.train_state as train_state
from tscbench.cli import main

# 43 collections of 4 worlds x 16 decisions x 5 sim steps; updates from 10,000 sim steps on;
# evaluations at 5,120, 10,240 and 13,760 (the last collection)
RUN = ["train", "overtaking_v0", "--steps", "14000", "--num-envs", "4", "--eval-every", "5000",
       "--eval-episodes", "4", "--final-episodes", "4", "--updates-per-batch", "4", "--reward-check", "off"]


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    root = tmp_path_factory.mktemp("resume")
    whole, stopped = root / "whole", root / "stopped"
    assert main([*RUN, "--state-every", "0", "--out", str(whole)]) == 0  # never saves: saving changes nothing
    assert not (whole / "state").exists()
    write = train_state.save_state
    saves = []

    def save_then_stop(folder, state):
        write(folder, state)
        saves.append(dict(state["counters"]))
        raise KeyboardInterrupt  # Ctrl-C right after the save

    mp = pytest.MonkeyPatch()
    mp.setattr(train_state, "save_state", save_then_stop)
    try:
        # the first save comes at 11,200 sim steps: after 16 updates and 2 evaluations, before the third
        assert main([*RUN, "--state-every", "11000", "--out", str(stopped)]) == 130
    finally:
        mp.undo()
    assert [s["collections"] for s in saves] == [35]
    assert not (stopped / "eval.json").exists() and (stopped / "state" / "state.pt").is_file()
    before = json.loads((stopped / "state" / "state.json").read_text())
    assert main([*RUN, "--resume", str(stopped)]) == 0
    return whole, stopped, before


def _rows(path: Path) -> list[dict]:
    return [{k: v for k, v in r.items() if "wall_s" not in k} for r in csv.DictReader(path.open())]


def _no_wall(x):
    if isinstance(x, dict):
        return {k: _no_wall(v) for k, v in x.items() if k != "wall_s"}
    if isinstance(x, list):
        return [_no_wall(v) for v in x]
    return x


def _weights(path: Path) -> dict[str, torch.Tensor]:
    return torch.load(path, weights_only=True)


def test_a_resumed_run_ends_as_the_run_that_never_stopped(runs):
    whole, stopped, before = runs
    assert before["counters"]["collections"] == 35 and before["evaluations"] == 2
    a, b = _weights(whole / "ego" / "policy.pt"), _weights(stopped / "ego" / "policy.pt")
    assert a.keys() == b.keys() and all(torch.equal(a[k], b[k]) for k in a)  # bit for bit
    assert _rows(whole / "log.csv") == _rows(stopped / "log.csv")  # losses, alpha, rewards, evaluations
    assert len(_rows(stopped / "log.csv")) == 43
    jsonl = [json.loads(line) for line in (stopped / "log.jsonl").read_text().splitlines()]
    assert [r["env_steps"] for r in jsonl] == [int(r["env_steps"]) for r in csv.DictReader((whole / "log.csv").open())]
    ev_a = json.loads((whole / "eval.json").read_text())
    ev_b = json.loads((stopped / "eval.json").read_text())
    assert _no_wall(ev_a) == _no_wall(ev_b)  # the final evaluation, the keep-best choice, the curve's points
    assert ev_b["selected_at_step"] is not None
    for steps in ("5120", "10240", "13760"):  # the snapshots of every evaluation, before and after the stop
        sa = _weights(whole / "snapshots" / steps / "ego" / "policy.pt")
        sb = _weights(stopped / "snapshots" / steps / "ego" / "policy.pt")
        assert all(torch.equal(sa[k], sb[k]) for k in sa)
    state = train_state.load_state(stopped)  # the final save: the whole run, resumable (nothing left to do)
    assert state["counters"]["collections"] == 43 and state["result"]["updates"] == 48
    meta = json.loads((stopped / "ego" / "meta.json").read_text())
    assert meta["training"]["updates"] == 48 and meta["training"]["env_steps"] == 13760


def test_the_state_file_loads_with_weights_only(runs):
    _, stopped, _ = runs
    state = torch.load(stopped / "state" / "state.pt", weights_only=True)
    loss = state["learners"]["ego"]["loss"]
    assert "log_alpha" in loss and any(k.startswith("target_qvalue_network_params") for k in loss)
    assert state["learners"]["ego"]["optim"]["state"]  # Adam's moments (actor, critics, alpha)
    assert set(state["rng"]) == {"torch", "numpy", "python"}


def test_other_options_are_refused_naming_the_option_and_the_file(runs, capsys):
    _, stopped, _ = runs
    capsys.readouterr()
    for extra, needle in ((["--seed", "1"], "--seed is 1 here but 0"), (["--gamma", "0.98"], "--gamma"),
                          (["--param", "other_speed=5"], "--param is 'other_speed=5' here but not given")):
        assert main([*RUN, *extra, "--resume", str(stopped)]) == 2
        err = capsys.readouterr().err
        assert needle in err and str(stopped / "state" / "state.pt") in err and "Traceback" not in err, err
    assert main([*RUN, "--out", str(stopped.parent / "elsewhere"), "--resume", str(stopped)]) == 2
    assert "--out" in capsys.readouterr().err


def test_a_folder_without_a_saved_state_is_refused(tmp_path, capsys):
    (tmp_path / "run").mkdir()
    assert main([*RUN, "--resume", str(tmp_path / "run")]) == 2
    err = capsys.readouterr().err
    assert "--resume" in err and "no saved state" in err and "state.pt" in err
    assert main([*RUN, "--resume", str(tmp_path / "absent")]) == 2
    assert "no such folder" in capsys.readouterr().err
    bad = tmp_path / "bad" / "state"
    bad.mkdir(parents=True)
    (bad / "state.pt").write_bytes(b"not a torch file")
    assert main([*RUN, "--resume", str(tmp_path / "bad")]) == 2
    assert "cannot read the saved state" in capsys.readouterr().err


def test_a_replay_that_does_not_reproduce_the_run_is_refused(runs, tmp_path, capsys):
    _, stopped, _ = runs
    state = train_state.load_state(stopped)
    state["last_batch"]["items"][0][1].add_(1)  # as if the environment had changed since the save
    folder = tmp_path / "changed"
    train_state.save_state(folder, state)
    assert main([*RUN, "--resume", str(folder)]) == 2
    err = capsys.readouterr().err
    assert "does not reproduce the saved run" in err and "Traceback" not in err
