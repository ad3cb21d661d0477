"""Abstract traces for the monitor tests: node ``pK`` reads its own entity, ``eK.v > 0``.

So the signal ``eK.v`` *is* the margin of node ``pK`` and its truth is ``margin > 0``: a test
controls truth and margins directly, consistently with the views semantics.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np

from tsc_core.syntax.charts import Node
from tsc_core.syntax.world import VEHICLE, BulletinBoard

NAMES = ("p0", "p1", "p2", "p3")
BOARD = BulletinBoard({f"e{k}": VEHICLE for k in range(len(NAMES))}, {})


def view_of(name: str) -> str:
    return f"e{name[1:]}.v > 0"


def anode(name: str, min_duration: float | None = None, max_duration: float | None = None) -> Node:
    return Node(name, view_of(name), min_duration, max_duration)


def signals_of(margins: Mapping[str, Sequence[float]]) -> dict[str, np.ndarray]:
    return {f"e{name[1:]}.v": np.asarray(m, dtype=float) for name, m in margins.items()}


def truth_of(margins: Mapping[str, Sequence[float]]) -> dict[str, list[bool]]:
    return {name: [float(x) > 0 for x in m] for name, m in margins.items()}


def letters_of(compiled, truth: Mapping[str, Sequence[bool]], n: int) -> list[int]:
    """The letter of every sample in the compiled chart's bit order."""
    out = []
    for i in range(n):
        letter = 0
        for j, name in enumerate(compiled.node_names):
            if truth[name][i]:
                letter |= 1 << j
        out.append(letter)
    return out


def truth_of_letters(compiled, letters: Sequence[int]) -> dict[str, list[bool]]:
    return {name: [bool(a >> j & 1) for a in letters] for j, name in enumerate(compiled.node_names)}
