"""One resolver: a preset or scenario file, with flags or keyword overrides, becomes a
validated :class:`RideSpec` -- the ramp, the pumping law, the model with its torque
origin, the rider, the contact and the solver options -- that every verb takes.

::

    spec = resolve_ride(preset="superpipe", blend=1.0, model="paper")
    simulate(spec)               # the verbs take the specification...
    simulate(spec, v0=12.0)      # ...with keyword overrides as a convenience
    derive(spec)                 # the same origin, pumping law, mass and g

Precedence: a keyword (a flag) over the scenario file or preset over
:mod:`halfpipe_cli.defaults`. A ``--pump NAME`` that names the scenario's own strategy
keeps the scenario's parameters of it (``--pump-param`` overrides single ones); another
strategy starts from its defaults. The paper model's torque origin is ``[model].origin``
(or ``--origin``), else the ramp's default origin: the centre of the transition circle
(of its constant-curvature part on a blended ramp).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import halfpipe_cli.defaults as defaults
from halfpipe_cli.config.scenario import SCHEMA, Scenario, parse_numbers, resolve, validate_value
from halfpipe_cli.errors import InputError, Parameter, called

__all__ = ["RideSpec", "SolverOptions", "merge", "paper_model", "resolve_ride",
           "section_origin"]

#: Keyword options of the ramp -> their ``[ramp]`` keys.
RAMP_OPTIONS = {"ramp": "kind", "radius": "radius", "flat": "flat", "vert": "vert",
                "blend": "blend", "x": "x", "y": "y", "u_range": "u_range", "path": "path",
                "smoothing": "smoothing", "units": "units", "ramp_name": "ramp_name"}
MODEL_OPTIONS = ("g", "curvature", "gravity", "contact", "friction", "air_density", "incline")
RIDER_OPTIONS = ("mass", "v0", "axial_speed", "drag_area")
SOLVER_OPTIONS = ("integrator", "method", "rtol", "atol", "max_step", "t_max")
#: ``[pumping]`` keys that bound an optimised law rather than define one: a new law
#: (``--h``, or ``--pump`` naming another strategy) keeps them.
PUMPING_BOUNDS = ("h_min", "h_max", "rate_limit")
#: Keyword options that may be objects instead of scenario values.
OBJECT_OPTIONS = ("ramp", "h", "integrator")


# --- scenario + keyword overrides -> a merged scenario --------------------------------


def _check(section: str, key: str, value: Any, parameter: str) -> Any:
    """``value`` of the API parameter ``parameter`` checked against ``[section].key``."""
    return validate_value(parameter, SCHEMA[section][key], value, parameter)


def pump_parameters(values: Mapping[str, Any] | Sequence[str] | None) -> dict[str, Any]:
    """``{"h1": 0.6}`` or ``["h1=0.6"]`` (``--pump-param``) as a dict of numbers."""
    if values is None:
        return {}
    if isinstance(values, Mapping):
        return {str(k): v for k, v in values.items()}
    out: dict[str, Any] = {}
    for item in values:
        name, sep, text = str(item).partition("=")
        if not sep:
            raise InputError(f"expected NAME=VALUE, got {item!r}", parameter="pump_params")
        try:
            out[name.strip()] = float(text)
        except ValueError:
            raise InputError(f"expected a number, got {text!r}",
                             parameter=name.strip()) from None
    return out


def scenario_strategy(scenario: Scenario) -> str:
    """The pumping strategy a scenario states (``expression`` for a formula ``h``)."""
    section = scenario.section("pumping")
    if "h" in section:
        return "expression"
    return section.get("strategy", defaults.PUMPING)


def _ramp_overrides(options: Mapping[str, Any]) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for option, key in RAMP_OPTIONS.items():
        value = options.get(option)
        if value is None:
            continue
        if key == "u_range":
            value = parse_numbers(value, 2, "u_range", "u_range")
        if key == "path":
            value = str(value)
        out[key] = _check("ramp", key, value, option)
    return out


def _pumping_overrides(base: Scenario, options: Mapping[str, Any]) -> tuple[dict[str, Any],
                                                                            bool]:
    """The ``[pumping]`` keys the options set, and whether they start a new law (drop the
    scenario's parameters of its own)."""
    out: dict[str, Any] = {}
    h, pump = options.get("h"), options.get("pump")
    params = pump_parameters(options.get("pump_params"))
    if h is not None and pump is not None:
        raise InputError("give either h or pump, not both", mentions=("h", "pump"))
    new_law = False
    if h is not None:
        if params:
            raise InputError("applies to pump strategies, not to h", parameter="pump_params",
                             mentions=("pump", "h"))
        out["h"] = _check("pumping", "h", h, "h")
        new_law = True
    if pump is not None:
        out["strategy"] = _check("pumping", "strategy", pump, "pump")
        new_law = pump != scenario_strategy(base)
    for key, value in params.items():
        if key not in SCHEMA["pumping"]:
            from halfpipe_cli.model.pumping import PARAMETERS

            known = sorted({k for p in PARAMETERS.values() for k, _ in p})
            raise InputError(f"unknown parameter {key!r}; known: {', '.join(known)}",
                             parameter="pump_params")
        out[key] = _check("pumping", key, value, key)
    return out, new_law


def _model_overrides(options: Mapping[str, Any]) -> dict[str, Any]:
    out: dict[str, Any] = {}
    if options.get("model") is not None:
        out["name"] = _check("model", "name", options["model"], "model")
    if options.get("origin") is not None:
        out["origin"] = _check("model", "origin",
                               parse_numbers(options["origin"], 2, "origin", "origin"), "origin")
    for option in MODEL_OPTIONS:
        if options.get(option) is not None:
            out[option] = _check("model", option, options[option], option)
    return out


def _without_law(scenario: Scenario) -> Scenario:
    """``scenario`` with only the bounds (:data:`PUMPING_BOUNDS`) left of ``[pumping]``."""
    data = {s: dict(v) for s, v in scenario.data.items()}
    if "pumping" in data:
        data["pumping"] = {k: v for k, v in data["pumping"].items() if k in PUMPING_BOUNDS}
    return Scenario(data, scenario.source, scenario.overridden)


def merge(base: Scenario, options: Mapping[str, Any]) -> Scenario:
    """Apply keyword options (as :func:`resolve_ride` takes them) over a scenario; every
    value is validated, and errors name the flag."""
    ramp = _ramp_overrides(options)
    pumping, new_law = _pumping_overrides(base, options)
    rider = {o: _check("rider", o, options[o], o) for o in RIDER_OPTIONS
             if options.get(o) is not None}
    solver = {o: _check("solver", o, options[o], o) for o in SOLVER_OPTIONS
              if options.get(o) is not None}
    replace = ()
    if "kind" in ramp and ramp["kind"] != base.get("ramp", "kind", "quarter-pipe"):
        replace = ("ramp",)
    if new_law:
        base = _without_law(base)
    return base.with_overrides({"ramp": ramp, "rider": rider, "pumping": pumping,
                                "model": _model_overrides(options), "solver": solver},
                               replace_sections=replace)


#: The API parameters whose names differ from their scenario keys.
_PARAMETER_OF = {("pumping", "strategy"): "pump", ("ramp", "kind"): "ramp"}

#: How a message says to give the paper model's torque origin (the CLI: ``--origin X,Y``).
GIVE_ORIGIN = "origin=X,Y"


def section_origin(scenario: Scenario, section: str) -> str:
    """Where a scenario section's values came from, for messages: its file, the
    parameters that override keys of it (as the reader calls them: the CLI names their
    flags, ``--pump-param h1`` for a strategy's parameter), or both."""
    given = [name.split(".", 1)[1] for name in scenario.overridden
             if name.startswith(section + ".")]
    flags = ", ".join(called(_PARAMETER_OF.get((section, key), key)) for key in given)
    if not given:
        return f"{scenario.source} [{section}]"
    if not scenario.section(section).keys() - set(given):
        return flags
    return f"{scenario.source} [{section}], with {flags}"


# --- the parts of a specification -----------------------------------------------------


def pumping_of(scenario: Scenario, given: Any = None):
    """The pumping law: ``given`` if it is a :class:`~halfpipe_cli.model.pumping.Pumping`, else
    the scenario's (a formula set by ``--h`` is named so in messages)."""
    from halfpipe_cli.model.pumping import Pumping

    if isinstance(given, Pumping):
        return given
    section = scenario.section("pumping")
    if "pumping.h" in scenario.overridden:
        return Pumping.from_expression(section["h"], Parameter("h"))
    if not section:
        return Pumping.named(defaults.PUMPING)
    return Pumping.from_scenario(section, scenario.source)


def ramp_of(scenario: Scenario, given: Any = None):
    """The ramp: ``given`` if it is a :class:`~halfpipe_cli.model.ramps.Ramp`, else the
    scenario's ``[ramp]``."""
    from halfpipe_cli.model.ramps import Ramp, ramp_from_section

    if isinstance(given, Ramp):
        return given
    return ramp_from_section(scenario.section("ramp"), f"{scenario.source}: [ramp]",
                             scenario.overridden)


def paper_model(ramp: Any, origin: Sequence[float] | None = None,
                curvature: str = defaults.CURVATURE, gravity: str = defaults.GRAVITY,
                how: str = GIVE_ORIGIN):
    """The paper model about ``origin``, else about the ramp's default origin (the
    transition circle's centre); ``how`` says in the error how to give one."""
    from halfpipe_cli.forward.ride import Curvature, Gravity, PaperModel

    if origin is None:
        origin = ramp.default_origin() if ramp is not None else None
    if origin is None:
        raise InputError(f"the paper model needs a torque origin: give {how} (the ramp has "
                         "no transition circle to take its centre from)",
                         mentions=("origin",) if how == GIVE_ORIGIN else ())
    return PaperModel(tuple(origin), Curvature(curvature), Gravity(gravity))


@dataclass(frozen=True)
class SolverOptions:
    """How a ride is integrated: the integrator, scipy's method, tolerances, the largest
    step (s) and the time limit (s); ``given``: an integrator object passed in."""

    integrator: str = defaults.INTEGRATOR
    method: str = defaults.METHOD
    rtol: float = defaults.RTOL
    atol: float = defaults.ATOL
    max_step: float = defaults.MAX_STEP
    t_max: float = defaults.T_MAX
    given: Any = field(default=None, compare=False, repr=False)
    #: Whether the integrator was named (a flag, the scenario or an object); if not, a
    #: ramp of more segments than the native integrator takes is ridden by scipy.
    stated: bool = field(default=False, compare=False, repr=False)

    @classmethod
    def from_scenario(cls, scenario: Scenario, given: Any = None,
                      check: bool = True) -> SolverOptions:
        """The ``[solver]`` section with defaults (``given``: an integrator object, whose
        settings win); ``check``: refuse a scipy method for the native integrator."""
        solver = scenario.section("solver")
        t_max = solver.get("t_max", defaults.T_MAX)
        if given is not None and not isinstance(given, str):
            return cls(given.name, given.method, given.rtol, given.atol, given.max_step,
                       t_max, given, stated=True)
        method = solver.get("method", defaults.METHOD)
        name = solver.get("integrator")
        stated = name is not None
        if name is None:  # another scipy method named: scipy it is
            name = "scipy" if method != defaults.METHOD else defaults.INTEGRATOR
        if check and name == "native" and method != defaults.METHOD:
            raise InputError(f"the native integrator is DOP853 only, not {method!r} (use "
                             "the scipy integrator for other methods)", parameter="method")
        return cls(name, method, solver.get("rtol", defaults.RTOL),
                   solver.get("atol", defaults.ATOL),
                   solver.get("max_step", defaults.MAX_STEP), t_max, stated=stated)

    def build(self, ramp: Any = None):
        """The integrator object (for ``ramp``: the default native one becomes scipy's
        DOP853 for a ramp of more segments than it takes)."""
        from halfpipe_cli.forward.ride import NativeIntegrator, ScipyIntegrator, default_integrator

        if self.given is not None:
            return self.given
        steps = {"rtol": self.rtol, "atol": self.atol, "max_step": self.max_step}
        if self.integrator == "native":
            if not self.stated and ramp is not None:
                return default_integrator(ramp, **steps)
            return NativeIntegrator(**steps)
        return ScipyIntegrator(method=self.method, **steps)

    def to_dict(self) -> dict[str, Any]:
        return {"integrator": self.integrator, "method": self.method, "rtol": self.rtol,
                "atol": self.atol, "max_step": self.max_step, "t_max": self.t_max}


# --- the specification ----------------------------------------------------------------


@dataclass(frozen=True)
class RideSpec:
    """A validated ride specification (SI units), as :func:`resolve_ride` returns it.

    ``scenario`` is the merged scenario (its ``source`` and what was ``overridden``);
    ``ramp`` is None in a ``partial`` specification (built when needed), ``v0`` may be
    None there; ``origin`` is the paper model's torque origin where it is known.
    """

    scenario: Scenario
    ramp: Any
    pumping: Any
    model: str
    origin: tuple[float, float] | None
    curvature: str
    gravity: str
    v0: float | None
    mass: float
    g: float
    contact: str
    solver: SolverOptions
    partial: bool = False
    given: Mapping[str, Any] = field(default_factory=dict, compare=False, repr=False)
    #: Real snow (physics.md §5): μ, C_dA (m²), ρ (kg/m³), β (degrees), speed along the
    #: pipe at the start (m/s); the exact model's only.
    friction: float = defaults.FRICTION
    drag_area: float = defaults.DRAG_AREA
    air_density: float = defaults.AIR_DENSITY
    incline: float = defaults.INCLINE
    axial_speed: float = defaults.AXIAL_SPEED

    def snow(self):
        """The :class:`~halfpipe_cli.forward.ride.Snow` of this specification."""
        from halfpipe_cli.forward.ride import Snow

        return Snow(self.friction, self.drag_area, self.air_density, self.incline,
                    self.axial_speed)

    @property
    def model_names(self) -> tuple[str, ...]:
        return {"both": ("exact", "paper")}.get(self.model, (self.model,))

    def the_ramp(self):
        """The ramp, built from the scenario if this specification has none yet."""
        return self.ramp if self.ramp is not None else ramp_of(self.scenario)

    def paper_origin(self, ramp: Any = None, how: str = GIVE_ORIGIN) -> tuple[float, float]:
        """The torque origin O on ``ramp`` (default: this specification's ramp)."""
        return self.paper_model(ramp, how).origin

    def paper_model(self, ramp: Any = None, how: str = GIVE_ORIGIN):
        """The paper model on ``ramp`` (default: this specification's ramp)."""
        explicit = self.scenario.get("model", "origin")
        if explicit is None and ramp is None:
            ramp = self.the_ramp()
        return paper_model(ramp, explicit, self.curvature, self.gravity, how)

    def models(self) -> tuple[Any, ...]:
        """The model objects of ``model`` (``both``: exact, then paper)."""
        from halfpipe_cli.forward.ride import ExactModel

        snow = self.snow()
        if "paper" in self.model_names and not snow.is_frictionless:
            given = tuple(name for name in ("friction", "drag_area", "incline", "axial_speed")
                          if getattr(snow, name) != 0)
            raise InputError("the paper model is frictionless, drag-free and level (no speed "
                             f"along the pipe); the exact model takes {', '.join(given)}",
                             parameter="model", mentions=given)
        return tuple(ExactModel(snow) if name == "exact" else self.paper_model()
                     for name in self.model_names)

    def integrator(self):
        """The integrator object for this specification's ramp."""
        return self.solver.build(self.ramp)

    def require_v0(self) -> float:
        if self.v0 is None:
            raise InputError("the CoM speed at the start is needed: give v0",
                             mentions=("v0",))
        return self.v0

    def replace(self, partial: bool | None = None, **overrides: Any) -> RideSpec:
        """This specification with keyword overrides applied (as :func:`resolve_ride`)."""
        given = {k: v for k, v in overrides.items() if v is not None}
        partial = self.partial if partial is None else partial
        if not given and partial == self.partial:
            return self
        return resolve_ride(scenario=self.scenario, partial=partial,
                            **{**self.given, **given})

    def to_dict(self) -> dict[str, Any]:
        return {"source": self.scenario.source, "overridden": list(self.scenario.overridden),
                "ramp": self.ramp.to_dict() if self.ramp is not None else None,
                "pumping": self.pumping.to_dict(),
                "model": {"name": self.model,
                          "origin": list(self.origin) if self.origin else None,
                          "curvature": self.curvature, "gravity": self.gravity,
                          "g": self.g, "contact": self.contact},
                "rider": {"mass": self.mass, "v0": self.v0},
                "snow": self.snow().to_dict(),
                "solver": self.solver.to_dict()}


def _known_origin(scenario: Scenario, ramp: Any) -> tuple[float, float] | None:
    explicit = scenario.get("model", "origin")
    if explicit is not None:
        return (float(explicit[0]), float(explicit[1]))
    return ramp.default_origin() if ramp is not None else None


def resolve_ride(preset: str | None = None, scenario: str | Path | Scenario | None = None,
                 *, partial: bool = False, **overrides: Any) -> RideSpec:
    """The ride specification of a preset or scenario file (default: the ``default``
    preset) with keyword ``overrides`` (the options of ``halfpipe simulate``: ``radius``,
    ``v0``, ``pump``, ``pump_params``, ``origin``, ``rtol``, ...; ``ramp``, ``h`` and
    ``integrator`` may be objects).

    ``partial``: the start speed may be missing and the ramp is not built until needed
    (``derive`` needs no ride; a sweep varies the ramp).
    """
    unknown = sorted(set(overrides) - {*RAMP_OPTIONS, *MODEL_OPTIONS, *SOLVER_OPTIONS,
                                       *RIDER_OPTIONS, "h", "pump", "pump_params", "model",
                                       "origin"})
    if unknown:
        raise InputError(f"unknown option(s) {', '.join(unknown)}")
    base = scenario if isinstance(scenario, Scenario) else resolve(preset, scenario)
    if isinstance(scenario, Scenario) and preset is not None:
        raise InputError("give either preset or scenario, not both",
                         mentions=("preset", "scenario"))
    given = {k: overrides[k] for k in OBJECT_OPTIONS
             if overrides.get(k) is not None and not isinstance(overrides[k], str)}
    merged = merge(base, {k: v for k, v in overrides.items() if k not in given})
    ramp = None if partial else ramp_of(merged, given.get("ramp"))
    pumping = pumping_of(merged, given.get("h"))
    v0 = merged.get("rider", "v0")
    if v0 is None and not partial:
        raise InputError("the CoM speed at the start is needed: give v0", mentions=("v0",))
    solver = SolverOptions.from_scenario(merged, given.get("integrator"), check=not partial)
    return RideSpec(
        scenario=merged, ramp=ramp, pumping=pumping,
        model=merged.get("model", "name", defaults.MODEL),
        origin=_known_origin(merged, ramp),
        curvature=merged.get("model", "curvature", defaults.CURVATURE),
        gravity=merged.get("model", "gravity", defaults.GRAVITY),
        v0=v0, mass=merged.get("rider", "mass", defaults.MASS),
        g=merged.get("model", "g", defaults.G),
        contact=merged.get("model", "contact", defaults.CONTACT),
        solver=solver, partial=partial, given=given,
        friction=merged.get("model", "friction", defaults.FRICTION),
        drag_area=merged.get("rider", "drag_area", defaults.DRAG_AREA),
        air_density=merged.get("model", "air_density", defaults.AIR_DENSITY),
        incline=merged.get("model", "incline", defaults.INCLINE),
        axial_speed=merged.get("rider", "axial_speed", defaults.AXIAL_SPEED))
