"""Outside anchors for the benchmarks: highway-env's step rate and rtamt's offline STL monitor.

These put our own numbers next to well-known tools doing the closest equivalent job. They need
the extra packages of ``scripts/requirements-bench.txt`` (``pip install -r
scripts/requirements-bench.txt``); each function returns None when its package is missing, and
no library module imports this file.

- :func:`bench_highway_env`: highway-env's ``highway-v0`` set up like our overtaking scenario
  (2 lanes, one controlled and one other vehicle, continuous acceleration + steering, 50 Hz
  simulation and policy, no rendering), stepped with random actions.
- :func:`bench_rtamt_overtaking`: rtamt's offline discrete-time STL monitor of the formula closest
  to the overtaking chart A -> B -> C -> D -> E, timed over a given trace.

Run ``python scripts/anchors.py`` to print both as JSON (with a synthetic compliant overtaking
trace of 2000 samples at 50 Hz for rtamt). scripts/ is not a package: the benchmarks import this
file as ``from anchors import ...``, which works because ``python scripts/NAME.py`` puts the
script's own folder first on ``sys.path`` (from any working directory, no path set-up).
"""

from __future__ import annotations

import argparse
import importlib.util
import json
import time

import numpy as np

# The overtaking chart's five invariants (tsc_core/charts/overtaking.yaml), right lane y in
# (-4, 0), left lane y in (0, 4), over the variables ego_x, ego_y, other_x (rtamt names cannot
# contain dots; the trace's "ego.x" etc. are renamed).
_RIGHT = "(ego_y > -4.0) and (ego_y < 0.0)"
_ROAD = "(ego_y > -4.0) and (ego_y < 4.0)"
_LEFT = "(ego_y > 0.0) and (ego_y < 4.0)"
OVERTAKING_NODES = {
    "A": f"(other_x - ego_x > 50.0) and {_RIGHT}",
    "B": f"(other_x - ego_x > 0.0) and {_ROAD}",
    "C": _LEFT,
    "D": f"(other_x - ego_x < 0.0) and {_ROAD}",
    "E": f"(other_x - ego_x < -50.0) and {_RIGHT}",
}


def overtaking_stl() -> str:
    """The STL formula closest to ``seq(A, B, C, D, E)`` over a whole trace.

    ``A and (A until (B and (B until (C and (C until (D and (D until (E and always E))))))))``

    rtamt's discrete-time ``p until q`` holds at sample i iff q holds at some j >= i and p at every
    sample of [i, j) (non-strict: j = i allowed, p need not hold at j). Against the TSC semantics
    of docs/design.md sec. 2 this differs in three ways:

    - Segments may overlap by one sample: with j = i the formula accepts ``B and C`` at a single
      sample as the whole B phase, so a trace may skip B (or C, D) when the neighbouring
      invariants hold together at the switching sample. TSC wants disjoint nonempty segments;
      the STL formula accepts a superset of the TSC traces (equal when consecutive invariants are
      exclusive at the switch).
    - The verdict is a robustness sign: rtamt's ``>``/``<`` give margin ``a - b`` whatever the
      strictness, so a margin of exactly 0 is neither clearly satisfied nor violated, while a
      TSC atom with ``>`` is false at equality.
    - Only the whole-trace value at sample 0 is comparable; STL has no premise-consequence
      (vacuous) verdict and no online "pending / violated for good" distinction.
    """
    n = OVERTAKING_NODES
    tail = f"(({n['E']}) and (always ({n['E']})))"
    for name in ("D", "C", "B", "A"):
        tail = f"(({n[name]}) and (({n[name]}) until {tail}))"
    return tail


def bench_highway_env(seconds: float = 5.0, *, seed: int = 0) -> dict | None:
    """Steps per second of highway-env configured like our overtaking scenario, random actions.

    Returns ``{"steps_per_s", "steps", "seconds", "episodes", "version"}``, or None when
    highway_env is not importable. Time spent in ``reset`` (on termination or truncation) counts.
    """
    if importlib.util.find_spec("highway_env") is None:
        return None
    import gymnasium as gym
    import highway_env  # noqa: F401  (registers the envs)

    config = {
        "lanes_count": 2,
        "vehicles_count": 1,
        "controlled_vehicles": 1,
        "action": {"type": "ContinuousAction", "longitudinal": True, "lateral": True},
        "simulation_frequency": 50,  # [Hz]
        "policy_frequency": 50,  # [Hz]
        "duration": 40,  # [s] = 2000 steps, like our episodes
    }
    env = gym.make("highway-v0", config=config, render_mode=None)
    env.action_space.seed(seed)
    env.reset(seed=seed)
    for _ in range(50):  # warm-up
        env.step(env.action_space.sample())
    env.reset(seed=seed + 1)
    steps, episodes = 0, 1
    start = time.perf_counter()
    elapsed = 0.0
    while elapsed < seconds:
        _, _, terminated, truncated, _ = env.step(env.action_space.sample())
        steps += 1
        if terminated or truncated:
            env.reset()
            episodes += 1
        elapsed = time.perf_counter() - start
    env.close()
    return {
        "steps_per_s": steps / elapsed,
        "steps": steps,
        "seconds": elapsed,
        "episodes": episodes,
        "version": highway_env.__version__ if hasattr(highway_env, "__version__") else _version("highway-env"),
    }


def bench_rtamt_overtaking(trace: dict[str, np.ndarray], dt: float) -> dict | None:
    """Time rtamt's offline discrete-time monitor of :func:`overtaking_stl` over ``trace``.

    Args:
        trace: ``"ego.x"``, ``"ego.y"``, ``"other.x"`` -> arrays of length n [m].
        dt: sampling period [s].

    Returns ``{"seconds", "samples", "per_sample_s", "robustness", "parse_seconds", "version"}``
    (``seconds`` covers ``evaluate`` only; parsing the formula is ``parse_seconds``), or None when
    rtamt is not importable.
    """
    if importlib.util.find_spec("rtamt") is None:
        return None
    import rtamt

    columns = {"ego_x": "ego.x", "ego_y": "ego.y", "other_x": "other.x"}
    data = {var: np.asarray(trace[key], dtype=float).tolist() for var, key in columns.items()}
    n = len(data["ego_x"])
    if n < 1 or any(len(v) != n for v in data.values()):
        raise ValueError("trace signals must be nonempty and of equal length")
    dataset = {"time": (np.arange(n) * dt).tolist(), **data}

    start = time.perf_counter()
    spec = rtamt.StlDiscreteTimeOfflineSpecification()
    spec.name = "overtaking"
    for var in columns:
        spec.declare_var(var, "float")
    spec.spec = overtaking_stl()
    spec.parse()
    spec.set_sampling_period(max(1, round(dt * 1000)), "ms", 0.1)
    parse_seconds = time.perf_counter() - start

    start = time.perf_counter()
    rob = spec.evaluate(dataset)
    seconds = time.perf_counter() - start
    return {
        "seconds": seconds,
        "samples": n,
        "per_sample_s": seconds / n,
        "robustness": float(rob[0][1]),
        "parse_seconds": parse_seconds,
        "version": _version("rtamt"),
    }


def _version(dist: str) -> str | None:
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version(dist)
    except PackageNotFoundError:
        return None


def synthetic_overtaking(n: int = 2000, dt: float = 0.02) -> dict[str, np.ndarray]:
    """A compliant overtaking trace: ego 60 m behind at 30 m/s, other at 20 m/s on the right lane.

    Ego moves to the left lane at 10 s, passes, and returns to the right lane once 55 m ahead.
    """
    t = np.arange(n) * dt
    ego_x = 30.0 * t
    other_x = 60.0 + 20.0 * t
    t_out = 1.0
    t_back = (60.0 + 55.0) / 10.0  # other.x - ego.x = -55 [m]
    s_out = np.clip((t - t_out) / 3.0, 0.0, 1.0)
    s_back = np.clip((t - t_back) / 3.0, 0.0, 1.0)
    ego_y = -2.0 + 4.0 * (s_out - s_back)
    return {"ego.x": ego_x, "ego.y": ego_y, "other.x": other_x}


if __name__ == "__main__":
    argparse.ArgumentParser(description="Print both anchors as JSON (highway-env's step rate; rtamt on a synthetic"
                            " compliant overtaking trace of 2000 samples at 50 Hz).").parse_args()
    out = {"highway_env": bench_highway_env(), "rtamt": bench_rtamt_overtaking(synthetic_overtaking(), 0.02)}
    print(json.dumps(out, indent=2))
