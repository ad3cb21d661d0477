"""``tscbench``: check recorded traces, draw charts, train agents, run the bench.

Subcommands import only what they need: ``check`` and ``draw`` load numpy, shapely and yaml
(never torch); ``train`` and ``run`` load the simulation and learning stacks when they run.

Exit status: 0 success (every trace/episode satisfies every chart), 1 a chart was violated,
2 usage or input error, 3 the controller under test faulted (``run``).
"""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Callable, Sequence

EXIT_OK, EXIT_VIOLATED, EXIT_USAGE, EXIT_FAULT = 0, 1, 2, 3

_COMMANDS: dict[str, tuple[str, Callable[[argparse.ArgumentParser], None], str]] = {}


def command(name: str, help: str, target: str) -> Callable:
    """Register a subcommand: ``target`` is ``module:function`` imported when it runs."""

    def deco(add_args: Callable[[argparse.ArgumentParser], None]) -> Callable:
        _COMMANDS[name] = (help, add_args, target)
        return add_args

    return deco


@command("check", "check recorded traces (CSV) against a chart file", "tscbench.cli:cmd_check")
def _check_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("chart", help="chart file (YAML or JSON), or the name of a shipped chart (e.g. overtaking)")
    p.add_argument("traces", nargs="+", metavar="TRACE", help="CSV with a column t [s] and entity.attribute columns")
    p.add_argument("--json", action="store_true", help="one JSON object per trace and line")


@command("draw", "draw a chart file as a TSC diagram (SVG or PNG)", "tscbench.draw_cmd:cmd_draw")
def _draw_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("chart", help="chart file (YAML or JSON), or the name of a shipped chart (e.g. overtaking)")
    p.add_argument("--out", "-o", metavar="FILE", help="FILE.svg or FILE.png (PNG needs cairosvg); default: SVG on stdout")
    p.add_argument("--highlight", metavar="NODE", action="append", default=[], help="mark this node (repeatable)")
    p.add_argument("--title", help="title above the drawing (default: the chart's name)")


@command("train", "train SAC agents for a scenario's roles, judged by the monitors", "agents.train:main")
def _train_args(p: argparse.ArgumentParser) -> None:
    from agents.train import add_arguments

    add_arguments(p)


@command("run", "run the bench: a controller under test in a scenario, judged by its rule charts", "agents.bench:cmd_run")
def _run_args(p: argparse.ArgumentParser) -> None:
    from agents.bench import add_run_arguments

    add_run_arguments(p)


@command("demo", "the zipper bench with the bundled example controller (the README's main job)", "agents.bench:cmd_demo")
def _demo_args(p: argparse.ArgumentParser) -> None:
    from agents.bench import add_demo_arguments

    add_demo_arguments(p)


def resolve_chart_path(arg: str) -> str:
    """A path, or the stem of a shipped chart (``overtaking``, ``zipper_rule``, ...)."""
    from pathlib import Path

    if Path(arg).exists() or "/" in arg or arg.endswith((".yaml", ".yml", ".json")):
        return arg
    from tsc_core import CHARTS_DIR

    p = CHARTS_DIR / f"{arg}.yaml"
    return str(p) if p.exists() else arg


def load_chart_or_exit(arg: str, command: str):
    """The chart file named by ``arg`` (path or shipped name), or None after printing why not."""
    from tsc_core import ChartFileError, load

    try:
        return load(resolve_chart_path(arg))
    except ChartFileError as exc:
        print(f"tscbench {command}: {exc}", file=sys.stderr)
        return None


def cmd_check(args: argparse.Namespace) -> int:
    from tsc_core import TraceError, read_csv
    from tsc_core.automata import TooLargeError
    from tsc_core.explain import check_explained

    chart = load_chart_or_exit(args.chart, "check")
    if chart is None:
        return EXIT_USAGE
    needed = {f"{e}.{a}" for v in chart.views.values() for e, a in v.attributes()}
    results = []
    for path in args.traces:
        try:
            trace = read_csv(path, needed)
            res, why = check_explained(chart, trace)
        except TraceError as exc:
            print(f"tscbench check: {exc}", file=sys.stderr)
            return EXIT_USAGE
        except TooLargeError as exc:
            print(f"tscbench check: {chart.path}: chart {chart.name!r} is too large to monitor: {exc}", file=sys.stderr)
            return EXIT_USAGE
        results.append((path, res, why))
        if args.json:
            print(json.dumps({"trace": path, **res.as_dict(), "explanation": why.as_dict()}), flush=True)
    if not args.json:
        _print_check_table(chart.name, results)
    return EXIT_OK if all(r.verdict != "violated" for _, r, _ in results) else EXIT_VIOLATED


def _print_check_table(chart_name: str, results: list) -> None:
    rows = [("trace", "verdict", "robustness", "first violation", "segments")]
    for path, r, _ in results:
        segs = " ".join(f"{s['node']}[{s['start']:g},{s['end']:g})" for s in r.segments)
        fv = "-" if r.first_violation is None else f"{r.first_violation:g} s"
        rows.append((path, r.verdict, f"{r.robustness:.4g}", fv, segs or "-"))
    widths = [max(len(row[i]) for row in rows) for i in range(4)]
    print(f"chart: {chart_name}")
    for k, row in enumerate(rows):
        print("  ".join(c.ljust(w) for c, w in zip(row[:4], widths)) + "  " + row[4])
        if k == 0:
            print("  ".join("-" * w for w in widths) + "  " + "-" * 8)
    for path, r, why in results:
        if r.verdict == "violated":
            print(f"{path}: {why.summary}")
        if r.cause:
            print(f"{path}: {r.cause}")


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="tscbench", description=__doc__.split("\n\n")[0])
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for name, (help_text, add_args, _) in _COMMANDS.items():
        add_args(sub.add_parser(name, help=help_text, description=help_text))
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:  # argparse exits 2 on usage errors, 0 for --help
        return int(exc.code or 0)
    module, func = _COMMANDS[args.command][2].split(":")
    import importlib

    try:
        return int(getattr(importlib.import_module(module), func)(args))
    except KeyboardInterrupt:
        print("tscbench: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    raise SystemExit(main())
