"""Option values shared by the commands that run episodes (train, eval, reward-check, run, stress,
falsify, params, the shipped checkpoints): the training setup's scenario parameters and discount,
the one parser of driver specs (:func:`parse_driver`) and of ``--param`` (:func:`parse_params` with
sweeps, :func:`param_values` for one value per name), and the progress bar. The bench reads them
here, so that it never imports :mod:`agents.train` (docs/design.md sec. 1).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

__all__ = ["MAX_CELLS", "TRAIN_GAMMA", "TRAIN_PARAMS", "ParamError", "param_values", "parse_driver", "parse_params",
           "parse_value", "progress"]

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


def param_values(items: Sequence[str], option: str = "--param") -> dict[str, Any]:
    """``NAME=VALUE`` items -> name -> value (:func:`parse_value`; a later item wins), for the commands
    that take one value per name (train, eval, reward-check, ``--transfer``); an item without ``=``
    or without a name is a :class:`ParamError` naming ``option``."""
    out: dict[str, Any] = {}
    for item in items:
        k, sep, v = item.partition("=")
        if not sep or not k.strip():
            raise ParamError(f"{option} {item!r}: expected NAME=VALUE")
        out[k] = parse_value(v)
    return out


#: Most cells one run may have (a typo such as 0:1000:0.001 should not start a million runs).
MAX_CELLS = 10_000


class ParamError(ValueError):
    """A malformed ``--param`` item (every command turns it into exit status 2)."""


def _value(v: str) -> Any:
    return parse_value(v.strip())


def _range(name: str, text: str) -> list[Any]:
    parts = text.split(":")
    try:
        lo, hi, step = (float(p) for p in parts)
    except ValueError:
        raise ParamError(f"--param {name}={text}: LO:HI:STEP needs three numbers") from None
    if not all(math.isfinite(x) for x in (lo, hi, step)) or step <= 0 or hi < lo:
        raise ParamError(f"--param {name}={text}: need finite LO <= HI and STEP > 0")
    span = (hi - lo) / step  # may overflow to inf (0:1e308:1e-308): checked as a float, before int()
    if not math.isfinite(hi - lo) or not span + 1 <= MAX_CELLS:
        what = "more than 10**308" if not math.isfinite(span) else f"{math.floor(span + 1e-9) + 1:,}"
        raise ParamError(f"--param {name}={text}: {what} values (at most {MAX_CELLS:,} cells)")
    count = int(math.floor(span + 1e-9)) + 1
    vals = [lo + i * step for i in range(count)]
    if len(set(vals)) < count:  # a STEP below the precision of LO: the values would repeat
        raise ParamError(f"--param {name}={text}: STEP {step:g} is too small to change LO {lo:g} (values repeat)")
    vals = [round(v, 12) for v in vals]
    if all(float(p).is_integer() for p in parts):
        return [int(v) for v in vals]
    return vals


def parse_params(items: Sequence[str]) -> tuple[dict[str, Any], dict[str, list[Any]]]:
    """``--param`` items with sweeps -> (fixed values, swept values): ``NAME=VALUE``, ``NAME=V1,V2,...``
    or ``NAME=LO:HI:STEP`` (LO, LO+STEP, ... up to and including HI; at most :data:`MAX_CELLS` cells
    in all); a name given twice, an empty name or value in a list, a bad range is a :class:`ParamError`.
    ``tscbench run`` sweeps; ``falsify`` and ``params`` refuse a swept parameter themselves."""
    fixed: dict[str, Any] = {}
    swept: dict[str, list[Any]] = {}
    for item in items:
        k, sep, v = item.partition("=")
        k = k.strip()
        if not sep or not k:
            raise ParamError(f"--param needs NAME=VALUE, NAME=V1,V2,... or NAME=LO:HI:STEP, got {item!r}")
        if k in fixed or k in swept:
            raise ParamError(f"--param {k} is given twice")
        if "," in v:
            vals = [p for p in v.split(",")]
            if any(not p.strip() for p in vals):
                raise ParamError(f"--param {item}: an empty value in the comma list")
            swept[k] = [_value(p) for p in vals]
        elif v.count(":") == 2:
            swept[k] = _range(k, v)
        else:
            fixed[k] = _value(v)
    n = math.prod(len(vs) for vs in swept.values()) if swept else 1
    if n > MAX_CELLS:
        raise ParamError(f"the sweep has {n} cells (at most {MAX_CELLS})")
    return fixed, swept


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
