"""The oncoming ego's monitored keep charts (stop 40), tested against their definitions on generated
states: ``overtaking_oncoming_clear`` (the rule's consequence as one view), ``overtaking_lane_ego``
(rear axle within 0.5 m of a lane centre) and ``overtaking_pace_ego`` (v >= 5 m/s unless Other is in
Ego's lane band at most 54.5 m ahead, rear axles, while the oncoming car has not passed and is within
20 s x (12 + its speed)). Cars at heading 0, 4.5 m x 1.8 m."""

from __future__ import annotations

import numpy as np

import scenarios
from scenarios.safety import LANE_OVERLAP

SC = scenarios.get("overtaking_oncoming_v0")
N = 4000


def _states(seed: int):
    rng = np.random.default_rng(seed)
    core = scenarios.ScenarioCore(SC, N, SC.params_cls(), external=("ego", "other", "oncoming"))
    core.reset(seed=0)
    xe = rng.uniform(0.0, 200.0, N)
    s = {"ego": {"x": xe, "y": rng.uniform(-3.2, 3.2, N), "v": rng.uniform(0.0, 12.0, N)},
         "other": {"x": xe + rng.uniform(-20.0, 80.0, N), "y": rng.choice([-2.0, 2.0, -0.6], N) + rng.uniform(-0.3, 0.3, N),
                   "v": rng.uniform(0.0, 10.0, N)},
         "oncoming": {"x": xe + rng.uniform(-50.0, 700.0, N), "y": 2.0 + rng.uniform(-0.3, 0.3, N),
                      "v": rng.uniform(0.0, 25.0, N)}}
    for r, d in s.items():
        heading = np.full(N, np.pi) if r == "oncoming" else np.zeros(N)
        core._buf[:, :4, core.role_index[r]] = np.stack([d["x"], d["y"], heading, d["v"]], axis=1)
    return core, s


def _holds(core, chart: str) -> np.ndarray:
    vals, _ = core.compiled[chart].view_values(core.signals)
    return np.broadcast_to(np.asarray(vals[0]).reshape(-1), (N,))


def test_clear_lane_and_pace_hold_where_their_definitions_say():
    core, s = _states(40)
    e, o, c = s["ego"], s["other"], s["oncoming"]
    d = c["x"] - e["x"]
    on_left = e["y"] + 0.9 > 0.0  # the footprint overlaps the left lane [0, 4]
    clear = ~on_left | (d > 25 + 3 * (e["v"] + c["v"])) | (d < -2)
    lane = (np.abs(e["y"] + 2.0) < 0.5) | (np.abs(e["y"] - 2.0) < 0.5)

    def band(r, lo, hi):
        return np.minimum(s[r]["y"] + 0.9, hi) - np.maximum(s[r]["y"] - 0.9, lo) > LANE_OVERLAP

    share = band("ego", -4.0, 0.0) & band("other", -4.0, 0.0) | band("ego", 0.0, 4.0) & band("other", 0.0, 4.0)
    ahead = o["x"] - e["x"]
    pace = (e["v"] >= 5.0) | share & (ahead > 0) & (ahead <= 54.5) & (d > -2) & (d < 20 * (12 + c["v"]))
    edge = np.isclose(e["y"], -0.9, atol=1e-9)  # the footprint touching the line exactly
    for chart, want in (("overtaking_oncoming_clear", clear), ("overtaking_lane_ego", lane),
                        ("overtaking_pace_ego", pace)):
        got = _holds(core, chart)
        assert np.array_equal(got[~edge], want[~edge]), chart
        assert 200 < (~want).sum() < N - 200, chart
