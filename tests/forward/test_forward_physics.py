"""The forward problem against the oracles of physics.md §3 (and a few more)."""

from __future__ import annotations

import functools
import math
import re
from pathlib import Path

import _contact_oracle as oracle
import numpy as np
import pytest

from halfpipe_cli.errors import InputError, SolverError
from halfpipe_cli.forward.ride import (
    Contact,
    Curvature,
    ExactModel,
    Gravity,
    NativeIntegrator,
    Outcome,
    PaperModel,
    ScipyIntegrator,
)
from halfpipe_cli.forward.simulation import pumping_violations, ride, simulate
from halfpipe_cli.model.pumping import Pumping
from halfpipe_cli.model.ramps import CurvatureRamp, CurveRamp, QuarterPipe, SplineRamp
from halfpipe_cli.native.build import load_model

G = 9.81
TIGHT = {"scipy": ScipyIntegrator(rtol=1e-11, atol=1e-12),
         "native": NativeIntegrator(rtol=1e-11, atol=1e-12)}
CONSTANT = Pumping.named("none", {"h_const": 0.9})
STAND_UP = Pumping.named("stand-up", {"h1": 0.7, "h2": 1.0, "y1": 0.0, "y2": 3.0})


def _circle_points():
    angle = np.linspace(0.0, math.pi / 2, 30)
    return 3.0 * np.sin(angle) + angle, 3.0 * (1 - np.cos(angle))


RAMPS = {
    "quarter-pipe with junctions": lambda: QuarterPipe(3.5, 1.0, 0.5),
    "blended quarter-pipe": lambda: QuarterPipe(3.5, 1.0, 0.5, blend=0.3),
    "clothoid (curvature ramp)": lambda: CurvatureRamp([0.0, 1.0, 4.0], [[0.0], [0.0, 0.25]]),
    "spline through points": lambda: SplineRamp.from_points(*_circle_points()),
    "curve from formulas": lambda: CurveRamp("u", "u**2/4", (0.0, 3.0)),
}


@pytest.mark.parametrize("integrator", ["scipy", "native"])
@pytest.mark.parametrize("kind", list(RAMPS))
def test_constant_h_conserves_energy_and_exits_at_the_energy_speed(kind, integrator):
    ramp = RAMPS[kind]()
    v0 = 9.0
    result = ride(ramp, CONSTANT, "exact", v0=v0, integrator=TIGHT[integrator])
    assert result.reached_lip and result.outcome is Outcome.LIP
    tr = result.trajectory
    kinetic = 0.5 * result.parameters["rider"]["mass"] * v0**2
    assert np.max(np.abs(tr.energy - tr.energy[0])) / kinetic < 1e-9
    assert abs(result.energy_drift) < 1e-9
    assert abs(result.pumping_work) < 1e-9  # only rounding at the junctions
    rise = result.exit.position[1] - tr.com_y[0]
    assert result.exit.speed == pytest.approx(math.sqrt(v0**2 - 2 * G * rise), rel=1e-9)
    # The apex of the CoM's flight above the lip's height (the lip need not be vertical).
    apex = result.exit.position[1] + result.exit.velocity[1] ** 2 / (2 * G)
    assert result.exit.air_height == pytest.approx(apex - float(ramp.lip().y[0]))


def test_a_spline_through_noisy_points_gets_a_hint_to_smooth():
    # docs/examples/survey.csv: 1 cm of noise; through its points the spline wiggles
    # (kappa -4.8 to 1.03 1/m) and the rider leaves the ramp at once; smoothed, it is a
    # quarter pipe again.
    survey = Path(__file__).resolve().parents[2] / "docs" / "examples" / "survey.csv"
    through = ride(SplineRamp.from_csv(survey), STAND_UP, "exact", v0=9.0)
    hint = {w.code: w for w in through.warnings}["spline-wiggles"]
    assert "smoothing=S fits one" in hint.message and hint.mentions == ("smoothing",)
    assert through.outcome is Outcome.LEFT
    smoothed = ride(SplineRamp.from_csv(survey, smoothing=0.01), STAND_UP, "exact", v0=9.0)
    assert smoothed.reached_lip and not smoothed.warnings
    # A straight survey: kappa is rounding noise of either sign, not wiggles.
    x = np.linspace(0.0, 4.0, 21)
    straight = ride(SplineRamp.from_points(x, 0.3 * x), CONSTANT, "exact", v0=6.0,
                    contact="bilateral")
    assert "spline-wiggles" not in {w.code for w in straight.warnings}


def _quarter_ellipse(a: float, b: float, points: int) -> SplineRamp:
    angle = np.linspace(0.0, math.pi / 2, points)
    return SplineRamp.from_points(a * np.sin(angle), b * (1 - np.cos(angle)))


@pytest.mark.parametrize("integrator", [ScipyIntegrator, NativeIntegrator])
@pytest.mark.parametrize(("ramp", "v0", "rtol"), [
    # Steps across knots: E drifted 70x the tolerance.
    (lambda: RAMPS["spline through points"](), 9.0, 1e-9),
    # Steps longer than a piece (accepted, the error estimate does not hold there): the
    # error was 900x and 70x the tolerance (found by a randomised review of 217 surveys).
    (lambda: _quarter_ellipse(5.92, 2.97, 61), 9.61, 1e-10),
    (lambda: _quarter_ellipse(4.5, 4.5, 30), 9.0, 1e-10),
], ids=["circle-3m-30", "ellipse-61", "circle-4.5m-30"])
def test_a_spline_ramp_is_ridden_to_its_tolerance(integrator, ramp, v0, rtol):
    # The equation of motion holds dkappa/dsigma, only C1 at a quintic spline's knots, so
    # every knot is a junction where the ride restarts and nothing jumps, and each piece
    # is crossed in at least SPLINE_SEGMENT_STEPS steps.
    ramp = ramp()
    assert ramp.segments == len(ramp.breaks) - 1 == len(ramp.junctions) + 1
    result = ride(ramp, CONSTANT, "exact", v0=v0,
                  integrator=integrator(rtol=rtol, atol=rtol / 10))
    tr = result.trajectory
    kinetic = 0.5 * result.parameters["rider"]["mass"] * v0**2
    assert np.max(np.abs(tr.energy - tr.energy[0])) / kinetic < 10 * rtol
    rise = result.exit.position[1] - tr.com_y[0]
    assert result.exit.speed == pytest.approx(math.sqrt(v0**2 - 2 * G * rise), rel=10 * rtol)
    # Nothing jumps at a knot (the ellipse's 9 g is a plausibility warning, not a jump).
    assert not [w for w in result.warnings if not w.code.startswith("rider-")]


def test_normal_force_on_a_circle_is_g_cos_theta_plus_v2_over_r_minus_h():
    radius, h, mass, v0 = 3.5, 0.9, 70.0, 9.0
    result = ride(QuarterPipe(radius), CONSTANT, "exact", v0=v0, mass=mass,
                  integrator=TIGHT["scipy"])
    tr = result.trajectory
    theta = tr.extras["theta"]
    expected = mass * (G * np.cos(theta) + tr.speed**2 / (radius - h))
    assert np.max(np.abs(tr.normal_force - expected)) < 1e-8 * expected.max()
    # At the bottom (the start, theta = 0): m (g + v^2 / (R - h)).
    assert tr.normal_force[0] == pytest.approx(mass * (G + v0**2 / (radius - h)), rel=1e-13)
    assert result.max_normal_load_g == pytest.approx(1 + v0**2 / ((radius - h) * G), rel=1e-9)


def test_quick_stand_up_at_the_bottom_multiplies_the_speed_by_the_radius_ratio():
    radius, h1, h2, v0 = 3.5, 0.6, 1.0, 9.0
    expected = (radius - h1) / (radius - h2)
    errors = []
    for band in (0.04, 0.01, 0.0025):  # feet height over which the rider stands up
        end = radius * math.acos(1 - band / radius)  # the ramp ends where she stands
        ramp = CurvatureRamp([0.0, end], [[1 / radius]])
        pumping = Pumping.named("stand-up", {"h1": h1, "h2": h2, "y1": 0.0, "y2": band})
        result = ride(ramp, pumping, "exact", v0=v0, contact="bilateral",
                      integrator=TIGHT["native"])
        assert result.reached_lip and result.left_ramp is not None  # the ramp had to pull
        assert abs(result.energy_drift) < 1e-8  # W = delta E, even for a 1000 g push
        errors.append(abs(result.exit.speed / v0 - expected))
    assert errors[0] > errors[1] > errors[2]
    assert errors[2] < 2e-3 * expected


@pytest.mark.parametrize("curvature", list(Curvature))
@pytest.mark.parametrize("gravity", list(Gravity))
def test_paper_model_equals_exact_on_a_circle_with_constant_h(curvature, gravity):
    ramp = QuarterPipe(3.5)
    exact = ride(ramp, CONSTANT, ExactModel(), v0=9.0, integrator=TIGHT["scipy"])
    paper = ride(ramp, CONSTANT, PaperModel((0.0, 3.5), curvature, gravity), v0=9.0,
                 integrator=TIGHT["scipy"])
    assert paper.time_to_lip == pytest.approx(exact.time_to_lip, rel=1e-10)
    assert paper.exit.speed == pytest.approx(exact.exit.speed, rel=1e-10)
    assert paper.max_normal_load_g == pytest.approx(exact.max_normal_load_g, rel=1e-9)
    assert abs(paper.energy_drift) < 1e-9


def test_paper_model_departs_from_exact_physics_where_the_paper_is_wrong():
    # With pumping on the circle (O at its centre) the centripetal torque is not real.
    ramp = QuarterPipe(3.5, 0.0, 0.5)
    exact = ride(ramp, STAND_UP, "exact", v0=9.0)
    paper = ride(ramp, STAND_UP, "paper", v0=9.0)
    assert paper.parameters["model"]["origin"] == [0.0, 3.5]
    assert exact.exit.speed - paper.exit.speed > 1.0
    assert abs(exact.energy_drift) < 1e-9 and paper.energy_drift < -0.1
    assert "paper-energy" in {w.code for w in paper.warnings}
    # With constant h, eq. 3 as printed double-counts gravity on the flat and the vert;
    # the text's reading (tangential gravity only) is exact there for any origin.
    ramp = QuarterPipe(3.5, 1.0, 0.5)
    exact = ride(ramp, CONSTANT, "exact", v0=9.0)
    full = ride(ramp, CONSTANT, PaperModel((1.0, 3.5)), v0=9.0)
    tangential = ride(ramp, CONSTANT, PaperModel((-2.0, 6.0), gravity=Gravity.TANGENTIAL),
                      v0=9.0)
    assert full.exit.speed - exact.exit.speed > 0.3
    assert tangential.exit.speed == pytest.approx(exact.exit.speed, rel=1e-9)


def test_rider_leaves_a_convex_bump_where_v2_kappa_exceeds_g_cos_theta():
    rho, h, v0 = 5.0, 0.9, 2.0
    crest = CurveRamp(f"{rho}*sin(u)", f"{rho}*cos(u)", (0.0, 1.2))
    result = ride(crest, CONSTANT, "exact", v0=v0, integrator=TIGHT["native"])
    assert not result.reached_lip and result.outcome is Outcome.LEFT
    radius = rho + h  # the CoM moves on a circle of this radius
    angle = math.acos((v0**2 / (G * radius) + 2) / 3)
    assert result.left_ramp.s == pytest.approx(rho * angle, rel=1e-8)
    assert result.left_ramp.position == pytest.approx((rho * math.sin(angle),
                                                       rho * math.cos(angle)), rel=1e-8)
    assert result.exit.speed**2 / radius == pytest.approx(G * math.cos(angle), rel=1e-8)
    # Just before, v^2 kappa_p < g cos theta: the ramp still pushed.
    tr = result.trajectory
    assert np.all(tr.normal_force[:-1] > 0)
    # A shorter crest is ridden to its end.
    short = CurveRamp(f"{rho}*sin(u)", f"{rho}*cos(u)", (0.0, 0.6))
    assert ride(short, CONSTANT, "exact", v0=v0).reached_lip


@pytest.mark.parametrize("pumping", [
    Pumping.named("none"), Pumping.named("paper", {"offset": 1.0, "y_mid": 2.0,
                                                   "steepness": 1.0, "amplitude": 0.5}),
    STAND_UP,
    Pumping.from_expression("0.8 + 0.1*tanh(2*(y - 1.5))"),
    Pumping.from_expression("0.75 + 0.2*atan(s - 2)/pi"),
    Pumping.from_expression("0.7 + 0.05*y + 0.02*s"),
], ids=["none", "paper", "stand-up", "h(y)", "h(s)", "h(y, s)"])
def test_pumping_work_equals_the_energy_gain(pumping):
    result = ride(QuarterPipe(3.5, 1.0, 0.0), pumping, "exact", v0=9.0,
                  integrator=TIGHT["native"])
    tr = result.trajectory
    assert result.reached_lip
    assert result.pumping_work == pytest.approx(tr.energy[-1] - tr.energy[0], rel=1e-8,
                                                abs=1e-7)
    kinetic = 0.5 * 70.0 * 81.0
    assert np.max(np.abs(tr.energy - tr.energy[0] - tr.pumping_work)) / kinetic < 1e-9


def test_junction_keeps_the_tangential_com_velocity_and_counts_the_impulse_work():
    # Standing up across the arc -> vert junction: the CoM path has a corner there.
    pumping = Pumping.named("stand-up", {"h1": 0.7, "h2": 1.0, "y1": 2.0, "y2": 4.5})
    result = ride(QuarterPipe(3.5, 1.0, 1.5), pumping, "exact", v0=10.0,
                  contact="bilateral", integrator=TIGHT["scipy"])
    tr = result.trajectory
    junction_rows = np.flatnonzero(np.diff(tr.segment) == 1)
    rows = [i for i in junction_rows if tr.t[i] == tr.t[i + 1] and tr.feet_y[i] > 3.0]
    assert len(rows) == 1
    i = rows[0]
    assert tr.com_vy[i + 1] == pytest.approx(tr.com_vy[i], rel=1e-14)  # along T = (0, 1)
    assert tr.com_vx[i + 1] != pytest.approx(tr.com_vx[i], rel=1e-3)   # the corner
    assert "junction-corner" in {w.code for w in result.warnings}
    assert abs(result.energy_drift) < 1e-9
    # Where h_sigma = 0 at a junction the whole CoM velocity is continuous.
    plain = ride(QuarterPipe(3.5, 1.0, 0.5), STAND_UP, "exact", v0=9.0)
    tr = plain.trajectory
    for i in np.flatnonzero((np.diff(tr.segment) == 1) & (np.diff(tr.t) == 0)):
        assert (tr.com_vx[i + 1], tr.com_vy[i + 1]) == pytest.approx(
            (tr.com_vx[i], tr.com_vy[i]), rel=1e-13, abs=1e-13)
        assert tr.ds_dt[i + 1] != tr.ds_dt[i]  # sigma' jumps with 1 - h kappa
    assert not plain.warnings


def test_blended_junctions_converge_to_the_junction_rule():
    sharp = ride(QuarterPipe(3.5, 1.0, 0.5), STAND_UP, "exact", v0=9.0,
                 integrator=TIGHT["native"])
    errors = []
    for blend in (0.4, 0.2, 0.1, 0.05):
        blended = ride(QuarterPipe(3.5, 1.0, 0.5, blend=blend), STAND_UP, "exact", v0=9.0,
                       integrator=TIGHT["native"])
        errors.append((abs(blended.exit.speed - sharp.exit.speed),
                       abs(blended.time_to_lip - sharp.time_to_lip)))
        # kappa is continuous at the ends of a blend: no corner to warn of
        assert "junction-corner" not in {w.code for w in blended.warnings}
    for (speed_a, time_a), (speed_b, time_b) in zip(errors, errors[1:]):
        assert speed_a / speed_b > 3.0 and time_a / time_b > 3.0  # O(blend^2)
    assert errors[-1][0] < 1e-4 and errors[-1][1] < 1e-4


def test_integrators_agree():
    for model in ("exact", "paper"):
        for ramp in (QuarterPipe(3.5, 1.0, 0.5), CurveRamp("u", "u**2/4", (0.0, 3.0))):
            # On the gentle parabola the stand-up would throw the rider off: let the ramp
            # pull there, which also runs the non-terminal leave event of both.
            curve = isinstance(ramp, CurveRamp)
            model_object = PaperModel((0.0, 4.0)) if model == "paper" and curve else model
            contact = "bilateral" if curve else "unilateral"
            a = ride(ramp, STAND_UP, model_object, v0=9.0, integrator=ScipyIntegrator(),
                     contact=contact)
            b = ride(ramp, STAND_UP, model_object, v0=9.0, integrator=NativeIntegrator(),
                     contact=contact)
            assert a.reached_lip and b.reached_lip
            assert (a.left_ramp is None) == (b.left_ramp is None) == (not curve)
            if curve:
                assert b.left_ramp.time == pytest.approx(a.left_ramp.time, rel=1e-9)
                assert b.left_ramp.s == pytest.approx(a.left_ramp.s, rel=1e-9)
            assert b.time_to_lip == pytest.approx(a.time_to_lip, rel=1e-9)
            assert b.exit.speed == pytest.approx(a.exit.speed, rel=1e-8)
            assert b.pumping_work == pytest.approx(a.pumping_work, rel=1e-8)
            assert b.max_normal_load_g == pytest.approx(a.max_normal_load_g, rel=1e-8)


def test_stalling_rider_stops_at_the_energy_height():
    result = ride(QuarterPipe(3.5, 0.0, 0.5), CONSTANT, "exact", v0=5.0)
    assert result.stalled and not result.reached_lip and result.time_to_lip is None
    assert result.exit.speed < 1e-9
    assert result.exit.position[1] == pytest.approx(0.9 + 25.0 / (2 * G), rel=1e-9)


@pytest.mark.parametrize("integrator", ["scipy", "native"])
@pytest.mark.parametrize(("flat", "vert", "v0", "rtol"), [
    (0.0, 1.5, 9.0, 1e-10), (0.0, 1.0, 9.0, 1e-11), (0.0, 1.2, 9.0, 1e-10),
    (0.0, 3.0, 10.6, 1e-10), (0.0, 1.5, 9.32, 1e-10), (0.0, 1.5, 9.0, 1e-9),
    (2.0, 1.5, 8.98, 1e-9)])
def test_a_slow_lip_at_the_top_of_a_long_vertical_is_not_stepped_over(flat, vert, v0, rtol,
                                                                       integrator):
    # Constant h on the vertical is free fall: no truncation error, so the integrator's
    # steps grow long and one can go up past the lip and back (the first fix, without
    # the step cap, still missed the 9.32 m/s and the 1e-9 cases: a 3.5 s step). The
    # rider must still reach the lip, at the energy speed.
    options = {"scipy": ScipyIntegrator, "native": NativeIntegrator}[integrator]
    result = ride(QuarterPipe(3.5, flat, vert), CONSTANT, "exact", v0=v0,
                  integrator=options(rtol=rtol, atol=1e-12))
    assert result.reached_lip and not result.stalled
    lip_height = 3.5 + vert
    assert result.exit.position[1] == pytest.approx(lip_height, abs=1e-9)
    # Energy: v_exit^2 = v0^2 - 2 g dy to 1e-8 of v0^2 (a slow exit amplifies the relative
    # error of the speed itself by v0^2/v_exit^2, 400x at 0.45 m/s).
    assert result.exit.speed**2 == pytest.approx(v0**2 - 2 * G * (lip_height - 0.9),
                                                 abs=1e-8 * v0**2)
    assert result.trajectory.s[-1] <= result.parameters["ramp"]["length"] + 1e-9


def test_a_ramp_heading_left_puts_the_rider_under_it_and_says_so():
    result = ride(CurveRamp("-u", "u**2/4", (0.0, 3.0)), CONSTANT, "exact", v0=8.0)
    warning = {w.code: w for w in result.warnings}["under-the-ramp"]
    assert "mirror it" in warning.message
    # Physically the ramp would have to pull: the rider leaves it at once.
    assert result.left_ramp is not None and result.left_ramp.s == pytest.approx(0.0)
    mirrored = ride(CurveRamp("u", "u**2/4", (0.0, 3.0)), CONSTANT, "exact", v0=8.0)
    assert "under-the-ramp" not in {w.code for w in mirrored.warnings}


def test_time_limit_is_a_warning_not_a_result_past_it():
    result = ride(QuarterPipe(3.5, 0.0, 0.5), CONSTANT, "exact", v0=9.0, t_max=0.1)
    assert result.outcome is Outcome.TIME_LIMIT and not result.reached_lip
    assert result.trajectory.t[-1] == pytest.approx(0.1)
    assert [w.code for w in result.warnings] == ["time-limit"]
    # Still on the ramp: no air height (the speed is still the state at t_max).
    assert result.exit.air_height is None and result.exit.vertical_speed > 0
    from halfpipe_cli.forward.batch import RideProblem

    summary = RideProblem(QuarterPipe(3.5, 0.0, 0.5), CONSTANT, ExactModel(), v0=9.0,
                          t_max=0.1).run()
    assert summary.outcome == "time-limit" and summary.air_height is None


@pytest.mark.parametrize("integrator", [ScipyIntegrator(), NativeIntegrator()])
def test_faults_are_solver_errors_without_a_result(integrator):
    nan_later = Pumping.from_expression("0.9 + 1e-9*sqrt(2 - s)")
    with pytest.raises(InputError, match="not finite at s = 2"):
        ride(QuarterPipe(3.5, 0.0, 0.5), nan_later, "exact", v0=9.0)
    with pytest.raises(SolverError, match="not finite|non-finite") as caught:
        ride(QuarterPipe(3.5, 0.0, 0.5), nan_later, "exact", v0=9.0, integrator=integrator,
             check=False)
    assert "no result" in caught.value.message and "feet at" in caught.value.message
    # The paper model's origin on the CoM's line up the vert: R x P_sigma -> 0.
    with pytest.raises(SolverError, match="R x P_sigma") as caught:
        ride(QuarterPipe(3.5, 0.0, 2.0), CONSTANT, PaperModel((2.6, 10.0)), v0=9.0,
             integrator=integrator)
    assert "feet at" in caught.value.message


@pytest.mark.parametrize("h, message", [("4", "not below the radius of curvature"),
                                        ("0.5 - y", "not positive")])
def test_pumping_must_keep_the_com_between_the_feet_and_the_centre(h, message):
    with pytest.raises(InputError, match=message):
        ride(QuarterPipe(3.5, 0.0, 0.5), Pumping.from_expression(h), "exact", v0=9.0)


def test_paper_presets_warn_where_the_approximation_fails():
    result = simulate(preset="paper", model="paper")["paper"]
    codes = {w.code for w in result.warnings}
    assert {"paper-h-sigma", "paper-rho-p", "paper-energy"} <= codes
    warning = next(w for w in result.warnings if w.code == "paper-h-sigma")
    assert warning.s[0] < warning.s[1] and 4.5 < warning.position[1] < 5.5
    # The paper's arctan stand-up is so quick that the exact rider is thrown off.
    exact = simulate(preset="paper")["exact"]
    assert exact.left_ramp is not None and 4.5 < exact.left_ramp.position[1] < 5.5


def test_bilateral_contact_goes_on_and_says_so():
    pumping = Pumping.named("stand-up", {"h1": 0.6, "h2": 1.0, "y1": 0.05, "y2": 0.6})
    stop = ride(QuarterPipe(3.5, 0.0, 0.5), pumping, "exact", v0=9.0)
    leaves = oracle.leave_circle(3.5, oracle.stand_up(0.6, 1.0, 0.05, 0.6), 9.0)
    assert stop.outcome is Outcome.LEFT and stop.left_ramp.s == pytest.approx(leaves.s, abs=1e-7)
    assert stop.exit.speed == pytest.approx(stop.trajectory.speed[-1])
    go = ride(QuarterPipe(3.5, 0.0, 0.5), pumping, "exact", v0=9.0, contact=Contact.BILATERAL)
    assert go.reached_lip and go.left_ramp.time == pytest.approx(stop.left_ramp.time)
    assert "bilateral" in {w.code for w in go.warnings}


def _curvature_steps(pieces: int) -> CurvatureRamp:
    """``pieces`` curvature steps up a 90 degree turn: pieces - 1 junctions."""
    breaks = np.linspace(0.0, 5.6, pieces + 1)
    kappa = [[(math.pi / 2) / 5.6 * (1 + 0.2 * (-1) ** i)] for i in range(pieces)]
    return CurvatureRamp(breaks, kappa)


def test_many_junctions_ride_with_both_integrators_and_too_many_are_refused_by_native():
    ramp = _curvature_steps(80)
    assert len(ramp.junctions) == 79
    for integrator in TIGHT.values():
        result = ride(ramp, CONSTANT, "exact", v0=9.0, integrator=integrator)
        rise = result.exit.position[1] - 0.9
        assert result.exit.speed == pytest.approx(math.sqrt(81 - 2 * G * rise), rel=1e-9)
    limit = int(load_model().lib.HP_RIDE_MAX_SEGMENTS)
    with pytest.raises(InputError, match=f"at most {limit} segments"):
        ride(_curvature_steps(limit + 1), CONSTANT, "exact", v0=9.0,
             integrator=NativeIntegrator())


# --- corners and kinks: where a formula (abs, min, max, atan2) is not smooth ------------

R_KINK, H_SLOPE = 3.5, 0.1
# On the default quarter pipe (R 3.5 m, no flat) the feet reach y on the arc where
# sin(theta) = sqrt(1 - (1 - y/R)^2); h = c + H_SLOPE*f(y) has h_sigma = H_SLOPE*f'(y)*sin.


def _sin_at(y: float) -> float:
    return math.sqrt(1 - (1 - y / R_KINK) ** 2)


@pytest.mark.parametrize(("h", "y_kink", "slopes"), [
    ("max(0.7, 0.7 + 0.1*(y - 1))", 1.0, (0.0, 1.0)),     # starts standing at once: a push
    ("0.9 + 0.1*abs(y - 1)", 1.0, (-1.0, 1.0)),           # crouch then stand: a push
])
def test_a_kink_of_h_is_ridden_with_its_impulse_and_energy_stated(h, y_kink, slopes):
    """At a kink h_sigma jumps; only the normal CoM velocity can jump (an impulse along N),
    so sigma' is continuous, the impulse is m sigma' dh_sigma and its work is
    m/2 sigma'^2 (h_sigma+^2 - h_sigma-^2): exactly the E - W the ride's energy books show."""
    result = simulate(h=h, integrator="native", rtol=1e-11, atol=1e-12, vert=0.0)
    ride_ = result.ride
    kinks = [w for w in ride_.warnings if w.code == "pumping-kink"]
    assert len(kinks) == 1
    kink = kinks[0]
    before, after = (H_SLOPE * k * _sin_at(y_kink) for k in slopes)
    assert kink.position[1] == pytest.approx(y_kink, abs=1e-9)
    assert f"jumps from {before:.4g} to {after:.4g}" in kink.message
    tr = ride_.trajectory
    speed = float(np.interp(kink.s[0], tr.s, tr.ds_dt))
    impulse = 70.0 * speed * (after - before)
    stated = float(re.search(r"impulse of ([-+.e\d]+) N s", kink.message).group(1))
    assert stated == pytest.approx(impulse, rel=1e-3) and impulse > 0
    energy = 0.5 * 70.0 * speed**2 * (after**2 - before**2)
    drift_joules = ride_.energy_drift * 0.5 * 70.0 * 9.0**2
    assert kink.energy == pytest.approx(energy, rel=1e-6, abs=1e-6)
    assert drift_joules == pytest.approx(energy, rel=1e-4, abs=1e-6)


def test_a_kink_exactly_at_a_junction_is_counted_once():
    # Survey points every 0.25 m of height: a knot, hence a junction, exactly at y = 2,
    # where both segments found the kink (energy counted twice in exact-energy).
    heights = np.linspace(0.0, 4.0, 17)
    angle = np.arccos(1 - heights / 4.0)
    ramp = SplineRamp.from_points(4.0 * np.sin(angle), heights)
    assert any(abs(y - 2.0) < 1e-12 for y in ramp.evaluate(np.array(ramp.junctions)).y)
    push = ride(ramp, Pumping.from_expression("max(0.7, 0.7 + 0.1*(y - 2))"), "exact",
                v0=10.0, integrator=NativeIntegrator(rtol=1e-11, atol=1e-12))
    kinks = [w for w in push.warnings if w.code == "pumping-kink"]
    assert len(kinks) == 1
    drift_joules = push.energy_drift * 0.5 * 70.0 * 10.0**2
    assert drift_joules == pytest.approx(kinks[0].energy, rel=1e-4)
    pull = Pumping.from_expression("min(0.9, 0.7 + 0.1*y)")
    assert [v.condition for v in pumping_violations(ramp, pull)] == ["h-kink-pull"]


def test_a_kink_that_needs_a_pull_is_refused_with_unilateral_contact():
    h = "min(0.9, 0.7 + 0.1*y)"  # stops standing at once at y = 2
    with pytest.raises(InputError) as error:
        simulate(h=h, vert=0.0)
    message = str(error.value)
    before = H_SLOPE * _sin_at(2.0)
    assert f"drops at once from {before:.4g} to 0" in message and "thrown off" in message
    bilateral = simulate(h=h, vert=0.0, contact="bilateral").ride
    kink = next(w for w in bilateral.warnings if w.code == "pumping-kink")
    assert "a pull" in kink.message and kink.energy < 0


@pytest.mark.parametrize("h", [
    "0.5 + 0.5*(atan(400*(y - 0.02))/pi + 0.5)",   # sharp but smooth (the bench's law)
    "0.8 + 0.1*tanh(50*(y - 1))",
    "0.7 + 0.1*sqrt((y - 1)**2 + 1e-4)",           # a kink rounded over 1 cm
])
def test_sharp_smooth_laws_are_not_kinks(h):
    from halfpipe_cli.forward.simulation import pumping_kinks

    ramp = QuarterPipe(3.5, 0.0, 0.5)
    assert pumping_kinks(ramp, Pumping.from_expression(h)) == []


def test_h_that_jumps_is_refused():
    with pytest.raises(InputError, match="jumps from 0.7686 to 0.8314 m.*h must be continuous"):
        simulate(h="0.8 + 0.01*atan2(y - 1, -1)")  # the branch cut at y = 1: a 2 pi jump


@pytest.mark.parametrize(("y", "turn", "why"), [
    ("abs(u - 1)", "+90", "concave corner"),
    ("-abs(u - 1)", "-90", "convex corner"),
    ("max(0, u - 1)", "+45", "concave corner"),
])
def test_a_curve_with_a_corner_is_refused(y, turn, why):
    with pytest.raises(InputError, match=f"corner at u = 1 .*turns by {re.escape(turn)} "
                                         f"degrees.*{why}"):
        CurveRamp("u", y, (0.0, 3.0))


@pytest.mark.parametrize("y", ["sqrt((u - 1)**2 + 1)", "u**2/4 + 0.2*tanh(40*(u - 1))"])
def test_a_rounded_or_sharp_but_smooth_curve_is_a_ramp(y):
    CurveRamp("u", y, (0.0, 3.0))


def test_a_curve_that_jumps_is_refused():
    with pytest.raises(InputError, match="not continuous at u = 1: y jumps"):
        CurveRamp("u", "u**2/4 + 0.01*atan2(u - 1, -1)", (0.0, 3.0))


@pytest.mark.parametrize(("h", "smooth"), [
    ("0.8 + 0.2*tanh(y - 1)", True), ("0.8 + 0.1*y**2 - 0.01*y**-1", True),
    ("0.9 + 0.1*abs(y - 1)", False), ("0.9 + 0.1*sqrt((y - 1)**2)", False),
    ("0.9 + 0.1*(y + 1)**0.5", False), ("min(0.9, 0.7 + y)", False),
])
def test_only_formulas_that_may_have_kinks_are_searched(h, smooth):
    """The kink search runs unless the formula's form rules kinks out; a kink hidden in a
    smooth-looking function (sqrt of a square) is still found."""
    pumping = Pumping.from_expression(h)
    assert pumping.smooth is smooth
    if h == "0.9 + 0.1*sqrt((y - 1)**2)":
        from halfpipe_cli.forward.simulation import pumping_kinks

        (kink,) = pumping_kinks(QuarterPipe(3.5, 0.0, 0.5), pumping)
        assert kink.y == pytest.approx(1.0, abs=1e-9)
        assert kink.size == pytest.approx(0.2 * math.sqrt(1 - (1 - 1 / 3.5) ** 2), rel=1e-6)
    assert Pumping.named("stand-up").smooth and Pumping.named("paper").smooth


# A stand-up that ends on the arc: lambda dips just below zero and recovers within one
# integrator step, so neither step end shows the loss of contact; this ride and its
# neighbour one unit in the last place away once went opposite ways.
DIP = {"radius": 3.3157894736842106, "v0": 9.833333333333334, "h2": 1.0263157894736843}


@functools.cache
def _dip_leaves() -> oracle.Leave:
    """Where the DIP rider leaves, from the polar-coordinate derivation."""
    return oracle.leave_circle(DIP["radius"], oracle.stand_up(0.7, DIP["h2"], 0.0, 3.0),
                               DIP["v0"])


def _primary_search_found_it(result) -> bool:
    """The in-step search found the loss of contact on the first integration (the
    samples' last check, which rides again with short steps, was not needed)."""
    return "contact-resolved" not in {w.code for w in result.warnings}


@pytest.mark.parametrize("integrator", ["scipy", "native"])
@pytest.mark.parametrize("nudge", [0, 1])
def test_a_brief_loss_of_contact_inside_one_step_is_found(integrator, nudge):
    values = {k: float(np.nextafter(v, 0.0)) if nudge else v for k, v in DIP.items()}
    result = simulate(radius=values["radius"], v0=values["v0"],
                      pump_params={"h2": values["h2"]}, integrator=integrator).ride
    assert result.outcome is Outcome.LEFT and _primary_search_found_it(result)
    assert result.left_ramp.s == pytest.approx(_dip_leaves().s, abs=1e-8)
    assert result.left_ramp.time == pytest.approx(_dip_leaves().t, abs=1e-9)
    # Up to there the ramp pushes: lambda >= -tolerance at every sample.
    tr = result.trajectory
    assert np.min(tr.normal_force / (70.0 * G)) >= -1e-9 - 1e-12  # the root, to rounding


@pytest.mark.parametrize("integrator", ["scipy", "native"])
def test_no_ride_reaches_the_lip_through_a_loss_of_contact(integrator):
    """The invariant behind the event: with unilateral contact a ride that ends at the lip
    never had lambda < 0 (checked on its samples and the dense peak-free grid)."""
    for radius in (3.2, 3.3158, 3.45):
        for h2 in np.linspace(1.0, 1.05, 11):
            result = simulate(radius=radius, v0=9.8, pump_params={"h2": float(h2)},
                              integrator=integrator).ride
            if result.reached_lip:
                lam = result.trajectory.normal_force / (70.0 * G)
                assert np.min(lam) >= -1e-9 - 1e-12, (radius, h2)


# Ways a loss of contact can hide from the step ends: a quick crouch on the vert (the
# steps there do not follow the pumping: kappa = 0), a loss of contact in a last step
# that a stall cut short (scipy), a dip from between 1 g and 2 g within one
# loose-tolerance step (the in-step search looks where an end is below 2 g), and one from
# far above 2 g (only the samples' last check sees it, and rides again with short steps).
# Where each rider leaves comes from the polar-coordinate oracle.
LOSSES = {
    "crouch on the vert": (
        {"radius": 2.412, "flat": 1.707, "vert": 1.952, "pump": "stand-up",
         "pump_params": {"h1": 0.515, "h2": 0.344, "y1": 2.637, "y2": 2.966}, "v0": 9.635},
        lambda: oracle.leave_vert(2.412, 1.707, 1.952,
                                  oracle.stand_up(0.515, 0.344, 2.637, 2.966), 9.635)),
    "last step cut short by a stall": (
        {"radius": 3.428, "flat": 0.0, "vert": 0.0, "h": "0.9 + 0.2*atan(1.5*(y - 1.4))/pi",
         "v0": 6.76},
        lambda: oracle.leave_circle(3.428, oracle.arctan_law(0.9, 0.2, 1.5, 1.4), 6.76)),
    "dip from between 1 g and 2 g at rtol 1e-6": (
        {"radius": 3.171, "flat": 0.0, "vert": 0.0, "pump": "stand-up",
         "pump_params": {"h1": 0.72, "h2": 0.725, "y1": 1.793, "y2": 1.821},
         "v0": 7.672, "rtol": 1e-6, "atol": 1e-8},
        lambda: oracle.leave_circle(3.171, oracle.stand_up(0.72, 0.725, 1.793, 1.821),
                                    7.672)),
    "dip from far above 2 g at rtol 1e-6": (
        {"radius": 3.464, "flat": 0.0, "vert": 0.0, "pump": "stand-up",
         "pump_params": {"h1": 1.193, "h2": 1.203, "y1": 0.388, "y2": 0.415},
         "v0": 13.743, "rtol": 1e-6, "atol": 1e-8},
        lambda: oracle.leave_circle(3.464, oracle.stand_up(1.193, 1.203, 0.388, 0.415),
                                    13.743)),
}


@functools.cache
def _loss_leaves(name: str) -> oracle.Leave:
    return LOSSES[name][1]()


@pytest.mark.parametrize("integrator", ["scipy", "native"])
@pytest.mark.parametrize("name", sorted(LOSSES))
def test_losses_of_contact_the_step_ends_do_not_show(integrator, name):
    case = LOSSES[name][0]
    result = simulate(integrator=integrator, **case).ride
    assert result.outcome is Outcome.LEFT
    expected = _loss_leaves(name)
    # rtol 1e-6 leaves the time good to about a microsecond; 1e-10 to far better.
    assert result.left_ramp.time == pytest.approx(expected.t, abs=2e-6 if "rtol" in case
                                                  else 2e-8)
    assert result.left_ramp.s == pytest.approx(expected.s, abs=2e-5 if "rtol" in case
                                               else 2e-7)
    # The same ride with 1 ms steps, where every event is seen at a step end.
    fine = simulate(integrator="native", max_step=1e-3, **case).ride
    assert fine.left_ramp.time == pytest.approx(result.left_ramp.time, abs=2e-6 if "rtol"
                                                in case else 1e-9)
    if "far above 2 g" in name:  # found from the samples, ridden again
        assert "contact-resolved" in {w.code for w in result.warnings}
    else:  # the in-step search found it on the first integration
        assert _primary_search_found_it(result)
