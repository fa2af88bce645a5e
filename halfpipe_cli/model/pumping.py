"""Pumping laws: how the rider raises and lowers the centre of mass, h(y, s).

A :class:`Pumping` is a named strategy with parameters, or a user expression in the
feet height ``y`` and arc length ``s`` (parsed by :mod:`halfpipe_cli.config.expr`, compiled to
C on first use and cached). Every law evaluates, in compiled code, the eight outputs
``h, h_y, h_yy, h_yyy, h_yyyy, h_s, h_ss, h_ys`` (see :mod:`codegen.pumping`).

Strategies (``--pump``):

* ``none`` -- constant ``h = h_const`` (default 0.9 m).
* ``paper`` -- the paper's ``offset + amplitude·atan(steepness·(y − y_mid))/π``
  (preset ``paper``: offset 1, amplitude 1, steepness 5, y_mid 5; see its file).
* ``stand-up`` -- a C³ smooth stand-up from ``h1`` to ``h2`` as the feet rise from
  ``y1`` to ``y2`` (defaults 0.7, 1.0, 0 and 3 m: the default preset's).
"""

from __future__ import annotations

import enum
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from halfpipe_cli.errors import InputError, Parameter
from halfpipe_cli.native.build import NativeFunction, load_model, user_function

OUTPUTS = ("h", "h_y", "h_yy", "h_yyy", "h_yyyy", "h_s", "h_ss", "h_ys")


class Strategy(enum.Enum):
    """The named pumping strategies, by their CLI names."""

    NONE = "none"
    PAPER = "paper"
    STAND_UP = "stand-up"
    EXPRESSION = "expression"


#: Parameters of each named strategy, with defaults, in the order the C function takes.
PARAMETERS: dict[Strategy, tuple[tuple[str, float], ...]] = {
    Strategy.NONE: (("h_const", 0.9),),
    Strategy.PAPER: (("offset", 1.0), ("amplitude", 1.0), ("steepness", 5.0), ("y_mid", 5.0)),
    # The default preset's stand-up (crouched 0.7 m at the bottom, standing 1.0 m at 3 m).
    Strategy.STAND_UP: (("h1", 0.7), ("h2", 1.0), ("y1", 0.0), ("y2", 3.0)),
}
#: The parameters of a named strategy that are feet heights where its h changes formula
#: (``codegen.pumping.standup_expression``: h1 below y1, the smoothstep between, h2 above;
#: its fourth derivative jumps there). A numerical hint for the quadrature's panels.
BREAK_HEIGHTS: dict[Strategy, tuple[str, ...]] = {Strategy.STAND_UP: ("y1", "y2")}
_NATIVE = {Strategy.NONE: "pump_constant", Strategy.PAPER: "pump_arctan",
           Strategy.STAND_UP: "pump_standup"}


@dataclass(frozen=True)
class Pumping:
    """A pumping law h(y, s).

    Attributes
    ----------
    strategy
        Which law.
    parameters
        The named strategy's parameters (empty for an expression).
    expression
        The parsed user expression, for :attr:`Strategy.EXPRESSION`.
    """

    strategy: Strategy
    parameters: tuple[tuple[str, float], ...] = ()
    expression: Any = None  # halfpipe_cli.config.expr.Expression

    @classmethod
    def named(cls, name: str, values: Mapping[str, float] | None = None) -> Pumping:
        """A named strategy; parameters not in ``values`` take their defaults."""
        try:
            strategy = Strategy(name)
        except ValueError:
            raise InputError(f"unknown pumping strategy {name!r}; choose one of "
                             f"{', '.join(s.value for s in PARAMETERS)}") from None
        if strategy is Strategy.EXPRESSION:
            raise InputError("the 'expression' strategy needs a formula: give h",
                             mentions=("h",))
        values = dict(values or {})
        parameters = tuple((key, float(values.get(key, default)))
                           for key, default in PARAMETERS[strategy])
        pumping = cls(strategy, parameters)
        pumping._check_parameters()
        return pumping

    @classmethod
    def from_expression(cls, text: str, what: str = Parameter("h")) -> Pumping:
        """A user formula in ``y`` (feet height, m) and ``s`` (arc length, m)."""
        from halfpipe_cli.config.expr import parse_expression

        return cls(Strategy.EXPRESSION, (), parse_expression(text, ("y", "s"), what=what))

    @classmethod
    def from_scenario(cls, section: Mapping[str, Any], source: str = "") -> Pumping:
        """Build from a validated ``[pumping]`` section (of the scenario ``source``, for
        messages)."""
        where = f"{source}: [pumping]" if source else "[pumping]"
        if "h" in section:
            if section.get("strategy", "expression") != "expression":
                raise InputError(f"{where}: give either strategy or h, not both")
            return cls.from_expression(section["h"], what=f"{where}.h")
        strategy = section.get("strategy", Strategy.NONE.value)
        allowed = {k for k, _ in PARAMETERS.get(Strategy(strategy), ())} | {"strategy"}
        extra = sorted(set(section) - allowed - {"h_min", "h_max", "rate_limit"})
        if extra:
            raise InputError(f"{where}: key(s) {', '.join(extra)} do not apply to strategy "
                             f"{strategy!r} (it takes {', '.join(sorted(allowed - {'strategy'}))})")
        return cls.named(strategy, section)

    def _check_parameters(self) -> None:
        p = dict(self.parameters)
        if self.strategy is Strategy.STAND_UP and not p["y2"] > p["y1"]:
            raise InputError(f"stand-up pumping needs y2 > y1, got y1 = {p['y1']}, "
                             f"y2 = {p['y2']}")

    @property
    def depends_on_arc_length(self) -> bool:
        """Whether h depends on ``s`` (the variational problem needs h(y) only)."""
        return self.strategy is Strategy.EXPRESSION and "s" in self.expression.used

    def native(self) -> NativeFunction:
        """The compiled law (a built-in one, or the user expression's own module), looked
        up once per object."""
        cached = self.__dict__.get("_native_cache")
        if cached is not None:
            return cached
        if self.strategy is Strategy.EXPRESSION:
            expression = self.expression

            def build(name: str):
                from codegen.pumping import NoClosedFormDerivativeError, pumping_function

                try:
                    return [pumping_function(name, f"user pumping law h = {expression.text}",
                                             expression.to_sympy(), [])]
                except NoClosedFormDerivativeError as error:
                    raise InputError(f"the pumping law h = {expression.text}: {error}; the "
                                     "model needs h and its derivatives as formulas",
                                     code="pumping-derivative") from None

            cached = user_function("pump", expression.key, build)
        else:
            cached = load_model().function(_NATIVE[self.strategy])
        object.__setattr__(self, "_native_cache", cached)
        return cached

    @property
    def smooth(self) -> bool:
        """Whether h is known to be smooth: a named strategy (C³ at least) or a formula
        of smooth form (:attr:`halfpipe_cli.config.expr.Expression.smooth`)."""
        return self.strategy is not Strategy.EXPRESSION or self.expression.smooth

    def __getstate__(self) -> dict[str, Any]:
        # A copy for another process leaves the loaded module behind (it reloads it).
        return {k: v for k, v in self.__dict__.items() if k != "_native_cache"}

    @property
    def break_parameters(self) -> tuple[int, ...]:
        """Indices in :attr:`native_parameters` of the feet heights where h changes
        formula (:data:`BREAK_HEIGHTS`)."""
        names = [k for k, _ in self.parameters]
        return tuple(names.index(k) for k in BREAK_HEIGHTS.get(self.strategy, ()))

    @property
    def native_parameters(self) -> np.ndarray:
        return np.array([v for _, v in self.parameters], dtype=float)

    def evaluate(self, y: np.ndarray | float, s: np.ndarray | float = 0.0) -> np.ndarray:
        """The eight outputs at feet heights ``y`` and arc lengths ``s``: shape (n, 8)."""
        y_values, s_values = np.broadcast_arrays(np.atleast_1d(np.asarray(y, float)),
                                                 np.atleast_1d(np.asarray(s, float)))
        points = np.column_stack([y_values.ravel(), s_values.ravel()])
        return self.native()(points, self.native_parameters)

    def along(self, points: Any, s: np.ndarray) -> np.ndarray:
        """h and its derivatives along a ramp, ``(h, h_σ, h_σσ)`` at the ramp ``points``
        (:class:`~halfpipe_cli.model.ramps.RampPoints`) and arc lengths ``s``: shape (n, 3), by
        the chain rule the forward model uses (``pumping_chain``)."""
        values = self.evaluate(points.y, s)
        h, h_y, h_yy, h_s, h_ss, h_ys = (values[:, i] for i in (0, 1, 2, 5, 6, 7))
        chain = load_model().function("pumping_chain")
        slopes = chain(np.column_stack([points.theta, points.kappa, h_y, h_yy, h_ys, h_s,
                                        h_ss]))
        return np.column_stack([h, slopes])

    def height_derivatives(self, y: float) -> np.ndarray:
        """``h, h', h'', h''', h''''`` at feet height ``y`` (for h = h(y))."""
        return self.evaluate(y)[0, :5]

    def formula(self) -> str:
        """A readable formula of the law."""
        p = dict(self.parameters)
        if self.strategy is Strategy.NONE:
            return f"{p['h_const']:g}"
        if self.strategy is Strategy.PAPER:
            return (f"{p['offset']:g} + {p['amplitude']:g}*atan({p['steepness']:g}*"
                    f"(y - {p['y_mid']:g}))/pi")
        if self.strategy is Strategy.STAND_UP:
            return (f"{p['h1']:g} + ({p['h2']:g} - {p['h1']:g})*S((y - {p['y1']:g})/"
                    f"({p['y2']:g} - {p['y1']:g})), S(z) = 35z^4 - 84z^5 + 70z^6 - 20z^7 "
                    "on [0, 1]")
        return self.expression.text

    def to_dict(self) -> dict[str, Any]:
        return {"strategy": self.strategy.value, "parameters": dict(self.parameters),
                "h": self.formula()}
