"""``make paper``: regenerate ``docs/reproduction.md`` -- the paper's results beside ours.

For the ``paper`` preset (H = 6.7 m, v0 = 12 m/s, the paper's arctan pumping law as read
in ``presets/paper.toml``) the page sets

1. the paper's legible Taylor coefficients beside ours
   (:func:`halfpipe_cli.design.derivation.derive`);
2. the paper's Euler–Lagrange problem as our solver
   (:func:`halfpipe_cli.design.variational.solve_euler_lagrange`) solves it: the end-time rule,
   the expansion point, the conditions kept / implied / dropped / added, or the solver's
   reason where there is no extremal;
3. our counterpart of its Figure 3: the parametrisation α(t) of the Euler–Lagrange
   candidate (Taylor integrand, fixed T -- the paper's way -- and free T), whether or
   not it can be ridden;
4. a table of what each ramp achieves under the exact model: (a) the circular quarter
   pipe, (b)–(d) the Euler–Lagrange candidates (fixed T, free T, full integrand) and (e)
   the direct optimum -- each row from a run of :func:`halfpipe_cli.design.optimisation.optimise`:
   the ride (air height, peak load, exit speed, pumping work), or why the ramp cannot be
   ridden and where, or the solver's reason there is no ramp; then, labelled as a
   different problem, the Euler–Lagrange method where it works (H = 4 m);
5. what the paper's method achieves, in plain statements made from those runs.

Nothing on the page is typed in by hand: every number comes from a run made here, and a
method that fails says so in its row.

Usage: ``python -m halfpipe_cli.report.reproduction [--out docs/reproduction.md]
[--figures docs/figures]``.
"""

from __future__ import annotations

import argparse
import datetime
import math
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from halfpipe_cli.errors import HalfpipeError

PRESET = "paper"
#: What the text of the paper lets one read of its Taylor polynomial (README, physics.md).
PAPER_TEXT = "τ(x1, ..., x6) ≈ .686x x x 2 x x 4 x x 1 x x 2 x x 2 6"
PAPER_MONOMIALS = ("x2*x?", "x4*x?", "x1*x?", "x2*x?", "x6^2")
#: The lip height of the different problem on which the full integrand has extremals
#: (below the pole of the paper's torque at y ≈ 4.9 m, docs/variational.md §7).
LOW_LIP = 4.0

#: Reasons longer than this go below the table, in full.
LONG = 400

FIGURE3 = "reproduction-figure3.png"
OVERLAY = "reproduction-paper.png"
LOW_FIGURE = "reproduction-low-lip.png"


@dataclass
class Row:
    """One row of the results table: a label and a run (or why there is none)."""

    label: str
    result: Any = None          # Optimisation
    method: str = ""
    error: str | None = None
    seconds: float = 0.0

    @property
    def key(self) -> str:
        return self.label.split(" ", 1)[0]

    @property
    def candidate(self) -> Any:
        return None if self.result is None else self.result.candidates[0]


def _run(label: str, method: str, **options: Any) -> Row:
    from halfpipe_cli.design.optimisation import optimise

    started = time.perf_counter()
    try:
        result = optimise(preset=PRESET, method=method, **options)
        return Row(label, result, method, None, time.perf_counter() - started)
    except HalfpipeError as exc:
        return Row(label, None, method, exc.message, time.perf_counter() - started)


def _fmt(value: float | None, digits: int = 4) -> str:
    if value is None or (isinstance(value, float) and not math.isfinite(value)):
        return "–"
    return f"{value:.{digits}g}"


def _ride_cells(ride) -> list[str]:
    if ride.reached_lip:
        outcome = "reaches the lip"
    elif ride.left_ramp is not None:
        outcome = (f"leaves the ramp at s = {ride.left_ramp.s:.3g} m (feet at y = "
                   f"{ride.left_ramp.position[1]:.3g} m): λ < 0")
    else:
        outcome = ride.outcome.value
    air = _fmt(ride.exit.air_height) if ride.reached_lip else "none (no lip exit)"
    return [outcome, air, _fmt(ride.max_normal_load_g), _fmt(ride.exit.speed),
            _fmt(ride.pumping_work)]


def _unrideable_text(failure) -> str:
    """Why (and where) a model cannot ride a ramp, and how far the rider gets."""
    text = f"**cannot be ridden**: {failure.reason}"
    before = failure.before
    if before is not None:
        if before.get("reaches_it"):
            stop = before.get("place")
            text += ("; the exact rider gets there" + (
                f" (t = {stop['t']:.3g} s, where the ride stops: the CoM reaches the centre "
                "of curvature)" if stop is not None and "centre of curvature" in
                before["message"] else ""))
        else:
            text += f"; {before['summary']}"
    return text


def _first_clause(message: str) -> str:
    return message.split("; no result")[0]


def _check_cells(check) -> list[str]:
    """The exact model's cells for a checked ramp: the ride, or why there is none."""
    if check.exact is not None:
        return _ride_cells(check.exact)
    return [_cell(_unrideable_text(check.exact_failure)), "–", "–", "–", "–"]


def coefficient_table() -> tuple[list[str], list[str], Any]:
    """What the paper shows beside our candidates for it, and all our coefficients."""
    from halfpipe_cli.design.derivation import derive

    result = derive(preset=PRESET)
    ours = dict(result.polynomial)

    def nonzero(prefix: str) -> str:
        names = [m for m, c in result.polynomial
                 if c != 0 and "*" in m and prefix in m.split("*")]
        return ", ".join(f"`{m}` = {ours[m]:.4g}" for m in names) or "none"

    hits = _leading_686(result)
    legible = ["| legible in the paper | its coefficient | ours of that form (nonzero) |",
               "|---|---|---|",
               "| the first term, `.686 x? x?` | 0.686…, later digits, sign and power of ten "
               "lost | leading digits 686: " + (", ".join(hits) or "none of ours") + " |"]
    for monomial in ("x2", "x4", "x1", "x2"):
        legible.append(f"| `{monomial}*x?` | lost | {nonzero(monomial)} |")
    legible.append(f"| `x6^2` | lost | `x6^2` = {ours.get('x6^2', 0.0):.4g} |")
    table = ["| monomial | ours |", "|---|---|"]
    table += [f"| `{m}` | {c:.10g} |" for m, c in result.polynomial]
    return legible, table, result


def _leading_686(result) -> list[str]:
    """Our coefficients whose leading digits are 686 (any power of ten)."""
    hits = []
    for monomial, coefficient in result.polynomial:
        if coefficient == 0:
            continue
        digits = f"{abs(coefficient):.6e}".replace(".", "")[:3]
        if digits == "686":
            hits.append(f"`{monomial}` = {coefficient:.6g}")
    return hits


# --- the Euler-Lagrange section --------------------------------------------------------


def _el_summary(row: Row) -> str:
    """One line on what the solver did for a row."""
    if row.result is None:
        return f"{row.key}: **no extremal** — the solver's reason: {row.error}"
    c = row.candidate
    d = c.details
    shape = d.get("shape", {})
    residual = d.get("residual", {})
    text = (f"{row.key}: converged in {d.get('iterations')} Newton iterations on "
            f"{d.get('nodes')} nodes (largest collocation residual "
            f"{_fmt(residual.get('collocation_max'), 2)}, boundary "
            f"{_fmt(residual.get('boundary_max'), 2)}); T = {c.end_time:.5g} s "
            f"({d.get('end_time_rule')}); J = {c.objective:.4g} N m s")
    speed = [c for c in d.get("conditions", {}).get("dropped", [])
             if c["condition"] == "|p'(0)| = v0"]
    if speed and speed[0]["value"] is not None:
        text += (f"; the start speed is dropped (the extremal starts with |p'(0)| − v0 = "
                 f"{speed[0]['value']:+.3g} m/s; the exact ride starts at v0)")
    if shape:
        x, y = shape["x_range"], shape["y_range"]
        text += (f"; feet x in [{_m(x[0])}, {_m(x[1])}] m, y in [{_m(y[0])}, {_m(y[1])}] m, "
                 "feet speed "
                 f"{shape['speed_range'][0]:.3g}–{shape['speed_range'][1]:.3g} m/s, height "
                 f"{'monotone' if shape['height_monotone'] else 'not monotone'}, heading "
                 f"{'monotone' if shape['theta_monotone'] else 'not monotone'}")
    return text + "."


def _m(value: float) -> str:
    """A length to 3 digits, rounding-level values (|v| < 1e-9 m) shown as 0."""
    return "0" if abs(value) < 1e-9 else f"{value:.3g}"


def _conditions_table(rows: list[Row]) -> list[str]:
    """Each condition of the paper's problem and what became of it, per converged row."""
    done = [r for r in rows if r.result is not None
            and r.candidate.details.get("conditions")]
    if not done:
        return []
    names: list[str] = []
    for r in done:
        for status in ("kept", "implied", "dropped", "added"):
            for c in r.candidate.details.get("conditions", {}).get(status, []):
                if c["condition"] not in names:
                    names.append(c["condition"])
    head = "| condition | " + " | ".join(f"{r.key} status | {r.key} value" for r in done) + " |"
    lines = [head, "|---|" + "---|---|" * len(done)]
    for name in names:
        cells = []
        for r in done:
            found = [c for status in ("kept", "implied", "dropped", "added")
                     for c in r.candidate.details.get("conditions", {}).get(status, [])
                     if c["condition"] == name]
            if found:
                c = found[0]
                cells += [c["status"], _fmt(c["value"], 3)]
            else:
                cells += ["–", "–"]
        lines.append(f"| `{_cell(name)}` | " + " | ".join(cells) + " |")
    return lines


def _cell(text: str) -> str:
    """Text for a Markdown table cell: a pipe (even inside code) must be escaped."""
    return text.replace("|", "\\|")


def _condition_reasons(rows: list[Row]) -> list[str]:
    """Why each condition was dropped, implied or added (the solver's own words)."""
    seen: dict[tuple[str, str], str] = {}
    for r in rows:
        if r.result is None:
            continue
        for status in ("implied", "dropped", "added"):
            for c in r.candidate.details.get("conditions", {}).get(status, []):
                seen.setdefault((c["condition"], status), c["reason"])
    return [f"- `{name}` {status} ({reason})" for (name, status), reason in seen.items()]


# --- figures ----------------------------------------------------------------------------


def _condition_short(failure) -> str:
    return {"h-below-radius": "h ≥ 1/κ", "h-positive": "h ≤ 0", "h-finite": "h not finite",
            "path-is-a-ramp": "not a ramp", "ride": "the ride stops"}.get(
        failure.condition, failure.condition)


def _unrideable_time(candidate) -> float | None:
    """The solver time at which the candidate's path reaches the first place the exact
    model cannot ride (from the feet arc length of that place)."""
    failure = candidate.check.exact_failure
    if failure is None or not failure.where or failure.where.get("s") is None:
        return None
    x, y, t = (np.asarray(candidate.path[k], float) for k in "xyt")
    s = np.concatenate([[0.0], np.cumsum(np.hypot(np.diff(x), np.diff(y)))])
    return float(np.interp(failure.where["s"], s, t))


def figure3(rows: list[Row], baseline, problem, path: Path) -> None:
    """Our Figure 3: α(t) of the Taylor candidates (fixed T, free T), their feet paths
    and speeds, ridden or not."""
    import matplotlib

    matplotlib.use("Agg", force=True)
    import matplotlib.pyplot as plt

    styles = [("#d62728", "fixed T (the paper's way)"), ("#9467bd", "free T")]
    shown = [(row, color, name) for row, (color, name) in zip(rows, styles)
             if row.result is not None]
    with plt.rc_context({"font.size": 10.5, "axes.titlesize": 11.5, "legend.fontsize": 9,
                         "axes.grid": True, "grid.alpha": 0.3}):
        fig = plt.figure(figsize=(14.0, 9.5), layout="constrained")
        grid = fig.add_gridspec(2, 2)
        axes = [fig.add_subplot(grid[0, 0]), fig.add_subplot(grid[0, 1])]
        plane = fig.add_subplot(grid[1, 0])
        speed = fig.add_subplot(grid[1, 1])
        base = baseline.exact.trajectory
        for ax, (row, color, name) in zip(axes, shown):
            _figure3_alpha(ax, row, color, name, base, problem)
        for row, color, name in shown:
            _figure3_path(plane, speed, row, color, name, shown.index((row, color, name)))
        _figure3_finish(plane, speed, base, problem)
        fig.suptitle("Figure 3, ours: the Euler-Lagrange candidate alpha(t) of the paper's "
                     f"problem (H = {problem.height:g} m, v0 = {problem.v0:g} m/s, "
                     f"h = {problem.pumping.formula()})")
        fig.savefig(path, dpi=110)
        plt.close(fig)


def _figure3_alpha(ax, row: Row, color: str, name: str, base, problem) -> None:
    """One candidate's α_x(t), α_y(t) beside the circle's exact ride, with the time at
    which exact physics can no longer ride it."""
    c = row.candidate
    t, x, y = (np.asarray(c.path[k]) for k in "txy")
    ax.plot(t, x, color=color, linewidth=2.2, label="alpha_x(t)")
    ax.plot(t, y, color=color, linewidth=2.2, linestyle="-.", label="alpha_y(t)")
    ax.plot(base.t, base.feet_x, color="#555555", linewidth=1.3, label="circle "
            "(exact ride): alpha_x")
    ax.plot(base.t, base.feet_y, color="#555555", linewidth=1.3, linestyle="-.",
            label="circle: alpha_y")
    ax.axhline(problem.height, color="#999999", linewidth=0.8, linestyle="--")
    bad = _unrideable_time(c)
    if bad is not None:
        failure = c.check.exact_failure
        ax.axvline(bad, color="black", linewidth=1.0, linestyle=":")
        ax.annotate(f"exact physics cannot ride it from s = {failure.where['s']:.3g} m"
                    f"\n({_condition_short(failure)}; the solver's t = {bad:.3g} s)",
                    (bad, 0.03), xycoords=("data", "axes fraction"),
                    textcoords="offset points", xytext=(5, 0), fontsize=9)
    ax.set_xlabel("t (s)")
    ax.set_ylabel("feet position (m)")
    ax.set_title(f"{row.key} Taylor integrand, {name}: T = {c.end_time:.4g} s")
    ax.legend(loc="lower left", bbox_to_anchor=(0.0, 0.12), frameon=True,
              framealpha=0.85)


def _figure3_path(plane, speed, row: Row, color: str, name: str, index: int) -> None:
    """One candidate's feet path (a cross where exact physics can no longer ride it; its
    label is the ``index``-th under the cross) and its feet speed against t/T."""
    c = row.candidate
    x, y = np.asarray(c.path["x"]), np.asarray(c.path["y"])
    plane.plot(x, y, color=color, linewidth=2.2, label=f"{row.key} {name}")
    failure = c.check.exact_failure
    if failure is not None and failure.where and "x" in failure.where:
        plane.plot(failure.where["x"], failure.where["y"], marker="X", color=color,
                   markersize=11, markeredgecolor="black", zorder=5)
        plane.annotate(f"{row.key}: {_condition_short(failure)} at s = "
                       f"{failure.where['s']:.2f} m", (failure.where["x"],
                                                       failure.where["y"]),
                       textcoords="offset points", xytext=(-10, -18 - 14 * index),
                       ha="right", fontsize=9, color=color)
    t = np.asarray(c.path["t"])
    speed.semilogy(t / c.end_time, np.hypot(np.gradient(x, t), np.gradient(y, t)),
                   color=color, linewidth=2.0, label=f"{row.key} {name}")


def _figure3_finish(plane, speed, base, problem) -> None:
    """The circle's feet path and speed, the lip height, labels and legends."""
    plane.plot(base.feet_x, base.feet_y, color="#555555", linewidth=2.0,
               label="circle R = H (exact ride until it leaves the ramp)")
    plane.axhline(problem.height, color="#999999", linewidth=0.8, linestyle="--")
    plane.plot([], [], marker="X", color="#777777", linestyle="none",
               markeredgecolor="black", label="first place exact physics cannot ride")
    plane.set_aspect("equal", adjustable="datalim")
    plane.set_xlabel("x (m)")
    plane.set_ylabel("y (m)")
    plane.set_title(f"the feet paths; lip height H = {problem.height:g} m (dashed)")
    plane.legend(loc="lower left", fontsize=8.5)
    speed.semilogy(base.t / base.t[-1], base.ds_dt, color="#555555", linewidth=1.3,
                   label="circle (exact ride, t / its end)")
    speed.set_xlabel("t / T")
    speed.set_ylabel("feet speed |alpha'(t)| (m/s)")
    speed.set_title("how fast the feet must move along each candidate")
    speed.legend(loc="upper left")


# --- the page ----------------------------------------------------------------------------


def build(out: Path, figures: Path) -> str:
    """Run everything and write the page (and its figures); return the page's text."""
    started = time.perf_counter()
    figures.mkdir(parents=True, exist_ok=True)
    legible, coefficients, derived = coefficient_table()
    runs = _run_all()
    _draw_figures(runs, figures)
    text = (_header(runs.problem, started)
            + _coefficients_section(legible, coefficients, derived)
            + _euler_lagrange_section(runs.el) + _figure3_section(runs.el)
            + _exact_section(runs) + _low_lip_section(runs.problem, runs.low)
            + _conclusions_section(runs))
    page = "\n".join(text)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(page, encoding="utf-8")
    return page


@dataclass
class _Runs:
    """Every run the page is made from: the Euler–Lagrange rows (b)–(d′), the direct rows
    (e), (e′), the low-lip rows (f)–(f″), and the baseline circle (a) with its problem."""

    el: list[Row]
    direct: list[Row]
    low: list[Row]
    baseline: Any       # Check of the circle
    problem: Any        # the optimisation Problem of the preset

    @property
    def rows(self) -> list[Row]:
        """The rows of the paper's problem, in table order."""
        return self.el + self.direct


def _run_all() -> _Runs:
    """Run rows (b)–(f″); the baseline (a) comes with every run, or is ridden alone."""
    el_rows = [
        _run("(b) Euler–Lagrange, Taylor integrand, fixed T (the paper's way)",
             "euler-lagrange", integrand="taylor"),
        _run("(c) Euler–Lagrange, Taylor integrand, free T", "euler-lagrange",
             integrand="taylor", free_end_time=True),
        _run("(d) Euler–Lagrange, full integrand, fixed T", "euler-lagrange",
             integrand="full"),
        _run("(d′) Euler–Lagrange, full integrand, free T", "euler-lagrange",
             integrand="full", free_end_time=True),
    ]
    direct_rows = [
        _run("(e) direct optimum, the paper's pumping law", "direct"),
        _run("(e′) direct optimum, pumping optimised within the law's range", "direct",
             optimise_pumping=True),
    ]
    low_rows = [
        _run(f"(f) Euler–Lagrange, full integrand, free T, H = {LOW_LIP:g} m",
             "euler-lagrange", integrand="full", free_end_time=True, height=LOW_LIP),
        _run(f"(f′) Euler–Lagrange, full integrand, fixed T, H = {LOW_LIP:g} m",
             "euler-lagrange", integrand="full", height=LOW_LIP),
        _run(f"(f″) Euler–Lagrange, Taylor integrand, fixed T, H = {LOW_LIP:g} m",
             "euler-lagrange", integrand="taylor", height=LOW_LIP),
    ]
    reference = next((r.result for r in el_rows + direct_rows if r.result is not None), None)
    if reference is not None:
        return _Runs(el_rows, direct_rows, low_rows, reference.baseline, reference.problem)
    from halfpipe_cli.config.scenario import resolve
    from halfpipe_cli.design.optimisation import _baseline, build_problem, merge

    problem = build_problem(merge(resolve(PRESET), {}))
    return _Runs(el_rows, direct_rows, low_rows, _baseline(problem), problem)


def _draw_figures(runs: _Runs, figures: Path) -> None:
    """Figure 3 (the Taylor candidates' α(t)); the ramps under the exact model (the
    circle, the paper's candidate, the direct optima); the low-lip problem."""
    from halfpipe_cli.design.optimisation import Method, Optimisation
    from halfpipe_cli.report.optimise_plots import plot_optimisation

    taylor = runs.el[:2]
    if any(r.result is not None for r in taylor):
        figure3(taylor, runs.baseline, runs.problem, figures / FIGURE3)
    el_first = [r.candidate for r in runs.el[:1] if r.result is not None]
    direct = [r.candidate for r in runs.direct if r.result is not None][-1:]
    overlay = Optimisation(Method.BOTH, runs.problem, runs.baseline,
                           tuple(el_first + direct), {})
    plot_optimisation(overlay, figures / OVERLAY)
    low_done = [r for r in runs.low if r.result is not None]
    if low_done:
        low = low_done[0].result
        plot_optimisation(Optimisation(Method.EULER_LAGRANGE, low.problem, low.baseline,
                                       tuple(low.candidates), {}), figures / LOW_FIGURE)


def _header(p, started: float) -> list[str]:
    """The title, how the page was made, and the problem."""
    return [
        "# Reproduction: the paper's results beside ours",
        "",
        "Written by `make paper` (`python -m halfpipe_cli.report.reproduction`); every number on "
        "this page comes from a run made by that command — nothing is typed in by hand. "
        f"Generated {datetime.datetime.now(datetime.UTC):%Y-%m-%d %H:%M} UTC in "
        f"{time.perf_counter() - started:.0f} s.",
        "",
        f"Problem: the `paper` preset — lip height H = {p.height:g} m, CoM speed v0 = "
        f"{p.v0:g} m/s at the start, m = {p.mass:g} kg, g = {p.g:g} m/s², torque origin "
        f"O = ({p.origin[0]:g}, {p.origin[1]:g}) m, pumping h(y) = {p.pumping.formula()} "
        "(the paper's arctan law with the constant it lost read as +1; "
        "`halfpipe_cli/config/presets/paper.toml` gives the reasons), normal-load limit "
        f"{p.max_load:g} g for the direct method.",
        "",
    ]


def _coefficients_section(legible: list[str], coefficients: list[str], derived) -> list[str]:
    """Section 1: the paper's legible Taylor coefficients beside all of ours."""
    return [
        "## 1. The Taylor coefficients",
        "",
        "The paper prints its second-order Taylor polynomial of the torque τ(x1..x6) as",
        "",
        f"    {PAPER_TEXT}",
        "",
        "In the text we have, only the leading digits `.686` of one coefficient survive, "
        "and the monomials " + ", ".join(f"`{m}`" for m in PAPER_MONOMIALS) + " can be "
        "made out; every other digit, sign and fraction bar is lost, and so are the "
        "paper's mass, origin, expansion point and the constant of its pumping law. No "
        "coefficient can be compared digit for digit. What can be set side by side:",
        "",
        *legible,
        "",
        "Our 28 coefficients (`halfpipe derive --preset paper`; expansion point: the "
        "rider's start on the baseline circle, x = ("
        + ", ".join(f"{v:.6g}" for v in derived.expansion_point) + ") in SI units):",
        "",
        *coefficients,
        "",
        "At this expansion point the feet are at the origin with a horizontal velocity, so "
        "most second-order terms vanish; the paper's lost expansion point need not have "
        "been this one, and its x6² term has no nonzero counterpart here.",
        "",
    ]


def _euler_lagrange_section(el_rows: list[Row]) -> list[str]:
    """Section 2: the paper's Euler–Lagrange problem as the solver solves it."""
    expansion = next((r.candidate.details["details"] for r in el_rows[:2]
                      if r.result is not None
                      and "expansion_point" in r.candidate.details.get("details", {})),
                     None)
    text = [
        "## 2. The paper's Euler–Lagrange problem, solved",
        "",
        "`halfpipe optimise --method euler-lagrange` solves the paper's problem — "
        "maximise J = ∫₀ᵀ τ dt over the feet path α(t), with p(0) = p_start, p'(0) = "
        "(v0, 0), α_y(T) = H, α_x'(T) = 0 and the paper's natural conditions — by its "
        "Euler–Lagrange equations (`halfpipe_cli/design/variational.py`, "
        "`docs/variational.md`: the printed system is singular; the solver uses a "
        "regular reformulation and says what becomes of each condition). Each "
        "converged extremal is then made a ramp (a quintic spline through 801 samples "
        "of α) and ridden under exact physics (section 4).",
        "",
    ]
    if expansion is not None:
        text += [
            "Taylor integrand: the paper's expansion point is lost; ours is "
            f"{_rule(expansion['expansion_rule'])}, a = ("
            + ", ".join(f"{v:.4g}" for v in expansion["expansion_point"])
            + ") in SI units (x1..x6 = α_x, α_y, α_x', α_y', α_x'', α_y''; the start "
            "state, `halfpipe derive`'s point, is degenerate for this problem: the lever "
            "of the centripetal force vanishes there, `docs/variational.md` §4). Its α'' "
            "is the centripetal v²κN alone, without the baseline ride's tangential "
            "deceleration v'T, so the point is near the ride but not on it; with the full "
            "α'' the free-T Taylor problem does not converge. The "
            "order of its Euler–Lagrange system there is "
            f"{expansion['taylor_system']['order']}.",
            "",
        ]
    text += [f"- {_el_summary(r)}" for r in el_rows]
    return text + ["", "What became of the paper's conditions (value: the residual of a "
                   "kept condition, the value at the solution of a dropped one):", "",
                   *_conditions_table(el_rows), "", *_condition_reasons(el_rows), ""]


def _figure3_section(el_rows: list[Row]) -> list[str]:
    """Section 3: our counterpart of the paper's Figure 3, and what row (b) looks like."""
    taylor = el_rows[:2]
    if not any(r.result is not None for r in taylor):
        missing = [r for r in el_rows if r.result is None]
        return ["## 3. Figure 3", "",
                "The paper's Figure 3 plots the parametrisation α(t) of its approximate "
                "solution. We have no counterpart: " + (missing[0].error if missing
                                                         else "") + ".", ""]
    text = [
        "## 3. Figure 3", "",
        "The paper's Figure 3 plots the parametrisation α(t) of its approximate "
        "solution: the extremal of its Taylor polynomial with a fixed end time. Ours "
        "is the same object — row (b), and (c) with a free end time — from the solver, "
        "drawn whether or not exact physics can ride it (top: α_x(t), α_y(t) beside "
        "the feet of the exact ride on the circle; bottom left: the feet paths in true "
        "proportions, a cross where exact physics can no longer ride them; bottom "
        "right: the feet speed |α'(t)| the extremal prescribes):",
        "",
        f"![Figure 3, ours](figures/{FIGURE3})",
        "",
    ]
    b = taylor[0].candidate if taylor[0].result is not None else None
    if b is not None and "shape" in b.details:
        shape = b.details["shape"]
        text += [
            f"The paper's way ends at T = {b.end_time:.4g} s with its feet at x = "
            f"{shape['end']['x']:.3g} m: the lip is "
            + ("behind" if shape["end"]["x"] < 0 else "ahead of")
            + f" the start, the feet dip to y = {shape['y_range'][0]:.3g} m and reach "
            f"{shape['speed_range'][1]:.3g} m/s. "
            + ("Exact physics cannot ride it: " + b.check.exact_failure.reason + "."
               if not b.check.rideable else "Exact physics rides it (section 4)."),
            "",
        ]
    return text


def _exact_table(baseline, rows: list[Row]) -> list[str]:
    """Each ramp of the paper's problem under the exact model; a long reason is cut
    here and given in full below the table."""
    table = ["| ramp | exact model: outcome | air height (m) | peak load (g) | exit speed "
             "(m/s) | pumping work (J) |", "|---|---|---|---|---|---|"]
    table.append("| (a) circular quarter pipe, R = H | " + " | ".join(_ride_cells(
        baseline.exact)) + " |")
    for row in rows:
        if row.result is None:
            reason = row.error if len(row.error) <= LONG else (
                row.error[:LONG].rsplit(" ", 1)[0] + " … (in full below)")
            table.append(f"| {row.label} | **no result**: {_cell(reason)} | – | – | – | – |")
            continue
        table.append(f"| {row.label} | " + " | ".join(_check_cells(row.candidate.check))
                     + " |")
    return table


def _paper_model_table(baseline, rows: list[Row]) -> list[str]:
    """The circle and each ramp with a result under the paper's model."""
    paper_rows = ["| ramp | paper model: outcome | air height (m) |", "|---|---|---|"]
    for label, check in [("(a) circle", baseline)] + [
            (row.key, row.candidate.check) for row in rows if row.result is not None]:
        if check.paper is None:
            paper_rows.append(f"| {label} | cannot ride it: "
                              f"{_cell(_first_clause(check.paper_failure.message))} | – |")
        else:
            ride = check.paper
            paper_rows.append(f"| {label} | {_ride_cells(ride)[0]} | "
                              f"{_fmt(ride.exit.air_height) if ride.reached_lip else '–'} |")
    return paper_rows


def _exact_section(runs: _Runs) -> list[str]:
    """Section 4: what each ramp achieves under exact physics (and the paper's model)."""
    p = runs.problem
    text = ["## 4. What each ramp achieves under exact physics", "",
            f"Same H = {p.height:g} m, v0 = {p.v0:g} m/s and pumping law for every row "
            "(except (e′), which optimises the law within its range); every ramp is "
            "ridden again with the exact frictionless point-mass model "
            "(`halfpipe simulate`'s, scipy DOP853, rtol 1e-10). The air height is the "
            "apex of the CoM's flight above the lip's height, y + p'_y²/(2g) − H; a "
            "rider who loses contact "
            "(λ < 0) has no lip exit. A ramp on which the CoM would have to pass its "
            "centre of curvature (h ≥ 1/κ) cannot be ridden at all: its row says where, "
            "and whether the rider gets that far.", "",
            *_exact_table(runs.baseline, runs.rows), ""]
    for r in runs.rows:
        if r.result is None and len(r.error) > LONG:
            text += [f"{r.key} in full: {r.error}", ""]
    return text + [
        "The circle, the paper's candidate (b) and the direct optimum under the "
        "exact model (left: the feet paths in true proportions with the CoM paths "
        "and flights; right: α(t), the CoM speed and normal load, the curvature and "
        "h):", "", f"![the ramps under exact physics](figures/{OVERLAY})", "",
        "The same ramps under the paper's model (its eq. 3 about O, for comparison "
        "only — it is not a force balance):", "",
        *_paper_model_table(runs.baseline, runs.rows), ""]


def _low_lip_table(low_rows: list[Row]) -> list[str]:
    """The low-lip problem's circle (f₀) and rows (f)–(f″) under the exact model."""
    low_done = [r for r in low_rows if r.result is not None]
    low_table = ["| ramp (H = 4 m) | exact model: outcome | air height (m) | peak load (g) "
                 "| exit speed (m/s) | pumping work (J) |", "|---|---|---|---|---|---|"]
    if low_done:
        low_table.append(f"| (f₀) circular quarter pipe, R = {LOW_LIP:g} m | "
                         + " | ".join(_ride_cells(low_done[0].result.baseline.exact)) + " |")
    for row in low_rows:
        if row.result is None:
            low_table.append(f"| {row.label} | **no result**: {_cell(row.error)} | – | – | "
                             "– | – |")
        else:
            low_table.append(f"| {row.label} | " + " | ".join(
                _check_cells(row.candidate.check)) + " |")
    return low_table


def _low_lip_section(p, low_rows: list[Row]) -> list[str]:
    """The different problem (H = LOW_LIP) on which the Euler–Lagrange method works."""
    text = ["### A different problem, where the Euler–Lagrange method works", "",
            f"**Not the paper's problem**: the same preset with the lip lowered to H = "
            f"{LOW_LIP:g} m, below the pole of the paper's torque at y ≈ 4.9 m "
            "(`docs/variational.md` §7); the pumping law then barely acts (h rises "
            f"{_rise(p, top=LOW_LIP):.3f} m), O stays at ({p.origin[0]:g}, {p.origin[1]:g}) m. "
            "Its own circle is row (f₀).", "", *_low_lip_table(low_rows), ""]
    text += [f"- {_el_summary(r)}" for r in low_rows]
    if any(r.result is not None for r in low_rows):
        text += ["", "Their conditions (the full integrand's singular start adds two and "
                 "implies two, `docs/variational.md` §5):", "", *_conditions_table(low_rows),
                 "", *_condition_reasons(low_rows)]
        text += ["", f"![the H = {LOW_LIP:g} m problem](figures/{LOW_FIGURE})"]
    return text + [""]


def _conclusions_section(runs: _Runs) -> list[str]:
    """Section 5: plain statements, each made only from the runs, and the row timings."""
    text = ["## 5. What the paper's method achieves", "",
            _in_short(runs.el, runs.direct, runs.low), "",
            "The paper's candidate is a stationary point of a second-order Taylor "
            "polynomial of a torque functional built on its own force model (eq. 3, which "
            "adds the whole gravity torque to a centripetal torque and is not a force "
            "balance once h varies), solved with a fixed end time; it is not shown to be a "
            "maximum of anything physical. Measured here:", ""]
    text += [f"- {f}" for f in _findings(runs.problem, runs.baseline, runs.el, runs.direct,
                                         runs.low)]
    return text + ["", "Row timings (s): " + ", ".join(
        f"{row.key} {row.seconds:.1f}" for row in runs.rows + runs.low) + ".", ""]


def _in_short(el_rows: list[Row], direct_rows: list[Row], low_rows: list[Row]) -> str:
    """One paragraph: what the paper's method achieves, from the runs."""
    parts = []
    b = el_rows[0]
    if b.result is None:
        parts.append(f"as the paper ran it (Taylor integrand, fixed T) the method finds no "
                     f"extremal ({b.error})")
    elif not b.candidate.check.rideable:
        failure = b.candidate.check.exact_failure
        where = failure.where or {}
        at = f" {where['s']:.2f} m into the ramp" if "s" in where else ""
        parts.append("as the paper ran it (Taylor integrand, fixed T) the method converges, "
                     "to a stationary point of a polynomial, but exact physics cannot ride "
                     f"the result: {_condition_short(failure)}{at}")
    else:
        ride = b.candidate.check.exact
        parts.append("as the paper ran it (Taylor integrand, fixed T) the method converges "
                     "and exact physics rides the result: " + (
                         f"{ride.exit.air_height:.3g} m of air" if ride.reached_lip
                         else _ride_cells(ride)[0]))
    full = [r for r in el_rows if "full integrand" in r.label]
    if full and all(r.result is None for r in full):
        parts.append("the full functional, which the paper could not solve, has no extremal "
                     "that reaches the lip of this problem (fixed or free T)")
    optimised = direct_rows[-1]
    if optimised.result is not None:
        parts.append("the exact optimiser, choosing the pumping too, reaches the lip with "
                     f"{optimised.candidate.check.exact.exit.air_height:.3f} m of air")
    low = [r for r in low_rows if r.result is not None and r.candidate.check.rideable
           and r.candidate.check.exact.reached_lip]
    gains = [r.result.comparison(r.candidate).get("air_height_gain") for r in low]
    gains = [g for g in gains if g is not None]
    if gains:
        parts.append(f"where the functional has extremals (H = {LOW_LIP:g} m) they are "
                     "ramps that exact physics rides, with between "
                     f"{min(gains):+.3f} and {max(gains):+.3f} m of air against the circle "
                     "of that problem — the functional measures the paper's torque, not "
                     "the air")
    return "**In short:** " + "; ".join(parts) + "."


def _findings(p, baseline, el_rows: list[Row], direct_rows: list[Row], low_rows: list[Row]
              ) -> list[str]:
    """The plain statements of section 5, in order: the circle, the Euler–Lagrange rows,
    the direct rows, the low-lip problem."""
    findings = _circle_findings(p, baseline.exact) + _el_findings(el_rows)
    findings += _direct_findings(p, direct_rows)
    low = [r for r in low_rows if r.result is not None]
    if low:
        findings.append(_low_lip_finding(low))
    return findings


def _circle_findings(p, base) -> list[str]:
    """What the exact rider does on the circle (when they lose contact there)."""
    if base.reached_lip or base.left_ramp is None:
        return []
    return [
        f"On the circle the exact rider loses contact at s = {base.left_ramp.s:.3g} m "
        f"(feet at y = {base.left_ramp.position[1]:.3g} m): the paper's law stands up by "
        f"{_rise(p):.2f} m over the ramp, {_rise(p, 4.75, 5.25):.2f} m of it within the "
        "half metre of feet height around y = 5 m; "
        "stopping that fast would need the ramp to pull (λ < 0), after a peak of "
        f"{base.max_normal_load_g:.3g} g. The paper's own model hides this, because "
        "its eq. 3 has no normal force of its own."]


def _el_findings(el_rows: list[Row]) -> list[str]:
    """One statement per Euler–Lagrange row: no extremal, ridden, or why not."""
    findings = []
    for row in el_rows:
        if row.result is None:
            findings.append(f"{row.label}: the solver finds no extremal — "
                            f"{row.error.split(':')[0]} (its reason in full: section 2).")
            continue
        c = row.candidate
        if c.check.rideable:
            ride = c.check.exact
            state = (f"{ride.exit.air_height:.3g} m of air" if ride.reached_lip else
                     _ride_cells(ride)[0])
            findings.append(f"{row.label}: converged, and exact physics rides it: "
                            f"{state}, peak {ride.max_normal_load_g:.3g} g.")
        else:
            why = _unrideable_text(c.check.exact_failure).split(": ", 1)[1]
            findings.append(f"{row.label}: converged, but exact physics cannot ride it: "
                            f"{why}.")
    return findings


def _direct_findings(p, direct_rows: list[Row]) -> list[str]:
    """What the direct optimum gives with the paper's law, and with the pumping optimised
    (against the bound on the pumping work)."""
    fixed, optimised = direct_rows
    if fixed.result is None:
        what = ("keeps the exact rider in contact (λ ≥ 0) within the load limit"
                if "contact" in fixed.error else "meets its constraints")
        findings = [f"With that pumping law the direct optimiser finds **no** ramp in "
                    f"its family that {what}. Its report: {fixed.error}"]
    else:
        ride = fixed.candidate.check.exact
        findings = [f"With the paper's law the direct optimum gives {ride.exit.air_height:.3g}"
                    f" m of air at a peak of {ride.max_normal_load_g:.3g} g."]
    if optimised.result is not None:
        c = optimised.candidate
        comp = optimised.result.comparison(c)
        findings.append(
            f"Letting the optimiser choose h(s) within the same range [{_hrange(c)}] m and "
            f"|dh/ds| ≤ {c.details['options']['pump_bounds']['rate_limit']:g}, the exact "
            f"rider reaches the lip with {c.check.exact.exit.air_height:.3f} m of air at "
            f"{c.check.exact.max_normal_load_g:.3g} g; its pumping work "
            f"{c.check.exact.pumping_work:.0f} J is {100 * comp['work_efficiency']:.1f} % of "
            f"the bound W = ∫λ dh ≤ {p.max_load:g} mg × (the rises of its h) = "
            f"{comp['work_bound']:.0f} J, which no ramp can beat with that h(s) under this "
            "load limit.")
    return findings


def _low_lip_finding(low: list[Row]) -> str:
    """What the extremals of the low-lip problem give under exact physics, and the
    Legendre condition along the full ones."""
    parts = []
    for r in low:
        c = r.candidate
        comp = r.result.comparison(c)
        if c.check.rideable and c.check.exact.reached_lip:
            gain = comp.get("air_height_gain")
            parts.append(f"{r.key} {c.check.exact.exit.air_height:.3f} m of air at "
                         f"{c.check.exact.max_normal_load_g:.3g} g"
                         + (f" ({gain:+.3f} m against its circle's "
                            f"{comp['baseline_air_height']:.3f} m)" if gain is not None
                            else ""))
        elif c.check.rideable:
            parts.append(f"{r.key} {_ride_cells(c.check.exact)[0]}")
        else:
            parts.append(f"{r.key} cannot be ridden ({c.check.exact_failure.condition})")
    fractions = [r.candidate.details.get("legendre", {}).get("fraction_indefinite")
                 for r in low if r.candidate.details.get("integrand") == "full"]
    fractions = [f for f in fractions if f is not None]
    saddle = ""
    if fractions:
        saddle = (f" The Hessian of τ in (v, θ') is indefinite at "
                  f"{100 * min(fractions):.1f} % or more of their samples "
                  "(a saddle, never a maximum: the Legendre condition fails).")
    return (f"On a different problem, H = {LOW_LIP:g} m, the method works as intended: "
            "the extremals converge and exact physics rides them — " + "; ".join(parts)
            + "." + saddle + " Under exact physics a ramp's shape changes the air only "
            "through the pumping work (`docs/optimise.md`), and the paper's functional "
            "does not measure that work.")


def _rule(text: str) -> str:
    """``default: X`` as ``the default, X``."""
    return "the default, " + text[len("default: "):] if text.startswith("default: ") else text


def _rise(problem, bottom: float = 0.0, top: float | None = None) -> float:
    """How much h rises as the feet go from height ``bottom`` to ``top`` (default: the lip)."""
    h = problem.pumping.evaluate([bottom, problem.height if top is None else top], 0.0)[:, 0]
    return float(h[1] - h[0])


def _hrange(candidate) -> str:
    bounds = candidate.details["options"]["pump_bounds"]
    return f"{bounds['h_min']:.3f}, {bounds['h_max']:.3f}"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default="docs/reproduction.md")
    parser.add_argument("--figures", default="docs/figures")
    args = parser.parse_args(argv)
    build(Path(args.out), Path(args.figures))
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
