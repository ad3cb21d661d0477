"""The bench's configuration and what it resolves before an episode runs: the scenario and the
role under test, the scenario parameters, the traffic's drivers and the controller under test.

- :class:`BenchConfig`: one bench run's options (``tscbench run``'s, or a cell of a sweep), frozen;
  :meth:`BenchConfig.as_meta` is what ``report.json``'s ``meta`` records of it.
- :class:`BenchError`: a usage or input error of the bench (exit status 2, docs/exit-status.md).
- :func:`scenario_role`: the scenario and the role under test (``--role B`` is ``b``);
  :func:`scenario_params`: the scenario's Params of ``--param``, checked (ranges and the
  episode's size) before use.
- :func:`other_drivers`: the drivers of the roles not under test, the shipped checkpoints of
  ``agents/checkpoints/<scenario>/<role>`` by default (``--agents DIR`` or ``builtin``), each with
  its shield (:mod:`agents.shield`), and a description of each for the report.
- :func:`check_controller_spec` and :func:`make_controller`: the controller under test from any spec
  of :mod:`scenarios.controller_spec` (``checkpoint:`` and ``mix:`` come from
  :mod:`agents.controller_specs`).

No torch: a checkpoint is loaded as its numpy policy (:class:`agents.policy.NumpyPolicy`).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

from agents.shipped import CHECKPOINTS
from bench.preflight import PreflightError, check_episode_size

__all__ = ["BenchConfig", "BenchError", "agents_dir", "check_controller_spec", "make_controller",
           "other_drivers", "rel_path", "scenario_params", "scenario_role"]

class BenchError(ValueError):
    """A usage or input error of the bench (exit status 2)."""


@dataclass(frozen=True)
class BenchConfig:
    scenario: str
    controller: str
    role: str | None = None
    episodes: int = 10
    seed: int = 0
    params: Mapping[str, Any] = field(default_factory=dict)
    agents: str | None = None  # folder of checkpoints (<role>/policy.pt) or "builtin"
    shield: str = "declared"  # checkpoint traffic: its declared shield, "off" or "rss" (agents.shield)
    step_timeout: float = 1.0
    workers: int = 1
    ray: str | None = None  # None: no Ray; "" local instance; else an address
    cell: int | None = None  # sweeps: the cell's index; its episodes are numbered from episode_offset
    episode_offset: int = 0
    cell_params: Mapping[str, Any] = field(default_factory=dict)  # sweeps: the swept parameters' values
    reward_spec: str | None = None  # --reward-spec text; None: each role's checkpoint's, else the scenario's (bench.reward)
    at: Mapping[str, Any] = field(default_factory=dict)  # --at: values of the declared space every episode uses (scenarios.space)
    lockstep: int = 1  # --lockstep K: K episodes at once in one batched core (bench.lockstep; --workers 1 only)

    def as_meta(self) -> dict:
        d = asdict(self)
        d["params"] = dict(self.params)
        for k in ("workers", "ray", "cell", "episode_offset", "cell_params", "lockstep"):
            d.pop(k)
        if self.at:
            d["at"] = dict(self.at)
        else:
            d.pop("at")
        return d


# ---------------------------------------------------------------------------------------------
# Setting up an episode's actors


def scenario_role(cfg: BenchConfig) -> tuple[Any, str]:
    import scenarios

    try:
        sc = scenarios.get(cfg.scenario)
    except KeyError as exc:
        raise BenchError(str(exc.args[0])) from None
    role = cfg.role or sc.role_under_test  # the scenario declares it (scenarios.registry checks it)
    role = next((r for r in sc.roles if r.lower() == str(role).lower()), role)  # --role B is b
    if role not in sc.roles:
        raise BenchError(f"{cfg.scenario} has no role {role!r} (roles: {', '.join(sc.roles)})")
    return sc, role


def scenario_params(cfg: BenchConfig, sc: Any) -> Any:
    """The scenario's Params from ``--param``, checked (ranges, and the episode's size) before use."""
    import scenarios

    try:
        params = sc.params_cls.from_kwargs(**dict(cfg.params))
        check_episode_size(params)
    except (scenarios.ParamsError, PreflightError, TypeError) as exc:
        raise BenchError(str(exc)) from None
    return params


def agents_dir(cfg: BenchConfig) -> Path | None:
    if cfg.agents == "builtin":
        return None
    return Path(cfg.agents) if cfg.agents else CHECKPOINTS / cfg.scenario


def other_drivers(cfg: BenchConfig, sc: Any, role: str) -> tuple[dict[str, Any], dict[str, str]]:
    """Drivers of the roles not under test, and a description of each for the report."""
    from agents.policy import CheckpointError, NumpyPolicy
    from agents.policy_drivers import PolicyDriver
    from agents.shield import SHIELD_MODES, deployed

    if cfg.shield not in SHIELD_MODES:
        raise BenchError(f"shield mode {cfg.shield!r} unknown (known: {', '.join(SHIELD_MODES)})")
    if cfg.shield != "declared" and cfg.agents == "builtin":
        raise BenchError("--shield / --no-shield apply to checkpoint traffic; --agents builtin has none")
    base = agents_dir(cfg)
    drivers: dict[str, Any] = {}
    described: dict[str, str] = {}
    for r in sc.roles:
        if r == role:
            continue
        ckpt = base / r if base is not None else None
        if ckpt is not None and (ckpt / "policy.pt").exists():
            try:
                pol = NumpyPolicy.load(ckpt)
            except CheckpointError as exc:
                raise BenchError(str(exc)) from None
            if pol.meta.scenario != cfg.scenario or pol.meta.role != r:
                from scenarios.registry import retired_note

                raise BenchError(f"{ckpt}: checkpoint is for {pol.meta.scenario} role {pol.meta.role}, not {cfg.scenario} {r}"
                                 f"{retired_note(pol.meta.scenario)}")
            try:
                drivers[r], shield = deployed(PolicyDriver(pol, f"checkpoint:{ckpt}"), pol.meta, cfg.shield)
            except ValueError as exc:
                raise BenchError(f"{ckpt}: {exc}") from None
            described[r] = f"checkpoint:{rel_path(ckpt)}@{_digest(ckpt / 'policy.pt')}{'+shield:' + shield if shield else ''}"
        elif ckpt is not None and cfg.agents:
            raise BenchError(f"--agents {cfg.agents}: no checkpoint for role {r!r} ({ckpt}/policy.pt missing)")
        else:
            name = "compliant"
            if name not in sc.drivers.get(r, {}):
                raise BenchError(f"no shipped agent and no scripted driver for {cfg.scenario} role {r!r}")
            drivers[r] = sc.drivers[r][name]
            described[r] = f"builtin:{name}"
    return drivers, described


def rel_path(p: Path) -> str:
    try:
        return str(p.resolve().relative_to(Path.cwd().resolve()))
    except ValueError:
        try:
            return str(p.resolve().relative_to(CHECKPOINTS.parent.parent))
        except ValueError:
            return str(p)


def _digest(path: Path) -> str:
    import hashlib

    return hashlib.sha256(path.read_bytes()).hexdigest()[:12]


def check_controller_spec(spec: str, load: bool = True) -> Any:
    """The spec's syntax, checked before the first episode (BenchError naming it); returns the parsed
    :class:`~scenarios.controller_spec.ControllerSpec`. With ``load``, a Python controller
    (``file.py:NAME``, ``module:NAME``) is also imported once here: a module whose import raises
    (``sys.exit()``, a ``SyntaxError``, any ``BaseException``) is bad input, exit 2 (without:
    the caller makes the controller itself, :func:`bench.plan.plan_run`)."""
    from agents import controller_specs  # noqa: F401 - registers checkpoint: and mix:
    from scenarios.controller_spec import ControllerSpecError, make_controller, parse_spec

    try:
        parsed = parse_spec(spec, "controller")
        if load and parsed.form == "python":
            make_controller(parsed, None, None).close()
    except ControllerSpecError as exc:
        raise BenchError(f"--controller: {exc}") from None
    return parsed


def make_controller(spec: Any, scenario_id: str, role: str, step_timeout: float) -> Any:
    """The controller under test: any spec of :mod:`scenarios.controller_spec` (``exec:``,
    ``builtin:``/NAME, ``file.py:NAME``, ``module:NAME``, ``checkpoint:``; its text or parsed), made for ``role``."""
    from agents import controller_specs  # noqa: F401 - registers checkpoint: and mix:
    from scenarios.controller_spec import ControllerSpecError
    from scenarios.controller_spec import make_controller as make

    try:
        return make(spec, scenario_id, role, step_timeout=step_timeout)
    except ControllerSpecError as exc:
        raise BenchError(f"--controller: {exc}") from None
