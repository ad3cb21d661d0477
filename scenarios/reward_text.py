"""The reward spec's text: its errors, which name the place in the text, and the scanner of its pieces.

:class:`RewardSpecError` is every fault of a reward spec text or record (:mod:`scenarios.reward_spec`
reads them; the message says ``reward spec TEXT: at character N (FRAGMENT): WHAT``);
:class:`SpecText` is a text being parsed, which reads its numbers (ASCII, finite, at most
:data:`MAX_NUMBER` in magnitude) and names (no separators, spaces or control characters) and
raises the error at the right place.
"""

from __future__ import annotations

import math
import re

__all__ = ["MAX_NUMBER", "RewardSpecError", "SpecText"]


class RewardSpecError(ValueError):
    """A reward spec text or record that cannot be read (the message names it and what is wrong).

    For a text, ``position`` is the 0-based index in ``text`` where the fault is, ``fragment``
    the piece found there and ``what`` the fault alone; the message reads ``reward spec TEXT: at
    character N (FRAGMENT): WHAT`` (N 1-based), and :meth:`for_option` words it for a command
    line option."""

    def __init__(self, message: str, position: int | None = None, fragment: str | None = None,
                 text: str | None = None, what: str | None = None, kind: str = "reward spec") -> None:
        super().__init__(message)
        self.position, self.fragment, self.text, self.what, self.kind = position, fragment, text, what, kind

    @classmethod
    def at(cls, text: str, position: int, fragment: str, what: str, kind: str = "reward spec") -> RewardSpecError:
        """The error of ``text`` at ``position`` (0-based) where ``fragment`` is: ``what`` is wrong."""
        return cls(f"{kind} {text!r}: {_located(position, fragment)}: {what}", position, fragment, text, what, kind)

    def for_option(self, option: str) -> str:
        """The message with ``option`` (e.g. ``--reward-spec``) in place of "reward spec"."""
        if self.position is None or self.text is None:
            return f"{option}: {self}"
        return f"{option} {self.text!r}: {_located(self.position, self.fragment or '')}: {self.what}"


def _located(position: int, fragment: str) -> str:
    return f"at character {position + 1} ({fragment!r})" if fragment else f"at character {position + 1}"


#: A number of the text form: ASCII digits, optional sign, fraction and exponent (no ``_``, no
#: ``inf``/``nan``, no other scripts' digits, which ``float`` would take).
_NUMBER = re.compile(r"[+-]?(?:\d+\.?\d*|\.\d+)(?:[eE][+-]?\d+)?", re.ASCII)
#: The text form's separators, which a role or chart name may not contain (nor spaces or control characters).
_SEPARATORS = frozenset("=*@~$:!,;")
#: The largest magnitude of any number of a spec (weights, bonuses, violated values, scales): every
#: term's value per step is then at most about 3 * MAX_NUMBER**2 and no episode's sum can overflow.
MAX_NUMBER = 1e6


class SpecText:
    """A text being parsed: raises :class:`RewardSpecError` at a position of it."""

    def __init__(self, text: str, kind: str, base: int = 0, full: str | None = None) -> None:
        self.text, self.kind, self.base, self.full = text, kind, base, text if full is None else full

    def fail(self, i: int, fragment: str, what: str) -> RewardSpecError:
        return RewardSpecError.at(self.full, self.base + i, fragment, what, self.kind)

    def piece(self, i: int, j: int) -> tuple[int, str]:
        """The stripped text of ``[i, j)`` and where it starts."""
        raw = self.text[i:j]
        return i + (len(raw) - len(raw.lstrip())), raw.strip()

    def number(self, i: int, j: int, what: str) -> float:
        at, x = self.piece(i, j)
        if not _NUMBER.fullmatch(x):
            try:
                odd = not math.isfinite(float(x))  # inf, nan, infinity
            except ValueError:
                odd = False
            raise self.fail(at, x, f"{what} must be {'finite' if odd else 'a number'}, got {x!r}")
        v = float(x)
        if not math.isfinite(v):
            raise self.fail(at, x, f"{what} must be finite, got {x!r}")
        if abs(v) > MAX_NUMBER:
            raise self.fail(at, x, f"{what} must be at most {MAX_NUMBER:g} in magnitude (so that no sum of rewards"
                                   f" can overflow), got {x!r}")
        return v

    def numbers(self, i: int, j: int, what: tuple[str, str], form: str) -> list[tuple[int, str, float]]:
        """The comma-separated numbers in ``[i, j)`` (at most two): (position, text, value)."""
        out, k = [], i
        while True:
            c = self.text.find(",", k, j)
            end = j if c < 0 else c
            if len(out) == 2:
                at, x = self.piece(k, j)
                raise self.fail(at, x, f"expected {form}: at most two numbers")
            at, x = self.piece(k, end)
            out.append((at, x, self.number(k, end, what[len(out)])))
            if c < 0:
                return out
            k = c + 1

    def name(self, i: int, j: int, what: str, form: str) -> tuple[int, str]:
        at, x = self.piece(i, j)
        if not x:
            raise self.fail(at, self.text[i:j], f"expected {form}: {what} is missing")
        bad = next((k for k, ch in enumerate(x) if ch in _SEPARATORS or ch.isspace() or not ch.isprintable()), None)
        if bad is not None:
            raise self.fail(at + bad, x, f"{what} {x!r} has {x[bad]!r} in it (a name has no spaces,"
                            f" no control characters and none of = * @ ~ $ : ! , ;)")
        return at, x
