"""In-process Python controllers: an object, class or function loaded from ``file.py:NAME`` or
``package.module:NAME``, run under the same fault model as an ``exec:`` program.

:class:`PythonController` wraps the object (:mod:`scenarios.faults` records what it does wrong);
:func:`load_python_spec` imports it. Standard library and numpy only (no torch).
"""

from __future__ import annotations

import importlib
import importlib.util
import os
import sys
import traceback
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

import numpy as np

from .controllers import ControllerSpecError
from .faults import FaultRecorder
from .protocol import PROTOCOL_VERSION

__all__ = ["PythonController", "load_python_spec"]


class PythonController(FaultRecorder):
    """An in-process controller: an object with ``act(observation, info)`` or a callable.

    Optional methods on the object: ``start(hello)``, ``reset(info)``, ``end(episode,
    verdicts)``, ``close()``. Any ``BaseException`` in any of them (``SystemExit``,
    ``GeneratorExit``, ...; ``KeyboardInterrupt`` aside, which is the user's Ctrl-C and ends the
    run) is an ``exception`` fault (``start_failed`` when creating the object); a bad
    action is recorded as for :class:`ExecController` and the fallback action is used for the
    rest of the episode. With a ``factory`` (a class loaded by :func:`load_python_spec`), a
    faulted controller is re-created at the next reset (the in-process "restart").

    In-process code is trusted: it cannot be interrupted, so there is no step timeout. Run
    untrusted code as ``exec:python file.py`` instead.
    """

    def __init__(
        self, target: Any = None, *, factory: Callable[[], Any] | None = None, name: str = "",
        broken: str | None = None,
    ) -> None:
        super().__init__()
        if target is None and factory is None and broken is None:
            raise ValueError("PythonController needs a target or a factory")
        self.broken = broken
        """Why the controller cannot be made at all (its module failed to import): every
        episode then has a ``start_failed`` fault with this message."""
        self.factory = factory
        self.name = name or repr(target if target is not None else factory)
        self.target = target
        self._hello: dict[str, Any] | None = None
        self._need_restart = False

    def _make(self, t: float) -> bool:
        if self.broken is not None:
            self._record(t, "start_failed", self.broken)
            return False
        if self.factory is None:
            return True
        try:
            self.target = self.factory()
            return True
        except KeyboardInterrupt:
            raise
        except BaseException as exc:  # noqa: BLE001 - anything user code raises is a fault
            self.target = None
            self._record(t, "start_failed", f"{self.name}: {_exc_text(exc)}")
            return False

    def _call(self, method: str, *args: Any, t: float = 0.0, required: bool = False) -> tuple[bool, Any]:
        fn = getattr(self.target, method, None)
        if fn is None:
            if required and callable(self.target):
                fn = self.target
            else:
                return True, None
        try:
            return True, fn(*args)
        except KeyboardInterrupt:
            raise
        except BaseException as exc:  # noqa: BLE001 - anything user code raises is a fault
            self._record(t, "exception", f"{self.name}.{method}: {_exc_text(exc)}")
            self._need_restart = True
            return False, None

    def start(self, hello: Mapping[str, Any]) -> bool:
        msg = {"type": "hello", "protocol": PROTOCOL_VERSION, **hello}
        self._hello = msg
        self._set_bounds(msg)
        if self.target is None and not self._make(0.0):
            return False
        ok, _ = self._call("start", msg)
        return ok

    def reset(self, info: Mapping[str, Any]) -> None:
        restart = self._need_restart or self.faulted or self.target is None
        self._begin_episode(info)
        if self.target is None and not self.faulted and (self.broken is not None or self.factory is not None):
            if not self._make(0.0):  # a failed import or constructor: a fault of this episode
                return
            if self._hello is not None and not self._call("start", self._hello)[0]:
                return
            restart = False
        self._need_restart = False
        if self.faulted:
            return
        if restart and self.factory is not None:
            if not self._make(0.0):
                return
            if self._hello is not None and not self._call("start", self._hello)[0]:
                return
        self._call("reset", dict(info))

    def act(self, observation: Any, info: Mapping[str, Any]) -> np.ndarray:
        t = float(info.get("t", 0.0))
        if self.faulted or not self._in_episode or self.target is None:
            return self.fallback
        ok, raw = self._call("act", observation, info, t=t, required=True)
        if not ok:
            return self.fallback
        try:  # the returned object is user code too (a __iter__, a get() that raises ...)
            if isinstance(raw, Mapping):
                raw = raw.get("action")
            action = self._check_action(raw, t)
        except KeyboardInterrupt:
            raise
        except BaseException as exc:  # noqa: BLE001 - anything user code raises is a fault
            self._record(t, "malformed", f"{self.name}.act returned an unusable action: {_exc_text(exc)}")
            action = None
        if action is None:
            self._need_restart = True
            return self.fallback
        return action

    def end(self, episode: int, verdicts: Mapping[str, Any]) -> None:
        if self._in_episode and not self.faulted:
            self._call("end", episode, verdicts)
        self._in_episode = False

    def close(self) -> None:
        """Call the object's ``close()`` if it has one; never raises."""
        self._in_episode = False
        fn = getattr(self.target, "close", None)
        if fn is not None:
            try:
                fn()
            except KeyboardInterrupt:
                raise
            except BaseException:  # noqa: BLE001, S110 - close never raises
                pass


def _exc_text(exc: BaseException) -> str:
    frames = traceback.extract_tb(exc.__traceback__)
    where = f" (at {frames[-1].filename}:{frames[-1].lineno})" if frames else ""
    if isinstance(exc, SyntaxError):  # its text names the file and line; the frames are the importer's
        where = f" (at {exc.filename}:{exc.lineno})" if exc.filename else ""
    return f"{type(exc).__name__}: {exc}{where}"


class _SigintWatch:
    """Tells a user's Ctrl-C from a ``KeyboardInterrupt`` that imported code raises itself.

    While active (in the main thread), a SIGINT sets :attr:`seen` and then does what the old
    handler did. :meth:`reraise_signal` re-raises ``exc`` when it is the user's signal (a SIGINT
    seen here, or SIGTERM / SIGHUP as :class:`tsc_core.io.exitstatus.Interrupted`)."""

    def __init__(self) -> None:
        self.seen = False
        self._old: Any = None

    def __enter__(self) -> _SigintWatch:
        import signal
        import threading

        if threading.current_thread() is threading.main_thread():
            old = signal.getsignal(signal.SIGINT)

            def handler(signum: int, frame: Any) -> None:
                self.seen = True
                if callable(old):
                    old(signum, frame)
                elif old != signal.SIG_IGN:
                    raise KeyboardInterrupt

            if old is None:  # installed from outside Python: nothing to put back, so leave it alone
                return self
            self._old = old
            signal.signal(signal.SIGINT, handler)
        return self

    def __exit__(self, *exc: Any) -> None:
        if self._old is not None:
            import signal

            signal.signal(signal.SIGINT, self._old)
            self._old = None

    def reraise_signal(self, exc: BaseException) -> None:
        from tsc_core.io.exitstatus import Interrupted

        if isinstance(exc, Interrupted) or (isinstance(exc, KeyboardInterrupt) and self.seen):
            raise exc


def load_python_spec(spec: str) -> PythonController:
    """Load ``path/to/file.py:NAME`` or ``package.module:NAME`` as a :class:`PythonController`.

    ``NAME`` may be a class (instantiated with no arguments, and re-instantiated to restart
    after a fault), an object with ``act(observation, info)``, or a plain function
    ``f(observation, info) -> action``. Raises :class:`ControllerSpecError` naming the spec
    when the file, module or attribute cannot be found (a usage error).

    Importing the module runs the controller's code. What that raises (any ``BaseException``:
    ``SystemExit``, a ``SyntaxError``, a ``KeyboardInterrupt`` the module raises itself) makes
    the controller returned :attr:`~PythonController.broken`: :func:`scenarios.controller_spec.make_controller`
    refuses it as a usage error naming the spec (exit 2 before any episode, docs/exit-status.md);
    used directly, it records a ``start_failed`` fault in every episode. A real Ctrl-C (a SIGINT
    that arrives during the import) and SIGTERM / SIGHUP still end the run. A class whose
    constructor raises is a ``start_failed`` fault of the episodes (the run goes on, exit 3).
    """
    source, sep, name = spec.rpartition(":")
    if not sep or not source or not name:
        raise ControllerSpecError(f"controller spec {spec!r}: expected path/to/file.py:NAME or package.module:NAME")
    if source.endswith(".py") or "/" in source or os.sep in source:
        path = Path(source)
        if not path.is_file():
            raise ControllerSpecError(f"controller spec {spec!r}: no such file {str(path)!r}")
        mod_name = f"_tscbench_controller_{abs(hash(str(path.resolve())))}"
        file_spec = importlib.util.spec_from_file_location(mod_name, path)
        if file_spec is None or file_spec.loader is None:
            raise ControllerSpecError(f"controller spec {spec!r}: cannot import {str(path)!r}")
        module = importlib.util.module_from_spec(file_spec)
        sys.modules[mod_name] = module
        watch = _SigintWatch()
        try:
            with watch:
                file_spec.loader.exec_module(module)
        except BaseException as exc:  # noqa: BLE001 - the controller's own code failed
            sys.modules.pop(mod_name, None)
            watch.reraise_signal(exc)
            return PythonController(name=spec, broken=f"{spec}: importing {str(path)!r} failed: {_exc_text(exc)}")
    else:
        watch = _SigintWatch()
        try:
            with watch:
                module = importlib.import_module(source)
        except ImportError as exc:
            if exc.name is not None and (source == exc.name or source.startswith(exc.name + ".")):
                raise ControllerSpecError(f"controller spec {spec!r}: cannot import module {source!r}: {exc}") from exc
            return PythonController(name=spec, broken=f"{spec}: importing {source!r} failed: {_exc_text(exc)}")
        except BaseException as exc:  # noqa: BLE001 - the controller's own code failed
            watch.reraise_signal(exc)
            return PythonController(name=spec, broken=f"{spec}: importing {source!r} failed: {_exc_text(exc)}")
    try:
        obj = getattr(module, name)
    except AttributeError:
        raise ControllerSpecError(f"controller spec {spec!r}: {source!r} has no attribute {name!r}") from None
    if isinstance(obj, type):
        try:
            instance = obj()
        except KeyboardInterrupt:
            raise
        except BaseException:  # noqa: BLE001 - recorded as start_failed when the bench starts it
            instance = None
        return PythonController(instance, factory=obj, name=spec)
    if not (callable(obj) or callable(getattr(obj, "act", None))):
        raise ControllerSpecError(f"controller spec {spec!r}: {name!r} is neither callable nor has act(observation, info)")
    return PythonController(obj, name=spec)
