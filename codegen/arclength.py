"""The exact model with arc length σ as the independent variable (physics.md §3, §5).

When the pumping law depends on position only, the feet's speed along the ramp is a
function of σ, and with ``σ'' = ½ d(σ'²)/dσ`` the exact model's equation of motion
(:func:`codegen.forward.exact_acceleration`) becomes *linear* in

    w = ((1 − hκ) σ')² = D² σ'²,   D = 1 − hκ,

the square of the CoM's speed along the ramp tangent (κ_σ drops out of the coefficient,
and at a vertical lip the CoM's vertical speed is √w)::

    dw/dσ = A w + B,   A = 2 h_σ κ / D,   B = −2 g D sin θ.

A caller solves it by an integrating factor (quadrature) and then needs, at every node,
σ'², σ'', the normal force λ/m (:func:`codegen.forward.normal_force_per_mass`) and the
constraint quantities; all come from the same two forward-model expressions, so a force
added there (friction, drag: physics.md §5, linear in w as well) reaches this form too.

:func:`arc_length_equation` returns the expressions by name, so that their derivatives
with respect to the local inputs (for exact gradients with respect to a ramp's decision
vector) can be taken after CSE with :meth:`codegen.program.Program.differentiate`, as the
variational system does, and emitted beside them.

``D`` is floored at a parameter ``d_min`` (``D = max(1 − hκ, d_min)``): where hκ ≥ 1 the
CoM is beyond the centre of curvature, an optimiser's iterate that its constraints
reject, and the floor keeps its numbers finite. Everywhere hκ < 1 − d_min the model is
exact.
"""

from __future__ import annotations

import functools

import sympy as sp
from sympy.codegen.cfunctions import log1p

from codegen import notation as n
from codegen.emit import CFunction, make_function
from codegen.forward import exact_acceleration, grown_model, normal_force_per_mass
from codegen.geometry import com_speed_per_rate

#: w = D² σ'², the state of the arc-length form.
w = n.real("w")
#: The floor of D = 1 − hκ (see the module docstring).
d_min = n.real("d_min")
#: The CoM speed at a point (m/s), an input of the start value of w.
com_speed = n.real("com_speed")
_D = n.real("D")  # stands for 1 − hκ while deriving
_U = n.real("u")  # stands for σ'² while deriving
_S = n.real("sigma")


def _in_terms_of(expr: sp.Expr) -> sp.Expr:
    """``expr`` with σ'² written ``u`` and 1 − hκ written ``D``."""
    replaced = expr.xreplace({n.speed**2: _U}).xreplace({1 - n.h * n.kappa: _D})
    if n.speed in replaced.free_symbols:
        raise ValueError(f"not a function of sigma'^2: {expr}")
    return replaced


def _denominator_rate() -> sp.Expr:
    """dD/dσ of D = 1 − h(σ)κ(σ), in h, h_σ, κ, κ_σ."""
    h_of, kappa_of = sp.Function("h")(_S), sp.Function("kappa")(_S)
    rate = sp.diff(1 - h_of * kappa_of, _S)
    return rate.xreplace({sp.Derivative(h_of, _S): n.h_s, sp.Derivative(kappa_of, _S): n.kappa_s,
                          h_of: n.h, kappa_of: n.kappa})


@functools.cache
def arc_length_equation(snow: bool = False) -> dict[str, sp.Expr]:
    """The linear equation ``dw/dσ = A w + B`` and the local quantities at a given w.

    Expressions in θ, κ, κ_σ, h, h_σ, h_σσ, w, g and the symbol ``D`` (for 1 − hκ):
    ``A``, ``B``; ``speed_squared`` σ'², ``accel`` σ'', ``normal_force`` λ/m. ``snow``:
    the grown model without speed along the pipe (physics.md §5; also in μ, c, β), whose
    friction and drag are linear in w too.
    """
    climb = _floored_determinant(grown_model(climb=True)) if snow else None
    accel_of_u = _in_terms_of(climb["accel"] if snow else exact_acceleration())
    # d(D² u)/dσ = 2 D D_σ u + D² du/dσ, and du/dσ = 2σ''.
    rate = 2 * _D * _denominator_rate() * _U + _D**2 * 2 * accel_of_u
    rate = sp.expand(rate.xreplace({_U: w / _D**2}))
    if sp.diff(rate, w, 2) != 0:
        raise ValueError("the arc-length form is not linear in w")
    slope = sp.factor(sp.diff(rate, w))
    source = sp.factor(rate.xreplace({w: 0}))
    speed_squared = w / _D**2
    accel = accel_of_u.xreplace({_U: speed_squared})
    if snow:
        force = _in_terms_of(climb["normal_force"]).xreplace({_U: speed_squared})
    else:
        force = _in_terms_of(normal_force_per_mass(n.accel)).xreplace({_U: speed_squared})
        force = force.xreplace({n.accel: accel})
    return {"A": slope, "B": source, "speed_squared": speed_squared, "accel": accel,
            "normal_force": force}


def _floored_determinant(climb: dict[str, sp.Expr]) -> dict[str, sp.Expr]:
    """The grown model's σ'' and λ/m with their determinant 1 − hκ + μ h_σ written
    ``D + μ h_σ``, so that the floor of D reaches it too (it vanishes at hκ ≈ 1)."""
    determinant = climb["determinant"]
    if sp.expand(determinant - (1 - n.h * n.kappa + n.mu * n.h_s)) != 0:
        raise ValueError(f"unexpected determinant of the climb: {determinant}")
    written = {determinant: _D + n.mu * n.h_s}
    return {**climb, "accel": climb["accel"].xreplace(written),
            "normal_force": climb["normal_force"].xreplace(written)}


def lip_flight_apex(vertical: sp.Expr, horizontal: sp.Expr) -> sp.Expr:
    """The apex above the lip of the CoM's flight with drag c|v|v against gravity g cos β
    in the cross-section (physics.md §5), from the squared vertical and horizontal speeds
    ``vertical`` = v², ``horizontal`` = u² at the lip.

    Straight up (u = 0) it is ``Y₀ = ln(1 + c v²/g_c)/(2c)``. A small u adds c u²/2 to
    the deceleration (|v| ≈ v_y + u²/(2 v_y)) while u decays as e^{−cy}; in the height y,
    d(v_y²)/dy = −2g_c − 2c v_y² − c u₀² e^{−2cy}, whose zero moves by
    ``−c u₀² Y₀ / (2(g_c + c v²))``. The error is third order in u/v (6e-10 relative at
    u/v = 0.0125, where the straight-up formula is off by 1.5e-6). Without drag the
    apex is ``v²/(2 g_c)`` exactly (the limit c → 0)."""
    g_c = n.g * sp.cos(n.incline)
    straight_up = log1p(n.drag * vertical / g_c) / (2 * n.drag)
    with_drag = straight_up * (1 - n.drag * horizontal / (2 * (g_c + n.drag * vertical)))
    return sp.Piecewise((with_drag, sp.StrictGreaterThan(n.drag, 0)),
                        (vertical / (2 * g_c), True))


@functools.cache
def ride_rates() -> dict[str, sp.Expr]:
    """What a ride by quadrature along σ integrates beside w, per unit of feet arc length.

    The grown model without speed along the pipe (σ' > 0, so ``dt = dσ/σ'``): its energy
    rates (physics.md §5) over σ', and ``dt/dσ = 1/σ'``, in the symbols of
    :func:`arc_length_equation` (w, ``D``) and the determinant ``D + μ h_σ`` of its 2×2
    system. ``time`` dt/dσ; ``pumping``, ``friction``, ``drag`` the works per mass dW/dσ.
    """
    climb = grown_model(climb=True)
    speed_squared = w / _D**2
    rates = {"time": 1 / sp.sqrt(speed_squared)}
    for name, key in (("pumping", "pumping_power"), ("friction", "friction_power"),
                      ("drag", "drag_power")):
        per_sigma = climb[key] / n.speed
        rates[name] = _in_terms_of(per_sigma).xreplace({_U: speed_squared})
    rates["determinant"] = _in_terms_of(climb["determinant"])
    return rates


def start_value() -> sp.Expr:
    """w at a point where the CoM moves at ``com_speed``: |P_σ|² σ'² = v², w = D² σ'²."""
    per_rate = com_speed_per_rate(n.kappa, n.h, n.h_s).xreplace({1 - n.h * n.kappa: _D})
    return _D**2 * com_speed**2 / per_rate**2


def floored(expr: sp.Expr) -> sp.Expr:
    """``expr`` with D = max(1 − hκ, d_min)."""
    return expr.xreplace({_D: sp.Max(1 - n.h * n.kappa, d_min)})


_GEOMETRY = [
    (n.theta, "tangent angle of the feet path (rad)"),
    (n.kappa, "signed curvature of the feet path (1/m)"),
]
_PUMPING = [
    (n.h, "CoM height above the feet along the normal (m)"),
    (n.h_s, "dh/dsigma"),
]
_PARAMS = [
    (n.g, "gravitational acceleration (m/s^2)"),
    (d_min, "floor of D = 1 - h kappa (keeps iterates with h kappa >= 1 finite)"),
]


_SNOW_PARAMS = _PARAMS + [
    (n.mu, "Coulomb friction coefficient"),
    (n.drag, "drag per mass c = rho C_dA / (2 m) (1/m)"),
    (n.incline, "incline of the pipe's axis below the horizontal (rad)"),
]


def snow_functions() -> list[CFunction]:
    """The arc-length form of the grown model, without speed along the pipe."""
    eq = arc_length_equation(snow=True)
    return [
        make_function(
            "arc_length_snow_coefficients",
            "the grown model along sigma (friction, drag, incline; no speed along the pipe): "
            "dw/dsigma = A w + B for w = ((1 - h kappa) sigma')^2",
            _GEOMETRY + _PUMPING + [(n.h_ss, "d2h/dsigma2 (1/m)"),
                                    (n.kappa_s, "d kappa / d sigma (1/m^2)")],
            _SNOW_PARAMS,
            [("A", floored(eq["A"]), "coefficient of w in dw/dsigma (1/m)"),
             ("B", floored(eq["B"]), "source of dw/dsigma (m/s^2)")],
        ),
        make_function(
            "arc_length_snow_state",
            "the grown model along sigma at a known w: sigma'^2, sigma'', lambda/m, h kappa, "
            "air",
            _GEOMETRY + [(n.kappa_s, "d kappa / d sigma (1/m^2)")] + _PUMPING
            + [(n.h_ss, "d2h/dsigma2 (1/m)"), (w, "w = ((1 - h kappa) sigma')^2 (m^2/s^2)")],
            _SNOW_PARAMS,
            [("speed_squared", floored(eq["speed_squared"]), "sigma'^2 (m^2/s^2)"),
             ("d2s_dt2", floored(eq["accel"]), "sigma'' (m/s^2)"),
             ("normal_force_per_mass", floored(eq["normal_force"]),
              "lambda/m along the ramp normal (m/s^2)"),
             ("h_kappa", n.h * n.kappa,
              "h kappa: the CoM is inside the centre of curvature while < 1"),
             ("air_height_at_vertical_lip",
              floored(lip_flight_apex(w, n.h_s**2 * w / _D**2)),
              "the apex of the CoM's flight with drag if the ramp ends here in a vertical "
              "lip (m): vertical speed sqrt(w), horizontal h_sigma sqrt(w)/D, g cos beta")],
        ),
    ]


def quadrature_functions() -> list[CFunction]:
    """The grown model along σ as a ride by quadrature needs it at a node of known w."""
    eq, rates = arc_length_equation(snow=True), ride_rates()
    return [
        make_function(
            "arc_length_snow_rates",
            "the grown model along sigma at a known w (no speed along the pipe): lambda/m, "
            "dt/dsigma and the works per mass per unit of sigma",
            _GEOMETRY + [(n.kappa_s, "d kappa / d sigma (1/m^2)")] + _PUMPING
            + [(n.h_ss, "d2h/dsigma2 (1/m)"), (w, "w = ((1 - h kappa) sigma')^2 (m^2/s^2)")],
            _SNOW_PARAMS,
            [("normal_force_per_mass", floored(eq["normal_force"]),
              "lambda/m along the ramp normal (m/s^2)"),
             ("dt_dsigma", floored(rates["time"]), "1/sigma' (s/m)"),
             ("pumping_work_rate", floored(rates["pumping"]),
              "d(W_pump/m)/dsigma = lambda/m h_sigma (J/kg/m)"),
             ("friction_work_rate", floored(rates["friction"]),
              "d(W_friction/m)/dsigma on the CoM (J/kg/m, <= 0)"),
             ("drag_work_rate", floored(rates["drag"]),
              "d(W_drag/m)/dsigma = -c |v|^3/sigma' (J/kg/m, <= 0)"),
             ("com_denominator", 1 - n.h * n.kappa, "1 - h kappa (must stay > 0)"),
             ("determinant", rates["determinant"].xreplace({_D: 1 - n.h * n.kappa}),
              "1 - h kappa + mu h_sigma: the 2x2 system is singular where it vanishes")],
        ),
    ]


def emitted_functions() -> list[CFunction]:
    """Everything emitted to ``generated/arclength.c``: :func:`functions` (whose
    Jacobians the direct optimiser takes) and :func:`quadrature_functions`."""
    return functions() + quadrature_functions()


def functions() -> list[CFunction]:
    """The arc-length form shared with the direct optimiser (and its Jacobians)."""
    eq = arc_length_equation()
    state_inputs = (_GEOMETRY + [(n.kappa_s, "d kappa / d sigma (1/m^2)")] + _PUMPING
                    + [(n.h_ss, "d2h/dsigma2 (1/m)"),
                       (w, "w = ((1 - h kappa) sigma')^2 (m^2/s^2)")])
    return [
        make_function(
            "arc_length_coefficients",
            "exact model along sigma: dw/dsigma = A w + B for w = ((1 - h kappa) sigma')^2",
            _GEOMETRY + _PUMPING, _PARAMS,
            [("A", floored(eq["A"]), "coefficient of w in dw/dsigma (1/m)"),
             ("B", floored(eq["B"]), "source of dw/dsigma (m/s^2)"),
             ("com_denominator", floored(_D), "D = 1 - h kappa, floored at d_min")],
        ),
        make_function(
            "arc_length_state",
            "exact model along sigma at a known w: sigma'^2, sigma'', lambda/m, h kappa, air",
            state_inputs, _PARAMS,
            [("speed_squared", floored(eq["speed_squared"]), "sigma'^2 (m^2/s^2)"),
             ("d2s_dt2", floored(eq["accel"]), "sigma'' (m/s^2)"),
             ("normal_force_per_mass", floored(eq["normal_force"]),
              "lambda/m along the ramp normal (m/s^2)"),
             ("h_kappa", n.h * n.kappa,
              "h kappa: the CoM is inside the centre of curvature while < 1"),
             ("air_height_at_vertical_lip", w / (2 * n.g),
              "w/(2g): the CoM's air height if the ramp ends here in a vertical lip (m)")],
        ),
        make_function(
            "arc_length_start",
            "w where the CoM moves at a given speed: w = D^2 v^2 / (D^2 + h_sigma^2)",
            [(n.kappa, "curvature (1/m)"), *_PUMPING, (com_speed, "CoM speed |p'| (m/s)")],
            [(d_min, _PARAMS[1][1])],
            [("w", floored(start_value()), "w = ((1 - h kappa) sigma')^2 (m^2/s^2)")],
        ),
        *snow_functions(),
    ]
