"""Counts: how many states the lazy monitors build and how much their searches work, per chart.

Not a timing: the numbers are deterministic (same code, same counts), so two commits compare
exactly. Run it on both and diff the output.

- Shipped charts (no duration bounds): 64 traces of 2,000 samples of random runs of letters (a
  letter held for 1 to 40 samples) on the lazy path; lazy states, search work ("can it still hold"
  and the progress distance at every state reached, in the units of the search budget,
  :data:`tsc_core.semantics.automata.WORK`) and refusals.
- "After overtaking, keep 20 m for 2 s" at 10 / 50 / 100 Hz (clocked): the same, and symbolic states.
- Generated charts (seeded numpy, 1-3 views, duration bounds of 0-2 s at 3-10 Hz, negation,
  premise-consequence): every lazy state reachable by all letters, breadth first up to 2,000
  states per chart, its search work, and whether the full table (where it exists) has a state
  with exactly its terms ("table twins"; tsc_core.semantics.compiled.CompiledChart.table_answer).

    .venv/bin/python scripts/count_states.py [--charts 400] [--seed 0]
"""

from __future__ import annotations

import argparse
import collections

import numpy as np

from tsc_core import load, shipped_chart
from tsc_core.semantics import automata as A
from tsc_core.semantics.monitor import compile_chart
from tsc_core.syntax.charts import TRUE, Choice, Concurrent, Node, Not, PremiseConsequence, Seq
from tsc_core.syntax.world import VEHICLE, BulletinBoard

SHIPPED = ("overtaking", "overtaking_oncoming_rule", "zipper_rule", "zipper_safe_a", "zipper_safe_c", "zipper_script")
SECONDS = (0.0, 0.2, 0.5, 0.7, 1.0, 1.5, 2.0)
RATES = (1 / 3, 0.25, 0.2, 0.1)
BOARD = BulletinBoard({f"e{k}": VEHICLE for k in range(3)}, {})


def node(rng: np.random.Generator, names: list[str]) -> Node:
    name = names[rng.integers(len(names))]
    lo = hi = None
    if rng.random() < 0.5:
        lo = SECONDS[rng.integers(len(SECONDS))] if rng.random() < 0.6 else None
        his = [d for d in SECONDS if lo is None or d >= lo]
        hi = his[rng.integers(len(his))] if rng.random() < 0.6 else None
        if lo is None and hi is None:
            lo = SECONDS[1 + rng.integers(len(SECONDS) - 1)]
    return Node(name, f"e{name[1:]}.v > 0", lo, hi)


def basic(rng: np.random.Generator, names: list[str], budget: list[int], depth: int = 0):
    kinds = ["node", "node", "node", "true"]
    if depth < 3 and budget[0] > 1:
        kinds += ["seq", "seq", "seq", "choice", "choice", "concurrent", "concurrent", "not", "not"]
    kind = kinds[rng.integers(len(kinds))]
    if kind in ("node", "true") or (budget[0] <= 1 and kind != "not"):
        budget[0] -= 1
        return node(rng, names) if kind != "true" else TRUE
    if kind == "not":
        return Not(basic(rng, names, budget, depth + 1))
    parts = []
    for _ in range(int(rng.choice([1, 2, 2, 2, 3, 3]))):
        if budget[0] <= 0:
            break
        parts.append(basic(rng, names, budget, depth + 1))
    parts = parts or [node(rng, names)]
    return {"seq": Seq, "choice": Choice, "concurrent": Concurrent}[kind](tuple(parts))


def chart(rng: np.random.Generator):
    names = [f"p{k}" for k in range(1 + rng.integers(3))]
    if rng.random() < 0.4:
        return PremiseConsequence(*(basic(rng, names, [4]) for _ in range(3)))
    return basic(rng, names, [6])


def search_work(c, states) -> tuple[int, int]:
    """Search work (WORK units) of can-hold and distance at these states, and refusals."""
    work, refused = 0, 0
    for s in states:
        w0 = A.WORK[0]
        try:
            c.states.can_hold(s)
            c.states.distance(s)
        except A.TooLargeError:
            refused += 1
        work += A.WORK[0] - w0
    return work, refused


def runs(rng: np.random.Generator, n_bits: int, n: int) -> list[int]:
    out: list[int] = []
    while len(out) < n:
        out += [int(rng.integers(1 << n_bits))] * int(rng.integers(1, 41))
    return out[:n]


def count_traces(c, rng, batch: int = 64, n: int = 2000) -> dict:
    c.table = None
    reached = set()
    for _ in range(batch):
        reached.update(c.auto.run_states(runs(rng, len(c.node_names), n)))
    work, refused = search_work(c, sorted(reached))
    return {"states": c.auto.n_states, "symbolic": c.auto.n_symbolic, "work": work, "refused": refused}


def pc_dur(dt: float):
    o = Node("O", "e0.v > 0")
    k = Node("K", "e1.v > 0", min_duration=2.0)
    return PremiseConsequence(Seq((TRUE, o)), TRUE, Seq((k, TRUE)))


def explore(c, cap: int = 2000) -> list[int]:
    seen, order, q = {0}, [0], collections.deque([0])
    letters = range(1 << len(c.node_names))
    while q and len(seen) < cap:
        s = q.popleft()
        for a in letters:
            t = c.auto.step(s, a)
            if t not in seen:
                seen.add(t)
                order.append(t)
                q.append(t)
    return order


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--charts", type=int, default=400)
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args()
    rng = np.random.default_rng(args.seed)
    print(f"{'chart':28s} {'states':>8s} {'symbolic':>8s} {'search work':>12s} {'refused':>7s}")
    for name in SHIPPED:
        cf = load(shipped_chart(name))
        r = count_traces(cf.compile(0.1), rng)
        print(f"{name:28s} {r['states']:8d} {r['symbolic']:8d} {r['work']:12d} {r['refused']:7d}")
    for hz in (10, 50, 100):
        c = compile_chart(pc_dur(1 / hz), BulletinBoard({"e0": VEHICLE, "e1": VEHICLE}, {}), 1 / hz)
        r = count_traces(c, rng, batch=16)
        print(f"{f'keep 20 m for 2 s, {hz} Hz':28s} {r['states']:8d} {r['symbolic']:8d} {r['work']:12d} {r['refused']:7d}")
    tot = collections.Counter()
    for _ in range(args.charts):
        ch = chart(rng)
        c = compile_chart(ch, BOARD, RATES[rng.integers(len(RATES))], max_states=5000)
        tot["charts"] += 1
        try:
            order = explore(c)
        except A.TooLargeError:
            tot["too large"] += 1
            continue
        tot["states"] += c.auto.n_states
        tot["symbolic"] += c.auto.n_symbolic
        c.search.max_nodes = 20_000
        work, refused = search_work(c, order)
        tot["search work"] += work
        tot["refused"] += refused
        if c.full_table is not None:
            tot["with table"] += 1
            tot["table states"] += c.full_table.n_states
            miss = sum(tuple(c.auto.terms[s]) not in c._table_index for s in order)
            tot["states without a table twin"] += miss
            tot["charts with a miss"] += miss > 0
    print(f"generated charts (seed {args.seed}):")
    for k in ("charts", "too large", "states", "symbolic", "search work", "refused", "with table", "table states",
              "states without a table twin", "charts with a miss"):
        print(f"  {k:30s} {tot[k]:10d}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
