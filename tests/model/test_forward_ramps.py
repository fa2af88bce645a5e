"""Ramps: exact geometry in compiled code for every kind, and clear errors for bad input."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.special import fresnel

from halfpipe_cli.errors import InputError
from halfpipe_cli.model.ramps import (
    CurvatureRamp,
    CurveRamp,
    QuarterPipe,
    SplineRamp,
    ramp_from_section,
    superpipe_dimensions,
)


def test_quarter_pipe_is_flat_arc_vert_exactly():
    radius, flat, vert = 3.5, 1.0, 0.5
    ramp = QuarterPipe(radius, flat, vert)
    arc = math.pi * radius / 2
    assert ramp.junctions == pytest.approx((flat, flat + arc))
    assert ramp.u_end == pytest.approx(flat + arc + vert)
    s = np.linspace(0, flat, 50)
    p = ramp.evaluate(s, 0)
    assert np.allclose(p.x, s, atol=1e-15) and np.all(p.y == 0) and np.all(p.kappa == 0)
    s = np.linspace(flat, flat + arc, 400)
    p = ramp.evaluate(s, 1)
    angle = (s - flat) / radius
    assert np.max(np.abs(p.x - (flat + radius * np.sin(angle)))) < 2e-15
    assert np.max(np.abs(p.y - radius * (1 - np.cos(angle)))) < 2e-15
    assert np.max(np.abs(p.theta - angle)) < 1e-15
    assert np.allclose(p.kappa, 1 / radius, rtol=0, atol=1e-15)
    assert np.all(p.kappa_s == 0) and np.all(p.metric == 1)
    lip = ramp.lip()
    assert (lip.x[0], lip.y[0]) == pytest.approx((flat + radius, radius + vert), abs=1e-14)
    assert lip.theta[0] == pytest.approx(math.pi / 2, abs=1e-15)
    assert ramp.default_origin() == (flat, radius)
    # Segments extrapolate their own pieces past a junction: the arc's circle continues.
    beyond = ramp.evaluate(flat + arc + 0.1, 1)
    assert beyond.kappa[0] == pytest.approx(1 / radius)


def test_curvature_ramp_integrates_a_clothoid_to_rounding():
    # kappa = c*sigma: x + i y = int exp(i c sigma^2 / 2), the Fresnel integrals.
    c, length = 0.4, 6.0
    ramp = CurvatureRamp([0.0, length], [[0.0, c]])
    s = np.linspace(0, length, 300)
    p = ramp.evaluate(s)
    scale = math.sqrt(math.pi / c)
    fs, fc = fresnel(s / scale)
    assert np.max(np.abs(p.x - scale * fc)) < 1e-13
    assert np.max(np.abs(p.y - scale * fs)) < 1e-13
    assert np.allclose(p.theta, c * s**2 / 2, atol=1e-14)
    assert np.allclose(p.kappa, c * s, atol=1e-14) and np.allclose(p.kappa_s, c, atol=1e-13)
    assert ramp.junctions == ()


def test_curvature_ramp_finds_its_junctions_and_from_samples_is_smooth():
    ramp = CurvatureRamp([0, 1, 2, 3], [[0.0], [0.5], [0.5, 0.0, 0.0]], theta0=0.1,
                         start=(2.0, -1.0))
    assert ramp.junctions == (1.0,)  # 0.5 -> 0.5 at sigma = 2 is continuous
    p = ramp.evaluate(0.0)
    assert (p.x[0], p.y[0], p.theta[0]) == pytest.approx((2.0, -1.0, 0.1))
    sigma = np.linspace(0, 8, 17)
    kappa = 0.1 + 0.05 * np.sin(sigma)
    smooth = CurvatureRamp.from_samples(sigma, kappa)
    assert smooth.junctions == ()
    assert np.allclose(smooth.evaluate(sigma).kappa, kappa, atol=1e-12)


def test_blended_quarter_pipe_turns_to_vertical_and_converges_to_the_sharp_one():
    sharp = QuarterPipe(3.5, 1.0, 0.5).lip()
    previous = None
    for blend in (0.4, 0.2, 0.1):
        ramp = QuarterPipe(3.5, 1.0, 0.5, blend=blend)
        # The ride restarts where the blends begin and end (d4 kappa jumps there).
        ends = (1.0 - blend / 2, 1.0 + blend / 2, 1.0 + 1.75 * math.pi - blend / 2,
                1.0 + 1.75 * math.pi + blend / 2)
        assert ramp.junctions == pytest.approx(ends)
        s = np.linspace(0, ramp.u_end, 2000)
        kappa = ramp.evaluate(s).kappa
        assert np.max(np.abs(np.diff(kappa))) < 0.3 / 3.5  # no jumps (a jump is 1/R)
        lip = ramp.lip()
        assert lip.theta[0] == pytest.approx(math.pi / 2, abs=1e-14)
        error = math.hypot(lip.x[0] - sharp.x[0], lip.y[0] - sharp.y[0])
        if previous is not None:
            assert 3.5 < previous / error < 4.5  # O(blend^2)
        previous = error


@pytest.mark.parametrize("kwargs, message", [
    ({"radius": 3.5, "flat": 0.05, "blend": 0.2}, "fit on the flat"),
    ({"radius": 0.1, "flat": 1.0, "vert": 1.0, "blend": 0.2}, "transition arc"),
    ({"radius": -1.0}, "^radius: expected"),  # the API names its keyword, not a flag
])
def test_quarter_pipe_rejects_bad_dimensions(kwargs, message):
    with pytest.raises(InputError, match=message):
        QuarterPipe(**kwargs)


def test_superpipe_takes_its_dimensions_from_the_preset():
    dims = superpipe_dimensions()
    assert dims == {"radius": 6.5, "flat": 3.25, "vert": 0.2}
    ramp = ramp_from_section({"kind": "superpipe"})
    assert ramp.lip().y[0] == pytest.approx(6.7)  # the 22 ft wall
    assert ramp.lip().x[0] * 2 == pytest.approx(19.5)  # width crown to crown


def _circle_points(radius: float, n: int, noise: float = 0.0, seed: int = 1):
    angle = np.linspace(-0.3, math.pi / 2, n)
    rng = np.random.default_rng(seed)
    x = radius * np.sin(angle) + noise * rng.standard_normal(n)
    y = radius * (1 - np.cos(angle)) + noise * rng.standard_normal(n)
    return x, y


def test_spline_ramp_through_points_has_the_circle_s_curvature():
    radius = 3.0
    x, y = _circle_points(radius, 40)
    ramp = SplineRamp.from_points(x, y)
    u = ramp.check_grid_all()[50:-50]
    p = ramp.evaluate(u)
    assert np.allclose(np.hypot(p.x, p.y - radius), radius, atol=2e-6)
    assert np.allclose(p.kappa, 1 / radius, rtol=2e-4)
    assert np.max(np.abs(p.kappa_s)) < 1e-3
    # arc length by quadrature: the circle's.
    total = (math.pi / 2 + 0.3) * radius
    assert ramp.length == pytest.approx(total, rel=1e-6)
    ends = ramp.evaluate([ramp.u_start, ramp.u_end])
    assert np.allclose(ends.x, x[[0, -1]], atol=1e-12)
    # Quintic: C^4 across the knots (kappa_s is continuous).
    knots = ramp.breaks[1:-1]
    left = ramp.evaluate(knots - 1e-9).kappa_s
    right = ramp.evaluate(knots + 1e-9).kappa_s
    assert np.max(np.abs(left - right)) < 1e-6


def test_spline_smoothing_tames_noisy_points(tmp_path):
    x, y = _circle_points(3.0, 60, noise=0.01)
    rough = SplineRamp.from_points(x, y)
    smooth = SplineRamp.from_points(x, y, smoothing=60 * 0.01**2)
    grid = smooth.check_grid(0)
    assert (np.max(np.abs(smooth.evaluate(grid).kappa - 1 / 3))
            < 0.2 * np.max(np.abs(rough.evaluate(rough.check_grid(0)).kappa - 1 / 3)))
    path = tmp_path / "survey.csv"
    path.write_text("# surveyed\nx,y\n" + "".join(f"{a},{b}\n" for a, b in zip(x, y)))
    from_file = SplineRamp.from_csv(path, smoothing=60 * 0.01**2)
    assert np.allclose(from_file.evaluate(grid).y, smooth.evaluate(grid).y)
    assert from_file.to_dict()["kind"] == "csv"


@pytest.mark.parametrize("points, message", [
    (([0, 1, 2, 3, 4], [0, 0, 0, 1, 2]), "at least 6 points"),
    (([0, 1, 2, float("nan"), 4, 5], [0, 0, 0, 1, 2, 3]), "point 4 is not finite"),
    (([0, 1, 1, 2, 3, 4], [0, 0, 0, 1, 2, 3]), "points 2 and 3 coincide"),
    (([0, 1, 2, 3, 2, 1], [0, 0.1, 0.2, 0.3, 0.35, 0.4]), "doubles back at point 4"),
])
def test_spline_ramp_rejects_bad_points(points, message):
    with pytest.raises(InputError, match=message):
        SplineRamp.from_points(*points)


def _line_into_arc(radius: float = 3.0, flat: float = 2.0):
    """Points every 10 cm on a flat of length ``flat`` along +x, then every 2.5 degrees
    on a quarter circle of ``radius`` up to vertical: the curvature jumps from 0 to
    1/radius at the point ``flat`` (its index is returned too)."""
    xl = np.linspace(0.0, flat, round(flat / 0.1) + 1)
    angle = np.radians(np.arange(2.5, 90.001, 2.5))
    x = np.concatenate([xl, flat + radius * np.sin(angle)])
    y = np.concatenate([np.zeros_like(xl), radius * (1 - np.cos(angle))])
    return x, y, len(xl) - 1


def test_a_spline_with_a_break_keeps_the_curvature_of_both_sides():
    """A flat into a circle arc: with the break, κ is 0 on the flat and 1/R on the arc
    with no overshoot either side, the tangent is continuous at the break and κ jumps by
    1/R there; the same points without the break ring on both sides of it."""
    radius, flat = 3.0, 2.0
    x, y, index = _line_into_arc(radius, flat)
    ramp = SplineRamp.from_points(x, y, breaks=[index])
    (u_break,) = ramp.curvature_breaks
    assert u_break == pytest.approx(flat, rel=1e-15)  # the chord length to the break
    grid = ramp.check_grid_all()
    p = ramp.evaluate(grid)
    on_flat, on_arc = grid < u_break, grid > u_break
    # The join's tangent is the mean of both fits' (the arc's is off by its fit's error,
    # ~1e-8 rad with points 13 cm apart), so the flat bends by as little.
    assert np.max(np.abs(p.kappa[on_flat])) < 1e-7
    assert np.max(np.abs(p.kappa[on_arc] * radius - 1)) < 1e-5
    piece = int(np.searchsorted(ramp.breaks, u_break))  # the first piece after the break
    before, after = ramp.evaluate(u_break, piece - 1), ramp.evaluate(u_break, piece)
    assert (before.x[0], before.y[0]) == pytest.approx((after.x[0], after.y[0]), abs=1e-15)
    assert before.theta[0] == pytest.approx(after.theta[0], abs=1e-14)
    assert abs(before.theta[0]) < 1e-8  # the flat's heading
    assert after.kappa[0] - before.kappa[0] == pytest.approx(1 / radius, rel=1e-5)
    # the arc's length from the break, and the ends where the points are
    assert ramp.length - float(ramp.arc_length(u_break)[0]) == pytest.approx(
        math.pi / 2 * radius, rel=1e-7)
    ends = ramp.evaluate([ramp.u_start, ramp.u_end])
    assert np.allclose(ends.x, x[[0, -1]], atol=1e-12)
    assert ramp.to_dict()["curvature_breaks"] == pytest.approx([flat], rel=1e-12)
    rings = SplineRamp.from_points(x, y).evaluate(grid).kappa
    assert np.min(rings[on_flat]) < -0.01 and np.max(rings) > 1.03 / radius


@pytest.mark.parametrize("seed", range(5))
def test_a_smoothed_spline_with_a_break_is_joined_and_within_its_bound(seed):
    """Noisy points (1 mm) on the flat-into-arc, smoothed within s = the expected sum of
    squared residuals, with the break: the fit keeps within s, has one point and one
    tangent at the break, κ jumps there by about 1/R, and the flat is straighter than
    the fit of the same points without the break makes it."""
    radius, flat, noise = 3.0, 2.0, 0.001
    x, y, index = _line_into_arc(radius, flat)
    rng = np.random.default_rng(seed)
    x, y = x + noise * rng.standard_normal(len(x)), y + noise * rng.standard_normal(len(y))
    bound = len(x) * 2 * noise**2
    ramp = SplineRamp.from_points(x, y, bound, breaks=[index])
    u = np.concatenate([[0.0], np.cumsum(np.hypot(np.diff(x), np.diff(y)))])
    at = ramp.evaluate(u)
    assert np.sum((at.x - x) ** 2 + (at.y - y) ** 2) <= bound
    (u_break,) = ramp.curvature_breaks
    piece = int(np.searchsorted(ramp.breaks, u_break))
    before, after = ramp.evaluate(u_break, piece - 1), ramp.evaluate(u_break, piece)
    assert (before.x[0], before.y[0]) == pytest.approx((after.x[0], after.y[0]), abs=1e-14)
    assert before.theta[0] == pytest.approx(after.theta[0], abs=1e-13)
    assert (after.kappa[0] - before.kappa[0]) * radius == pytest.approx(1, abs=0.25)
    grid = ramp.check_grid_all()
    unbroken = SplineRamp.from_points(x, y, bound)
    on_flat = grid < u_break
    assert (np.max(np.abs(ramp.evaluate(grid[on_flat]).kappa))
            < np.max(np.abs(unbroken.evaluate(grid[on_flat]).kappa)))


@pytest.mark.parametrize("breaks, message", [
    ([0], "a curvature break at point 1 of 57: a break must be an interior point"),
    ([56], "a curvature break at point 57 of 57"),
    ([20, 20], "distinct points in ride order"),
    ([3], "the piece from point 1 to point 4 .* has 4 points; a quintic piece needs "
          "at least 6"),
    ([20, 24], "the piece from point 21 to point 25"),
])
def test_bad_breaks_are_refused(breaks, message):
    x, y, _ = _line_into_arc()
    with pytest.raises(InputError, match=message):
        SplineRamp.from_points(x, y, breaks=breaks)


def test_the_break_column_of_a_csv_marks_the_breaks(tmp_path):
    x, y, index = _line_into_arc()
    path = tmp_path / "broken.csv"
    path.write_text("break,y,x\n" + "".join(
        f"{'1' if i == index else ('' if i % 2 else '0')},{b!r},{a!r}\n"
        for i, (a, b) in enumerate(zip(x.tolist(), y.tolist()))))
    from_file = SplineRamp.from_csv(path)
    direct = SplineRamp.from_points(x, y, breaks=[index])
    assert from_file.curvature_breaks == direct.curvature_breaks
    grid = direct.check_grid_all()
    assert np.array_equal(from_file.evaluate(grid).kappa, direct.evaluate(grid).kappa)
    path.write_text("x,y,break\n0,0,0\n1,0,yes\n")
    with pytest.raises(InputError, match=r"broken.csv: row 3: the break column holds 'yes'"):
        SplineRamp.from_csv(path)


def test_csv_errors_name_the_file_and_row(tmp_path):
    path = tmp_path / "bad.csv"
    path.write_text("x,y\n0,0\n1,oops\n")
    with pytest.raises(InputError, match=r"bad.csv: row 3"):
        SplineRamp.from_csv(path)
    with pytest.raises(InputError, match="cannot read"):
        SplineRamp.from_csv(tmp_path / "missing.csv")


def test_curve_ramp_from_formulas_is_exact():
    ramp = CurveRamp("2*sin(u)", "2*(1 - cos(u))", (-0.5, 1.5))
    u = np.linspace(-0.5, 1.5, 101)
    p = ramp.evaluate(u)
    assert np.allclose(p.theta, u, atol=1e-14)
    assert np.allclose(p.kappa, 0.5, atol=1e-14)
    assert np.max(np.abs(p.kappa_s)) < 1e-13
    assert np.allclose(p.metric, 2.0)
    assert np.allclose(ramp.arc_length(u), 2 * (u + 0.5), atol=1e-12)
    assert ramp.default_origin() is None


@pytest.mark.parametrize("x, y, u_range, message", [
    ("u**2", "u**3", (-1, 1), "not regular at u"),
    ("u", "sqrt(u)", (-1, 1), "not finite at u"),
    ("u", "w", (0, 1), "w"),
    ("u", "u", (1, 0), "^u_range: "),
])
def test_curve_ramp_errors(x, y, u_range, message):
    with pytest.raises(InputError, match=message) as raised:
        CurveRamp(x, y, u_range)
    assert "--" not in raised.value.message  # the API names its parameters


def test_a_shifted_polynomial_takes_the_values_of_the_polynomial_shifted():
    """The Taylor shift the arc-length pieces are built with: q(t) = p(t + a), exactly
    the polynomial of numpy's composition p(t + a)."""
    from halfpipe_cli.model.ramps import _shift

    rng = np.random.default_rng(7)
    for degree in (0, 1, 5, 17):
        coefficients, a = rng.normal(size=degree + 1), rng.uniform(-3, 3)
        t = np.linspace(-1, 1, 9)
        shifted = _shift(coefficients, a)
        expected = np.polynomial.polynomial.polyval(t + a, coefficients)
        assert np.allclose(np.polynomial.polynomial.polyval(t, shifted), expected,
                           rtol=1e-12, atol=1e-12 * np.abs(coefficients).sum() * 4**degree)
        composed = np.polynomial.Polynomial(coefficients)(np.polynomial.Polynomial([a, 1.0]))
        assert np.array_equal(shifted[:len(composed.coef)], composed.coef)
