"""External controllers: a program (``exec:COMMAND``) or a Python object as one vehicle.

The bench talks to an external controller through one small interface, the same for both
kinds::

    ctrl.start(hello)               # once: spawn / handshake
    ctrl.reset({"episode": k, "seed": s})
    a = ctrl.act(observation, {"episode": k, "t": t, "state": {...}})   # every step
    ctrl.end(k, verdicts)
    ctrl.close()                    # once; never raises

Where each part lives (this module re-exports their names, the import path of old):

==================================  ==========================================================
:mod:`scenarios.protocol`           the wire: :data:`PROTOCOL_VERSION`, :func:`make_hello`,
                                    :func:`encode_message` (compact, deterministic JSON lines)
:mod:`scenarios.faults`             the fault model: :class:`Fault`, :data:`FAULT_KINDS`, the
                                    fallback action, per-episode fault and clip bookkeeping
:mod:`scenarios.exec_controller`    :class:`ExecController`: ``exec:COMMAND``, a child process
                                    behind timeouts, bounded reads and process-group kills
:mod:`scenarios.pipe_io`            the bytes on its pipes: lines before a deadline, the line
                                    limit, the stderr tail (:data:`STDERR_TAIL_BYTES`)
:mod:`scenarios.python_controller`  :class:`PythonController` and :func:`load_python_spec`:
                                    ``file.py:NAME`` / ``package.module:NAME`` in process
:mod:`scenarios.controller_spec`    the one spec parser (``exec:``, ``builtin:``, ``file.py:NAME``,
                                    ``module:NAME``; ``checkpoint:`` and ``mix:`` from agents)
==================================  ==========================================================

No torch here.
"""

from __future__ import annotations

from typing import Any

from .controller_spec import ControllerSpecError, make_controller
from .exec_controller import CLOSE_GRACE_S, ExecController
from .faults import FAULT_KINDS, MAX_CLIP_EVENTS, Fault, FaultRecorder, _Recorder, _short, fallback_action
from .pipe_io import EXIT_POLL_S, STDERR_TAIL_BYTES
from .protocol import PROTOCOL_VERSION, _jsonable, encode_message, make_hello
from .python_controller import PythonController, _exc_text, load_python_spec

__all__ = [
    "CLOSE_GRACE_S",
    "EXIT_POLL_S",
    "FAULT_KINDS",
    "MAX_CLIP_EVENTS",
    "PROTOCOL_VERSION",
    "STDERR_TAIL_BYTES",
    "ControllerSpecError",
    "ExecController",
    "Fault",
    "FaultRecorder",
    "PythonController",
    "controller_from_spec",
    "encode_message",
    "fallback_action",
    "load_python_spec",
    "make_hello",
]

_PRIVATE = (_Recorder, _short, _jsonable, _exc_text)  # old private names, still importable from here


def controller_from_spec(spec: str, scenario: str | None = None, role: str | None = None,
                         **exec_options: Any) -> ExecController | PythonController:
    """A controller under test from any spec (:func:`scenarios.controller_spec.make_controller`);
    ``exec_options`` go to :class:`ExecController`. ``builtin:`` and ``checkpoint:`` need the
    ``scenario`` and ``role``."""
    return make_controller(spec, scenario, role, **exec_options)
