"""A whole run down the pipe (halfpipe run): closed forms of the level and the inclined
frictionless pipe, the energy books at every exit, friction's falling amplitudes."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import quad

from halfpipe_cli.forward.runs import Pipe, descent_ramp, run
from halfpipe_cli.model.ramps import QuarterPipe

G = 9.81
R, VERT, HALF_FLAT, H = 6.5, 0.2, 3.25, 0.9
TIGHT = {"integrator": "native", "rtol": 1e-12, "atol": 1e-12}
LEVEL = {"preset": "superpipe", "pump": "none", "pump_params": ["h_const=0.9"],
         "g": G, **TIGHT}


def climb_time(v0: float, g_c: float) -> float:
    """Centre line to lip with constant h on the frictionless wall, by quadrature: the
    flat at v0, the CoM on its circle of radius R − h, then straight up the vert."""
    r = R - H
    on_arc = quad(lambda th: r / math.sqrt(v0**2 - 2 * g_c * r * (1 - math.cos(th))),
                  0, math.pi / 2, epsabs=1e-13, epsrel=1e-13)[0]
    top_of_arc = math.sqrt(v0**2 - 2 * g_c * r)
    at_lip = math.sqrt(v0**2 - 2 * g_c * (R + VERT - H))
    return HALF_FLAT / v0 + on_arc + (top_of_arc - at_lip) / g_c


def test_level_frictionless_pipe_every_hit_is_the_first():
    """Every hit leaves with v = √(v0² − 2g(R + V − h)); the k-th exit comes at
    t1 + (k − 1)(2 t1 + 2v/g), t1 the climb's time by quadrature."""
    v0 = 13.0
    result = run(v0=v0, hits=5, **LEVEL)
    v = math.sqrt(v0**2 - 2 * G * (R + VERT - H))
    t1 = climb_time(v0, G)
    assert result.outcome == "hits" and len(result.hits) == 5
    for k, hit in enumerate(result.hits, start=1):
        assert hit.vertical_speed == pytest.approx(v, rel=1e-9)
        assert hit.time == pytest.approx(t1 + (k - 1) * (2 * t1 + 2 * v / G), rel=1e-9)
        assert hit.air_height == pytest.approx(v**2 / (2 * G), rel=1e-8)
        assert hit.wall == ("right" if k % 2 else "left")
        assert hit.position[0] == pytest.approx((1 if k % 2 else -1) * (HALF_FLAT + R - H))


def energy_residuals(result) -> list[float]:
    """½m|v|² − ½m|v_start|² − works − m g (z sin β − (y − y₀) cos β) at every exit,
    from the JSON alone (its parameters give m, g and β), over the start's kinetic
    energy."""
    data = result.to_dict()
    mass, g = data["parameters"]["rider"]["mass"], data["parameters"]["model"]["g"]
    beta = math.radians(data["parameters"]["model"]["snow"]["incline"])
    start = data["start"]
    kinetic_start = 0.5 * mass * start["speed"] ** 2
    y0 = start["position"][1]
    out = []
    for hit in data["hits"]:
        _, y, z = hit["position"]
        works = sum(hit["work"].values())
        gravity = mass * g * (z * math.sin(beta) - (y - y0) * math.cos(beta))
        kinetic = 0.5 * mass * hit["exit"]["speed"] ** 2
        out.append((kinetic - kinetic_start - works - gravity) / kinetic_start)
    return out


def test_frictionless_incline_free_line_closed_forms():
    """On the incline the cross-section rides as under g cos β, and the speed along the
    pipe at each exit is w0 + g sin β t."""
    v0, w0, beta = 14.0, 3.0, 18.0
    g_c, g_a = G * math.cos(math.radians(beta)), G * math.sin(math.radians(beta))
    result = run(v0=v0, axial_speed=w0, incline=beta, hits=4, length=1e5, **LEVEL)
    v = math.sqrt(v0**2 - 2 * g_c * (R + VERT - H))
    t1 = climb_time(v0, g_c)
    for k, hit in enumerate(result.hits, start=1):
        assert hit.vertical_speed == pytest.approx(v, rel=1e-9)
        assert hit.time == pytest.approx(t1 + (k - 1) * (2 * t1 + 2 * v / g_c), rel=1e-9)
        assert hit.axial_speed == pytest.approx(w0 + g_a * hit.time, rel=1e-9)
        assert hit.position[2] == pytest.approx(w0 * hit.time + g_a * hit.time**2 / 2,
                                                rel=1e-9)
    assert max(abs(r) for r in energy_residuals(result)) < 1e-9


def test_energy_books_close_at_every_exit_with_snow_and_pumping():
    """Friction, drag, the incline and the stand-up on the climb: the books of every exit
    close to 1e-9 of the start's kinetic energy (landing losses included)."""
    result = run(preset="superpipe-snow", friction=0.03, drag_area=0.35, hits=6, length=1e5,
                 **TIGHT)
    assert len(result.hits) >= 3
    assert max(abs(r) for r in energy_residuals(result)) < 1e-9
    work = result.hits[-1].work
    assert work["friction"] < 0 and work["drag"] < 0 and work["pumping"] > 0


def test_friction_makes_the_amplitudes_fall():
    """Level pipe, constant h, friction and drag: each hit is lower than the one before."""
    result = run(v0=18.0, hits=4, friction=0.02, drag_area=0.2, **LEVEL)
    heights = [hit.air_height for hit in result.hits]
    assert len(heights) >= 3
    assert all(b < a for a, b in zip(heights, heights[1:]))


def test_a_stalled_climb_ends_the_run_and_says_where():
    """Too slow to reach the lip: the rider turns back on the first climb."""
    result = run(v0=8.0, hits=3, **LEVEL)
    assert result.outcome == "stalled" and result.hits == ()
    assert result.end["phase"] == "climb" and result.end["hit"] == 1


def test_the_pipe_end_ends_the_run():
    """On the incline the run stops where z reaches the length; no hit lies beyond it."""
    result = run(preset="superpipe-snow", length=60.0, **TIGHT)
    assert result.outcome == "end-of-pipe"
    assert result.distance_along_pipe == pytest.approx(60.0)
    assert all(hit.position[2] <= 60.0 for hit in result.hits)
    assert np.all(result.trajectory.z <= 60.0)


def test_descent_ramp_is_the_wall_mirrored_and_reversed():
    """κ_d(σ) = κ(L − σ), θ_d(σ) = −θ(L − σ), y_d(σ) = y(L − σ), x_d = x_lip − x(L − σ)."""
    wall = QuarterPipe(R, HALF_FLAT, 1.0, blend=0.8)
    down = descent_ramp(wall)
    length = wall.length
    sigma = np.linspace(0, length, 57)
    d, w = down.evaluate(sigma), wall.evaluate(length - sigma)
    np.testing.assert_allclose(d.kappa, w.kappa, atol=1e-9)
    np.testing.assert_allclose(d.theta, -w.theta, atol=1e-9)
    np.testing.assert_allclose(d.y, w.y, atol=1e-9)
    np.testing.assert_allclose(d.x, float(wall.lip().x[0]) - w.x, atol=1e-9)


def test_pipe_refuses_walls_that_are_not_quarter_pipes():
    from halfpipe_cli.errors import InputError
    from halfpipe_cli.model.ramps import CurveRamp

    with pytest.raises(InputError, match="quarter-pipe or superpipe"):
        Pipe.build(CurveRamp("u", "u**2/4", (0.0, 3.0)), None)


# --- the carved line -------------------------------------------------------------------


def test_carve_at_ninety_degrees_is_the_grown_model_straight_across():
    """With α = 90° and no speed along the pipe the carved line's σ'' and λ are the grown
    model's (the edge only holds the rider against the incline: ε = g sin β)."""
    import sympy as sp

    from codegen import forward
    from codegen import notation as n

    carve, grown = forward.carve_model(), forward.grown_model()
    across = {n.line_cos: 0, n.line_sin: 1, n.axial_speed: 0}
    for key in ("accel", "normal_force"):
        difference = (carve[key].xreplace(across) - grown[key].xreplace({n.axial_speed: 0}))
        point = {n.theta: 0.7, n.kappa: 0.15, n.kappa_s: 0.01, n.h: 0.9, n.h_s: 0.05,
                 n.h_ss: 0.02, n.speed: 9.0, n.g: G, n.mu: 0.05, n.drag: 0.003,
                 n.incline: 0.3}
        assert abs(float(difference.xreplace(point).evalf())) < 1e-12
    edge = sp.simplify(carve["edge"].xreplace({**across, n.mu: 0, n.drag: 0}))
    assert sp.simplify(edge - n.g * sp.sin(n.incline)) == 0


def test_carve_turns_speed_along_the_pipe_into_height():
    """Level frictionless pipe, constant h: on the carved line every exit keeps z' = σ' cot α
    and leaves faster upwards than the free line's √(v0² − 2gΔy) (which keeps w0 along
    the pipe); every hit is the first."""
    v0, w0 = 14.0, 5.0
    alpha = math.atan2(v0, w0)
    result = run(v0=v0, axial_speed=w0, hits=4, line="carve", **LEVEL)
    free = math.sqrt(v0**2 - 2 * G * (R + VERT - H))
    first = result.hits[0]
    for hit in result.hits:
        assert hit.axial_speed == pytest.approx(hit.vertical_speed / math.tan(alpha),
                                                abs=1e-9)
        assert hit.vertical_speed > free + 0.5
        assert hit.vertical_speed == pytest.approx(first.vertical_speed, rel=1e-9)
        assert hit.axial_speed < w0
    assert max(abs(r) for r in energy_residuals(result)) < 1e-9


def test_carve_energy_books_close_on_real_snow():
    result = run(preset="superpipe-snow", line="carve", line_angle=65.0, hits=5,
                 length=1e5, **TIGHT)
    assert len(result.hits) == 5
    assert max(abs(r) for r in energy_residuals(result)) < 1e-9


def test_a_landing_stops_the_velocity_across_the_wall_and_books_it():
    """Crouching on the vert (h_σ ≠ 0 at the lip) the CoM leaves moving across the pipe;
    the landing stops that part, ½m v_x² of it, and the books still close."""
    law = ["h1=1.0", "h2=0.7", "y1=4.0", "y2=8.0"]  # still crouching at the 6.7 m lip
    result = run(preset="superpipe", pump="stand-up", pump_params=law, v0=15.0, hits=3,
                 **TIGHT)
    assert len(result.hits) == 3
    assert result.hits[-1].work["landing"] < -1.0
    assert max(abs(r) for r in energy_residuals(result)) < 1e-9
    tr = result.trajectory
    first_flight = (tr.phase == "flight") & (tr.hit == 1)
    vx = tr.vx[first_flight][0]
    assert abs(vx) > 0.1  # leaves the wall moving across the pipe
    # hit 2's books hold the first landing (no drag here: v_x is kept in the air)
    assert result.hits[1].work["landing"] == pytest.approx(-0.5 * 75.0 * vx**2, rel=1e-9)


def test_both_integrators_ride_the_same_run():
    """scipy's DOP853 and the compiled one give the same hits (carved, real snow)."""
    runs = [run(preset="superpipe-run", hits=3, length=1e4, integrator=name, rtol=1e-12,
                atol=1e-12) for name in ("scipy", "native")]
    for a, b in zip(runs[0].hits, runs[1].hits, strict=True):
        assert a.air_height == pytest.approx(b.air_height, rel=1e-8)
        assert a.time == pytest.approx(b.time, rel=1e-9)
        assert a.position[2] == pytest.approx(b.position[2], rel=1e-9)
