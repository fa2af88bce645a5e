"""Forward benchmarks: one ride three ways (halfpipe, JiTCODE, lambdify + solve_ivp), a
10,000-ride sweep against the compiled right-hand-side floor, the same ride and sweep on
real snow against frictionless (issue 13, timed in turn), and `halfpipe simulate`.
Sections alone: ``python bench/run.py forward:snow`` (see :data:`SECTIONS`).

The one-ride case (issue 5): exact model, quarter pipe R = 3.5 m (no flat, no vert),
v0 = 9 m/s, h = 0.5 + 0.5*(atan(400*(y - 0.02))/pi + 0.5), rtol 1e-10, atol 1e-12, from
the bottom to the lip. That quick stand-up needs the ramp to pull (λ < 0 at s = 0.38 m),
so the ride is taken with bilateral contact: the ODE is integrated to the lip whatever
the sign of λ, which is the ODE the peers integrate (they know nothing of contact).

The peers integrate the same 4-state ODE (u, σ, σ', W/m), written with SymPy from the
same codegen expressions (``codegen.forward``) with the ramp (θ = σ/R) and h(y) put in:

* JiTCODE (its ``dop853``: scipy's Fortran DOP853 calling JiTCODE's compiled C
  function). It has no events, so the lip is found by a safeguarded Newton iteration
  on σ(t) = σ_lip with forward integration only: from the last point known to be
  before the lip, step to t + (σ_lip − σ)/σ'; an iterate past the lip becomes the upper
  bracket, and the next one is taken from the last point before the lip, clipped into
  the bracket (bisection if outside); until |σ − σ_lip| < 1e-12 σ_lip. Timed per ride
  with that search (integrations only; the one-time compile is reported separately),
  and as a lower bound: one integrate() to the lip time, known beforehand.
* ``scipy.integrate.solve_ivp(method="DOP853")`` with a ``sympy.lambdify`` right-hand
  side and a terminal lip event.
"""

from __future__ import annotations

import math
import os
import sys
import tempfile
import time

import numpy as np

from bench.common import Row, best_of, run_command

GROUP = "forward"
#: JiTCODE's one ride to the known lip time (s), once one_ride() has measured it: the
#: one-core ride rate the sweep by quadrature is set against.
_JITCODE: dict[str, float] = {}
RADIUS, V0, G = 3.5, 9.0, 9.81
H_TEXT = "0.5 + 0.5*(atan(400*(y - 0.02))/pi + 0.5)"
RTOL, ATOL = 1e-10, 1e-12
AGREEMENT = 1e-8


def _symbolic_ode():
    """The ride ODE on the quarter-pipe arc as SymPy expressions in (u, σ, σ', W)."""
    import sympy as sp

    from codegen import forward
    from codegen import notation as n

    u, s, v, w = sp.symbols("u s v w", real=True)
    y = sp.Symbol("y", real=True)
    h_of_y = sp.Rational(1, 2) + sp.Rational(1, 2) * (
        sp.atan(400 * (y - sp.Rational(1, 50))) / sp.pi + sp.Rational(1, 2))
    theta = s / RADIUS
    feet_y = RADIUS * (1 - sp.cos(theta))
    h = h_of_y.subs(y, feet_y)
    h_s = sp.diff(h, s)
    h_ss = sp.diff(h_s, s)
    local = {n.theta: theta, n.kappa: 1 / sp.Float(RADIUS), n.kappa_s: 0, n.h: h,
             n.h_s: h_s, n.h_ss: h_ss, n.g: G, n.speed: v}
    accel = forward.exact_acceleration().subs(local)
    lam = forward.normal_force_per_mass(forward.exact_acceleration()).subs(local)
    rhs = [v, v, accel, lam * h_s * v]
    # CoM speed |p'| = σ' |P_σ|, |P_σ| = sqrt((1 − hκ)² + h_σ²).
    com_speed = v * sp.sqrt((1 - h / RADIUS) ** 2 + h_s**2)
    return (u, s, v, w), rhs, com_speed


def _start_state(state, com_speed) -> list[float]:
    _, s, v, _ = state
    factor = float(com_speed.subs({s: 0, v: 1}))
    return [0.0, 0.0, V0 / factor, 0.0]


def halfpipe_ride(peak: bool, model: object = "exact"):
    from halfpipe_cli.forward.batch import RideProblem
    from halfpipe_cli.model.pumping import Pumping
    from halfpipe_cli.model.ramps import QuarterPipe

    return RideProblem(QuarterPipe(RADIUS), Pumping.from_expression(H_TEXT), model, v0=V0,
                       g=G, contact="bilateral", peak=peak)


def simulate_ride():
    """``simulate()`` of the one-ride case with its defaults (bilateral contact, as the
    peers ride it), the way a notebook calls it: the options resolved on every call."""
    from halfpipe_cli.forward.simulation import simulate

    def once():
        return simulate(ramp="quarter-pipe", radius=RADIUS, flat=0.0, vert=0.0, v0=V0, g=G,
                        h=H_TEXT, contact="bilateral", rtol=RTOL, atol=ATOL)

    return once


def scipy_lambdify(state, rhs, com_speed, y0):
    import sympy as sp
    from scipy.integrate import solve_ivp

    f = sp.lambdify([sp.Symbol("t"), state], rhs, modules="math", cse=True)
    speed = sp.lambdify([state], com_speed, modules="math")
    lip = math.pi * RADIUS / 2

    def event(t, y):
        return y[1] - lip

    event.terminal, event.direction = True, 1.0

    def ride():
        return solve_ivp(f, (0.0, 60.0), y0, method="DOP853", rtol=RTOL, atol=ATOL,
                         events=event)

    def exit_speed(solution) -> float:
        return float(speed(solution.y_events[0][0]))

    return ride, exit_speed


def jitcode_ride(state, rhs, com_speed, y0):
    import symengine
    import sympy as sp
    from jitcode import jitcode
    from jitcode import y as jy

    replace = {symengine.Symbol(str(sym)): jy(i) for i, sym in enumerate(state)}
    f = [symengine.sympify(e).subs(replace) for e in rhs]
    ode = jitcode(f, verbose=False, module_location=None)
    start = time.perf_counter()
    ode.compile_C(verbose=False, modulename="halfpipe_bench_jitcode")
    compile_s = time.perf_counter() - start
    ode.set_integrator("dop853", rtol=RTOL, atol=ATOL, nsteps=10**6)
    speed = sp.lambdify([state], com_speed, modules="math")
    lip = math.pi * RADIUS / 2

    def ride_to(t_end: float) -> np.ndarray:
        ode.set_initial_value(y0, 0.0)
        return ode.integrate(t_end)

    def ride_search() -> tuple[float, np.ndarray, int]:
        """Safeguarded Newton on σ(t) = σ_lip, integrating forward only (module doc)."""
        ode.set_initial_value(y0, 0.0)
        t_lo, y_lo = 0.0, np.array(y0, dtype=float)
        t_hi = math.inf
        calls = 0
        t, y = t_lo, y_lo
        for _ in range(100):
            guess = t_lo + (lip - y_lo[1]) / y_lo[2]
            if not (t_lo < guess < t_hi):
                guess = 0.5 * (t_lo + t_hi)
            if t != t_lo:
                ode.set_initial_value(y_lo, t_lo)
            y = np.array(ode.integrate(guess))
            t = guess
            calls += 1
            if abs(y[1] - lip) < 1e-12 * lip:
                return t, y, calls
            if y[1] < lip:
                t_lo, y_lo = t, y
            else:
                t_hi = t
        raise RuntimeError("JiTCODE lip search did not converge")

    return ride_to, ride_search, speed, compile_s


def one_ride() -> list[Row]:
    rows: list[Row] = []
    state, rhs, com_speed = _symbolic_ode()
    y0 = _start_state(state, com_speed)

    problem = halfpipe_ride(peak=False)
    problem_peak = halfpipe_ride(peak=True)
    summary = problem.run()
    assert summary.reached_lip, summary
    exit_hp = summary.exit_speed
    t_lip = summary.time_to_lip
    hp_s = best_of(problem.run, repeats=7, number=200)
    hp_peak_s = best_of(problem_peak.run, repeats=7, number=200)
    nfev = summary.nfev

    solve, scipy_exit = scipy_lambdify(state, rhs, com_speed, y0)
    solution = solve()
    exit_scipy = scipy_exit(solution)
    scipy_s = best_of(solve, repeats=5, number=3)

    figures = {"halfpipe": exit_hp, "lambdify + solve_ivp": exit_scipy}
    simulate_once = simulate_ride()
    figures["simulate()"] = simulate_once().ride.exit.speed
    sim_s = best_of(simulate_once, repeats=7, number=20)
    jit_search_s = jit_to_s = compile_s = math.nan
    calls = 0
    try:
        with tempfile.TemporaryDirectory() as tmp:
            cwd = os.getcwd()
            os.chdir(tmp)  # JiTCODE writes its module next to the working directory
            try:
                ride_to, ride_search, speed, compile_s = jitcode_ride(state, rhs, com_speed,
                                                                      y0)
                _, y_found, calls = ride_search()
                figures["JiTCODE"] = float(speed(list(y_found)))
                jit_search_s = best_of(ride_search, repeats=7, number=50)
                jit_to_s = best_of(lambda: ride_to(t_lip), repeats=7, number=50)
                _JITCODE["ride_s"] = jit_to_s
            finally:
                os.chdir(cwd)
        jit_note = ""
    except ImportError as exc:  # the bench extra missing
        jit_note = f"JiTCODE not installed ({exc.name})"
    worst = max(abs(v / exit_hp - 1) for v in figures.values())
    assert worst < AGREEMENT, f"exit speeds disagree: {figures}"
    agree = ", ".join(f"{k} {v:.12g}" for k, v in figures.items())
    rows += [
        Row(GROUP, "one ride: halfpipe RideProblem.run() (native, lip event)", hp_s * 1e3, "ms",
            "<= 0.5x JiTCODE", f"{nfev} rhs evaluations; no peak-load search"),
        Row(GROUP, "one ride: halfpipe, with the peak-load search", hp_peak_s * 1e3, "ms", "",
            f"{problem_peak.run().nfev} rhs evaluations"),
        Row(GROUP, "one ride: lambdify + solve_ivp(DOP853), lip event", scipy_s * 1e3, "ms"),
        Row(GROUP, "one ride: simulate() with its defaults", sim_s * 1e3, "ms",
            "<= 3x JiTCODE", "native DOP853; checks, events, peak load, the 801-sample "
            "trajectory and its observations, warnings"),
    ]
    if not jit_note:
        rows += [
            Row(GROUP, "one ride: JiTCODE dop853, lip by Newton search", jit_search_s * 1e3,
                "ms", "", f"{calls} integrate() calls; compile once: {compile_s:.1f} s "
                "(JiTCODE's default flags, not timed per ride)"),
            Row(GROUP, "one ride: JiTCODE dop853, one integrate() to the known lip time",
                jit_to_s * 1e3, "ms", "", "lower bound: the lip time given, no search"),
            Row(GROUP, "ratio halfpipe / JiTCODE (Newton search)", hp_s / jit_search_s, "x",
                "<= 0.5"),
            Row(GROUP, "ratio halfpipe / JiTCODE (known lip time)", hp_s / jit_to_s, "x",
                "<= 0.5"),
            Row(GROUP, "ratio halfpipe with peak search / JiTCODE (known lip time)",
                hp_peak_s / jit_to_s, "x"),
            Row(GROUP, "ratio simulate() / JiTCODE (known lip time)", sim_s / jit_to_s, "x",
                "<= 3", "simulate() with its defaults, warm, same process"),
        ]
    rows += [
        Row(GROUP, "ratio lambdify + solve_ivp / halfpipe", scipy_s / hp_s, "x"),
        Row(GROUP, "one ride: largest relative exit-speed difference", worst, "",
            f"< {AGREEMENT:g}", agree + " m/s" + (f"; {jit_note}" if jit_note else "")),
    ]
    return rows


SWEEP_AXES = ["radius=3:5:20", "v0=8:12:25", "h2=0.9:1.1:20"]  # 10,000 rides


def rhs_cost(model: object = None, repeats: int = 7) -> tuple[float, int]:
    """Seconds per compiled hp_ride_rhs call, from a tight C loop over real states (the
    integrated states of one ride, :data:`~halfpipe_cli.forward.ride.NSTATE` values each, as C
    reads them), frictionless unless ``model`` says."""
    from halfpipe_cli.forward.ride import ExactModel, NativeIntegrator, NativeRide, pad_state
    from halfpipe_cli.forward.simulation import DEFAULT_T_MAX
    from halfpipe_cli.model.pumping import Pumping
    from halfpipe_cli.model.ramps import QuarterPipe

    ramp = QuarterPipe(3.5, 0.0, 0.5)
    pumping = Pumping.named("stand-up", {"h1": 0.7, "h2": 1.0, "y1": 0.0, "y2": 3.0})
    native = NativeRide(ramp, pumping, model or ExactModel(), g=G, mass=70.0, v0=9.0)
    raw = NativeIntegrator().run(native, DEFAULT_T_MAX, "unilateral")
    states = pad_state(raw.y)[raw.segment == 0]
    reps = max(1, 200_000 // len(states))
    states = np.ascontiguousarray(np.tile(states, (reps, 1)))
    out = np.empty_like(states)
    ffi, lib = native.ffi, native.lib
    sp, op = ffi.from_buffer("double[]", states), ffi.from_buffer("double[]", out)
    seconds = best_of(lambda: lib.hp_ride_rhs_many(native.struct, 0, len(states), sp, op),
                      repeats=repeats)
    return seconds / len(states), len(states)


def node_cost(repeats: int = 7) -> float:
    """Seconds per quadrature node (``hp_quad_batch_run``): the ramp, the stand-up law, its
    chain rule, the coefficients A, B and the rates at one point, each timed as a tight C
    loop over the nodes of a quarter pipe and summed."""
    from halfpipe_cli.forward.ride import ExactModel, NativeRide
    from halfpipe_cli.model.pumping import Pumping
    from halfpipe_cli.model.ramps import QuarterPipe
    from halfpipe_cli.native.build import load_model

    ramp = QuarterPipe(3.5, 0.0, 0.5)
    pumping = Pumping.named("stand-up", {"h1": 0.7, "h2": 1.0, "y1": 0.0, "y2": 3.0})
    native = NativeRide(ramp, pumping, ExactModel(), g=G, mass=70.0, v0=9.0)
    ffi, lib = native.ffi, load_model().lib
    n = 100_000
    u = np.linspace(0.0, 3.5 * math.pi / 2, n)
    points = np.empty((n, 6))
    ramp_struct = ffi.addressof(native.struct[0], "ramp")
    lib.hp_ramp_eval_batch(ramp_struct, 0, n, ffi.from_buffer("double[]", u),
                           ffi.from_buffer("double[]", points))
    par = np.array(pumping.native_parameters, dtype=float)
    pump_in = np.ascontiguousarray(np.column_stack([points[:, 1], u]))
    seven = np.ascontiguousarray(np.column_stack([points[:, 2:4], np.ones((n, 5)) * 0.1]))
    six = np.ascontiguousarray(seven[:, :6])
    out = np.empty((n, 8))
    buf = {k: ffi.from_buffer("double[]", v) for k, v in
           {"u": u, "pts": points, "pump": pump_in, "seven": seven, "six": six,
            "out": out, "par": par, "snow": np.array([G, 1e-9, 0.05, 0.003, 0.0])}.items()}
    calls = [
        lambda: lib.hp_ramp_eval_batch(ramp_struct, 0, n, buf["u"], buf["pts"]),
        lambda: lib.hp_pump_standup_batch(n, buf["pump"], buf["par"], buf["out"]),
        lambda: lib.hp_pumping_chain_batch(n, buf["seven"], ffi.NULL, buf["out"]),
        lambda: lib.hp_arc_length_snow_coefficients_batch(n, buf["six"], buf["snow"],
                                                          buf["out"]),
        lambda: lib.hp_arc_length_snow_rates_batch(n, buf["seven"], buf["snow"], buf["out"]),
    ]
    return sum(best_of(call, repeats=repeats) for call in calls) / n


def sweep_rows() -> list[Row]:
    return (_sweep_rows("time", "sweep in time (--ride-method time)")
            + _sweep_rows("auto", "sweep by quadrature (default)"))


def _sweep_rows(ride_method: str, label: str) -> list[Row]:
    from halfpipe_cli.forward import sweep as sweep_module
    from halfpipe_cli.forward.sweep import default_workers, sweep
    from halfpipe_cli.model import ramps as ramps_module

    workers = default_workers()
    sweep(grid_axes=SWEEP_AXES, workers=1, ride_method=ride_method)  # build the module once
    load = os.getloadavg()[0]
    times = {}
    results = {}
    for w in sorted({1, workers}):
        best = math.inf
        for _ in range(3):
            sweep_module._CACHE.clear()  # every timed sweep builds its ramps and checks
            ramps_module._BUILT_RAMPS.clear()
            start = time.perf_counter()
            results[w] = sweep(grid_axes=SWEEP_AXES, workers=w, ride_method=ride_method)
            best = min(best, time.perf_counter() - start)
        times[w] = best
    table = results[workers]
    n = len(table)
    assert results[1].rows == table.rows, "the sweep depends on the number of workers"
    c_alone = _batch_calls_alone(sweep_module, n)
    nfev = sum(table.column("nfev"))
    quadrature = ride_method != "time"
    cost = node_cost() if quadrature else rhs_cost()[0]
    floor_all = nfev * cost / workers
    rate = n / times[workers]
    outcomes: dict[str, int] = {}
    for value in table.column("outcome"):
        outcomes[value] = outcomes.get(value, 0) + 1
    outcome_note = ", ".join(f"{k} {v}" for k, v in sorted(outcomes.items()))
    what = "quadrature nodes" if quadrature else "rhs evaluations"
    rows = [
        Row(GROUP, f"{label}: {n} rides (R x v0 x h2), {workers} processes, rides/s", rate,
            "rides/s", ">= 100000" if quadrature else ">= 10000",
            f"{times[workers]:.3f} s wall, whole sweep() call; " + outcome_note
            + (f"; {table.settings['rides_by_quadrature']} by quadrature" if quadrature
               else "")),
        Row(GROUP, f"{label}: {n} rides, 1 process, rides/s", n / times[1], "rides/s"),
        Row(GROUP, f"{label}: {what} per ride (mean)", nfev / n, "",
            "", "including the events and the peak-load search"),
        Row(GROUP, "one quadrature node (ramp, law, chain rule, A B, rates; C loops)" if quadrature
            else "compiled rhs (hp_ride_rhs, tight C loop)", cost * 1e9, "ns/evaluation"),
        Row(GROUP, f"{label}: floor = {what} x their cost / {workers} cores", floor_all, "s"),
        Row(GROUP, f"{label}: ratio wall time / floor", times[workers] / floor_all, "x", "<= 3"),
        Row(GROUP, f"{label}: ratio 1-process wall time / 1-core floor",
            times[1] / (nfev * cost), "x", "", "the same on one core"),
        Row(GROUP, f"{label}: the C of the rides alone, per ride", c_alone / n * 1e6, "us",
            "", "CPU time of the sweep's batch calls (its chunks, one process; the plan "
            "built): the wall time above less the ramps, checks, rows and pool"),
        Row(GROUP, f"{label}: ratio C alone / 1-core floor", c_alone / (nfev * cost), "x",
            "<= 3"),
    ]
    if quadrature and "ride_s" in _JITCODE:
        rows.append(Row(GROUP, f"{label}: rides/s over JiTCODE's one-core ride rate",
                        rate * _JITCODE["ride_s"], "x", ">= 25",
                        "JiTCODE: one integrate() to the known lip time of one_ride's stiff "
                        "stand-up, a harder ride than the sweep's (its rhs evaluations "
                        "above): this ratio flatters the sweep; rides/s is the target"))
    rows.append(Row(GROUP, "machine load average before the sweep", load, "",
                    "", "other processes share the cores: figures above include their effect"))
    return rows


def _batch_calls_alone(sweep_module, n: int, repeats: int = 3) -> float:
    """CPU seconds of the last sweep's batch calls alone (its plan, prepared and cached
    by ``sweep()``), chunk by chunk in this process, the best of ``repeats``."""
    prepared = next(iter(sweep_module._CACHE.values()))
    best = math.inf
    for _ in range(repeats):
        start = time.process_time()
        for first, count in prepared.parts:
            prepared.run(first, count)
        best = min(best, time.process_time() - start)
    return best


def simulate_rows() -> list[Row]:
    from halfpipe_cli.forward.simulation import simulate

    cli = [sys.executable, "-m", "halfpipe_cli", "simulate", "--quiet"]
    run_command(cli)
    process_s = min(run_command(cli) for _ in range(5))
    scipy_cli = min(run_command(cli + ["--integrator", "scipy"]) for _ in range(5))
    simulate()
    api_native_s = best_of(simulate, repeats=5, number=20)
    api_s = best_of(lambda: simulate(integrator="scipy"), repeats=5)
    start = [sys.executable, "-c", "import halfpipe_cli.cli.commands"]
    startup_s = min(run_command(start) for _ in range(5))
    return [
        Row(GROUP, "halfpipe simulate (default scenario), CLI process", process_s, "s", "",
            "native integrator (the default); Python start-up included"),
        Row(GROUP, "halfpipe simulate --integrator scipy, CLI process", scipy_cli, "s"),
        Row(GROUP, "python -c 'import halfpipe_cli.cli.commands' (start-up alone)", startup_s, "s"),
        Row(GROUP, "simulate() API call, scipy", api_s * 1e3, "ms"),
        Row(GROUP, "simulate() API call, native (the default)", api_native_s * 1e3, "ms", "",
            "trajectory, 801 samples, warnings and checks included"),
    ]


#: Real snow (issue 13, "Speed"): the same one ride and the same sweep, with friction
#: μ 0.05, drag area 0.45 m² (ρ 1.0 kg/m³), incline 18°, and axial speed 0 and 6 m/s.
SNOW = {"friction": 0.05, "drag_area": 0.45, "air_density": 1.0, "incline": 18.0}
SNOW_SPEEDS = (0.0, 6.0)
SNOW_TARGET = 1.5


def _snow_label(axial_speed: float) -> str:
    return (f"mu {SNOW['friction']:g}, C_dA {SNOW['drag_area']:g} m2, incline "
            f"{SNOW['incline']:g} deg, axial speed {axial_speed:g} m/s")


def _interleaved(cases: dict[str, object], rounds: int, once) -> dict[str, list[float]]:
    """Time every case once per round, the cases one after another in each round, so a
    load that comes and goes falls on all of them alike: seconds per case and round."""
    times: dict[str, list[float]] = {k: [] for k in cases}
    for _ in range(rounds):
        for key, case in cases.items():
            times[key].append(once(case))
    return times


def _ratios(times: dict[str, list[float]], key: str, base: str) -> tuple[float, float]:
    """Best against best, and the median of the ratios round by round."""
    import statistics

    pairs = [a / b for a, b in zip(times[key], times[base], strict=True)]
    return min(times[key]) / min(times[base]), statistics.median(pairs)


def snow_ride_rows() -> list[Row]:
    from halfpipe_cli.forward.ride import ExactModel, Snow

    problems = {"frictionless": halfpipe_ride(peak=False)}
    for w0 in SNOW_SPEEDS:
        problems[w0] = halfpipe_ride(peak=False, model=ExactModel(Snow(**SNOW, axial_speed=w0)))
    summaries = {k: p.run() for k, p in problems.items()}
    for key, summary in summaries.items():
        assert summary.reached_lip, (key, summary)
    number, rounds = 20, 41  # short turns, many rounds: a load burst spoils few of them

    def once(problem) -> float:
        start = time.perf_counter()
        for _ in range(number):
            problem.run()
        return (time.perf_counter() - start) / number

    load = os.getloadavg()[0]
    times = _interleaved(problems, rounds, once)
    base = min(times["frictionless"])
    rows = [Row(GROUP, "real snow, one ride: frictionless RideProblem.run() (interleaved)",
                base * 1e3, "ms", "", f"{summaries['frictionless'].nfev} rhs evaluations, "
                f"exit {summaries['frictionless'].exit_speed:.4f} m/s; timed in turn with "
                "the rows below")]
    for w0 in SNOW_SPEEDS:
        s = summaries[w0]
        rows.append(Row(GROUP, f"real snow, one ride: {_snow_label(w0)}", min(times[w0]) * 1e3,
                        "ms", "", f"{s.nfev} rhs evaluations, {problems[w0].native.dimension}"
                        f" states, exit {s.exit_speed:.4f} m/s"))
    for w0 in SNOW_SPEEDS:
        best, median = _ratios(times, w0, "frictionless")
        rows.append(Row(GROUP, f"real snow, one ride: ratio axial speed {w0:g} / frictionless",
                        best, "x", f"<= {SNOW_TARGET:g}", f"best against best of {rounds} rounds; "
                        f"median of the round-by-round ratios {median:.3g}"))
    rows.append(Row(GROUP, "machine load average before the real-snow ride", load, ""))
    return rows


def snow_sweep_rows() -> list[Row]:
    from halfpipe_cli.forward import sweep as sweep_module
    from halfpipe_cli.forward.sweep import default_workers, sweep

    workers = default_workers()
    # Both in the time domain: the inclined snow rides do not qualify for quadrature,
    # and the frictionless ones would otherwise take it (sweep_rows compares the two).
    cases: dict[object, dict] = {"frictionless": {"ride_method": "time"}}
    for w0 in SNOW_SPEEDS:
        cases[w0] = dict(SNOW, axial_speed=w0, ride_method="time")
    results = {k: sweep(grid_axes=SWEEP_AXES, workers=1, **kw) for k, kw in cases.items()}
    rows: list[Row] = []
    load = os.getloadavg()[0]
    for w in sorted({workers, 1}, reverse=True):
        def once(kw, w=w) -> float:
            sweep_module._CACHE.clear()  # every timed sweep builds its ramps and checks
            start = time.perf_counter()
            sweep(grid_axes=SWEEP_AXES, workers=w, **kw)
            return time.perf_counter() - start

        times = _interleaved(cases, 3, once)
        for key, table in results.items():
            n = len(table)
            outcomes: dict[str, int] = {}
            for value in table.column("outcome"):
                outcomes[value] = outcomes.get(value, 0) + 1
            what = "frictionless" if key == "frictionless" else _snow_label(key)
            rows.append(Row(
                GROUP, f"real snow, sweep: {n} rides, {w} process{'es' * (w > 1)}, {what}",
                n / min(times[key]), "rides/s", "", f"{min(times[key]):.3f} s wall; "
                f"{sum(table.column('nfev')) / n:.0f} rhs evaluations per ride; "
                + ", ".join(f"{k} {v}" for k, v in sorted(outcomes.items()))))
        for w0 in SNOW_SPEEDS:
            best, median = _ratios(times, w0, "frictionless")
            rows.append(Row(GROUP, f"real snow, sweep, {w} process{'es' * (w > 1)}: ratio "
                            f"wall time axial speed {w0:g} / frictionless", best, "x",
                            f"<= {SNOW_TARGET:g}", "best against best of 3 rounds; median "
                            f"of the round-by-round ratios {median:.3g}"))
    from halfpipe_cli.forward.ride import ExactModel, Snow

    costs: dict[object, list[float]] = {"frictionless": [], 6.0: []}
    for _ in range(5):  # in turn, as above
        costs["frictionless"].append(rhs_cost(repeats=3)[0])
        costs[6.0].append(rhs_cost(ExactModel(Snow(**SNOW, axial_speed=6.0)), repeats=3)[0])
    rows += [
        Row(GROUP, "real snow: compiled rhs (hp_ride_rhs, tight C loop), frictionless",
            min(costs["frictionless"]) * 1e9, "ns/evaluation", "", "4 states integrated"),
        Row(GROUP, f"real snow: compiled rhs, {_snow_label(6.0)}", min(costs[6.0]) * 1e9,
            "ns/evaluation", "", "8 states integrated"),
        Row(GROUP, "real snow: ratio rhs cost with snow / frictionless",
            min(costs[6.0]) / min(costs["frictionless"]), "x"),
        Row(GROUP, "machine load average before the real-snow sweep", load, "",
            "", "other processes share the cores: figures above include their effect"),
    ]
    return rows


def snow_rows() -> list[Row]:
    return snow_ride_rows() + snow_sweep_rows()


#: The run benchmark (issue 14): a 6-hit run of the superpipe-run preset, native.
RUN_HITS = 6
RUN_TARGET_MS = 20.0


def run_rows(rounds: int = 11) -> list[Row]:
    """A 6-hit ``run()`` beside the sum of 6 single rides of its first climb
    (``simulate`` of the same rider, snow and walls), timed in turn."""
    from halfpipe_cli import run as run_pipe
    from halfpipe_cli import simulate
    settings = {"preset": "superpipe-run", "integrator": "native"}
    result = run_pipe(hits=RUN_HITS, length=1e4, **settings)
    assert len(result.hits) == RUN_HITS, result.outcome

    def whole_run(_) -> float:
        start = time.perf_counter()
        run_pipe(hits=RUN_HITS, length=1e4, **settings)
        return time.perf_counter() - start

    def single_rides(_) -> float:
        start = time.perf_counter()
        for _ in range(RUN_HITS):
            simulate(**settings)
        return time.perf_counter() - start

    times = {"run": [], "rides": []}
    for _ in range(rounds):
        times["run"].append(whole_run(None))
        times["rides"].append(single_rides(None))
    best, median = _ratios(times, "run", "rides")
    return [
        Row(GROUP, f"run: {RUN_HITS} hits of superpipe-run (carved, real snow), native",
            min(times["run"]) * 1e3, "ms", f"<= {RUN_TARGET_MS:g}",
            f"{result.total_time:.3g} s of run, air {result.hits[0].air_height:.2f} m first"),
        Row(GROUP, f"run: {RUN_HITS} single rides (simulate superpipe-run), native",
            min(times["rides"]) * 1e3, "ms", "", "timed in turn with the row above"),
        Row(GROUP, f"run: ratio {RUN_HITS}-hit run / {RUN_HITS} single rides", best, "x", "",
            f"best against best of {rounds} rounds; median {median:.3g}"),
    ]


#: Parts of this module that ``bench/run.py forward:NAME`` runs alone.
SECTIONS = {"ride": one_ride, "sweep": sweep_rows, "simulate": simulate_rows,
            "snow": snow_rows, "snow-ride": snow_ride_rows, "snow-sweep": snow_sweep_rows,
            "run": run_rows}


def run() -> list[Row]:
    return one_ride() + sweep_rows() + snow_rows() + simulate_rows() + run_rows()
