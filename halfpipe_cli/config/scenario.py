"""Scenarios: one TOML schema for every verb, presets shipped with the package.

A scenario has the sections ``[meta]``, ``[ramp]``, ``[rider]``, ``[pumping]``,
``[model]``, ``[variational]``, ``[solver]``, ``[run]`` (``halfpipe run``), ``[outputs]``
and ``[sweep]``. :data:`SCHEMA` declares
every key with its type and range; files are validated key by key (unknown keys are
errors, with a "did you mean"), and command-line flags override the file.

Presets live in ``halfpipe_cli/config/presets/NAME.toml``; ``default`` is used when neither
``--preset`` nor ``--scenario`` is given.
"""

from __future__ import annotations

import difflib
import functools
import math
import os
import tomllib
from collections.abc import Mapping
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any

import halfpipe_cli.defaults as defaults
from halfpipe_cli.errors import InputError

DEFAULT_PRESET = defaults.PRESET


@dataclass(frozen=True)
class Field:
    """Type and range of one scenario key.

    ``kind`` is one of ``number``, ``positive``, ``nonnegative``, ``fraction`` (in (0, 1)),
    ``integer``, ``boolean``, ``text``, ``choice``, ``point`` (two numbers),
    ``numbers`` (a list of ``length`` numbers; any length if 0), ``expression``.
    """

    kind: str
    doc: str = ""
    choices: tuple[str, ...] = ()
    length: int = 0
    bounds: tuple[int, int] | None = None  # integers: the inclusive range
    #: ``interval``: [low, high] of the number, the high end excluded if ``open_high``.
    limits: tuple[float, float] = (0.0, 0.0)
    open_high: bool = False

    def describe(self) -> str:
        names = {
            "number": "a finite number",
            "positive": "a finite number > 0",
            "nonnegative": "a finite number >= 0",
            "fraction": "a number strictly between 0 and 1",
            "integer": ("a whole number" if self.bounds is None
                        else f"a whole number from {self.bounds[0]} to {self.bounds[1]}"),
            "boolean": "true or false",
            "text": "a string",
            "choice": "one of " + ", ".join(repr(c) for c in self.choices),
            "point": "a pair of finite numbers [x, y]",
            "numbers": f"a list of {self.length or 'any number of'} finite numbers",
            "expression": "a formula as a string",
            "interval": (f"a number from {self.limits[0]:g} to {self.limits[1]:g}"
                         + (" (excluded)" if self.open_high else "")),
            "table": "a table of NAME = value",
        }
        text = names[self.kind]
        return f"{text} ({self.doc})" if self.doc else text


def _n(doc: str = "") -> Field:
    return Field("number", doc)


def _p(doc: str = "") -> Field:
    return Field("positive", doc)


def _nn(doc: str = "") -> Field:
    return Field("nonnegative", doc)


def _c(*choices: str) -> Field:
    return Field("choice", choices=choices)


SCHEMA: dict[str, dict[str, Field]] = {
    "meta": {"name": Field("text"), "description": Field("text"), "notes": Field("text")},
    "ramp": {
        "kind": _c("quarter-pipe", "superpipe", "curve", "csv"),
        "radius": _p("transition radius, m"),
        "flat": _nn("flat bottom before the transition, m"),
        "vert": _nn("vertical extension above the transition, m"),
        "blend": _nn("curvature blend length at each junction, m"),
        "x": Field("expression", "x(u) of a parametric curve, m"),
        "y": Field("expression", "y(u) of a parametric curve, m"),
        "u_range": Field("numbers", "[u_start, u_end] of the curve", length=2),
        "path": Field("text", "CSV file of surveyed (x, y) points"),
        "smoothing": _nn("smoothing factor of the CSV spline"),
        "units": Field("choice", "length unit of the CSV survey (default m, or its header's)",
                       choices=("m", "cm", "mm")),
        "ramp_name": Field("text", "the ramp to read from a CSV file of several (its ramp "
                           "column)"),
        "width": _p("maximum horizontal extent, m"),
    },
    "rider": {"mass": _p("kg"), "v0": _p("CoM speed at the start, m/s"),
              "h_range": Field("numbers", "[min, max] CoM height a rider can take, m; "
                               "outside it a ride gets a warning", length=2),
              "max_load_warning": _p("normal load a rider can hold, g; above it a ride "
                                     "gets a warning"),
              "axial_speed": _n("speed along the pipe at the start, m/s"),
              "drag_area": _nn("drag area C_dA of the rider, m^2")},
    "pumping": {
        "strategy": _c("none", "paper", "stand-up", "expression"),
        "h": Field("expression", "CoM height h(y, s), m"),
        "h_const": _p("constant CoM height, m"),
        "offset": _n("m"),
        "amplitude": _n("m"),
        "steepness": _p("1/m"),
        "y_mid": _n("m"),
        "h1": _p("CoM height before the stand-up, m"),
        "h2": _p("CoM height after the stand-up, m"),
        "y1": _n("feet height where the stand-up starts, m"),
        "y2": _n("feet height where the stand-up ends, m"),
        "h_min": _p("m"),
        "h_max": _p("m"),
        "rate_limit": _p("max |dh/ds|"),
    },
    "model": {
        "name": _c("exact", "paper", "both"),
        "g": _p("m/s^2"),
        "origin": Field("point", "torque origin O of the paper model, m"),
        "curvature": _c("approx", "exact"),
        "gravity": _c("full", "tangential"),
        "contact": Field("choice", "unilateral: leaving the ramp ends the ride; bilateral: "
                         "the ramp may pull", choices=("unilateral", "bilateral")),
        "friction": Field("interval", "Coulomb friction coefficient of board on snow",
                          limits=(0.0, 1.0)),
        "air_density": _p("kg/m^3 (1.0: about 2,000 m altitude)"),
        "incline": Field("interval", "the pipe's fall below the horizontal, degrees",
                         limits=(0.0, 90.0), open_high=True),
    },
    "variational": {
        "method": _c("euler-lagrange", "direct", "both"),
        "height": _p("lip height H of the feet path, m"),
        "integrand": _c("taylor", "full"),
        "end_time": _p("s"),
        "free_end_time": Field("boolean"),
        "expand_at": Field("numbers", "expansion point x1..x6", length=6),
        "max_load": _p("normal-load limit, g"),
        "seed": Field("integer", bounds=(0, 2**32 - 1)),
        # The direct method (halfpipe_cli.design.direct, docs/optimise.md).
        "radius_margin": _nn("direct: kappa h <= 1 - radius_margin"),
        "starts": Field("integer", "direct: number of starts of the multi-start",
                        bounds=(1, 1000)),
        "max_iterations": Field("integer", "direct: SLSQP iterations per start",
                                bounds=(1, 100_000)),
        "basis": Field("integer", "direct: curvature coefficients (quintic B-splines)",
                       bounds=(6, 40)),
        "refine": Field("integer", "direct: refinements of the basis (a break, then "
                        "intervals doubled)",
                        bounds=(0, 4)),
        "optimise_pumping": Field("boolean", "direct: optimise h(s) within [pumping] "
                                  "h_min, h_max, rate_limit"),
        "pump_degree": Field("integer", "direct: degree of the optimised h(s)",
                             bounds=(1, 12)),
    },
    "solver": {
        "integrator": _c("scipy", "native"),
        "method": _c("RK45", "DOP853", "Radau", "BDF", "LSODA", "RK23"),
        "rtol": Field("fraction"),
        "atol": Field("fraction"),
        "max_step": _p("s"),
        "t_max": _p("s"),
    },
    "run": {
        "flat_width": _nn("the whole flat between the two walls' transitions, m"),
        "length": _p("the run ends this far along the pipe's axis, m"),
        "hits": Field("integer", "the run ends after this many hits", bounds=(1, 1000)),
        "line": Field("choice", "free: the snow exerts the normal force and friction only; "
                      "carve: the board also holds the feet's velocity at line_angle to the "
                      "axis", choices=("free", "carve")),
        "line_angle": Field("interval", "the carved line's angle to the pipe's axis, "
                            "degrees (default: the start's heading)", limits=(0.0, 90.0)),
        "start": Field("choice", "centre: on the flat's centre line heading for the right "
                       "wall, v0 across the pipe; drop-in: at the left wall's lip heading "
                       "down it, v0 down the wall", choices=("centre", "drop-in")),
        "speed_check": Field("boolean", "at each centre line after the first climb's start "
                             "the rider skids back to the speed it had there"),
    },
    "outputs": {"json": Field("text"), "csv": Field("text"), "plot": Field("text")},
    "sweep": {
        "grid": Field("table", "per parameter: \"START:STOP:COUNT\", \"V1,V2\" or a list"),
        "rides": Field("text", "CSV or TOML file of rides"),
        "workers": Field("integer", "processes (default: all cores)", bounds=(1, 1024)),
        "ride_method": Field("choice", "auto (default): by quadrature where a ride "
                             "qualifies; quadrature; time (the native DOP853)",
                             choices=("auto", "quadrature", "time")),
    },
}


def suggest(name: str, candidates, cutoff: float = 0.6) -> str:
    """`` (did you mean 'x'?)`` for the closest of ``candidates``, or ``""``."""
    close = difflib.get_close_matches(name, list(candidates), n=1, cutoff=cutoff)
    return f" (did you mean {close[0]!r}?)" if close else ""


def _is_number(value: Any) -> bool:
    return isinstance(value, int | float) and not isinstance(value, bool)


#: Every number of a scenario is at most this in magnitude (SI units: 1000 km, 1000 t,
#: 100,000 g), and a positive one at least MIN_POSITIVE: far beyond any halfpipe, and far
#: enough from overflow and underflow that energies, squares and products stay finite.
MAX_MAGNITUDE = 1e6
MIN_POSITIVE = 1e-6


class OutOfRangeError(InputError):
    """A well-formed number outside [MIN_POSITIVE, MAX_MAGNITUDE] (its message says so)."""


def _error(where: str, detail: str, parameter: str | None = None,
           kind: type[InputError] = InputError) -> InputError:
    """``kind`` about ``parameter`` (an API parameter) if given, else ``"WHERE: DETAIL"``
    (a scenario key)."""
    if parameter is not None:
        return kind(detail, parameter=parameter)
    return kind(f"{where}: {detail}")


def _out_of_range(where: str, value: float, positive: bool = False,
                  parameter: str | None = None) -> InputError | None:
    if abs(value) > MAX_MAGNITUDE or (positive and value < MIN_POSITIVE):
        bounds = (f"between {MIN_POSITIVE:g} and {MAX_MAGNITUDE:g}" if positive
                  else f"at most {MAX_MAGNITUDE:g} in magnitude")
        return _error(where, f"{value!r} is outside the range halfpipe handles "
                      f"(SI units; a value {bounds})", parameter, OutOfRangeError)
    return None


def parse_numbers(value: Any, count: int, what: str,
                  parameter: str | None = None) -> tuple[float, ...]:
    """``count`` finite numbers in range from ``"X,Y,..."`` or a sequence (parameters
    such as ``origin``, ``u_range``, ``expand_at``); an InputError about ``parameter``
    (else naming ``what``) otherwise."""
    if isinstance(value, str):
        try:
            numbers = [float(p) for p in value.split(",")]
        except ValueError:
            raise _error(what, f"expected {count} comma-separated numbers, got {value!r}",
                         parameter) from None
    else:
        try:
            numbers = [float(v) for v in value]
        except (TypeError, ValueError):
            raise _error(what, f"expected {count} finite numbers, got {value!r}",
                         parameter) from None
    if len(numbers) != count or not all(math.isfinite(v) for v in numbers):
        raise _error(what, f"expected {count} finite numbers, got {value!r}", parameter)
    for number in numbers:
        if error := _out_of_range(what, number, parameter=parameter):
            raise error
    return tuple(numbers)


def validate_value(where: str, spec: Field, value: Any, parameter: str | None = None) -> Any:
    """Check one value against its field; return it normalised (floats, tuples). Errors
    are about ``parameter`` (an API parameter) if given, else name ``where``."""
    def fail() -> InputError:
        return _error(where, f"expected {spec.describe()}, got {value!r} "
                      f"({type(value).__name__})", parameter)

    kind = spec.kind
    if kind == "interval":
        low, high = spec.limits
        if (not _is_number(value) or not math.isfinite(value) or value < low
                or value > high or (spec.open_high and value == high)):
            raise fail()
        return float(value)
    if kind in ("number", "positive", "nonnegative", "fraction"):
        if not _is_number(value) or not math.isfinite(value):
            raise fail()
        value = float(value)
        if ((kind == "positive" and value <= 0) or (kind == "nonnegative" and value < 0)
                or (kind == "fraction" and not 0 < value < 1)):
            raise fail()
        if kind != "fraction" and (error := _out_of_range(where, value, kind == "positive",
                                                          parameter)):
            raise error
        return value
    if kind == "integer":
        if not isinstance(value, int) or isinstance(value, bool):
            raise fail()
        if spec.bounds is not None and not spec.bounds[0] <= value <= spec.bounds[1]:
            raise fail()
        return value
    if kind == "boolean":
        if not isinstance(value, bool):
            raise fail()
        return value
    if kind in ("text", "expression"):
        if not isinstance(value, str):
            raise fail()
        return value
    if kind == "choice":
        if not isinstance(value, str) or value not in spec.choices:
            raise _error(where, f"expected {spec.describe()}, got {value!r}"
                         + (suggest(value, spec.choices) if isinstance(value, str) else ""),
                         parameter)
        return value
    if kind in ("point", "numbers"):
        length = 2 if kind == "point" else spec.length
        if (not isinstance(value, list | tuple) or (length and len(value) != length)
                or not all(_is_number(v) and math.isfinite(v) for v in value)):
            raise fail()
        for v in value:
            if error := _out_of_range(where, float(v), parameter=parameter):
                raise error
        return tuple(float(v) for v in value)
    if kind == "table":
        ok = isinstance(value, Mapping) and all(
            isinstance(k, str) and (isinstance(v, str) or _is_number(v) or (
                isinstance(v, list) and all(_is_number(x) for x in v)))
            for k, v in value.items())
        if not ok:
            raise fail()
        return {k: list(v) if isinstance(v, list) else v for k, v in value.items()}
    raise AssertionError(kind)  # pragma: no cover


def validate(data: Mapping[str, Any], source: str) -> dict[str, dict[str, Any]]:
    """Validate a parsed scenario; return a new nested dict of normalised values."""
    result: dict[str, dict[str, Any]] = {}
    for section, content in data.items():
        if section not in SCHEMA:
            raise InputError(f"{source}: unknown section [{section}]{suggest(section, SCHEMA)}; "
                             f"sections are {', '.join(SCHEMA)}")
        if not isinstance(content, Mapping):
            raise InputError(f"{source}: [{section}] must be a table of keys, got {content!r}")
        fields = SCHEMA[section]
        out: dict[str, Any] = {}
        for key, value in content.items():
            if key not in fields:
                raise InputError(f"{source}: unknown key [{section}].{key}"
                                 f"{suggest(key, fields)}; known keys: {', '.join(fields)}")
            out[key] = validate_value(f"{source}: [{section}].{key}", fields[key], value)
        result[section] = out
    return result


@dataclass(frozen=True)
class Scenario:
    """A validated scenario: ``data[section][key]``, plus where it came from."""

    data: Mapping[str, Mapping[str, Any]]
    source: str = "<defaults>"
    overridden: tuple[str, ...] = field(default=())

    def get(self, section: str, key: str, default: Any = None) -> Any:
        """The value of ``[section].key``, or ``default``."""
        return self.data.get(section, {}).get(key, default)

    def section(self, section: str) -> dict[str, Any]:
        return dict(self.data.get(section, {}))

    def with_overrides(self, overrides: Mapping[str, Mapping[str, Any]], *,
                       replace_sections: tuple[str, ...] = ()) -> Scenario:
        """Return a scenario where the given keys (already validated) replace the file's.

        Sections named in ``replace_sections`` are replaced whole when overridden (for
        example a new pumping strategy drops the old strategy's parameters).
        """
        merged = {s: dict(v) for s, v in self.data.items()}
        names = list(self.overridden)
        for section, values in overrides.items():
            clean = {k: v for k, v in values.items() if v is not None}
            if not clean:
                continue
            if section in replace_sections:
                merged[section] = {}
            merged.setdefault(section, {}).update(clean)
            names += [f"{section}.{k}" for k in clean]
        return Scenario(merged, self.source, tuple(names))

    def to_dict(self) -> dict[str, dict[str, Any]]:
        return {s: {k: list(v) if isinstance(v, tuple) else v for k, v in vals.items()}
                for s, vals in self.data.items()}


def preset_names() -> list[str]:
    """Names of the presets shipped with the package."""
    folder = _presets_folder()
    try:
        stamp = os.stat(folder).st_mtime_ns if isinstance(folder, Path) else None
    except OSError:
        stamp = None
    if stamp is None or _PRESET_NAMES.get("stamp") != stamp:
        names = sorted(p.name[:-5] for p in folder.iterdir() if p.name.endswith(".toml"))
        if stamp is None:
            return names
        _PRESET_NAMES.update(stamp=stamp, names=names)
    return list(_PRESET_NAMES["names"])


#: The preset names with the modification time of their folder (listed again when a
#: preset is added or removed).
_PRESET_NAMES: dict[str, Any] = {}


@functools.cache
def _presets_folder():
    """The presets' folder (a Path for an installed or source tree package)."""
    folder = resources.files("halfpipe_cli.config") / "presets"
    return Path(str(folder)) if Path(str(folder)).is_dir() else folder


def parse_toml(text: str, source: str) -> dict[str, Any]:
    """Parse TOML text (a leading byte-order mark is allowed); errors name ``source``."""
    try:
        return tomllib.loads(text.removeprefix("\ufeff"))
    except tomllib.TOMLDecodeError as exc:
        raise InputError(f"{source}: not valid TOML: {exc}") from None
    except RecursionError:
        raise InputError(f"{source}: not valid TOML: nested too deeply") from None


def load_preset(name: str) -> Scenario:
    """Load the preset ``name``."""
    names = preset_names()
    if name not in names:
        raise InputError(f"unknown preset {name!r}{suggest(name, names)}; presets: "
                         f"{', '.join(names)}")
    return _validated_scenario(_preset_text(name), f"preset {name!r}")


#: Preset texts with their file's (inode, modification time, size): read again when changed.
_PRESET_TEXTS: dict[str, tuple[Any, str]] = {}


def _preset_text(name: str) -> str:
    path = _presets_folder() / f"{name}.toml"
    try:
        about = os.stat(path) if isinstance(path, Path) else None
    except OSError:
        about = None
    signature = None if about is None else (about.st_ino, about.st_mtime_ns, about.st_size)
    found = _PRESET_TEXTS.get(name)
    if signature is not None and found is not None and found[0] == signature:
        return found[1]
    text = path.read_text("utf-8")
    if signature is not None:
        _PRESET_TEXTS[name] = (signature, text)
    return text


def load_file(path: str | Path) -> Scenario:
    """Load and validate a scenario file."""
    path = Path(path)
    source = str(path)
    try:
        raw = path.read_bytes()
    except OSError as exc:
        raise InputError(f"cannot read scenario file {source}: {exc.strerror or exc}") from None
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise InputError(f"{source}: not UTF-8 text (byte {exc.start})") from None
    return _validated_scenario(text, source)


#: Validated scenarios by (text, source): a file or preset read again with the same text
#: is not parsed and validated again. Small: a process rides few distinct scenarios.
_VALIDATED: dict[tuple[str, str], dict[str, dict[str, Any]]] = {}
_VALIDATED_LIMIT = 32


def _validated_scenario(text: str, source: str) -> Scenario:
    """The scenario of TOML ``text`` from ``source`` (parsed and validated once per text;
    each call gets its own copy of the sections)."""
    key = (text, source)
    data = _VALIDATED.get(key)
    if data is None:
        data = validate(parse_toml(text, source), source)
        if len(_VALIDATED) >= _VALIDATED_LIMIT:
            _VALIDATED.clear()
        _VALIDATED[key] = data
    return Scenario({section: dict(values) for section, values in data.items()}, source)


def resolve(preset: str | None = None, scenario_file: str | Path | None = None) -> Scenario:
    """The scenario a verb starts from: a file, a preset, or the default preset."""
    if preset is not None and scenario_file is not None:
        raise InputError("give either preset or scenario, not both",
                         mentions=("preset", "scenario"))
    if scenario_file is not None:
        return load_file(scenario_file)
    return load_preset(preset or DEFAULT_PRESET)
