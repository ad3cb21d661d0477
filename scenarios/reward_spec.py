"""The reward spec: which named reward terms each role gets, as one frozen value (no torch).

One :class:`RewardSpec` selects every chart reward term of every role of a scenario core
(:mod:`scenarios.reward_terms` computes them); the PettingZoo env (``scenarios.make(...,
reward=SPEC)``), the TorchRL env (``agents.torchrl_env.CoreEnv(reward=SPEC)``), training
(``tscbench train``, whose ``--reward``, ``--shaping``, ``--robustness-shaping``,
``--shaping-scale``, ``--chart-reward`` and ``--violated-reward`` map to it) and the bench share
it; a checkpoint's ``meta.json`` records it (and :meth:`RewardSpec.from_checkpoint_config` reads
the older records too). The safety terms (``collision``, ``offroad``, ``blocked_area``) and the
payment period are the scenario's :class:`~scenarios.declaration.Params` (``collision_penalty``,
``reward_period``, ``reward_mode`` ...), not part of the spec.

A role's chart terms are, by default, one per reward chart of the role (``Scenario.reward_charts``):
Eq. 3 of the seed paper for a sequence of nodes when ``reward_mode == "paper"``, else the monitor's
progress, paid as its level every ``reward_period``-th step. A spec can

- pay the defaults' progress terms (all of them in ``progress`` mode, the premise-consequence ones
  in ``paper`` mode) as their change since the last step, with a robustness bonus towards the next
  node (``delta@W,SCALE``; a potential-based shaping, see ``tsc_core.evaluation.rewards``), and
- replace a role's chart terms by explicit :class:`ChartTerm` s on any of the scenario's charts
  (``ROLE=CHART...``; the role's defaults are then dropped, the safety terms stay).

Text form (``RewardSpec.parse``; items separated by ``;``, the empty text is the defaults)::

    delta[@W[,SCALE]]                                         the defaults paid as change
    ROLE=CHART[*K][@W[,SCALE]][~H[,HSCALE]][$B][:level|delta[^G]|paper|cost|adversary][!V]   one explicit term of ROLE

e.g. ``a=zipper_a@2,300~0.5,1!0; a=zipper_script!0; a=zipper_safe_a:paper`` (the shipped zipper a).
``*K`` weight, ``@W,SCALE`` robustness bonus ``W / d(s_0) * tanh(rho / SCALE)`` (SCALE [m],
default 30), ``~H,HSCALE`` hold bonus ``H * tanh(rho / HSCALE)`` of the latest node whose view
holds now (sequence charts, HSCALE [m], default 1), ``$B`` the acceptance bonus: ``B`` added to
the level while the chart holds on the trace so far (its monitor accepts: progress 1), so that a
``:delta`` term pays ``B`` once when the chart completes (and takes it back if it stops holding),
``:delta`` pays the change since the last
step, ``:paper`` Eq. 3 of the current sample (memoryless; for a one-view chart 1 while its view
holds, else -1), ``!V`` the value once the chart is violated for good (default -1).

Two pay modes for chart-taught traffic (issue 21; the texts above keep their meaning):

- ``:delta^G`` (``0 < G <= 1``) pays ``G * level - level at the previous sample``: potential-based
  shaping with the level as the potential, discounted by ``G`` per decision (``:delta`` is
  ``G = 1``). Over an episode of decisions ``0..T`` the discounted sum of the payments is
  ``G^T * level_T - level_0`` (the identity of Ng, Harada and Russell 1999), so with ``G`` equal to
  the training discount it does not change which policy is best; a decision spent idling at
  level ``L`` is taxed ``(1 - G) * L``.
- ``:cost`` pays Eq. 3 of the current sample clipped to at most 0: for a one-view chart (the
  safe-distance charts) 0 while its view holds and -1 while it does not, i.e. a constraint that
  costs when broken instead of a per-sample bonus that standing still also earns.

One pay mode for adversarial but lawful traffic (issue 22 item 4):

- ``:adversary`` pays the role for lowering the robustness of the scenario's role under test on the
  chart: ``weight * (level at the previous sample - level)``, the level being the clipped,
  normalised margins of the chart's literals that name the role under test (the running minimum
  for the invariant nodes, the current value for the final ones; :mod:`scenarios.reward_adversary`).
  An episode's payments sum to ``weight * (level_0 - level_T)``. It takes no bonus and no
  violated value and is neither delta, paper nor cost; the role's other terms stay as they are.

The errors, which name the place in the text, and the scanner of numbers and names are
:mod:`scenarios.reward_text`'s (:class:`RewardSpecError` is re-exported here).
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import asdict, dataclass, field, fields, replace
from typing import Any

from .reward_text import MAX_NUMBER, RewardSpecError, SpecText

__all__ = ["MAX_NUMBER", "ChartTerm", "RewardSpec", "RewardSpecError"]

TERM_FORM = "ROLE=CHART[*K][@W[,SCALE]][~H[,HSCALE]][$B][:level|delta[^G]|paper|cost|adversary][!V]"


@dataclass(frozen=True)
class ChartTerm:
    """One chart reward term: the monitor's progress on ``chart`` (or, ``paper``, Eq. 3 of the
    current sample), with a robustness bonus ``shaping`` at margin scale ``scale`` [m] and a hold
    bonus ``hold`` at ``hold_scale`` [m], ``violated`` once the chart is violated for good, times
    ``weight``, paid as its level every ``reward_period``-th step or (``delta``) as its change
    since the last step. The fields are those of the checkpoints' ``chart_rewards`` records."""

    chart: str
    shaping: float = 0.0
    scale: float = 30.0
    weight: float = 1.0
    delta: bool = False
    violated: float = -1.0
    hold: float = 0.0
    hold_scale: float = 1.0
    paper: bool = False
    cost: bool = False  #: Eq. 3 clipped to <= 0 (``:cost``; issue 21)
    discount: float = 1.0  #: ``delta`` pays ``discount * level - previous level`` (``:delta^G``; issue 21)
    accept: float = 0.0  #: added to the level while the monitor accepts (``$B``; issue 21)
    adversary: bool = False  #: paid for lowering the role under test's margins (``:adversary``; issue 22)

    def __post_init__(self) -> None:
        if not isinstance(self.chart, str) or not self.chart:
            raise RewardSpecError(f"chart term: chart must be a non-empty name, got {self.chart!r}")
        for f in ("shaping", "scale", "weight", "violated", "hold", "hold_scale", "discount", "accept"):
            v = getattr(self, f)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
                raise RewardSpecError(f"chart term {self.chart!r}: {f} must be a finite number, got {v!r}")
            object.__setattr__(self, f, float(v))
        for f in ("delta", "paper", "cost", "adversary"):
            if not isinstance(getattr(self, f), bool):
                raise RewardSpecError(f"chart term {self.chart!r}: {f} must be true or false, got {getattr(self, f)!r}")
        if self.scale <= 0 or self.hold_scale <= 0:
            raise RewardSpecError(f"chart term {self.chart!r}: scales must be > 0 (scale {self.scale}, hold scale"
                                  f" {self.hold_scale})")
        if self.paper and (self.shaping or self.hold or self.accept):
            raise RewardSpecError(f"chart term {self.chart!r}: the paper pay mode takes no bonus (@, ~, $)")
        if self.cost and (self.shaping or self.hold or self.accept or self.paper or self.delta):
            raise RewardSpecError(f"chart term {self.chart!r}: the cost pay mode takes no bonus (@, ~, $) and is"
                                  f" neither paper nor delta")
        if self.adversary and (self.shaping or self.hold or self.accept or self.paper or self.delta or self.cost
                               or self.violated != -1.0):
            raise RewardSpecError(f"chart term {self.chart!r}: the adversary pay mode takes no bonus (@, ~, $) and no"
                                  f" violated value (!), and is neither paper, delta nor cost")
        if not 0.0 < self.discount <= 1.0:
            raise RewardSpecError(f"chart term {self.chart!r}: the discount must be in (0, 1], got {self.discount}")
        if self.discount != 1.0 and not self.delta:
            raise RewardSpecError(f"chart term {self.chart!r}: a discount (^G) needs the delta pay mode")

    @property
    def plain(self) -> bool:
        """A level with no bonus and the default violated value (one table lookup per step)."""
        return not (self.delta or self.shaping or self.hold or self.cost or self.accept or self.adversary) and (
            self.paper or self.violated == -1.0)

    @property
    def eq3(self) -> bool:
        """Paid from Eq. 3 of the current sample (``paper`` or ``cost``)."""
        return self.paper or self.cost

    @classmethod
    def parse(cls, text: str, _at: SpecText | None = None) -> ChartTerm:
        """``CHART[*K][@W[,SCALE]][~H[,HSCALE]][$B][:level|delta[^G]|paper|cost|adversary][!V]`` (module docstring).

        A fault is a :class:`RewardSpecError` naming the position in ``text`` and what is wrong."""
        form = TERM_FORM.split("=", 1)[1]
        if not isinstance(text, str):
            raise RewardSpecError(f"chart reward must be a text, got {type(text).__name__}")
        tx = _at or SpecText(text, "chart reward")
        n = len(text)
        bang = text.find("!")
        end = n if bang < 0 else bang
        colon = text.find(":", 0, end)
        end_d = end if colon < 0 else colon
        dollar = text.find("$", 0, end_d)
        end_b = end_d if dollar < 0 else dollar
        tilde = text.find("~", 0, end_b)
        end_h = end_b if tilde < 0 else tilde
        at_ = text.find("@", 0, end_h)
        end_w = end_h if at_ < 0 else at_
        star = text.find("*", 0, end_w)
        _, name = tx.name(0, end_w if star < 0 else star, "the chart name", form)
        weight = tx.number(star + 1, end_w, "the weight") if star >= 0 else 1.0
        nums = tx.numbers(at_ + 1, end_h, ("the robustness bonus", "its margin scale"), form) if at_ >= 0 else []
        hnums = tx.numbers(tilde + 1, end_b, ("the hold bonus", "its margin scale"), form) if tilde >= 0 else []
        accept = tx.number(dollar + 1, end_d, "the acceptance bonus") if dollar >= 0 else 0.0
        pay, discount = "", 1.0
        if colon >= 0:
            p_at, pay = tx.piece(colon + 1, end)
            caret = text.find("^", colon + 1, end)
            if caret >= 0:
                p_at, pay = tx.piece(colon + 1, caret)
                if pay != "delta":
                    raise tx.fail(p_at, pay, f"a discount (^G) needs the delta pay mode, got {pay!r}")
                g_at, g_x = tx.piece(caret + 1, end)
                discount = tx.number(caret + 1, end, "the discount")
                if not 0.0 < discount <= 1.0:
                    raise tx.fail(g_at, g_x, f"the discount must be in (0, 1], got {g_x!r}")
            if pay not in ("level", "delta", "paper", "cost", "adversary"):
                hint = " (the parts come in the order CHART*K@W,SCALE~H,HSCALE:PAY!V)" if set(pay) & set("*@~,") else ""
                raise tx.fail(p_at, pay, f"pay mode must be level, delta or paper (or cost, adversary), got {pay!r}{hint}")
        violated = tx.number(bang + 1, n, "the violated value") if bang >= 0 else -1.0
        for group in (nums[1:], hnums[1:]):
            for p_at, x, v in group:
                if v <= 0:
                    raise tx.fail(p_at, x, f"scales must be > 0, got {x!r}")
        if pay in ("paper", "cost", "adversary") and (nums or hnums or dollar >= 0):
            k = at_ if nums else (tilde if hnums else dollar)
            raise tx.fail(k, text[k:end_h if nums else (end_b if hnums else end_d)],
                          f"the {pay} pay mode takes no bonus (@, ~, $)")
        try:
            return cls(
                name,
                shaping=nums[0][2] if nums else 0.0,
                scale=nums[1][2] if len(nums) > 1 else 30.0,
                weight=weight,
                delta=pay == "delta",
                violated=violated,
                hold=hnums[0][2] if hnums else 0.0,
                hold_scale=hnums[1][2] if len(hnums) > 1 else 1.0,
                paper=pay == "paper",
                cost=pay == "cost",
                discount=discount,
                accept=accept,
                adversary=pay == "adversary",
            )
        except RewardSpecError as exc:  # what the checks above let through
            raise tx.fail(0, text.strip(), str(exc).split(": ", 1)[-1]) from None

    def record(self) -> dict:
        """The term's record (``ChartTerm.from_dict(t.record()) == t``): its fields, without the
        issue-21 and issue-22 ones (``cost``, ``discount``, ``accept``, ``adversary``) at their defaults, so that the records of the terms
        that existed before them stay as they were."""
        d = asdict(self)
        if not d["cost"]:
            del d["cost"]
        if d["discount"] == 1.0:
            del d["discount"]
        if not d["accept"]:
            del d["accept"]
        if not d["adversary"]:
            del d["adversary"]
        return d

    def to_text(self) -> str:
        """The text form (``ChartTerm.parse(t.to_text()) == t``)."""
        out = self.chart
        if self.weight != 1.0:
            out += f"*{self.weight!r}"
        if self.shaping:
            out += f"@{self.shaping!r},{self.scale!r}"
        if self.hold:
            out += f"~{self.hold!r},{self.hold_scale!r}"
        if self.accept:
            out += f"${self.accept!r}"
        if self.delta:
            out += ":delta" if self.discount == 1.0 else f":delta^{self.discount!r}"
        elif self.paper:
            out += ":paper"
        elif self.cost:
            out += ":cost"
        elif self.adversary:
            out += ":adversary"
        if self.violated != -1.0:
            out += f"!{self.violated!r}"
        return out

    @classmethod
    def from_dict(cls, d: Mapping[str, Any], where: str = "chart term") -> ChartTerm:
        known = {f.name for f in fields(cls)}
        extra = set(d) - known
        if extra or "chart" not in d:
            raise RewardSpecError(f"{where}: expected the keys {sorted(known)}, got {sorted(d)}")
        try:
            return cls(**dict(d))
        except TypeError as exc:
            raise RewardSpecError(f"{where}: {exc}") from None


@dataclass(frozen=True)
class RewardSpec:
    """Which chart terms every role gets (see the module docstring).

    ``terms``: (role, its explicit chart terms) pairs, replacing that role's defaults;
    ``delta``: the other roles' default progress terms are paid as change, with the robustness
    bonus ``shaping`` at margin scale ``scale`` [m].
    """

    terms: tuple[tuple[str, tuple[ChartTerm, ...]], ...] = ()
    delta: bool = False
    shaping: float = 0.0
    scale: float = 30.0
    _by_role: dict = field(default=None, init=False, repr=False, compare=False, hash=False)  # type: ignore[assignment]
    _where: dict = field(default=None, init=False, repr=False, compare=False, hash=False)  # type: ignore[assignment]
    _text: str = field(default=None, init=False, repr=False, compare=False, hash=False)  # type: ignore[assignment]

    def __post_init__(self) -> None:
        terms = tuple((str(r), tuple(ts)) for r, ts in (self.terms.items() if isinstance(self.terms, Mapping)
                                                         else self.terms))
        roles = [r for r, _ in terms]
        if len(set(roles)) != len(roles):
            raise RewardSpecError(f"reward spec: role listed twice in terms ({', '.join(roles)})")
        for r, ts in terms:
            if not ts or not all(isinstance(t, ChartTerm) for t in ts):
                raise RewardSpecError(f"reward spec: role {r!r} needs one or more ChartTerm, got {ts!r}")
        object.__setattr__(self, "terms", terms)
        for f in ("shaping", "scale"):
            v = getattr(self, f)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
                raise RewardSpecError(f"reward spec: {f} must be a finite number, got {v!r}")
            object.__setattr__(self, f, float(v))
        if self.scale <= 0:
            raise RewardSpecError(f"reward spec: the shaping scale must be > 0, got {self.scale}")
        if (self.shaping and not self.delta) or not isinstance(self.delta, bool):
            raise RewardSpecError("reward spec: a robustness bonus for the default terms needs delta (delta@W,SCALE)")
        object.__setattr__(self, "_by_role", dict(terms))

    # -- reading ----------------------------------------------------------------------------------

    def role_terms(self, role: str) -> tuple[ChartTerm, ...] | None:
        """The explicit chart terms of ``role``, or None (it gets the defaults)."""
        return self._by_role.get(role)

    def default_term(self, chart: str, paper: bool, is_pc: bool, mode: str) -> ChartTerm:
        """The term a default reward chart gets: ``paper`` if Eq. 3 applies to it in ``mode``."""
        if self.delta and (mode == "progress" or is_pc):
            return ChartTerm(chart, shaping=self.shaping, scale=self.scale, delta=True)
        return ChartTerm(chart, paper=paper)

    # -- text and records -------------------------------------------------------------------------

    @classmethod
    def parse(cls, text: str | RewardSpec | None) -> RewardSpec:
        """The spec of a text (see the module docstring); a spec or None passes through (None: defaults)."""
        if text is None:
            return cls()
        if isinstance(text, RewardSpec):
            return text
        if not isinstance(text, str):
            raise RewardSpecError(f"reward spec must be a text, got {type(text).__name__}")
        delta, shaping, scale, delta_at = False, 0.0, 30.0, None
        terms: dict[str, list[ChartTerm]] = {}
        where: dict[tuple[str, int], tuple[int, int]] = {}
        start = 0
        for end in [i for i, ch in enumerate(text) if ch == ";"] + [len(text)]:
            item = SpecText(text[start:end], "reward spec", start, text)
            at, body = item.piece(0, len(item.text))
            i0 = at  # where the item starts in item.text
            if body == "delta" or body.startswith("delta@"):
                if delta_at is not None:
                    raise item.fail(i0, body, f"delta given twice (first at character {delta_at + 1})")
                delta, delta_at = True, start + i0
                if "@" in body:
                    nums = item.numbers(i0 + 6, i0 + len(body), ("the robustness bonus", "its margin scale"),
                                        "delta[@W[,SCALE]]")
                    shaping = nums[0][2]
                    if len(nums) > 1:
                        if nums[1][2] <= 0:
                            raise item.fail(nums[1][0], nums[1][1], f"scales must be > 0, got {nums[1][1]!r}")
                        scale = nums[1][2]
            elif body:
                eq = item.text.find("=")
                if eq < 0:
                    raise item.fail(i0, body, f"expected delta[@W[,SCALE]] or {TERM_FORM}")
                r_at, role = item.name(0, eq, "the role", TERM_FORM)
                sub = SpecText(item.text[eq + 1:], "reward spec", start + eq + 1, text)
                term = ChartTerm.parse(sub.text, sub)
                c_at, _ = sub.piece(0, len(sub.text))
                where[(role, len(terms.get(role, [])))] = (start + r_at, start + eq + 1 + c_at)
                terms.setdefault(role, []).append(term)
            start = end + 1
        try:
            spec = cls(tuple((r, tuple(ts)) for r, ts in terms.items()), delta, shaping, scale)
        except RewardSpecError as exc:
            raise RewardSpecError.at(text, 0, "", str(exc).split(": ", 1)[-1]) from None
        object.__setattr__(spec, "_where", where)
        object.__setattr__(spec, "_text", text)
        return spec

    def check_names(self, scenario: str, roles: Sequence[str], charts: Sequence[str]) -> None:
        """Every role and chart the spec names is one of ``roles`` / ``charts`` of ``scenario``;
        else a :class:`RewardSpecError` at the name's position (when the spec came from a text)."""
        text = self.to_text() if self._where is None else None
        for r, ts in self.terms:
            for k, t in enumerate(ts):
                at = self.position(r, k)
                if r not in roles:
                    what = f"{scenario} has no role {r!r} (roles: {', '.join(roles)})"
                    if at is None:
                        raise RewardSpecError(f"reward spec {text!r}: {what}")
                    raise RewardSpecError.at(self.source_text, at[0], r, what)
                if t.chart not in charts:
                    what = f"{scenario} has no chart {t.chart!r} (charts: {', '.join(charts)})"
                    if at is None:
                        raise RewardSpecError(f"reward spec {text!r}: {what}")
                    raise RewardSpecError.at(self.source_text, at[1], t.chart, what)

    @property
    def source_text(self) -> str | None:
        """The text :meth:`parse` read this spec from (None for one built otherwise)."""
        return self._text

    def position(self, role: str, k: int = 0) -> tuple[int, int] | None:
        """Where (0-based, in the text :meth:`parse` read) the ``k``-th term of ``role`` has its
        role and its chart name; None for a spec that was not parsed from a text."""
        return (self._where or {}).get((role, k))

    def to_text(self) -> str:
        """The text form (``RewardSpec.parse(s.to_text()) == s``; "" for the defaults)."""
        items = []
        if self.delta:
            items.append(f"delta@{self.shaping!r},{self.scale!r}" if self.shaping else "delta")
        items += [f"{r}={t.to_text()}" for r, ts in self.terms for t in ts]
        return "; ".join(items)

    def __str__(self) -> str:
        return self.to_text() or "default"

    def explain(self, core: Any) -> str:
        """Each role's terms, weights and pay rules in one table (:func:`scenarios.reward_explain.explain`;
        ``core`` built with this spec, e.g. ``scenarios.make_batched(id, 1, reward=spec)``)."""
        from .reward_explain import explain

        return explain(self, core)

    def to_dict(self) -> dict:
        """A JSON-able record (``RewardSpec.from_dict(s.to_dict()) == s``)."""
        return {"text": self.to_text(), "delta": self.delta, "shaping": self.shaping, "scale": self.scale,
                "terms": {r: [t.record() for t in ts] for r, ts in self.terms}}

    @classmethod
    def from_dict(cls, d: Mapping[str, Any], where: str = "reward spec") -> RewardSpec:
        if not isinstance(d, Mapping):
            raise RewardSpecError(f"{where}: expected a mapping, got {type(d).__name__}")
        terms = d.get("terms") or {}
        if not isinstance(terms, Mapping):
            raise RewardSpecError(f"{where}: terms must map roles to lists of chart terms")
        return cls(
            tuple((r, tuple(ChartTerm.from_dict(t, f"{where}: terms of {r}") for t in ts)) for r, ts in terms.items()),
            bool(d.get("delta", False)), d.get("shaping", 0.0), d.get("scale", 30.0),
        )

    @classmethod
    def from_options(
        cls,
        reward_mode: str = "paper",
        shaping: str = "delta",
        robustness_shaping: float = 0.0,
        shaping_scale: float = 30.0,
        chart_rewards: Iterable[str] | Mapping[str, Sequence[ChartTerm]] = (),
        violated: float | None = None,
    ) -> RewardSpec:
        """The spec of ``tscbench train``'s options: ``--reward progress --shaping delta`` pays the
        defaults as change with the robustness bonus ``--robustness-shaping`` at
        ``--shaping-scale``; each ``--chart-reward ROLE=TERM`` adds an explicit term of ROLE (all
        with ``--violated-reward``, when given)."""
        delta = reward_mode == "progress" and shaping == "delta"
        terms: dict[str, list[ChartTerm]] = {}
        items = chart_rewards.items() if isinstance(chart_rewards, Mapping) else None
        if items is not None:
            for r, ts in items:
                terms[r] = list(ts)
        else:
            for item in chart_rewards:
                role, sep, term = item.partition("=")
                if not sep or not role:
                    raise RewardSpecError(f"--chart-reward {item!r}: expected {TERM_FORM}")
                terms.setdefault(role, []).append(ChartTerm.parse(term))
        if violated is not None:
            terms = {r: [replace(t, violated=float(violated)) for t in ts] for r, ts in terms.items()}
        return cls(tuple((r, tuple(ts)) for r, ts in terms.items()), delta,
                   float(robustness_shaping) if delta else 0.0, float(shaping_scale) if delta else 30.0)

    @classmethod
    def from_checkpoint_config(cls, config: Mapping[str, Any], where: str = "meta.json") -> RewardSpec:
        """The spec a checkpoint was trained with: its ``config["reward"]`` record, or (older
        checkpoints) its ``chart_rewards``, ``progress_shaping``, ``robustness_shaping`` and
        ``shaping_scale`` entries."""
        if config.get("reward") is not None:
            return cls.from_dict(config["reward"], f"{where}: config.reward")
        delta = config.get("progress_shaping") == "delta"
        charts = config.get("chart_rewards") or {}
        if not isinstance(charts, Mapping):
            raise RewardSpecError(f"{where}: config.chart_rewards must map roles to lists of chart terms")
        terms = tuple((r, tuple(ChartTerm.from_dict(t, f"{where}: chart_rewards of {r}") for t in ts))
                      for r, ts in charts.items())
        shaping = config.get("robustness_shaping") if delta else 0.0
        scale = config.get("shaping_scale") if delta else 30.0
        return cls(terms, delta, 0.0 if shaping is None else shaping, 30.0 if scale is None else scale)
