"""The controller-spec forms of the agents layer: ``checkpoint:PATH`` and ``mix:S1+S2[@SA,SS]``.

:mod:`scenarios.controller_spec` owns the parser and the registry; this module adds the two forms
that need trained policies (:mod:`agents.policy`, :mod:`agents.policy_drivers`). They are registered when
this module is imported and declared in the entry-point group ``tscbench.controllers``
(``pyproject.toml``), so the scenarios layer finds them without importing agents.

- ``checkpoint:PATH``: a checkpoint folder (``policy.pt`` + ``meta.json``) or its ``policy.pt``,
  trained for the same scenario and role. As a controller under test an in-process
  :class:`~scenarios.python_controller.PythonController`; as a batched driver a
  :class:`~agents.policy_drivers.PolicyDriver` (no safety shield: the bench's ``--agents`` traffic adds
  the one a checkpoint was deployed with).
- ``mix:S1+S2+...[@SA,SS]``: a :class:`~agents.policy_drivers.MixDriver` over the parts (each any spec a
  batched driver can be made from), one picked per world at every reset with equal odds, plus
  Gaussian action noise ``SA`` [m/s^2], ``SS`` [rad]. A batched driver only.

Loads nothing heavy at import (the policy is numpy).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from scenarios.controller_spec import (
    ControllerSpec,
    ControllerSpecError,
    SpecForm,
    make_driver,
    register_form,
    split_mix,
    strip_spec,
)

__all__ = ["CHECKPOINT", "MIX", "checkpoint_mismatch", "load_checkpoint"]


def _check_checkpoint(spec: ControllerSpec) -> None:
    if not spec.body.strip():
        raise spec.error("checkpoint: needs a folder (policy.pt + meta.json) or its policy.pt")


def load_checkpoint(spec: ControllerSpec, scenario: str | None, role: str | None) -> Any:
    """The :class:`~agents.policy.NumpyPolicy` of a ``checkpoint:`` spec, checked against the
    scenario and role it is to drive (when given)."""
    from .policy import CheckpointError, NumpyPolicy

    path = Path(spec.body)
    if path.name == "policy.pt" and path.is_file():  # the file itself: its folder
        path = path.parent
    try:
        pol = NumpyPolicy.load(path)
    except CheckpointError as exc:
        raise spec.error(str(exc)) from None
    except OSError as exc:
        raise spec.error(f"cannot read {str(path)!r}: {exc}") from None
    wrong = checkpoint_mismatch(pol.meta, scenario, role)
    if wrong:
        raise spec.error(wrong)
    return pol


def checkpoint_mismatch(meta: Any, scenario: str | None, role: str | None) -> str | None:
    """Why a checkpoint (its :class:`~agents.policy.CheckpointMeta`) cannot drive ``role`` of
    ``scenario`` (either may be None: not checked), or None when it can."""
    if scenario is not None and meta.scenario != scenario:
        from scenarios.registry import retired_note

        return f"the checkpoint is for {meta.scenario} role {meta.role!r}, not {scenario}{retired_note(meta.scenario)}"
    if role is not None and meta.role != role:
        return f"the checkpoint is for role {meta.role!r} of {meta.scenario}, not role {role!r}"
    return None


def _checkpoint_controller(spec: ControllerSpec, scenario: str | None, role: str | None, **_: Any) -> Any:
    from scenarios.python_controller import PythonController

    pol = load_checkpoint(spec, scenario, role)
    from scenarios.lateral import LATERAL_MAPS

    if pol.meta.action_map not in LATERAL_MAPS.values():
        return PythonController(lambda obs, info: pol.act(obs), name=spec.text)
    # [accel, offset] (lane-offset or road-position action): the offset becomes steering by the
    # tracking law on the car's own state, the law PolicyDriver steers traffic by
    import numpy as np

    import scenarios

    from .policy_drivers import OffsetSteering

    law = OffsetSteering(scenarios.get(pol.meta.scenario), pol.meta.action_map, pol.meta.scenario)

    def act(obs, info):
        me = info["state"][info["role"]]
        return np.array(law.steer_one(pol.act(obs), me["y"], me["heading"], me["v"]))

    return PythonController(act, name=spec.text)


def _checkpoint_driver(spec: ControllerSpec, scenario: str, role: str) -> Any:
    from .policy_drivers import PolicyDriver

    return PolicyDriver(load_checkpoint(spec, scenario, role), spec.text)


def _check_mix(spec: ControllerSpec) -> None:
    split_mix(spec)


def _mix_driver(spec: ControllerSpec, scenario: str, role: str) -> Any:
    from .policy_drivers import MixDriver

    parts, noise = split_mix(spec)
    drivers = []
    for p in parts:
        try:
            drivers.append(make_driver(p, scenario, role))
        except ControllerSpecError as exc:
            raise spec.error(f"part {p.text!r}: {strip_spec(str(exc))}") from None
    return MixDriver(drivers, noise=noise)


CHECKPOINT = register_form(SpecForm(
    "checkpoint", "checkpoint:PATH", "a trained policy: its folder (policy.pt + meta.json) or its policy.pt",
    check=_check_checkpoint, controller=_checkpoint_controller, driver=_checkpoint_driver,
))
MIX = register_form(SpecForm(
    "mix", "mix:S1+S2[@SA,SS]", "per world one of the drivers S1, S2, ... picked at each reset, plus action noise",
    check=_check_mix, driver=_mix_driver,
    why_not_controller="mix: picks one driver per world of a batch at each reset; it is a driver of a role the"
                       " core drives (--driver, --guide), not a controller under test",
))
