"""The compiled DOP853's interior event search (``hp_event.inside``, ``inside_below``,
``inside_dt``): a zero pair of the event function inside one step, where the step ends
show no sign change, is found at the first interior point that sees it.

The steps are fixed (y' = 0 gives a zero error estimate, so every step is max_step =
0.125 s long, from t = 0, with ends that are exact in binary), which puts each dip at a
known interior point: with ``inside = 4`` the points of the step [a, a + 0.125] are
a + 0.025 j, j = 1..4. The event function
g(t) = K((t - c)² - w²) is negative exactly on (c - w, c + w), so the located event is
t = c - w (direction -1: g going from + to -), a root the test knows in closed form.
"""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest
from _c_helpers import build_module, header_cdef

C_SOURCE = r"""
#include "dop853.h"

int rhs_still(void *c, double t, const double *y, double *f)
{ (void)c; (void)t; (void)y; f[0] = 0.0; return 0; }

/* p[0] = c, p[1] = w, p[2] = K, and a second dip at p[3] (same w) when p[4] != 0 */
double ev_dip(void *c, double t, const double *y)
{
    const double *p = c;
    double one = p[2] * ((t - p[0]) * (t - p[0]) - p[1] * p[1]);
    double two = p[2] * ((t - p[3]) * (t - p[3]) - p[1] * p[1]);
    (void)y;
    return p[4] != 0.0 && two < one ? two : one;
}
"""
CDEF = ("int rhs_still(void *, double, const double *, double *);\n"
        "double ev_dip(void *, double, const double *);")
STEP = 0.125
HALF_WIDTH = 0.004


@pytest.fixture(scope="module")
def dp(tmp_path_factory):
    module = build_module(tmp_path_factory.mktemp("dop853_inside"), "_dop853_inside_test",
                          header_cdef("dop853.h") + "\n" + CDEF, C_SOURCE, ["dop853.c"])
    return SimpleNamespace(ffi=module.ffi, lib=module.lib)


def run(dp, centre, t_end=1.0, *, inside=4, inside_below=0.0, inside_dt=0.0, scale=1.0,
        second=None):
    """Integrate y' = 0 on [0, t_end] with the dip event (terminal, direction -1)."""
    ffi, lib = dp.ffi, dp.lib
    ctx = ffi.new("double[8]", [centre, HALF_WIDTH, scale, second or 0.0,
                                1.0 if second else 0.0, 0.0, 0.0, 0.0])
    y0 = ffi.new("double[1]", [0.0])
    opt = ffi.new("hp_ode_options *", {"rtol": 1e-8, "atol": 1e-10, "first_step": STEP,
                                       "max_step": STEP, "max_steps": 0})
    event = ffi.new("hp_event[1]")
    event[0].fn = ffi.addressof(lib, "ev_dip")
    event[0].direction = -1
    event[0].terminal = 1
    event[0].inside = inside
    event[0].inside_below = inside_below
    event[0].inside_dt = inside_dt
    res = ffi.new("hp_ode_result *")
    times = ffi.new("double[64]")
    record = ffi.new("hp_ode_record *", {"t": times, "y": ffi.NULL, "capacity": 64})
    lib.hp_dop853(ffi.addressof(lib, "rhs_still"), ctx, 1, 0.0, y0, t_end, opt, event, 1,
                  res, record)
    return SimpleNamespace(status=res.status, t=res.t, ends=np.array(
        [times[i] for i in range(record.count)]))


def test_the_steps_are_the_fixed_grid_the_test_relies_on(dp):
    result = run(dp, 5.0)  # the dip lies beyond the interval: no event
    assert result.status == dp.lib.HP_ODE_SUCCESS
    np.testing.assert_allclose(result.ends, np.arange(0.0, 1.0 + STEP / 2, STEP), atol=1e-14)


@pytest.mark.parametrize("centre", [0.4, 0.425, 0.475])   # [0.375, 0.5]: points 1, 2, 4
def test_a_dip_at_an_interior_point_of_a_step_is_found(dp, centre):
    result = run(dp, centre)
    assert result.status == dp.lib.HP_ODE_TERMINATED
    assert result.t == pytest.approx(centre - HALF_WIDTH, abs=1e-12)


def test_without_interior_points_the_dip_is_stepped_over(dp):
    """scipy's behaviour (inside = 0): the step ends show no sign change."""
    result = run(dp, 0.4, inside=0)
    assert result.status == dp.lib.HP_ODE_SUCCESS and result.t == 1.0


@pytest.mark.parametrize(("t_end", "centre"), [
    (1.0, 0.9),     # the last step [0.875, 1], its first interior point
    (1.0, 0.975),   # the last step, its last interior point
    (0.95, 0.89),   # a last step cut short by t_end: [0.875, 0.95], points 0.89 .. 0.935
    (0.95, 0.935),
])
def test_a_dip_inside_the_last_step_is_found(dp, t_end, centre):
    result = run(dp, centre, t_end)
    assert result.status == dp.lib.HP_ODE_TERMINATED
    assert result.t == pytest.approx(centre - HALF_WIDTH, abs=1e-12)


def test_the_first_of_two_dips_in_one_step_is_the_event(dp):
    result = run(dp, 0.45, second=0.4)
    assert result.status == dp.lib.HP_ODE_TERMINATED
    assert result.t == pytest.approx(0.4 - HALF_WIDTH, abs=1e-12)


def test_only_steps_with_an_end_below_inside_below_are_searched(dp):
    # g at the ends of [0.375, 0.5]: 1000 (0.025² - w²) = 0.609 and 1000 (0.1² - w²) = 9.98.
    missed = run(dp, 0.4, scale=1000.0, inside_below=0.5)
    assert missed.status == dp.lib.HP_ODE_SUCCESS
    found = run(dp, 0.4, scale=1000.0, inside_below=0.7)
    assert found.status == dp.lib.HP_ODE_TERMINATED
    assert found.t == pytest.approx(0.4 - HALF_WIDTH, abs=1e-12)


def test_inside_dt_adds_points_where_the_step_is_long(dp):
    # 0.3875 +- 0.004 lies between the points 0.375 and 0.4 of the 4-point grid ...
    assert run(dp, 0.3875).status == dp.lib.HP_ODE_SUCCESS
    # ... and contains 0.3846, a point of the 12-point grid (0.125/13 apart) that
    # inside_dt = 0.01 asks for.
    result = run(dp, 0.3875, inside_dt=0.01)
    assert result.status == dp.lib.HP_ODE_TERMINATED
    assert result.t == pytest.approx(0.3875 - HALF_WIDTH, abs=1e-12)
