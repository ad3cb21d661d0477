"""Render one episode of a scenario with scripted drivers or trained agents to an animated GIF (or MP4).

    .venv/bin/python scripts/render_episode.py zipper_v1 docs/img/zipper_compliant.gif --seed 3
    .venv/bin/python scripts/render_episode.py zipper_v1 late.gif --driver b=late
    .venv/bin/python scripts/render_episode.py zipper_v1 docs/img/zipper_trained.gif --seed 3 --agents agents/checkpoints/zipper_v1

Every role is driven by its scripted ``compliant`` driver unless ``--driver ROLE=SPEC`` says
otherwise: any controller spec of :mod:`scenarios.controller_spec` that drives one vehicle
(``NAME`` / ``builtin:NAME``, ``checkpoint:PATH``, ``file.py:NAME``, ``package.module:NAME``,
``exec:COMMAND``); ``--agents DIR`` puts the checkpoint ``DIR/<role>`` in charge of every role that
has one. The episode runs at the bench's decision period (``--action-repeat``, default 5 sim steps of
0.02 s, as ``tscbench run``, ``eval`` and training: a checkpoint acts as it was trained). Each frame
shows the current node of every role's chart; the verdicts of all charts are printed at the end. Exit
status 2 (with the reason) for a bad argument.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import agents.controller_specs  # noqa: F401 - registers checkpoint: and mix:
import scenarios
from agents.run_options import TRAIN_PARAMS
from scenarios.controller_spec import ControllerSpecError, make_controller, parse_role_spec, parse_spec
from scenarios.controllers import as_controller
from scenarios.drivers import lookup
from scenarios.protocol import make_hello
from scenarios.render import record_episode
from tscbench.cli import HelpFormatter


def _controller(text: str, scenario: str, role: str):
    """A scripted driver stays its name (driven inside the core); any other spec (``checkpoint:``
    included: its lane-offset or road-position action is steered by the tracking law, as in the
    bench) a controller, started with the bench's hello."""
    spec = parse_spec(text, "controller")
    if spec.form == "builtin":
        lookup(scenario, role, spec.body)  # a clear error now for an unknown name
        return spec.body
    return make_controller(spec, scenario, role)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0], formatter_class=HelpFormatter)
    ap.add_argument("scenario", help="scenario id, e.g. zipper_v1")
    ap.add_argument("out", help="FILE.gif or FILE.mp4 (MP4 needs imageio-ffmpeg)")
    ap.add_argument("--seed", type=int, default=0, help="seed of the episode")
    ap.add_argument("--driver", action="append", default=[], metavar="ROLE=SPEC",
                    help="who drives ROLE: NAME, checkpoint:PATH, file.py:NAME, module:NAME or exec:COMMAND (repeatable)"
                         " (default: each role's compliant driver)")
    ap.add_argument("--agents", metavar="DIR",
                    help="folder of checkpoints (<role>/policy.pt): they drive the roles they cover (default: none)")
    ap.add_argument("--action-repeat", type=int, default=TRAIN_PARAMS["action_repeat"], metavar="N",
                    help="sim steps per decision, as the bench (default: %(default)s)")
    ap.add_argument("--every", type=int, default=5, help="keep a frame every N decisions")
    ap.add_argument("--fps", type=float, default=10, help="frames per second of the animation")
    args = ap.parse_args(argv)
    try:
        sc = scenarios.get(args.scenario)
        names = {r: "compliant" for r in sc.roles}
        if args.agents:
            names.update({r: f"checkpoint:{Path(args.agents) / r}" for r in sc.roles
                          if (Path(args.agents) / r / "policy.pt").exists()})
        names.update(dict((r, s.text) for r, s in (parse_role_spec(i, "--driver", sc.roles) for i in args.driver)))
        drivers = {r: _controller(n, args.scenario, r) for r, n in names.items()}
    except (ControllerSpecError, ValueError, KeyError) as exc:
        print(f"render_episode: {exc}", file=sys.stderr)
        return 2
    lead = sc.agent_roles[0]  # stays an agent (PettingZoo needs one), driven by its driver here
    if args.action_repeat < 1:
        print(f"render_episode: --action-repeat must be >= 1, got {args.action_repeat}", file=sys.stderr)
        return 2
    env = scenarios.make(args.scenario, render_mode="rgb_array", action_repeat=args.action_repeat,
                         controllers={r: d for r, d in drivers.items() if r != lead})
    ctrl = as_controller(lookup(args.scenario, lead, drivers[lead]) if isinstance(drivers[lead], str) else drivers[lead])
    started = [c for c in drivers.values() if callable(getattr(c, "start", None))]
    for r, c in drivers.items():  # controllers under test get the bench's hello (bounds, observation names)
        if c in started:
            lim = env.core.limits
            c.start(make_hello(scenario=args.scenario, role=r, dt=env.core.dt,
                               observation_names=list(env.core.observation_names(r)),
                               action_low=[lim.a_min, -lim.delta_max], action_high=[lim.a_max, lim.delta_max],
                               regions={k: dict(v) for cf in sc.chart_files().values() for k, v in cf.regions.items()}))
    print("drivers:", names)
    begun = []

    def lead_action(agent, obs):
        if not begun:  # the env resets the controllers it drives; the lead's is driven here, so reset it here
            ctrl.reset(env.controller_info(agent))
            begun.append(True)
        return ctrl.act(obs, env.controller_info(agent))

    try:
        record_episode(env, args.out, seed=args.seed, every=args.every, fps=args.fps, actions=lead_action)
    finally:
        for c in started:
            c.close()
    print({k: str(v[0]) for k, v in env.core.verdicts().items()})
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
