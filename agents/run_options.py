"""Option values shared by the commands that run episodes (train, eval, reward-check, sweeps, the
shipped checkpoints): the training setup's scenario parameters and discount, driver specs,
``--param`` values and the progress bar. The bench and the reward check read them here, so that
nothing below the ``train`` command imports :mod:`agents.train` (docs/design.md sec. 10).
"""

from __future__ import annotations

from typing import Any

__all__ = ["TRAIN_GAMMA", "TRAIN_PARAMS", "parse_driver", "parse_value", "progress"]

#: The scenario parameters of the training setup: one decision every 5 sim steps (0.1 s), the
#: chart reward paid every decision (docs/results.md).
TRAIN_PARAMS = {"action_repeat": 5, "reward_period": 1}
#: The discount per decision that ``tscbench train --gamma`` defaults to (:class:`agents.sac.SACConfig`'s).
TRAIN_GAMMA = 0.99


def parse_driver(scenario_id: str, role: str, spec: str) -> Any:
    """The batched driver of a spec (:func:`scenarios.controller_spec.make_driver`): ``builtin:NAME`` /
    ``NAME`` (scripted), ``checkpoint:PATH``, ``mix:SPEC+SPEC[@SA,SS]``, ``file.py:NAME`` with
    ``act_batch``. A bad spec is a :class:`~scenarios.controller_spec.ControllerSpecError` (ValueError)."""
    from scenarios.controller_spec import make_driver

    from . import controller_specs  # noqa: F401 - registers checkpoint: and mix:

    return make_driver(spec, scenario_id, role)


def parse_value(v: str) -> Any:
    """A ``--param`` value as written: an int, else a float, else ``true`` / ``false``, else the text."""
    for cast in (int, float):
        try:
            return cast(v)
        except ValueError:
            pass
    if v.lower() in ("true", "false"):
        return v.lower() == "true"
    return v


def _stderr_is_tty() -> bool:
    import sys

    try:
        return bool(sys.stderr.isatty())
    except (AttributeError, ValueError):  # replaced or closed stderr
        return False


class _NoBar:
    def update(self, n: int = 1) -> None: ...
    def set_postfix(self, **kw: Any) -> None: ...
    def set_postfix_str(self, s: str) -> None: ...
    def close(self) -> None: ...


def progress(total: int, desc: str, unit: str = "step", unit_scale: bool = True, quiet: bool = False,
             tty_only: bool = False):
    """A tqdm bar on stderr (a silent stand-in when ``quiet`` or where tqdm is missing): steps by
    default, ``unit="episode", unit_scale=False`` for the bench and the falsifier. ``tty_only``:
    silent too when stderr is not a terminal (eval, reward-check: their output is read by programs)."""
    if quiet or (tty_only and not _stderr_is_tty()):
        return _NoBar()
    try:
        from tqdm import tqdm
    except ImportError:
        return _NoBar()
    return tqdm(total=total, desc=desc, unit=unit, unit_scale=unit_scale, dynamic_ncols=True)
