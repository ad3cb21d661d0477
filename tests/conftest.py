"""Suite-wide set-up: torch and its BLAS run one thread in the test process and in every
subprocess the tests start (the environment is inherited).

The tests' networks are tiny (32-256 units, batches of 4-256): a second intra-op thread only adds
synchronisation, and on a busy machine its spin-waiting cost the two cloning tests of
tests/test_agents.py 77 CPU-s instead of 13 (training sets one thread itself: agents/sac.py). The
variables must be set before torch is imported, so this file does it at import time."""

from __future__ import annotations

import os
import sys

for _var in ("OMP_NUM_THREADS", "MKL_NUM_THREADS", "OPENBLAS_NUM_THREADS"):
    os.environ.setdefault(_var, "1")
if "torch" in sys.modules:  # imported by a plugin before this file: set it directly
    sys.modules["torch"].set_num_threads(1)
