"""Which columns of a scenario core's sample each role observes: the observation layout, frozen.

A role observes the margins of the atoms of its reward charts (each distinct atom once, per
``Params.obs_dedupe``; a constant atom not at all), clipped into ``[-obs_range, obs_range]``,
then its own heading and speed, then, for a follower (``Scenario.followers``), the follower
features of :mod:`scenarios.follower`. :func:`observation_layout` computes the columns of every
role in the core's sample row (the atoms' margins, then the state buffer ``(field, vehicle)``,
then the follower features), their names and their bounds; :class:`scenarios.base.ScenarioCore`
reads it once when it is built (``core.observation_layout``), and both of its paths (batched and
single-world) gather the same columns.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from tsc_core.syntax.views import format_atom

from .follower import FEATURE_BOX, FEATURES

__all__ = ["FIELDS", "ObservationLayout", "observation_layout"]

FIELDS = ("x", "y", "heading", "v", "length", "width", "wheelbase")
"""The state buffer's fields per vehicle, in the order of the core's ``(B, field, vehicle)`` buffer."""
_FIELD = {f: i for i, f in enumerate(FIELDS)}


@dataclass(frozen=True)
class ObservationLayout:
    """Every role's observation: the sample row's ``columns`` (all roles', role by role; a role's
    are ``columns[slices[role]]``), their ``names``, their box ``low`` / ``high`` (float64), the
    followers' vehicle indices and the number of follower feature columns (``n_extra``)."""

    columns: np.ndarray
    low: np.ndarray
    high: np.ndarray
    slices: Mapping[str, slice]
    names: Mapping[str, tuple[str, ...]]
    followers: np.ndarray
    n_extra: int


def observation_layout(scenario: Any, roles: Sequence[str], compiled: Mapping[str, Any], letters: Any, params: Any,
                       limits: Any) -> ObservationLayout:
    """The layout of ``scenario``'s observations (``compiled``: chart name -> compiled chart,
    ``letters``: the bundle's :class:`tsc_core.evaluation.letters.Letters`, ``limits``: the vehicles' limits)."""
    lt, p = letters, params
    n_atoms = len(lt.atoms)
    N = len(roles)
    role_index = {r: i for i, r in enumerate(roles)}
    followers = tuple(scenario.followers)
    for r in followers:
        if r not in role_index:
            raise ValueError(f"{scenario.id}: follower {r!r} is not a role")
    if followers and not scenario.lanes:
        raise ValueError(f"{scenario.id}: followers need the scenario's lanes")
    names_of: dict[str, tuple[str, ...]] = {}
    lo, hi, cols_all, slices = [], [], [], {}
    for r in roles:
        seen, cols, names = set(), [], []
        for name in scenario.reward_charts.get(r, ()):
            c = compiled[name]
            for v in c.views:
                for a in v.atoms:
                    key = _atom_key(a, lt, p.obs_dedupe)
                    if key is None or key in seen:
                        continue
                    seen.add(key)
                    cols.append(lt.atom_index[a])
                    names.append(f"margin[{format_atom(a)}]")
        k = len(cols)
        i = role_index[r]
        cols += [n_atoms + _FIELD["heading"] * N + i, n_atoms + _FIELD["v"] * N + i]
        names += [f"{r}.heading", f"{r}.v"]
        lo += [-p.obs_range] * k + [-math.pi, limits.v_min]
        hi += [p.obs_range] * k + [math.pi, limits.v_max]
        if r in followers:
            f0 = n_atoms + len(FIELDS) * N + len(FEATURES) * followers.index(r)
            cols += list(range(f0, f0 + len(FEATURES)))
            names += [f"{r}.{f}" for f in FEATURES]
            lo += [FEATURE_BOX[f][0] for f in FEATURES]
            hi += [FEATURE_BOX[f][1] for f in FEATURES]
        slices[r] = slice(len(cols_all), len(cols_all) + len(cols))
        cols_all += cols
        names_of[r] = tuple(names)
    return ObservationLayout(np.array(cols_all, dtype=np.intp), np.array(lo), np.array(hi), slices, names_of,
                             np.array([role_index[r] for r in followers], dtype=np.intp), len(FEATURES) * len(followers))


def _atom_key(atom: Any, lt: Any, mode: str) -> tuple | None:
    """What makes two atoms the same observation (``obs_dedupe``: ``quantities`` or margins); None
    for a constant atom."""
    if atom not in lt.linear_form:
        return ("atom", atom)
    w, c = lt.linear_form[atom]
    nz = np.flatnonzero(w)
    if len(nz) == 0:
        return None  # a constant atom carries no information
    s = 1.0 if w[nz[0]] > 0 else -1.0
    if mode == "quantities":
        return ("q", tuple(np.round(s * w, 12)))
    return ("m", tuple(np.round(s * w, 12)), round(s * c, 12))
