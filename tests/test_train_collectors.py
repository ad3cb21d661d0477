"""``tscbench train --collector-workers N`` and ``--ray`` (issue 21 item 3, :mod:`agents.collectors`):
two runs with two worker processes and the same seed give the same networks and log, bit for bit;
a run on a local Ray instance trains and writes its checkpoint; bad combinations exit 2 before any
work. (The default, one collector in this process, is pinned by tests/test_train_resume.py.)"""

from __future__ import annotations

import csv
import json
from pathlib import Path

import pytest
import torch

from tscbench.cli import main

# 33 collections of 4 worlds x 16 decisions x 5 sim steps; updates after the last 2 (from 10,000 on)
RUN = ["train", "overtaking_v0", "--steps", "10600", "--num-envs", "4", "--eval-every", "10000",
       "--eval-episodes", "2", "--final-episodes", "2", "--updates-per-batch", "4", "--reward-check", "off"]


def _rows(path: Path) -> list[dict]:
    return [{k: v for k, v in r.items() if "wall_s" not in k} for r in csv.DictReader(path.open())]


def _weights(folder: Path) -> dict[str, torch.Tensor]:
    return torch.load(folder / "ego" / "policy.pt", weights_only=True)


def test_two_worker_processes_same_seed_same_run(tmp_path):
    a, b = tmp_path / "a", tmp_path / "b"
    for out in (a, b):
        assert main([*RUN, "--collector-workers", "2", "--out", str(out)]) == 0
    rows = _rows(a / "log.csv")
    assert rows == _rows(b / "log.csv")
    assert len(rows) == 33 and int(rows[-1]["updates"]) == 8
    wa, wb = _weights(a), _weights(b)
    assert wa.keys() == wb.keys() and all(torch.equal(wa[k], wb[k]) for k in wa)
    ea, eb = (json.loads((d / "eval.json").read_text()) for d in (a, b))
    assert ea["final"] == eb["final"]
    assert not (a / "state").exists()  # runs with workers save no state (--resume replays in one process)


@pytest.fixture(scope="module")
def local_ray():
    ray = pytest.importorskip("ray")
    mp = pytest.MonkeyPatch()
    mp.setenv("RAY_worker_niceness", "0")  # Ray's default (15) starves the actors on a busy machine
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
    yield ray
    ray.shutdown()
    mp.undo()


def test_train_on_a_local_ray_instance(tmp_path, local_ray):
    out = tmp_path / "ray"
    assert main([*RUN, "--ray", "--out", str(out)]) == 0
    rows = _rows(out / "log.csv")
    assert len(rows) == 33 and int(rows[-1]["updates"]) == 8
    assert {"ego/loss_qvalue", "eval/success_rate"} <= set(rows[-1])
    assert (out / "ego" / "policy.pt").is_file() and (out / "eval.json").is_file()
    assert local_ray.is_initialized()  # the instance it found is left running for its owner


@pytest.mark.parametrize("extra, words", [
    (["--collector-workers", "0"], "--collector-workers"),
    (["--collector-workers", "3"], "--num-envs 4 is not a multiple of --collector-workers 3"),
    (["--collector-workers", "2", "--resume", "nowhere"], "--resume with --collector-workers 2"),
    (["--ray", "--resume", "nowhere"], "--resume with --ray local"),
])
def test_bad_collector_options_exit_2_before_any_work(tmp_path, capsys, extra, words):
    out = tmp_path / "out"
    args = [*RUN, *extra] if "--resume" in extra else [*RUN, *extra, "--out", str(out)]
    assert main(args) == 2
    err = capsys.readouterr().err
    assert err.startswith("tscbench train: ") and words in err, err
    assert not out.exists()
