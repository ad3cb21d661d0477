"""The scenario registry: ids -> Scenario classes, built-in and plugged in.

>>> import scenarios
>>> scenarios.get("overtaking_v0")                  # a built-in scenario
>>> scenarios.register(MyScenario)                  # one of yours, in this process
>>> scenarios.ids()                                 # every id, installed plugins included

Built-in scenarios are registered when :mod:`scenarios` is imported. A scenario of another
package is registered in-process with :func:`register`, or, so that ``tscbench run its_id_v0``
finds it in any process (bench workers included), declared as an entry point of the group
``tscbench.scenarios`` whose name is the scenario id and whose value is the class::

    [project.entry-points."tscbench.scenarios"]
    my_road_v0 = "my_package.my_road:MyRoadScenario"

Entry points are read lazily (:mod:`importlib.metadata`): :func:`get` loads the one named after
an id it does not know yet, and :func:`ids` lists the installed names without importing them. A
plugin that fails to import, is not a Scenario class, or declares a different id raises
:class:`ScenarioPluginError` naming the entry point, its distribution and the cause.

:func:`register` checks the declaration (:func:`check_declaration`): the id form ``name_vN``, the
roles, the role under test, the default and declared drivers, the reward and rule chart names,
the training mixes and the stress behaviours' specs (charts are loaded only when a core is built,
behaviours only when run, so this stays cheap).
"""

from __future__ import annotations

import re
from collections.abc import Mapping
from importlib import metadata
from typing import Any

from .declaration import Scenario

__all__ = [
    "ENTRY_POINT_GROUP",
    "REGISTRY",
    "ScenarioPluginError",
    "UnknownScenario",
    "check_declaration",
    "get",
    "ids",
    "register",
]

ENTRY_POINT_GROUP = "tscbench.scenarios"
ID_PATTERN = re.compile(r"^[a-z][a-z0-9_]*_v[0-9]+$")
ID_NAME = re.compile(r"^[a-z][a-z0-9_]*$")  # a stress behaviour's name
SPEC_FORM = re.compile(r"^[A-Za-z_][\w.]*:[A-Za-z_]\w*$")  # package.module:Class

#: Scenario id -> Scenario class (built-ins, then whatever :func:`register` or a plugin added).
REGISTRY: dict[str, type[Scenario]] = {}


class UnknownScenario(KeyError):
    """No scenario with this id (built in, registered or installed as a plugin)."""

    def __str__(self) -> str:  # KeyError quotes its argument; we want the message
        return str(self.args[0])


class ScenarioPluginError(KeyError):
    """An installed ``tscbench.scenarios`` entry point could not provide its scenario."""

    def __str__(self) -> str:
        return str(self.args[0])


def check_declaration(cls: Any) -> None:
    """Raise ValueError (or TypeError) naming what is wrong with a Scenario declaration."""
    if not (isinstance(cls, type) and issubclass(cls, Scenario)):
        raise TypeError(f"{cls!r} is not a subclass of scenarios.Scenario")
    name = cls.__qualname__
    sid = getattr(cls, "id", None)
    if not isinstance(sid, str) or not ID_PATTERN.match(sid):
        raise ValueError(f"{name}.id must look like 'name_v0' (lower case, a version suffix), got {sid!r}")
    where = f"{name} ({sid})"
    roles = getattr(cls, "roles", None)
    if not isinstance(roles, tuple) or not roles or not all(isinstance(r, str) and r for r in roles):
        raise ValueError(f"{where}: roles must be a non-empty tuple of names, got {roles!r}")
    if len(set(roles)) != len(roles):
        raise ValueError(f"{where}: roles repeat a name: {roles!r}")
    agents = getattr(cls, "agent_roles", None)
    if not isinstance(agents, tuple) or not set(agents) <= set(roles):
        raise ValueError(f"{where}: agent_roles must be a tuple of roles ({', '.join(roles)}), got {agents!r}")
    rut = cls.role_under_test
    if rut not in roles:
        raise ValueError(f"{where}: role_under_test must be one of its roles ({', '.join(roles)}), got {rut!r}")
    drivers = cls.drivers
    for role, table in drivers.items():
        if role not in roles:
            raise ValueError(f"{where}: drivers declared for unknown role {role!r}")
        for dname, d in table.items():
            if not callable(getattr(d, "act_batch", None)):
                raise ValueError(f"{where}: driver {role}/{dname} has no act_batch(world, role)")
    for role, dname in cls.default_drivers.items():
        if dname not in drivers.get(role, {}):
            raise ValueError(f"{where}: default driver {dname!r} of role {role!r} is not in its drivers")
    for role in roles:
        if role not in agents and role not in cls.default_drivers:
            raise ValueError(f"{where}: role {role!r} is neither an agent role nor has a default driver")
    rules = getattr(cls, "rule_charts", None)
    if not isinstance(rules, tuple) or not rules:
        raise ValueError(f"{where}: rule_charts must be a non-empty tuple of chart names, got {rules!r}")
    for role in getattr(cls, "reward_charts", {}):
        if role not in roles:
            raise ValueError(f"{where}: reward_charts names unknown role {role!r}")
    paths = cls.chart_paths
    if not isinstance(paths, Mapping) or not all(isinstance(k, str) and isinstance(v, str) and v for k, v in paths.items()):
        raise ValueError(f"{where}: chart_paths must map chart names to shipped chart stems or .yaml paths, got {paths!r}")
    if cls.chart_files.__func__ is Scenario.chart_files.__func__:  # charts from the mapping alone
        if not paths:
            raise ValueError(f"{where}: no chart files: declare chart_paths (chart name -> shipped stem or .yaml path)")
        if cls.derive_charts.__func__ is Scenario.derive_charts.__func__:
            named = list(rules) + [c for cs in getattr(cls, "reward_charts", {}).values() for c in cs]
            missing = sorted({c for c in named if c not in paths})
            if missing:
                raise ValueError(f"{where}: rule/reward chart(s) {', '.join(missing)} not in chart_paths ({', '.join(paths)})")
    for role, names in cls.training_mixes.items():
        if not isinstance(names, tuple) or any(n not in drivers.get(role, {}) for n in names):
            raise ValueError(f"{where}: training_mixes[{role!r}] must be a tuple of {role!r}'s drivers, got {names!r}")
    for bname, spec in cls.stress_behaviours.items():
        if not (isinstance(bname, str) and isinstance(spec, str) and ID_NAME.match(bname) and SPEC_FORM.match(spec)):
            raise ValueError(f"{where}: stress_behaviours[{bname!r}] must be a 'package.module:Class' spec, got {spec!r}")


def register(cls: type[Scenario], replace: bool = False) -> type[Scenario]:
    """Register a Scenario class under its id (usable as a class decorator); returns ``cls``.

    A different class under an id that is already taken is an error unless ``replace``.
    """
    check_declaration(cls)
    old = REGISTRY.get(cls.id)
    if old is not None and old is not cls and not replace:
        raise ValueError(f"scenario id {cls.id!r} is already registered ({old.__module__}.{old.__qualname__})")
    REGISTRY[cls.id] = cls
    return cls


def _entry_points() -> list[metadata.EntryPoint]:
    return list(metadata.entry_points(group=ENTRY_POINT_GROUP))


def _describe(ep: metadata.EntryPoint) -> str:
    dist = getattr(ep, "dist", None)
    origin = f", distribution {dist.metadata['Name']} {dist.version}" if dist is not None else ""
    return f"entry point {ep.name} = {ep.value!r} (group {ENTRY_POINT_GROUP}{origin})"


def _load_plugin(ep: metadata.EntryPoint) -> type[Scenario]:
    try:
        cls = ep.load()
    except BaseException as exc:  # noqa: BLE001 - anything third-party code raises at import, sys.exit()
        # and a KeyboardInterrupt it raises itself included, is the plugin's fault (a usage error, exit 2)
        what = f"{type(exc).__name__}: {exc}" if str(exc) else type(exc).__name__
        raise ScenarioPluginError(f"scenario plugin {ep.name!r} failed to load: {_describe(ep)}: {what}") from None
    try:
        check_declaration(cls)
    except (TypeError, ValueError) as exc:
        raise ScenarioPluginError(f"scenario plugin {ep.name!r} is not a valid scenario: {_describe(ep)}: {exc}") from exc
    if cls.id != ep.name:
        raise ScenarioPluginError(
            f"scenario plugin {ep.name!r} declares id {cls.id!r}: {_describe(ep)}: the entry point's name must be the id"
        )
    return register(cls)


#: ids no longer registered, with what replaced them (a version bump keeps old reports comparable:
#: an old id is refused, never silently mapped onto the new version)
RETIRED = {
    "zipper_v0": "it is zipper_v1 since stop 32 (the id was bumped for the observation and reward charts that "
                 "changed under zipper_v0 in issues 11 and 21; dynamics and spawn unchanged, see scenarios.zipper)",
}


def retired_note(scenario_id: str) -> str:
    """``"; zipper_v0 is retired: ..."`` for a retired id (what a message about an old checkpoint or
    report adds), else ``""``."""
    return f"; {scenario_id} is retired: {RETIRED[scenario_id]}" if scenario_id in RETIRED else ""


def get(scenario_id: str) -> type[Scenario]:
    """The Scenario class of an id; loads an installed plugin of that name on first use.

    Raises :class:`UnknownScenario` (listing the known ids) or :class:`ScenarioPluginError`.
    """
    hit = REGISTRY.get(scenario_id)
    if hit is not None:
        return hit
    for ep in _entry_points():
        if ep.name == scenario_id:
            return _load_plugin(ep)
    if scenario_id in RETIRED:
        raise UnknownScenario(f"scenario {scenario_id!r} is retired: {RETIRED[scenario_id]}")
    raise UnknownScenario(f"unknown scenario {scenario_id!r} (known: {', '.join(ids())})")


def ids() -> list[str]:
    """Every known id, sorted: registered ones and installed plugins (not imported by this call)."""
    return sorted(set(REGISTRY) | {ep.name for ep in _entry_points()})
