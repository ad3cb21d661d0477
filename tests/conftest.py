"""Suite-wide set-up: torch and its BLAS run one thread in the test process and in every
subprocess the tests start (the environment is inherited).

The tests' networks are tiny (32-256 units, batches of 4-256): a second intra-op thread only adds
synchronisation, and on a busy machine its spin-waiting cost the two cloning tests of
tests/test_agents.py 77 CPU-s instead of 13 (training sets one thread itself: agents/sac.py). The
variables must be set before torch is imported, so this file does it at import time."""

from __future__ import annotations

import os
import sys

import pytest

for _var in ("OMP_NUM_THREADS", "MKL_NUM_THREADS", "OPENBLAS_NUM_THREADS"):
    os.environ.setdefault(_var, "1")
if "torch" in sys.modules:  # imported by a plugin before this file: set it directly
    sys.modules["torch"].set_num_threads(1)


class _CurrentStdout:
    """A stream that writes to whatever ``sys.stdout`` is now (see :func:`_torchrl_log_to_current_stdout`)."""

    def write(self, text: str) -> int:
        return sys.stdout.write(text)

    def flush(self) -> None:
        sys.stdout.flush()


@pytest.fixture(autouse=True)
def _torchrl_log_to_current_stdout():
    """torchrl's log handler keeps the ``sys.stdout`` of the moment torchrl is imported: in the
    test that first imports it, pytest's capture of that test, closed afterwards. A later test's
    torchrl log line ("Initialized LazyTensorStorage ...") then failed in the handler and logging
    printed "--- Logging error --- Traceback ..." on stderr, failing a test that checks stderr has no
    traceback (test_hostile_edges.py's SIGTERM-in-train, depending on the order of the tests)."""
    mod = sys.modules.get("torchrl._utils")
    if mod is not None:
        import logging

        for h in logging.getLogger("torchrl").handlers:
            if type(h) is logging.StreamHandler and not isinstance(h.stream, _CurrentStdout):  # not pytest's own
                h.stream = _CurrentStdout()  # not setStream: it flushes the old, closed stream
    yield
