"""Charts evaluated on worlds and traces: letters, footprint geometry, recorded checks, explanations.

:mod:`~tsc_core.evaluation.letters` (the views of several charts over one state buffer, batched)
and its ``B = 1`` twin :mod:`~tsc_core.evaluation.letters_one`;
:mod:`~tsc_core.evaluation.geometry` (vectorised footprint margins) and its scalar twin
:mod:`~tsc_core.evaluation.scalar_geometry`; :mod:`~tsc_core.evaluation.recorded` (offline checks
from what an online run computed); :mod:`~tsc_core.evaluation.explain` and
:mod:`~tsc_core.evaluation.explain_records` (why a chart was violated); and
:mod:`~tsc_core.evaluation.rewards` (staged rewards derived from charts).
"""
