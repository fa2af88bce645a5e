"""The direct method's problem solved independently: CasADi + IPOPT, trapezoidal collocation.

The same exact-model problem as ``halfpipe optimise --method direct`` (the arc-length form
of ``codegen/arclength.py``, its σ'², σ'', λ/m and start value taken from the emitted
functions' SymPy programs, and the pumping law's chain rule from ``pumping_chain``), but
discretised by collocation instead of a curvature basis: states θ, κ, y, w at N + 1
equally spaced nodes in σ/L, the control dκ/dσ at the nodes, the unknown length L, the
trapezoidal rule between nodes. Constraints at every node as in the direct method: the
load limit, contact λ ≥ 0, κh ≤ 1 − margin, κ ≥ 0, w above the stall floor; θ = 0, y = 0
and w = the start value at the start, θ = π/2 and y = H at the lip. The optimum of this
discretisation converges to the problem's (with the mesh) independently of the basis, so
it measures how close the direct method's default comes to the best achievable.

CasADi is an optional bench dependency (``pip install .[bench]``).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import sympy as sp


def _casadi_of(function_name: str, group: str):
    """A callable ``f(inputs, params) -> outputs`` on CasADi symbols, from the SymPy
    program of the emitted function ``function_name`` (the physics stays in codegen)."""
    import casadi as ca

    from codegen.model import GROUPS

    function = next(f for f in GROUPS[group]() if f.name == function_name)
    outputs = function.program.expand()
    symbols = [p.symbol for p in function.inputs + function.params]
    modules = [{"Max": ca.fmax, "Min": ca.fmin, "sin": ca.sin, "cos": ca.cos,
                "atan": ca.atan, "sqrt": ca.sqrt, "exp": ca.exp, "pi": math.pi}, "math"]
    compiled = sp.lambdify(symbols, outputs, modules=modules)
    return lambda inputs, params: compiled(*inputs, *params)


@dataclass(frozen=True)
class CollocationResult:
    air_height: float
    length: float
    seconds: float
    status: str
    iterations: int


def solve(h_formula: sp.Expr, y_symbol: sp.Symbol, *, height: float, v0: float, g: float,
          max_load: float, nodes: int = 300, radius_margin: float = 0.2,
          d_min: float = 0.02, contact_margin: float = 1e-3, speed_floor: float = 1e-3
          ) -> CollocationResult:
    """Maximise the air height w(L)/(2g) over the collocation unknowns (IPOPT)."""
    import casadi as ca

    coefficients = _casadi_of("arc_length_coefficients", "arclength")
    state = _casadi_of("arc_length_state", "arclength")
    start_value = _casadi_of("arc_length_start", "arclength")
    chain = _casadi_of("pumping_chain", "forward")
    derivatives = [h_formula] + [sp.diff(h_formula, y_symbol, k) for k in (1, 2)]
    law = sp.lambdify([y_symbol], derivatives,
                      modules=[{"atan": ca.atan, "sin": ca.sin, "cos": ca.cos,
                                "exp": ca.exp, "sqrt": ca.sqrt, "pi": math.pi}, "math"])

    opti = ca.Opti()
    n = nodes
    theta, kappa, y, w = (opti.variable(n + 1) for _ in range(4))
    rate = opti.variable(n + 1)
    length = opti.variable()
    step = length / n

    def node(i):
        h, h_y, h_yy = law(y[i])
        h_s, h_ss = chain((theta[i], kappa[i], h_y, h_yy, 0, 0, 0), ())
        return h, h_s, h_ss

    pumping = [node(i) for i in range(n + 1)]
    slope = []
    for i in range(n + 1):
        h, h_s, h_ss = pumping[i]
        a, b, _ = coefficients((theta[i], kappa[i], h, h_s), (g, d_min))
        slope.append(a * w[i] + b)
        _, _, force, kh, _ = state((theta[i], kappa[i], rate[i], h, h_s, h_ss, w[i]),
                                   (g, d_min))
        weight = ca.cos(theta[i]) + ca.fabs(h_s)
        opti.subject_to(force / g <= max_load)
        opti.subject_to(force / g >= contact_margin * weight)
        opti.subject_to(kh <= 1 - radius_margin)
    for i in range(n):
        half = step / 2
        opti.subject_to(theta[i + 1] - theta[i] == half * (kappa[i] + kappa[i + 1]))
        opti.subject_to(kappa[i + 1] - kappa[i] == half * (rate[i] + rate[i + 1]))
        opti.subject_to(y[i + 1] - y[i] == half * (ca.sin(theta[i]) + ca.sin(theta[i + 1])))
        opti.subject_to(w[i + 1] - w[i] == half * (slope[i] + slope[i + 1]))
    h0, hs0, _ = pumping[0]
    opti.subject_to(w[0] == start_value((kappa[0], h0, hs0, v0), (d_min,))[0])
    opti.subject_to([theta[0] == 0, y[0] == 0, theta[n] == math.pi / 2, y[n] == height])
    opti.subject_to(kappa >= 0)
    opti.subject_to(w >= speed_floor * v0**2)
    opti.subject_to(opti.bounded(1.05 * height, length, 6 * height))
    opti.minimize(-w[n] / (2 * g))
    # The circle as the initial guess: θ linear in σ, w from energy.
    guess_length = math.pi / 2 * height
    s = [i / n for i in range(n + 1)]
    opti.set_initial(length, guess_length)
    opti.set_initial(theta, [math.pi / 2 * v for v in s])
    opti.set_initial(kappa, math.pi / (2 * guess_length))
    opti.set_initial(rate, 0)
    opti.set_initial(y, [height * math.sin(math.pi / 2 * v) for v in s])
    opti.set_initial(w, [max(v0**2 - 2 * g * height * math.sin(math.pi / 2 * v), 1.0)
                         for v in s])
    opti.solver("ipopt", {"print_time": False},
                {"print_level": 0, "sb": "yes", "max_iter": 3000, "tol": 1e-8})
    started = time.perf_counter()
    solution = opti.solve()
    seconds = time.perf_counter() - started
    stats = solution.stats()
    return CollocationResult(float(solution.value(w[n])) / (2 * g),
                             float(solution.value(length)), seconds,
                             str(stats.get("return_status")), int(stats.get("iter_count", 0)))
