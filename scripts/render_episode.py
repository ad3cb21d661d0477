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
from scenarios.drivers import DRIVERS  # noqa: E402
from scenarios.render import record_episode  # noqa: E402


class _PolicyController:
    """A checkpoint as a per-episode controller (deterministic numpy forward pass)."""

    def __init__(self, path: str) -> None:
        from agents.policy import NumpyPolicy

        self.policy = NumpyPolicy.load(path)

    def reset(self, info: dict) -> None:
        return None

    def act(self, observation, info: dict):
        return self.policy.act(observation)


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
    drivers = {r: _PolicyController(n[len("checkpoint:"):]) if n.startswith("checkpoint:") else n
               for r, n in names.items()}
    lead = sc.agent_roles[0]  # stays an agent (PettingZoo needs one), driven by its driver here
    env = scenarios.make(args.scenario, render_mode="rgb_array",
                         controllers={r: d for r, d in drivers.items() if r != lead})
    ctrl = drivers[lead] if not isinstance(drivers[lead], str) else DRIVERS[args.scenario][lead][drivers[lead]].as_controller()
    print("drivers:", names)
    record_episode(env, args.out, seed=args.seed, every=args.every, fps=args.fps,
                   actions=lambda agent, obs: ctrl.act(obs, env.controller_info(agent)))
    print({k: str(v[0]) for k, v in env.core.verdicts().items()})
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
