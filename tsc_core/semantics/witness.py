"""One satisfying segmentation of a trace: where each node of a chart that holds begins and ends.

:func:`tsc_core.semantics.monitor.check_views` reports, with a chart's verdict, the segments of one way the
trace satisfies it (for a premise-consequence chart: of its history, future and, where it holds, its
consequence). :class:`Witness` finds them on the compiled chart's sub-automata, read forward (does a
part hold on ``[b, b + k)``?) and backward (does the rest hold on ``[m, e)``?), and takes the latest
switching point of every sequence, so each part lasts as long as the rest of the chart allows.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..syntax.charts import BasicChart, Choice, Concurrent, Node, Not, Seq, TrueChart, label
from .compiled import CompiledChart

__all__ = ["Segment", "Witness"]


@dataclass
class Segment:
    """One part of the segmentation: ``node`` (a node's name or a part's label) on samples ``[start_index, end_index)``."""

    node: str
    start_index: int
    end_index: int  # exclusive

    def as_dict(self, times: np.ndarray) -> dict:
        return {
            "node": self.node,
            "start": float(times[self.start_index]),
            "end": float(times[self.end_index]),
            "start_index": self.start_index,
            "end_index": self.end_index,
        }


class Witness:
    """Finds one satisfying segmentation using forward and reversed sub-automata.

    At each sequence it takes the latest switching point, so every part lasts as long as the
    rest of the chart allows (a reading close to how people describe a maneuver).
    """

    def __init__(self, compiled: CompiledChart, letters: list[int]) -> None:
        self.c = compiled
        self.letters = letters

    def holds_from(self, sub: BasicChart, b: int, e_max: int) -> list[bool]:
        """out[k] = sub holds on [b, b + k + 1) for k < e_max - b."""
        auto = self.c.sub_auto(sub, reverse=False)
        acc = auto.accept
        return [acc[s][0] for s in auto.run_states(self.letters[b:e_max])]

    def holds_to(self, sub: BasicChart, e: int) -> list[bool]:
        """out[b] = sub holds on [b, e) for b < e."""
        auto = self.c.sub_auto(sub, reverse=True)
        acc = auto.accept
        return [acc[s][0] for s in auto.run_states(self.letters[:e][::-1])][::-1]

    def holds(self, sub: BasicChart, b: int, e: int) -> bool:
        return self.holds_from(sub, b, e)[-1]

    def find(self, sub: BasicChart, b: int, e: int) -> list[Segment]:
        if isinstance(sub, Node):
            return [Segment(sub.name, b, e)]
        if isinstance(sub, (TrueChart, Not)):
            return [Segment(label(sub), b, e)]
        if isinstance(sub, Choice):
            for p in sub.parts:
                if self.holds(p, b, e):
                    return self.find(p, b, e)
            raise AssertionError("choice: no part holds")
        if isinstance(sub, Concurrent):
            out: list[Segment] = []
            for p in sub.parts:
                out.extend(self.find(p, b, e))
            return out
        assert isinstance(sub, Seq)
        if len(sub.parts) == 1:
            return self.find(sub.parts[0], b, e)
        first, rest = sub.parts[0], Seq(sub.parts[1:])
        fwd = self.holds_from(first, b, e)
        bwd = self.holds_to(rest, e)
        for m in range(e - 1, b, -1):  # the latest switching point: each part as long as it can
            if fwd[m - b - 1] and bwd[m]:
                return self.find(first, b, m) + self.find(rest, m, e)
        raise AssertionError("seq: no switching point")
