"""``tscbench falsify --ray`` (issue 22): the batches on Ray actors give ``--workers 1``'s results bit
for bit; a bad address and the combinations that make no sense are refused with exit status 2.

Ray starts slowly, so one test starts it: falsify's own local instance (``--ray`` with no
address), which the run stops again. The refusals need no Ray.
"""

from __future__ import annotations

import json
import socket

import pytest

from tscbench.cli import main

CTRL = "tests/falsify_controllers.py"
FIX = "a.x=80,a.y=-2,a.heading=0,a.v=13,b.y=2,b.heading=0,c.x=25,c.y=-2,c.heading=0,c.v=12"
ARGS = ["falsify", "zipper_v1", "--controller", f"{CTRL}:CornerB", "--agents", "builtin", "--param", "episode_time=10",
        "--param", "action_repeat=2", "--budget", "4", "--popsize", "2", "--method", "random", "--fix", FIX, "--range", "b.x=58.9:60",
        "--range", "b.v=14.5:15", "--seed", "0", "--quiet"]


def _closed_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.mark.parametrize("extra, words", [
    (["--ray", f"127.0.0.1:{_closed_port()}"], "no Ray cluster answers at 127.0.0.1:"),
    (["--ray", "nonsense"], "expected HOST:PORT, ray://HOST:PORT, auto, local"),
    (["--ray", "ray://host:99999"], "expected HOST:PORT"),
    (["--ray", "--workers", "2"], "--ray with --workers 2"),
    (["--ray", "--lockstep", "2"], "--lockstep 2 with --ray"),
    (["--workers", "2", "--lockstep", "2"], "--lockstep 2 with --workers 2"),
])
def test_falsify_ray_refusals_exit_2_before_any_work(tmp_path, capsys, extra, words):
    out = tmp_path / "o"
    assert main([*ARGS, "--out", str(out), *extra]) == 2
    err = capsys.readouterr().err
    assert err.startswith("tscbench falsify: ") and words in err, err
    assert not out.exists()


def _deterministic(doc: dict) -> dict:
    doc = {k: v for k, v in doc.items() if k != "run"}  # run: wall time, workers, ray
    doc["evaluations_list"] = [{k: v for k, v in e.items() if k != "wall_s"} for e in doc["evaluations_list"]]
    return doc


@pytest.mark.slow  # Ray's start and its actors' imports: about 70 s on 2 busy cores, most of it Ray
def test_falsify_on_a_local_ray_gives_the_results_of_one_process(tmp_path, capsys, monkeypatch):
    ray = pytest.importorskip("ray")
    import bench.falsify.search as search
    from bench.falsify.outputs import json_ready
    from tsc_core.io.strictjson import dumps_strict

    assert not ray.is_initialized()
    monkeypatch.setenv("RAY_worker_niceness", "0")  # Ray's default (15) starves the actors on a busy machine
    journals: dict[str, list[dict]] = {}
    real = search.write_journal

    def keep(fh, results):  # the journal is removed once falsify.json is written: keep its lines here
        real(fh, results)
        lines = [json.loads(dumps_strict(json_ready({k: v for k, v in r.items() if k != "record"}))) for r in results]
        journals.setdefault(fh.name, []).extend({k: v for k, v in ln.items() if k != "wall_s"} for ln in lines)

    monkeypatch.setattr(search, "write_journal", keep)
    one, on_ray = tmp_path / "one", tmp_path / "ray"
    assert main([*ARGS, "--out", str(one)]) == 1
    assert main([*ARGS, "--out", str(on_ray), "--ray"]) == 1
    assert not ray.is_initialized()  # the local instance it started is stopped again
    a, b = (json.loads((d / "falsify.json").read_text()) for d in (one, on_ray))
    assert a["run"]["ray"] is None and b["run"]["ray"] == ""
    assert _deterministic(a) == _deterministic(b)
    assert a["evaluations"] == 4 and a["counterexample_evaluations"] >= 1
    ja, jb = (journals[str(d / "falsify.evaluations.jsonl")] for d in (one, on_ray))
    assert len(ja) == 4 and ja == jb
    for d in (one, on_ray):
        assert [p.name for p in (d / "counterexamples").iterdir()] == ["cx-000"]
    assert (one / "counterexamples" / "cx-000" / "trace.csv").read_bytes() == \
        (on_ray / "counterexamples" / "cx-000" / "trace.csv").read_bytes()
    capsys.readouterr()
