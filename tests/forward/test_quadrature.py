"""Rides by quadrature along the ramp (``hp_quad_batch_run``, the sweep's default where a
ride qualifies) against the time-domain DOP853 converged (rtol 1e-13) and against closed
forms: exit speeds to 1e-8 over random ramps, laws, friction and drag; the events (loss
of contact, stall, the peak load); and the sweep's choice of method."""

from __future__ import annotations

import math
import zlib

import numpy as np
import pytest

from halfpipe_cli.errors import InputError
from halfpipe_cli.forward.batch import RideBatch
from halfpipe_cli.forward.ride import ExactModel, NativeIntegrator, NativeRide, Snow
from halfpipe_cli.forward.simulation import check_pumping
from halfpipe_cli.forward.sweep import sweep
from halfpipe_cli.model.pumping import Pumping
from halfpipe_cli.model.ramps import CurvatureRamp, QuarterPipe, SplineRamp
from tests.conftest import run_cli

G, MASS = 9.81, 70.0
#: The time-domain reference: DOP853 converged well below the 1e-8 compared.
CONVERGED = NativeIntegrator(rtol=1e-13, atol=1e-15)


def ride_both(ramp, law, v0, snow=None, contact="unilateral"):
    """The summaries by quadrature (default tolerances) and by the converged DOP853."""
    template = NativeRide(ramp, law, ExactModel(snow or Snow()), g=G, mass=MASS,
                          v0=float(v0[0]))
    tables = []
    for by_quadrature, integrator in ((True, None), (False, CONVERGED)):
        batch = RideBatch([template], by_quadrature=by_quadrature, contact=contact,
                          integrator=integrator)
        struct, keep, n = batch.prepare(v0=v0)
        tables.append(batch.table(batch.run_raw(struct, 0, n), v0=np.asarray(v0, float)))
        del keep
    return tables


def _random_ramp(rng, kind):
    if kind == "quarter-pipe":
        return QuarterPipe(rng.uniform(3, 8), flat=rng.uniform(0.5, 3),
                           vert=rng.uniform(0.3, 1), blend=float(rng.choice([0.0, 0.4])))
    if kind == "curvature":
        length = rng.uniform(3, 7)
        breaks = [0.0, *np.sort(rng.uniform(0, length, 2)), length]
        return CurvatureRamp(breaks, [[rng.uniform(0, 0.3), rng.uniform(0, 0.05)]
                                      for _ in range(3)])
    radius = rng.uniform(3.5, 6)
    angle = np.linspace(0, math.pi / 2, int(rng.integers(8, 30)))
    y = radius * (1 - np.cos(angle)) + rng.normal(0, 0.01, len(angle)) * (angle > 0.2)
    return SplineRamp.from_points(radius * np.sin(angle), y)


def _random_law(rng, kind):
    if kind == "none":
        return Pumping.named("none", {"h_const": rng.uniform(0.5, 1.0)})
    if kind == "stand-up":
        return Pumping.named("stand-up", {"h1": rng.uniform(0.5, 0.8),
                                          "h2": rng.uniform(0.8, 1.1),
                                          "y1": rng.uniform(0, 0.5), "y2": rng.uniform(1, 3)})
    return Pumping.named("paper", {"offset": rng.uniform(0.7, 0.9),
                                   "amplitude": rng.uniform(0.05, 0.2),
                                   "steepness": rng.uniform(0.5, 3.0), "y_mid": rng.uniform(1, 3)})


def _close(a, b, rel):
    """Equal to ``rel`` (relative) where both are numbers, missing together."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    assert np.array_equal(np.isnan(a), np.isnan(b))
    both = ~np.isnan(a)
    assert np.all(np.abs(a[both] - b[both]) <= rel * np.maximum(np.abs(b[both]), 1.0))


@pytest.mark.parametrize("ramp_kind", ["quarter-pipe", "curvature", "spline"])
@pytest.mark.parametrize("law_kind", ["none", "stand-up", "paper"])
@pytest.mark.parametrize("snowy", [False, True])
def test_random_rides_agree_with_the_converged_time_domain_ride(ramp_kind, law_kind, snowy):
    rng = np.random.default_rng(zlib.crc32(f"{ramp_kind} {law_kind} {snowy}".encode()))
    done = 0
    while done < 2:
        ramp, law = _random_ramp(rng, ramp_kind), _random_law(rng, law_kind)
        try:
            check_pumping(ramp, law, "unilateral")
        except InputError:
            continue
        snow = (Snow(friction=rng.uniform(0.02, 0.1), drag_area=rng.uniform(0.2, 0.5))
                if snowy else Snow())
        quad, ref = ride_both(ramp, law, rng.uniform(5, 14, 4), snow)
        assert quad.by_quadrature.all() and not ref.by_quadrature.any()
        assert [o.value for o in quad.outcome] == [o.value for o in ref.outcome]
        _close(quad.exit_speed, ref.exit_speed, 1e-8)
        _close(quad.time_to_lip, ref.time_to_lip, 1e-8)
        _close(quad.left_s, ref.left_s, 1e-8)
        _close(quad.max_normal_load_g, ref.max_normal_load_g, 1e-8)
        # the works (J) to 1e-8 of the start's kinetic energy
        scale = 1e-8 * 0.5 * MASS * 14.0**2
        for name in ("pumping_work", "friction_work", "drag_work"):
            assert np.nanmax(np.abs(getattr(quad, name) - getattr(ref, name))) <= scale, name
        assert np.nanmax(np.abs(quad.energy_drift)) <= scale
        done += 1


#: A quick stand-up low on a 3.5 m quarter pipe: thrown off at s = 2.74 m, or, with a
#: bilateral contact, pulled on to the lip (or to a stall at 5 m/s).
EVENTS = (QuarterPipe(3.5, flat=1.0, vert=0.5),
          Pumping.named("stand-up", {"h1": 0.6, "h2": 1.1, "y1": 0.2, "y2": 0.6}))


@pytest.mark.parametrize("contact", ["unilateral", "bilateral"])
def test_loss_of_contact_stall_and_peak_load_agree(contact):
    v0 = np.array([5.0, 7.0, 9.0, 12.0])
    quad, ref = ride_both(*EVENTS, v0, contact=contact)
    outcomes = [o.value for o in quad.outcome]
    assert outcomes == [o.value for o in ref.outcome]
    assert outcomes == (["left-ramp"] * 4 if contact == "unilateral"
                        else ["stalled", "lip", "lip", "lip"])
    assert quad.left_ramp.all()
    _close(quad.left_s, ref.left_s, 1e-9)
    _close(quad.left_time, ref.left_time, 1e-9)
    _close(quad.exit_speed, ref.exit_speed, 1e-8)
    _close(quad.max_normal_load_g, ref.max_normal_load_g, 1e-9)


def test_a_stall_on_a_circle_with_constant_h_is_where_energy_runs_out():
    """Frictionless, h constant: the CoM stops where v0² = 2 g Δp_y, on the circle
    r (1 − cos θ) = v0²/(2g) above its start (r = R − h), i.e. at feet arc length R θ."""
    radius, h, v0 = 4.0, 0.8, 6.0
    quad, ref = ride_both(QuarterPipe(radius), Pumping.named("none", {"h_const": h}),
                          np.array([v0]))
    assert quad.outcome[0].value == ref.outcome[0].value == "stalled"
    theta = math.acos(1 - v0**2 / (2 * G * (radius - h)))
    assert quad.raw[0, quad_column("S_END")] == pytest.approx(radius * theta, rel=1e-9)


def quad_column(name: str) -> int:
    from halfpipe_cli.native.build import load_model

    return int(getattr(load_model().lib, f"HP_SUM_{name}"))


@pytest.mark.parametrize("radius,flat,vert,h", [(3.5, 1.0, 0.5, 0.9), (6.0, 0.0, 0.0, 1.2)])
def test_constant_h_exit_speed_is_the_energy_balance(radius, flat, vert, h):
    """Frictionless, h constant: v² = v0² − 2 g (R + V − h) at the vertical lip."""
    v0 = np.array([11.0, 13.0, 15.0])
    quad, _ = ride_both(QuarterPipe(radius, flat=flat, vert=vert),
                        Pumping.named("none", {"h_const": h}), v0)
    expected = np.sqrt(v0**2 - 2 * G * (radius + vert - h))
    assert quad.reached_lip.all()
    assert quad.exit_speed == pytest.approx(expected, rel=1e-10)


def test_friction_and_drag_on_a_circle_match_the_integrating_factor():
    """physics.md §5: u' + k u = −(2g/r)(sin θ + μ cos θ), k = 2μ + ρC_dA r/m, u = θ'²,
    solved in closed form; the exit speed is r √u(π/2)."""
    radius, h, mu, drag_area, rho = 5.0, 0.9, 0.08, 0.45, 1.0
    r, v0 = radius - h, np.array([11.0, 13.0])
    k = 2 * mu + rho * drag_area * r / MASS
    end = math.pi / 2
    sine = (math.exp(k * end) * (k * math.sin(end) - math.cos(end)) + 1) / (1 + k**2)
    cosine = (math.exp(k * end) * (k * math.cos(end) + math.sin(end)) - k) / (1 + k**2)
    u = math.exp(-k * end) * ((v0 / r) ** 2 - 2 * G / r * (sine + mu * cosine))
    quad, _ = ride_both(QuarterPipe(radius), Pumping.named("none", {"h_const": h}), v0,
                        Snow(friction=mu, drag_area=drag_area, air_density=rho))
    assert quad.by_quadrature.all() and quad.reached_lip.all()
    assert quad.exit_speed == pytest.approx(r * np.sqrt(u), rel=1e-10)


AXES = ["radius=3:5:3", "v0=6:12:7", "h2=0.9:1.1:3"]


def test_the_sweep_rides_by_quadrature_and_keeps_its_columns():
    auto = sweep(grid_axes=AXES, workers=1)
    in_time = sweep(grid_axes=AXES, workers=1, ride_method="time")
    assert auto.settings["ride_method"] == "auto"
    assert auto.settings["rides_by_quadrature"] == len(auto) == 63
    assert in_time.settings["rides_by_quadrature"] == 0
    assert auto.columns == in_time.columns
    for row, other in zip(auto.records(), in_time.records()):
        assert row["outcome"] == other["outcome"]
        for key in ("exit_speed", "air_height", "time_to_lip", "max_normal_load_g", "left_s"):
            if other[key] is None:
                assert row[key] is None, key
            else:
                # the default DOP853 (rtol 1e-10) is itself good to a few 1e-9
                assert row[key] == pytest.approx(other[key], rel=1e-7, abs=1e-9), key


def test_rides_sharing_a_ramp_and_law_give_the_rows_they_give_alone():
    """Rides of one batch with the same template and law share their panels (a profile);
    a row must not depend on which rides it was ridden with."""
    ramp, law = QuarterPipe(4.0, flat=0.5, vert=0.5), EVENTS[1]
    v0 = np.array([6.0, 8.0, 9.5, 11.0, 13.0])
    template = NativeRide(ramp, law, ExactModel(Snow(friction=0.05, drag_area=0.3)), g=G,
                          mass=MASS, v0=9.0)
    batch = RideBatch([template], by_quadrature=True, contact="bilateral")
    struct, keep, n = batch.prepare(v0=v0)
    together = batch.table(batch.run_raw(struct, 0, n), v0=v0)
    for i, speed in enumerate(v0):
        struct, keep, n = batch.prepare(v0=np.array([speed]))
        alone = batch.table(batch.run_raw(struct, 0, n), v0=np.array([speed]))
        for key in ("exit_speed", "time_to_lip", "max_normal_load_g", "pumping_work",
                    "friction_work", "drag_work"):
            assert np.array_equal(getattr(alone, key), getattr(together, key)[i:i + 1],
                                  equal_nan=True), key
    assert together.by_quadrature.all()
    del keep


def _numbers(table, key):
    return np.array([np.nan if v is None else v for v in table.column(key)], float)


def test_the_bench_sweep_agrees_with_the_converged_time_domain_ride():
    """The bench's sweep (R x v0 x h2 of the default stand-up, whose break height y2 = 3 m
    lies inside the arc for R > 3: panels end there), coarser: every outcome, the rides
    that barely reach the lip included, to 1e-8 of the DOP853 converged."""
    axes = ["radius=3:5:5", "v0=8:12:7", "h2=0.9:1.1:5"]
    quad = sweep(grid_axes=axes, workers=1)
    ref = sweep(grid_axes=axes, workers=1, ride_method="time", rtol=1e-13, atol=1e-15)
    assert quad.settings["rides_by_quadrature"] == len(quad) == 175
    outcomes = quad.column("outcome")
    assert outcomes == ref.column("outcome")
    assert {"lip", "left-ramp", "stalled"} <= set(outcomes)
    for key in ("exit_speed", "time_to_lip", "left_s", "max_normal_load_g", "air_height"):
        _close(_numbers(quad, key), _numbers(ref, key), 1e-8)


def test_rides_that_need_the_time_domain_get_it():
    """Speed along the pipe: those rides in time (row for row the time-domain rows)."""
    mixed = sweep(grid_axes=["axial_speed=0,1", "v0=8,10"], workers=1)
    assert mixed.settings["rides_by_quadrature"] == 2
    in_time = sweep(grid_axes=["axial_speed=0,1", "v0=8,10"], workers=1, ride_method="time")
    assert mixed.rows[2:] == in_time.rows[2:]


def test_insisting_on_quadrature_where_a_ride_does_not_qualify_exits_2():
    result = run_cli("sweep", "--grid", "v0=8,9", "--incline", "18", "--ride-method",
                     "quadrature", "--quiet", "--workers", "1")
    stderr = result.stderr.decode()
    assert result.returncode == 2, stderr
    assert "--ride-method quadrature: 2 of the 2 rides" in stderr and "Traceback" not in stderr


def _alone(radius, v0, h2):
    """One ride of the default scenario by quadrature, in a batch of its own (the
    sweep's tolerances, contact and peak search), or the message of its pumping check."""
    from halfpipe_cli.config.resolve import resolve_ride

    spec = resolve_ride(radius=radius, v0=v0, pump_params={"h2": h2})
    try:
        check_pumping(spec.ramp, spec.pumping, spec.contact)
    except InputError as exc:
        return exc.message
    solver = spec.solver
    template = NativeRide(spec.ramp, spec.pumping, ExactModel(spec.snow()), g=spec.g,
                          mass=spec.mass, v0=v0)
    batch = RideBatch([template], by_quadrature=True, contact=spec.contact,
                      t_max=solver.t_max, integrator=NativeIntegrator(
                          rtol=solver.rtol, atol=solver.atol, max_step=solver.max_step))
    struct, keep, n = batch.prepare(v0=np.array([v0]))
    return batch.table(batch.run_raw(struct, 0, n), v0=np.array([v0])).summary(0).to_dict()


def test_a_sweeps_rows_are_its_rides_ridden_one_by_one_in_grid_order():
    """The sweep rides rides of one ramp and law side by side and in chunks cut where
    such a group ends; its rows must still be the grid in order (the first axis slowest),
    each the ride's own: the same numbers as the ride alone, input errors included. (The
    evaluations of a shared profile count in the ride that built it: nfev differs.)"""
    radii, speeds, heights = [0.9, 3.0, 4.0], [2.0, 6.0, 9.0, 10.5, 12.0], \
        [0.9, 1.0, 1.1, 1.2, 1.3, 1.4, 1.5, 1.6, 1.7, 1.8, 1.9, 2.0, 2.1, 2.2, 2.3, 2.4, 2.5,
         2.6, 2.7, 2.8]
    axes = [f"radius={','.join(map(str, radii))}", f"v0={','.join(map(str, speeds))}",
            f"h2={','.join(map(str, heights))}"]
    table = sweep(grid_axes=axes, workers=1)
    assert len(table) == 300  # more than one chunk
    assert [row[:3] for row in table.rows] == [
        (r, v, h) for r in radii for v in speeds for h in heights]
    rows = table.records()
    assert {"lip", "left-ramp", "stalled", "input-error"} <= set(table.column("outcome"))
    for i in range(0, 300, 7):
        row, alone = rows[i], _alone(*table.rows[i][:3])
        if isinstance(alone, str):
            assert row["outcome"] == "input-error" and row["error"] == alone
            continue
        for key, value in alone.items():
            if key != "nfev":
                assert row[key] == value, (i, key)
        assert row["error"] == ""
    assert sweep(grid_axes=axes, workers=2).rows == table.rows


def test_the_swept_laws_checked_together_pass_exactly_where_each_alone_does():
    """smooth_laws_pass (the sweep's check of many named laws on one ramp) says True
    exactly for the laws pumping_violations finds nothing wrong with, on ramps where
    some laws reach the centre of curvature, or go through the feet."""
    from halfpipe_cli.forward.simulation import pumping_violations, smooth_laws_pass

    laws = ([Pumping.named("stand-up", {"h1": h1, "h2": h2}) for h1 in (-0.1, 0.0, 0.7)
             for h2 in (0.9, 1.19, 1.21, 2.5)]
            + [Pumping.named("none", {"h_const": h}) for h in (0.5, 1.2, 3.0)]
            + [Pumping.named("paper", {"offset": c, "amplitude": 1.0, "steepness": 5.0,
                                       "y_mid": 0.6}) for c in (0.4, 1.0, 1.5)])
    for ramp in (QuarterPipe(1.2), QuarterPipe(3.0, flat=0.5, vert=0.5)):
        alone = [not pumping_violations(ramp, law) for law in laws]
        assert True in alone and False in alone
        assert smooth_laws_pass(ramp, laws, block=5).tolist() == alone
