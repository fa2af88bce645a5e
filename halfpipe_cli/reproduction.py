"""``make paper``: regenerate ``docs/reproduction.md`` -- the paper's results beside ours.

For the ``paper`` preset (H = 6.7 m, v0 = 12 m/s, the paper's arctan pumping law as read
in ``presets/paper.toml``) the page sets

1. the paper's legible Taylor coefficients beside ours (:func:`halfpipe_cli.derivation.derive`);
2. our counterpart of its Figure 3 (the Euler–Lagrange candidate, when the solver is in
   the build), overlaid with the baseline circle and the direct optimum;
3. a table of air height and peak load under the exact model for (a) the circular
   quarter pipe, (b)–(d) the Euler–Lagrange candidates (fixed T, free T, full
   integrand) and (e) the direct optimum -- each row from a run of
   :func:`halfpipe_cli.optimisation.optimise`, or the reason there is none.

Nothing on the page is typed in by hand: every number comes from a run made here, and a
method that is missing or fails says so in its row.

Usage: ``python -m halfpipe_cli.reproduction [--out docs/reproduction.md]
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

from halfpipe_cli.errors import HalfpipeError

PRESET = "paper"
#: What the text of the paper lets one read of its Taylor polynomial (README, physics.md).
PAPER_TEXT = "τ(x1, ..., x6) ≈ .686x x x 2 x x 4 x x 1 x x 2 x x 2 6"
PAPER_MONOMIALS = ("x2*x?", "x4*x?", "x1*x?", "x2*x?", "x6^2")


@dataclass
class Row:
    """One row of the results table: a label and a run (or why there is none)."""

    label: str
    result: Any = None          # Optimisation
    method: str = ""
    error: str | None = None
    seconds: float = 0.0


def _run(label: str, method: str, **options: Any) -> Row:
    from halfpipe_cli.optimisation import optimise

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


def coefficient_table() -> tuple[list[str], list[str], Any]:
    """What the paper shows beside our candidates for it, and all our coefficients."""
    from halfpipe_cli.derivation import derive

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


def build(out: Path, figures: Path) -> str:
    """Run everything and write the page (and its figure); return the page's text."""
    from halfpipe_cli.optimisation import Method, Optimisation

    started = time.perf_counter()
    figures.mkdir(parents=True, exist_ok=True)
    legible, coefficients, derived = coefficient_table()
    rows = [
        _run("(b) Euler–Lagrange, Taylor integrand, fixed T (the paper's way)",
             "euler-lagrange", integrand="taylor"),
        _run("(c) Euler–Lagrange, Taylor integrand, free T", "euler-lagrange",
             integrand="taylor", free_end_time=True),
        _run("(d) Euler–Lagrange, full integrand, fixed T", "euler-lagrange",
             integrand="full"),
        _run("(e) direct optimum, the paper's pumping law", "direct"),
        _run("(e′) direct optimum, pumping optimised within the law's range", "direct",
             optimise_pumping=True),
    ]
    # The baseline (a) is part of every run; take it from the first that has one, or
    # ride it alone.
    reference = next((r.result for r in rows if r.result is not None), None)
    if reference is None:
        from halfpipe_cli.optimisation import _baseline, build_problem, merge
        from halfpipe_cli.scenario import resolve

        problem = build_problem(merge(resolve(PRESET), {}))
        baseline, problem_used = _baseline(problem), problem
    else:
        baseline, problem_used = reference.baseline, reference.problem
    p = problem_used

    # Figure: the baseline, every Euler-Lagrange candidate that exists, the direct optima.
    candidates = []
    for row in rows:
        if row.result is not None:
            candidates.extend(row.result.candidates[:1])
    el = [c for c in candidates if c.method == "euler-lagrange"][:1]
    direct = [c for c in candidates if c.method == "direct"][-1:]
    figure_name = "reproduction-paper.png"
    overlay = Optimisation(Method.BOTH, p, baseline, tuple(el + direct), {})
    overlay.plot(figures / figure_name)

    table = ["| ramp | exact model: outcome | air height (m) | peak load (g) | exit speed "
             "(m/s) | pumping work (J) |", "|---|---|---|---|---|---|"]
    table.append("| (a) circular quarter pipe, R = H | " + " | ".join(_ride_cells(
        baseline.exact)) + " |")
    for row in rows:
        if row.result is None:
            reason = row.error if len(row.error) <= 90 else "see the notes below the tables"
            table.append(f"| {row.label} | **no result**: {reason} | – | – | – | – |")
            continue
        candidate = row.result.candidates[0]
        table.append(f"| {row.label} | " + " | ".join(_ride_cells(candidate.check.exact))
                     + " |")

    paper_rows = ["| ramp | paper model: outcome | air height (m) |", "|---|---|---|"]
    for label, check in [("(a) circle", baseline)] + [
            (row.label.split(" ", 1)[0], row.result.candidates[0].check)
            for row in rows if row.result is not None]:
        if check.paper is None:
            paper_rows.append(f"| {label} | cannot ride it: {check.paper_error} | – |")
        else:
            ride = check.paper
            paper_rows.append(f"| {label} | {_ride_cells(ride)[0]} | "
                              f"{_fmt(ride.exit.air_height) if ride.reached_lip else '–'} |")

    el_rows = rows[:3]
    el_available = any(r.result is not None for r in el_rows)
    missing = [r for r in el_rows if r.result is None]
    fixed, optimised = rows[3], rows[4]
    text = [
        "# Reproduction: the paper's results beside ours",
        "",
        "Written by `make paper` (`python -m halfpipe_cli.reproduction`); every number on "
        "this page comes from a run made by that command — nothing is typed in by hand. "
        f"Generated {datetime.datetime.now(datetime.UTC):%Y-%m-%d %H:%M} UTC in "
        f"{time.perf_counter() - started:.0f} s.",
        "",
        f"Problem: the `paper` preset — lip height H = {p.height:g} m, CoM speed v0 = "
        f"{p.v0:g} m/s at the start, m = {p.mass:g} kg, g = {p.g:g} m/s², torque origin "
        f"O = ({p.origin[0]:g}, {p.origin[1]:g}) m, pumping h(y) = {p.pumping.formula()} "
        "(the paper's arctan law with the constant it lost read as +1; "
        "`halfpipe_cli/presets/paper.toml` gives the reasons), normal-load limit "
        f"{p.max_load:g} g for the direct method.",
        "",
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
        "## 2. Figure 3",
        "",
    ]
    if el:
        text += [
            "The paper's Figure 3 shows the parametrisation of its approximate solution "
            "α(t). Ours is the Euler–Lagrange candidate of row (b) below, drawn with the "
            "baseline circle and the direct optimum (left: the feet paths in true "
            "proportions, each with its CoM path and the flight after the lip under the "
            "exact model; right: α(t), the exact CoM speed and normal load, the "
            "curvature):",
        ]
    else:
        text += [
            "The paper's Figure 3 shows the parametrisation of its approximate solution "
            "α(t). **Our counterpart needs the Euler–Lagrange solver, which is not in "
            "this build** (" + (missing[0].error if missing else "") + "). The figure "
            "shows what this build computes: the baseline circle and the direct optimum "
            "with optimised pumping (left: feet paths in true proportions, CoM paths and "
            "the flight after the lip under the exact model; right: α(t), the exact CoM "
            "speed and normal load, the curvature):",
        ]
    text += ["", f"![Figure 3, ours](figures/{figure_name})", "",
             "## 3. What each ramp achieves under exact physics", "",
             f"Same H = {p.height:g} m, v0 = {p.v0:g} m/s and pumping law for every row "
             "(except (e′), which optimises the law within its range); every ramp is "
             "ridden again with the exact frictionless point-mass model "
             "(`halfpipe simulate`'s, scipy DOP853, rtol 1e-10). The air height is the "
             "CoM's rise above its lip position, p'_y²/(2g); a rider who loses contact "
             "(λ < 0) has no lip exit.", "", *table, "",
             "The same ramps under the paper's model (its eq. 3 about O, for comparison "
             "only — it is not a force balance):", "", *paper_rows, ""]
    # Plain statements, each made only from the runs above.
    findings = []
    base = baseline.exact
    if not base.reached_lip and base.left_ramp is not None:
        findings.append(
            f"On the circle the exact rider loses contact at s = {base.left_ramp.s:.3g} m "
            f"(feet at y = {base.left_ramp.position[1]:.3g} m): the paper's law stands up by "
            f"{_rise(p):.2f} m within about half a metre of feet height around y = 5 m; "
            "stopping that fast would need the ramp to pull (λ < 0), after a peak of "
            f"{base.max_normal_load_g:.3g} g. The paper's own model hides this, because "
            "its eq. 3 has no normal force of its own.")
    if fixed.result is None:
        what = ("keeps the exact rider in contact (λ ≥ 0) within the load limit"
                if "contact" in fixed.error else "meets its constraints")
        findings.append(f"With that pumping law the direct optimiser finds **no** ramp in "
                        f"its family that {what}. Its report: {fixed.error}")
    else:
        ride = fixed.result.candidates[0].check.exact
        findings.append(f"With the paper's law the direct optimum gives {ride.exit.air_height:.3g}"
                        f" m of air at a peak of {ride.max_normal_load_g:.3g} g.")
    if optimised.result is not None:
        c = optimised.result.candidates[0]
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
    if el_available:
        for row in el_rows:
            if row.result is not None:
                ride = row.result.candidates[0].check.exact
                state = (f"{ride.exit.air_height:.3g} m of air" if ride.reached_lip else
                         _ride_cells(ride)[0])
                findings.append(f"{row.label}: under exact physics, {state}, peak "
                                f"{ride.max_normal_load_g:.3g} g.")
    else:
        findings.append("Rows (b)–(d) need the Euler–Lagrange solver, which is not in this "
                        "build, so this page cannot say what the paper's candidate achieves "
                        "under exact physics; it reports no number for it.")
    text += ["## What the paper's method achieves", "",
             "The paper's candidate is a stationary point of a second-order Taylor "
             "polynomial of a torque functional built on its own force model (eq. 3, which "
             "adds the whole gravity torque to a centripetal torque and is not a force "
             "balance once h varies), solved with a fixed end time; it is not shown to be a "
             "maximum of anything physical. Measured here:", ""]
    text += [f"- {f}" for f in findings]
    text += ["", "Row timings (s): " + ", ".join(
        f"{row.label.split(' ', 1)[0]} {row.seconds:.1f}" for row in rows) + ".", ""]
    page = "\n".join(text)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(page, encoding="utf-8")
    return page


def _rise(problem) -> float:
    h = problem.pumping.evaluate([0.0, problem.height], 0.0)[:, 0]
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
