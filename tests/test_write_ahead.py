"""Stop 34's per-step changes are bit for bit: an ``exec:`` program's next ``step`` written as soon as
the core's sample is in (``bench.run.EpisodeRunner.write_ahead``, ``core.step_world(sampled=...)``)
gives the program the same messages and the report the same records as writing it after the step's
terms and records; the shield's shared footprint extents and the protocol's one encoder give the
values of the code they replace."""

from __future__ import annotations

import json
import math
import sys
from pathlib import Path

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st
from report_compare import without_times

import agents.shield as shield
from bench.config import BenchConfig
from bench.run import EpisodeRunner, run_bench
from scenarios.follower import lane_leader_one, rss_brake_one
from scenarios.protocol import encode_message, encode_plain

ROOT = Path(__file__).resolve().parents[1]
FAULTY = ROOT / "examples" / "faulty_controllers.py"

# an exec: program that logs every line it reads and answers a (state-dependent) action
LOGGER = r"""
import json, sys
log = open(sys.argv[1], "a")
for line in sys.stdin:
    log.write(line)
    log.flush()
    msg = json.loads(line)
    if msg["type"] == "hello":
        print(json.dumps({"type": "ready"}), flush=True)
    elif msg["type"] == "step":
        v = msg["state"]["b"]["v"]
        print(json.dumps({"action": [1.0 if v < 12.0 else -1.0, 0.01 * (v - 12.0)]}), flush=True)
    elif msg["type"] == "close":
        break
"""




def _report(tmp_path: Path, name: str, ahead: bool, controller: str, monkeypatch, **kw) -> dict:
    monkeypatch.setattr(EpisodeRunner, "write_ahead", ahead)
    cfg = BenchConfig(scenario="zipper_v1", controller=controller, episodes=kw.pop("episodes", 2), seed=5,
                      params={"episode_time": 1.0}, **kw)
    run_bench(cfg, tmp_path / name, quiet=True, plots="none")
    return without_times(json.loads((tmp_path / name / "report.json").read_text()))


def test_the_program_reads_the_same_messages_and_the_report_is_the_same(tmp_path, monkeypatch):
    # the shipped checkpoint traffic with its shield (drive_ahead), two episodes (a restart of the terms)
    prog, log = tmp_path / "logger.py", tmp_path / "log.jsonl"
    prog.write_text(LOGGER)
    docs, logs = [], []
    for ahead in (False, True):
        docs.append(_report(tmp_path, f"r{ahead}", ahead, f"exec:{sys.executable} {prog} {log}", monkeypatch))
        logs.append(log.read_text())
        log.unlink()
    assert docs[0] == docs[1]
    assert logs[0] == logs[1] and logs[0].count('"type":"step"') >= 2 * 50


def test_a_program_that_crashes_mid_episode_gives_the_same_fault(tmp_path, monkeypatch):
    docs = [_report(tmp_path, f"c{a}", a, f"exec:{sys.executable} {FAULTY} crash 5", monkeypatch, agents="builtin",
                    step_timeout=5.0) for a in (False, True)]
    assert docs[0] == docs[1]
    first = docs[0]["episodes"][0]
    assert first["terminated_reason"] == "fault" and first["faults"][0]["kind"] == "crash"


def test_sampled_is_called_before_the_terms_with_the_steps_end():
    from bench.plan import build_core, plan_run

    plan, built = plan_run(BenchConfig(scenario="zipper_v1", controller="builtin:compliant", episodes=1,
                                       params={"episode_time": 1.0}))
    built.close()
    core, ref = build_core(plan), build_core(plan)
    for c in (core, ref):
        c.reset(seed=3)
    seen = []
    a = np.zeros((1, 1, 2))
    while True:
        ends = core.step_world(a, lambda term, trunc: seen.append((float(core.t[0]), term, trunc)))
        assert ref.step_world(a) == ends and seen[-1] == (float(core.t[0]), *ends)
        assert core.world_values() == ref.world_values() and core._buf.tobytes() == ref._buf.tobytes()
        if any(ends):
            break
    assert len(seen) == 50 and seen[-1][2]  # 1 s of 0.02 s steps, the last one truncated


coord = st.floats(-400.0, 400.0, allow_nan=False, width=64)
lat = st.one_of(st.floats(-6.0, 6.0), st.sampled_from([-2.0, 0.0, 2.0, 1.9, 2.1]))
speed = st.one_of(st.floats(0.0, 40.0), st.sampled_from([0.0, 5.0, 15.0]))


class _World:
    def __init__(self, x, y, h, v, length, width):
        self.x, self.y, self.heading, self.v = (np.array([c]) for c in (x, y, h, v))
        self.length, self.width = np.array([length]), np.array([width])


@settings(max_examples=200, deadline=None)
@given(st.integers(2, 5).flatmap(lambda n: st.tuples(*(st.lists(s, min_size=n, max_size=n) for s in (
    coord, lat, st.floats(-0.6, 0.6), speed, st.sampled_from([4.5, 0.0, 3.0]), st.sampled_from([1.8, 2.0]))))),
    st.floats(-8.0, 5.0), st.sampled_from([0.0, 2.0]))
def test_the_shared_extents_give_each_followers_own_response(cols, accel, gap):
    x, y, h, v, length, width = cols
    world = _World(x, y, h, v, length, width)
    state = [list(x), list(y), list(h), list(v)]
    cos, sin = np.cos(world.heading).tolist()[0], np.sin(world.heading).tolist()[0]
    shield.EXTENTS_CACHE.clear()
    for i in range(len(x)):  # every follower of one world and state: the first computes, the others share
        g, j = lane_leader_one(x, y, cos, sin, length, width, i, shield.LANES)
        out, hit = rss_brake_one(g, v[i], v[j if j > 0 else 0], accel, standstill_gap=gap)
        assert shield.rss_response_one(world, i, state, accel, shield.LANES, gap) == (out, hit and out < accel)
    assert shield.EXTENTS_CACHE["last"][0] is world


def test_a_changed_state_or_world_is_not_shared():
    world = _World([0.0, 20.0], [-2.0, -2.0], [0.0, 0.0], [10.0, 0.0], [4.5, 4.5], [1.8, 1.8])
    state = [[0.0, 20.0], [-2.0, -2.0], [0.0, 0.0], [10.0, 0.0]]
    shield.EXTENTS_CACHE.clear()
    near = shield.rss_response_one(world, 0, state, 1.0)
    assert near[1]  # 15.5 m behind a standing car at 10 m/s: the RSS brake
    state[0][1] = 500.0  # the same list, changed in place (and the world's array with it)
    world.x[0, 1] = 500.0
    assert shield.rss_response_one(world, 0, state, 1.0) == (1.0, False)
    other = _World([0.0, 20.0], [-2.0, -2.0], [0.0, 0.0], [10.0, 0.0], [4.5, 4.5], [1.8, 1.8])
    assert shield.rss_response_one(other, 0, _state(other), 1.0) == near
    assert shield.rss_response_one(world, 0, state, math.nan) is None  # a nan action: the numpy shield


def _state(w):
    return [w.x[0].tolist(), w.y[0].tolist(), w.heading[0].tolist(), w.v[0].tolist()]


def test_the_encoder_writes_json_dumps_bytes():
    msg = {"type": "step", "episode": 3, "t": 0.1 + 0.2, "observation": [1e-300, -0.0, 3.0, 0.30000001192092896],
           "state": {"b": {"x": 1.5, "name": "é"}}, "none": None, "flag": True}
    want = json.dumps(msg, separators=(",", ":"), ensure_ascii=True, allow_nan=False).encode() + b"\n"
    assert encode_plain(msg) == want == encode_message(msg)
    odd = {"type": "step", "observation": np.array([1.0, np.nan], dtype=np.float32), "t": np.float64(2.0)}
    assert encode_plain(odd) == encode_message(odd) == b'{"type":"step","observation":[1.0,null],"t":2.0}\n'
