"""Help texts (issue 15): every subcommand's --help works, every option shows its default, no
reST markup leaks into the terminal, and the train options agree with SACConfig's defaults."""

from __future__ import annotations

import argparse
import dataclasses
import re
import subprocess
import sys
from pathlib import Path

import pytest

from tscbench.cli import HelpFormatter, build_parser, main

ROOT = Path(__file__).resolve().parents[1]


def subparsers() -> dict[str, argparse.ArgumentParser]:
    parser = build_parser()
    sub = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    return dict(sub.choices)


def option_help(parser: argparse.ArgumentParser, action: argparse.Action) -> str:
    """The help text argparse prints for ``action`` (defaults filled in)."""
    formatter = parser._get_formatter()
    return formatter._expand_help(action) if action.help else ""


def check_options(parser: argparse.ArgumentParser) -> list[str]:
    bad = []
    for action in parser._actions:
        if not action.option_strings or isinstance(action, argparse._HelpAction):
            continue
        text = option_help(parser, action)
        if not re.search(r"\((default: [^)]|required)", text):
            bad.append(f"{action.option_strings[0]}: {text!r}")
    return bad


def test_every_subcommand_is_walked():
    assert {"check", "draw", "train", "eval", "run", "stress", "demo"} <= set(subparsers())


@pytest.mark.parametrize("name", sorted(subparsers()))
def test_every_option_shows_its_default(name, capsys):
    parser = subparsers()[name]
    assert parser.formatter_class is HelpFormatter
    assert check_options(parser) == []
    assert main([name, "--help"]) == 0
    text = capsys.readouterr().out
    assert "``" not in text and ":mod:" not in text and ":func:" not in text
    for action in parser._actions:  # and what argparse printed has it too
        for opt in action.option_strings:
            assert opt in text


def test_top_level_help_has_no_markup(capsys):
    assert main(["--help"]) == 0
    text = capsys.readouterr().out
    assert "``" not in text and text.startswith("usage: tscbench")
    assert "tscbench: check recorded traces" in text


def test_the_formatter_shows_what_runs():
    """The default comes from the parser, so the help cannot disagree with what runs."""
    p = argparse.ArgumentParser(formatter_class=HelpFormatter)
    p.add_argument("--n", type=int, default=16, help="worlds")
    p.add_argument("--flag", action="store_true", help="a flag")
    p.add_argument("--many", action="append", default=[], help="repeatable")
    p.add_argument("--maybe", help="what None means (default: the scenario's)")
    p.add_argument("--undocumented", help="None, not explained")
    texts = {a.dest: option_help(p, a) for a in p._actions if a.help}
    assert texts["n"] == "worlds (default: 16)"
    assert texts["flag"] == "a flag (default: off)"
    assert texts["many"] == "repeatable (default: none)"
    assert texts["maybe"] == "what None means (default: the scenario's)"
    assert check_options(p) == ["--undocumented: 'None, not explained'"]  # the check can fail


def test_train_defaults_are_the_config_defaults():
    from agents.sac import SACConfig

    fields = {f.name: f.default for f in dataclasses.fields(SACConfig)}
    args = subparsers()["train"].parse_args(["zipper_v1"])
    pairs = {"steps": "total_steps", "num_envs": "num_envs", "gamma": "gamma", "eval_every": "eval_every",
             "eval_episodes": "eval_episodes", "updates_per_batch": "updates_per_batch", "seed": "seed"}
    for opt, field in pairs.items():
        assert getattr(args, opt) == fields[field], (opt, getattr(args, opt), fields[field])
    assert args.actor_lr is None and fields["actor_lr"] is None


def test_render_script_help_shows_defaults():
    out = subprocess.run([sys.executable, str(ROOT / "scripts" / "render_episode.py"), "--help"],
                         capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    for opt in ("--seed", "--every", "--fps", "--driver", "--agents"):
        block = out.stdout.split("options:", 1)[1].split(f"  {opt}", 1)[1].split("\n  -", 1)[0]
        assert "(default:" in " ".join(block.split()), (opt, block)


def test_decision_and_sim_step_words():
    """One meaning per word: no docstring or help says "env step" any more."""
    hits = []
    for folder in ("agents", "scenarios", "tscbench", "tsc_core"):
        for f in sorted((ROOT / folder).rglob("*.py")):
            for n, line in enumerate(f.read_text().splitlines(), 1):
                if re.search(r"\benv steps?\b", line, re.I) and "env_steps" not in line:
                    hits.append(f"{f.relative_to(ROOT)}:{n}: {line.strip()}")
    assert hits == []
