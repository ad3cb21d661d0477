"""Render one episode of a scenario with scripted drivers or trained agents to an animated GIF (or MP4).

    .venv/bin/python scripts/render_episode.py zipper_v0 docs/img/zipper_compliant.gif --seed 3
    .venv/bin/python scripts/render_episode.py zipper_v0 late.gif --driver b=late
    .venv/bin/python scripts/render_episode.py zipper_v0 docs/img/zipper_trained.gif --seed 3 --agents agents/checkpoints/zipper_v0

Every role is driven by its scripted ``compliant`` driver unless ``--driver ROLE=NAME`` (a
scripted driver) or ``--driver ROLE=checkpoint:PATH`` says otherwise; ``--agents DIR`` puts the
checkpoint ``DIR/<role>`` in charge of every role that has one. Each frame shows the current node
of every role's chart; the verdicts of all charts are printed at the end.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import scenarios  # noqa: E402
from scenarios.controllers import CallableController, as_controller  # noqa: E402
from scenarios.drivers import lookup  # noqa: E402
from scenarios.render import record_episode  # noqa: E402


def _controller(spec: str):
    """``checkpoint:PATH`` as a per-episode controller; a scripted driver name stays a name (driven
    inside the core)."""
    if spec.startswith("checkpoint:"):
        from agents.policy import NumpyPolicy

        return CallableController(NumpyPolicy.load(spec[len("checkpoint:"):]).act, pass_info=False)
    return spec


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("scenario")
    ap.add_argument("out")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--driver", action="append", default=[], metavar="ROLE=NAME|checkpoint:PATH")
    ap.add_argument("--agents", help="folder of checkpoints (<role>/policy.pt): they drive the roles they cover")
    ap.add_argument("--every", type=int, default=25, help="keep a frame every N env steps [25]")
    ap.add_argument("--fps", type=float, default=10)
    args = ap.parse_args()
    sc = scenarios.get(args.scenario)
    names = {r: "compliant" for r in sc.roles}
    if args.agents:
        names.update({r: f"checkpoint:{Path(args.agents) / r}" for r in sc.roles
                      if (Path(args.agents) / r / "policy.pt").exists()})
    names.update(dict(item.split("=", 1) for item in args.driver))
    drivers = {r: _controller(n) for r, n in names.items()}
    lead = sc.agent_roles[0]  # stays an agent (PettingZoo needs one), driven by its driver here
    env = scenarios.make(args.scenario, render_mode="rgb_array",
                         controllers={r: d for r, d in drivers.items() if r != lead})
    ctrl = as_controller(lookup(args.scenario, lead, drivers[lead]) if isinstance(drivers[lead], str) else drivers[lead])
    print("drivers:", names)
    record_episode(env, args.out, seed=args.seed, every=args.every, fps=args.fps,
                   actions=lambda agent, obs: ctrl.act(obs, env.controller_info(agent)))
    print({k: str(v[0]) for k, v in env.core.verdicts().items()})
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
