"""``tscbench params SCENARIO``: the scenario's declared logical parameter space (numpy only, no torch)."""

from __future__ import annotations

import sys

from tsc_core.io.exitstatus import EXIT_OK, EXIT_USAGE
from tsc_core.io.strictjson import dumps_strict


def add_params_arguments(p) -> None:
    p.add_argument("scenario", help="scenario id, e.g. zipper_v1")
    p.add_argument("--param", action="append", default=[], metavar="NAME=VALUE",
                   help="scenario parameter (repeatable) the space depends on (e.g. spawn_spread, x_other)")
    p.add_argument("--json", action="store_true", help="the space as one JSON object")


def cmd_params(args) -> int:
    import scenarios
    from scenarios.space import space_of

    try:
        sc = scenarios.get(args.scenario)
    except KeyError as exc:
        print(f"tscbench params: {exc.args[0]}", file=sys.stderr)
        return EXIT_USAGE
    from agents.argcheck import ArgError, check_episode_size
    from agents.run_options import ParamError, parse_params

    try:
        fixed, swept = parse_params(args.param)
        if swept:
            raise ParamError("--param: one value per parameter here (no sweeps)")
        params = sc.params_cls.from_kwargs(**fixed)
        check_episode_size(params)  # the limits of tscbench run: a space for episodes that cannot run is refused
    except (ParamError, scenarios.ParamsError, TypeError, ArgError) as exc:
        print(f"tscbench params: {exc}", file=sys.stderr)
        return EXIT_USAGE
    space = space_of(sc, params)
    if args.json:
        print(dumps_strict(space.as_dict(), indent=1))
    else:
        print(space.table())
    return EXIT_OK
