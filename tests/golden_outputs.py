"""Recorded golden outputs that replaced the migration oracles (issue 23 item 5).

Two references copied from old code were kept in the tests after their migrations: the TorchRL
env's reward path before the reward engine (``tests/legacy_torchrl_env.py``, issue 15) and the two
linear-form walks before ``tsc_core.syntax.linform`` (in ``tests/test_linform.py``). Both are gone;
what they pinned is recorded here instead, from the code that equalled them (the tests compared the
two paths until the recording), in small files under ``tests/golden/``:

- ``reward_engine/<case>.npz``: the per-step float64 rewards of the core (``core.reward_values``,
  decisions x roles x worlds) through the TorchRL env on seeded episodes of each shipped training
  command (:data:`REWARD_CASES`), compared bit for bit by ``tests/test_reward_engine.py``;
- ``linform.json``: per chart (the shipped ones, the examples' and 300 generated ones), a digest of
  the compiled letters' margins and truth values on fixed random states, their linear forms and
  atoms, and a digest of the chart's SVG drawing, compared by ``tests/test_linform.py``.

A change that moves any of these bits fails those tests; where it is meant, re-record with
``.venv/bin/python scripts/record_golden.py`` (and say why in the commit). The functions here are what
both the tests and the script compute.
"""

from __future__ import annotations

import hashlib
import json
import random
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
GOLDEN = Path(__file__).resolve().parent / "golden"
CHECKPOINTS = ROOT / "agents" / "checkpoints"

# ----------------------------------------------------------------------------- reward engine

#: case name -> (scenario, the training config's source: a shipped checkpoint's role, or a config dict)
PROGRESS_DELTA = {"trained_roles": ["ego"], "drivers": {}, "command": "",
                  "scenario_params": {"action_repeat": 5, "reward_period": 1, "reward_mode": "progress"},
                  "progress_shaping": "delta", "robustness_shaping": 0.5, "shaping_scale": 30.0, "chart_rewards": None}
REWARD_CASES = {
    "overtaking_v0-ego": ("overtaking_v0", "ego"),
    "zipper_v1-a": ("zipper_v1", "a"),
    "zipper_v1-b": ("zipper_v1", "b"),
    "overtaking_oncoming_v0-ego": ("overtaking_oncoming_v0", "ego"),
    "progress_delta": ("overtaking_v0", PROGRESS_DELTA),  # tscbench train --reward progress (the CLI default)
}


#: the zipper traffic whose training commands the reward cases recorded: the cloned A and C, shipped as
#: the default until stop 39 (issue 21), and the cloned reference B (until stop 40), now examples/cloned_zipper_v1
CLONED_ZIPPER = ROOT / "examples" / "cloned_zipper_v1"
#: the overtaking agent the paper's recipe trained (Eq. 3, behaviour cloning), shipped until stop 40, now here
CLONED_OVERTAKING = ROOT / "examples" / "cloned_overtaking_v0"
#: the oncoming-traffic ego taught with demonstrations (Eq. 3, cloning, relabelling), shipped until stop 41, now here
CLONED_ONCOMING = ROOT / "examples" / "cloned_overtaking_oncoming_v0"
#: where the recorded checkpoints that no longer ship live: (scenario, role) -> the folder holding <role>/
RECORDED = {("zipper_v1", "a"): CLONED_ZIPPER, ("zipper_v1", "b"): CLONED_ZIPPER, ("zipper_v1", "c"): CLONED_ZIPPER,
            ("overtaking_v0", "ego"): CLONED_OVERTAKING, ("overtaking_oncoming_v0", "ego"): CLONED_ONCOMING}


def checkpoint_config(scenario: str, role: str) -> dict:
    """The training config a recorded checkpoint records (``meta.json``): a shipped one, or, for
    one that was replaced by a chart-taught checkpoint, the recorded one (:data:`RECORDED`)."""
    folder = RECORDED.get((scenario, role), CHECKPOINTS / scenario)
    return json.loads((folder / role / "meta.json").read_text())["config"]


def case_config(case: str) -> tuple[str, dict, int]:
    """(scenario, training config, decisions) of a reward case."""
    scenario, source = REWARD_CASES[case]
    config = checkpoint_config(scenario, source) if isinstance(source, str) else source
    return scenario, config, 300 if case == "progress_delta" else 420


def drive_rewards(config: dict, scenario: str, worlds: int = 6, decisions: int = 420, seed: int = 11) -> np.ndarray:
    """The core's float64 rewards, decisions x trained roles x worlds, through the TorchRL env on
    seeded episodes (a noisy scripted driver's actions, auto-reset on done), with the float32 terms
    of each step checked to add up to the reward."""
    import torch
    from torchrl.envs.utils import step_mdp

    from agents.policy import from_vehicle_action
    from agents.run_options import parse_driver
    from agents.torchrl_env import CoreEnv
    from scenarios.reward_spec import RewardSpec

    roles = config["trained_roles"]
    drivers = {r: parse_driver(scenario, r, d) for r, d in config["drivers"].items()}
    steer = 0.1 if "--max-steer 0.1" in config["command"] else None
    env = CoreEnv(scenario, worlds, roles, drivers=drivers, params=dict(config["scenario_params"]), seed=seed,
                  reward=RewardSpec.from_checkpoint_config(config), max_steer=steer)
    guides = {r: parse_driver(scenario, r, "compliant") for r in roles}
    rng = np.random.default_rng(seed)
    td = env.reset()
    out = np.zeros((decisions, len(roles), worlds))
    for n in range(decisions):
        for r in roles:
            g = from_vehicle_action(guides[r].act_batch(env.core, r), env.vehicle_low, env.vehicle_high)
            td[r, "action"] = torch.as_tensor(np.clip(g + rng.normal(0, 0.3, g.shape), -1, 1), dtype=torch.float32)
        stepped = env.step(td)
        rewards = env.core.reward_values.copy()  # float64, before a reset of the worlds that ended
        td = env.maybe_reset(step_mdp(stepped))
        for j, r in enumerate(roles):
            out[n, j] = rewards[env.core.role_index[r]]
            terms = stepped["next", r, "reward_terms"].numpy().astype(np.float64)
            assert np.allclose(terms.sum(axis=1), out[n, j], atol=1e-5), (n, r)  # float32 terms add up
    return out


def reward_file(case: str) -> Path:
    return GOLDEN / "reward_engine" / f"{case}.npz"


# ----------------------------------------------------------------------------- linear forms

ENTS = ("ego", "other", "third")
ATTRS = ("x", "y", "v", "heading", "length", "width")
REGS = ("works.x_min", "works.x_max", "works.y_min", "works.y_max", "lane.y_min", "lane.y_max")
CONSTS = (0.5, 1.0, 2.0, 3.0, 7.25, 100.0, 0.1, 0.3, 0.7, 1e-3, 3.0e5, 1.1, 0.2, 50.0)
FACTORS = (2.0, 0.5, -3.0, 4.0, 0.1, 0.3, 1.1, 3.0, -0.7)
HEAD = """name: gen
entities: {ego: vehicle, other: vehicle, third: vehicle}
regions:
  lane: {y_min: -4.0, y_max: 0.0}
  works: {x_min: 10.0, x_max: 60.0, y_min: 0.0, y_max: 4.0}
chart:
  seq:
"""
CHART_FILES = sorted((ROOT / "tsc_core" / "charts").glob("*.yaml")) + sorted(
    p for p in (ROOT / "examples").rglob("*.yaml") if "build" not in p.relative_to(ROOT).parts)  # not a pip build's copy


def gen_num(rng: random.Random, pool: list[str], depth: int = 0) -> str:
    """A generated numeric view expression: nested + and -, unary minus, scaled parts, constants."""
    r = rng.random()
    if depth > 3 or r < 0.3:
        c = rng.random()
        return rng.choice(pool) if c < 0.5 else rng.choice(REGS) if c < 0.7 else repr(rng.choice(CONSTS))
    if r < 0.6:
        return f"({gen_num(rng, pool, depth + 1)} {rng.choice('+-')} {gen_num(rng, pool, depth + 1)})"
    if r < 0.7:
        return f"-({gen_num(rng, pool, depth + 1)})"
    if r < 0.93:
        k, inner = rng.choice(FACTORS), gen_num(rng, pool, depth + 1)
        return rng.choice([f"({k} * {inner})", f"({inner} * {k})", f"({inner} / {k})"])
    if r < 0.96:
        return f"({gen_num(rng, pool, depth + 1)} * {gen_num(rng, pool, depth + 1)})"
    return f"abs({gen_num(rng, pool, depth + 1)})"


def gen_charts(seed: int, n: int) -> list:
    """Chart files of 1-3 nodes, each an ``and`` of 1-3 comparisons over 1-3 attributes (repeats likely)."""
    from tsc_core import loads
    from tsc_core.syntax.chartfile import ChartFileError

    rng, out = random.Random(seed), []
    while len(out) < n:
        nodes = []
        for k in range(rng.choice([1, 2, 3])):
            atoms = []
            for _ in range(rng.choice([1, 2, 3])):
                pool = [f"{rng.choice(ENTS)}.{rng.choice(ATTRS)}" for _ in range(rng.choice([1, 2, 3]))]
                atoms.append(f"{gen_num(rng, pool)} {rng.choice(['<', '<=', '>=', '>'])} {gen_num(rng, pool)}")
            nodes.append((f"N{k}", " and ".join(atoms)))
        try:
            out.append(loads(HEAD + "".join(f'    - node: {a}\n      view: "{v}"\n' for a, v in nodes)))
        except ChartFileError:  # e.g. a literal division by zero: refused at load, not what is tested
            continue
    return out


def all_charts() -> list:
    """The shipped charts, the examples' and 300 generated ones (the golden file's order)."""
    from tsc_core import load

    return [load(p) for p in CHART_FILES] + gen_charts(15, 300)


def _digest(*parts: bytes | str) -> str:
    h = hashlib.sha256()
    for p in parts:
        h.update(p.encode() if isinstance(p, str) else p)
        h.update(b"\0")
    return h.hexdigest()[:20]


def letters_digest(cf) -> str:
    """The compiled letters of one chart: margins and truth values on 32 fixed random states, the
    linear forms (coefficient bytes and constants in hex) and the atoms."""
    from tsc_core.evaluation.letters import Letters

    roles = tuple(cf.board.entities)
    lt = Letters(roles, [cf.compile(0.1)])
    flat = np.random.default_rng(0).normal(0.0, 30.0, (32, 7 * len(roles)))
    m, v = np.zeros((32, len(lt.atoms))), np.zeros((32, len(lt.atoms)), dtype=bool)
    lt.eval_cmp(flat, m, v)
    forms = [w.tobytes() + float(c).hex().encode() for w, c in lt.linear_form.values()]
    return _digest(m.tobytes(), v.tobytes(), *forms, *(str(a) for a in lt.atoms))


def drawing_digest(cf) -> str:
    from tsc_core.drawing.chart import draw_chart

    return _digest(draw_chart(cf))


def linform_digests() -> dict[str, list[str]]:
    charts = all_charts()
    return {"letters": [letters_digest(cf) for cf in charts], "drawings": [drawing_digest(cf) for cf in charts]}


LINFORM = GOLDEN / "linform.json"
