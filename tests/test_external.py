"""External controllers (scenarios/external.py): the exec: protocol, faults, restarts,
in-process Python controllers, the minimal controllers of docs/protocol.md, and a smoke test
of examples/zipper_b_controller.py on a small stand-in for the zipper scenario."""

from __future__ import annotations

import json
import math
import re
import shutil
import sys
import textwrap
import time
from pathlib import Path

import numpy as np
import pytest

from scenarios.external import (
    FAULT_KINDS,
    PROTOCOL_VERSION,
    ControllerSpecError,
    ExecController,
    Fault,
    PythonController,
    controller_from_spec,
    encode_message,
    fallback_action,
    load_python_spec,
    make_hello,
)
from tsc_core.evaluation.geometry import footprint_corners, footprints_collide

ROOT = Path(__file__).resolve().parent.parent
EXAMPLES = ROOT / "examples"
FAULTY = [sys.executable, str(EXAMPLES / "faulty_controllers.py")]
EXAMPLE_B = [sys.executable, str(EXAMPLES / "zipper_b_controller.py")]
# the layout of zipper_v1 (tsc_core/charts/zipper_script.yaml): lanes are y bounds only
WORKS = {"x_min": 300.0, "x_max": 360.0, "y_min": 0.0, "y_max": 4.0}
REGIONS = {
    "right_lane": {"y_min": -4.0, "y_max": 0.0},
    "left_lane": {"y_min": 0.0, "y_max": 4.0},
    "works": WORKS,
}
HELLO = make_hello(
    scenario="zipper_v1",
    role="b",
    dt=0.02,
    observation_names=["b.x", "b.y", "b.heading", "b.v"],
    action_low=[-6.0, -0.5],
    action_high=[3.0, 0.5],
    regions=REGIONS,
)
STATE = {
    "a": {"x": 80.0, "y": -2.0, "heading": 0.0, "v": 14.0, "length": 4.5, "width": 1.8},
    "b": {"x": 50.0, "y": 2.0, "heading": 0.0, "v": 14.0, "length": 4.5, "width": 1.8},
    "c": {"x": 25.0, "y": -2.0, "heading": 0.0, "v": 14.0, "length": 4.5, "width": 1.8},
}
OBS = np.array([50.0, 2.0, 0.0, 14.0])


def run_episode(ctrl, episode: int, steps: int = 5, stop_at_fault: bool = False) -> list[np.ndarray]:
    ctrl.reset({"episode": episode, "seed": 100 + episode})
    actions = []
    for i in range(steps):
        actions.append(ctrl.act(OBS, {"episode": episode, "t": i * 0.02, "state": STATE}))
        if stop_at_fault and ctrl.faulted:
            break
    ctrl.end(episode, {"zipper_rule": "satisfied"})
    return actions


# ----------------------------------------------------------------------------- encoding


def test_encoding_is_compact_deterministic_and_valid_json():
    msg = {
        "type": "step",
        "t": 0.1,
        "observation": np.array([1.0, np.nan, np.inf, -np.inf, 1e-7, 2.0 / 3.0]),
        "state": {"B": {"x": np.float32(1.5), "n": np.int64(3), "ok": np.bool_(True)}},
        "tuple": (1, 2),
    }
    line = encode_message(msg)
    assert line.endswith(b"\n") and line.count(b"\n") == 1
    assert b" " not in line
    assert encode_message(msg) == line  # same values, same bytes
    text = line.decode()
    assert text.startswith('{"type":"step","t":0.1,')  # insertion order, floats as repr
    decoded = json.loads(text, parse_constant=lambda c: pytest.fail(f"invalid JSON constant {c}"))
    assert decoded["observation"] == [1.0, None, None, None, 1e-7, 2.0 / 3.0]
    assert decoded["state"] == {"B": {"x": 1.5, "n": 3, "ok": True}}
    assert decoded["tuple"] == [1, 2]
    # floats round-trip exactly
    xs = np.random.default_rng(0).normal(size=50) * 1e3
    assert json.loads(encode_message({"x": xs}))["x"] == xs.tolist()


def test_hello_and_fallback():
    assert HELLO["type"] == "hello" and HELLO["protocol"] == PROTOCOL_VERSION == 1
    assert fallback_action([-6.0, -0.5], [3.0, 0.5]).tolist() == [-6.0, 0.0]
    assert fallback_action([-6.0, 0.1], [3.0, 0.5]).tolist() == [-6.0, 0.1]  # 0 clipped into bounds
    with pytest.raises(ValueError):
        make_hello(scenario="s", role="B", dt=0.1, observation_names=[], action_low=[1.0],
                   action_high=[0.0], regions={})
    with pytest.raises(ValueError):
        Fault(0.0, "nonsense", "")
    assert set(FAULT_KINDS) >= {"malformed", "timeout", "crash", "early_exit", "start_failed"}


# ----------------------------------------------------------------------------- exec: good paths


def test_example_controller_session():
    ctrl = ExecController(EXAMPLE_B)
    assert ctrl.start(HELLO)
    for ep in range(2):
        actions = run_episode(ctrl, ep, steps=10)
        assert not ctrl.faulted and ctrl.episode_faults() == []
        assert all(a.shape == (2,) and np.all(np.isfinite(a)) for a in actions)
    assert ctrl.restarts == 0
    proc = ctrl._proc
    ctrl.close()
    assert proc.returncode == 0  # it exited by itself on close
    ctrl.close()  # idempotent, never raises


def test_out_of_bounds_is_clipped_and_counted_not_a_fault():
    ctrl = ExecController([*FAULTY, "oob"])
    assert ctrl.start(HELLO)
    actions = run_episode(ctrl, 0, steps=4)
    assert not ctrl.faulted
    assert ctrl.clipped_steps == 4 and len(ctrl.clip_events) == 4
    assert all(a.tolist() == [3.0, -0.5] for a in actions)
    assert ctrl.clip_events[0] == {"t": 0.0, "action": [100.0, -100.0], "clipped": [3.0, -0.5]}
    run_episode(ctrl, 1, steps=1)
    assert ctrl.clipped_steps == 1  # per episode
    ctrl.close()


def test_chatty_stderr_does_not_block():
    ctrl = ExecController([*FAULTY, "chatty"], step_timeout=2.0)
    assert ctrl.start(HELLO)
    run_episode(ctrl, 0, steps=3)
    assert not ctrl.faulted
    assert 0 < len(ctrl.stderr_tail()) <= 8192
    ctrl.close()


# ----------------------------------------------------------------------------- exec: faults

FAULT_CASES = [
    ("crash", "crash", "status 3"),
    ("hang", "timeout", "0.2 s"),
    ("garbage", "malformed", "not JSON"),
    ("notobject", "malformed", "not a JSON object"),
    ("missing", "missing_action", "no action"),
    ("nan", "non_finite", "non-finite"),
    ("wrong_length", "wrong_length", "expected 2"),
    ("early_exit", "early_exit", "status 0"),
    ("huge", "malformed", "longer than"),
]


@pytest.mark.parametrize(("mode", "kind", "text"), FAULT_CASES)
def test_fault_is_recorded_and_next_episode_restarts(mode, kind, text):
    ctrl = ExecController([*FAULTY, mode], step_timeout=0.2)
    assert ctrl.start(HELLO)
    t0 = time.monotonic()
    actions = run_episode(ctrl, 0, steps=6)
    elapsed = time.monotonic() - t0
    assert ctrl.faulted
    faults = ctrl.episode_faults()
    assert len(faults) == 1, faults
    fault = faults[0]
    assert fault.kind == kind and text in fault.message, fault
    assert fault.t == pytest.approx(0.04)  # the third step (step 2) misbehaves
    # before the fault: the controller's action; from the fault on: the fallback
    assert [a.tolist() for a in actions] == [[0.0, 0.0]] * 2 + [[-6.0, 0.0]] * 4
    assert not ctrl.alive  # killed, restarted at the next reset
    report = ctrl.episode_report()
    assert report["faulted"] and report["faults"] == [fault.to_dict()]
    json.dumps(report)  # ready for the compliance report
    assert elapsed < 2.0
    # episode 1: restarted, clean
    run_episode(ctrl, 1, steps=4)
    assert not ctrl.faulted and ctrl.episode_faults() == [] and ctrl.restarts == 1
    ctrl.close()


def test_crash_message_quotes_stderr():
    ctrl = ExecController([*FAULTY, "crash"])
    ctrl.start(HELLO)
    run_episode(ctrl, 0, steps=3)
    assert "simulated crash" in ctrl.episode_faults()[0].message
    ctrl.close()


def test_hang_is_cut_off_at_the_step_timeout():
    ctrl = ExecController([*FAULTY, "hang", "0"], step_timeout=0.2)
    ctrl.start(HELLO)
    ctrl.reset({"episode": 0, "seed": 0})
    t0 = time.monotonic()
    a = ctrl.act(OBS, {"t": 0.0, "state": STATE})
    assert 0.15 < time.monotonic() - t0 < 0.6
    assert a.tolist() == [-6.0, 0.0] and ctrl.episode_faults()[0].kind == "timeout"
    t0 = time.monotonic()
    ctrl.act(OBS, {"t": 0.02, "state": STATE})  # faulted: fallback at once
    assert time.monotonic() - t0 < 0.05
    ctrl.close()


def test_unsolicited_line_is_malformed():
    ctrl = ExecController([*FAULTY, "unsolicited"], step_timeout=0.5)
    ctrl.start(HELLO)
    ctrl.reset({"episode": 0, "seed": 0})
    time.sleep(0.2)  # let the answer to reset arrive
    ctrl.act(OBS, {"t": 0.0, "state": STATE})
    (fault,) = ctrl.episode_faults()
    assert fault.kind == "malformed" and "unsolicited" in fault.message
    ctrl.close()


def test_start_failures_are_faults_of_the_next_episode():
    ctrl = ExecController(["/nonexistent/controller-binary"])
    assert not ctrl.start(HELLO)
    run_episode(ctrl, 0, steps=2)
    (fault,) = ctrl.episode_faults()
    assert fault.kind == "start_failed" and "nonexistent" in fault.message
    run_episode(ctrl, 1, steps=2)  # retried, fails again, run goes on
    assert [f.kind for f in ctrl.episode_faults()] == ["start_failed"]
    ctrl.close()

    ctrl = ExecController([*FAULTY, "noready"], hello_timeout=0.3)
    t0 = time.monotonic()
    assert not ctrl.start(HELLO)
    assert time.monotonic() - t0 < 1.0
    ctrl.reset({"episode": 0, "seed": 0})
    assert ctrl.faulted and ctrl.episode_faults()[0].kind == "start_failed"
    assert "hello timeout" in ctrl.episode_faults()[0].message
    ctrl.close()

    # a program that prints something else than ready, or exits during the handshake
    for argv in ([sys.executable, "-c", "print('hi there')"], [sys.executable, "-c", "import sys; sys.exit(2)"]):
        ctrl = ExecController(argv)
        assert not ctrl.start(HELLO)
        ctrl.reset({"episode": 0})
        assert ctrl.episode_faults()[0].kind == "start_failed"
        ctrl.close()


def test_exit_between_episodes_is_a_fault_of_the_next_episode():
    script = textwrap.dedent("""
        import sys
        for line in sys.stdin:
            if '"hello"' in line:
                print('{"type":"ready"}', flush=True)
            elif '"step"' in line:
                print('{"action":[0,0]}', flush=True)
            elif '"end"' in line:
                sys.exit(4)
    """)
    ctrl = ExecController([sys.executable, "-c", script])
    assert ctrl.start(HELLO)
    run_episode(ctrl, 0, steps=2)
    assert not ctrl.faulted
    time.sleep(0.3)
    run_episode(ctrl, 1, steps=2)
    (fault,) = ctrl.episode_faults()
    assert fault.kind == "crash" and "between episodes" in fault.message and "status 4" in fault.message
    run_episode(ctrl, 2, steps=2)
    assert not ctrl.faulted  # restarted
    ctrl.close()


def test_close_kills_a_program_that_ignores_close():
    stubborn = "import time\nprint('{\"type\":\"ready\"}', flush=True)\ntime.sleep(60)"
    ctrl = ExecController([sys.executable, "-c", stubborn])
    assert ctrl.start(HELLO)
    proc = ctrl._proc
    t0 = time.monotonic()
    ctrl.close()
    assert time.monotonic() - t0 < 2.5 and proc.poll() is not None


def test_bad_command_specs():
    with pytest.raises(ControllerSpecError):
        ExecController("")
    with pytest.raises(ControllerSpecError):
        ExecController("python 'unbalanced")
    assert isinstance(controller_from_spec("exec:python examples/zipper_b_controller.py"), ExecController)
    with pytest.raises(ControllerSpecError, match="nonsense:x"):
        controller_from_spec("nonsense:x")


# ----------------------------------------------------------------------------- in-process


class Driver:
    def __init__(self):
        self.resets = 0

    def reset(self, info):
        self.resets += 1

    def act(self, observation, info):
        if info["t"] >= 0.04 and info.get("episode") == 0:
            raise RuntimeError("boom")
        return [10.0, 0.1]


def test_python_controller_faults_and_restart_by_factory():
    ctrl = PythonController(factory=Driver, name="Driver")
    assert ctrl.start(HELLO)
    actions = run_episode(ctrl, 0, steps=4)
    assert [a.tolist() for a in actions] == [[3.0, 0.1]] * 2 + [[-6.0, 0.0]] * 2
    (fault,) = ctrl.episode_faults()
    assert fault.kind == "exception" and "boom" in fault.message and fault.t == pytest.approx(0.04)
    assert ctrl.clipped_steps == 2
    first = ctrl.target
    run_episode(ctrl, 1, steps=3)
    assert not ctrl.faulted and ctrl.target is not first and ctrl.target.resets == 1


@pytest.mark.parametrize(
    ("returned", "kind"),
    [(None, "missing_action"), ([math.nan, 0.0], "non_finite"), ([0.0], "wrong_length"),
     ("fast", "malformed"), ([1.0, "x"], "malformed"), ({"action": [0.0, math.inf]}, "non_finite")],
)
def test_python_controller_bad_actions(returned, kind):
    ctrl = PythonController(lambda obs, info: returned)
    ctrl.start(HELLO)
    actions = run_episode(ctrl, 0, steps=2)
    assert [f.kind for f in ctrl.episode_faults()] == [kind]
    assert actions[0].tolist() == [-6.0, 0.0]


def test_python_controller_accepts_arrays_and_dicts():
    ctrl = PythonController(lambda obs, info: np.array([0.5, 0.0]))
    ctrl.start(HELLO)
    assert run_episode(ctrl, 0, steps=1)[0].tolist() == [0.5, 0.0] and not ctrl.faulted


def test_load_python_spec(tmp_path):
    f = tmp_path / "my_ctrl.py"
    f.write_text(textwrap.dedent("""
        class Brake:
            def act(self, observation, info):
                return [-1.0, 0.0]

        def straight(observation, info):
            return [0.0, 0.0]

        NOT_A_CONTROLLER = 3
    """))
    ctrl = load_python_spec(f"{f}:Brake")
    assert ctrl.factory is not None and ctrl.target is not None
    ctrl.start(HELLO)
    assert run_episode(ctrl, 0, steps=1)[0].tolist() == [-1.0, 0.0]
    ctrl = load_python_spec(f"{f}:straight")
    ctrl.start(HELLO)
    assert run_episode(ctrl, 0, steps=1)[0].tolist() == [0.0, 0.0]
    ctrl = controller_from_spec("python:json:loads")  # package.module:NAME form
    assert isinstance(ctrl, PythonController)
    for spec, needle in [
        (f"{tmp_path}/missing.py:Brake", "no such file"),
        (f"{f}:Nope", "no attribute 'Nope'"),
        (f"{f}:NOT_A_CONTROLLER", "neither callable"),
        ("no_such_module_xyz:NAME", "cannot import module"),
        ("justaname", "expected"),
    ]:
        with pytest.raises(ControllerSpecError, match=re.escape(needle)) as info:
            load_python_spec(spec)
        assert spec in str(info.value)


# ----------------------------------------------------------------------------- docs/protocol.md


def doc_controllers() -> dict[str, str]:
    text = (ROOT / "docs" / "protocol.md").read_text()
    found = re.findall(r"<!-- minimal-controller: (\w+) -->\n```\w+\n(.*?)```", text, flags=re.S)
    return dict(found)


@pytest.mark.parametrize(
    ("lang", "argv"),
    [("python", [sys.executable, "{file}"]), ("javascript", ["node", "{file}"]), ("sh", ["sh", "{file}"])],
)
def test_minimal_controllers_from_the_docs(tmp_path, lang, argv):
    code = doc_controllers()[lang]
    if shutil.which(argv[0]) is None:
        pytest.skip(f"{argv[0]} is not installed")
    path = tmp_path / f"minimal.{lang}"
    path.write_text(code)
    ctrl = ExecController([a.replace("{file}", str(path)) for a in argv], step_timeout=2.0)
    assert ctrl.start(HELLO), ctrl.faults or ctrl._pending
    for ep in range(2):
        actions = run_episode(ctrl, ep, steps=3)
        assert not ctrl.faulted, ctrl.episode_faults()
        assert [a.tolist() for a in actions] == [[-0.5, 0.0]] * 3
    proc = ctrl._proc
    ctrl.close()
    assert proc.wait(1) == 0  # exited by itself after close


# ----------------------------------------------------------------------------- example B, driving


def simulate_zipper(b0, a0=(80.0, 14.0), c0=(25.0, 14.0), dt: float = 0.02):
    """a and c drive straight at constant speed on the right lane; b (x, y, v) is the example.

    a and c do not react to anyone: c must not be faster than a (it would run into b or a).

    Returns the trace: (x, y, heading) arrays over (a, b, c) at each step."""
    names = ["a", "b", "c"]
    x = np.array([a0[0], b0[0], c0[0]])
    y = np.array([-2.0, b0[1], -2.0])
    th = np.zeros(3)
    vel = np.array([a0[1], b0[2], c0[1]])
    ctrl = ExecController(EXAMPLE_B)
    assert ctrl.start(HELLO)
    ctrl.reset({"episode": 0, "seed": 0})
    trace = []
    t = 0.0
    try:
        while x[1] + 3.65 < WORKS["x_max"] + 20 and t < 40.0:
            state = {n: {"x": x[i], "y": y[i], "heading": th[i], "v": vel[i], "length": 4.5, "width": 1.8}
                     for i, n in enumerate(names)}
            trace.append((x.copy(), y.copy(), th.copy()))
            a, delta = ctrl.act(np.array([x[1], y[1], th[1], vel[1]]), {"episode": 0, "t": t, "state": state})
            acc = np.array([0.0, a, 0.0])
            steer = np.array([0.0, delta, 0.0])
            x = x + dt * vel * np.cos(th)
            y = y + dt * vel * np.sin(th)
            th = th + dt * vel * np.tan(steer) / 2.8
            vel = np.maximum(vel + dt * acc, 0.0)
            t += dt
        assert not ctrl.faulted, ctrl.episode_faults()
        assert ctrl.clipped_steps == 0  # the example respects action_low/high itself
    finally:
        ctrl.close()
    return trace


@pytest.mark.parametrize(
    ("b0", "a0", "c0"),
    [
        ((50.0, 2.0, 14.0), (80.0, 14.0), (25.0, 14.0)),
        ((45.0, 2.3, 15.0), (70.0, 10.0), (35.0, 10.0)),  # b fast, a short gap
        ((60.0, 1.7, 10.0), (62.0, 15.0), (15.0, 12.0)),  # b almost level with a, slow
        ((40.0, 2.0, 12.0), (90.0, 12.0), (39.0, 12.0)),  # b almost level with c
    ],
)
def test_example_b_merges_between_a_and_c_before_the_works(b0, a0, c0):
    trace = simulate_zipper(b0, a0, c0)
    merged_before_works = False
    for x, y, th in trace:
        corners = footprint_corners(x, y, th, 4.5, 1.8)
        assert not footprints_collide(corners[1], corners[0]) and not footprints_collide(corners[1], corners[2])
        assert corners[1, :, 1].min() > -4.0 and corners[1, :, 1].max() < 4.0  # on the road
        front = corners[1, :, 0].max()
        if front >= WORKS["x_min"] and not merged_before_works:
            # B reaches the works: fully on the right lane, between C and A
            assert corners[1, :, 1].max() < 0.0, (x, y)
            assert x[2] < x[1] < x[0]
            merged_before_works = True
        if WORKS["x_min"] <= front and corners[1, :, 0].min() <= WORKS["x_max"]:
            assert corners[1, :, 1].max() < 0.0  # never inside the works
    assert merged_before_works
    x, y, th = trace[-1]
    assert -3.0 < y[1] < -1.0 and abs(th[1]) < 0.05  # settled on the right lane
    assert x[2] < x[1] < x[0]


def test_example_b_stops_before_the_works_when_there_is_no_gap():
    # A and C 5.5 m apart bumper to bumper: too tight to merge between; B must not enter the works
    trace = simulate_zipper((55.0, 2.0, 14.0), (60.0, 14.0), (50.0, 14.0))
    for x, y, th in trace:
        corners = footprint_corners(x, y, th, 4.5, 1.8)
        assert not footprints_collide(corners[1], corners[0]) and not footprints_collide(corners[1], corners[2])
        if corners[1, :, 1].max() > 0.0:  # (partly) on the left lane
            assert corners[1, :, 0].max() < WORKS["x_min"]
    x, y, th = trace[-1]
    assert -3.0 < y[1] < -1.0 and x[1] < x[2]  # it waited, then merged behind C


def test_examples_readme_command_and_snippet():
    readme = (EXAMPLES / "README.md").read_text()
    spec = re.search(r'--controller "(exec:python [^"]+)"', readme).group(1)
    node_snippet = re.search(r"```javascript\n(.*?)```", readme, flags=re.S).group(1)
    assert node_snippet == doc_controllers()["javascript"]  # the README shows the tested code
    if shutil.which("python") is None:
        pytest.skip("no `python` on PATH")
    ctrl = controller_from_spec(spec, cwd=ROOT)
    assert ctrl.start(HELLO)
    run_episode(ctrl, 0, steps=2)
    assert not ctrl.faulted
    ctrl.close()
