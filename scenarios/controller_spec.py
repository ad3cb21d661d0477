"""Controller specs: the one parser for every ``--controller``, ``--driver``, ``--eval-driver`` and
``--guide`` text, with a registry of its forms.

A spec says who drives one role of a scenario. The forms (:func:`forms`; ``PREFIX:`` first):

=========================  ==========  ===================================================================
form                       from        what drives the role
=========================  ==========  ===================================================================
``exec:COMMAND``           scenarios   a program speaking ``docs/protocol.md`` on stdin/stdout (split like
                                       a shell, never run by one); a controller under test only
``builtin:NAME``, ``NAME`` scenarios   a scripted driver the scenario declares for the role
                                       (``Scenario.drivers``; a spec without ``:`` is one), else a
                                       degenerate one every role has (:mod:`scenarios.degenerate`)
``path/to/file.py:NAME``   scenarios   a Python object with ``act(observation, info)``, a class (made with no
                                       arguments) or a function, from a file; as a batched driver an object
                                       or class with ``act_batch(world, role)``
``package.module:NAME``    scenarios   the same from an importable module
``python:SOURCE:NAME``     scenarios   either of the two above, the ``python:`` prefix spelled out
``checkpoint:PATH``        agents      a trained policy: its folder (``policy.pt`` + ``meta.json``) or its
                                       ``policy.pt``
``mix:S1+S2+...[@SA,SS]``  agents      per world one of the drivers ``S1``, ``S2``, ... picked at each reset
                                       (equal odds; repeat one for more weight), plus Gaussian noise of
                                       standard deviation ``SA`` [m/s^2] and ``SS`` [rad] on its action; a
                                       batched driver only
=========================  ==========  ===================================================================

A text is parsed once (:func:`parse_spec`: a frozen :class:`ControllerSpec`, its syntax checked,
nothing loaded) and then made into what its use needs:

- :func:`make_controller`: a **controller under test** for the bench (``tscbench run``, ``demo``,
  ``stress``): ``start/reset/act/end/close`` with fault bookkeeping, an
  :class:`~scenarios.exec_controller.ExecController` or a
  :class:`~scenarios.python_controller.PythonController`;
- :func:`make_driver`: a **batched driver** (``act_batch(world, role) -> (B, 2)``, see
  :mod:`scenarios.drivers`) for a role the core drives: training partners and guides
  (``tscbench train --driver/--eval-driver/--guide``), ``tscbench eval --driver``,
  ``scripts/render_episode.py --driver``.

Every problem is a :class:`ControllerSpecError` (a ``ValueError``; the commands exit 2) whose
message starts with ``controller spec 'TEXT':`` and says what is wrong.

Registration
------------
A form is a :class:`SpecForm` (its prefix, syntax, summary, a syntax check and the two makers).
:func:`register_form` adds one in this process. The ``checkpoint:`` and ``mix:`` forms need the
agents layer, which this layer never imports: :mod:`agents.controller_specs` registers them when
imported, and declares them in the entry-point group ``tscbench.controllers`` (name: the prefix,
value: the :class:`SpecForm`), which :func:`parse_spec` reads lazily for a prefix it does not know.
Another package adds its own prefix the same way.

Standard library only at import (the makers import what they build).
"""

from __future__ import annotations

import math
import re
import shlex
from collections.abc import Callable
from dataclasses import dataclass
from importlib import metadata
from typing import Any

from .controllers import ControllerSpecError

__all__ = [
    "ENTRY_POINT_GROUP",
    "ControllerSpec",
    "ControllerSpecError",
    "SpecForm",
    "forms",
    "make_controller",
    "make_driver",
    "parse_role_spec",
    "parse_spec",
    "register_form",
    "split_mix",
    "strip_spec",
]

ENTRY_POINT_GROUP = "tscbench.controllers"
_PREFIX = re.compile(r"^[a-z][a-z0-9_]*$")
_NAME = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*$")


@dataclass(frozen=True)
class ControllerSpec:
    """A parsed spec: ``form`` is the prefix of its :class:`SpecForm`, ``body`` what follows it
    (for a bare ``NAME``: ``builtin`` and ``NAME``; for ``file.py:NAME``: ``python`` and the whole
    text), ``text`` the spec as given."""

    text: str
    form: str
    body: str

    def __str__(self) -> str:
        return self.text

    def error(self, what: str) -> ControllerSpecError:
        return ControllerSpecError(f"controller spec {self.text!r}: {what}")


Maker = Callable[..., Any]


@dataclass(frozen=True)
class SpecForm:
    """One registered form.

    ``check(spec)`` raises :class:`ControllerSpecError` for a malformed body (cheap: loads
    nothing); ``controller(spec, scenario, role, **exec_options)`` makes a controller under test,
    ``driver(spec, scenario, role)`` a batched driver; a form without one of them cannot be used
    that way (the error says so, with ``why_not_controller`` / ``why_not_driver``).
    """

    prefix: str
    syntax: str
    summary: str
    check: Callable[[ControllerSpec], None] | None = None
    controller: Maker | None = None
    driver: Maker | None = None
    why_not_controller: str = ""
    why_not_driver: str = ""

    def __post_init__(self) -> None:
        if not _PREFIX.match(self.prefix):
            raise ValueError(f"spec form prefix {self.prefix!r}: expected lower-case letters, digits and _")


_FORMS: dict[str, SpecForm] = {}


def register_form(form: SpecForm) -> SpecForm:
    """Add a form (the same object again is a no-op; another form under a taken prefix is an error)."""
    if not isinstance(form, SpecForm):
        raise TypeError(f"register_form needs a SpecForm, got {form!r}")
    old = _FORMS.get(form.prefix)
    if old is not None and old is not form and old != form:
        raise ValueError(f"controller spec prefix {form.prefix!r} is already registered ({old.syntax})")
    _FORMS[form.prefix] = form
    return form


def _entry_points() -> dict[str, metadata.EntryPoint]:
    try:
        return {ep.name: ep for ep in metadata.entry_points(group=ENTRY_POINT_GROUP)}
    except Exception:  # noqa: BLE001 - broken metadata: no plugins
        return {}


def _load_entry_point(prefix: str) -> SpecForm | None:
    ep = _entry_points().get(prefix)
    if ep is None:
        return None
    try:
        form = ep.load()
    except Exception as exc:  # noqa: BLE001 - a plugin that fails to load is a usage error naming it
        raise ControllerSpecError(f"controller spec form {prefix!r} failed to load: entry point {ep.name} = "
                                  f"{ep.value!r} (group {ENTRY_POINT_GROUP}): {type(exc).__name__}: {exc}") from None
    if not isinstance(form, SpecForm) or form.prefix != prefix:
        raise ControllerSpecError(f"controller spec form {prefix!r}: entry point {ep.value!r} is not a SpecForm"
                                  f" with prefix {prefix!r}")
    return register_form(form)


def forms() -> dict[str, SpecForm]:
    """Every form: the registered ones and the installed entry points (loaded now)."""
    for name in _entry_points():
        if name not in _FORMS:
            try:
                _load_entry_point(name)
            except ControllerSpecError:
                pass  # reported when a spec uses it
    return dict(_FORMS)


def _form(prefix: str) -> SpecForm | None:
    return _FORMS.get(prefix) or (_load_entry_point(prefix) if _PREFIX.match(prefix) else None)


def parse_spec(text: str, use: str | None = None) -> ControllerSpec:
    """Parse and check a spec's syntax (nothing is imported, spawned or read); ``use``
    (``"controller"`` or ``"driver"``) also checks that the form can be made into that."""
    spec = _parse(text)
    form = _FORMS[spec.form]
    if use == "controller" and form.controller is None:
        raise spec.error(form.why_not_controller or f"{form.syntax} cannot be a controller under test")
    if use == "driver" and form.driver is None:
        raise spec.error(form.why_not_driver or f"{form.syntax} cannot be a batched driver")
    if use not in (None, "controller", "driver"):
        raise ValueError(f"parse_spec: use must be None, 'controller' or 'driver', not {use!r}")
    return spec


def _parse(text: str) -> ControllerSpec:
    if not isinstance(text, str):
        raise ControllerSpecError(f"controller spec {text!r}: expected a string")
    if not text.strip():
        raise ControllerSpecError(f"controller spec {text!r}: empty (expected one of {_syntaxes()})")
    head, sep, rest = text.partition(":")
    form = _form(head) if sep else None
    if form is not None:
        spec = ControllerSpec(text, form.prefix, rest)
    elif sep:
        spec = ControllerSpec(text, "python", text)
    else:
        spec = ControllerSpec(text, "builtin", text)
    form = _FORMS[spec.form]
    if form.check is not None:
        form.check(spec)
    return spec


def _syntaxes() -> str:
    return ", ".join(f.syntax for f in forms().values())


def make_controller(spec: str | ControllerSpec, scenario: str | None, role: str | None, **exec_options: Any) -> Any:
    """A controller under test for ``role`` of ``scenario`` (its id); ``exec_options`` go to
    :class:`~scenarios.exec_controller.ExecController` (``step_timeout``, ``cwd``, ...)."""
    spec = spec if isinstance(spec, ControllerSpec) else parse_spec(spec, "controller")
    form = _FORMS[spec.form]
    if form.controller is None:
        raise spec.error(form.why_not_controller or f"{form.syntax} cannot be a controller under test")
    return form.controller(spec, scenario, role, **exec_options)


def make_driver(spec: str | ControllerSpec, scenario: str, role: str) -> Any:
    """A batched driver (``act_batch(world, role)``) for ``role`` of ``scenario`` (its id)."""
    spec = spec if isinstance(spec, ControllerSpec) else parse_spec(spec, "driver")
    form = _FORMS[spec.form]
    if form.driver is None:
        raise spec.error(form.why_not_driver or f"{form.syntax} cannot be a batched driver")
    return form.driver(spec, scenario, role)


def parse_role_spec(item: str, option: str, roles: tuple[str, ...] | list[str] | None = None) -> tuple[str, ControllerSpec]:
    """``ROLE=SPEC`` (``--driver``, ``--guide``, ...) -> (role, parsed spec); ``roles`` limits ROLE."""
    role, sep, text = item.partition("=")
    if not sep or not role or not text:
        raise ControllerSpecError(f"{option} {item!r}: expected ROLE=SPEC, e.g. b=compliant or b=checkpoint:DIR")
    if roles is not None and role not in roles:
        raise ControllerSpecError(f"{option} {item!r}: no role {role!r} here (roles: {', '.join(roles)})")
    try:
        return role, parse_spec(text)
    except ControllerSpecError as exc:
        raise ControllerSpecError(f"{option} {role}=...: {exc}") from None


# ----------------------------------------------------------------------------- the built-in forms


def _check_exec(spec: ControllerSpec) -> None:
    if not spec.body.strip():
        raise spec.error("exec: needs a command, e.g. exec:python my_controller.py")
    try:
        shlex.split(spec.body)
    except ValueError as exc:
        raise spec.error(f"cannot split the command like a shell: {exc}") from None


def _exec_controller(spec: ControllerSpec, scenario: str | None, role: str | None, **exec_options: Any) -> Any:
    from .exec_controller import ExecController

    try:
        return ExecController(spec.body.strip(), **exec_options)
    except ControllerSpecError as exc:
        raise spec.error(str(exc)) from None


def _check_builtin(spec: ControllerSpec) -> None:
    if not _NAME.match(spec.body):
        hint = " (a Python file or module needs :NAME, e.g. my_controller.py:MyController)" if "." in spec.body else ""
        raise spec.error(f"{spec.body!r} is not a driver name: expected builtin:NAME or a bare NAME such as"
                         f" compliant{hint}; forms: {_syntaxes()}")


def _builtin_driver(spec: ControllerSpec, scenario: str | None, role: str | None) -> Any:
    from .registry import get

    if scenario is None or role is None:
        raise spec.error("a scripted driver needs a scenario and a role")
    try:
        known = get(scenario).drivers.get(role, {})
    except KeyError as exc:
        raise spec.error(str(exc)) from None
    if spec.body not in known:
        from .degenerate import GENERIC  # the degenerate behaviours every role has (stand, crawl, ...)

        if spec.body in GENERIC:
            return GENERIC[spec.body]
        raise spec.error(f"no builtin driver {spec.body!r} for {scenario} role {role!r} (known: {', '.join(known)};"
                         f" degenerate, for every role: {', '.join(GENERIC)});"
                         f" a spec without a prefix is a driver name; other forms: {_syntaxes()}")
    return known[spec.body]


def _builtin_controller(spec: ControllerSpec, scenario: str | None, role: str | None, **_: Any) -> Any:
    from .python_controller import PythonController

    driver = _builtin_driver(spec, scenario, role)
    if not callable(getattr(driver, "as_controller", None)):
        raise spec.error(f"the driver {spec.body!r} of {scenario} role {role!r} cannot drive one vehicle step by step"
                         " (it has no as_controller())")
    return PythonController(driver.as_controller(), name=spec.text)


def _split_python(spec: ControllerSpec) -> tuple[str, str]:
    source, sep, name = spec.body.rpartition(":")
    return (source, name) if sep else ("", spec.body)


def _check_python(spec: ControllerSpec) -> None:
    source, name = _split_python(spec)
    if not source or not name:
        raise spec.error("expected path/to/file.py:NAME or package.module:NAME"
                         f" (or a registered prefix: {', '.join(p + ':' for p in forms())})")
    if not _NAME.match(name):
        raise spec.error(f"{name!r} is not a Python name (expected SOURCE:NAME, NAME a class, object or function)")


def _python_body(spec: ControllerSpec) -> str:
    source, name = _split_python(spec)
    return f"{source}:{name}"


def _python_controller(spec: ControllerSpec, scenario: str | None, role: str | None, **_: Any) -> Any:
    from .python_controller import load_python_spec

    try:
        ctrl = load_python_spec(_python_body(spec))
    except ControllerSpecError as exc:
        raise spec.error(strip_spec(str(exc))) from None
    if ctrl.broken is not None:  # its import raised (sys.exit(), a SyntaxError, ...): bad input, exit 2
        body = _python_body(spec)
        raise spec.error(ctrl.broken[len(body) + 2:] if ctrl.broken.startswith(body + ": ") else ctrl.broken)
    return ctrl


def _python_driver(spec: ControllerSpec, scenario: str | None, role: str | None) -> Any:
    from .python_controller import load_python_spec

    try:
        ctrl = load_python_spec(_python_body(spec))
    except ControllerSpecError as exc:
        raise spec.error(strip_spec(str(exc))) from None
    if ctrl.broken is not None:  # a training partner is trusted code: its failure is the user's to fix
        raise spec.error(ctrl.broken)
    obj = ctrl.target
    if obj is None and ctrl.factory is not None:
        try:
            obj = ctrl.factory()
        except KeyboardInterrupt:
            raise
        except BaseException as exc:  # noqa: BLE001 - report the constructor's failure (sys.exit too) as a usage error
            raise spec.error(f"constructing {ctrl.factory.__name__} failed: {type(exc).__name__}: {exc}") from None
    if not callable(getattr(obj, "act_batch", None)):
        raise spec.error("is not a batched driver (it has no act_batch(world, role) -> (B, 2)); a role the core"
                         " drives needs builtin:NAME, checkpoint:PATH, mix:... or an object with act_batch")
    return obj


def strip_spec(message: str) -> str:
    """``controller spec 'X': what`` -> ``what`` (the outer error names the spec as given)."""
    if message.startswith("controller spec "):
        _, sep, rest = message.partition("': ")
        if sep:
            return rest
    return message


EXEC = register_form(SpecForm(
    "exec", "exec:COMMAND", "a program speaking docs/protocol.md on stdin/stdout",
    check=_check_exec, controller=_exec_controller,
    why_not_driver="exec: drives one vehicle step by step through pipes, so it can only be the controller under"
                   " test (tscbench run --controller); a role the core drives needs builtin:NAME, checkpoint:PATH"
                   " or mix:...",
))
BUILTIN = register_form(SpecForm(
    "builtin", "builtin:NAME", "a scripted driver the scenario declares for the role (also a bare NAME)",
    check=_check_builtin, controller=_builtin_controller, driver=_builtin_driver,
))
PYTHON = register_form(SpecForm(
    "python", "file.py:NAME", "a Python object, class or function (also package.module:NAME, python:SOURCE:NAME)",
    check=_check_python, controller=_python_controller, driver=_python_driver,
))


def _check_mix_noise(spec: ControllerSpec, noise: str) -> tuple[float, float]:
    try:
        sigma = tuple(float(x) for x in noise.split(","))
    except ValueError:
        sigma = ()
    if len(sigma) != 2 or not all(math.isfinite(s) and s >= 0 for s in sigma):
        raise spec.error(f"mix noise {noise!r}: expected @SA,SS, two finite numbers >= 0 (accel [m/s^2], steer [rad])")
    return sigma  # type: ignore[return-value]


def split_mix(spec: ControllerSpec) -> tuple[list[ControllerSpec], tuple[float, float]]:
    """``mix:S1+S2[@SA,SS]`` -> (the parsed parts, the noise); the check and the agents' maker share it."""
    body, at, noise = spec.body.rpartition("@")
    if not at:
        body, noise = spec.body, ""
    texts = body.split("+")
    if not body or any(not t for t in texts):
        raise spec.error("expected mix:SPEC+SPEC[+...][@SA,SS], e.g. mix:compliant+late@0.5,0.02")
    parts = []
    for t in texts:
        try:
            part = parse_spec(t)
        except ControllerSpecError as exc:
            raise spec.error(f"part {t!r}: {strip_spec(str(exc))}") from None
        parts.append(part)
    sigma = _check_mix_noise(spec, noise) if at else (0.0, 0.0)
    return parts, sigma
