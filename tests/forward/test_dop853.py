"""The compiled DOP853 integrator (halfpipe_cli/native/csrc/dop853.c) against scipy and
analytic solutions.

A throwaway cffi module is built once per session from dop853.c plus the small C right-hand
sides and event functions below; each is mirrored in Python for
``scipy.integrate.solve_ivp(method="DOP853")``.
"""

from __future__ import annotations

import math
import shutil
import subprocess
import threading
from types import SimpleNamespace

import numpy as np
import pytest
from _c_helpers import CSRC, build_module, header_cdef
from scipy.integrate import solve_ivp
from scipy.special import ellipk

EPS = np.finfo(float).eps

# ---------------------------------------------------------------------------------------------
# C side: right-hand sides and events.  ctx is a double[8]: p[0..3] for the rhs, p[4..7] for
# the events.

C_SOURCE = r"""
#include <math.h>
#include <string.h>
#include "dop853.h"

static int rhs_harmonic(void *c, double t, const double *y, double *f)
{ const double *p = c; (void)t; f[0] = y[1]; f[1] = -p[0] * p[0] * y[0]; return 0; }

static int rhs_decay(void *c, double t, const double *y, double *f)
{ const double *p = c; (void)t; f[0] = -p[0] * y[0]; return 0; }

static int rhs_pendulum(void *c, double t, const double *y, double *f)
{ const double *p = c; (void)t; f[0] = y[1]; f[1] = -p[0] * sin(y[0]); return 0; }

static int rhs_vdp(void *c, double t, const double *y, double *f)
{
    const double *p = c; (void)t;
    f[0] = y[1];
    f[1] = p[0] * (1.0 - y[0] * y[0]) * y[1] - y[0];
    return 0;
}

static int rhs_lorenz(void *c, double t, const double *y, double *f)
{
    const double *p = c; (void)t;
    f[0] = p[0] * (y[1] - y[0]);
    f[1] = y[0] * (p[1] - y[2]) - y[1];
    f[2] = y[0] * y[1] - p[2] * y[2];
    return 0;
}

static int rhs_ball(void *c, double t, const double *y, double *f)
{ const double *p = c; (void)t; f[0] = y[1]; f[1] = -p[0]; return 0; }

static int rhs_blowup(void *c, double t, const double *y, double *f)
{ (void)c; (void)t; f[0] = y[0] * y[0]; return 0; }

/* decay, but NaN once t > p[1] */
static int rhs_nan_after(void *c, double t, const double *y, double *f)
{ const double *p = c; f[0] = t > p[1] ? NAN : -p[0] * y[0]; return 0; }

/* decay, but fails with code (int)p[2] once t > p[1] */
static int rhs_fail_after(void *c, double t, const double *y, double *f)
{ const double *p = c; f[0] = -p[0] * y[0]; return t > p[1] ? (int)p[2] : 0; }

static double ev_y0_a(void *c, double t, const double *y)
{ const double *p = c; (void)t; return y[0] - p[4]; }
static double ev_y0_b(void *c, double t, const double *y)
{ const double *p = c; (void)t; return y[0] - p[5]; }
static double ev_y0_c(void *c, double t, const double *y)
{ const double *p = c; (void)t; return y[0] - p[6]; }
static double ev_t(void *c, double t, const double *y)
{ const double *p = c; (void)y; return t - p[7]; }
static double ev_graze(void *c, double t, const double *y)
{ const double *p = c; (void)y; return -(t - p[7]) * (t - p[7]); }

/* Re-entrancy: the outer rhs (harmonic) runs a whole inner integration (Lorenz) at every call
 * and checks it always gives the same answer. */
typedef struct {
    double w;
    double inner_ref[3];
    int have_ref;
    long inner_runs, inner_mismatch;
} nested_ctx;

static int rhs_harmonic_nested(void *c, double t, const double *y, double *f)
{
    nested_ctx *nc = c;
    double p[8] = {10.0, 28.0, 8.0 / 3.0, 0, 0, 0, 0, 0};
    double y0[3] = {1.0, 1.0, 1.0};
    hp_ode_options opt = {1e-8, 1e-10, 0.0, 0.0, 0};
    hp_ode_result r;
    int st = hp_dop853(rhs_lorenz, p, 3, 0.0, y0, 0.5, &opt, NULL, 0, &r, NULL);
    nc->inner_runs++;
    if (st != HP_ODE_SUCCESS) {
        nc->inner_mismatch++;
    } else if (!nc->have_ref) {
        memcpy(nc->inner_ref, r.y, sizeof nc->inner_ref);
        nc->have_ref = 1;
    } else if (memcmp(nc->inner_ref, r.y, sizeof nc->inner_ref) != 0) {
        nc->inner_mismatch++;
    }
    (void)t;
    f[0] = y[1];
    f[1] = -nc->w * nc->w * y[0];
    return 0;
}

/* Runs the nested problem; out[0..1] final state, out[2] inner runs, out[3] mismatches,
 * out[4] outer nfev, out[5..7] the inner result. */
int run_nested(double w, double t_end, double *out)
{
    nested_ctx nc;
    double y0[2] = {1.0, 0.0};
    hp_ode_options opt = {1e-9, 1e-12, 0.0, 0.0, 0};
    hp_ode_result r;
    int st;
    memset(&nc, 0, sizeof nc);
    nc.w = w;
    st = hp_dop853(rhs_harmonic_nested, &nc, 2, 0.0, y0, t_end, &opt, NULL, 0, &r, NULL);
    out[0] = r.y[0];
    out[1] = r.y[1];
    out[2] = (double)nc.inner_runs;
    out[3] = (double)nc.inner_mismatch;
    out[4] = (double)r.nfev;
    out[5] = nc.inner_ref[0];
    out[6] = nc.inner_ref[1];
    out[7] = nc.inner_ref[2];
    return st;
}
"""

RHS_NAMES = [
    "harmonic",
    "decay",
    "pendulum",
    "vdp",
    "lorenz",
    "ball",
    "blowup",
    "nan_after",
    "fail_after",
]
EVENT_NAMES = ["y0_a", "y0_b", "y0_c", "t", "graze"]

TEST_CDEF = "\n".join(
    [f"int rhs_{n}(void *, double, const double *, double *);" for n in RHS_NAMES]
    + [f"double ev_{n}(void *, double, const double *);" for n in EVENT_NAMES]
    + ["int run_nested(double w, double t_end, double *out);"]
)

# The same right-hand sides and events in Python, for scipy.
PY_RHS = {
    "harmonic": lambda p: lambda t, y: [y[1], -p[0] * p[0] * y[0]],
    "decay": lambda p: lambda t, y: [-p[0] * y[0]],
    "pendulum": lambda p: lambda t, y: [y[1], -p[0] * math.sin(y[0])],
    "vdp": lambda p: lambda t, y: [y[1], p[0] * (1.0 - y[0] * y[0]) * y[1] - y[0]],
    "lorenz": lambda p: (
        lambda t, y: [
            p[0] * (y[1] - y[0]),
            y[0] * (p[1] - y[2]) - y[1],
            y[0] * y[1] - p[2] * y[2],
        ]
    ),
    "ball": lambda p: lambda t, y: [y[1], -p[0]],
    "blowup": lambda p: lambda t, y: [y[0] * y[0]],
}
PY_EVENT = {
    "y0_a": lambda p: lambda t, y: y[0] - p[4],
    "y0_b": lambda p: lambda t, y: y[0] - p[5],
    "y0_c": lambda p: lambda t, y: y[0] - p[6],
    "t": lambda p: lambda t, y: t - p[7],
    "graze": lambda p: lambda t, y: -(t - p[7]) * (t - p[7]),
}


@pytest.fixture(scope="session")
def dp(tmp_path_factory):
    cdef = header_cdef("dop853.h") + "\n" + TEST_CDEF
    module = build_module(
        tmp_path_factory.mktemp("dop853"), "_dop853_test", cdef, C_SOURCE, ["dop853.c"]
    )
    return SimpleNamespace(ffi=module.ffi, lib=module.lib)


def _params(p):
    p = list(p)
    return p + [0.0] * (8 - len(p))


def integrate(
    dp,
    rhs,
    y0,
    t_span,
    p=(),
    rtol=1e-6,
    atol=1e-9,
    events=(),
    first_step=0.0,
    max_step=0.0,
    max_steps=0,
    record=0,
    record_y=True,
    log=0,
    samples=None,
    last_dense=False,
    n=None,
):
    """Run hp_dop853_ex; events are (name, direction, terminal) tuples."""
    ffi, lib = dp.ffi, dp.lib
    n = len(y0) if n is None else n
    ctx = ffi.new("double[8]", _params(p))
    y0c = ffi.new("double[]", [float(v) for v in y0] or [0.0])
    opt = ffi.new(
        "hp_ode_options *",
        {
            "rtol": rtol,
            "atol": atol,
            "first_step": first_step,
            "max_step": max_step,
            "max_steps": max_steps,
        },
    )
    ev = ffi.new("hp_event[]", max(len(events), 1))
    for i, (name, direction, terminal) in enumerate(events):
        ev[i].fn = ffi.addressof(lib, "ev_" + name)
        ev[i].direction = direction
        ev[i].terminal = terminal
    res = ffi.new("hp_ode_result *")
    keep = [ctx, y0c, opt, ev]
    rec = ffi.NULL
    if record:
        rt = ffi.new("double[]", record)
        ry = ffi.new("double[]", record * max(n, 1)) if record_y else ffi.NULL
        rec = ffi.new(
            "hp_ode_record *", {"t": rt, "y": ry, "capacity": record, "count": -5, "overflow": 7}
        )
        keep += [rt, ry]
    extras = ffi.new("hp_ode_extras *")
    if log:
        li = ffi.new("int[]", log)
        lt = ffi.new("double[]", log)
        ly = ffi.new("double[]", log * max(n, 1))
        # cffi: the owner of each buffer must stay referenced (a struct field does not own)
        lg = ffi.new("hp_ode_event_log *", {"index": li, "t": lt, "y": ly, "capacity": log})
        extras.event_log = lg
        keep += [li, lt, ly, lg]
    if samples is not None:
        st_ = ffi.new("double[]", [float(v) for v in samples] or [0.0])
        sy = ffi.new("double[]", max(len(samples), 1) * max(n, 1))
        smp = ffi.new("hp_ode_samples *", {"t": st_, "y": sy, "count": len(samples)})
        extras.samples = smp
        keep += [st_, sy, smp]
    if last_dense:
        dense = ffi.new("hp_dop853_dense *")
        extras.last_dense = dense
        keep.append(dense)
    rhs_fn = ffi.addressof(lib, "rhs_" + rhs) if rhs else ffi.NULL
    ret = lib.hp_dop853_ex(
        rhs_fn, ctx, n, t_span[0], y0c, t_span[1], opt, ev, len(events), res, rec, extras
    )
    out = SimpleNamespace(
        ret=ret,
        status=res.status,
        event_index=res.event_index,
        rhs_code=res.rhs_code,
        t=res.t,
        t_fail=res.t_fail,
        y=np.array([res.y[i] for i in range(max(min(n, 16), 0))]),
        nsteps=res.nsteps,
        naccepted=res.naccepted,
        nrejected=res.nrejected,
        nfev=res.nfev,
        nevents=res.nevents,
    )
    if record:
        k = rec.count
        out.rec_count, out.rec_overflow, out.rec_total = rec.count, rec.overflow, rec.total
        out.rec_t = np.array([rt[i] for i in range(k)])
        out.rec_y = (
            np.array([[ry[i * n + j] for j in range(n)] for i in range(k)]) if record_y else None
        )
    if log:
        k = lg.count
        out.log_count, out.log_overflow, out.log_total = lg.count, lg.overflow, lg.total
        out.log_index = [li[i] for i in range(k)]
        out.log_t = np.array([lt[i] for i in range(k)])
        out.log_y = np.array([[ly[i * n + j] for j in range(n)] for i in range(k)]).reshape(k, n)
    if samples is not None:
        out.filled = smp.filled
        out.samples_y = np.array([[sy[i * n + j] for j in range(n)] for i in range(out.filled)])
    if last_dense:
        out.dense = dense
    out._keep = keep
    return out


def scipy_solve(rhs, y0, t_span, p=(), rtol=1e-6, atol=1e-9, events=(), **kw):
    p = _params(p)
    evs = []
    for name, direction, terminal in events:
        f = PY_EVENT[name](p)
        f.direction = direction
        f.terminal = terminal
        evs.append(f)
    return solve_ivp(
        PY_RHS[rhs](p),
        t_span,
        list(y0),
        method="DOP853",
        rtol=rtol,
        atol=atol,
        events=evs or None,
        **kw,
    )


def scipy_event_log(sol):
    """scipy's t_events/y_events merged into (index, t, y) sorted chronologically (stable)."""
    rows = [
        (i, t, y)
        for i, ts in enumerate(sol.t_events)
        for t, y in zip(ts, sol.y_events[i], strict=True)
    ]
    direction = 1.0 if sol.t[-1] >= sol.t[0] else -1.0
    rows.sort(key=lambda r: direction * r[1])
    return rows


# ---------------------------------------------------------------------------------------------
# Build hygiene


def test_c_source_compiles_warning_free(tmp_path):
    cc = shutil.which("gcc") or shutil.which("cc")
    if cc is None:
        pytest.skip("no C compiler")
    proc = subprocess.run(
        [
            cc,
            "-O2",
            "-std=c99",
            "-fPIC",
            "-Wall",
            "-Wextra",
            "-pedantic",
            "-Werror",
            "-c",
            str(CSRC / "dop853.c"),
            "-I",
            str(CSRC),
            "-o",
            str(tmp_path / "dop853.o"),
        ],
        capture_output=True,
        text=True,
        check=False,
    )
    assert proc.returncode == 0, proc.stderr
    assert proc.stderr == ""


def test_header_constants(dp):
    lib = dp.lib
    assert lib.HP_ODE_MAX_DIM == 16
    codes = [
        lib.HP_ODE_SUCCESS,
        lib.HP_ODE_TERMINATED,
        lib.HP_ODE_BAD_INPUT,
        lib.HP_ODE_STEP_TOO_SMALL,
        lib.HP_ODE_MAX_STEPS,
        lib.HP_ODE_RHS_FAILED,
        lib.HP_ODE_NONFINITE,
    ]
    assert codes[:2] == [0, 1]
    assert all(c < 0 for c in codes[2:])
    messages = [dp.ffi.string(lib.hp_ode_status_message(c)).decode() for c in codes]
    assert len(set(messages)) == len(codes)
    assert dp.ffi.string(lib.hp_ode_status_message(12345)).decode() == "unknown status"


# ---------------------------------------------------------------------------------------------
# Final states and step counts against scipy

PROBLEMS = {
    # name: (rhs, params, y0, t_span, exact solution or None)
    "harmonic": (
        "harmonic",
        [1.3],
        [1.0, 0.0],
        (0.0, 10.0),
        lambda t: np.array([math.cos(1.3 * t), -1.3 * math.sin(1.3 * t)]),
    ),
    "harmonic_backward": (
        "harmonic",
        [1.3],
        [math.cos(13.0), -1.3 * math.sin(13.0)],
        (10.0, 0.0),
        lambda t: np.array([math.cos(1.3 * t), -1.3 * math.sin(1.3 * t)]),
    ),
    "decay": ("decay", [0.7], [2.0], (0.0, 10.0), lambda t: np.array([2.0 * math.exp(-0.7 * t)])),
    "pendulum": ("pendulum", [9.81], [2.5, 0.0], (0.0, 5.0), None),
    "vdp": ("vdp", [1.0], [2.0, 0.0], (0.0, 20.0), None),
    "lorenz": ("lorenz", [10.0, 28.0, 8.0 / 3.0], [1.0, 1.0, 1.0], (0.0, 2.0), None),
}
TOLS = [(1e-3, 1e-6), (1e-6, 1e-9), (1e-10, 1e-12)]


@pytest.mark.parametrize("rtol,atol", TOLS, ids=["loose", "medium", "tight"])
@pytest.mark.parametrize("problem", list(PROBLEMS))
def test_matches_scipy(dp, problem, rtol, atol):
    rhs, p, y0, span, exact = PROBLEMS[problem]
    c = integrate(dp, rhs, y0, span, p, rtol, atol)
    s = scipy_solve(rhs, y0, span, p, rtol, atol)
    assert c.ret == c.status == 0 and s.status == 0
    assert c.t == span[1]
    ys = s.y[:, -1]
    tol = atol + rtol * np.abs(ys)
    assert np.all(np.abs(c.y - ys) <= 5 * tol), (c.y, ys)
    # Step counts: the algorithm is scipy's, so they agree (identical in nearly every case;
    # roundoff in the error estimate of tiny steps can flip a single accept/reject decision).
    assert abs(c.naccepted - (len(s.t) - 1)) <= 2
    assert c.nsteps == c.naccepted + c.nrejected
    assert c.nfev == 2 + 12 * c.nsteps  # f(t0), the initial-step probe, 12 per attempted step
    assert abs(c.nfev - s.nfev) <= 2 * 12
    if exact is not None:
        err_c = np.max(np.abs(c.y - exact(span[1])))
        err_s = np.max(np.abs(ys - exact(span[1])))
        assert err_c <= 2 * err_s + 1e-14
        assert err_c <= 100 * (atol + rtol * np.max(np.abs(exact(span[1]))))


@pytest.mark.parametrize("problem", ["harmonic", "harmonic_backward", "decay", "vdp", "lorenz"])
def test_step_sequence_identical_to_scipy(dp, problem):
    """Away from roundoff-dominated error estimates the accepted steps coincide with scipy's.

    Not bit for bit: numpy's BLAS sums the stages in another order, and the cancellation in the
    error estimate (worst in the tiny first step) turns that into relative differences of up to
    ~1e-7 in the step sizes.
    A different accept/reject decision would show up as differences of whole percents.
    """
    rhs, p, y0, span, _ = PROBLEMS[problem]
    c = integrate(dp, rhs, y0, span, p, 1e-6, 1e-9, record=5000)
    s = scipy_solve(rhs, y0, span, p, 1e-6, 1e-9)
    assert c.rec_count == len(s.t)
    np.testing.assert_allclose(c.rec_t, s.t, rtol=1e-6, atol=0)
    np.testing.assert_allclose(c.rec_y, s.y.T, rtol=0, atol=1e-6)
    assert c.nfev == s.nfev
    assert c.nrejected == s.nfev // 12 - len(s.t) + 1  # scipy's nfev = 2 + 12*(accepted+rejected)


def test_explicit_first_and_max_step(dp):
    rhs, p, y0, span, exact = PROBLEMS["harmonic"]
    c = integrate(dp, rhs, y0, span, p, 1e-8, 1e-10, first_step=1e-3, max_step=0.25, record=1000)
    s = scipy_solve(rhs, y0, span, p, 1e-8, 1e-10, first_step=1e-3, max_step=0.25)
    assert c.status == 0
    assert c.rec_t[1] == pytest.approx(1e-3, abs=0)
    assert np.max(np.diff(c.rec_t)) <= 0.25 * (1 + 1e-12)
    assert c.naccepted == len(s.t) - 1
    assert c.nfev == 1 + 12 * c.nsteps == s.nfev  # no initial-step probe
    np.testing.assert_allclose(c.y, s.y[:, -1], rtol=0, atol=1e-12)
    np.testing.assert_allclose(c.y, exact(10.0), rtol=0, atol=1e-8)


def test_tiny_rtol_is_raised_like_scipy(dp):
    rhs, p, y0, span, _ = PROBLEMS["decay"]
    a = integrate(dp, rhs, y0, span, p, 0.0, 1e-14)
    b = integrate(dp, rhs, y0, span, p, 100 * EPS, 1e-14)
    assert a.status == b.status == 0
    assert a.naccepted == b.naccepted and np.array_equal(a.y, b.y)


# ---------------------------------------------------------------------------------------------
# Events


def test_terminal_event_ball_hits_ground(dp):
    g, h0 = 9.81, 10.0
    t_hit = math.sqrt(2 * h0 / g)
    events = [("y0_a", -1, 1)]
    c = integrate(
        dp, "ball", [h0, 0.0], (0.0, 10.0), [g], 1e-6, 1e-9, events=events, record=100, log=10
    )
    s = scipy_solve("ball", [h0, 0.0], (0.0, 10.0), [g], 1e-6, 1e-9, events=events)
    assert c.ret == c.status == 1 and s.status == 1
    assert c.event_index == 0
    assert abs(c.t - t_hit) <= 1e-12
    assert abs(c.t - s.t_events[0][0]) <= 1e-13
    np.testing.assert_allclose(c.y, [0.0, -g * t_hit], atol=1e-11)
    np.testing.assert_allclose(c.y, s.y_events[0][0], atol=1e-12)
    # The record ends at the event, like scipy's sol.t.
    assert c.rec_t[-1] == c.t and np.array_equal(c.rec_y[-1], c.y)
    np.testing.assert_allclose(c.rec_t, s.t, rtol=1e-13)
    assert c.log_index == [0] and c.log_t[0] == c.t and c.nevents == 1
    assert c.nfev == s.nfev


def test_terminal_event_pendulum_crosses_zero_going_up(dp):
    w2, theta0 = 9.81, 1.0
    period = 4 * ellipk(math.sin(theta0 / 2) ** 2) / math.sqrt(w2)
    events = [("y0_a", +1, 1)]  # theta - 0, only upward crossings: at 3/4 of the period
    c = integrate(dp, "pendulum", [theta0, 0.0], (0.0, 10.0), [w2], 1e-12, 1e-12, events=events)
    s = scipy_solve("pendulum", [theta0, 0.0], (0.0, 10.0), [w2], 1e-12, 1e-12, events=events)
    assert c.status == 1 and c.event_index == 0
    assert abs(c.t - 0.75 * period) <= 1e-10
    assert abs(c.t - s.t_events[0][0]) <= 1e-10
    assert abs(c.y[0]) <= 1e-12 and c.y[1] > 0
    # energy conservation at the event: theta' = sqrt(2 w2 (1 - cos theta0))
    assert c.y[1] == pytest.approx(math.sqrt(2 * w2 * (1 - math.cos(theta0))), abs=1e-9)


@pytest.mark.parametrize("direction", [0, 1, -1])
def test_nonterminal_events_and_direction_filter(dp, direction):
    # x = cos t: zeros at pi/2 + k pi; going down at pi/2 + 2k pi, going up at 3pi/2 + 2k pi.
    events = [("y0_a", direction, 0)]
    c = integrate(
        dp, "harmonic", [1.0, 0.0], (0.0, 20.0), [1.0], 1e-12, 1e-12, events=events, log=50
    )
    s = scipy_solve("harmonic", [1.0, 0.0], (0.0, 20.0), [1.0], 1e-12, 1e-12, events=events)
    assert c.status == 0 and c.t == 20.0
    roots = np.array([math.pi / 2 + k * math.pi for k in range(6)])  # the 6 in [0, 20]
    if direction == 1:
        roots = roots[1::2]
    elif direction == -1:
        roots = roots[0::2]
    assert c.log_count == c.nevents == len(roots) == len(s.t_events[0])
    np.testing.assert_allclose(c.log_t, roots, rtol=0, atol=1e-10)
    np.testing.assert_allclose(c.log_t, s.t_events[0], rtol=0, atol=1e-11)
    np.testing.assert_allclose(c.log_y[:, 0], 0.0, atol=1e-12)
    np.testing.assert_allclose(c.log_y[:, 1], -np.sin(roots), atol=1e-10)
    np.testing.assert_allclose(c.log_y, s.y_events[0], atol=1e-11)
    assert c.log_index == [0] * len(roots)


def test_backward_integration_events(dp):
    events = [("y0_a", 0, 0), ("y0_a", -1, 0)]
    y0 = [math.cos(10.0), -math.sin(10.0)]
    c = integrate(dp, "harmonic", y0, (10.0, 0.0), [1.0], 1e-12, 1e-12, events=events, log=50)
    s = scipy_solve("harmonic", y0, (10.0, 0.0), [1.0], 1e-12, 1e-12, events=events)
    assert c.status == 0 and c.t == 0.0
    expected = scipy_event_log(s)
    assert [i for i, _, _ in expected] == c.log_index
    np.testing.assert_allclose(c.log_t, [t for _, t, _ in expected], atol=1e-11)
    # descending times (ties: both events at the same root, in index order)
    assert np.all(np.diff(c.log_t) <= 0)
    # the roots in [0, 10], in the order met
    all_roots = sorted((math.pi / 2 + k * math.pi for k in range(3)), reverse=True)
    np.testing.assert_allclose(
        [t for i, t in zip(c.log_index, c.log_t, strict=True) if i == 0], all_roots, atol=1e-10
    )
    # going backwards, "direction -1" means x decreases along the integration, i.e. as t
    # decreases: the roots where cos is increasing in t (sin < 0), here only 3pi/2
    np.testing.assert_allclose(
        [t for i, t in zip(c.log_index, c.log_t, strict=True) if i == 1],
        [3 * math.pi / 2],
        atol=1e-10,
    )


def test_several_events_in_one_step_earliest_terminal_wins(dp):
    # y = exp(-t) crosses 0.5, then 0.3, then 0.1.  Index 0 (0.1) and 2 (0.3) are terminal,
    # index 1 (0.5) is not.  Loose tolerances make big steps, so several roots share a step.
    p = [1.0, 0, 0, 0, 0.1, 0.5, 0.3, 0]
    events = [("y0_a", 0, 1), ("y0_b", 0, 0), ("y0_c", 0, 1)]
    c = integrate(dp, "decay", [1.0], (0.0, 10.0), p, 1e-3, 1e-6, events=events, log=10, record=50)
    s = scipy_solve("decay", [1.0], (0.0, 10.0), p, 1e-3, 1e-6, events=events)
    assert c.status == 1 == s.status
    assert c.event_index == 2
    assert c.log_index == [1, 2]  # 0.1 lies beyond the terminal event and is not reported
    assert [len(te) for te in s.t_events] == [0, 1, 1]
    np.testing.assert_allclose(c.log_t, [s.t_events[1][0], s.t_events[2][0]], rtol=0, atol=1e-9)
    assert c.t == c.log_t[1]
    np.testing.assert_allclose(c.t, math.log(1 / 0.3), rtol=1e-3)
    np.testing.assert_allclose(c.y, [0.3], atol=1e-14)  # the event equation is solved to ~eps
    # the roots for 0.5, 0.3 (and 0.1) all lie in the last step
    assert not np.any((c.rec_t > c.log_t[0]) & (c.rec_t < c.log_t[1]))
    assert c.rec_t[-2] < c.log_t[0] and c.rec_t[-1] == c.t
    assert c.nfev == s.nfev


def test_terminal_after_k_occurrences(dp):
    events = [("y0_a", 0, 2)]
    c = integrate(
        dp, "harmonic", [1.0, 0.0], (0.0, 20.0), [1.0], 1e-12, 1e-12, events=events, log=10
    )
    s = scipy_solve("harmonic", [1.0, 0.0], (0.0, 20.0), [1.0], 1e-12, 1e-12, events=events)
    assert c.status == 1 == s.status and c.event_index == 0
    assert abs(c.t - 1.5 * math.pi) <= 1e-10
    np.testing.assert_allclose(c.log_t, s.t_events[0], atol=1e-11)
    assert c.log_count == 2


@pytest.mark.parametrize("direction", [0, 1, -1])
def test_root_exactly_at_a_step_end(dp, direction):
    """g = t - t_k, t_k an accepted step end: scipy sees it at that step and again at the next."""
    rtol, atol = 1e-8, 1e-10
    base = integrate(dp, "harmonic", [1.0, 0.0], (0.0, 10.0), [1.0], rtol, atol, record=1000)
    base_s = scipy_solve("harmonic", [1.0, 0.0], (0.0, 10.0), [1.0], rtol, atol)
    k = 5
    t_k, t_ks = base.rec_t[k], base_s.t[k]
    assert t_k == pytest.approx(t_ks, rel=1e-6)  # the same step, up to amplified roundoff
    events = [("t", direction, 0)]
    c = integrate(
        dp,
        "harmonic",
        [1.0, 0.0],
        (0.0, 10.0),
        [1.0, 0, 0, 0, 0, 0, 0, t_k],
        rtol,
        atol,
        events=events,
        log=10,
    )
    s = scipy_solve(
        "harmonic",
        [1.0, 0.0],
        (0.0, 10.0),
        [1.0, 0, 0, 0, 0, 0, 0, t_ks],
        rtol,
        atol,
        events=events,
    )
    assert len(s.t_events[0]) == c.log_count == {0: 2, 1: 2, -1: 0}[direction]
    assert np.all(c.log_t == t_k)  # exactly the step end, twice
    np.testing.assert_allclose(
        c.log_y, np.tile(base.rec_y[k], (c.log_count, 1)), rtol=0, atol=1e-15
    )
    assert c.nfev == s.nfev  # 2 dense outputs built (or none)

    # terminal: stops exactly at the step end
    c = integrate(
        dp,
        "harmonic",
        [1.0, 0.0],
        (0.0, 10.0),
        [1.0, 0, 0, 0, 0, 0, 0, t_k],
        rtol,
        atol,
        events=[("t", 0, 1)],
        record=100,
    )
    assert c.status == 1 and c.t == t_k and c.naccepted == k
    np.testing.assert_allclose(c.y, base.rec_y[k], rtol=0, atol=1e-15)


def test_event_at_t0_is_seen_by_the_first_step(dp):
    events = [("t", 0, 0)]  # g = t - 0, zero at t0
    c = integrate(dp, "decay", [1.0], (0.0, 1.0), [1.0], events=events, log=5)
    s = scipy_solve("decay", [1.0], (0.0, 1.0), [1.0], events=events)
    assert list(s.t_events[0]) == [0.0]
    assert c.log_index == [0] and list(c.log_t) == [0.0]
    assert c.log_y[0][0] == 1.0


def test_grazing_event(dp):
    # g = -(t - 1.5)^2 touches zero without a sign change: no event, as in scipy ...
    p = [1.0, 0, 0, 0, 0, 0, 0, 1.5]
    events = [("graze", 0, 0)]
    c = integrate(dp, "harmonic", [1.0, 0.0], (0.0, 3.0), p, 1e-8, 1e-10, events=events, log=5)
    s = scipy_solve("harmonic", [1.0, 0.0], (0.0, 3.0), p, 1e-8, 1e-10, events=events)
    assert c.log_count == 0 == len(s.t_events[0]) and c.status == 0
    # ... unless a step ends exactly at the touching point (here: the end of the interval).
    c = integrate(
        dp, "harmonic", [1.0, 0.0], (0.0, 1.5), p, 1e-8, 1e-10, events=[("graze", 0, 1)], log=5
    )
    s = scipy_solve("harmonic", [1.0, 0.0], (0.0, 1.5), p, 1e-8, 1e-10, events=[("graze", 0, 1)])
    assert c.status == 1 == s.status and c.t == 1.5 == s.t_events[0][0]


def test_samples_match_scipy_t_eval(dp):
    t_eval = np.linspace(0.0, 10.0, 41)
    c = integrate(dp, "harmonic", [1.0, 0.0], (0.0, 10.0), [1.3], 1e-9, 1e-12, samples=t_eval)
    s = scipy_solve("harmonic", [1.0, 0.0], (0.0, 10.0), [1.3], 1e-9, 1e-12, t_eval=t_eval)
    assert c.filled == 41
    np.testing.assert_allclose(c.samples_y, s.y.T, rtol=0, atol=5e-9)
    exact = np.stack([np.cos(1.3 * t_eval), -1.3 * np.sin(1.3 * t_eval)], axis=1)
    np.testing.assert_allclose(c.samples_y, exact, rtol=0, atol=1e-8)
    assert c.samples_y[0].tolist() == [1.0, 0.0]
    assert c.nfev == s.nfev  # 3 extra evaluations for every step that contains a sample

    # with a terminal event: samples up to the event only
    g, t_hit = 9.81, math.sqrt(20 / 9.81)
    t_eval = np.linspace(0.0, 3.0, 31)
    events = [("y0_a", -1, 1)]
    c = integrate(dp, "ball", [10.0, 0.0], (0.0, 3.0), [g], events=events, samples=t_eval)
    s = scipy_solve("ball", [10.0, 0.0], (0.0, 3.0), [g], events=events, t_eval=t_eval)
    assert c.filled == np.count_nonzero(t_eval <= t_hit) == s.y.shape[1]
    np.testing.assert_allclose(
        c.samples_y[:, 0], 10.0 - 0.5 * g * t_eval[: c.filled] ** 2, atol=1e-11
    )
    np.testing.assert_allclose(c.samples_y, s.y.T, atol=1e-12)


def test_last_dense_output(dp):
    c = integrate(
        dp, "harmonic", [1.0, 0.0], (0.0, 10.0), [1.0], 1e-10, 1e-12, record=500, last_dense=True
    )
    d = c.dense
    assert d.n == 2 and d.t == 10.0 and d.t_old == c.rec_t[-2]
    y = dp.ffi.new("double[2]")
    dp.lib.hp_dop853_dense_eval(d, d.t_old, y)
    assert list(y) == list(c.rec_y[-2])  # exact at the left end
    dp.lib.hp_dop853_dense_eval(d, d.t, y)
    np.testing.assert_allclose(list(y), c.y, rtol=0, atol=4 * EPS)
    for frac in (0.25, 0.5, 0.9):
        tm = d.t_old + frac * d.h
        dp.lib.hp_dop853_dense_eval(d, tm, y)
        np.testing.assert_allclose(list(y), [math.cos(tm), -math.sin(tm)], atol=1e-9)
    assert c.nfev == 2 + 12 * c.nsteps + 3  # building it cost 3 evaluations


# ---------------------------------------------------------------------------------------------
# Failures


def test_nan_from_rhs_stops_at_once(dp):
    c = integrate(dp, "nan_after", [1.0], (0.0, 2.0), [1.0, 0.5], record=100)
    assert c.ret == c.status == dp.lib.HP_ODE_NONFINITE
    # t_fail: the time of the (stage) evaluation that gave NaN; t: the last accepted point.  The
    # trial step from t reached past 0.5, and the integration stopped there and then.
    assert c.t < 0.5 < c.t_fail
    assert c.naccepted >= 1 and c.nrejected == 1 and c.nsteps == c.naccepted + 1
    assert np.all(np.isfinite(c.y))
    assert c.y[0] == pytest.approx(math.exp(-c.t), rel=1e-5)
    assert c.rec_t[-1] == c.t
    # nothing was attempted after the NaN: a NaN on the first call also stops at once
    c = integrate(dp, "nan_after", [1.0], (0.0, 2.0), [1.0, -1.0])
    assert c.status == dp.lib.HP_ODE_NONFINITE and c.t == 0.0 and c.t_fail == 0.0 and c.nfev == 1


def test_rhs_failure_code_is_propagated(dp):
    c = integrate(dp, "fail_after", [1.0], (0.0, 2.0), [1.0, 1.0, 42.0])
    assert c.ret == c.status == dp.lib.HP_ODE_RHS_FAILED
    assert c.rhs_code == 42
    assert c.t_fail > 1.0 and c.t <= 1.0
    assert c.y[0] == pytest.approx(math.exp(-c.t), rel=1e-5)
    ok = integrate(dp, "fail_after", [1.0], (0.0, 0.9), [1.0, 1.0, 42.0])
    assert ok.status == 0 and ok.rhs_code == 0


def test_max_steps_exhausted(dp):
    c = integrate(dp, "harmonic", [1.0, 0.0], (0.0, 1000.0), [1.0], max_steps=7, record=20)
    assert c.ret == c.status == dp.lib.HP_ODE_MAX_STEPS
    assert c.nsteps == 7 == c.naccepted + c.nrejected
    assert c.t < 1000.0 and c.t == c.rec_t[-1]
    np.testing.assert_allclose(c.y, [math.cos(c.t), -math.sin(c.t)], atol=1e-5)


def test_finite_time_blowup(dp):
    # y' = y^2, y(0) = 1: y = 1/(1 - t) blows up at t = 1.
    c = integrate(dp, "blowup", [1.0], (0.0, 2.0), rtol=1e-6, atol=1e-9)
    s = scipy_solve("blowup", [1.0], (0.0, 2.0), rtol=1e-6, atol=1e-9)
    assert c.status in (dp.lib.HP_ODE_STEP_TOO_SMALL, dp.lib.HP_ODE_NONFINITE)
    assert s.status == -1
    assert abs(c.t - 1.0) < 1e-3
    assert c.y[0] > 1e3 and np.isfinite(c.y[0])


def test_bad_input(dp):
    lib = dp.lib
    bad = lib.HP_ODE_BAD_INPUT
    y0 = [1.0]
    cases = [
        {"y0": [], "n": 0},
        {"y0": [1.0] * 17},
        {"y0": [math.nan]},
        {"rtol": math.nan},
        {"rtol": -1e-6},
        {"atol": -1.0},
        {"first_step": -0.1},
        {"first_step": 5.0},  # exceeds |t_end - t0| = 1
        {"max_step": -1.0},
        {"max_steps": -1},
        {"events": [("y0_a", 0, -1)]},
        {"samples": [0.5, 0.2]},  # not increasing
        {"samples": [0.5, 1.5]},  # outside [t0, t_end]
        {"span": (0.0, math.inf)},
        {"rhs": None},
    ]
    for case in cases:
        case = dict(case)
        span = case.pop("span", (0.0, 1.0))
        rhs = case.pop("rhs", "decay")
        yy = case.pop("y0", y0)
        c = integrate(dp, rhs, yy, span, [1.0], **case)
        assert c.ret == c.status == bad, case
        assert c.nfev == 0 and c.nsteps == 0
    # too many events
    ffi = dp.ffi
    res = ffi.new("hp_ode_result *")
    ev = ffi.new("hp_event[]", 33)
    for e in ev:
        e.fn = ffi.addressof(lib, "ev_t")
    y = ffi.new("double[1]", [1.0])
    ctx = ffi.new("double[8]")
    assert (
        lib.hp_dop853(
            ffi.addressof(lib, "rhs_decay"), ctx, 1, 0.0, y, 1.0, ffi.NULL, ev, 33, res, ffi.NULL
        )
        == bad
    )
    ev[0].fn = ffi.NULL
    assert (
        lib.hp_dop853(
            ffi.addressof(lib, "rhs_decay"), ctx, 1, 0.0, y, 1.0, ffi.NULL, ev, 1, res, ffi.NULL
        )
        == bad
    )
    # NULL options = scipy's defaults (rtol 1e-3, atol 1e-6)
    assert (
        lib.hp_dop853(
            ffi.addressof(lib, "rhs_decay"),
            ctx,
            1,
            0.0,
            y,
            1.0,
            ffi.NULL,
            ffi.NULL,
            0,
            res,
            ffi.NULL,
        )
        == 0
    )
    s = solve_ivp(lambda t, y: [-0.0 * y[0]], (0.0, 1.0), [1.0], method="DOP853")
    assert res.naccepted == len(s.t) - 1 and res.y[0] == 1.0  # ctx zeros: y' = 0


def test_empty_interval(dp):
    c = integrate(dp, "decay", [2.0], (1.0, 1.0), [1.0], record=5)
    assert c.status == 0 and c.t == 1.0 and c.y[0] == 2.0
    assert c.naccepted == 0 and c.nfev == 1 and c.rec_count == 1
    # an event that is exactly zero at t0 occurs there (as scipy)
    c = integrate(
        dp, "decay", [2.0], (1.0, 1.0), [1.0, 0, 0, 0, 0, 0, 0, 1.0], events=[("t", 1, 1)], log=2
    )
    s = scipy_solve("decay", [2.0], (1.0, 1.0), [1.0, 0, 0, 0, 0, 0, 0, 1.0], events=[("t", 1, 1)])
    assert c.status == 1 == s.status and c.event_index == 0 and c.log_t.tolist() == [1.0]


# ---------------------------------------------------------------------------------------------
# Recording


def test_record_points_and_overflow(dp):
    rhs, p, y0, span, _ = PROBLEMS["vdp"]
    full = integrate(dp, rhs, y0, span, p, 1e-6, 1e-9, record=1000)
    assert full.rec_count == full.rec_total == full.naccepted + 1 and full.rec_overflow == 0
    assert full.rec_t[0] == 0.0 and full.rec_y[0].tolist() == y0
    assert full.rec_t[-1] == 20.0 and np.array_equal(full.rec_y[-1], full.y)
    assert np.all(np.diff(full.rec_t) > 0)

    small = integrate(dp, rhs, y0, span, p, 1e-6, 1e-9, record=3)
    assert small.rec_count == 3 and small.rec_overflow == 1 and small.rec_total == full.rec_count
    assert np.array_equal(small.rec_t, full.rec_t[:3]) and np.array_equal(
        small.rec_y, full.rec_y[:3]
    )
    assert np.array_equal(small.y, full.y)  # integration went on regardless

    times_only = integrate(dp, rhs, y0, span, p, 1e-6, 1e-9, record=1000, record_y=False)
    assert np.array_equal(times_only.rec_t, full.rec_t)


def test_event_log_overflow(dp):
    c = integrate(dp, "harmonic", [1.0, 0.0], (0.0, 20.0), [1.0], events=[("y0_a", 0, 0)], log=2)
    assert c.log_count == 2 and c.log_overflow == 1 and c.log_total == c.nevents == 6


# ---------------------------------------------------------------------------------------------
# Re-entrancy and thread safety


def test_reentrant_nested_integration(dp):
    out = dp.ffi.new("double[8]")
    assert dp.lib.run_nested(1.0, 5.0, out) == 0
    plain = integrate(dp, "harmonic", [1.0, 0.0], (0.0, 5.0), [1.0], 1e-9, 1e-12)
    assert [out[0], out[1]] == plain.y.tolist()  # the nested calls did not disturb the outer one
    assert out[2] == out[4] == plain.nfev  # one inner integration per outer rhs evaluation
    assert out[3] == 0  # every inner integration gave the identical result
    inner = integrate(
        dp, "lorenz", [1.0, 1.0, 1.0], (0.0, 0.5), [10.0, 28.0, 8.0 / 3.0], 1e-8, 1e-10
    )
    assert [out[5], out[6], out[7]] == inner.y.tolist()


def test_thread_safety(dp):
    jobs = [
        ("vdp", [1.0], [2.0, 0.0], (0.0, 20.0), [("y0_a", 0, 0)]),
        ("lorenz", [10.0, 28.0, 8.0 / 3.0], [1.0, 1.0, 1.0], (0.0, 2.0), []),
        ("pendulum", [9.81], [2.5, 0.0], (0.0, 5.0), [("y0_a", 1, 0)]),
        ("harmonic", [1.3], [1.0, 0.0], (10.0, 0.0), [("y0_a", 0, 0)]),
    ]

    def run(job):
        rhs, p, y0, span, events = job
        r = integrate(dp, rhs, y0, span, p, 1e-11, 1e-12, events=events, log=64, record=2000)
        return (r.y.tolist(), r.nfev, r.log_t.tolist(), r.rec_t.tolist())

    reference = [run(job) for job in jobs]
    results = [[None] * 6 for _ in jobs]
    errors = []

    def worker(k):
        try:
            for i in range(6):
                results[k][i] = run(jobs[k])
        except Exception as exc:  # noqa: BLE001 - any failure in a thread is reported below
            errors.append(exc)

    threads = [threading.Thread(target=worker, args=(k,)) for k in range(len(jobs))]
    for th in threads:
        th.start()
    for th in threads:
        th.join()
    assert not errors
    for k in range(len(jobs)):
        assert all(r == reference[k] for r in results[k])
