"""The one domain exception type of halfpipe, with the exit code each kind maps to.

A :class:`HalfpipeError` carries a plain, complete message meant for the user and, as
data, what went wrong: a :attr:`~HalfpipeError.code`, the :attr:`~HalfpipeError.parameter`
at fault (a keyword of the Python API, e.g. ``"radius"`` or ``"t_max"``) and, for a ride,
the :attr:`~HalfpipeError.place` (t, s, x, y) where it happened. Library code names the
parameter, never a command-line flag; the CLI maps the parameter to its flag. The CLI
prints the message (no traceback unless ``--debug``) and exits with
:attr:`HalfpipeError.exit_code`:

* ``2`` -- :class:`InputError`: a usage or input mistake (bad option, bad expression,
  bad scenario file, invalid parameter range).
* ``1`` -- :class:`SolverError`: a solver or physics outcome that is not a result
  (non-convergence, a singular model, NaN in the state, an integrator failure).
* ``1`` -- :class:`NativeError`: the compiled module could not be built or loaded.

Other parameters a message names (``give v0``, ``use contact='bilateral'``) are its
:attr:`~HalfpipeError.mentions`, and a warning lists its own the same way; :func:`spell`
writes them as flags. Texts that are not errors (warnings in a table, where a value came
from) are read through :func:`as_read` and :func:`called`: API names for a Python caller,
flags inside the CLI, which installs its spelling with :func:`spellings`.
"""

from __future__ import annotations

import re
from collections.abc import Callable, Iterable, Iterator, Mapping
from contextlib import contextmanager
from contextvars import ContextVar
from dataclasses import dataclass
from typing import Any


@dataclass(frozen=True)
class Place:
    """Where on a ride something happened: time (s), feet arc length (m), feet x, y (m)."""

    t: float
    s: float
    x: float
    y: float

    def describe(self) -> str:
        """``at t = …, s = …, feet at (x, y)`` for messages."""
        return (f"at t = {self.t:.6g} s, s = {self.s:.6g} m, feet at "
                f"({self.x:.4g}, {self.y:.4g}) m")

    def to_dict(self) -> dict[str, float]:
        return {"t": self.t, "s": self.s, "x": self.x, "y": self.y}


class Parameter(str):
    """A label that is an API parameter's name (``Parameter("h")``), not free text such
    as a scenario key (``"[pumping].h"``): errors about it carry it as their
    :attr:`~HalfpipeError.parameter`, which the CLI spells as its flag."""

    __slots__ = ()


#: A mention written as a keyword with a value: ``NAME='text'`` or ``NAME=PLACEHOLDER``
#: (capitals: ``height=H``, ``origin=X,Y``); the CLI writes ``FLAG text``.
_KEYWORD = r"=(?:'(?P<quoted>[^']*)'|(?P<placeholder>[A-Z][A-Z0-9_,]*)(?![\w-]))"


def spell(text: str, mentions: Iterable[str], spelled: Mapping[str, str]) -> str:
    """``text`` with each parameter of ``mentions`` written as ``spelled`` says (e.g. as
    its flag). A parameter written in ``text`` as a keyword with a value
    (``contact='bilateral'``, ``height=H``) becomes ``FLAG VALUE`` (``--contact
    bilateral``), and then only those keyword forms are spelled, so that the word may
    appear in the prose too ("the torque origin O; give origin=X,Y"); else each whole
    word ``NAME`` is (``h`` in ``give h`` but not in ``h1``, ``pumping.h``, ``[h]``,
    ``h=0.5`` or ``h = 0.5 m``, which state a value)."""
    for name in sorted(set(mentions), key=len, reverse=True):
        if name not in spelled:
            continue
        new, keyword = spelled[name], rf"(?<![\w.=\[-]){re.escape(name)}{_KEYWORD}"
        if re.search(keyword, text):
            text = re.sub(keyword, lambda m, new=new: f"{new} " + (
                m["quoted"] if m["quoted"] is not None else m["placeholder"]), text)
        else:
            text = re.sub(rf"(?<![\w.=\[-]){re.escape(name)}(?![\w=\]-])(?!\s*=)",
                          lambda _match, new=new: new, text)
    return text


#: How the present reader calls parameters: None (a Python caller: by their API names),
#: or a function from parameters to their spellings (the CLI: their flags).
_SPELLINGS: ContextVar[Callable[[tuple[str, ...]], Mapping[str, str]] | None] = ContextVar(
    "halfpipe_spellings", default=None)


@contextmanager
def spellings(spelled: Callable[[tuple[str, ...]], Mapping[str, str]]) -> Iterator[None]:
    """Within the block, :func:`as_read` and :func:`called` spell parameters by
    ``spelled`` (the CLI installs its flags for the verb it runs)."""
    token = _SPELLINGS.set(spelled)
    try:
        yield
    finally:
        _SPELLINGS.reset(token)


def as_read(text: str, mentions: Iterable[str]) -> str:
    """``text``, which names ``mentions`` by their API names, as its reader calls them:
    unchanged for a Python caller, with flags inside the CLI (see :func:`spellings`)."""
    mentions = tuple(mentions)
    spelled = _SPELLINGS.get()
    return spell(text, mentions, spelled(mentions)) if spelled and mentions else text


def called(parameter: str) -> str:
    """What the reader calls ``parameter``: its API name, or its flag inside the CLI."""
    return as_read(parameter, (parameter,))


class HalfpipeError(Exception):
    """Base class of every error halfpipe reports to its user.

    Parameters
    ----------
    detail
        What is wrong, without the parameter's name (``"expected a finite number > 0,
        got -1"``); the message is ``"PARAMETER: DETAIL"`` when a parameter is given.
    code
        A stable, machine-readable kind (default: the class's :attr:`default_code`).
    parameter
        The parameter at fault, as the Python API names it (``"radius"``, ``"v0"``).
    place
        Where on the ride it happened.
    mentions
        Other parameters the detail names by their API names (``"give either h or pump,
        not both"`` mentions ``("h", "pump")``); the CLI writes their flags instead.
    """

    exit_code: int = 1
    default_code: str = "error"

    def __init__(self, detail: str, *, code: str | None = None,
                 parameter: str | None = None, place: Place | None = None,
                 mentions: tuple[str, ...] = ()) -> None:
        self.detail = detail
        self.mentions = tuple(mentions)
        self.code = code or self.default_code
        self.parameter = parameter
        self.place = place
        self.message = self.named(parameter) if parameter else detail
        super().__init__(self.message)

    def named(self, name: str) -> str:
        """The message with the parameter called ``name`` (e.g. its command-line flag)."""
        return f"{name}: {self.detail}"

    def renamed(self, prefix: str | None, spelled: dict[str, str]) -> str:
        """The message with the parameter at fault called ``prefix`` (None: its API name)
        and each parameter of :attr:`mentions` in the detail spelled as ``spelled`` says
        (see :func:`spell`)."""
        detail = spell(self.detail, self.mentions, spelled)
        prefix = prefix or self.parameter
        return f"{prefix}: {detail}" if prefix else detail

    def to_dict(self) -> dict[str, Any]:
        return {"code": self.code, "parameter": self.parameter, "message": self.message,
                "place": self.place.to_dict() if self.place else None}

    def __str__(self) -> str:  # pragma: no cover - trivial
        return self.message


class InputError(HalfpipeError):
    """A usage or input error: the user can fix it by changing what they passed."""

    exit_code = 2
    default_code = "input"


class SolverError(HalfpipeError):
    """A solver or physics outcome that is not a result (exit code 1)."""

    exit_code = 1
    default_code = "solver"


class NativeError(HalfpipeError):
    """The native (C) module could not be built or loaded (exit code 1)."""

    exit_code = 1
    default_code = "native"


def about(what: str, detail: str, error: type[HalfpipeError] | None = None,
          **details: Any) -> HalfpipeError:
    """The error (default :class:`InputError`) about ``what``: about that parameter if
    ``what`` is a :class:`Parameter` (the CLI then names its flag), else the message
    ``"WHAT: DETAIL"`` (``what`` a file, a scenario key, ...)."""
    error = error or InputError
    if isinstance(what, Parameter):
        return error(detail, parameter=str(what), **details)
    return error(f"{what}: {detail}", **details)
