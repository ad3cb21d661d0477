"""The ``--reward-spec SPEC`` option of ``tscbench train``, ``run``, ``demo`` and ``stress``.

One text form (:class:`scenarios.reward_spec.RewardSpec`, grammar in :data:`REWARD_SPEC_HELP`)
chooses the reward everywhere. This module owns the option's help text and reading it against a
scenario: :func:`parse_reward_option` reads the text and :func:`check_reward_spec` checks it
against a scenario core (its roles, its charts, and every term the core must be able to compute,
e.g. a hold bonus needs a chart that is a sequence of nodes). Every fault is a
:class:`RewardOptionError` (a ``ValueError``: exit status 2) whose message names the option,
the position in the spec text (1-based character) and what is wrong::

    --reward-spec 'a=zipper_a*inf': at character 12 ('inf'): the weight must be finite, got 'inf'

No torch: the bench and the stress suite import it.
"""

from __future__ import annotations

from typing import Any

from scenarios.reward_spec import TERM_FORM, RewardSpec, RewardSpecError

__all__ = ["OPTION", "REWARD_SPEC_HELP", "RewardOptionError", "check_reward_spec", "parse_reward_option"]

OPTION = "--reward-spec"

#: The grammar, for the options' help texts (argparse expands %% to %).
REWARD_SPEC_HELP = (
    "items separated by ';': 'delta[@W[,SCALE]]' pays the default chart terms as their change since the last"
    " decision, with a robustness bonus W towards the next node at margin scale SCALE [m] (default 30);"
    f" '{TERM_FORM}' replaces ROLE's chart terms (repeat for several terms; the safety terms stay): the"
    " monitor's progress on CHART times K, robustness bonus W at SCALE [m], hold bonus H at HSCALE [m] (default 1),"
    " paid as its level (default), its change (delta) or Eq. 3 of the seed paper (paper), V once the chart is"
    " violated for good (default -1). Example: 'a=zipper_a@2,300~0.5,1!0; a=zipper_script!0'. The empty"
    " spec '' is the scenario's defaults: one term per reward chart, Eq. 3 (reward_mode paper) or the"
    " monitor's progress (reward_mode progress); the safety terms and the payment period are scenario parameters"
)


class RewardOptionError(ValueError):
    """A ``--reward-spec`` text that cannot be used (the message names the option, the place and the fault)."""


def parse_reward_option(text: str | None, option: str = OPTION) -> RewardSpec | None:
    """The spec of the option's text; None when the option was not given."""
    if text is None:
        return None
    try:
        return RewardSpec.parse(text)
    except RewardSpecError as exc:
        raise RewardOptionError(exc.for_option(option)) from None


def check_reward_spec(spec: RewardSpec, core: Any, option: str = OPTION) -> None:
    """``spec`` names only ``core``'s roles and charts, and the core can compute every term of it.

    ``core``: a :class:`scenarios.ScenarioCore` of the scenario (any reward; only its roles,
    charts and tables are read). Each explicit term is tried on its own, so that a fault points
    at the term's place in the text."""
    from scenarios.reward_terms import RewardTerms

    sid = core.scenario.id
    try:
        spec.check_names(sid, core.roles, core.chart_names)
    except RewardSpecError as exc:
        raise RewardOptionError(exc.for_option(option)) from None
    for r, ts in spec.terms:
        for k, t in enumerate(ts):
            try:
                RewardTerms(core, RewardSpec(((r, (t,)),)))
            except RewardSpecError as exc:
                what = str(exc)
                at = spec.position(r, k)
                if at is None or spec.source_text is None:
                    raise RewardOptionError(f"{option} {spec.to_text()!r}: {what}") from None
                err = RewardSpecError.at(spec.source_text, at[1], t.chart, what)
                raise RewardOptionError(err.for_option(option)) from None
    try:
        RewardTerms(core, spec)
    except RewardSpecError as exc:
        raise RewardOptionError(f"{option} {spec.to_text()!r}: {exc}") from None
