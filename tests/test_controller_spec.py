"""The one controller-spec parser (scenarios/controller_spec.py, agents/controller_specs.py):
every form, its errors, registration, the entry points, and every form the docs show (issue 15)."""

from __future__ import annotations

import random
import re
import shlex
import string
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import agents.controller_specs  # noqa: F401 - registers checkpoint: and mix: (also found through the entry points)
import scenarios
from agents.policy_drivers import MixDriver, PolicyDriver
from scenarios.controller_spec import (
    ControllerSpec,
    ControllerSpecError,
    SpecForm,
    forms,
    make_controller,
    make_driver,
    parse_role_spec,
    parse_spec,
    register_form,
)
from scenarios.exec_controller import ExecController
from scenarios.python_controller import PythonController

ROOT = Path(__file__).resolve().parents[1]
CKPT = ROOT / "agents" / "checkpoints"


@pytest.mark.parametrize(
    "text, form, body",
    [
        ("exec:python my.py --x 1", "exec", "python my.py --x 1"),
        ("builtin:late", "builtin", "late"),
        ("late", "builtin", "late"),
        ("path/to/file.py:NAME", "python", "path/to/file.py:NAME"),
        ("file.py:NAME", "python", "file.py:NAME"),
        ("pkg.mod:Name", "python", "pkg.mod:Name"),
        ("json:loads", "python", "json:loads"),  # an unregistered prefix is a module
        ("python:file.py:NAME", "python", "file.py:NAME"),
        ("python:pkg.mod:Name", "python", "pkg.mod:Name"),
        ("checkpoint:some/dir", "checkpoint", "some/dir"),
        ("mix:compliant+late@0.5,0.02", "mix", "compliant+late@0.5,0.02"),
    ],
)
def test_each_form_parses(text, form, body):
    spec = parse_spec(text)
    assert (spec.form, spec.body, spec.text, str(spec)) == (form, body, text, text)


def test_generated_specs_parse_to_their_form():
    """Out of distribution: random names, paths, commands and mixes keep their form and text."""
    rng = random.Random(7)
    ident = lambda: rng.choice(string.ascii_letters + "_") + "".join(  # noqa: E731
        rng.choice(string.ascii_letters + string.digits + "_") for _ in range(rng.randint(0, 8)))
    for _ in range(300):
        name = ident()
        kind = rng.randrange(5)
        if kind == 0:
            text, form = name, "builtin"
        elif kind == 1:
            path = "/".join(ident() for _ in range(rng.randint(1, 3))) + ".py"
            text, form = f"{path}:{name}", "python"
        elif kind == 2:
            text, form = f"exec:{shlex.join([ident(), *(ident() for _ in range(rng.randint(0, 3)))])}", "exec"
        elif kind == 3:
            parts = [ident() for _ in range(rng.randint(1, 4))]
            noise = f"@{rng.uniform(0, 2):.3g},{rng.uniform(0, 0.1):.3g}" if rng.random() < 0.5 else ""
            text, form = "mix:" + "+".join(parts) + noise, "mix"
        else:
            text, form = f"checkpoint:{ident()}/{ident()}", "checkpoint"
        if name.lower() in forms():
            continue
        spec = parse_spec(text)
        assert spec.form == form and spec.text == text, text


@pytest.mark.parametrize(
    "text, needle",
    [
        ("", "empty"),
        ("   ", "empty"),
        ("exec:", "exec: needs a command"),
        ('exec:python "open', "No closing quotation"),
        ("builtin:", "is not a driver name"),
        ("my_controller.py", "needs :NAME"),
        ("file.py:", "expected path/to/file.py:NAME"),
        (":Name", "expected path/to/file.py:NAME"),
        ("file.py:1bad", "'1bad' is not a Python name"),
        ("python:nothing", "expected path/to/file.py:NAME"),
        ("checkpoint:", "checkpoint: needs a folder"),
        ("mix:", "expected mix:SPEC+SPEC"),
        ("mix:late++never", "expected mix:SPEC+SPEC"),
        ("mix:late@0.5", "mix noise '0.5'"),
        ("mix:late@a,b", "mix noise 'a,b'"),
        ("mix:late@-1,0", "mix noise '-1,0'"),
        ("mix:late@nan,0", "mix noise 'nan,0'"),
        ("mix:late+exec:", "part 'exec:'"),
    ],
)
def test_bad_syntax_names_the_spec(text, needle):
    with pytest.raises(ControllerSpecError) as err:
        parse_spec(text)
    assert str(err.value).startswith(f"controller spec {text!r}:") and needle in str(err.value)


def test_uses_each_form_cannot_have():
    with pytest.raises(ControllerSpecError, match="not a controller under test"):
        parse_spec("mix:late+never", "controller")
    with pytest.raises(ControllerSpecError, match="only be the controller under test"):
        parse_spec("exec:python x.py", "driver")
    with pytest.raises(ControllerSpecError, match=re.escape("'mix:late+exec:python x.py': part 'exec:python x.py'")):
        make_driver("mix:late+exec:python x.py", "zipper_v1", "b")
    with pytest.raises(ControllerSpecError, match=re.escape("'mix:late+nope': part 'nope': no builtin driver 'nope'")):
        make_driver("mix:late+nope", "zipper_v1", "b")


def test_builtin_drivers_and_controllers_for_every_scenario():
    for sid in scenarios.ids():
        sc = scenarios.get(sid)
        for role, named in sc.drivers.items():
            for name, driver in named.items():
                assert make_driver(name, sid, role) is driver
                assert make_driver(f"builtin:{name}", sid, role) is driver
                if callable(getattr(driver, "as_controller", None)):
                    assert isinstance(make_controller(name, sid, role), PythonController)
        with pytest.raises(ControllerSpecError, match=f"no builtin driver 'no_such' for {sid} role"):
            make_driver("no_such", sid, sc.role_under_test)


def test_checkpoint_form_checks_scenario_and_role():
    b = CKPT / "zipper_v1" / "b"
    for text in (f"checkpoint:{b}", f"checkpoint:{b / 'policy.pt'}"):
        d = make_driver(text, "zipper_v1", "b")
        assert isinstance(d, PolicyDriver) and d.name == text
        assert isinstance(make_controller(text, "zipper_v1", "b"), PythonController)
    with pytest.raises(ControllerSpecError, match="not role 'a'"):
        make_driver(f"checkpoint:{b}", "zipper_v1", "a")
    with pytest.raises(ControllerSpecError, match="is for zipper_v1 role 'b', not overtaking_v0"):
        make_controller(f"checkpoint:{b}", "overtaking_v0", "ego")
    with pytest.raises(ControllerSpecError, match="/nonexistent"):
        make_driver("checkpoint:/nonexistent", "zipper_v1", "b")


def test_mix_is_the_driver_train_used_to_build(tmp_path):
    """mix: through the parser gives the same actions, bit for bit, as MixDriver built by hand."""
    sc = scenarios.get("zipper_v1")
    parts = ["compliant", "late", "never", "cut_in"]
    by_spec = make_driver("mix:" + "+".join(parts) + "@0.5,0.02", "zipper_v1", "b")
    by_hand = MixDriver([sc.drivers["b"][p] for p in parts], noise=(0.5, 0.02))
    assert isinstance(by_spec, MixDriver)
    runs = []
    for d in (by_spec, by_hand):
        drivers = {"a": sc.drivers["a"]["compliant"], "b": d, "c": sc.drivers["c"]["compliant"]}
        core = scenarios.ScenarioCore(sc, 8, sc.params_cls(), drivers=drivers, external=())
        core.reset(seed=3)
        acts = []
        for _ in range(30):
            core.step(None)
            acts.append(np.concatenate([core.x.ravel(), core.y.ravel()]))
        runs.append(np.stack(acts))
    assert np.array_equal(runs[0], runs[1])


def test_python_form_as_driver_and_controller(tmp_path):
    f = tmp_path / "mine.py"
    f.write_text(
        "import numpy as np\n"
        "class Batched:\n"
        "    def act_batch(self, world, role):\n"
        "        return np.zeros((world.x.shape[0], 2))\n"
        "def brake(observation, info):\n"
        "    return [-1.0, 0.0]\n"
        "class Broken:\n"
        "    def __init__(self):\n"
        "        raise RuntimeError('no')\n"
    )
    assert type(make_driver(f"{f}:Batched", "zipper_v1", "b")).__name__ == "Batched"
    assert isinstance(make_controller(f"python:{f}:brake", "zipper_v1", "b"), PythonController)
    with pytest.raises(ControllerSpecError, match="is not a batched driver"):
        make_driver(f"{f}:brake", "zipper_v1", "b")
    with pytest.raises(ControllerSpecError, match="constructing Broken failed: RuntimeError: no"):
        make_driver(f"{f}:Broken", "zipper_v1", "b")
    with pytest.raises(ControllerSpecError, match="has no attribute 'Nope'"):
        make_controller(f"{f}:Nope", "zipper_v1", "b")
    with pytest.raises(ControllerSpecError, match="no such file"):
        make_controller(f"{tmp_path / 'missing.py'}:X", "zipper_v1", "b")


def test_exec_form_builds_without_spawning():
    ctrl = make_controller("exec:python -c pass", "zipper_v1", "b", step_timeout=0.5)
    assert isinstance(ctrl, ExecController) and ctrl.argv == ["python", "-c", "pass"] and ctrl.step_timeout == 0.5
    assert not ctrl.alive


def test_role_specs():
    assert parse_role_spec("b=late", "--driver", ("a", "b")) == ("b", ControllerSpec("late", "builtin", "late"))
    role, spec = parse_role_spec("b=mix:late+never@1,0", "--driver")
    assert role == "b" and spec.form == "mix"
    for item, needle in [("b", "expected ROLE=SPEC"), ("=late", "expected ROLE=SPEC"), ("b=", "expected ROLE=SPEC"),
                         ("q=late", "no role 'q'"), ("b=exec:", "--driver b=...: controller spec 'exec:'")]:
        with pytest.raises(ControllerSpecError, match=re.escape(needle)):
            parse_role_spec(item, "--driver", ("a", "b"))


def test_registering_a_form():
    class Const:
        def act_batch(self, world, role):
            return np.full((world.x.shape[0], 2), float(self.value))

    def driver(spec, scenario, role):
        c = Const()
        c.value = spec.body
        return c

    def check(spec):
        try:
            float(spec.body)
        except ValueError:
            raise spec.error("expected const:NUMBER") from None

    form = register_form(SpecForm("testconst", "testconst:NUMBER", "a constant action", check=check, driver=driver))
    assert register_form(form) is form  # the same form again: fine
    assert forms()["testconst"] is form
    assert make_driver("testconst:0.5", "zipper_v1", "b").value == "0.5"
    with pytest.raises(ControllerSpecError, match="expected const:NUMBER"):
        parse_spec("testconst:x")
    with pytest.raises(ControllerSpecError, match="cannot be a controller under test"):
        make_controller("testconst:1", "zipper_v1", "b")
    with pytest.raises(ValueError, match="already registered"):
        register_form(SpecForm("testconst", "testconst:OTHER", "another"))
    with pytest.raises(ValueError, match="prefix"):
        SpecForm("Bad-Prefix", "x", "y")


def test_agents_forms_come_through_the_entry_points_without_importing_agents_first():
    code = ("import sys; from scenarios.controller_spec import parse_spec; s = parse_spec('checkpoint:x');"
            " m = parse_spec('mix:late+never'); print(s.form, m.form, 'torch' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd="/", timeout=120)
    assert out.returncode == 0, out.stderr
    assert out.stdout.split() == ["checkpoint", "mix", "False"]


def test_the_scenarios_layer_never_imports_agents():
    for f in ["controller_spec", "exec_controller", "python_controller", "protocol", "faults", "external"]:
        text = (ROOT / "scenarios" / f"{f}.py").read_text()
        assert not re.search(r"^\s*(from|import)\s+(agents|torch)\b", text, re.M), f


# ----------------------------------------------------------------------------- the documented forms

_OPTION = re.compile(r"(--controller|--driver|--eval-driver|--guide)[ =](\"[^\"]*\"|'[^']*'|[^\s`|)]+)")
_MIX = re.compile(r"MIX='([^']*)'")
_SCENARIO = re.compile(r"\b(?:tscbench|scripts/\w+\.py)\s+(?:run|train|eval|stress)?\s*([a-z][a-z0-9_]*_v[0-9]+)")


def documented_specs() -> list[tuple[str, str, int, str, str | None, str]]:
    """(file, option, line, text, scenario or None, role or '') for every spec the docs show."""
    files = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md")), *sorted((ROOT / "examples").glob("*.md")),
             *sorted((ROOT / "scripts").glob("*.py")), ROOT / "bench" / "run.py", ROOT / "bench" / "eval.py"]
    found = []
    for path in files:
        scenario, continued = None, False
        lines = path.read_text().splitlines()
        for n, line in enumerate(lines, 1):
            m = _SCENARIO.search(line)
            if m or not continued:  # a command continued with a backslash keeps its scenario
                scenario = m.group(1) if m else None
            continued = line.rstrip().endswith("\\")
            items = [(o, v.strip("\"'")) for o, v in _OPTION.findall(line)]
            items += [("--driver", v) for v in _MIX.findall(line)]
            for option, value in items:
                if value.startswith(("$", "{", "-")) or value in ("...", "ROLE=SPEC", "SPEC") or "ROLE" in value:
                    continue  # a shell variable, the next option, or a placeholder of the syntax itself
                role, text = ("", value)
                if option != "--controller":
                    role, _, text = value.partition("=")
                where = scenario
                ck = re.search(r"checkpoints/([a-z][a-z0-9_]*_v[0-9]+)/", text)
                if where is None and ck:  # a shipped checkpoint names its scenario
                    where = ck.group(1)
                if where is None and _MIX.search(line):  # MIX='...': the command that uses "$MIX"
                    use = next((u for u in lines[n:] if '"$MIX"' in u), "")
                    where = m2.group(1) if (m2 := _SCENARIO.search(use)) else None
                found.append((str(path.relative_to(ROOT)), option, n, text, where, role))
    return found


def test_the_docs_show_every_form():
    seen = {parse_spec(text).form for _, _, _, text, _, _ in documented_specs()}
    assert {"exec", "builtin", "python", "checkpoint", "mix"} <= seen, seen


@pytest.mark.parametrize("where, option, line, text, scenario, role", documented_specs(),
                         ids=lambda v: str(v) if not isinstance(v, tuple) else None)
def test_every_documented_spec_works(where, option, line, text, scenario, role, monkeypatch):
    """Each spec of README.md, docs/, examples/ and the commands' docstrings parses for its use;
    where its command names a registered scenario, it is also made (a missing example file the docs
    name as a placeholder, my_*, is the only accepted failure)."""
    monkeypatch.chdir(ROOT)
    use = "controller" if option == "--controller" else "driver"
    spec = parse_spec(text, use)
    if scenario is None or scenario not in scenarios.ids():
        return
    sc = scenarios.get(scenario)
    role = role or sc.role_under_test
    assert role in sc.roles, (where, line, role)
    try:
        made = make_controller(spec, scenario, role) if use == "controller" else make_driver(spec, scenario, role)
    except ControllerSpecError as exc:
        assert "my_" in text and ("no such file" in str(exc) or "cannot import module" in str(exc)), (where, line, exc)
        return
    if use == "controller":
        assert callable(getattr(made, "act", None))
        made.close()
    else:
        assert callable(getattr(made, "act_batch", None))


def test_old_external_names_are_the_new_objects():
    import scenarios.exec_controller as ex
    import scenarios.external as old
    import scenarios.faults as fa
    import scenarios.protocol as pr
    import scenarios.python_controller as py

    assert old.ExecController is ex.ExecController and old.PythonController is py.PythonController
    assert old.Fault is fa.Fault and old.FAULT_KINDS is fa.FAULT_KINDS
    assert old.encode_message is pr.encode_message and old.make_hello is pr.make_hello
    assert old.load_python_spec is py.load_python_spec and old.ControllerSpecError is ControllerSpecError
    assert (old.PROTOCOL_VERSION, old.STDERR_TAIL_BYTES, old.MAX_CLIP_EVENTS) == (1, 8192, 20)
    assert isinstance(old.controller_from_spec("exec:true"), ExecController)
