"""Click parameter types shared by the verbs: finite numbers with a range.

A numeric flag that has a scenario key takes that key's type and range from the schema
(:data:`halfpipe_cli.config.scenario.SCHEMA`), so the flag and the file are checked by one rule
and described in the same words::

    @click.option("--radius", type=scenario_number("ramp", "radius"), help=...)
    @click.option("--rtol", type=scenario_number("solver", "rtol"), help=...)

A flag without a scenario key states its range directly::

    @click.option("--samples", type=FiniteNumber(Field("positive", "points per axis")))

``nan``, ``inf`` and numbers that overflow a double (``1e309``) are refused with a usage
error (exit 2) that quotes what was typed, before any work is done.
"""

from __future__ import annotations

import math
from typing import Any

import click

from halfpipe_cli.config.scenario import SCHEMA, Field, OutOfRangeError, validate_value
from halfpipe_cli.errors import InputError

__all__ = ["FiniteNumber", "parse_number", "scenario_number"]


def parse_number(value: Any, spec: Field, what: str) -> float:
    """``value`` (text or a number) as a float of ``spec``'s kind and range.

    Raises
    ------
    InputError
        ``"<what>: expected <description>, got '<value>'"``, with the reason for values that
        are not finite (``nan``, ``inf``, or a decimal that overflows a double).
    """
    text = value if isinstance(value, str) else repr(value)

    def fail(reason: str = "") -> InputError:
        return InputError(f"{what}: expected {spec.describe()}, got {text!r}{reason}")

    if isinstance(value, bool):
        raise fail()
    try:
        number = float(value.strip() if isinstance(value, str) else value)
    except (TypeError, ValueError, OverflowError):
        raise fail() from None
    if math.isnan(number):
        raise fail(" (not a number)")
    if math.isinf(number):
        typed = text.strip().lower().lstrip("+-")
        raise fail(" (infinite)" if typed.startswith("inf") else " (overflows a double)")
    try:
        return float(validate_value(what, spec, number))
    except OutOfRangeError:
        raise
    except InputError:
        raise fail() from None


class FiniteNumber(click.ParamType):
    """A click type for a finite float of a :class:`~halfpipe_cli.config.scenario.Field` kind
    (``number``, ``positive``, ``nonnegative``, ``fraction`` or ``interval``)."""

    name = "number"
    #: The scenario key ``(section, key)`` the flag sets, if any (see scenario_number).
    scenario_key: tuple[str, str] | None = None

    def __init__(self, spec: Field) -> None:
        if spec.kind not in ("number", "positive", "nonnegative", "fraction", "interval"):
            raise ValueError(f"FiniteNumber needs a numeric field, not {spec.kind!r}")
        self.spec = spec

    def convert(self, value: Any, param: click.Parameter | None,
                ctx: click.Context | None) -> float:
        what = param.get_error_hint(ctx) if param is not None else "value"
        try:
            return parse_number(value, self.spec, what)
        except InputError as error:
            self.fail(error.message.removeprefix(f"{what}: "), param, ctx)

    def get_metavar(self, param: click.Parameter, ctx: click.Context | None = None) -> str:
        if self.spec.kind == "interval":
            low, high = self.spec.limits
            return f"{low:g}<=X{'<' if self.spec.open_high else '<='}{high:g}"
        return {"positive": "X>0", "nonnegative": "X>=0", "fraction": "0<X<1"}.get(
            self.spec.kind, "X")

    def __repr__(self) -> str:
        return f"FiniteNumber({self.spec.kind})"


def scenario_number(section: str, key: str) -> FiniteNumber:
    """The click type of the flag for the numeric scenario key ``[section].key`` (kept as
    ``scenario_key``, for the help's defaults)."""
    number = FiniteNumber(SCHEMA[section][key])
    number.scenario_key = (section, key)
    return number
