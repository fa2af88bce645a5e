/*
 * ride.c -- ramps, the ride right-hand side, events, junctions and the
 * hp_dop853 driver (see ride.h).  C99, re-entrant, no static mutable state.
 */
#include <float.h>
#include <math.h>
#include <stddef.h>
#include <string.h>

#include "halfpipe_model.h"
#include "ride.h"

/* Singularity margins (documented in docs/forward.md): the integration stops
 * with HP_RIDE_SINGULAR before any of them reaches zero. */
#define RIDE_CENTRE_MARGIN 1e-6       /* 1 - h kappa */
#define RIDE_LEVER_MARGIN 1e-4        /* |R x P_sigma| / (|R| |P_sigma|) */
#define RIDE_DENOMINATOR_MARGIN 1e-4  /* 1 - h kappa - h_sigma^2/2 (paper, approx) */
/* The loss-of-contact test (what each is for: ride.h). */
const double hp_ride_leave_tolerance = 1e-9;
const int hp_ride_leave_samples = 8;
const double hp_ride_leave_samples_below = 2.0;
const double hp_ride_leave_sample_dt = 2e-3;

/* The segment-end event: u - u_end while the rider moves forward (sigma' >= 0), so its
 * root is the crossing; plus RIDE_TURN_WEIGHT * |sigma'| once the rider moves back.  A step
 * that passes the end, turns (a stall above the end: free fall on a vertical) and comes
 * back below it within the step would show u - u_end < 0 at both of its ends and the
 * crossing would be missed; with the term the value stays > 0 after the turn (for any
 * fall back of less than 2 g RIDE_TURN_WEIGHT^2 = 20 m within one step), and the crossing
 * comes before the stall.  Continuous, so Brent's method finds the root as before. */
#define RIDE_TURN_WEIGHT 1.0 /* s */

static double segment_end_value(const double *y, double u_end)
{
    return y[0] - u_end + RIDE_TURN_WEIGHT * fmax(0.0, -y[2]);
}

/* ------------------------------------------------------------------------ */
/* Ramps                                                                     */

/* Value and first three derivatives of sum c[k] t^k (k = 0..deg). */
static void poly_eval(const double *c, int deg, double t, double *d)
{
    double p0 = c[deg], p1 = 0.0, p2 = 0.0, p3 = 0.0;
    int k;
    for (k = deg - 1; k >= 0; k--) {
        p3 = p3 * t + p2;
        p2 = p2 * t + p1;
        p1 = p1 * t + p0;
        p0 = p0 * t + c[k];
    }
    d[0] = p0;
    d[1] = p1;
    d[2] = 2.0 * p2;
    d[3] = 6.0 * p3;
}

/* Value, first and second derivative of sum c[k] t^k: the same recurrences
 * as poly_eval (so the same bits), without the third derivative.  Leading
 * zero coefficients are skipped (Horner steps with them change nothing). */
static void poly_eval2(const double *c, int deg, double t, double *d)
{
    double p0, p1 = 0.0, p2 = 0.0;
    int k;
    while (deg > 0 && c[deg] == 0.0)
        deg--;
    p0 = c[deg];
    for (k = deg - 1; k >= 0; k--) {
        p2 = p2 * t + p1;
        p1 = p1 * t + p0;
        p0 = p0 * t + c[k];
    }
    d[0] = p0;
    d[1] = p1;
    d[2] = 2.0 * p2;
}

/* Value of sum c[k] t^k (the p0 recurrence of poly_eval). */
static double poly_value(const double *c, int deg, double t)
{
    double p0;
    int k;
    while (deg > 0 && c[deg] == 0.0)
        deg--;
    p0 = c[deg];
    for (k = deg - 1; k >= 0; k--)
        p0 = p0 * t + c[k];
    return p0;
}

/* Largest i in [0, npieces-1] with breaks[i] <= u (0 below the first break). */
static int ramp_locate(const hp_ramp *r, double u)
{
    int lo = 0, hi = r->npieces - 1;
    while (lo < hi) {
        int mid = (lo + hi + 1) / 2;
        if (r->breaks[mid] <= u)
            lo = mid;
        else
            hi = mid - 1;
    }
    return lo;
}

static int ramp_valid(const hp_ramp *r)
{
    if (r == NULL)
        return 0;
    if (r->kind == HP_RAMP_FUNCTION)
        return r->curve != NULL;
    if (r->kind != HP_RAMP_ARC_LENGTH && r->kind != HP_RAMP_PARAMETRIC)
        return 0;
    return r->npieces >= 1 && r->degree >= 0 && r->degree <= HP_RAMP_MAX_DEGREE
           && r->breaks != NULL && r->coef != NULL && r->njunctions >= 0
           && (r->njunctions == 0 || r->junction_piece != NULL);
}

int hp_ramp_segment_bounds(const hp_ramp *ramp, int segment, double *lo, double *hi)
{
    int nj;
    if (!ramp_valid(ramp))
        return -1;
    nj = ramp->kind == HP_RAMP_FUNCTION ? 0 : ramp->njunctions;
    if (segment < 0 || segment > nj)
        return -1;
    *lo = segment == 0 ? ramp->u_start : ramp->breaks[ramp->junction_piece[segment - 1]];
    *hi = segment == nj ? ramp->u_end : ramp->breaks[ramp->junction_piece[segment]];
    return 0;
}

/* theta, kappa, kappa_s and the metric from x, y and three u-derivatives. */
static void geometry_from_derivatives(const double *dx, const double *dy, hp_ramp_point *p)
{
    double x1 = dx[1], x2 = dx[2], x3 = dx[3];
    double y1 = dy[1], y2 = dy[2], y3 = dy[3];
    double m2 = x1 * x1 + y1 * y1;
    double m = sqrt(m2);
    double cross = x1 * y2 - y1 * x2;
    double dot = x1 * x2 + y1 * y2;
    double dcross = x1 * y3 - y1 * x3;
    double dkappa_du = dcross / (m2 * m) - 3.0 * cross * dot / (m2 * m2 * m);
    p->x = dx[0];
    p->y = dy[0];
    p->theta = atan2(y1, x1);
    p->kappa = cross / (m2 * m);
    p->kappa_s = dkappa_du / m;
    p->metric = m;
}

/* The piece used at u on `segment` (-1: the piece containing u), or -1. */
static int ramp_piece(const hp_ramp *ramp, int segment, double u)
{
    int piece = ramp_locate(ramp, u);
    if (segment >= 0) {
        int first, last;
        if (segment > ramp->njunctions)
            return -1;
        first = segment == 0 ? 0 : ramp->junction_piece[segment - 1];
        last = segment == ramp->njunctions ? ramp->npieces - 1
                                           : ramp->junction_piece[segment] - 1;
        if (piece < first)
            piece = first;
        if (piece > last)
            piece = last;
    }
    return piece;
}

/* What the exact model's right-hand side needs of an arc-length ramp: theta,
 * kappa, kappa_s and y (x is left unset), bit for bit as hp_ramp_eval. */
static void ramp_eval_arc_lean(const hp_ramp *ramp, int segment, double u, hp_ramp_point *out)
{
    int piece = ramp_piece(ramp, segment, u);
    int stride = ramp->degree + 1;
    const double *c;
    double t, d0[3];
    if (piece < 0)
        piece = 0; /* the driver only passes valid segments */
    c = ramp->coef + (size_t)piece * (size_t)(3 * stride);
    t = u - ramp->breaks[piece];
    poly_eval2(c, ramp->degree, t, d0);
    out->x = NAN;
    out->y = poly_value(c + 2 * stride, ramp->degree, t);
    out->theta = d0[0];
    out->kappa = d0[1];
    out->kappa_s = d0[2];
    out->metric = 1.0;
}

int hp_ramp_eval(const hp_ramp *ramp, int segment, double u, hp_ramp_point *out)
{
    int piece, stride, ncomp;
    const double *c;
    double t, d0[4], d1[4], d2[4];
    if (!ramp_valid(ramp) || out == NULL)
        return -1;
    if (ramp->kind == HP_RAMP_FUNCTION) {
        double in[1], v[8];
        in[0] = u;
        ramp->curve(in, ramp->curve_par, v);
        geometry_from_derivatives(v, v + 4, out);
        return 0;
    }
    piece = ramp_piece(ramp, segment, u);
    if (piece < 0)
        return -1;
    ncomp = ramp->kind == HP_RAMP_ARC_LENGTH ? 3 : 2;
    stride = ramp->degree + 1;
    c = ramp->coef + (size_t)piece * (size_t)(ncomp * stride);
    t = u - ramp->breaks[piece];
    if (ramp->kind == HP_RAMP_ARC_LENGTH) {
        /* theta with two derivatives, x and y values only: the recurrences of poly_eval
         * (the same bits) without the derivatives nothing reads. */
        poly_eval2(c, ramp->degree, t, d0);
        out->x = poly_value(c + stride, ramp->degree, t);
        out->y = poly_value(c + 2 * stride, ramp->degree, t);
        out->theta = d0[0];
        out->kappa = d0[1];
        out->kappa_s = d0[2];
        out->metric = 1.0;
    } else {
        poly_eval(c, ramp->degree, t, d1);
        poly_eval(c + stride, ramp->degree, t, d2);
        geometry_from_derivatives(d1, d2, out);
    }
    return 0;
}

int hp_ramp_eval_local(const hp_ramp *ramp, int segment, double u, hp_ramp_point *out)
{
    if (ramp != NULL && ramp->kind == HP_RAMP_ARC_LENGTH && out != NULL && ramp_valid(ramp)
        && ramp_piece(ramp, segment, u) >= 0) {
        ramp_eval_arc_lean(ramp, segment, u, out);
        return 0;
    }
    return hp_ramp_eval(ramp, segment, u, out);
}

int hp_ramp_eval_batch(const hp_ramp *ramp, int segment, long n, const double *u, double *out)
{
    long i;
    for (i = 0; i < n; i++) {
        hp_ramp_point p;
        if (hp_ramp_eval(ramp, segment, u[i], &p) != 0)
            return -1;
        out[6 * i + 0] = p.x;
        out[6 * i + 1] = p.y;
        out[6 * i + 2] = p.theta;
        out[6 * i + 3] = p.kappa;
        out[6 * i + 4] = p.kappa_s;
        out[6 * i + 5] = p.metric;
    }
    return 0;
}

/* ------------------------------------------------------------------------ */
/* The local state of the ride at one point                                  */

/* The forward model's outputs at one point, by name: hp_forward_snow's on real snow;
 * without friction, drag and incline the losses and z'' are 0 and the determinant is
 * 1 - h kappa. Both the full local state and the integrator's lean one hold it. */
typedef struct {
    double accel;          /* sigma'' */
    double lambda;         /* normal force per mass (m/s^2) */
    double axial_accel;    /* z'' */
    double power;          /* pumping power per mass dE/dt / m (W/kg) */
    double friction_power; /* per mass (W/kg) */
    double drag_power;     /* per mass (W/kg) */
    double one_minus_hk;
    double determinant;    /* 1 - h kappa + mu h_sigma sigma'/|v_f| (1 - h kappa without) */
} forward_terms;

typedef struct {
    hp_ramp_point pt;
    double h, h_s, h_ss;
    double speed;          /* sigma' */
    forward_terms m;       /* sigma'', lambda, the powers, z'' and the margins */
    double denominator;    /* 1 - h kappa - h_s^2/2 */
    double lever;          /* R x P_sigma */
    double lever_ratio;    /* |R x P_sigma| / (|R| |P_sigma|) */
    double com[6];         /* x, y, vx, vy, E/m, |p'| (hp_com_state; real snow: e and |v|) */
} ride_local;

/* Whether a ride has friction, drag, an incline or speed along the pipe. */
static int ride_snow(const hp_ride *ride)
{
    return ride->mu != 0.0 || ride->drag != 0.0 || ride->incline != 0.0
           || ride->axial_speed != 0.0 || ride->line != HP_LINE_FREE;
}

int hp_ride_dimension(const hp_ride *ride)
{
    return ride != NULL && ride_snow(ride) ? HP_RIDE_NSTATE : 4;
}

/* A state of `n` values as HP_RIDE_NSTATE values (the rest 0). */
static void pad_state(int n, const double *y, double *full)
{
    int k;
    for (k = 0; k < HP_RIDE_NSTATE; k++)
        full[k] = k < n ? y[k] : 0.0;
}

/* h, h_sigma, h_sigma_sigma of the pumping law at the feet point pt and arc length s:
 * the law's h(y, s) and partials, then the chain rule along the ramp (hp_pumping_chain). */
static void pumping_along(const hp_ride *ride, const hp_ramp_point *pt, double s, double h[3])
{
    double pin[2], pout[8], cin[7], cout[2];
    pin[0] = pt->y;
    pin[1] = s;
    ride->pump(pin, ride->pump_par, pout);
    cin[0] = pt->theta;
    cin[1] = pt->kappa;
    cin[2] = pout[1]; /* h_y */
    cin[3] = pout[2]; /* h_yy */
    cin[4] = pout[7]; /* h_ys */
    cin[5] = pout[5]; /* h_s (partial) */
    cin[6] = pout[6]; /* h_ss (partial) */
    hp_pumping_chain(cin, NULL, cout);
    h[0] = pout[0];
    h[1] = cout[0];
    h[2] = cout[1];
}

/* The inputs of hp_forward_exact (the first 7 of hp_forward_snow's) at a point. */
static void exact_inputs(const hp_ramp_point *pt, const double h[3], double speed, double in[7])
{
    in[0] = pt->theta;
    in[1] = pt->kappa;
    in[2] = pt->kappa_s;
    in[3] = h[0];
    in[4] = h[1];
    in[5] = h[2];
    in[6] = speed;
}

/* The grown model at the inputs of hp_forward_exact plus z'. */
static void snow_eval(const hp_ride *ride, const double *min7, double dz_dt, forward_terms *out)
{
    double in[8], par[4], mout[8];
    memcpy(in, min7, 7 * sizeof(double));
    in[7] = dz_dt;
    par[0] = ride->g;
    par[1] = ride->mu;
    par[2] = ride->drag;
    par[3] = ride->incline;
    if (ride->line == HP_LINE_CARVE) {
        /* The carved line: its first 8 outputs are forward_snow's (legs' power 4th). */
        double cpar[6], cout[10];
        memcpy(cpar, par, 4 * sizeof(double));
        cpar[4] = cos(ride->line_angle);
        cpar[5] = sin(ride->line_angle);
        hp_forward_carve(in, cpar, cout);
        memcpy(mout, cout, 8 * sizeof(double));
    } else {
        hp_forward_snow(in, par, mout);
    }
    out->accel = mout[0];
    out->lambda = mout[1];
    out->axial_accel = mout[2];
    out->power = mout[3];
    out->friction_power = mout[4];
    out->drag_power = mout[5];
    out->one_minus_hk = mout[6];
    out->determinant = mout[7];
}

/* The exact model at the inputs of hp_forward_exact and the state y: the grown model on
 * real snow (z' = y[5]), else the frictionless one (y may then hold 4 values only). */
static void exact_eval(const hp_ride *ride, const double *min7, const double *y,
                       forward_terms *out)
{
    double par[1], mout[4];
    if (ride_snow(ride)) {
        snow_eval(ride, min7, y[5], out);
        return;
    }
    par[0] = ride->g;
    hp_forward_exact(min7, par, mout);
    out->accel = mout[0];
    out->lambda = mout[1];
    out->power = mout[2];
    out->one_minus_hk = mout[3];
    out->determinant = mout[3];
    out->axial_accel = out->friction_power = out->drag_power = 0.0;
}

static int ride_valid(const hp_ride *ride)
{
    return ride != NULL && ramp_valid(&ride->ramp) && ride->pump != NULL
           && (ride->model == HP_MODEL_EXACT || ride->model == HP_MODEL_PAPER)
           && (ride->curvature == HP_CURVATURE_APPROX || ride->curvature == HP_CURVATURE_EXACT)
           && (ride->gravity == HP_GRAVITY_FULL || ride->gravity == HP_GRAVITY_TANGENTIAL)
           && isfinite(ride->g) && ride->g > 0.0 && isfinite(ride->mass) && ride->mass > 0.0
           && isfinite(ride->mu) && ride->mu >= 0.0 && isfinite(ride->drag) && ride->drag >= 0.0
           && isfinite(ride->incline) && ride->incline >= 0.0 && ride->incline < 1.5707963267948966
           && isfinite(ride->axial_speed)
           && (ride->line == HP_LINE_FREE
               || (ride->line == HP_LINE_CARVE && isfinite(ride->line_angle)
                   && ride->line_angle > 0.0 && ride->line_angle <= 1.5707963267948966))
           && (ride->model == HP_MODEL_EXACT || !ride_snow(ride));
}

static void ride_local_eval(const hp_ride *ride, int segment, const double *y, ride_local *L)
{
    double hh[3], min[9], mout[6], par[3];
    hp_ramp_eval(&ride->ramp, segment, y[0], &L->pt);
    pumping_along(ride, &L->pt, y[1], hh);
    L->h = hh[0];
    L->h_s = hh[1];
    L->h_ss = hh[2];
    L->speed = y[2];

    par[0] = ride->g;
    par[1] = ride->origin_x;
    par[2] = ride->origin_y;
    if (ride->model == HP_MODEL_EXACT) {
        exact_inputs(&L->pt, hh, L->speed, min);
        exact_eval(ride, min, y, &L->m);
        {
            /* The paper's lever about O, reported for the exact model's ride too. */
            double lin[6], lout[3];
            lin[0] = L->pt.x;
            lin[1] = L->pt.y;
            lin[2] = L->pt.theta;
            lin[3] = L->pt.kappa;
            lin[4] = L->h;
            lin[5] = L->h_s;
            hp_paper_lever(lin, par + 1, lout);
            L->lever = lout[0];
            L->lever_ratio = lout[1];
            L->denominator = lout[2];
        }
    } else {
        double nin[8], nout[2];
        min[0] = L->pt.x;
        min[1] = L->pt.y;
        min[2] = L->pt.theta;
        min[3] = L->pt.kappa;
        min[4] = L->pt.kappa_s;
        min[5] = L->h;
        min[6] = L->h_s;
        min[7] = L->h_ss;
        min[8] = L->speed;
        if (ride->curvature == HP_CURVATURE_APPROX) {
            if (ride->gravity == HP_GRAVITY_FULL)
                hp_forward_paper_approx_full(min, par, mout);
            else
                hp_forward_paper_approx_tangential(min, par, mout);
        } else {
            if (ride->gravity == HP_GRAVITY_FULL)
                hp_forward_paper_exact_full(min, par, mout);
            else
                hp_forward_paper_exact_tangential(min, par, mout);
        }
        L->m.accel = mout[0];
        L->lever = mout[1];
        L->denominator = mout[3];
        L->m.one_minus_hk = mout[4];
        L->lever_ratio = mout[5];
        memcpy(nin, min + 2, 7 * sizeof(double));
        nin[7] = L->m.accel;
        hp_normal_force(nin, par, nout);
        L->m.lambda = nout[0];
        L->m.power = nout[1];
        L->m.axial_accel = L->m.friction_power = L->m.drag_power = 0.0;
        L->m.determinant = L->m.one_minus_hk;
    }

    {
        double sin_[7];
        sin_[0] = L->pt.x;
        sin_[1] = L->pt.y;
        sin_[2] = L->pt.theta;
        sin_[3] = L->pt.kappa;
        sin_[4] = L->h;
        sin_[5] = L->h_s;
        sin_[6] = L->speed;
        hp_com_state(sin_, par, L->com);
        if (ride_snow(ride)) {
            double tin[9], tpar[2], tout[4];
            memcpy(tin, sin_, 7 * sizeof(double));
            tin[7] = y[4];
            tin[8] = y[5];
            tpar[0] = ride->g;
            tpar[1] = ride->incline;
            hp_snow_state(tin, tpar, tout);
            L->com[4] = tout[1];
            L->com[5] = tout[0];
        }
    }
}

/* What the integration needs at one point: sigma'', lambda and the margins.
 * Bit for bit the values of ride_local_eval, computed with less work for the
 * exact model (no CoM state, no lever; an arc-length ramp without x). */
typedef struct {
    double metric;
    forward_terms m;
    double margin;     /* ride_singular_margin */
} ride_fast;

static double ride_singular_margin(const hp_ride *ride, const ride_local *L, int *reason);

static void ride_fast_eval(const hp_ride *ride, int segment, const double *y, ride_fast *F)
{
    double hh[3], min[7];
    hp_ramp_point pt;
    if (ride->model != HP_MODEL_EXACT) {
        ride_local L;
        ride_local_eval(ride, segment, y, &L);
        F->metric = L.pt.metric;
        F->m = L.m;
        F->margin = ride_singular_margin(ride, &L, NULL);
        return;
    }
    if (ride->ramp.kind == HP_RAMP_ARC_LENGTH)
        ramp_eval_arc_lean(&ride->ramp, segment, y[0], &pt);
    else
        hp_ramp_eval(&ride->ramp, segment, y[0], &pt);
    pumping_along(ride, &pt, y[1], hh);
    exact_inputs(&pt, hh, y[2], min);
    F->metric = pt.metric;
    exact_eval(ride, min, y, &F->m);
    F->margin = fmin(F->m.one_minus_hk, F->m.determinant) - RIDE_CENTRE_MARGIN;
}

static double ride_singular_margin(const hp_ride *ride, const ride_local *L, int *reason)
{
    double margin = L->m.one_minus_hk - RIDE_CENTRE_MARGIN;
    int which = HP_SINGULAR_CENTRE;
    if (L->m.determinant - RIDE_CENTRE_MARGIN < margin) {
        margin = L->m.determinant - RIDE_CENTRE_MARGIN;
        which = HP_SINGULAR_FRICTION;
    }
    if (ride->model == HP_MODEL_PAPER) {
        double lever = L->lever_ratio - RIDE_LEVER_MARGIN;
        if (!(lever >= margin)) {
            margin = lever;
            which = HP_SINGULAR_LEVER;
        }
        if (ride->curvature == HP_CURVATURE_APPROX) {
            double den = L->denominator - RIDE_DENOMINATOR_MARGIN;
            if (den < margin) {
                margin = den;
                which = HP_SINGULAR_DENOMINATOR;
            }
        }
    }
    if (reason != NULL)
        *reason = which;
    return margin;
}

static int all_finite(const double *v, int n)
{
    int i;
    for (i = 0; i < n; i++)
        if (!isfinite(v[i]))
            return 0;
    return 1;
}

int hp_ride_initial_state(const hp_ride *ride, double *y0)
{
    ride_local L;
    double ps;
    if (!ride_valid(ride) || y0 == NULL || !(ride->v0 > 0.0) || !isfinite(ride->v0))
        return HP_RIDE_BAD_INPUT;
    y0[0] = ride->ramp.u_start;
    y0[1] = 0.0;
    y0[2] = 1.0;
    y0[3] = 0.0;
    y0[4] = y0[5] = y0[6] = y0[7] = 0.0;
    ride_local_eval(ride, 0, y0, &L);
    /* |P_sigma|, the CoM speed at sigma' = 1 (z' = 0): v0 is the speed across the pipe */
    ps = L.com[5];
    y0[2] = ride->v0 / ps;
    y0[5] = ride->axial_speed;
    return all_finite(y0, HP_RIDE_NSTATE) && ps > 0.0 ? 0 : HP_RIDE_NONFINITE;
}

static void fast_derivatives(const ride_fast *F, const double *y, double *dydt)
{
    dydt[0] = y[2] / F->metric;
    dydt[1] = y[2];
    dydt[2] = F->m.accel;
    dydt[3] = F->m.power;
    dydt[4] = y[5];
    dydt[5] = F->m.axial_accel;
    dydt[6] = F->m.friction_power;
    dydt[7] = F->m.drag_power;
}

int hp_ride_rhs(const hp_ride *ride, int segment, double t, const double *y, double *dydt)
{
    ride_fast F;
    (void)t;
    ride_fast_eval(ride, segment, y, &F);
    fast_derivatives(&F, y, dydt);
    return all_finite(dydt, HP_RIDE_NSTATE) ? 0 : 1;
}

long hp_ride_rhs_many(const hp_ride *ride, int segment, long n, const double *y, double *dydt)
{
    long i, bad = 0;
    for (i = 0; i < n; i++)
        bad += hp_ride_rhs(ride, segment, 0.0, y + i * HP_RIDE_NSTATE, dydt + i * HP_RIDE_NSTATE);
    return bad;
}

static void event_values(const hp_ride *ride, int segment, const double *y, double u_end,
                         double *values)
{
    ride_local L;
    ride_local_eval(ride, segment, y, &L);
    values[HP_EVENT_SEGMENT_END] = segment_end_value(y, u_end);
    values[HP_EVENT_LEAVE] = L.m.lambda / ride->g + hp_ride_leave_tolerance;
    values[HP_EVENT_STALL] = y[2];
    values[HP_EVENT_SINGULAR] = ride_singular_margin(ride, &L, NULL);
}

void hp_ride_event_values(const hp_ride *ride, int segment, double t, const double *y,
                          double *values)
{
    double lo = 0.0, hi = 0.0;
    (void)t;
    hp_ramp_segment_bounds(&ride->ramp, segment, &lo, &hi);
    event_values(ride, segment, y, hi, values);
}

int hp_ride_singular_reason(const hp_ride *ride, int segment, const double *y)
{
    ride_local L;
    int reason = HP_SINGULAR_NONE;
    ride_local_eval(ride, segment, y, &L);
    ride_singular_margin(ride, &L, &reason);
    return reason;
}

int hp_ride_junction(const hp_ride *ride, int segment, const double *y_minus, double *y_plus)
{
    ride_local before, after;
    double factor;
    int k;
    if (!ride_valid(ride) || segment < 0 || segment >= ride->ramp.njunctions)
        return HP_RIDE_BAD_INPUT;
    for (k = 0; k < HP_RIDE_NSTATE; k++)
        y_plus[k] = y_minus[k];
    ride_local_eval(ride, segment, y_minus, &before);
    ride_local_eval(ride, segment + 1, y_minus, &after);
    if (ride->model == HP_MODEL_EXACT) {
        if (!(after.m.one_minus_hk > RIDE_CENTRE_MARGIN))
            return HP_RIDE_SINGULAR;
        factor = before.m.one_minus_hk / after.m.one_minus_hk;
    } else {
        if (!(after.lever_ratio > RIDE_LEVER_MARGIN) || !(before.lever_ratio > RIDE_LEVER_MARGIN))
            return HP_RIDE_SINGULAR;
        factor = before.lever / after.lever;
    }
    y_plus[2] = y_minus[2] * factor;
    if (ride->line == HP_LINE_CARVE) {
        /* The edge's impulse keeps the line (hp_carve_junction). */
        double jin[3], jpar[2], jout[2];
        jin[0] = before.m.one_minus_hk;
        jin[1] = after.m.one_minus_hk;
        jin[2] = y_minus[2];
        jpar[0] = cos(ride->line_angle);
        jpar[1] = sin(ride->line_angle);
        hp_carve_junction(jin, jpar, jout);
        y_plus[2] = jout[0];
        y_plus[5] = jout[1];
    }
    ride_local_eval(ride, segment + 1, y_plus, &after);
    y_plus[3] = y_minus[3] + (after.com[4] - before.com[4]);
    return all_finite(y_plus, HP_RIDE_NSTATE) && factor > 0.0 ? 0 : HP_RIDE_NONFINITE;
}

double hp_ride_segment_max_step(const hp_ride *ride, int segment, const double *y)
{
    double lo, hi, dydt[HP_RIDE_NSTATE];
    if (!ride_valid(ride) || ride->ramp.segment_steps <= 0
        || hp_ramp_segment_bounds(&ride->ramp, segment, &lo, &hi) != 0
        || hp_ride_rhs(ride, segment, 0.0, y, dydt) != 0 || !(dydt[0] > 0.0))
        return HUGE_VAL;
    return (hi - lo) / (ride->ramp.segment_steps * dydt[0]);
}

void hp_ride_observe(const hp_ride *ride, long n, const int *segment, const double *y,
                     double *out)
{
    long i;
    for (i = 0; i < n; i++) {
        ride_local L;
        double *o = out + i * HP_RIDE_NOBS;
        ride_local_eval(ride, segment[i], y + i * HP_RIDE_NSTATE, &L);
        o[HP_OBS_FEET_X] = L.pt.x;
        o[HP_OBS_FEET_Y] = L.pt.y;
        o[HP_OBS_THETA] = L.pt.theta;
        o[HP_OBS_KAPPA] = L.pt.kappa;
        o[HP_OBS_KAPPA_S] = L.pt.kappa_s;
        o[HP_OBS_H] = L.h;
        o[HP_OBS_H_S] = L.h_s;
        o[HP_OBS_H_SS] = L.h_ss;
        o[HP_OBS_COM_X] = L.com[0];
        o[HP_OBS_COM_Y] = L.com[1];
        o[HP_OBS_COM_VX] = L.com[2];
        o[HP_OBS_COM_VY] = L.com[3];
        o[HP_OBS_ACCEL] = L.m.accel;
        o[HP_OBS_NORMAL_FORCE] = L.m.lambda;
        o[HP_OBS_ENERGY] = L.com[4];
        o[HP_OBS_PUMPING_POWER] = L.m.power;
        o[HP_OBS_ONE_MINUS_HK] = L.m.one_minus_hk;
        o[HP_OBS_DENOMINATOR] = L.denominator;
        o[HP_OBS_LEVER] = L.lever;
        o[HP_OBS_LEVER_RATIO] = L.lever_ratio;
        o[HP_OBS_Z] = y[i * HP_RIDE_NSTATE + 4];
        o[HP_OBS_AXIAL_SPEED] = y[i * HP_RIDE_NSTATE + 5];
        o[HP_OBS_FRICTION_POWER] = L.m.friction_power;
        o[HP_OBS_DRAG_POWER] = L.m.drag_power;
        o[HP_OBS_COM_SPEED] = L.com[5];
    }
}

/* ------------------------------------------------------------------------ */
/* The driver                                                                */

const int hp_ride_peak_iterations = 30; /* what it is for: ride.h */

/* The interpolant of one step, searched over [a, b]: the step's DOP853 dense output
 * (state == NULL) or a caller's state function. */
typedef struct {
    double a, b;
    hp_dop853_dense dense;
    hp_state_fn state;
    void *state_ctx;
} ride_interp;

/* The largest lambda found so far, and what the rule of track_peak keeps between steps. */
typedef struct {
    int rising;            /* lambda rose over the last step */
    int have_prev;         /* prev: the last step, kept while lambda rises */
    double lambda_prev;    /* lambda at the last step end */
    ride_interp prev;
    double peak, t_peak;   /* largest lambda found so far */
    int peak_segment;      /* its segment; -1: none yet */
} peak_tracker;

/* The step of a search, given to peak_step, that builds its interpolant on demand. */
typedef int (*interp_builder)(const void *source, ride_interp *out);

static void peak_offer(peak_tracker *p, int segment, double lambda, double t)
{
    if (isfinite(lambda) && (p->peak_segment < 0 || lambda > p->peak)) {
        p->peak = lambda;
        p->t_peak = t;
        p->peak_segment = segment;
    }
}

/* The state at t on an interpolant; 0, or nonzero (the state is then NaN). */
static int interp_eval(const ride_interp *d, double t, double *y)
{
    int k;
    if (d->state == NULL) {
        double part[HP_ODE_MAX_DIM];
        hp_dop853_dense_eval(&d->dense, t, part);
        pad_state(d->dense.n, part, y);
        return 0;
    }
    if (d->state(d->state_ctx, t, y) == 0)
        return 0;
    for (k = 0; k < HP_RIDE_NSTATE; k++)
        y[k] = NAN;
    return 1;
}

static double interp_lambda(const hp_ride *ride, int segment, const ride_interp *d, double t)
{
    double y[HP_ODE_MAX_DIM];
    ride_fast F;
    if (interp_eval(d, t, y) != 0)
        return NAN;
    ride_fast_eval(ride, segment, y, &F);
    return F.m.lambda;
}

static double state_lambda(const hp_ride *ride, int segment, const double *y)
{
    ride_fast F;
    ride_fast_eval(ride, segment, y, &F);
    return F.m.lambda;
}

/* The largest lambda on [d->a, d->b] of one step's interpolant, by golden-section
 * search (lambda is smooth within a step); offered to the peak. */
static void peak_refine(peak_tracker *p, const hp_ride *ride, int segment, const ride_interp *d)
{
    const double r = 0.61803398874989484820;
    double a = d->a, b = d->b, x1, x2, f1, f2;
    int k;
    if (!(b > a))
        return;
    x1 = b - r * (b - a);
    x2 = a + r * (b - a);
    f1 = interp_lambda(ride, segment, d, x1);
    f2 = interp_lambda(ride, segment, d, x2);
    for (k = 0; k < hp_ride_peak_iterations; k++) {
        if (f1 >= f2) {
            b = x2;
            x2 = x1;
            f2 = f1;
            x1 = b - r * (b - a);
            f1 = interp_lambda(ride, segment, d, x1);
        } else {
            a = x1;
            x1 = x2;
            f1 = f2;
            x2 = a + r * (b - a);
            f2 = interp_lambda(ride, segment, d, x2);
        }
    }
    peak_offer(p, segment, f1, x1);
    peak_offer(p, segment, f2, x2);
}

/* Start of a segment: lambda at its first point. */
static void peak_segment_start(peak_tracker *p, int segment, double t, double lambda)
{
    p->rising = 1;   /* a fall over the first step makes the start a local maximum */
    p->have_prev = 0;
    p->lambda_prev = lambda;
    peak_offer(p, segment, lambda, t);
}

/* After each step (lambda at its end t_end; last: the segment's last step): every local
 * maximum of the step-end values is refined over the steps on both sides of it. */
static void peak_step(peak_tracker *p, const hp_ride *ride, int segment, double t_end,
                      double lambda, int last, interp_builder build, const void *source)
{
    ride_interp d;
    peak_offer(p, segment, lambda, t_end);
    if (lambda > p->lambda_prev) {
        if (build(source, &d) == 0) {
            if (last)
                peak_refine(p, ride, segment, &d);  /* maximum at the end */
            p->prev = d;
            p->have_prev = 1;
        } else {
            p->have_prev = 0;
        }
        p->rising = 1;
    } else {
        if (p->rising) {  /* the previous step end (or the start) is a local maximum */
            if (p->have_prev)
                peak_refine(p, ride, segment, &p->prev);
            if (build(source, &d) == 0)
                peak_refine(p, ride, segment, &d);
        }
        p->rising = 0;
        p->have_prev = 0;
    }
    p->lambda_prev = lambda;
}

typedef struct {
    const hp_ride *ride;
    int segment;
    double u_end;   /* end of the segment */
    /* The event values at the last point asked for (events are evaluated
     * one function at a time at the same point). */
    int cached;
    double cache_t, cache_y[HP_RIDE_NSTATE];
    ride_fast cache;
    int track_peak;             /* hp_ride_options.track_peak */
    peak_tracker peak;
    int dim;                    /* hp_ride_dimension: values hp_dop853 integrates */
    hp_ride_dense_record *dense;  /* hp_ride_run_dense: every step's dense output; or NULL */
} ride_ctx;

static const ride_fast *ctx_point(ride_ctx *c, double t, const double *y)
{
    double full[HP_RIDE_NSTATE];
    pad_state(c->dim, y, full);
    if (!c->cached || c->cache_t != t || memcmp(c->cache_y, full, sizeof c->cache_y) != 0) {
        ride_fast_eval(c->ride, c->segment, full, &c->cache);
        c->cache_t = t;
        memcpy(c->cache_y, full, sizeof c->cache_y);
        c->cached = 1;
    }
    return &c->cache;
}

/* The right-hand side; each evaluation is also kept as the events' point (ctx_point):
 * the last stage of a DOP853 step is evaluated at the step's end, where the events are
 * evaluated next, so they find it there instead of evaluating the model again. */
static int ctx_rhs(void *ctx, double t, const double *y, double *dydt)
{
    ride_ctx *c = (ride_ctx *)ctx;
    double out[HP_RIDE_NSTATE];
    pad_state(c->dim, y, c->cache_y);
    ride_fast_eval(c->ride, c->segment, c->cache_y, &c->cache);
    c->cache_t = t;
    c->cached = 1;
    fast_derivatives(&c->cache, c->cache_y, out);
    memcpy(dydt, out, (size_t)c->dim * sizeof(double));
    return 0; /* non-finite values are caught by hp_dop853 (HP_ODE_NONFINITE) */
}

static double ev_segment_end(void *ctx, double t, const double *y)
{
    (void)t;
    return segment_end_value(y, ((const ride_ctx *)ctx)->u_end);
}

static double leave_value(const hp_ride *ride, double lambda)
{
    return lambda / ride->g + hp_ride_leave_tolerance;
}

static double ev_leave(void *ctx, double t, const double *y)
{
    ride_ctx *c = (ride_ctx *)ctx;
    return leave_value(c->ride, ctx_point(c, t, y)->m.lambda);
}

static double ev_stall(void *ctx, double t, const double *y)
{
    (void)t;
    (void)ctx;
    return y[2];
}

static double ev_singular(void *ctx, double t, const double *y)
{
    return ctx_point((ride_ctx *)ctx, t, y)->margin;
}

/* The loss-of-contact event and its search inside steps (stop_on_leave: it ends the
 * ride; else it marks the first pull only, and the ride's samples show every pull). */
static void leave_event(hp_event *ev, int stop_on_leave)
{
    ev->fn = ev_leave;
    ev->direction = -1;
    ev->terminal = stop_on_leave ? 1 : 0;
    ev->inside = stop_on_leave ? hp_ride_leave_samples : 0;
    ev->inside_below = hp_ride_leave_samples_below;
    ev->inside_dt = hp_ride_leave_sample_dt;
}

/* An accepted step of hp_dop853 as an interpolant: its dense output up to t_end. */
static int dop853_step_interp(const void *source, ride_interp *out)
{
    const hp_ode_step *step = (const hp_ode_step *)source;
    out->a = step->t_old;
    out->b = step->t_end;
    out->state = NULL;
    out->state_ctx = NULL;
    return hp_dop853_step_dense(step, &out->dense);
}

/* The next row of a dense record (NULL, and overflow set, when it is full). */
static double *dense_row(hp_ride_dense_record *rec)
{
    double *row;
    if (rec->overflow || rec->count >= rec->capacity) {
        rec->overflow = 1;
        return NULL;
    }
    row = rec->rows + rec->count * HP_RIDE_DENSE_COLS;
    rec->count++;
    return row;
}

/* A segment's start in a dense record: where hp_ride_run begins its samples. */
static void dense_record_start(hp_ride_dense_record *rec, int segment, double t0)
{
    double *row = dense_row(rec);
    if (row == NULL)
        return;
    memset(row, 0, HP_RIDE_DENSE_COLS * sizeof(double));
    row[1] = segment;
    row[2] = t0;
}

/* One accepted step's dense output in a dense record (built if not already). */
static void dense_record_step(hp_ride_dense_record *rec, int segment, const hp_ode_step *step)
{
    hp_dop853_dense d;
    double *row;
    int k;
    if (rec->overflow)
        return;
    if (hp_dop853_step_dense(step, &d) != 0 || d.n > HP_RIDE_NSTATE) {
        rec->overflow = 1;
        return;
    }
    row = dense_row(rec);
    if (row == NULL)
        return;
    memset(row, 0, HP_RIDE_DENSE_COLS * sizeof(double));
    row[0] = d.n;
    row[1] = segment;
    row[2] = step->t_end;
    row[3] = d.t_old;
    row[4] = d.t;
    row[5] = d.h;
    memcpy(row + 6, d.y_old, (size_t)d.n * sizeof(double));
    for (k = 0; k < 7; k++)
        memcpy(row + 6 + HP_RIDE_NSTATE * (k + 1), d.F[k], (size_t)d.n * sizeof(double));
}

long hp_ride_dense_samples(const hp_ride_dense_record *dense, int dim, long count,
                           const double *t, double *y, int nsegments, long *sample_start)
{
    long next = 0, r;
    int k;
    if (dense == NULL || dense->overflow || nsegments < 1 || nsegments > HP_RIDE_MAX_SEGMENTS)
        return -1;
    for (k = 0; k < nsegments; k++)
        sample_start[k] = -1;
    for (r = 0; r < dense->count; r++) {
        const double *row = dense->rows + r * HP_RIDE_DENSE_COLS;
        int n = (int)row[0], segment = (int)row[1];
        double t_upto = row[2];
        if (segment < 0 || segment >= nsegments)
            return -1;
        if (n == 0) {  /* as hp_ride_run at a segment start: skip samples at its time */
            while (next < count && t[next] <= t_upto && segment > 0)
                next++;
            sample_start[segment] = next;
            continue;
        }
        if (n != dim)
            return -1;
        if (next < count && t[next] - t_upto <= 0.0) {  /* dp_fill_samples */
            hp_dop853_dense d;
            memset(&d, 0, sizeof d);
            d.n = n;
            d.t_old = row[3];
            d.t = row[4];
            d.h = row[5];
            memcpy(d.y_old, row + 6, (size_t)n * sizeof(double));
            for (k = 0; k < 7; k++)
                memcpy(d.F[k], row + 6 + HP_RIDE_NSTATE * (k + 1), (size_t)n * sizeof(double));
            while (next < count && t[next] - t_upto <= 0.0) {
                hp_dop853_dense_eval(&d, t[next], y + next * dim);
                next++;
            }
        }
    }
    for (k = 0; k < nsegments; k++)  /* a ride that ended at a segment's start */
        if (sample_start[k] < 0)
            sample_start[k] = next;
    return next;
}

/* After each accepted step: its dense output (hp_ride_run_dense), the peak rule at its
 * end. */
static void ctx_on_step(void *ctx, const hp_ode_step *step)
{
    ride_ctx *c = (ride_ctx *)ctx;
    if (c->dense != NULL)
        dense_record_step(c->dense, c->segment, step);
    if (!c->track_peak)
        return;
    peak_step(&c->peak, c->ride, c->segment, step->t_end,
              ctx_point(c, step->t_end, step->y_end)->m.lambda, step->last,
              dop853_step_interp, step);
}

static void mark_left(hp_ride_result *res, int segment, double t, const double *y)
{
    if (res->left)
        return;
    res->left = 1;
    res->left_segment = segment;
    res->t_left = t;
    memcpy(res->y_left, y, sizeof res->y_left);
}

static int ride_fault(hp_ride_result *res, int status, int segment, double t, const double *y,
                      double t_fault)
{
    res->status = status;
    res->segment = segment;
    res->t = t;
    memcpy(res->y, y, sizeof res->y);
    res->t_fault = t_fault;
    return status;
}

static int ride_run(const hp_ride *ride, const hp_ride_options *opt, hp_ride_result *res,
                    hp_ode_record *record, hp_ode_samples *samples,
                    hp_ride_dense_record *dense);

int hp_ride_run(const hp_ride *ride, const hp_ride_options *opt, hp_ride_result *res,
                hp_ode_record *record, hp_ode_samples *samples)
{
    return ride_run(ride, opt, res, record, samples, NULL);
}

int hp_ride_run_dense(const hp_ride *ride, const hp_ride_options *opt, hp_ride_result *res,
                      hp_ode_record *record, hp_ride_dense_record *dense)
{
    if (dense != NULL) {
        dense->count = 0;
        dense->overflow = dense->rows == NULL || dense->capacity < 0;
    }
    return ride_run(ride, opt, res, record, NULL, dense);
}

static int ride_run(const hp_ride *ride, const hp_ride_options *opt, hp_ride_result *res,
                    hp_ode_record *record, hp_ode_samples *samples,
                    hp_ride_dense_record *dense)
{
    double t0 = 0.0, y[HP_RIDE_NSTATE];
    int segment = 0, nsegments, rc, dim = hp_ride_dimension(ride);
    ride_ctx ctx;
    long recorded = 0, recorded_total = 0, sample_next = 0;
    int record_overflow = 0;
    hp_event events[HP_RIDE_NEVENTS];

    memset(events, 0, sizeof events);
    if (res == NULL)
        return HP_RIDE_BAD_INPUT;
    memset(res, 0, offsetof(hp_ride_result, t_segment)); /* the per-segment arrays: as filled */
    res->left_segment = -1;
    if (record != NULL) {
        record->count = 0;
        record->overflow = 0;
        record->total = 0;
    }
    if (samples != NULL)
        samples->filled = 0;
    if (!ride_valid(ride) || opt == NULL || !(opt->t_max > 0.0) || !isfinite(opt->t_max)) {
        res->status = HP_RIDE_BAD_INPUT;
        return HP_RIDE_BAD_INPUT;
    }
    nsegments = (ride->ramp.kind == HP_RAMP_FUNCTION ? 0 : ride->ramp.njunctions) + 1;
    if (nsegments > HP_RIDE_MAX_SEGMENTS) {
        res->status = HP_RIDE_BAD_INPUT;
        return HP_RIDE_BAD_INPUT;
    }
    rc = hp_ride_initial_state(ride, y);
    if (rc != 0) {
        res->status = rc;
        return rc;
    }

    events[HP_EVENT_SEGMENT_END].fn = ev_segment_end;
    events[HP_EVENT_SEGMENT_END].direction = 1;
    events[HP_EVENT_SEGMENT_END].terminal = 1;
    leave_event(&events[HP_EVENT_LEAVE], opt->stop_on_leave);
    events[HP_EVENT_STALL].fn = ev_stall;
    events[HP_EVENT_STALL].direction = -1;
    events[HP_EVENT_STALL].terminal = 1;
    events[HP_EVENT_SINGULAR].fn = ev_singular;
    events[HP_EVENT_SINGULAR].direction = -1;
    events[HP_EVENT_SINGULAR].terminal = 1;
    memset(&ctx, 0, sizeof ctx);
    ctx.ride = ride;
    ctx.dim = dim;
    ctx.track_peak = opt->track_peak != 0;
    ctx.peak.peak_segment = -1;
    ctx.dense = dense;

    for (;;) {
        double lo, hi, values[HP_RIDE_NEVENTS];
        hp_ode_result ode;
        hp_ode_record sub_record, *sub_record_ptr = NULL;
        hp_ode_samples sub_samples;
        hp_ode_event_log log;
        int log_index[8];
        double log_t[8], log_y[8 * HP_RIDE_NSTATE];
        hp_ode_extras extras;
        hp_ode_options segment_ode;
        double cap;
        long k;

        hp_ramp_segment_bounds(&ride->ramp, segment, &lo, &hi);
        ctx.segment = segment;
        ctx.u_end = hi;
        ctx.cached = 0;
        res->nsegments = segment + 1;
        res->t_segment[segment] = t0;
        memcpy(res->y_segment[segment], y, sizeof y);
        res->record_start[segment] = recorded;
        res->sample_start[segment] = sample_next;

        /* Conditions at the segment start that no sign change would reveal. */
        event_values(ride, segment, y, hi, values);
        if (!all_finite(values, HP_RIDE_NEVENTS)) {
            ride_fault(res, HP_RIDE_NONFINITE, segment, t0, y, t0);
            break;
        }
        if (values[HP_EVENT_SINGULAR] <= 0.0) {
            res->singular_reason = hp_ride_singular_reason(ride, segment, y);
            ride_fault(res, HP_RIDE_SINGULAR, segment, t0, y, t0);
            break;
        }
        if (ctx.track_peak)
            peak_segment_start(&ctx.peak, segment, t0, ctx_point(&ctx, t0, y)->m.lambda);
        if (values[HP_EVENT_LEAVE] < 0.0) {
            mark_left(res, segment, t0, y);
            if (opt->stop_on_leave) {
                if (record != NULL && recorded < record->capacity) {
                    record->t[recorded] = t0;
                    if (record->y != NULL)
                        memcpy(record->y + recorded * dim, y, (size_t)dim * sizeof(double));
                    recorded++;
                }
                recorded_total++;
                res->status = HP_RIDE_LEFT;
                res->segment = segment;
                res->t = t0;
                memcpy(res->y, y, sizeof y);
                break;
            }
        }

        if (record != NULL) {
            sub_record = *record;
            sub_record.t = record->t + recorded;
            sub_record.y = record->y != NULL ? record->y + recorded * dim : NULL;
            sub_record.capacity = record->capacity > recorded ? record->capacity - recorded : 0;
            sub_record_ptr = &sub_record;
        }
        memset(&extras, 0, sizeof extras);
        if (samples != NULL) {
            while (sample_next < samples->count && samples->t[sample_next] <= t0
                   && segment > 0)
                sample_next++;
            res->sample_start[segment] = sample_next;
            sub_samples.t = samples->t + sample_next;
            sub_samples.y = samples->y + sample_next * dim;
            sub_samples.count = samples->count - sample_next;
            sub_samples.filled = 0;
            extras.samples = &sub_samples;
        }
        if (dense != NULL)
            dense_record_start(dense, segment, t0);
        log.index = log_index;
        log.t = log_t;
        log.y = log_y;
        log.capacity = 8;
        extras.event_log = &log;
        if (ctx.track_peak || dense != NULL)
            extras.on_step = ctx_on_step;

        segment_ode = opt->ode;
        cap = hp_ride_segment_max_step(ride, segment, y);
        if (cap < segment_ode.max_step || (segment_ode.max_step == 0.0 && cap < HUGE_VAL))
            segment_ode.max_step = cap;
        rc = hp_dop853_ex(ctx_rhs, &ctx, dim, t0, y, opt->t_max, &segment_ode, events,
                          HP_RIDE_NEVENTS, &ode, sub_record_ptr, &extras);
        res->ode_status = rc;
        res->nsteps += ode.nsteps;
        res->naccepted += ode.naccepted;
        res->nrejected += ode.nrejected;
        res->nfev += ode.nfev;
        if (sub_record_ptr != NULL) {
            recorded += sub_record.count;
            recorded_total += sub_record.total;
            record_overflow |= sub_record.overflow;
        }
        if (samples != NULL) {
            sample_next += sub_samples.filled;
            res->nsamples = sample_next;
        }
        for (k = 0; k < log.count; k++) {
            if (log.index[k] == HP_EVENT_LEAVE) {
                double full[HP_RIDE_NSTATE];
                pad_state(dim, log.y + k * dim, full);
                mark_left(res, segment, log.t[k], full);
                break;
            }
        }

        if (rc == HP_ODE_TERMINATED) {
            int which = ode.event_index;
            pad_state(dim, ode.y, y);
            t0 = ode.t;
            if (which == HP_EVENT_SEGMENT_END) {
                memcpy(res->y_before[segment], y, sizeof y);
                if (segment == nsegments - 1) {
                    res->status = HP_RIDE_LIP;
                } else {
                    double y_plus[HP_RIDE_NSTATE];
                    rc = hp_ride_junction(ride, segment, y, y_plus);
                    if (rc != 0) {
                        if (rc == HP_RIDE_SINGULAR)
                            res->singular_reason = ride->model == HP_MODEL_PAPER
                                                       ? HP_SINGULAR_LEVER
                                                       : HP_SINGULAR_CENTRE;
                        ride_fault(res, rc, segment, t0, y, t0);
                        break;
                    }
                    memcpy(y, y_plus, sizeof y);
                    segment++;
                    continue;
                }
            } else if (which == HP_EVENT_LEAVE) {
                res->status = HP_RIDE_LEFT;
            } else if (which == HP_EVENT_STALL) {
                res->status = HP_RIDE_STALLED;
            } else {
                res->singular_reason = hp_ride_singular_reason(ride, segment, y);
                ride_fault(res, HP_RIDE_SINGULAR, segment, t0, y, t0);
                break;
            }
            res->segment = segment;
            res->t = t0;
            memcpy(res->y, y, sizeof y);
            break;
        }
        if (rc == HP_ODE_SUCCESS) {
            res->status = HP_RIDE_TIME_LIMIT;
            res->segment = segment;
            res->t = ode.t;
            pad_state(dim, ode.y, res->y);
            break;
        }
        pad_state(dim, ode.y, y);
        ride_fault(res,
                   (rc == HP_ODE_NONFINITE || rc == HP_ODE_RHS_FAILED) ? HP_RIDE_NONFINITE
                   : rc == HP_ODE_BAD_INPUT                           ? HP_RIDE_BAD_INPUT
                                                                       : HP_RIDE_INTEGRATOR,
                   segment, ode.t, y, ode.t_fail);
        break;
    }
    if (record != NULL) {
        record->count = recorded;
        record->total = recorded_total;
        record->overflow = record_overflow;
    }
    if (samples != NULL)
        samples->filled = sample_next;
    res->nsamples = sample_next;
    if (ctx.track_peak && ctx.peak.peak_segment >= 0) {
        res->have_peak = 1;
        res->peak_lambda = ctx.peak.peak;
        res->t_peak = ctx.peak.t_peak;
        res->peak_segment = ctx.peak.peak_segment;
    }
    return res->status;
}

/* ------------------------------------------------------------------------ */
/* The flight after the lip                                                  */

/* Flight state: x, y, z, vx, vy, vz. */
#define FLIGHT_DIM 6
/* Tolerances and time limit of the flight (a smooth 6-value ODE: cheap at any tolerance). */
#define FLIGHT_RTOL 1e-12
#define FLIGHT_ATOL 1e-12
#define FLIGHT_T_MAX 1e4

typedef struct {
    const hp_ride *ride;
    double y_lip;
} flight_ctx;

static int flight_rhs(void *ctx, double t, const double *q, double *dq)
{
    const flight_ctx *c = (const flight_ctx *)ctx;
    double par[3], acc[3];
    (void)t;
    par[0] = c->ride->g;
    par[1] = c->ride->drag;
    par[2] = c->ride->incline;
    hp_flight_rhs(q + 3, par, acc);
    dq[0] = q[3];
    dq[1] = q[4];
    dq[2] = q[5];
    dq[3] = acc[0];
    dq[4] = acc[1];
    dq[5] = acc[2];
    return 0;
}

static double flight_rising(void *ctx, double t, const double *q)
{
    (void)ctx;
    (void)t;
    return q[4];
}

static double flight_above_lip(void *ctx, double t, const double *q)
{
    (void)t;
    return q[1] - ((const flight_ctx *)ctx)->y_lip;
}

/* One phase of a flight: the `dim` states q of `rhs` from (*t, q) until `fn` falls
   through 0; 0 or a failure. */
static int flight_phase(flight_ctx *c, hp_rhs_fn rhs, int dim, hp_event_fn fn, double *t,
                        double *q)
{
    hp_ode_options o;
    hp_ode_result r;
    hp_event ev;
    int rc;
    memset(&o, 0, sizeof o);
    memset(&ev, 0, sizeof ev);
    o.rtol = FLIGHT_RTOL;
    o.atol = FLIGHT_ATOL;
    ev.fn = fn;
    ev.direction = -1;
    ev.terminal = 1;
    rc = hp_dop853(rhs, c, dim, *t, q, *t + FLIGHT_T_MAX, &o, &ev, 1, &r, NULL);
    if (rc != HP_ODE_TERMINATED)
        return rc == HP_ODE_SUCCESS ? HP_ODE_MAX_STEPS : rc;
    *t = r.t;
    memcpy(q, r.y, (size_t)dim * sizeof(double));
    return 0;
}

/* The flight's first six states at the lip from the ride's state y: the CoM (x, y, z)
 * and its velocity (x', y', z'); the context holds the ride and the lip's height. */
static void flight_start(const hp_ride *ride, int segment, const double *y, double *q,
                         flight_ctx *c)
{
    ride_local L;
    ride_local_eval(ride, segment, y, &L);
    q[0] = L.com[0];
    q[1] = L.com[1];
    q[2] = y[4];
    q[3] = L.com[2];
    q[4] = L.com[3];
    q[5] = y[5];
    c->ride = ride;
    c->y_lip = q[1];
}

int hp_ride_flight(const hp_ride *ride, int segment, const double *y, double *out)
{
    flight_ctx c;
    double q[FLIGHT_DIM], t = 0.0;
    int rc;
    if (!ride_valid(ride) || y == NULL || out == NULL)
        return HP_ODE_BAD_INPUT;
    flight_start(ride, segment, y, q, &c);
    if (!all_finite(q, FLIGHT_DIM))
        return HP_ODE_NONFINITE;
    if (!(q[4] > 0.0)) {
        out[0] = 0.0;
        out[1] = 0.0;
        out[2] = sqrt(q[3] * q[3] + q[4] * q[4] + q[5] * q[5]);
        out[3] = 0.0;
        return 0;
    }
    rc = flight_phase(&c, flight_rhs, FLIGHT_DIM, flight_rising, &t, q);
    if (rc != 0)
        return rc;
    out[0] = q[1] - c.y_lip;
    rc = flight_phase(&c, flight_rhs, FLIGHT_DIM, flight_above_lip, &t, q);
    if (rc != 0)
        return rc;
    out[1] = t;
    out[2] = sqrt(q[3] * q[3] + q[4] * q[4] + q[5] * q[5]);
    out[3] = q[2] - y[4];
    return 0;
}

/* The flight of a run: hp_ride_flight's flight with the drag work per mass beside the
 * state (hp_flight_drag_power), so that the run's energy books close over the air. */
#define FLIGHT_WORK_DIM 7

static int flight_work_rhs(void *ctx, double t, const double *q, double *dq)
{
    const flight_ctx *c = (const flight_ctx *)ctx;
    double par[1];
    flight_rhs(ctx, t, q, dq);
    par[0] = c->ride->drag;
    hp_flight_drag_power(q + 3, par, dq + 6);
    return 0;
}

/* The path of the flight at npath times evenly from 0 to the air time. */
static int flight_work_path(flight_ctx *c, const double *q0, double air_time, long npath,
                            double *times, double *path)
{
    hp_ode_options o;
    hp_ode_result r;
    hp_ode_samples samples;
    hp_ode_extras extras;
    long i;
    int rc;
    for (i = 0; i < npath; i++)
        times[i] = npath > 1 ? air_time * (double)i / (double)(npath - 1) : 0.0;
    if (npath > 1)
        times[npath - 1] = air_time;
    memset(&o, 0, sizeof o);
    memset(&extras, 0, sizeof extras);
    o.rtol = FLIGHT_RTOL;
    o.atol = FLIGHT_ATOL;
    samples.t = times;
    samples.y = path;
    samples.count = npath;
    samples.filled = 0;
    extras.samples = &samples;
    rc = hp_dop853_ex(flight_work_rhs, c, FLIGHT_WORK_DIM, 0.0, q0, air_time, &o, NULL, 0,
                      &r, NULL, &extras);
    return rc == HP_ODE_SUCCESS && samples.filled == npath ? 0 : (rc ? rc : HP_ODE_BAD_INPUT);
}

int hp_ride_flight_landing(const hp_ride *ride, int segment, const double *y, double *out,
                           long npath, double *times, double *path)
{
    flight_ctx c;
    double q[FLIGHT_WORK_DIM], q0[FLIGHT_WORK_DIM], t = 0.0;
    int rc;
    if (!ride_valid(ride) || y == NULL || out == NULL || npath < 0
        || (npath > 0 && (times == NULL || path == NULL)))
        return HP_ODE_BAD_INPUT;
    flight_start(ride, segment, y, q, &c);
    q[6] = 0.0;
    memcpy(q0, q, sizeof q);
    if (!all_finite(q, FLIGHT_WORK_DIM))
        return HP_ODE_NONFINITE;
    if (q[4] > 0.0) {
        rc = flight_phase(&c, flight_work_rhs, FLIGHT_WORK_DIM, flight_rising, &t, q);
        if (rc != 0)
            return rc;
        out[0] = q[1] - c.y_lip;
        rc = flight_phase(&c, flight_work_rhs, FLIGHT_WORK_DIM, flight_above_lip, &t, q);
        if (rc != 0)
            return rc;
        q[1] = c.y_lip;  /* the event's root, to roundoff: the landing is at the lip's height */
    } else {
        out[0] = 0.0;
    }
    out[1] = t;
    memcpy(out + 2, q, FLIGHT_WORK_DIM * sizeof(double));
    if (npath > 0 && t > 0.0)
        return flight_work_path(&c, q0, t, npath, times, path);
    for (long i = 0; i < npath; i++) {
        times[i] = 0.0;
        memcpy(path + i * FLIGHT_WORK_DIM, q0, sizeof q0);
    }
    return 0;
}

/* ------------------------------------------------------------------------ */
/* The event searches on another integrator's solution                      */

/* One step of a caller's solution, from t_old to t_end, through its state function. */
typedef struct {
    double t_old, t_end;
    hp_state_fn state;
    void *ctx;
} caller_step;

static int caller_step_interp(const void *source, ride_interp *out)
{
    const caller_step *step = (const caller_step *)source;
    out->a = step->t_old;
    out->b = step->t_end;
    out->state = step->state;
    out->state_ctx = step->ctx;
    return 0;
}

int hp_ride_segment_peak(const hp_ride *ride, int segment, long n, const double *t,
                         const double *y, hp_state_fn state, void *ctx, double *peak,
                         double *t_peak)
{
    peak_tracker p;
    caller_step step;
    long j;
    if (!ride_valid(ride) || n < 1 || t == NULL || y == NULL || state == NULL)
        return 0;
    memset(&p, 0, sizeof p);
    p.peak_segment = -1;
    step.state = state;
    step.ctx = ctx;
    peak_segment_start(&p, segment, t[0], state_lambda(ride, segment, y));
    for (j = 1; j < n; j++) {
        step.t_old = t[j - 1];
        step.t_end = t[j];
        peak_step(&p, ride, segment, t[j], state_lambda(ride, segment, y + j * HP_RIDE_NSTATE),
                  j == n - 1, caller_step_interp, &step);
    }
    if (p.peak_segment < 0)
        return 0;
    *peak = p.peak;
    *t_peak = p.t_peak;
    return 1;
}

/* The leave event's value along a caller's solution, for the searches of dop853.c. */
typedef struct {
    const hp_ride *ride;
    int segment;
    ride_interp interp;
} leave_along;

static double leave_along_value(void *arg, double t)
{
    const leave_along *l = (const leave_along *)arg;
    return leave_value(l->ride, interp_lambda(l->ride, l->segment, &l->interp, t));
}

int hp_ride_leave_inside(const hp_ride *ride, int segment, long n, const double *t,
                         const double *y, double t_seen, hp_state_fn state, void *ctx,
                         double *t_cross, double *y_cross)
{
    hp_event ev;
    leave_along along;
    double g_a, lo = 0.0, hi = 0.0;
    long j;
    int found = 0;
    if (!ride_valid(ride) || n < 1 || t == NULL || y == NULL || state == NULL)
        return 0;
    memset(&ev, 0, sizeof ev);
    leave_event(&ev, 1);
    along.ride = ride;
    along.segment = segment;
    along.interp.state = state;
    along.interp.state_ctx = ctx;
    g_a = leave_value(ride, state_lambda(ride, segment, y));
    if (g_a < 0.0)
        return 0;  /* off at the start */
    for (j = 1; j < n && !found; j++) {
        double a = t[j - 1], b = t[j];
        double g_b = leave_value(ride, state_lambda(ride, segment, y + j * HP_RIDE_NSTATE));
        if (g_b <= 0.0) {  /* the step's ends show it */
            if (t_seen >= a && t_seen <= b)
                return 0;  /* the integrator's event reported it */
            lo = a;
            hi = b;
            found = 1;
        } else if (hp_ode_inside_wanted(&ev, g_a, g_b)) {
            found = hp_ode_inside_bracket(&ev, a, b, g_a, g_b, leave_along_value, &along, &lo,
                                          &hi);
        }
        g_a = g_b;
    }
    if (!found)
        return 0;
    *t_cross = hp_ode_brent(leave_along_value, &along, lo, hi, 4.0 * DBL_EPSILON,
                            4.0 * DBL_EPSILON);
    return interp_eval(&along.interp, *t_cross, y_cross) == 0;
}

/* ------------------------------------------------------------------------ */
/* Many rides                                                                */

void hp_ride_summary_row(const hp_ride *ride, const hp_ride_result *res, double *row)
{
    ride_local L;
    double y0[HP_RIDE_NSTATE];
    int k;
    for (k = 0; k < HP_SUMMARY_NCOLS; k++)
        row[k] = NAN;
    row[HP_SUM_STATUS] = res->status;
    row[HP_SUM_SEGMENT] = res->segment;
    row[HP_SUM_SINGULAR_REASON] = res->singular_reason;
    row[HP_SUM_ODE_STATUS] = res->ode_status;
    row[HP_SUM_NSEGMENTS] = res->nsegments;
    row[HP_SUM_NFEV] = (double)res->nfev;
    row[HP_SUM_NACCEPTED] = (double)res->naccepted;
    row[HP_SUM_NREJECTED] = (double)res->nrejected;
    row[HP_SUM_LEFT] = res->left;
    row[HP_SUM_BY_QUADRATURE] = 0.0;
    if (res->status == HP_RIDE_BAD_INPUT)
        return;
    row[HP_SUM_T_END] = res->t;
    for (k = 0; k < HP_RIDE_NSTATE; k++)
        row[HP_SUM_U_END + k] = res->y[k];
    if (res->status < 0)
        row[HP_SUM_T_FAULT] = res->t_fault;
    ride_local_eval(ride, res->segment, res->y, &L);
    for (k = 0; k < 5; k++)
        row[HP_SUM_COM_X + k] = L.com[k];
    if (hp_ride_initial_state(ride, y0) == 0) {
        ride_local_eval(ride, 0, y0, &L);
        row[HP_SUM_ENERGY_START] = L.com[4];
    }
    if (res->left) {
        ride_local_eval(ride, res->left_segment, res->y_left, &L);
        row[HP_SUM_T_LEFT] = res->t_left;
        row[HP_SUM_S_LEFT] = res->y_left[1];
        row[HP_SUM_LEFT_X] = L.pt.x;
        row[HP_SUM_LEFT_Y] = L.pt.y;
    }
    if (res->have_peak) {
        row[HP_SUM_PEAK] = res->peak_lambda;
        row[HP_SUM_T_PEAK] = res->t_peak;
    }
    row[HP_SUM_Z_END] = res->y[4];
    row[HP_SUM_DZ_END] = res->y[5];
    row[HP_SUM_WORK_FRICTION] = res->y[6];
    row[HP_SUM_WORK_DRAG] = res->y[7];
    if (res->status == HP_RIDE_LIP && ride_snow(ride)) { /* frictionless: closed form */
        double flight[HP_FLIGHT_NOUT];
        if (hp_ride_flight(ride, res->segment, res->y, flight) == 0)
            for (k = 0; k < HP_FLIGHT_NOUT; k++)
                row[HP_SUM_APEX + k] = flight[k];
    }
}

int hp_ride_batch_valid(const hp_ride_batch *batch, long first, long count,
                        const hp_ride_options *opt, const double *summary)
{
    return !(batch == NULL || opt == NULL || summary == NULL || batch->templates == NULL
             || batch->ntemplates < 1 || batch->nrides < 0 || first < 0 || count < 0
             || first > batch->nrides || count > batch->nrides - first || batch->npump < 0
             || (batch->npump > 0 && batch->pump_par == NULL));
}

int hp_ride_batch_ride(const hp_ride_batch *batch, long r, hp_ride *ride, double *row)
{
    int index = batch->template_index != NULL ? batch->template_index[r] : 0;
    if (index < 0 || index >= batch->ntemplates) {
        int k;
        for (k = 0; k < HP_SUMMARY_NCOLS; k++)
            row[k] = NAN;
        row[HP_SUM_STATUS] = HP_RIDE_BAD_INPUT;
        return HP_RIDE_BAD_INPUT;
    }
    *ride = batch->templates[index];
    if (batch->v0 != NULL)
        ride->v0 = batch->v0[r];
    if (batch->npump > 0)
        ride->pump_par = batch->pump_par + r * batch->npump;
    return 0;
}

int hp_ride_batch_run(const hp_ride_batch *batch, long first, long count,
                      const hp_ride_options *opt, double *summary)
{
    long i;
    if (!hp_ride_batch_valid(batch, first, count, opt, summary))
        return HP_RIDE_BAD_INPUT;
    for (i = 0; i < count; i++) {
        double *row = summary + i * HP_SUMMARY_NCOLS;
        hp_ride ride;
        hp_ride_result res;
        if (hp_ride_batch_ride(batch, first + i, &ride, row) != 0)
            continue;
        hp_ride_run(&ride, opt, &res, NULL, NULL);
        hp_ride_summary_row(&ride, &res, row);
    }
    return 0;
}
