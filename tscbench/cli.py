"""tscbench: check recorded traces, draw charts, train and evaluate agents, run the bench.

Subcommands import only what they need: ``check`` and ``draw`` load numpy, shapely and yaml
(never torch); ``train``, ``eval`` and ``run`` load the simulation and learning stacks when they
run. Every option's help shows its default (:class:`HelpFormatter`); words: a *decision* is one
policy action (held for ``action_repeat`` sim steps), a *sim step* is one step of ``dt`` (0.02 s).

Exit status (``tsc_core.io.exitstatus``, ``docs/exit-status.md``): 0 success (every trace/episode
satisfies every chart), 1 a chart was violated, 2 usage or input error, 3 the controller under
test faulted (``run``), 4 an internal error (a bug; the traceback goes to a log file named in
the one line printed), 5 invalid episodes (``run``), 130/143/129 SIGINT/SIGTERM/SIGHUP.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Callable, Sequence

from tsc_core.io.exitstatus import EXIT_FAULT, EXIT_INTERNAL, EXIT_OK, EXIT_USAGE, EXIT_VIOLATED

__all__ = ["EXIT_FAULT", "EXIT_INTERNAL", "EXIT_OK", "EXIT_USAGE", "EXIT_VIOLATED", "HelpFormatter", "build_parser", "main"]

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
    p.add_argument("--out", "-o", metavar="FILE", help="FILE.svg or FILE.png (PNG needs cairosvg) (default: SVG on stdout)")
    p.add_argument("--highlight", metavar="NODE", action="append", default=[], help="mark this node (repeatable)")
    p.add_argument("--title", help="title above the drawing (default: the chart's name)")


@command("train", "train SAC agents for a scenario's roles, judged by the monitors", "agents.train:main")
def _train_args(p: argparse.ArgumentParser) -> None:
    from agents.train_options import add_arguments

    add_arguments(p)


@command("eval", "evaluate trained agents on held-out test seeds, judged by the monitors (one JSON line)",
         "bench.eval:cmd_eval")
def _eval_args(p: argparse.ArgumentParser) -> None:
    from bench.eval import add_eval_arguments

    add_eval_arguments(p)


@command("reward-check", "does a reward spec pay doing the job more than idling? scripted and degenerate behaviours"
         " ranked by discounted return", "bench.reward_check:cmd_reward_check")
def _reward_check_args(p: argparse.ArgumentParser) -> None:
    from bench.reward_check import add_reward_check_arguments

    add_reward_check_arguments(p)


@command("run", "run the bench: a controller under test in a scenario, judged by its rule charts", "bench.run_cli:cmd_run")
def _run_args(p: argparse.ArgumentParser) -> None:
    from bench.run_cli import add_run_arguments

    add_run_arguments(p)


@command("stress", "the stress suite: scripted behaviours of the car under test against the traffic, with blame",
         "bench.stress:cmd_stress")
def _stress_args(p: argparse.ArgumentParser) -> None:
    from bench.stress import add_stress_arguments

    add_stress_arguments(p)


@command("params", "list a scenario's declared parameter space (names, units, ranges, distributions)",
         "tscbench.params_cmd:cmd_params")
def _params_args(p: argparse.ArgumentParser) -> None:
    from tscbench.params_cmd import add_params_arguments

    add_params_arguments(p)


@command("reward-spec", "each role's reward terms, weights and pay rules in one table (a reward spec on a scenario)",
         "tscbench.reward_spec_cmd:cmd_reward_spec")
def _reward_spec_args(p: argparse.ArgumentParser) -> None:
    from tscbench.reward_spec_cmd import add_reward_spec_arguments

    add_reward_spec_arguments(p)


@command("falsify", "search the parameter space for situations where the controller under test breaks its rule",
         "bench.falsify.search:cmd_falsify")
def _falsify_args(p: argparse.ArgumentParser) -> None:
    from bench.falsify.search import add_falsify_arguments

    add_falsify_arguments(p)


@command("demo", "the zipper bench with the bundled example controller (the README's main job)", "bench.run_cli:cmd_demo")
def _demo_args(p: argparse.ArgumentParser) -> None:
    from bench.run_cli import add_demo_arguments

    add_demo_arguments(p)


def resolve_chart_path(arg: str) -> str:
    """A path, or the stem of a shipped chart (``overtaking``, ``zipper_rule``, ...)."""
    from pathlib import Path

    try:
        there = Path(arg).exists()
    except OSError:  # a name too long for the file system, say: the loader says so, naming it
        return arg
    if there or "/" in arg or arg.endswith((".yaml", ".yml", ".json")):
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
    """Each trace is judged on its own: a bad trace prints an error line (status 2 overall) and
    does not discard the verdicts of the good ones."""
    from tsc_core import TraceError, read_csv
    from tsc_core.evaluation.explain import check_explained
    from tsc_core.io.exitstatus import combine
    from tsc_core.io.strictjson import CHART_NOTES, dumps_strict, unstring
    from tsc_core.semantics.automata import TooLargeError

    chart = load_chart_or_exit(args.chart, "check")
    if chart is None:
        return EXIT_USAGE
    needed = {f"{e}.{a}" for v in chart.views.values() for e, a in v.attributes()}
    results = []
    statuses = []
    for path in args.traces:
        try:
            trace = read_csv(path, needed)
            res, why = check_explained(chart, trace)
        except TraceError as exc:
            print(f"tscbench check: {exc}", file=sys.stderr, flush=True)
            statuses.append(EXIT_USAGE)
            continue
        except TooLargeError as exc:
            print(f"tscbench check: {chart.path}: chart {chart.name!r} is too large to monitor: {exc}", file=sys.stderr)
            return EXIT_USAGE
        results.append((path, res, why))
        statuses.append(EXIT_VIOLATED if res.verdict == "violated" else EXIT_OK)
        if args.json:
            # an infinite robustness or margin: null with the reason (tsc_core.io.strictjson), as report.json
            print(dumps_strict(unstring({"trace": path, **res.as_dict(), "explanation": why.as_dict()}), CHART_NOTES),
                  flush=True)
    if not args.json and results:
        _print_check_table(chart.name, results)
    return combine(*statuses)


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


class HelpFormatter(argparse.ArgumentDefaultsHelpFormatter):
    """Every option's help ends with its default: ``(default: VALUE)`` from the parser (so it
    cannot disagree with what runs), ``off`` for a flag, ``none`` for an empty repeatable option;
    an option whose default is ``None`` must say in words what it means (``(default: ...)``)."""

    def _get_help_string(self, action: argparse.Action) -> str:
        text = action.help or ""
        if not action.option_strings or action.default is argparse.SUPPRESS or "(default:" in text:
            return text
        if action.required:
            return text if "required" in text else f"{text} (required)"
        if isinstance(action, (argparse._StoreTrueAction, argparse._StoreFalseAction)):
            return f"{text} (default: {'on' if action.default else 'off'})"
        if action.default is None:
            return text  # tests/test_help.py requires a hand-written (default: ...) here
        if action.default == []:
            return f"{text} (default: none)"
        return f"{text} (default: %(default)s)"


def build_parser(only: str | None = None) -> argparse.ArgumentParser:
    """The parser of every subcommand; ``only``: the options of that subcommand alone (the others
    are listed, without theirs: their option modules are not imported), which parses its command
    lines as the full parser does."""
    parser = argparse.ArgumentParser(prog="tscbench", description=__doc__.split("\n\n")[0],
                                     formatter_class=HelpFormatter)
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for name, (help_text, add_args, _) in _COMMANDS.items():
        p = sub.add_parser(name, help=help_text, description=help_text, formatter_class=HelpFormatter)
        if only is None or name == only:
            add_args(p)
    return parser


_CONTAINED = ("run", "demo", "falsify")
"""Commands that start controller programs: as the program (not a library call), ``tscbench``
becomes their child subreaper and kills what they leave behind (``scenarios.process``)."""


MAX_MESSAGE_CHARS = 4000
"""The longest write to stderr a command makes: a message that echoes a hostile input (a 100,000
character scenario name, --reward-spec or path) is cut in its middle, saying how much is left out."""


class _CappedWrites:
    """``sys.stderr`` while a command runs: each write of more than :data:`MAX_MESSAGE_CHARS`
    keeps its start and its end (where the messages put what is known or expected)."""

    def __init__(self, stream) -> None:
        self._stream = stream

    def write(self, text: str) -> int:
        if len(text) > MAX_MESSAGE_CHARS:
            head, tail = MAX_MESSAGE_CHARS // 2, MAX_MESSAGE_CHARS // 2 - 500
            text = f"{text[:head]} ... ({len(text) - head - tail:,} characters left out) ... {text[-tail:]}"
        return self._stream.write(text)

    def __getattr__(self, name: str):
        return getattr(self._stream, name)


def main(argv: Sequence[str] | None = None) -> int:
    """The ``tscbench`` program. ``argv=None`` (the real command line) also contains controller
    processes that escape their process group (:data:`_CONTAINED`); a call with an explicit
    ``argv`` (tests, scripts) leaves the calling process's children alone."""
    from tsc_core.io.exitstatus import Interrupted, install_signal_handlers, restore_signal_handlers

    words = sys.argv[1:] if argv is None else list(argv)
    # a command line naming its subcommand first needs only that one's options (start-up time)
    parser = build_parser(words[0] if words and words[0] in _COMMANDS else None)
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:  # argparse exits 2 on usage errors, 0 for --help
        return int(exc.code or 0) if not isinstance(exc.code, str) else EXIT_USAGE
    module, func = _COMMANDS[args.command][2].split(":")
    import importlib
    import threading

    handlers = install_signal_handlers() if threading.current_thread() is threading.main_thread() else {}
    real_stderr = sys.stderr
    sys.stderr = _CappedWrites(real_stderr)
    contain = argv is None and args.command in _CONTAINED
    if contain:
        from scenarios.process import become_subreaper

        become_subreaper()
    try:
        status = getattr(importlib.import_module(module), func)(args)
        if not isinstance(status, int) or isinstance(status, bool):
            raise TypeError(f"command {args.command!r} returned {status!r}, not an exit status")
        return status
    except Interrupted as exc:
        print(f"tscbench: {exc.signame}: stopped", file=sys.stderr)
        return exc.status
    except KeyboardInterrupt:
        print("tscbench: interrupted", file=sys.stderr)
        return 130
    except BaseException as exc:  # noqa: BLE001 - anything else is a bug: one line, log, exit 4
        signal_exc = signal_in_chain(exc)
        if signal_exc is not None:  # a signal that third-party cleanup (torch, tensordict) turned into another error
            print(f"tscbench: {getattr(signal_exc, 'signame', 'interrupted')}: stopped", file=sys.stderr)
            return getattr(signal_exc, "status", 130)
        return internal_error(exc, args.command)
    finally:
        if isinstance(sys.stderr, _CappedWrites):
            sys.stderr = real_stderr
        if contain:
            _sweep_orphans()
        restore_signal_handlers(handlers)


def _sweep_orphans() -> None:
    try:
        from scenarios.process import kill_orphans

        kill_orphans()
    except Exception:  # noqa: BLE001, S110 - best effort at exit
        pass


def signal_in_chain(exc: BaseException) -> BaseException | None:
    """The ``KeyboardInterrupt`` (an :class:`Interrupted` for SIGTERM / SIGHUP) that ``exc`` was
    raised while handling, if any: a signal that arrives inside library code can surface as that
    library's own error (tensordict raises a RuntimeError while unwinding a vmap), and the run was
    still stopped by the signal, not by a bug. None when no signal is in the chain."""
    seen: set[int] = set()
    cur: BaseException | None = exc
    while cur is not None and id(cur) not in seen:
        seen.add(id(cur))
        if isinstance(cur, KeyboardInterrupt):
            return cur
        cur = cur.__cause__ or cur.__context__
    return None


def internal_error(exc: BaseException, command: str) -> int:
    """Write the traceback to a log file and print one line naming it; returns exit status 4.

    The log goes to ``$TSCBENCH_LOG_DIR`` (default: the system's temporary folder)."""
    import os
    import tempfile
    import time
    import traceback

    text = "".join(traceback.format_exception(type(exc), exc, exc.__traceback__))
    log_dir = os.environ.get("TSCBENCH_LOG_DIR") or tempfile.gettempdir()
    stamp = time.strftime("%Y%m%d-%H%M%S", time.gmtime())
    where = "(no log could be written)"
    try:
        os.makedirs(log_dir, exist_ok=True)
        fd, where = tempfile.mkstemp(prefix=f"tscbench-{command}-{stamp}-", suffix=".log", dir=log_dir)
        with os.fdopen(fd, "w", encoding="utf-8") as fh:
            fh.write(f"tscbench {command}: internal error\nargv: {sys.argv!r}\n\n{text}")
    except OSError:
        sys.stderr.write(text)
    what = " ".join(f"{type(exc).__name__}: {exc}".split())[:300]
    print(f"tscbench: internal error (a bug, please report it): {what}; traceback in {where}", file=sys.stderr)
    return EXIT_INTERNAL


if __name__ == "__main__":
    raise SystemExit(main())
