/*
 * ride_quadrature.c -- rides by quadrature along the ramp (see ride_quadrature.h).
 * C99, re-entrant, no static mutable state.  Numerics only: the physics (A, B,
 * lambda, dt/dsigma, the works) is emitted by codegen/arclength.py.
 *
 * The integration variable is the ramp parameter u (dsigma = metric du), so every
 * ramp kind is ridden the same way; segments (between junctions) are ridden one
 * after the other, w continuous across a junction (hp_ride_junction).
 */
#include <float.h>
#include <math.h>
#include <stdlib.h>
#include <stddef.h>
#include <string.h>

#include "halfpipe_model.h"
#include "ride_quadrature.h"

#define QK HP_QUAD_NODES   /* Kronrod nodes of a panel */
#define QUAD_INNER 10      /* Gauss-Legendre points that integrate their polynomials */
#define QG 7               /* the Gauss nodes among them */
#define QMAX QK
/* The nearest approach to a singular margin (1 - h kappa, and the 2x2 system's
 * determinant) the quadrature rides; ride.c stops at 1e-6, and a ride nearer than this
 * is handed to hp_ride_run, which reports where. */
#define QUAD_MARGIN 1e-5
/* The floor d_min of D in the emitted forms (inactive above QUAD_MARGIN). */
#define QUAD_D_MIN 1e-9
/* Panels (accepted and rejected) after which a ride goes to hp_ride_run, and the
 * shortest panel, in units of the spacing between numbers at u. */
#define QUAD_MAX_PANELS 200000
#define QUAD_MIN_PANEL 1024.0
/* Step control: the panel length changes by at most these factors per panel; the
 * estimate (the Gauss rule's error) is of local order 2 QG + 1. */
#define QUAD_GROW 3.0
#define QUAD_SHRINK 0.2
#define QUAD_SAFETY 0.8
#define QUAD_ORDER (2 * QG + 1)
/* Points of the scan that brackets a stall within a panel. */
#define QUAD_STALL_SCAN 8

#define PANEL_OK 0
#define PANEL_STALL 1
#define PANEL_FAULT 2

/* The nodes of a rule on [0, 1], its (interpolatory) weights, and S with
 * sum_k S[j][k] f(xi_k) = int_0^{xi_j} of the polynomial through the nodes' f. */
typedef struct {
    int n;
    double xi[QMAX], wt[QMAX], S[QMAX][QMAX];
    double bary[QMAX];   /* barycentric weights 1 / prod_{i != k} (xi_k - xi_i) */
} quad_rule;

/* The panel rules: the 15-point Kronrod rule, and the 7-point Gauss rule on its
 * nodes with odd index (gauss_node), whose difference is the error estimate; the Gauss
 * rule alone rides the short panels of the event searches. */
typedef struct {
    quad_rule kronrod, gauss;
    int gauss_node[QG];
    double inner_x[QUAD_INNER], inner_w[QUAD_INNER];   /* Gauss-Legendre on [0, 1] */
} quad_rules;

/* The ride at a point: u, sigma, w and the integrals t, W/m, W_f/m, W_d/m. */
typedef struct {
    double u, sigma, w, t, work, wf, wd;
} quad_state;

/* The local inputs at a point (those of hp_arc_length_snow_rates: theta, kappa,
 * kappa_s, h, h_sigma, h_sigma_sigma, w) and the coefficients per unit sigma. */
typedef struct {
    double in[7];
    double metric, A, B;
} quad_local;

/* hp_arc_length_snow_rates at a point, and its metric. */
typedef struct {
    double lambda, dt, pump, friction, drag, d, det, metric;
} quad_rates;

typedef struct {
    const hp_ride *ride;
    const quad_rules *rules;
    int segment;
    double par[5];        /* g, d_min, mu, c, beta */
    double rtol, atol;
    double wscale;        /* w at the start: the scale of w and of the works */
    const struct quad_panel_s *dense;   /* the panel whose points are offered, or NULL */
    double trusted;       /* the length of the last accepted panel (HUGE_VAL before one) */
    long nfev;
} quad_ctx;

/* Rates per unit u at a panel's nodes, whose polynomials give its points (dense_at). */
#define DENSE_W 0
#define DENSE_SIGMA 1
#define DENSE_T 2
#define DENSE_WORK 3
#define DENSE_WF 4
#define DENSE_WD 5
#define DENSE_N 6

typedef struct quad_panel_s {
    quad_state start, end;
    int n;                /* nodes */
    const double *bary;   /* their rule's barycentric weights */
    const quad_rule *rule;  /* their rule, where f is known (else NULL) */
    double h;
    double u[QMAX], w[QMAX], lambda[QMAX];
    double f[DENSE_N][QMAX];
    int status;
} quad_panel;

/* What a panel's nodes hold before w is known: the local inputs, the coefficients of
 * dw/du = a w + b, and sigma at the end. */
typedef struct {
    int n;
    double u[QMAX], a[QMAX], b[QMAX], s_end;
    quad_local L[QMAX];
} quad_nodes;

/* ---- The rules ----------------------------------------------------------- */

/* The positive Kronrod nodes of the 15-point rule on [-1, 1] (Piessens et al.,
 * QUADPACK qk15); those of odd index are the 7-point Gauss-Legendre nodes. */
static const double KRONROD_NODES[8] = {
    0.991455371120812639206854697526329, 0.949107912342758524526189684047851,
    0.864864423359769072789712788640926, 0.741531185599394439863864773280788,
    0.586087235467691130294144845693013, 0.405845151377397166906606412076961,
    0.207784955007898467600689403773245, 0.0};

static void legendre(int n, double x, double *p, double *dp)
{
    double p0 = 1.0, p1 = x;
    int k;
    for (k = 2; k <= n; k++) {
        double p2 = ((2.0 * k - 1.0) * x * p1 - (k - 1.0) * p0) / k;
        p0 = p1;
        p1 = p2;
    }
    *p = p1;
    *dp = n * (x * p1 - p0) / (x * x - 1.0);
}

/* The n-point Gauss-Legendre rule on [0, 1] (Newton on P_n). */
static void gauss_legendre(int n, double *xi, double *wt)
{
    int j, it;
    for (j = 0; j < n; j++) {
        double x = cos(3.14159265358979323846 * (j + 0.75) / (n + 0.5)), p, dp;
        for (it = 0; it < 100; it++) {
            double dx;
            legendre(n, x, &p, &dp);
            dx = p / dp;
            x -= dx;
            if (fabs(dx) < 1e-16)
                break;
        }
        legendre(n, x, &p, &dp);
        xi[n - 1 - j] = 0.5 * (1.0 + x);
        wt[n - 1 - j] = 1.0 / ((1.0 - x * x) * dp * dp);
    }
}

/* The Lagrange polynomials of nodes xi[0..n-1] at x; den[k] = prod_{i != k} (xi_k - xi_i). */
static void lagrange_all(const double *xi, const double *den, int n, double x, double *l)
{
    int k, i;
    for (k = 0; k < n; k++) {
        double v = 1.0;
        for (i = 0; i < n; i++)
            if (i != k)
                v *= x - xi[i];
        l[k] = v / den[k];
    }
}

/* The weights and S of the interpolatory rule on nodes xi[0..n-1] (in r), by an inner
 * Gauss-Legendre rule exact for the Lagrange polynomials (degree n - 1 <= 2 QUAD_INNER - 1). */
static void rule_weights(quad_rule *r)
{
    double gx[QUAD_INNER], gw[QUAD_INNER], den[QMAX], l[QMAX];
    int j, k, m, i;
    gauss_legendre(QUAD_INNER, gx, gw);
    for (k = 0; k < r->n; k++) {
        den[k] = 1.0;
        for (i = 0; i < r->n; i++)
            if (i != k)
                den[k] *= r->xi[k] - r->xi[i];
        r->bary[k] = 1.0 / den[k];
    }
    for (j = 0; j <= r->n; j++) {
        double end = j < r->n ? r->xi[j] : 1.0, *row = j < r->n ? r->S[j] : r->wt;
        for (k = 0; k < r->n; k++)
            row[k] = 0.0;
        for (m = 0; m < QUAD_INNER; m++) {
            lagrange_all(r->xi, den, r->n, end * gx[m], l);
            for (k = 0; k < r->n; k++)
                row[k] += end * gw[m] * l[k];
        }
    }
}

static void rules_init(quad_rules *q)
{
    int k;
    q->kronrod.n = QK;
    for (k = 0; k < QK; k++) {
        double x = k < 8 ? -KRONROD_NODES[k] : KRONROD_NODES[QK - 1 - k];
        q->kronrod.xi[k] = 0.5 * (1.0 + x);
    }
    q->gauss.n = QG;
    for (k = 0; k < QG; k++) {
        q->gauss_node[k] = 2 * k + 1;
        q->gauss.xi[k] = q->kronrod.xi[2 * k + 1];
    }
    rule_weights(&q->kronrod);
    rule_weights(&q->gauss);
    gauss_legendre(QUAD_INNER, q->inner_x, q->inner_w);
}

/* ---- Points -------------------------------------------------------------- */

/* The pumping law and the coefficients A, B at a ramp point with feet arc length sigma. */
static void local_eval(quad_ctx *c, const hp_ramp_point *pt, double sigma, quad_local *L)
{
    const hp_ride *ride = c->ride;
    double pin[2], pout[8], cin[7], cout[2], ain[6], aout[2];
    pin[0] = pt->y;
    pin[1] = sigma;
    ride->pump(pin, ride->pump_par, pout);
    cin[0] = pt->theta;
    cin[1] = pt->kappa;
    cin[2] = pout[1];
    cin[3] = pout[2];
    cin[4] = pout[7];
    cin[5] = pout[5];
    cin[6] = pout[6];
    hp_pumping_chain(cin, NULL, cout);
    L->in[0] = pt->theta;
    L->in[1] = pt->kappa;
    L->in[2] = pt->kappa_s;
    L->in[3] = pout[0];
    L->in[4] = cout[0];
    L->in[5] = cout[1];
    ain[0] = pt->theta;
    ain[1] = pt->kappa;
    ain[2] = pout[0];
    ain[3] = cout[0];
    ain[4] = cout[1];
    ain[5] = pt->kappa_s;
    hp_arc_length_snow_coefficients(ain, c->par, aout);
    L->metric = pt->metric;
    L->A = aout[0];
    L->B = aout[1];
    c->nfev++;
}

/* The rates at a point of known w; 0, or PANEL_FAULT near a singular margin or where
 * a value is not finite. */
static int rates_eval(const quad_ctx *c, quad_local *L, double w, quad_rates *R)
{
    double out[7];
    L->in[6] = w;
    hp_arc_length_snow_rates(L->in, c->par, out);
    R->lambda = out[0];
    R->dt = out[1];
    R->pump = out[2];
    R->friction = out[3];
    R->drag = out[4];
    R->d = out[5];
    R->det = out[6];
    R->metric = L->metric;
    if (!(fmin(R->d, R->det) > QUAD_MARGIN) || !isfinite(R->lambda) || !isfinite(R->dt)
        || !isfinite(R->pump) || !isfinite(R->friction) || !isfinite(R->drag))
        return PANEL_FAULT;
    return PANEL_OK;
}

/* The local inputs and the rates at (u, sigma, w) on the context's segment. */
static int point_rates(quad_ctx *c, double u, double sigma, double w, quad_rates *R)
{
    hp_ramp_point pt;
    quad_local L;
    if (hp_ramp_eval_local(&c->ride->ramp, c->segment, u, &pt) != 0)
        return PANEL_FAULT;
    local_eval(c, &pt, sigma, &L);
    return rates_eval(c, &L, w, R);
}

/* ---- One panel ----------------------------------------------------------- */

/* The ramp, the pumping law and the coefficients at the nodes of rule r on
 * [s0.u, s0.u + h] (sigma at the nodes by the rule's S). */
static int nodes_eval(quad_ctx *c, const quad_rule *r, const quad_state *s0, double h,
                      quad_nodes *N)
{
    hp_ramp_point pt[QMAX];
    int j, k;
    N->n = r->n;
    for (j = 0; j < r->n; j++) {
        N->u[j] = s0->u + h * r->xi[j];
        if (hp_ramp_eval_local(&c->ride->ramp, c->segment, N->u[j], &pt[j]) != 0)
            return PANEL_FAULT;
    }
    for (j = 0; j < r->n; j++) {
        double sigma = 0.0;
        for (k = 0; k < r->n; k++)
            sigma += r->S[j][k] * pt[k].metric;
        local_eval(c, &pt[j], s0->sigma + h * sigma, &N->L[j]);
        N->a[j] = N->L[j].metric * N->L[j].A;
        N->b[j] = N->L[j].metric * N->L[j].B;
    }
    return PANEL_OK;
}

/* The nodes `index[0..n-1]` of `all`. */
static void nodes_subset(const quad_nodes *all, const int *index, int n, quad_nodes *sub)
{
    int j;
    sub->n = n;
    for (j = 0; j < n; j++) {
        sub->u[j] = all->u[index[j]];
        sub->a[j] = all->a[index[j]];
        sub->b[j] = all->b[index[j]];
        sub->L[j] = all->L[index[j]];
    }
}

#if defined(__GNUC__)
#define QUAD_INLINE static inline __attribute__((always_inline))
#else
#define QUAD_INLINE static inline
#endif

/* w at the nodes by collocation of dw/du = a w + b: W_j = w0 + h sum_k S_jk (a_k W_k +
 * b_k), the rule's n x n linear system, by Gaussian elimination with partial pivoting
 * (n a constant where it is inlined).  Returns 0, or -1 if it is singular. */
QUAD_INLINE int collocate_n(const quad_rule *r, const quad_nodes *N, double w0, double h,
                            double *W, const int n)
{
    double M[QMAX][QMAX], rhs[QMAX], ha[QMAX];
    int i, j, k;
    for (k = 0; k < n; k++)
        ha[k] = h * N->a[k];
    for (j = 0; j < n; j++) {
        double sum = 0.0;
        for (k = 0; k < n; k++) {
            M[j][k] = -r->S[j][k] * ha[k];
            sum += r->S[j][k] * N->b[k];
        }
        M[j][j] += 1.0;
        rhs[j] = w0 + h * sum;
    }
    for (i = 0; i < n; i++) {
        int p = i;
        double inv;
        for (j = i + 1; j < n; j++)
            if (fabs(M[j][i]) > fabs(M[p][i]))
                p = j;
        if (!(fabs(M[p][i]) > 0.0))
            return -1;
        if (p != i) {
            double t = rhs[i];
            rhs[i] = rhs[p];
            rhs[p] = t;
            for (k = i; k < n; k++) {
                t = M[i][k];
                M[i][k] = M[p][k];
                M[p][k] = t;
            }
        }
        inv = 1.0 / M[i][i];
        for (j = i + 1; j < n; j++) {
            double f = M[j][i] * inv;
            for (k = i + 1; k < n; k++)
                M[j][k] -= f * M[i][k];
            rhs[j] -= f * rhs[i];
        }
    }
    for (i = n - 1; i >= 0; i--) {
        double sum = rhs[i];
        for (k = i + 1; k < n; k++)
            sum -= M[i][k] * W[k];
        W[i] = sum / M[i][i];
    }
    return 0;
}

/* w at the nodes of the Kronrod rule by the integrating factor, W_j = e^{IA_j} (w0 +
 * int_0^{x_j} b e^{-IA}) with IA = int a, both inner integrals from the polynomials
 * through the nodes (order 16 at the nodes, as collocation's, at a few exponentials'
 * cost instead of a 15 x 15 system). */
static void integrating_factor(const quad_rule *r, const quad_nodes *N, double w0, double h,
                               double *W)
{
    double ia[QMAX], g[QMAX];
    int j, k;
    for (j = 0; j < QK; j++) {
        double sum = 0.0;
        for (k = 0; k < QK; k++)
            sum += r->S[j][k] * N->a[k];
        ia[j] = h * sum;
        W[j] = exp(ia[j]);
        g[j] = N->b[j] / W[j];
    }
    for (j = 0; j < QK; j++) {
        double sum = 0.0;
        for (k = 0; k < QK; k++)
            sum += r->S[j][k] * g[k];
        W[j] *= w0 + h * sum;
    }
}

/* w at the nodes: the Kronrod rule's by the integrating factor, the Gauss rule's (the
 * estimate, and the short panels of the event searches) by collocation (order 14 at the
 * end, where the integrating factor on 7 nodes has 8). */
static int collocate(const quad_rule *r, const quad_nodes *N, double w0, double h, double *W)
{
    if (r->n == QK) {
        integrating_factor(r, N, w0, h, W);
        return 0;
    }
    return collocate_n(r, N, w0, h, W, QG);
}

/* lambda at the nodes of a panel whose w are known, and t and the works at its end. */
static int panel_integrals(const quad_ctx *c, const quad_rule *r, quad_nodes *N, double h,
                           quad_panel *P)
{
    double sums[4] = {0.0, 0.0, 0.0, 0.0};
    int j;
    for (j = 0; j < r->n; j++) {
        quad_rates R;
        double weight = h * r->wt[j] * N->L[j].metric;
        if (rates_eval(c, &N->L[j], P->w[j], &R) != PANEL_OK)
            return PANEL_FAULT;
        P->lambda[j] = R.lambda;
        sums[0] += weight * R.dt;
        sums[1] += weight * R.pump;
        sums[2] += weight * R.friction;
        sums[3] += weight * R.drag;
        P->f[DENSE_T][j] = N->L[j].metric * R.dt;
        P->f[DENSE_WORK][j] = N->L[j].metric * R.pump;
        P->f[DENSE_WF][j] = N->L[j].metric * R.friction;
        P->f[DENSE_WD][j] = N->L[j].metric * R.drag;
    }
    P->end.t += sums[0];
    P->end.work += sums[1];
    P->end.wf += sums[2];
    P->end.wd += sums[3];
    return PANEL_OK;
}

/* The panel [u0, u0 + h] (h of either sign) from s0 on the nodes N of rule r: w at the
 * nodes (collocate), then the end values of w and sigma, and with `rates` lambda at the
 * nodes and t and the works at the end, by the rule's weights. */
static void panel_solve(const quad_ctx *c, const quad_rule *r, const quad_state *s0, double h,
                        quad_nodes *N, int rates, quad_panel *P)
{
    double w_end = 0.0, s_end = 0.0;
    int j, end_stall;
    P->start = *s0;
    P->status = PANEL_OK;
    P->n = r->n;
    P->bary = r->bary;
    P->rule = NULL;
    P->h = h;
    memcpy(P->u, N->u, sizeof(double) * (size_t)r->n);
    if (collocate(r, N, s0->w, h, P->w) != 0) {
        P->status = PANEL_FAULT;
        return;
    }
    for (j = 0; j < r->n; j++) {
        P->f[DENSE_W][j] = N->a[j] * P->w[j] + N->b[j];
        P->f[DENSE_SIGMA][j] = N->L[j].metric;
        w_end += r->wt[j] * P->f[DENSE_W][j];
        s_end += r->wt[j] * N->L[j].metric;
    }
    P->end = *s0;
    P->end.u = s0->u + h;
    P->end.sigma = s0->sigma + h * s_end;
    P->end.w = s0->w + h * w_end;
    for (j = 0; j <= r->n; j++) {
        double v = j < r->n ? P->w[j] : P->end.w;
        if (!isfinite(v)) {
            P->status = PANEL_FAULT;
            return;
        }
    }
    for (j = 0; j < r->n; j++)
        if (!(P->w[j] > 0.0))
            P->status = PANEL_STALL;
    /* w <= 0 at the end only (a panel that ends at a stall): the rates at the nodes hold */
    end_stall = !(P->end.w > 0.0);
    if (rates && P->status == PANEL_OK && panel_integrals(c, r, N, h, P) != PANEL_OK)
        P->status = PANEL_FAULT;
    else if (end_stall)
        P->status = PANEL_STALL;
    if (rates && P->status == PANEL_OK)
        P->rule = r;
}

/* The state at u within panel P (P->rule set): w, sigma, t and the works integrated
 * from its start over the polynomials through its nodes' rates (exactly, by the inner
 * Gauss rule). */
static void dense_at(const quad_ctx *c, const quad_panel *P, double u, quad_state *s)
{
    const quad_rule *r = P->rule;
    double xi = (u - P->start.u) / P->h, sums[DENSE_N] = {0.0, 0.0, 0.0, 0.0, 0.0, 0.0};
    int m, k, i;
    for (m = 0; m < QUAD_INNER; m++) {
        double x = xi * c->rules->inner_x[m], l[QMAX], den = 0.0;
        int exact = -1;
        for (k = 0; k < r->n && exact < 0; k++) {
            double d = x - r->xi[k];
            if (d == 0.0)
                exact = k;
            l[k] = d == 0.0 ? 0.0 : r->bary[k] / d;
            den += l[k];
        }
        for (i = 0; i < DENSE_N; i++) {
            double v = 0.0;
            if (exact >= 0) {
                v = P->f[i][exact];
            } else {
                for (k = 0; k < r->n; k++)
                    v += l[k] * P->f[i][k];
                v /= den;
            }
            sums[i] += c->rules->inner_w[m] * v;
        }
    }
    *s = P->start;
    s->u = u;
    s->w += P->h * xi * sums[DENSE_W];
    s->sigma += P->h * xi * sums[DENSE_SIGMA];
    s->t += P->h * xi * sums[DENSE_T];
    s->work += P->h * xi * sums[DENSE_WORK];
    s->wf += P->h * xi * sums[DENSE_WF];
    s->wd += P->h * xi * sums[DENSE_WD];
}

/* The panel [s0.u, s0.u + h] by rule r (see panel_solve). */
static void panel_run(quad_ctx *c, const quad_rule *r, const quad_state *s0, double h,
                      int rates, quad_panel *P)
{
    quad_nodes N;
    if (nodes_eval(c, r, s0, h, &N) != PANEL_OK) {
        P->status = PANEL_FAULT;
        return;
    }
    panel_solve(c, r, s0, h, &N, rates, P);
}

/* The state and the rates at u: on the panel being offered (c->dense) where u lies in
 * it, else by one Gauss panel from `base` (within an accepted panel's length, where
 * that rule met the tolerance). */
static int point_at(quad_ctx *c, const quad_state *base, double u, quad_state *s,
                    quad_rates *R)
{
    quad_panel P;
    const quad_panel *D = c->dense;
    if (u == base->u) {
        *s = *base;
    } else if (D != NULL && D->rule != NULL && D->start.u == base->u && u > base->u
               && u <= D->end.u) {
        dense_at(c, D, u, s);
    } else {
        panel_run(c, &c->rules->gauss, base, u - base->u, 1, &P);
        if (P.status != PANEL_OK)
            return P.status;
        *s = P.end;
    }
    return point_rates(c, s->u, s->sigma, s->w, R);
}

/* The Kronrod panel [s0.u, s0.u + h] in *P, and the difference of the Gauss rule on the
 * same nodes relative to the tolerance in *err (w, t, sigma and the works; w and the
 * works relative to the start's w).  Returns P's status. */
static int panel_checked(quad_ctx *c, const quad_state *s0, double h, quad_panel *P,
                         double *err)
{
    const quad_rules *q = c->rules;
    quad_nodes N, G;
    quad_panel gauss;
    const quad_state *f, *e;
    double wscale, d[6], tol[6];
    int k;
    *err = HUGE_VAL;
    if (nodes_eval(c, &q->kronrod, s0, h, &N) != PANEL_OK)
        return PANEL_FAULT;
    panel_solve(c, &q->kronrod, s0, h, &N, 1, P);
    if (P->status != PANEL_OK)
        return P->status;
    nodes_subset(&N, q->gauss_node, QG, &G);
    panel_solve(c, &q->gauss, s0, h, &G, 1, &gauss);
    if (gauss.status != PANEL_OK)
        return PANEL_OK;   /* the estimate fails: a shorter panel */
    f = &gauss.end;
    e = &P->end;
    wscale = fmax(fabs(e->w), c->wscale);
    d[0] = f->w - e->w;                  tol[0] = wscale;
    d[1] = f->t - e->t;                  tol[1] = fabs(e->t);
    d[2] = f->sigma - e->sigma;          tol[2] = fabs(e->sigma);
    d[3] = f->work - e->work;            tol[3] = wscale;
    d[4] = f->wf - e->wf;                tol[4] = wscale;
    d[5] = f->wd - e->wd;                tol[5] = wscale;
    *err = 0.0;
    for (k = 0; k < 6; k++)
        *err = fmax(*err, fabs(d[k]) / (c->atol + c->rtol * tol[k]));
    return PANEL_OK;
}

/* ---- Root finding -------------------------------------------------------- */

typedef double (*quad_fn)(void *arg, double x, int *bad);

/* A root of f in [a, b] (f(a), f(b) of opposite signs), Brent's method, to tol. */
static double root_brent(quad_fn f, void *arg, double a, double b, double fa, double fb,
                         double tol)
{
    double c = a, fc = fa, d = b - a, e = d;
    int it, bad = 0;
    for (it = 0; it < 200; it++) {
        double tol1, xm;
        if ((fb > 0.0 && fc > 0.0) || (fb < 0.0 && fc < 0.0)) {
            c = a;
            fc = fa;
            d = e = b - a;
        }
        if (fabs(fc) < fabs(fb)) {
            a = b; b = c; c = a;
            fa = fb; fb = fc; fc = fa;
        }
        tol1 = 2.0 * DBL_EPSILON * fabs(b) + 0.5 * tol;
        xm = 0.5 * (c - b);
        if (fabs(xm) <= tol1 || fb == 0.0)
            return b;
        if (fabs(e) >= tol1 && fabs(fa) > fabs(fb)) {
            double p, q, rr, s = fb / fa;
            if (a == c) {
                p = 2.0 * xm * s;
                q = 1.0 - s;
            } else {
                q = fa / fc;
                rr = fb / fc;
                p = s * (2.0 * xm * q * (q - rr) - (b - a) * (rr - 1.0));
                q = (q - 1.0) * (rr - 1.0) * (s - 1.0);
            }
            if (p > 0.0)
                q = -q;
            p = fabs(p);
            if (2.0 * p < fmin(3.0 * xm * q - fabs(tol1 * q), fabs(e * q))) {
                e = d;
                d = p / q;
            } else {
                d = xm;
                e = d;
            }
        } else {
            d = xm;
            e = d;
        }
        a = b;
        fa = fb;
        b += fabs(d) > tol1 ? d : (xm > 0.0 ? tol1 : -tol1);
        fb = f(arg, b, &bad);
        if (bad)
            return NAN;
    }
    return b;
}

/* A minimum of f in [a, c] with f(x) below f at both ends, Brent's method, to tol. */
static double min_brent(quad_fn f, void *arg, double a, double x, double c, double fx,
                        double tol)
{
    const double golden = 0.3819660112501051;
    double w = x, v = x, fw = fx, fv = fx, d = 0.0, e = 0.0;
    int it, bad = 0;
    for (it = 0; it < 100; it++) {
        double xm = 0.5 * (a + c), tol1 = tol + 2.0 * DBL_EPSILON * fabs(x), u, fu;
        if (fabs(x - xm) <= 2.0 * tol1 - 0.5 * (c - a))
            break;
        if (fabs(e) > tol1) {
            double r = (x - w) * (fx - fv), q = (x - v) * (fx - fw), p = (x - v) * q - (x - w) * r;
            q = 2.0 * (q - r);
            if (q > 0.0)
                p = -p;
            q = fabs(q);
            if (fabs(p) >= fabs(0.5 * q * e) || p <= q * (a - x) || p >= q * (c - x)) {
                e = x >= xm ? a - x : c - x;
                d = golden * e;
            } else {
                e = d;
                d = p / q;
                u = x + d;
                if (u - a < 2.0 * tol1 || c - u < 2.0 * tol1)
                    d = xm >= x ? tol1 : -tol1;
            }
        } else {
            e = x >= xm ? a - x : c - x;
            d = golden * e;
        }
        u = fabs(d) >= tol1 ? x + d : x + (d > 0.0 ? tol1 : -tol1);
        fu = f(arg, u, &bad);
        if (bad)
            break;
        if (fu <= fx) {
            if (u >= x) a = x; else c = x;
            v = w; fv = fw; w = x; fw = fx; x = u; fx = fu;
        } else {
            if (u < x) a = u; else c = u;
            if (fu <= fw || w == x) {
                v = w; fv = fw; w = u; fw = fu;
            } else if (fu <= fv || v == x || v == w) {
                v = u; fv = fu;
            }
        }
    }
    return x;
}

/* f(u) of the root finders: a function of the state at u, reached from `base`. */
typedef struct {
    quad_ctx *c;
    const quad_state *base;
    int what;   /* FN_LEAVE, FN_LOAD (-lambda), FN_W */
} quad_probe;

#define FN_LEAVE 0
#define FN_LOAD 1
#define FN_W 2

static double probe(void *arg, double u, int *bad)
{
    quad_probe *p = arg;
    quad_state s;
    quad_rates R;
    if (p->what == FN_W) {
        quad_panel P;
        panel_run(p->c, &p->c->rules->gauss, p->base, u - p->base->u, 0, &P);
        *bad = P.status == PANEL_FAULT;
        return P.end.w;
    }
    *bad = point_at(p->c, p->base, u, &s, &R) != PANEL_OK;
    return p->what == FN_LEAVE ? R.lambda / p->c->par[0] + hp_ride_leave_tolerance
                               : -R.lambda;
}

/* ---- Events on the nodes ------------------------------------------------- */

#define SEG_END 0
#define SEG_STOP 1
#define SEG_FALLBACK 2
#define SEG_RETRY 3
/* A local minimum of lambda/(m g) on the nodes is searched between its neighbours for a
 * loss of contact when both neighbours lie DIP_GAP above it and the parabola through
 * the three falls below DIP_SHARE of it, or it is below DIP_SMALL: a short dip the
 * nodes do not resolve (the time-domain ride samples inside its steps for the same). */
#define DIP_GAP 1e-6
#define DIP_SHARE 0.5
#define DIP_SMALL 1e-3

/* Local maxima of lambda on the nodes kept for refinement, the highest first. */
#define PEAK_CANDIDATES 4
/* The peak of the polynomial through a panel's nodes is polished on lambda within this
 * share of its bracket. */
#define PEAK_POLISH 0.02

/* A local maximum of lambda on the nodes: the node u, its neighbours lo and hi. */
typedef struct {
    int segment;
    quad_state base;        /* where u is reached from */
    double u, lo, hi, lambda, lambda_lo, lambda_hi;
    int nodes;              /* > 0: the panel u is in, with lambda on its nodes */
    quad_panel panel;
} quad_peak;

typedef struct {
    const hp_ride_options *opt;
    hp_ride_result *res;
    int npeaks, rising;     /* candidates kept; a maximum not yet closed */
    quad_peak peaks[PEAK_CANDIDATES], open;
    double lambda_prev;
    const quad_panel *panel;  /* the panel whose points are being offered, or NULL */
    int have_prev;          /* a point before this one on the segment */
    double u_prev, f_prev;  /* and its loss-of-contact value */
    int have_prev2;         /* and one before that */
    double u_prev2, f_prev2;
    quad_state base_prev;   /* where the point before this one is reached from */
    double u_stall;         /* on the last leg to a stall: where (else NaN) */
    quad_state stall_base;  /* and where that leg starts */
} quad_events;

/* The ride's state vector (ride.h) at s, with D = 1 - h kappa there. */
static void state_vector(const quad_state *s, double d, double *y)
{
    y[0] = s->u;
    y[1] = s->sigma;
    y[2] = s->w > 0.0 ? sqrt(s->w) / d : 0.0;
    y[3] = s->work;
    y[4] = y[5] = 0.0;
    y[6] = s->wf;
    y[7] = s->wd;
}

/* The smallest value of the parabola through three points (+inf if it opens down). */
static double parabola_min(double u0, double f0, double u1, double f1, double u2, double f2)
{
    double a = ((f2 - f1) / (u2 - u1) - (f1 - f0) / (u1 - u0)) / (u2 - u0);
    double d = (f2 - f1) / (u2 - u1) - a * (u2 - u1);
    return a > 0.0 ? f1 - d * d / (4.0 * a) : HUGE_VAL;
}

/* Keeps a closed local maximum among the PEAK_CANDIDATES highest. */
static void peak_keep(quad_events *ev, const quad_peak *peak)
{
    int k;
    if (ev->npeaks == PEAK_CANDIDATES && !(peak->lambda > ev->peaks[PEAK_CANDIDATES - 1].lambda))
        return;
    k = ev->npeaks < PEAK_CANDIDATES ? ev->npeaks++ : PEAK_CANDIDATES - 1;
    while (k > 0 && ev->peaks[k - 1].lambda < peak->lambda) {
        ev->peaks[k] = ev->peaks[k - 1];
        k--;
    }
    ev->peaks[k] = *peak;
}

/* Closes an open maximum at the end of its segment (or of the ride). */
static void peak_close(quad_events *ev)
{
    if (!ev->rising)
        return;
    ev->open.hi = ev->open.u;
    ev->open.lambda_hi = ev->open.lambda;
    peak_keep(ev, &ev->open);
    ev->rising = 0;
}

/* The next point for the peak load (before it becomes the previous one). */
static void peak_offer(quad_ctx *c, quad_events *ev, const quad_state *base, double u,
                       double lambda)
{
    if (ev->rising && !(lambda > ev->open.lambda)) {
        ev->open.hi = u;
        ev->open.lambda_hi = lambda;
        peak_keep(ev, &ev->open);
        ev->rising = 0;
        return;
    }
    if (ev->rising || !ev->have_prev || lambda > ev->lambda_prev) {
        ev->rising = 1;
        ev->open.segment = c->segment;
        ev->open.base = *base;
        ev->open.u = u;
        ev->open.lambda = lambda;
        ev->open.lo = ev->have_prev ? ev->u_prev : u;
        ev->open.lambda_lo = ev->have_prev ? ev->lambda_prev : lambda;
        if (ev->panel != NULL && !(ev->open.nodes > 0 && ev->open.panel.start.u
                                   == ev->panel->start.u && ev->open.panel.end.u
                                   == ev->panel->end.u))
            ev->open.panel = *ev->panel;   /* a new panel (copied once) */
        ev->open.nodes = ev->panel != NULL ? ev->panel->n : 0;
    }
}

/* t at b on the last leg from s to a stall at u_stall: dt/du = metric D/sqrt(w) is
 * singular there (w falls linearly to 0), and u = u_stall - rho^2 makes it smooth in rho.
 * Returns NaN if a point fails. */
static double stall_time(quad_ctx *c, const quad_state *s, double b, double u_stall)
{
    const quad_rule *r = &c->rules->kronrod;
    double rho_a = sqrt(u_stall - s->u), rho_b = sqrt(fmax(u_stall - b, 0.0)), t = s->t;
    quad_state p;
    quad_rates R;
    int j;
    for (j = 0; j < r->n; j++) {
        double rho = rho_b + (rho_a - rho_b) * r->xi[j];
        if (point_at(c, s, u_stall - rho * rho, &p, &R) != PANEL_OK)
            return NAN;
        t += (rho_a - rho_b) * r->wt[j] * 2.0 * rho * R.metric * R.dt;
    }
    return t;
}

/* The first loss of contact, at u_left (reached from base); ends the ride with
 * stop_on_leave.  Returns SEG_STOP, SEG_END (go on) or SEG_FALLBACK. */
static int mark_left(quad_ctx *c, quad_events *ev, const quad_state *base, double u_left)
{
    hp_ride_result *res = ev->res;
    quad_state s;
    quad_rates R;
    if (point_at(c, base, u_left, &s, &R) != PANEL_OK)
        return SEG_FALLBACK;
    if (!isnan(ev->u_stall))
        s.t = stall_time(c, &ev->stall_base, u_left, ev->u_stall);
    if (isnan(s.t))
        return SEG_FALLBACK;
    res->left = 1;
    res->left_segment = c->segment;
    res->t_left = s.t;
    state_vector(&s, R.d, res->y_left);
    if (!ev->opt->stop_on_leave)
        return SEG_END;
    res->status = HP_RIDE_LEFT;
    res->segment = c->segment;
    res->t = s.t;
    memcpy(res->y, res->y_left, sizeof res->y);
    return SEG_STOP;
}

/* The polynomial through n points (u, v) at x (the barycentric formula; bary: the
 * weights of the rule whose nodes the u are, which the panel's scale leaves alone). */
typedef struct {
    int n;
    const double *u, *v, *bary;
} quad_points;

static double interpolant(void *arg, double x, int *bad)
{
    const quad_points *p = arg;
    double num = 0.0, den = 0.0;
    int k;
    *bad = 0;
    for (k = 0; k < p->n; k++) {
        double d = x - p->u[k], q;
        if (d == 0.0)
            return p->v[k];
        q = p->bary[k] / d;
        num += q * p->v[k];
        den += q;
    }
    return num / den;
}

static double negated_interpolant(void *arg, double x, int *bad)
{
    return -interpolant(arg, x, bad);
}

/* A loss of contact between u_prev (f_prev >= 0) and u (f < 0), the points of ev->panel:
 * the root of the polynomial through the panel's nodes, then Newton steps on the value
 * itself with the polynomial's slope (the nodes' lambda come from the stage values of w,
 * accurate to about the tolerance; the steps make the root exact), kept in the bracket. */
static double leave_root(quad_ctx *c, quad_events *ev, const quad_state *base, double u,
                         double f)
{
    double nodes_f[QMAX], a = ev->u_prev, b = u, x, tol = 4.0 * DBL_EPSILON * fmax(1.0, fabs(u));
    quad_points points;
    quad_probe p;
    int j, it, bad = 0;
    p.c = c;
    p.base = base;
    p.what = FN_LEAVE;
    if (ev->panel == NULL)
        return root_brent(probe, &p, a, b, ev->f_prev, f, tol);
    for (j = 0; j < ev->panel->n; j++)
        nodes_f[j] = ev->panel->lambda[j] / c->par[0] + hp_ride_leave_tolerance;
    points.n = ev->panel->n;
    points.bary = ev->panel->bary;
    points.u = ev->panel->u;
    points.v = nodes_f;
    x = root_brent(interpolant, &points, a, b, ev->f_prev, f, tol);
    for (it = 0; it < 8 && !isnan(x); it++) {
        double fx = probe(&p, x, &bad), e = 1e-6 * (b - a), slope, next;
        if (bad)
            return NAN;
        if (fx == 0.0)
            return x;
        if (fx > 0.0)
            a = x;
        else
            b = x;
        slope = (interpolant(&points, x + e, &bad) - interpolant(&points, x - e, &bad)) / (2 * e);
        next = x - fx / slope;
        if (!(next > a && next < b))
            next = 0.5 * (a + b);
        if (fabs(next - x) <= tol || b - a <= tol)
            return next;
        x = next;
    }
    return root_brent(probe, &p, ev->u_prev, u, ev->f_prev, f, tol);
}

/* The loss-of-contact value dips between the nodes at u_prev (a local minimum of the
 * node values, none of them below 0)?  A dip the nodes barely resolve, as their
 * parabola says, is searched for its minimum; a crossing before it is *root. */
static int dip_crossing(quad_ctx *c, quad_events *ev, double u, double f, double *root)
{
    quad_probe p;
    double x, fx;
    int bad = 0;
    if (!(ev->have_prev2 && ev->f_prev2 - ev->f_prev > DIP_GAP && f - ev->f_prev > DIP_GAP))
        return 0;
    fx = parabola_min(ev->u_prev2, ev->f_prev2, ev->u_prev, ev->f_prev, u, f);
    if (!(fx < DIP_SHARE * ev->f_prev || ev->f_prev < DIP_SMALL))
        return 0;
    p.c = c;
    p.base = &ev->base_prev;
    p.what = FN_LEAVE;
    x = min_brent(probe, &p, ev->u_prev2, ev->u_prev, u, ev->f_prev, 1e-9 * (u - ev->u_prev2));
    fx = probe(&p, x, &bad);
    if (bad || !(fx < 0.0))
        return 0;
    if (x > ev->u_prev)
        *root = root_brent(probe, &p, ev->u_prev, x, ev->f_prev, fx,
                           4.0 * DBL_EPSILON * fmax(1.0, fabs(u)));
    else
        *root = root_brent(probe, &p, ev->u_prev2, x, ev->f_prev2, fx,
                           4.0 * DBL_EPSILON * fmax(1.0, fabs(u)));
    return 1;
}

/* The next point of the segment (u increasing; base: where it is reached from). */
static int offer(quad_ctx *c, quad_events *ev, const quad_state *base, double u, double lambda)
{
    double f = lambda / c->par[0] + hp_ride_leave_tolerance, root = NAN;
    int rc = SEG_END;
    if (!ev->have_prev && ev->opt->track_peak)
        peak_offer(c, ev, base, u, lambda);  /* a segment's start counts, as in time */
    if (!ev->res->left) {
        if (!ev->have_prev && f < 0.0) {
            rc = mark_left(c, ev, base, u);
        } else if (ev->have_prev && ev->f_prev >= 0.0 && f < 0.0) {
            root = leave_root(c, ev, base, u, f);
            rc = isnan(root) ? SEG_FALLBACK : mark_left(c, ev, base, root);
        } else if (ev->have_prev && f >= 0.0 && ev->f_prev >= 0.0
                   && dip_crossing(c, ev, u, f, &root)) {
            rc = isnan(root) ? SEG_FALLBACK : mark_left(c, ev, &ev->base_prev, root);
        }
    }
    if (rc != SEG_END)
        return rc;
    if (ev->have_prev && ev->opt->track_peak)
        peak_offer(c, ev, base, u, lambda);
    ev->lambda_prev = lambda;
    ev->have_prev2 = ev->have_prev;
    ev->u_prev2 = ev->u_prev;
    ev->f_prev2 = ev->f_prev;
    ev->have_prev = 1;
    ev->u_prev = u;
    ev->f_prev = f;
    ev->base_prev = *base;
    return SEG_END;
}

/* Where lambda peaks near a candidate: on the polynomial through its panel's nodes
 * (no new evaluations), else by Brent's method on lambda itself. */
static double peak_argmax(quad_ctx *c, const quad_peak *peak)
{
    double x = peak->u, fx = -peak->lambda;
    int bad = 0;
    quad_points points;
    quad_probe p;
    quad_fn f = negated_interpolant;
    void *arg = &points;
    points.n = peak->nodes;
    points.bary = peak->panel.bary;
    points.u = peak->panel.u;
    points.v = peak->panel.lambda;
    if (!peak->nodes) {
        p.c = c;
        p.base = &peak->base;
        p.what = FN_LOAD;
        f = probe;
        arg = &p;
    }
    if (!(peak->lo < x && x < peak->hi)) {
        /* at a segment's end: the maximum may lie between it and its neighbour */
        x = 0.5 * (peak->lo + peak->hi);
        fx = f(arg, x, &bad);
        if (bad)
            return peak->u;
    }
    return min_brent(f, arg, peak->lo, x, peak->hi, fx, 1e-9 * (peak->hi - peak->lo));
}

/* The vertex of the parabola through lambda at x and x -+ d (d: PEAK_POLISH of the
 * candidate's bracket), within 2 d of x; x itself if lambda is not concave there. */
static double peak_polish(quad_ctx *c, const quad_peak *peak, double x)
{
    quad_probe p;
    double d = PEAK_POLISH * (peak->hi - peak->lo), f[3], curvature, step;
    int k, bad = 0;
    double mid = fmax(peak->lo + d, fmin(peak->hi - d, x));  /* the points within the bracket */
    p.c = c;
    p.base = &peak->base;
    p.what = FN_LOAD;
    for (k = 0; k < 3; k++) {
        f[k] = probe(&p, mid + (k - 1) * d, &bad);
        if (bad)
            return x;
    }
    curvature = f[0] - 2.0 * f[1] + f[2];
    if (!(curvature > 0.0))
        return x;
    step = -0.5 * d * (f[2] - f[0]) / curvature;
    return fmax(peak->lo, fmin(peak->hi, mid + fmax(-2.0 * d, fmin(2.0 * d, step))));
}

/* The largest lambda near a candidate, and the time there (*t, NaN where unknown). */
static double peak_refine_one(quad_ctx *c, const quad_peak *peak, double *t)
{
    quad_state s;
    quad_rates R;
    double x;
    double value = peak->lambda;
    *t = NAN;
    c->segment = peak->segment;
    c->dense = peak->nodes > 0 ? &peak->panel : NULL;
    if (!(peak->lo < peak->hi)) {
        x = peak->u;
    } else {
        x = peak_argmax(c, peak);
        if (peak->nodes < QK)   /* fewer nodes than a full panel: polished on lambda */
            x = peak_polish(c, peak, x);
    }
    if (point_at(c, &peak->base, x, &s, &R) == PANEL_OK && R.lambda > peak->lambda) {
        *t = s.t;
        value = R.lambda;
    } else if (point_at(c, &peak->base, peak->u, &s, &R) == PANEL_OK) {
        *t = s.t;
    }
    c->dense = NULL;
    return value;
}

/* The peak load: the highest local maximum on the nodes refined, and every other whose
 * parabola through its neighbours could rise above that node. */
static void peak_refine(quad_ctx *c, quad_events *ev, hp_ride_result *res)
{
    double best = -HUGE_VAL, best_t = NAN;
    int k, best_k = 0;
    for (k = 0; k < ev->npeaks; k++) {
        const quad_peak *p = &ev->peaks[k];
        double t, value;
        if (k > 0) {
            /* how far above its node it may rise: the parabola, or at a segment's end
             * the change from its neighbour */
            double rise = p->lo < p->u && p->u < p->hi
                              ? -parabola_min(p->lo, -p->lambda_lo, p->u, -p->lambda, p->hi,
                                              -p->lambda_hi) - p->lambda
                              : fabs(p->lambda - p->lambda_lo);
            if (!(p->lambda + 2.0 * rise >= ev->peaks[0].lambda))
                continue;
        }
        value = peak_refine_one(c, p, &t);
        if (value > best) {
            best = value;
            best_t = t;
            best_k = k;
        }
    }
    c->segment = ev->peaks[best_k].segment;
    res->have_peak = 1;
    res->peak_segment = ev->peaks[best_k].segment;
    res->peak_lambda = best;
    res->t_peak = best_t;
}

/* ---- Stalls -------------------------------------------------------------- */

/* The last leg from s to the stall at u_stall, where w = 0: sigma, the works and the
 * loads on one panel's nodes (w > 0 there), the time by stall_time. */
static int stall_leg(quad_ctx *c, quad_events *ev, const quad_state *s, double u_stall,
                     hp_ride_result *res)
{
    quad_state end;
    quad_rates R;
    quad_panel P;
    int j, rc = SEG_END;
    panel_run(c, &c->rules->kronrod, s, u_stall - s->u, 1, &P);
    if (P.status == PANEL_FAULT)
        return SEG_FALLBACK;
    P.rule = NULL;   /* t is singular at its end: no points from its polynomials */
    ev->u_stall = u_stall;
    ev->stall_base = *s;
    ev->panel = &P;
    for (j = 0; j < P.n && rc == SEG_END; j++)
        rc = offer(c, ev, s, P.u[j], P.lambda[j]);
    ev->panel = NULL;
    end = P.end;
    end.u = u_stall;
    end.w = 0.0;
    end.t = stall_time(c, s, u_stall, u_stall);
    /* lambda at the stall itself (w -> 0; w = 0 exactly would divide by zero in dt) */
    if (rc == SEG_END && point_rates(c, end.u, end.sigma, 1e-300, &R) == PANEL_OK)
        rc = offer(c, ev, s, end.u, R.lambda);
    ev->u_stall = NAN;
    if (rc != SEG_END)
        return rc;
    if (isnan(end.t))
        return SEG_FALLBACK;
    res->status = HP_RIDE_STALLED;
    res->segment = c->segment;
    res->t = end.t;
    state_vector(&end, 1.0, res->y);
    return SEG_STOP;
}

/* A panel from s of length h where w reaches 0: the stall located by a scan and
 * Brent's method and checked by two half panels; SEG_RETRY with a shorter *h where
 * that check fails or the last leg is longer than `trusted` (the last accepted panel:
 * the leg's integrals have no error estimate). */
static int ride_stall(quad_ctx *c, quad_events *ev, const quad_state *s, double *h,
                      double trusted, hp_ride_result *res)
{
    quad_probe p;
    quad_panel a, b;
    double lo = s->u, flo = s->w, hi = NAN, fhi = NAN, u_stall, half;
    int k, bad = 0;
    p.c = c;
    p.base = s;
    p.what = FN_W;
    for (k = 1; k <= QUAD_STALL_SCAN; k++) {
        double u = s->u + *h * k / QUAD_STALL_SCAN, f = probe(&p, u, &bad);
        if (bad)
            return SEG_FALLBACK;
        if (!(f > 0.0)) {
            hi = u;
            fhi = f;
            break;
        }
        lo = u;
        flo = f;
    }
    if (isnan(hi)) {
        *h *= 0.5;
        return SEG_RETRY;
    }
    u_stall = root_brent(probe, &p, lo, hi, flo, fhi, 4.0 * DBL_EPSILON * fmax(1.0, fabs(hi)));
    if (isnan(u_stall))
        return SEG_FALLBACK;
    half = 0.5 * (u_stall - s->u);
    panel_run(c, &c->rules->gauss, s, half, 0, &a);
    panel_run(c, &c->rules->gauss, &a.end, half, 0, &b);
    if (a.status == PANEL_FAULT || b.status == PANEL_FAULT)
        return SEG_FALLBACK;
    if (!(fabs(b.end.w) <= c->atol + c->rtol * c->wscale) || 2.0 * half > trusted) {
        *h = half;
        return SEG_RETRY;
    }
    return stall_leg(c, ev, s, u_stall, res);
}

/* ---- Segments and rides -------------------------------------------------- */

/* The nodes and the end of a panel, in order (lambda_end: lambda at its end). */
static int offer_points(quad_ctx *c, quad_events *ev, const quad_panel *P, double lambda_end)
{
    int j, rc = SEG_END;
    ev->panel = P;
    c->dense = P;
    for (j = 0; j < P->n && rc == SEG_END; j++)
        rc = offer(c, ev, &P->start, P->u[j], P->lambda[j]);
    if (rc == SEG_END)
        rc = offer(c, ev, &P->start, P->end.u, lambda_end);
    ev->panel = NULL;
    c->dense = NULL;
    return rc;
}

/* The nodes and the end of an accepted panel, in order; *end: the rates at its end. */
static int offer_panel(quad_ctx *c, quad_events *ev, const quad_panel *P, quad_rates *end)
{
    if (point_rates(c, P->end.u, P->end.sigma, P->end.w, end) != PANEL_OK)
        return SEG_FALLBACK;
    return offer_points(c, ev, P, end->lambda);
}

/* Panel ends a segment's panels keep to: at most this many between its ends. */
#define QUAD_MAX_BREAKS 128
/* Intervals of the scan for the law's break heights on a ramp without pieces. */
#define QUAD_HEIGHT_SCAN 16

typedef struct {
    quad_ctx *c;
    double y;
} quad_height;

/* The feet height above h->y at u. */
static double height_above(void *arg, double u, int *bad)
{
    const quad_height *h = arg;
    hp_ramp_point pt;
    *bad = hp_ramp_eval_local(&h->c->ride->ramp, h->c->segment, u, &pt) != 0;
    return *bad ? NAN : pt.y - h->y;
}

/* Adds x to breaks[0..*n-1] if it lies inside (lo, hi) and there is room. */
static void break_add(double *breaks, int *n, double x, double lo, double hi)
{
    if (x > lo && x < hi && *n < QUAD_MAX_BREAKS)
        breaks[(*n)++] = x;
}

static int compare_doubles(const void *a, const void *b)
{
    double x = *(const double *)a, y = *(const double *)b;
    return (x > y) - (x < y);
}

/* Where the panels of the segment [lo, hi] end, increasing, the last hi: every break of
 * the ramp's pieces inside it and every point where the feet cross a height at which
 * the pumping law changes formula (ride->pump_break; found on each piece, or on a scan,
 * by Brent's method).  High-order panels lose their order across such points.
 * Returns the count. */
static int segment_breaks(quad_ctx *c, double lo, double hi, double *breaks)
{
    const hp_ride *ride = c->ride;
    const hp_ramp *ramp = &ride->ramp;
    double grid[QUAD_MAX_BREAKS + 2];
    int n = 0, ngrid, i, k, out = 0;
    if (ramp->kind != HP_RAMP_FUNCTION)
        for (i = 1; i < ramp->npieces; i++)
            break_add(breaks, &n, ramp->breaks[i], lo, hi);
    ngrid = n;
    memcpy(grid + 1, breaks, sizeof(double) * (size_t)n);
    if (ramp->kind == HP_RAMP_FUNCTION || n == 0)
        for (ngrid = 0; ngrid < QUAD_HEIGHT_SCAN - 1; ngrid++)
            grid[ngrid + 1] = lo + (hi - lo) * (ngrid + 1) / QUAD_HEIGHT_SCAN;
    grid[0] = lo;
    grid[ngrid + 1] = hi;
    for (k = 0; k < ride->npump_breaks && ride->pump_par != NULL; k++) {
        quad_height h;
        double f0, f1;
        int bad0 = 0, bad1 = 0;
        h.c = c;
        h.y = ride->pump_par[ride->pump_break[k]];
        for (i = 0; i <= ngrid; i++) {
            f0 = height_above(&h, grid[i], &bad0);
            f1 = height_above(&h, grid[i + 1], &bad1);
            if (!bad0 && !bad1 && ((f0 < 0.0 && f1 > 0.0) || (f0 > 0.0 && f1 < 0.0)))
                break_add(breaks, &n, root_brent(height_above, &h, grid[i], grid[i + 1], f0, f1,
                                                 4.0 * DBL_EPSILON * fmax(1.0, fabs(hi))),
                          lo, hi);
        }
    }
    qsort(breaks, (size_t)n, sizeof(double), compare_doubles);
    for (i = 0; i < n; i++)   /* no panel shorter than a few rounding errors */
        if (breaks[i] - (out > 0 ? breaks[out - 1] : lo) > 64.0 * DBL_EPSILON * fmax(1.0, fabs(hi))
            && hi - breaks[i] > 64.0 * DBL_EPSILON * fmax(1.0, fabs(hi)))
            breaks[out++] = breaks[i];
    breaks[out++] = hi;
    return out;
}

/* The start of the context's segment at s: its rates in *end, offered to the events. */
static int segment_start(quad_ctx *c, quad_events *ev, const quad_state *s, quad_rates *end)
{
    if (point_rates(c, s->u, s->sigma, s->w, end) != PANEL_OK)
        return SEG_FALLBACK;
    ev->have_prev = ev->have_prev2 = 0;
    return offer(c, ev, s, s->u, end->lambda);
}

/* Rides the context's segment on from s (its start, offered, or a point on it) to
 * u = hi by accepted panels, each within one interval between the segment's breaks;
 * *end: the rates at the last point. */
static int ride_segment_on(quad_ctx *c, quad_events *ev, quad_state *s, double hi,
                           double *h_carry, hp_ride_result *res, quad_rates *end)
{
    double h, breaks[QUAD_MAX_BREAKS + 1];
    int rc, next = 0;
    segment_breaks(c, s->u, hi, breaks);
    h = fmin(hi - s->u, *h_carry);
    while (s->u < hi) {
        quad_panel P;
        double err = 0.0, wanted = h, stop = breaks[next];
        int last = 0, st;
        /* the panel limit, or a panel at the spacing between numbers (a tolerance
         * below rounding): hp_ride_run rides it and reports */
        if (res->naccepted + res->nrejected > QUAD_MAX_PANELS
            || !(h > QUAD_MIN_PANEL * DBL_EPSILON * fmax(1.0, fabs(s->u))))
            return SEG_FALLBACK;
        if (h >= 0.8 * (stop - s->u)) {
            h = stop - s->u;
            last = 1;
        } else if (h > 0.5 * (stop - s->u)) {
            h = 0.5 * (stop - s->u);   /* two even panels, not one and a sliver */
        }
        st = panel_checked(c, s, h, &P, &err);
        if (st == PANEL_FAULT)
            return SEG_FALLBACK;
        if (st == PANEL_STALL) {
            rc = ride_stall(c, ev, s, &h, c->trusted, res);
            if (rc != SEG_RETRY)
                return rc;
            res->nrejected++;
            continue;
        }
        if (!(err <= 1.0)) {
            res->nrejected++;
            h *= fmax(QUAD_SHRINK, QUAD_SAFETY * pow(err, -1.0 / QUAD_ORDER));
            continue;
        }
        res->naccepted++;
        rc = offer_panel(c, ev, &P, end);
        if (rc != SEG_END)
            return rc;
        *s = P.end;
        if (last)
            s->u = breaks[next++];
        c->trusted = h;
        h *= fmin(QUAD_GROW, QUAD_SAFETY * pow(fmax(err, 1e-30), -1.0 / QUAD_ORDER));
        if (c->trusted < wanted)   /* cut short at a break: that says little of the next */
            h = fmax(h, wanted);
        *h_carry = h;
    }
    peak_close(ev);
    return SEG_END;
}

/* Rides the context's segment from s, its start, to u = hi on its own panels. */
static int ride_segment(quad_ctx *c, quad_events *ev, quad_state *s, double hi,
                        double *h_carry, hp_ride_result *res, quad_rates *end)
{
    int rc = segment_start(c, ev, s, end);
    return rc != SEG_END ? rc : ride_segment_on(c, ev, s, hi, h_carry, res, end);
}

int hp_quad_qualifies(const hp_ride *ride)
{
    return ride != NULL && ride->model == HP_MODEL_EXACT && ride->pump != NULL
           && ride->axial_speed == 0.0 && ride->incline == 0.0;
}

/* The start of a ride by quadrature: its context and state.  Returns 0, or -1. */
static int quad_start(const hp_ride *ride, const hp_ride_options *opt, const quad_rules *rules,
                      quad_ctx *c, quad_state *s)
{
    double y0[HP_RIDE_NSTATE];
    quad_rates R;
    if (!hp_quad_qualifies(ride) || !(opt->t_max > 0.0) || hp_ride_initial_state(ride, y0) != 0)
        return -1;
    memset(c, 0, sizeof *c);
    c->ride = ride;
    c->rules = rules;
    c->par[0] = ride->g;
    c->par[1] = QUAD_D_MIN;
    c->par[2] = ride->mu;
    c->par[3] = ride->drag;
    c->par[4] = ride->incline;
    c->trusted = HUGE_VAL;
    c->rtol = opt->ode.rtol;
    c->atol = opt->ode.atol;
    if (point_rates(c, y0[0], 0.0, 1.0, &R) != PANEL_OK)
        return -1;
    memset(s, 0, sizeof *s);
    s->u = y0[0];
    s->w = (R.d * y0[2]) * (R.d * y0[2]);
    c->wscale = s->w;
    return 0;
}

/* ---- Profiles: the panels of a ramp and law, shared by every start speed ---- */

/* w is linear in its start value on a panel (w_j = w_start phi_j + psi_j, the
 * integrating factor's and collocation's alike), and the nodes' local inputs, A and B
 * do not depend on w: the rides of a batch with the same template and pumping
 * parameters share their panels.  A profile holds them, chosen by the error of phi and
 * psi (not of one ride's w); a ride on it checks its own t and works on every panel
 * (the Gauss rule again) and goes to its own panels where that fails or w reaches 0. */

/* Profiles kept per batch call, panels per profile, pumping parameters in a key. */
#define PROFILE_SLOTS 32
#define PROFILE_MAX_PANELS 2048
#define PROFILE_MAX_PUMP 8
/* A profile's panels meet a tolerance this many times tighter than a ride's own: a ride
 * then checks its t and works on them (the start speed changes the integrand 1/sqrt(w))
 * and rarely has to take its own panels instead. */
#define PROFILE_MARGIN 256.0

typedef struct {
    double u0, h, u_end, sigma_end;   /* u_end: the next panel's u0, or the segment's end */
    double phi[QK], psi[QK], phi_end, psi_end;   /* Kronrod nodes and end */
    double phi7[QG], psi7[QG];                    /* the Gauss rule's, at its nodes */
    quad_local L[QK], L_end;                      /* local inputs at the nodes, the end */
} profile_panel;

typedef struct {
    int state;                 /* 0 empty, 1 built, -1 could not be built */
    int template_index, npump;
    double pump[PROFILE_MAX_PUMP];
    double u_start;
    int seg_first[HP_RIDE_MAX_SEGMENTS + 1];   /* panels of segment k: [first[k], first[k+1]) */
    profile_panel *panels;
    int npanels, cap;
    long nfev, nrejected;      /* what building it took (charged to its first ride) */
    int charged;
} quad_profile;

/* phi and psi at the Kronrod nodes (the integrating factor) and at the end. */
static void profile_kronrod(const quad_rule *r, const quad_nodes *N, double h, profile_panel *P)
{
    double g[QMAX], phi_end = 0.0, psi_end = 0.0;
    int j, k;
    for (j = 0; j < QK; j++) {
        double sum = 0.0;
        for (k = 0; k < QK; k++)
            sum += r->S[j][k] * N->a[k];
        P->phi[j] = exp(h * sum);
        g[j] = N->b[j] / P->phi[j];
    }
    for (j = 0; j < QK; j++) {
        double sum = 0.0;
        for (k = 0; k < QK; k++)
            sum += r->S[j][k] * g[k];
        P->psi[j] = P->phi[j] * h * sum;
        phi_end += r->wt[j] * N->a[j] * P->phi[j];
        psi_end += r->wt[j] * (N->a[j] * P->psi[j] + N->b[j]);
    }
    P->phi_end = 1.0 + h * phi_end;
    P->psi_end = h * psi_end;
}

/* The panel [s0.u, s0.u + h] of a profile and its error relative to the tolerance:
 * phi_end relative to itself, psi_end to the size of its integrand, sigma. */
static int profile_panel_checked(quad_ctx *c, const quad_state *s0, double h,
                                 profile_panel *P, double *err)
{
    const quad_rules *q = c->rules;
    quad_nodes N, G, G0;
    quad_state end;
    hp_ramp_point pt;
    double phi7_end = 0.0, psi7_end = 0.0, size = 0.0, s7 = 0.0, s15 = 0.0, d[3];
    int j;
    if (nodes_eval(c, &q->kronrod, s0, h, &N) != PANEL_OK)
        return PANEL_FAULT;
    profile_kronrod(&q->kronrod, &N, h, P);
    nodes_subset(&N, q->gauss_node, QG, &G);
    G0 = G;
    for (j = 0; j < QG; j++)
        G0.b[j] = 0.0;
    if (collocate(&q->gauss, &G0, 1.0, h, P->phi7) != 0
        || collocate(&q->gauss, &G, 0.0, h, P->psi7) != 0)
        return PANEL_FAULT;
    for (j = 0; j < QG; j++) {
        phi7_end += q->gauss.wt[j] * G.a[j] * P->phi7[j];
        psi7_end += q->gauss.wt[j] * (G.a[j] * P->psi7[j] + G.b[j]);
        s7 += q->gauss.wt[j] * G.L[j].metric;
    }
    for (j = 0; j < QK; j++) {
        size += q->kronrod.wt[j] * fabs(N.b[j]);
        s15 += q->kronrod.wt[j] * N.L[j].metric;
        P->L[j] = N.L[j];
    }
    P->u0 = s0->u;
    P->h = h;
    P->sigma_end = s0->sigma + h * s15;
    d[0] = fabs(1.0 + h * phi7_end - P->phi_end) / (c->rtol * fabs(P->phi_end));
    d[1] = fabs(h * psi7_end - P->psi_end)
           / (c->atol + c->rtol * fmax(fabs(P->psi_end), h * size));
    d[2] = fabs(h * (s7 - s15)) / (c->atol + c->rtol * fabs(P->sigma_end));
    *err = PROFILE_MARGIN * fmax(d[0], fmax(d[1], d[2]));
    if (!isfinite(*err) || !isfinite(P->phi_end) || !isfinite(P->psi_end))
        return PANEL_FAULT;
    end = *s0;
    end.sigma = P->sigma_end;
    if (hp_ramp_eval_local(&c->ride->ramp, c->segment, s0->u + h, &pt) != 0)
        return PANEL_FAULT;
    local_eval(c, &pt, end.sigma, &P->L_end);
    return PANEL_OK;
}

/* Room for one more panel in a profile: 0, or -1. */
static int profile_grow(quad_profile *p)
{
    if (p->npanels < p->cap)
        return 0;
    if (p->cap >= PROFILE_MAX_PANELS)
        return -1;
    {
        int cap = p->cap > 0 ? 2 * p->cap : 32;
        profile_panel *more = realloc(p->panels, sizeof(profile_panel) * (size_t)cap);
        if (more == NULL)
            return -1;
        p->panels = more;
        p->cap = cap;
    }
    return 0;
}

/* The profile's panels of the context's segment from s to hi (the stepping of
 * ride_segment, on phi and psi).  Returns 0, or -1. */
static int profile_segment(quad_ctx *c, quad_profile *p, quad_state *s, double hi,
                           double *h_carry, long *nrejected)
{
    double h = fmin(hi - s->u, *h_carry), breaks[QUAD_MAX_BREAKS + 1];
    int next = 0;
    segment_breaks(c, s->u, hi, breaks);
    while (s->u < hi) {
        double err, wanted = h, stop = breaks[next];
        int last = 0;
        if (!(h > QUAD_MIN_PANEL * DBL_EPSILON * fmax(1.0, fabs(s->u))) || profile_grow(p) != 0)
            return -1;
        if (h >= 0.8 * (stop - s->u)) {
            h = stop - s->u;
            last = 1;
        } else if (h > 0.5 * (stop - s->u)) {
            h = 0.5 * (stop - s->u);
        }
        if (profile_panel_checked(c, s, h, &p->panels[p->npanels], &err) != PANEL_OK)
            return -1;
        if (!(err <= 1.0)) {
            (*nrejected)++;
            h *= fmax(QUAD_SHRINK, QUAD_SAFETY * pow(err, -1.0 / QUAD_ORDER));
            continue;
        }
        s->sigma = p->panels[p->npanels].sigma_end;
        s->u = last ? breaks[next++] : s->u + h;
        p->panels[p->npanels++].u_end = s->u;
        c->trusted = h;
        h *= fmin(QUAD_GROW, QUAD_SAFETY * pow(fmax(err, 1e-30), -1.0 / QUAD_ORDER));
        if (c->trusted < wanted)
            h = fmax(h, wanted);
        *h_carry = h;
    }
    return 0;
}

/* Builds the profile of a ride's template and law (its start speed is not used). */
static void profile_build(const hp_ride *ride, const hp_ride_options *opt,
                          const quad_rules *rules, quad_profile *p)
{
    quad_ctx c;
    quad_state s;
    double h_carry = HUGE_VAL;
    int nsegments = (ride->ramp.kind == HP_RAMP_FUNCTION ? 0 : ride->ramp.njunctions) + 1;
    int segment;
    p->state = -1;
    p->npanels = 0;
    p->nrejected = 0;
    p->charged = 0;
    if (nsegments > HP_RIDE_MAX_SEGMENTS || quad_start(ride, opt, rules, &c, &s) != 0)
        return;
    p->u_start = s.u;
    for (segment = 0; segment < nsegments; segment++) {
        double lo, hi;
        c.segment = segment;
        p->seg_first[segment] = p->npanels;
        hp_ramp_segment_bounds(&ride->ramp, segment, &lo, &hi);
        if (profile_segment(&c, p, &s, hi, &h_carry, &p->nrejected) != 0)
            return;
    }
    p->seg_first[nsegments] = p->npanels;
    p->nfev = c.nfev;
    p->state = 1;
}

/* The profile for ride r of a batch: found among the slots, else built in the next one. */
static quad_profile *profile_for(quad_profile *slots, int *next, const hp_ride_batch *batch,
                                 long r, const hp_ride *ride, const hp_ride_options *opt,
                                 const quad_rules *rules)
{
    int index = batch->template_index != NULL ? batch->template_index[r] : 0, k;
    int npump = batch->npump;
    const double *pump = npump > 0 ? batch->pump_par + r * npump : NULL;
    quad_profile *p;
    if (npump > PROFILE_MAX_PUMP)
        return NULL;
    for (k = 0; k < PROFILE_SLOTS; k++) {
        p = &slots[k];
        if (p->state != 0 && p->template_index == index && p->npump == npump
            && (npump == 0 || memcmp(p->pump, pump, sizeof(double) * (size_t)npump) == 0))
            return p->state == 1 ? p : NULL;
    }
    p = &slots[*next];
    *next = (*next + 1) % PROFILE_SLOTS;
    p->template_index = index;
    p->npump = npump;
    if (npump > 0)
        memcpy(p->pump, pump, sizeof(double) * (size_t)npump);
    profile_build(ride, opt, rules, p);
    return p->state == 1 ? p : NULL;
}

/* The Gauss rule's t and works on a profile panel ridden from s against the Kronrod
 * values in P (within the tolerance, as in panel_checked): PANEL_OK, or PANEL_FAULT. */
static int profile_gauss_check(const quad_ctx *c, const profile_panel *pp,
                               const quad_state *s, const quad_panel *P)
{
    const quad_rules *q = c->rules;
    double g[4] = {0.0, 0.0, 0.0, 0.0}, d[4], tol[4], wscale;
    int j, k;
    quad_local L;
    for (j = 0; j < QG; j++) {
        quad_rates R;
        double weight = pp->h * q->gauss.wt[j] * pp->L[q->gauss_node[j]].metric;
        double w = s->w * pp->phi7[j] + pp->psi7[j];
        L = pp->L[q->gauss_node[j]];
        if (!(w > 0.0) || rates_eval(c, &L, w, &R) != PANEL_OK)
            return PANEL_FAULT;
        g[0] += weight * R.dt;
        g[1] += weight * R.pump;
        g[2] += weight * R.friction;
        g[3] += weight * R.drag;
    }
    wscale = fmax(fabs(P->end.w), c->wscale);
    d[0] = s->t + g[0] - P->end.t;        tol[0] = fabs(P->end.t);
    d[1] = s->work + g[1] - P->end.work;  tol[1] = wscale;
    d[2] = s->wf + g[2] - P->end.wf;      tol[2] = wscale;
    d[3] = s->wd + g[3] - P->end.wd;      tol[3] = wscale;
    for (k = 0; k < 4; k++)
        if (!(fabs(d[k]) <= c->atol + c->rtol * tol[k]))
            return PANEL_FAULT;
    return PANEL_OK;
}

/* A profile panel ridden from s: w, lambda, t and the works on its nodes in *P, and
 * the rates at its end in *end.  PANEL_OK, or PANEL_FAULT where the ride must take its
 * own panels (w reaches 0, a rate fails, or the Gauss rule's t or works miss the
 * tolerance). */
static int profile_ride_panel(quad_ctx *c, const profile_panel *pp, const quad_state *s,
                              quad_panel *P, quad_rates *end)
{
    const quad_rules *q = c->rules;
    int j;
    quad_local L;
    P->start = *s;
    P->end = *s;
    P->n = QK;
    P->bary = q->kronrod.bary;
    P->rule = &q->kronrod;
    P->h = pp->h;
    P->status = PANEL_OK;
    P->end.u = pp->u_end;
    P->end.sigma = pp->sigma_end;
    P->end.w = s->w * pp->phi_end + pp->psi_end;
    for (j = 0; j < QK; j++) {
        quad_rates R;
        double weight = pp->h * q->kronrod.wt[j] * pp->L[j].metric;
        P->u[j] = pp->u0 + pp->h * q->kronrod.xi[j];
        P->w[j] = s->w * pp->phi[j] + pp->psi[j];
        L = pp->L[j];
        if (!(P->w[j] > 0.0) || rates_eval(c, &L, P->w[j], &R) != PANEL_OK)
            return PANEL_FAULT;
        P->lambda[j] = R.lambda;
        P->end.t += weight * R.dt;
        P->end.work += weight * R.pump;
        P->end.wf += weight * R.friction;
        P->end.wd += weight * R.drag;
        P->f[DENSE_W][j] = L.metric * (L.A * P->w[j] + L.B);
        P->f[DENSE_SIGMA][j] = L.metric;
        P->f[DENSE_T][j] = L.metric * R.dt;
        P->f[DENSE_WORK][j] = L.metric * R.pump;
        P->f[DENSE_WF][j] = L.metric * R.friction;
        P->f[DENSE_WD][j] = L.metric * R.drag;
    }
    if (profile_gauss_check(c, pp, s, P) != PANEL_OK)
        return PANEL_FAULT;
    L = pp->L_end;
    if (!(P->end.w > 0.0) || rates_eval(c, &L, P->end.w, end) != PANEL_OK)
        return PANEL_FAULT;
    return PANEL_OK;
}

/* Rides the context's segment from s, its start, to u = hi on the profile's panels (the
 * events as in ride_segment), and on its own from the first profile panel that does
 * not serve it. */
static int ride_segment_profiled(quad_ctx *c, quad_events *ev, quad_state *s,
                                 const quad_profile *p, double hi, hp_ride_result *res,
                                 quad_rates *end)
{
    int k, rc = segment_start(c, ev, s, end);
    if (rc != SEG_END)
        return rc;
    for (k = p->seg_first[c->segment]; k < p->seg_first[c->segment + 1]; k++) {
        const profile_panel *pp = &p->panels[k];
        quad_panel P;
        quad_rates at_end;
        if (pp->u0 != s->u || profile_ride_panel(c, pp, s, &P, &at_end) != PANEL_OK) {
            double h = pp->h;
            return ride_segment_on(c, ev, s, hi, &h, res, end);
        }
        *end = at_end;
        res->naccepted++;
        c->trusted = pp->h;
        rc = offer_points(c, ev, &P, end->lambda);
        if (rc != SEG_END)
            return rc;
        *s = P.end;
    }
    peak_close(ev);
    return SEG_END;
}

/* One ride by quadrature into res, on a profile's panels or (NULL) its own.  Returns 0,
 * or -1 if it must be ridden otherwise. */
static int quad_ride(const hp_ride *ride, const hp_ride_options *opt, const quad_rules *rules,
                     const quad_profile *profile, hp_ride_result *res)
{
    quad_ctx c;
    quad_events ev;
    quad_state s;
    quad_rates end;
    double h_carry = HUGE_VAL;
    int nsegments, segment, rc = SEG_END;
    memset(res, 0, offsetof(hp_ride_result, t_segment));
    res->left_segment = -1;
    nsegments = (ride->ramp.kind == HP_RAMP_FUNCTION ? 0 : ride->ramp.njunctions) + 1;
    if (nsegments > HP_RIDE_MAX_SEGMENTS || quad_start(ride, opt, rules, &c, &s) != 0)
        return -1;
    memset(&ev, 0, sizeof ev);
    ev.u_stall = NAN;
    ev.opt = opt;
    ev.res = res;
    for (segment = 0; segment < nsegments; segment++) {
        double lo, hi, y_minus[HP_RIDE_NSTATE], y_plus[HP_RIDE_NSTATE];
        c.segment = segment;
        res->nsegments = segment + 1;
        hp_ramp_segment_bounds(&ride->ramp, segment, &lo, &hi);
        rc = profile != NULL ? ride_segment_profiled(&c, &ev, &s, profile, hi, res, &end)
                             : ride_segment(&c, &ev, &s, hi, &h_carry, res, &end);
        if (rc != SEG_END)
            break;
        state_vector(&s, end.d, y_minus);
        if (segment == nsegments - 1) {
            res->status = HP_RIDE_LIP;
            res->segment = segment;
            res->t = s.t;
            memcpy(res->y, y_minus, sizeof y_minus);
            break;
        }
        if (hp_ride_junction(ride, segment, y_minus, y_plus) != 0)
            return -1;
        s.work = y_plus[3];
    }
    if (rc == SEG_FALLBACK || !(res->t <= opt->t_max))
        return -1;
    peak_close(&ev);
    if (opt->track_peak && ev.npeaks > 0)
        peak_refine(&c, &ev, res);
    res->nfev = c.nfev;
    res->nsteps = res->naccepted + res->nrejected;
    return 0;
}

/* One ride of a batch by quadrature: on its profile, else on its own panels.  Returns 1,
 * or 0 if hp_ride_run must ride it. */
static int quad_batch_ride(const hp_ride *ride, const hp_ride_options *opt,
                           const quad_rules *rules, quad_profile *profile, hp_ride_result *res)
{
    if (profile != NULL && quad_ride(ride, opt, rules, profile, res) == 0) {
        if (!profile->charged) {
            res->nfev += profile->nfev;
            res->nrejected += profile->nrejected;
            res->nsteps = res->naccepted + res->nrejected;
            profile->charged = 1;
        }
        return 1;
    }
    return quad_ride(ride, opt, rules, NULL, res) == 0;
}

int hp_quad_batch_run(const hp_ride_batch *batch, long first, long count,
                      const hp_ride_options *opt, double *summary)
{
    quad_rules rules;
    quad_profile *slots;
    long i;
    int next = 0, k;
    if (!hp_ride_batch_valid(batch, first, count, opt, summary))
        return HP_RIDE_BAD_INPUT;
    rules_init(&rules);
    slots = calloc(PROFILE_SLOTS, sizeof *slots);
    for (i = 0; i < count; i++) {
        double *row = summary + i * HP_SUMMARY_NCOLS;
        hp_ride ride;
        hp_ride_result res;
        quad_profile *profile = NULL;
        int by_quadrature;
        if (hp_ride_batch_ride(batch, first + i, &ride, row) != 0)
            continue;
        if (slots != NULL && hp_quad_qualifies(&ride))
            profile = profile_for(slots, &next, batch, first + i, &ride, opt, &rules);
        by_quadrature = quad_batch_ride(&ride, opt, &rules, profile, &res);
        if (!by_quadrature)
            hp_ride_run(&ride, opt, &res, NULL, NULL);
        hp_ride_summary_row(&ride, &res, row);
        row[HP_SUM_BY_QUADRATURE] = by_quadrature;
    }
    if (slots != NULL)
        for (k = 0; k < PROFILE_SLOTS; k++)
            free(slots[k].panels);
    free(slots);
    return 0;
}
