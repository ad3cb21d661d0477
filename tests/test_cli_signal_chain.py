"""A signal that library code turns into its own error is still reported as the signal.

Found in training (issue 21): SIGTERM during the SAC update raised ``Interrupted`` inside torch's
vmap, tensordict raised a RuntimeError while unwinding, and the run ended as "internal error"
(exit 4) instead of "SIGTERM: stopped" (143).
"""

import signal

from tsc_core.io.exitstatus import Interrupted
from tscbench.cli import signal_in_chain


def _masked(first: BaseException) -> BaseException:
    try:
        try:
            raise first
        except BaseException:
            raise RuntimeError("Converting a tensordict to boolean value is not permitted")  # noqa: B904
    except RuntimeError as exc:
        return exc


def test_signal_under_a_library_error_is_found():
    exc = _masked(Interrupted(signal.SIGTERM))
    found = signal_in_chain(exc)
    assert isinstance(found, Interrupted) and found.status == 143


def test_ctrl_c_under_a_library_error_is_found():
    assert isinstance(signal_in_chain(_masked(KeyboardInterrupt())), KeyboardInterrupt)


def test_a_plain_bug_has_no_signal():
    assert signal_in_chain(_masked(ValueError("a bug"))) is None
    assert signal_in_chain(RuntimeError("alone")) is None


def test_a_cyclic_chain_ends():
    a, b = RuntimeError("a"), RuntimeError("b")
    a.__context__, b.__context__ = b, a
    assert signal_in_chain(a) is None
