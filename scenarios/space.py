"""Declared logical parameter spaces: what an episode's situation is made of (numpy only).

A scenario declares its space (``Scenario.space(params)``): named parameters, each with a unit,
a range and a distribution, in the spirit of OpenSCENARIO's parameter value distributions:

=============  ===============================================================================
distribution   draw
=============  ===============================================================================
``uniform``    ``lo + width * u`` with ``u = rng.random()`` (one draw), so ``hi = lo + width``
``normal``     ``mean + sd * rng.standard_normal()`` clipped into ``[lo, hi]`` (one draw)
``choice``     ``values[k]`` for the first ``k`` with ``u < p_0 + ... + p_k``, ``u = rng.random()``
               (one draw)
``fixed``      ``value`` (no draw); ``None`` means "the driver's own" (behaviour parameters)
=============  ===============================================================================

Parameters of kind ``spawn`` are a vehicle's initial state (``ROLE.x`` [m], ``ROLE.y`` [m],
``ROLE.heading`` [rad], ``ROLE.v`` [m/s], rear-axle centres), kind ``behaviour`` a scripted
driver's setting (``ROLE.v0`` [m/s], ``ROLE.T`` [s]: the IDM desired speed and time gap; read by
the scripted IDM traffic, ignored by checkpoint traffic), kind ``param`` a field of the scenario's
:class:`~scenarios.declaration.Params` (``episode_time``; the zipper's ``works_x``, which moves the
charts' works region), kind ``constant`` a part of the situation that the charts fix (listed, not
settable).

A *point* is a dict name -> value. :meth:`ParameterSpace.draw` draws one from a generator in the
declared order (the draws of the first versions, so a seeded episode's spawn is unchanged);
``overrides`` replace drawn values (``tscbench run --at``; the draws still happen, so the other
values stay those of the seed). The scenario turns a point into the spawn array
(``Scenario.spawn_at``).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

__all__ = ["KINDS", "MAX_VALUE", "Param", "ParameterSpace", "SpaceError", "parse_point"]

KINDS = ("spawn", "behaviour", "param", "constant")


MAX_VALUE = 1e6
"""The largest magnitude a point's value may have (``--at``, ``--fix``, ``--range``): metres,
m/s, radians and seconds of a road scene; larger ones only overflow the dynamics and the margins."""


class SpaceError(ValueError):
    """An unknown parameter name, a bad value, or a range that does not fit the parameter."""


@dataclass(frozen=True)
class Param:
    """One named parameter (see the module docstring). ``lo``/``hi`` bound every distribution
    (for ``fixed`` both are the value); ``doc`` says what it is."""

    name: str
    unit: str
    dist: str
    lo: float | None = None
    width: float | None = None  # uniform: hi = lo + width (kept as declared: the draw is lo + width * u)
    mean: float | None = None
    sd: float | None = None
    hi_: float | None = None  # normal: the clip's upper bound
    values: tuple = ()
    probs: tuple = ()
    value: Any = None
    kind: str = "spawn"
    doc: str = ""

    @property
    def hi(self) -> float | None:
        if self.dist == "uniform":
            return self.lo + self.width
        if self.dist == "normal":
            return self.hi_
        if self.dist == "choice":
            return max(self.values)
        return self.value

    @property
    def low(self) -> float | None:
        if self.dist == "choice":
            return min(self.values)
        if self.dist == "fixed":
            return self.value
        return self.lo

    @property
    def drawn(self) -> bool:
        """Consumes a draw (every distribution but ``fixed``)."""
        return self.dist != "fixed"

    @property
    def varies(self) -> bool:
        """Takes more than one value (a search dimension by default)."""
        if self.dist == "fixed":
            return False
        if self.dist == "choice":
            return len({v for v, p in zip(self.values, self.probs) if p > 0}) > 1
        if self.dist not in ("uniform", "normal"):
            return False
        return self.hi > self.low

    def draw(self, rng: np.random.Generator) -> Any:
        if self.dist == "uniform":
            return self.lo + self.width * rng.random()
        if self.dist == "normal":
            return float(min(max(self.mean + self.sd * rng.standard_normal(), self.lo), self.hi_))
        if self.dist == "choice":
            u = rng.random()
            acc = 0.0
            for v, p in zip(self.values, self.probs):
                acc += p
                if u < acc:
                    return v
            return self.values[-1]
        return self.value

    def describe(self) -> str:
        if self.dist == "uniform":
            return f"uniform [{_g(self.lo)}, {_g(self.hi)}]"
        if self.dist == "normal":
            return f"normal(mean {_g(self.mean)}, sd {_g(self.sd)}) clipped to [{_g(self.lo)}, {_g(self.hi_)}]"
        if self.dist == "choice":
            return "choice " + ", ".join(f"{_g(v)} (p {_g(p)})" for v, p in zip(self.values, self.probs))
        if self.dist != "fixed":
            return self.dist
        return "fixed " + ("(the driver's own)" if self.value is None else _g(self.value))

    def as_dict(self) -> dict:
        d = {"name": self.name, "unit": self.unit, "kind": self.kind, "distribution": self.dist,
             "low": self.low, "high": self.hi, "doc": self.doc}
        if self.dist == "uniform":
            d["width"] = self.width
        elif self.dist == "normal":
            d.update(mean=self.mean, sd=self.sd)
        elif self.dist == "choice":
            d.update(values=list(self.values), probs=list(self.probs))
        else:
            d["value"] = self.value
        return d

    @staticmethod
    def uniform(name: str, unit: str, lo: float, width: float, kind: str = "spawn", doc: str = "") -> Param:
        return Param(name, unit, "uniform", lo=lo, width=width, kind=kind, doc=doc)

    @staticmethod
    def fixed(name: str, unit: str, value: Any, kind: str = "spawn", doc: str = "") -> Param:
        return Param(name, unit, "fixed", value=value, kind=kind, doc=doc)

    @staticmethod
    def normal(name: str, unit: str, mean: float, sd: float, lo: float, hi: float, kind: str = "spawn",
               doc: str = "") -> Param:
        return Param(name, unit, "normal", lo=lo, mean=mean, sd=sd, hi_=hi, kind=kind, doc=doc)

    @staticmethod
    def choice(name: str, unit: str, values: Sequence, probs: Sequence[float], kind: str = "spawn",
               doc: str = "") -> Param:
        return Param(name, unit, "choice", values=tuple(values), probs=tuple(probs), kind=kind, doc=doc)


def _g(x: Any) -> str:
    return f"{x:g}" if isinstance(x, (int, float)) and not isinstance(x, bool) else str(x)


@dataclass(frozen=True)
class ParameterSpace:
    """A scenario's declared space: its parameters, in draw order."""

    scenario: str
    params: tuple[Param, ...]
    notes: tuple[str, ...] = field(default_factory=tuple)

    def __post_init__(self) -> None:
        names = [p.name for p in self.params]
        dup = sorted({n for n in names if names.count(n) > 1})
        if dup:
            raise SpaceError(f"{self.scenario}: parameter(s) declared twice: {', '.join(dup)}")

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(p.name for p in self.params)

    def __getitem__(self, name: str) -> Param:
        for p in self.params:
            if p.name == name:
                return p
        raise SpaceError(f"{self.scenario} has no parameter {name!r} (known: {', '.join(self.names)})")

    def of_kind(self, *kinds: str) -> tuple[Param, ...]:
        return tuple(p for p in self.params if p.kind in kinds)

    def draw(self, rng: np.random.Generator, overrides: Mapping[str, Any] | None = None) -> dict:
        """A point of the ``spawn`` and ``behaviour`` parameters, drawn in declared order;
        ``overrides`` replace values after the draws. Behaviour parameters left at ``None`` are
        omitted (the drivers keep their own)."""
        point: dict = {}
        for p in self.params:
            if p.kind in ("spawn", "behaviour"):
                v = p.draw(rng)
                if v is not None:
                    point[p.name] = v
        for k, v in (overrides or {}).items():
            if self[k].kind in ("spawn", "behaviour"):
                point[k] = v
        return point

    def check_values(self, values: Mapping[str, Any], what: str = "--at") -> dict:
        """``values`` checked: known names, finite numbers, a choice's own values, no constant."""
        out = {}
        for k, v in values.items():
            p = self[k]
            if p.kind == "constant":
                raise SpaceError(f"{what}: {k} is fixed by the scenario's charts ({p.doc or p.describe()}); it cannot be set")
            if isinstance(v, bool) or not isinstance(v, (int, float, np.integer, np.floating)) or not math.isfinite(v):
                raise SpaceError(f"{what}: {k} = {v!r} is not a finite number")
            if abs(v) > MAX_VALUE:
                raise SpaceError(f"{what}: {k} = {v!r}: at most {MAX_VALUE:g} in magnitude ({p.unit or 'no unit'})")
            if p.dist == "choice" and v not in p.values:
                raise SpaceError(f"{what}: {k} = {v!r}: expected one of {', '.join(_g(x) for x in p.values)}")
            out[k] = float(v) if p.dist != "choice" else type(p.values[0])(v)
        return out

    def as_dict(self) -> dict:
        return {"scenario": self.scenario, "parameters": [p.as_dict() for p in self.params], "notes": list(self.notes)}

    def table(self) -> str:
        rows = [("name", "unit", "kind", "distribution", "what")]
        for p in self.params:
            rows.append((p.name, p.unit or "-", p.kind, p.describe(), p.doc))
        w = [max(len(r[i]) for r in rows) for i in range(4)]
        lines = [f"parameter space of {self.scenario} ({len(self.params)} parameters)"]
        for i, r in enumerate(rows):
            lines.append("  ".join(c.ljust(w[j]) for j, c in enumerate(r[:4])) + "  " + r[4])
            if i == 0:
                lines.append("  ".join("-" * x for x in w) + "  " + "-" * 4)
        lines += [f"note: {n}" for n in self.notes]
        return "\n".join(lines)


def parse_point(items: Sequence[str], what: str = "--at", ranges: bool = False) -> dict[str, Any]:
    """``["a.x=80,b.v=12.5", "c.x=20"]`` -> ``{"a.x": 80.0, ...}`` (values as Python floats; the
    repr of a float reads back to the same float, so a printed point replays exactly). With
    ``ranges``, each value is ``LO:HI`` (finite, ``LO <= HI``) and becomes ``(LO, HI)``. A name
    given twice must have the same value both times."""
    want = "LO:HI" if ranges else "VALUE"
    out: dict[str, Any] = {}
    for item in items:
        for part in str(item).split(","):
            part = part.strip()
            if not part:
                continue
            name, sep, val = part.partition("=")
            name = name.strip()
            if not sep or not name:
                raise SpaceError(f"{what}: {part!r} is not NAME={want}")
            if ranges:
                lo, sep2, hi = val.partition(":")
                if not sep2:
                    raise SpaceError(f"{what}: {name} = {val.strip()!r} is not LO:HI")
                try:
                    x: Any = (float(lo), float(hi))
                except ValueError:
                    raise SpaceError(f"{what}: {name} = {val.strip()!r} is not LO:HI") from None
                if not (math.isfinite(x[0]) and math.isfinite(x[1])) or x[0] > x[1]:
                    raise SpaceError(f"{what}: {name} = {val.strip()}: need finite LO <= HI")
                if max(abs(x[0]), abs(x[1])) > MAX_VALUE:
                    raise SpaceError(f"{what}: {name} = {val.strip()}: LO and HI must be at most {MAX_VALUE:g} in magnitude")
            else:
                x = _number(val, name, what)
            if name in out and out[name] != x:
                raise SpaceError(f"{what}: {name} given twice ({_g(out[name])} and {_g(x)})")
            out[name] = x
    return out


def _number(text: str, name: str, what: str) -> float:
    try:
        x = float(text)
    except ValueError:
        raise SpaceError(f"{what}: {name} = {text.strip()!r} is not a number") from None
    if not math.isfinite(x):
        raise SpaceError(f"{what}: {name} = {text.strip()!r} is not a finite number")
    return x


def split_values(space: ParameterSpace, values: Mapping[str, Any], what: str = "--at") -> tuple[dict, dict]:
    """``(params, overrides)``: the ``param``-kind values (Params fields such as ``episode_time``)
    and the checked ``spawn``/``behaviour`` values of ``values``."""
    checked = space.check_values(values, what)
    params = {k: v for k, v in checked.items() if space[k].kind == "param"}
    return params, {k: v for k, v in checked.items() if k not in params}


def format_point(point: Mapping[str, Any]) -> str:
    """``NAME=V,NAME=V`` with every float as its repr (reads back to the same value)."""
    return ",".join(f"{k}={float(v)!r}" for k, v in point.items())


def spawn_point(scenario: Any, rng: np.random.Generator, params: Any,
                overrides: Mapping[str, Any] | None = None) -> tuple[dict, np.ndarray]:
    """``(point, spawn (N, 4))`` of one world: the scenario's declared draw, or for a scenario that
    declares only ``spawn`` (a plugin), its spawn array read as ``ROLE.x/y/heading/v`` (overrides
    replace those entries)."""
    draw = getattr(scenario, "draw_point", None)
    if draw is not None and getattr(scenario, "space", None) is not None:
        point = draw(rng, params, overrides)
        return point, np.asarray(scenario.spawn_at(point, params), dtype=float)
    init = np.array(scenario.spawn(rng, params), dtype=float)
    fields = ("x", "y", "heading", "v")
    idx = {f"{r}.{f}": (i, k) for i, r in enumerate(scenario.roles) for k, f in enumerate(fields)}
    for k, v in (overrides or {}).items():
        if k not in idx:
            raise SpaceError(f"--at: {scenario.id} has no parameter {k!r} (known: {', '.join(idx)})")
        init[idx[k]] = v
    point = {k: float(init[i, j]) for k, (i, j) in idx.items()}
    return point, init


def generic_space(scenario: Any) -> ParameterSpace:
    """The space of a scenario that declares none: its vehicles' initial states, ranges unknown."""
    ps = []
    for r in scenario.roles:
        for f, unit in (("x", "m"), ("y", "m"), ("heading", "rad"), ("v", "m/s")):
            ps.append(Param(f"{r}.{f}", unit, "undeclared", kind="spawn", doc=f"{r}'s initial {f} (drawn by spawn())"))
    return ParameterSpace(scenario.id, tuple(ps), ("this scenario declares no space: its spawn() draws these; "
                                                     "ranges unknown (settable with --at)",))


def space_of(scenario: Any, params: Any) -> ParameterSpace:
    fn = getattr(scenario, "space", None)
    return fn(params) if fn is not None else generic_space(scenario)
