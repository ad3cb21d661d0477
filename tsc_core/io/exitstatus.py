"""Exit statuses of every ``tscbench`` command: the one table (``docs/exit-status.md``).

It lives in ``tsc_core`` (the lowest layer, standard library only) so that ``scenarios``,
``agents`` and the command line can all import it without breaking the layer rule.

======  ==================  ==============================================================
status  name                meaning
======  ==================  ==============================================================
0       ``EXIT_OK``         finished; every trace / episode satisfies every (rule) chart
1       ``EXIT_VIOLATED``   finished; a chart was violated (by the controller under test)
2       ``EXIT_USAGE``      usage error or bad input (arguments, chart file, trace, --out)
3       ``EXIT_FAULT``      the controller under test faulted in some episode
4       ``EXIT_INTERNAL``   an internal error (a bug): one line names a log with the traceback
5       ``EXIT_INVALID``    no episode violated by the controller, but the traffic spoiled one
130     ``EXIT_SIGINT``     interrupted (SIGINT, Ctrl-C): what finished is kept
143     ``EXIT_SIGTERM``    terminated (SIGTERM): what finished is kept
129     ``EXIT_SIGHUP``     hung up (SIGHUP): what finished is kept
======  ==================  ==============================================================

When several apply in one run, :func:`combine` picks by :data:`PRECEDENCE`: 2, then 4,
then 3, then 1, then 5, then 0 (a signal ends the run and wins over all of them).
No command exits 0 unless it finished its job.
"""

from __future__ import annotations

import signal

EXIT_OK = 0
EXIT_VIOLATED = 1
EXIT_USAGE = 2
EXIT_FAULT = 3
EXIT_INTERNAL = 4
EXIT_INVALID = 5
EXIT_SIGHUP = 128 + int(signal.SIGHUP) if hasattr(signal, "SIGHUP") else 129
EXIT_SIGINT = 128 + int(signal.SIGINT)
EXIT_SIGTERM = 128 + int(signal.SIGTERM)

NAMES: dict[int, str] = {
    EXIT_OK: "ok",
    EXIT_VIOLATED: "violated",
    EXIT_USAGE: "usage or bad input",
    EXIT_FAULT: "controller fault",
    EXIT_INTERNAL: "internal error",
    EXIT_INVALID: "invalid (spoiled by the traffic)",
    EXIT_SIGINT: "interrupted (SIGINT)",
    EXIT_SIGTERM: "terminated (SIGTERM)",
    EXIT_SIGHUP: "hung up (SIGHUP)",
}

PRECEDENCE: tuple[int, ...] = (EXIT_USAGE, EXIT_INTERNAL, EXIT_FAULT, EXIT_VIOLATED, EXIT_INVALID, EXIT_OK)
"""Most important first: the status of a run to which several apply."""


def combine(*statuses: int) -> int:
    """The one status of a run to which all ``statuses`` apply (signals first, then :data:`PRECEDENCE`)."""
    present = set(statuses)
    if not present:
        return EXIT_OK
    signals = sorted(s for s in present if s >= 128)
    if signals:
        return signals[0]
    for s in PRECEDENCE:
        if s in present:
            return s
    return max(present)


def signal_status(signum: int) -> int:
    """The exit status for a run ended by signal ``signum`` (``128 + signum``)."""
    return 128 + int(signum)


# ---------------------------------------------------------------------------------------------
# Signals: SIGTERM and SIGHUP end a run like SIGINT does


class Interrupted(KeyboardInterrupt):
    """Raised in the main thread by SIGTERM / SIGHUP (and SIGINT): the run unwinds as for Ctrl-C
    (controllers closed, finished episodes kept) and exits with :attr:`status`.

    A ``KeyboardInterrupt`` subclass, so that code which lets Ctrl-C through (the fault model of
    in-process controllers does) lets these through too.
    """

    def __init__(self, signum: int) -> None:
        self.signum = int(signum)
        try:
            name = signal.Signals(self.signum).name
        except ValueError:
            name = f"signal {self.signum}"
        self.signame = name
        super().__init__(name)

    @property
    def status(self) -> int:
        return signal_status(self.signum)


def _raise_interrupted(signum: int, frame: object) -> None:
    raise Interrupted(signum)


def install_signal_handlers() -> dict[int, object]:
    """Turn SIGTERM and SIGHUP into :class:`Interrupted` in the main thread; returns the old
    handlers (for :func:`restore_signal_handlers`). Only from the main thread; a signal that is
    ignored (``SIG_IGN``, e.g. under ``nohup``) stays ignored."""
    old: dict[int, object] = {}
    for name in ("SIGTERM", "SIGHUP"):
        sig = getattr(signal, name, None)
        if sig is None:
            continue
        prev = signal.getsignal(sig)
        if prev is signal.SIG_IGN:
            continue
        old[int(sig)] = prev
        signal.signal(sig, _raise_interrupted)
    return old


def restore_signal_handlers(old: dict[int, object]) -> None:
    for sig, handler in old.items():
        signal.signal(sig, handler)  # type: ignore[arg-type]
