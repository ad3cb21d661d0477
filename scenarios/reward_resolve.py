"""Which chart terms a role is paid under a reward spec, resolved without a core (numpy only).

:class:`scenarios.reward_terms.RewardTerms` pays the terms this module resolves, and the bench reads
a checkpoint's terms through it (``bench.reward.checkpoint_terms``) without building a probe core
(issue 23: one core per bench process). The compiled charts come from the scenario's bundle cache.
"""

from __future__ import annotations

from typing import Any

from .reward_spec import ChartTerm, RewardSpec, RewardSpecError

__all__ = ["resolve_chart_terms"]


def resolve_chart_terms(sc: Any, params: Any, spec: RewardSpec | str | None = None,
                        bundle: Any = None) -> dict[str, tuple[ChartTerm, ...]]:
    """The chart terms of every role of scenario class ``sc`` under ``spec`` and ``params`` (its
    ``reward_mode``): a role's explicit terms, else one default term per reward chart, as a core of
    the scenario pays them (:class:`RewardTerms` calls it), without building a core (``bundle``: the
    scenario's compiled charts, :func:`scenarios.bundle.bundle`, taken from its cache when None).
    A role or chart the scenario lacks is a :class:`RewardSpecError`."""
    spec = RewardSpec.parse(spec)
    if bundle is None:
        from .bundle import bundle as _bundle

        bundle = _bundle(sc, params.step_dt, params)
    roles = tuple(sc.roles)
    for r, _ in spec.terms:
        if r not in roles:
            raise RewardSpecError(f"reward spec: {sc.id} has no role {r!r} (roles: {', '.join(roles)})")
    index = {n: i for i, n in enumerate(bundle.names)}
    out: dict[str, tuple[ChartTerm, ...]] = {}
    for r in roles:
        explicit = spec.role_terms(r)
        if explicit is None:
            terms = []
            for name in sc.reward_charts.get(r, ()):
                c = index[name]
                paper = params.reward_mode == "paper" and bundle.paper_ok[c]
                terms.append(spec.default_term(name, paper, bundle.compiled[c].is_pc, params.reward_mode))
            explicit = tuple(terms)
        for t in explicit:
            if t.chart not in index:
                raise RewardSpecError(f"chart reward {t.to_text()!r} of {r}: {sc.id} has no chart {t.chart!r}"
                                      f" (charts: {', '.join(bundle.names)})")
        out[r] = explicit
    return out
