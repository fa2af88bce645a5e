/*
 * dop853.c -- Dormand-Prince 8(5,3) integrator with dense output and events.
 * See dop853.h for the interface and for how it mirrors
 * scipy.integrate.solve_ivp(method="DOP853").
 *
 * Coefficients: E. Hairer, S. P. Norsett, G. Wanner, "Solving Ordinary
 * Differential Equations I: Nonstiff Problems", 2nd ed., Sec. II.5 and the
 * authors' DOP853 code; the decimal values are those scipy uses
 * (scipy/integrate/_ivp/dop853_coefficients.py), so that the two agree.
 *
 * No globals, no static mutable data: the tables below are const.
 */
#include "dop853.h"

#include <float.h>
#include <math.h>
#include <stddef.h>
#include <string.h>

#define DP_NSTAGES 12       /* stages of the 8th-order step */
#define DP_NSTAGES_EXT 16   /* plus the FSAL stage and 3 dense-output stages */
#define DP_NDENSE 7         /* rows of the dense-output coefficient array F */

#define DP_SAFETY 0.9
#define DP_MIN_FACTOR 0.2
#define DP_MAX_FACTOR 10.0
#define DP_ERR_EXPONENT (-1.0 / 8.0) /* -1/(error estimator order 7 + 1) */
#define DP_DEFAULT_MAX_STEPS 1000000L
#define DP_BRENT_MAXITER 100

/* Nodes c_s of the 12 main stages (0..11) and of the 3 extra dense-output
 * stages (13..15); stage 12 is the FSAL evaluation at t + h. */
static const double DP_C[DP_NSTAGES_EXT] = {
    0.0,
    0.526001519587677318785587544488e-01,
    0.789002279381515978178381316732e-01,
    0.118350341907227396726757197510,
    0.281649658092772603273242802490,
    0.333333333333333333333333333333,
    0.25,
    0.307692307692307692307692307692,
    0.651282051282051282051282051282,
    0.6,
    0.857142857142857142857142857142,
    1.0,
    1.0,
    0.1,
    0.2,
    0.777777777777777777777777777778,
};

/* Runge-Kutta matrix: row s holds a_{s,j}, j < s (unlisted entries are 0).
 * Row 12 is the weight vector b of the 8th-order solution. */
static const double DP_A[DP_NSTAGES_EXT][DP_NSTAGES_EXT] = {
    /*  0 */ { 0.0 },
    /*  1 */ {
        [0] = 5.26001519587677318785587544488e-2,
    },
    /*  2 */ {
        [0] = 1.97250569845378994544595329183e-2,
        [1] = 5.91751709536136983633785987549e-2,
    },
    /*  3 */ {
        [0] = 2.95875854768068491816892993775e-2,
        [2] = 8.87627564304205475450678981324e-2,
    },
    /*  4 */ {
        [0] = 2.41365134159266685502369798665e-1,
        [2] = -8.84549479328286085344864962717e-1,
        [3] = 9.24834003261792003115737966543e-1,
    },
    /*  5 */ {
        [0] = 3.7037037037037037037037037037e-2,
        [3] = 1.70828608729473871279604482173e-1,
        [4] = 1.25467687566822425016691814123e-1,
    },
    /*  6 */ {
        [0] = 3.7109375e-2,
        [3] = 1.70252211019544039314978060272e-1,
        [4] = 6.02165389804559606850219397283e-2,
        [5] = -1.7578125e-2,
    },
    /*  7 */ {
        [0] = 3.70920001185047927108779319836e-2,
        [3] = 1.70383925712239993810214054705e-1,
        [4] = 1.07262030446373284651809199168e-1,
        [5] = -1.53194377486244017527936158236e-2,
        [6] = 8.27378916381402288758473766002e-3,
    },
    /*  8 */ {
        [0] = 6.24110958716075717114429577812e-1,
        [3] = -3.36089262944694129406857109825,
        [4] = -8.68219346841726006818189891453e-1,
        [5] = 2.75920996994467083049415600797e1,
        [6] = 2.01540675504778934086186788979e1,
        [7] = -4.34898841810699588477366255144e1,
    },
    /*  9 */ {
        [0] = 4.77662536438264365890433908527e-1,
        [3] = -2.48811461997166764192642586468,
        [4] = -5.90290826836842996371446475743e-1,
        [5] = 2.12300514481811942347288949897e1,
        [6] = 1.52792336328824235832596922938e1,
        [7] = -3.32882109689848629194453265587e1,
        [8] = -2.03312017085086261358222928593e-2,
    },
    /* 10 */ {
        [0] = -9.3714243008598732571704021658e-1,
        [3] = 5.18637242884406370830023853209,
        [4] = 1.09143734899672957818500254654,
        [5] = -8.14978701074692612513997267357,
        [6] = -1.85200656599969598641566180701e1,
        [7] = 2.27394870993505042818970056734e1,
        [8] = 2.49360555267965238987089396762,
        [9] = -3.0467644718982195003823669022,
    },
    /* 11 */ {
        [0] = 2.27331014751653820792359768449,
        [3] = -1.05344954667372501984066689879e1,
        [4] = -2.00087205822486249909675718444,
        [5] = -1.79589318631187989172765950534e1,
        [6] = 2.79488845294199600508499808837e1,
        [7] = -2.85899827713502369474065508674,
        [8] = -8.87285693353062954433549289258,
        [9] = 1.23605671757943030647266201528e1,
        [10] = 6.43392746015763530355970484046e-1,
    },
    /* 12 */ {
        [0] = 5.42937341165687622380535766363e-2,
        [5] = 4.45031289275240888144113950566,
        [6] = 1.89151789931450038304281599044,
        [7] = -5.8012039600105847814672114227,
        [8] = 3.1116436695781989440891606237e-1,
        [9] = -1.52160949662516078556178806805e-1,
        [10] = 2.01365400804030348374776537501e-1,
        [11] = 4.47106157277725905176885569043e-2,
    },
    /* 13 */ {
        [0] = 5.61675022830479523392909219681e-2,
        [6] = 2.53500210216624811088794765333e-1,
        [7] = -2.46239037470802489917441475441e-1,
        [8] = -1.24191423263816360469010140626e-1,
        [9] = 1.5329179827876569731206322685e-1,
        [10] = 8.20105229563468988491666602057e-3,
        [11] = 7.56789766054569976138603589584e-3,
        [12] = -8.298e-3,
    },
    /* 14 */ {
        [0] = 3.18346481635021405060768473261e-2,
        [5] = 2.83009096723667755288322961402e-2,
        [6] = 5.35419883074385676223797384372e-2,
        [7] = -5.49237485713909884646569340306e-2,
        [10] = -1.08347328697249322858509316994e-4,
        [11] = 3.82571090835658412954920192323e-4,
        [12] = -3.40465008687404560802977114492e-4,
        [13] = 1.41312443674632500278074618366e-1,
    },
    /* 15 */ {
        [0] = -4.28896301583791923408573538692e-1,
        [5] = -4.69762141536116384314449447206,
        [6] = 7.68342119606259904184240953878,
        [7] = 4.06898981839711007970213554331,
        [8] = 3.56727187455281109270669543021e-1,
        [12] = -1.39902416515901462129418009734e-3,
        [13] = 2.9475147891527723389556272149,
        [14] = -9.15095847217987001081870187138,
    },
};

/* 5th-order error weights (13 entries: stages 0..11 and the FSAL stage). */
static const double DP_E5[DP_NSTAGES + 1] = {
    [0] = 0.1312004499419488073250102996e-1,
    [1] = 0.0,
    [2] = 0.0,
    [3] = 0.0,
    [4] = 0.0,
    [5] = -0.1225156446376204440720569753e+1,
    [6] = -0.4957589496572501915214079952,
    [7] = 0.1664377182454986536961530415e+1,
    [8] = -0.3503288487499736816886487290,
    [9] = 0.3341791187130174790297318841,
    [10] = 0.8192320648511571246570742613e-1,
    [11] = -0.2235530786388629525884427845e-1,
    [12] = 0.0,
};

/* 3rd-order error weights: b minus a 3rd-order weight vector. */
static const double DP_E3[DP_NSTAGES + 1] = {
    [0] = 5.42937341165687622380535766363e-2 - 0.244094488188976377952755905512,
    [1] = 0.0,
    [2] = 0.0,
    [3] = 0.0,
    [4] = 0.0,
    [5] = 4.45031289275240888144113950566,
    [6] = 1.89151789931450038304281599044,
    [7] = -5.8012039600105847814672114227,
    [8] = 3.1116436695781989440891606237e-1 - 0.733846688281611857341361741547,
    [9] = -1.52160949662516078556178806805e-1,
    [10] = 2.01365400804030348374776537501e-1,
    [11] = 4.47106157277725905176885569043e-2 - 0.220588235294117647058823529412e-1,
    [12] = 0.0,
};

/* Rows 3..6 of the dense-output coefficients (rows 0..2 are built from
 * y_old, y_new, f_old, f_new). */
static const double DP_D[4][DP_NSTAGES_EXT] = {
    {
        [0] = -0.84289382761090128651353491142e+1,
        [5] = 0.56671495351937776962531783590,
        [6] = -0.30689499459498916912797304727e+1,
        [7] = 0.23846676565120698287728149680e+1,
        [8] = 0.21170345824450282767155149946e+1,
        [9] = -0.87139158377797299206789907490,
        [10] = 0.22404374302607882758541771650e+1,
        [11] = 0.63157877876946881815570249290,
        [12] = -0.88990336451333310820698117400e-1,
        [13] = 0.18148505520854727256656404962e+2,
        [14] = -0.91946323924783554000451984436e+1,
        [15] = -0.44360363875948939664310572000e+1,
    },
    {
        [0] = 0.10427508642579134603413151009e+2,
        [5] = 0.24228349177525818288430175319e+3,
        [6] = 0.16520045171727028198505394887e+3,
        [7] = -0.37454675472269020279518312152e+3,
        [8] = -0.22113666853125306036270938578e+2,
        [9] = 0.77334326684722638389603898808e+1,
        [10] = -0.30674084731089398182061213626e+2,
        [11] = -0.93321305264302278729567221706e+1,
        [12] = 0.15697238121770843886131091075e+2,
        [13] = -0.31139403219565177677282850411e+2,
        [14] = -0.93529243588444783865713862664e+1,
        [15] = 0.35816841486394083752465898540e+2,
    },
    {
        [0] = 0.19985053242002433820987653617e+2,
        [5] = -0.38703730874935176555105901742e+3,
        [6] = -0.18917813819516756882830838328e+3,
        [7] = 0.52780815920542364900561016686e+3,
        [8] = -0.11573902539959630126141871134e+2,
        [9] = 0.68812326946963000169666922661e+1,
        [10] = -0.10006050966910838403183860980e+1,
        [11] = 0.77771377980534432092869265740,
        [12] = -0.27782057523535084065932004339e+1,
        [13] = -0.60196695231264120758267380846e+2,
        [14] = 0.84320405506677161018159903784e+2,
        [15] = 0.11992291136182789328035130030e+2,
    },
    {
        [0] = -0.25693933462703749003312586129e+2,
        [5] = -0.15418974869023643374053993627e+3,
        [6] = -0.23152937917604549567536039109e+3,
        [7] = 0.35763911791061412378285349910e+3,
        [8] = 0.93405324183624310003907691704e+2,
        [9] = -0.37458323136451633156875139351e+2,
        [10] = 0.10409964950896230045147246184e+3,
        [11] = 0.29840293426660503123344363579e+2,
        [12] = -0.43533456590011143754432175058e+2,
        [13] = 0.96324553959188282948394950600e+2,
        [14] = -0.39177261675615439165231486172e+2,
        [15] = -0.14972683625798562581422125276e+3,
    },
};

/* ------------------------------------------------------------------------ */
/* Solver state: everything lives in one stack object of hp_dop853_ex.       */

typedef struct {
    hp_rhs_fn rhs;
    void *ctx;
    int n;
    double dir;        /* +1 forward, -1 backward */
    double t_bound;
    double rtol, atol;
    double max_step;   /* INFINITY when unlimited */
    long max_steps;

    double t, y[HP_ODE_MAX_DIM], f[HP_ODE_MAX_DIM];   /* last accepted point */
    double t_old, y_old[HP_ODE_MAX_DIM];             /* the one before it */
    double h_prev;     /* signed size of the last accepted step */
    double h_abs;      /* magnitude proposed for the next step */

    /* Stages of the last attempted step: 0..11 main stages, 12 = f(t+h, y_new),
     * 13..15 the extra dense-output stages. */
    double K[DP_NSTAGES_EXT][HP_ODE_MAX_DIM];

    hp_ode_result *res;
} dp_solver;

/* One rhs evaluation with the bookkeeping: nfev, rhs failure, non-finite. */
static int dp_eval(dp_solver *s, double t, const double *y, double *dydt)
{
    int i, code;
    code = s->rhs(s->ctx, t, y, dydt);
    s->res->nfev++;
    if (code != 0) {
        s->res->rhs_code = code;
        s->res->t_fail = t;
        return HP_ODE_RHS_FAILED;
    }
    for (i = 0; i < s->n; i++) {
        if (!isfinite(dydt[i])) {
            s->res->t_fail = t;
            return HP_ODE_NONFINITE;
        }
    }
    return 0;
}

static int dp_all_finite(const double *v, int n)
{
    int i;
    for (i = 0; i < n; i++)
        if (!isfinite(v[i]))
            return 0;
    return 1;
}

/* RMS norm as scipy's common.norm: ||x||_2 / sqrt(n). */
static double dp_rms(const double *x, int n)
{
    double acc = 0.0;
    int i;
    for (i = 0; i < n; i++)
        acc += x[i] * x[i];
    return sqrt(acc) / sqrt((double)n);
}

/* scipy common.select_initial_step with order = 7 (error estimator order).
 * s->t, s->y, s->f hold t0, y0, f(t0, y0); the interval is nonempty. */
static int dp_initial_step(dp_solver *s, double *h_out)
{
    const int n = s->n;
    double scale[HP_ODE_MAX_DIM], tmp[HP_ODE_MAX_DIM];
    double y1[HP_ODE_MAX_DIM], f1[HP_ODE_MAX_DIM];
    double interval = fabs(s->t_bound - s->t);
    double d0, d1, d2, h0, h1, h;
    int i, rc;

    for (i = 0; i < n; i++)
        scale[i] = s->atol + fabs(s->y[i]) * s->rtol;
    for (i = 0; i < n; i++)
        tmp[i] = s->y[i] / scale[i];
    d0 = dp_rms(tmp, n);
    for (i = 0; i < n; i++)
        tmp[i] = s->f[i] / scale[i];
    d1 = dp_rms(tmp, n);
    if (d0 < 1e-5 || d1 < 1e-5)
        h0 = 1e-6;
    else
        h0 = 0.01 * d0 / d1;
    if (interval < h0)
        h0 = interval;
    for (i = 0; i < n; i++)
        y1[i] = s->y[i] + h0 * s->dir * s->f[i];
    rc = dp_eval(s, s->t + h0 * s->dir, y1, f1);
    if (rc != 0)
        return rc;
    for (i = 0; i < n; i++)
        tmp[i] = (f1[i] - s->f[i]) / scale[i];
    d2 = dp_rms(tmp, n) / h0;

    if (d1 <= 1e-15 && d2 <= 1e-15) {
        h1 = h0 * 1e-3;
        if (h1 < 1e-6)
            h1 = 1e-6;
    } else {
        h1 = pow(0.01 / (d1 > d2 ? d1 : d2), 1.0 / 8.0);
    }
    h = 100.0 * h0;
    if (h1 < h) h = h1;
    if (interval < h) h = interval;
    if (s->max_step < h) h = s->max_step;
    *h_out = h;
    return 0;
}

/* One Runge-Kutta step of signed size h from (s->t, s->y) with K[0] = s->f:
 * fills K[1..12] and y_new (scipy rk_step). */
static int dp_rk_step(dp_solver *s, double h, double *y_new)
{
    const int n = s->n;
    double ytmp[HP_ODE_MAX_DIM];
    int st, j, i, rc;

    memcpy(s->K[0], s->f, (size_t)n * sizeof(double));
    for (st = 1; st < DP_NSTAGES; st++) {
        for (i = 0; i < n; i++) {
            double acc = 0.0;
            for (j = 0; j < st; j++)
                acc += s->K[j][i] * DP_A[st][j];
            ytmp[i] = s->y[i] + acc * h;
        }
        rc = dp_eval(s, s->t + DP_C[st] * h, ytmp, s->K[st]);
        if (rc != 0)
            return rc;
    }
    for (i = 0; i < n; i++) {
        double acc = 0.0;
        for (j = 0; j < DP_NSTAGES; j++)
            acc += s->K[j][i] * DP_A[DP_NSTAGES][j];
        y_new[i] = s->y[i] + h * acc;
    }
    if (!dp_all_finite(y_new, n)) {
        s->res->t_fail = s->t + h;
        return HP_ODE_NONFINITE;
    }
    return dp_eval(s, s->t + h, y_new, s->K[DP_NSTAGES]);
}

/* scipy DOP853._estimate_error_norm. */
static double dp_error_norm(const dp_solver *s, double h, const double *y_new)
{
    const int n = s->n;
    double n5 = 0.0, n3 = 0.0;
    int i, j;

    for (i = 0; i < n; i++) {
        double e5 = 0.0, e3 = 0.0, ay = fabs(s->y[i]), ayn = fabs(y_new[i]);
        double scale = s->atol + (ay > ayn ? ay : ayn) * s->rtol;
        for (j = 0; j <= DP_NSTAGES; j++) {
            e5 += s->K[j][i] * DP_E5[j];
            e3 += s->K[j][i] * DP_E3[j];
        }
        e5 /= scale;
        e3 /= scale;
        n5 += e5 * e5;
        n3 += e3 * e3;
    }
    /* scipy squares np.linalg.norm (a square root): keep the same rounding. */
    n5 = sqrt(n5);
    n5 = n5 * n5;
    n3 = sqrt(n3);
    n3 = n3 * n3;
    if (n5 == 0.0 && n3 == 0.0)
        return 0.0;
    return fabs(h) * n5 / sqrt((n5 + 0.01 * n3) * (double)n);
}

/* One accepted step with step-size control (scipy RungeKutta._step_impl).
 * Returns 0 or a negative status; on failure the accepted state is intact. */
static int dp_step(dp_solver *s)
{
    const int n = s->n;
    hp_ode_result *res = s->res;
    double y_new[HP_ODE_MAX_DIM];
    double min_step = 10.0 * fabs(nextafter(s->t, s->dir * (double)INFINITY) - s->t);
    double h_abs = s->h_abs, h = 0.0, t_new = s->t;
    int rejected = 0, rc;

    if (h_abs > s->max_step)
        h_abs = s->max_step;
    else if (h_abs < min_step)
        h_abs = min_step;

    for (;;) {
        double err, factor;
        if (h_abs < min_step)
            return HP_ODE_STEP_TOO_SMALL;
        if (res->nsteps >= s->max_steps)
            return HP_ODE_MAX_STEPS;

        h = h_abs * s->dir;
        t_new = s->t + h;
        if (s->dir * (t_new - s->t_bound) > 0)
            t_new = s->t_bound;
        h = t_new - s->t;
        h_abs = fabs(h);

        res->nsteps++;
        rc = dp_rk_step(s, h, y_new);
        if (rc != 0) {
            res->nrejected++;   /* an aborted attempt counts as rejected */
            return rc;
        }
        err = dp_error_norm(s, h, y_new);
        if (err < 1.0) {
            if (err == 0.0)
                factor = DP_MAX_FACTOR;
            else {
                factor = DP_SAFETY * pow(err, DP_ERR_EXPONENT);
                if (factor > DP_MAX_FACTOR)
                    factor = DP_MAX_FACTOR;
            }
            if (rejected && factor > 1.0)
                factor = 1.0;
            h_abs *= factor;
            break;
        }
        /* Also taken for a NaN error norm, as in scipy (max(0.2, nan) = 0.2). */
        factor = DP_SAFETY * pow(err, DP_ERR_EXPONENT);
        if (!(factor > DP_MIN_FACTOR))
            factor = DP_MIN_FACTOR;
        h_abs *= factor;
        rejected = 1;
        res->nrejected++;
    }

    res->naccepted++;
    s->h_prev = h;
    s->t_old = s->t;
    memcpy(s->y_old, s->y, (size_t)n * sizeof(double));
    s->t = t_new;
    memcpy(s->y, y_new, (size_t)n * sizeof(double));
    memcpy(s->f, s->K[DP_NSTAGES], (size_t)n * sizeof(double));
    s->h_abs = h_abs;
    return 0;
}

/* Dense output of the last accepted step (scipy DOP853._dense_output_impl):
 * 3 extra stages, then the 7 rows of F. */
static int dp_build_dense(dp_solver *s, hp_dop853_dense *d)
{
    const int n = s->n;
    const double h = s->h_prev;
    double ytmp[HP_ODE_MAX_DIM];
    int st, j, i, k, rc;

    for (st = DP_NSTAGES + 1; st < DP_NSTAGES_EXT; st++) {
        for (i = 0; i < n; i++) {
            double acc = 0.0;
            for (j = 0; j < st; j++)
                acc += s->K[j][i] * DP_A[st][j];
            ytmp[i] = s->y_old[i] + acc * h;
        }
        rc = dp_eval(s, s->t_old + DP_C[st] * h, ytmp, s->K[st]);
        if (rc != 0)
            return rc;
    }
    d->n = n;
    d->t_old = s->t_old;
    d->t = s->t;
    d->h = s->t - s->t_old;
    for (i = 0; i < n; i++) {
        const double f_old = s->K[0][i];
        const double dy = s->y[i] - s->y_old[i];
        d->y_old[i] = s->y_old[i];
        d->F[0][i] = dy;
        d->F[1][i] = h * f_old - dy;
        d->F[2][i] = 2.0 * dy - h * (s->f[i] + f_old);
        for (k = 0; k < 4; k++) {
            double acc = 0.0;
            for (j = 0; j < DP_NSTAGES_EXT; j++)
                acc += s->K[j][i] * DP_D[k][j];
            d->F[3 + k][i] = h * acc;
        }
    }
    for (i = n; i < HP_ODE_MAX_DIM; i++) {
        d->y_old[i] = 0.0;
        for (k = 0; k < DP_NDENSE; k++)
            d->F[k][i] = 0.0;
    }
    return 0;
}

/* The last step's dense output in d, built once per step (*built says whether it is). */
static int dp_ensure_dense(dp_solver *s, hp_dop853_dense *d, int *built)
{
    int rc;
    if (*built)
        return 0;
    rc = dp_build_dense(s, d);
    if (rc == 0)
        *built = 1;
    return rc;
}

void hp_dop853_dense_eval(const hp_dop853_dense *d, double s, double *y)
{
    /* scipy Dop853DenseOutput._call_impl: alternate factors x and 1 - x. */
    const double x = (s - d->t_old) / d->h;
    int i, k;
    for (i = 0; i < d->n; i++) {
        double acc = 0.0;
        for (k = DP_NDENSE - 1; k >= 0; k--) {
            acc += d->F[k][i];
            if ((DP_NDENSE - 1 - k) % 2 == 0)
                acc *= x;
            else
                acc *= 1.0 - x;
        }
        y[i] = acc + d->y_old[i];
    }
}

/* ------------------------------------------------------------------------ */
/* Event location.                                                           */

typedef struct {
    const hp_event *ev;
    void *ctx;
    const hp_dop853_dense *d;
    double y[HP_ODE_MAX_DIM];
} dp_root_fn;

static double dp_root_fn_eval(void *arg, double s)
{
    dp_root_fn *r = (dp_root_fn *)arg;
    hp_dop853_dense_eval(r->d, s, r->y);
    return r->ev->fn(r->ctx, s, r->y);
}

/*
 * Brent's method for g(s) = 0 between a and b (either order), with the
 * iteration of scipy.optimize.brentq (C. Harris's variant: inverse quadratic
 * extrapolation / secant with a bisection fallback), so that roots agree with
 * scipy's.  Tolerance |step| < (xtol + rtol*|s|)/2 per side, as there.
 * Without a sign change of g between a and b, returns b (see dop853.h).
 */
double hp_ode_brent(hp_scalar_fn g, void *arg, double a, double b, double xtol, double rtol)
{
    double x_prev = a, x_cur = b, x_blk = 0.0;
    double g_prev, g_cur, g_blk = 0.0;
    double s_prev = 0.0, s_cur = 0.0;
    double lo = a < b ? a : b, hi = a < b ? b : a;
    int it;

    g_prev = g(arg, x_prev);
    g_cur = g(arg, x_cur);
    if (g_prev * g_cur > 0.0)
        return b;
    if (g_prev == 0.0)
        return a;
    if (g_cur == 0.0)
        return b;

    for (it = 0; it < DP_BRENT_MAXITER; it++) {
        double tol, half;
        if (g_prev * g_cur < 0.0) {
            /* x_prev becomes the contrapoint that keeps the root bracketed. */
            x_blk = x_prev;
            g_blk = g_prev;
            s_prev = s_cur = x_cur - x_prev;
        }
        if (fabs(g_blk) < fabs(g_cur)) {
            /* Keep the best estimate in x_cur. */
            x_prev = x_cur;
            x_cur = x_blk;
            x_blk = x_prev;
            g_prev = g_cur;
            g_cur = g_blk;
            g_blk = g_prev;
        }
        tol = (xtol + rtol * fabs(x_cur)) / 2.0;
        half = (x_blk - x_cur) / 2.0;
        if (g_cur == 0.0 || fabs(half) < tol)
            break;

        if (fabs(s_prev) > tol && fabs(g_cur) < fabs(g_prev)) {
            double trial, limit;
            if (x_prev == x_blk) {
                /* secant */
                trial = -g_cur * (x_cur - x_prev) / (g_cur - g_prev);
            } else {
                /* inverse quadratic through the three points */
                double d_prev = (g_prev - g_cur) / (x_prev - x_cur);
                double d_blk = (g_blk - g_cur) / (x_blk - x_cur);
                trial = -g_cur * (g_blk * d_blk - g_prev * d_prev)
                        / (d_blk * d_prev * (g_blk - g_prev));
            }
            limit = 3.0 * fabs(half) - tol;
            if (fabs(s_prev) < limit)
                limit = fabs(s_prev);
            if (2.0 * fabs(trial) < limit) {
                s_prev = s_cur;
                s_cur = trial;
            } else {
                s_prev = s_cur = half;
            }
        } else {
            s_prev = s_cur = half;
        }

        x_prev = x_cur;
        g_prev = g_cur;
        if (fabs(s_cur) > tol)
            x_cur += s_cur;
        else
            x_cur += half > 0.0 ? tol : -tol;
        g_cur = g(arg, x_cur);
    }
    /* Only a misbehaving (NaN) event function could leave the bracket. */
    if (!(x_cur >= lo))
        x_cur = lo;
    if (x_cur > hi)
        x_cur = hi;
    return x_cur;
}

/* scipy ivp.find_active_events for one event. */
static int dp_event_active(double g, double g_new, int direction)
{
    int up = (g <= 0.0) && (g_new >= 0.0);
    int down = (g >= 0.0) && (g_new <= 0.0);
    if (direction > 0)
        return up;
    if (direction < 0)
        return down;
    return up || down;
}

int hp_ode_inside_wanted(const hp_event *ev, double g_old, double g_new)
{
    return ev->inside > 0 && isfinite(g_old) && isfinite(g_new)
           && (ev->inside_below <= 0.0 || fmin(g_old, g_new) < ev->inside_below);
}

int hp_ode_inside_bracket(const hp_event *ev, double t_old, double t, double g_old,
                          double g_new, hp_scalar_fn g, void *arg, double *lo, double *hi)
{
    double a = t_old, g_a = g_old;
    double span = fabs(t - t_old);
    int j, m = ev->inside;
    if (ev->inside_dt > 0.0 && span > (m + 1) * ev->inside_dt)
        m = span >= HP_ODE_MAX_INSIDE * ev->inside_dt ? HP_ODE_MAX_INSIDE
                                                      : (int)ceil(span / ev->inside_dt) - 1;
    for (j = 1; j <= m + 1; j++) {
        double b = j <= m ? t_old + (t - t_old) * j / (m + 1) : t;
        double g_b = j <= m ? g(arg, b) : g_new;
        if (dp_event_active(g_a, g_b, ev->direction)) {
            *lo = a;
            *hi = b;
            return 1;
        }
        a = b;
        g_a = g_b;
    }
    return 0;
}

/* ------------------------------------------------------------------------ */
/* Output buffers.                                                           */

static void dp_record_point(hp_ode_record *rec, int n, double t, const double *y)
{
    if (rec == NULL)
        return;
    rec->total++;
    if (rec->count < rec->capacity) {
        rec->t[rec->count] = t;
        if (rec->y != NULL)
            memcpy(rec->y + rec->count * n, y, (size_t)n * sizeof(double));
        rec->count++;
    } else {
        rec->overflow = 1;
    }
}

static void dp_log_event(hp_ode_event_log *log, int n, int index, double t, const double *y)
{
    if (log == NULL)
        return;
    log->total++;
    if (log->count < log->capacity) {
        log->index[log->count] = index;
        log->t[log->count] = t;
        if (log->y != NULL)
            memcpy(log->y + log->count * n, y, (size_t)n * sizeof(double));
        log->count++;
    } else {
        log->overflow = 1;
    }
}

/* Fills the samples not yet filled whose time is not past t_upto (in the
 * direction of integration) from the dense output d. */
static void dp_fill_samples(hp_ode_samples *smp, int n, double dir, double t_upto,
                            const hp_dop853_dense *d)
{
    while (smp->filled < smp->count && dir * (smp->t[smp->filled] - t_upto) <= 0.0) {
        hp_dop853_dense_eval(d, smp->t[smp->filled], smp->y + smp->filled * n);
        smp->filled++;
    }
}

static int dp_samples_due(const hp_ode_samples *smp, double dir, double t_upto)
{
    return smp != NULL && smp->filled < smp->count
           && dir * (smp->t[smp->filled] - t_upto) <= 0.0;
}

/* ------------------------------------------------------------------------ */
/* Input validation.                                                         */

static int dp_check_inputs(hp_rhs_fn rhs, int n, double t0, const double *y0, double t_end,
                           const hp_ode_options *opt, const hp_event *events, int nevents,
                           const hp_ode_record *record, const hp_ode_extras *extras)
{
    int i;
    if (rhs == NULL || n < 1 || n > HP_ODE_MAX_DIM || y0 == NULL)
        return 0;
    if (!isfinite(t0) || !isfinite(t_end) || !dp_all_finite(y0, n))
        return 0;
    if (nevents < 0 || nevents > HP_ODE_MAX_EVENTS || (nevents > 0 && events == NULL))
        return 0;
    for (i = 0; i < nevents; i++)
        if (events[i].fn == NULL || events[i].terminal < 0 || events[i].inside < 0
            || !(events[i].inside_dt >= 0.0))
            return 0;
    if (opt != NULL) {
        if (!isfinite(opt->rtol) || opt->rtol < 0.0)
            return 0;
        if (!isfinite(opt->atol) || opt->atol < 0.0)
            return 0;
        if (!(opt->first_step >= 0.0) || opt->first_step > fabs(t_end - t0))
            return 0;
        if (!(opt->max_step >= 0.0))
            return 0;
        if (opt->max_steps < 0)
            return 0;
    }
    if (record != NULL && (record->capacity < 0 || (record->capacity > 0 && record->t == NULL)))
        return 0;
    if (extras != NULL && extras->event_log != NULL) {
        const hp_ode_event_log *log = extras->event_log;
        if (log->capacity < 0 || (log->capacity > 0 && (log->t == NULL || log->index == NULL)))
            return 0;
    }
    if (extras != NULL && extras->samples != NULL) {
        const hp_ode_samples *smp = extras->samples;
        double dir = t_end >= t0 ? 1.0 : -1.0;
        long k;
        if (smp->count < 0 || (smp->count > 0 && (smp->t == NULL || smp->y == NULL)))
            return 0;
        for (k = 0; k < smp->count; k++) {
            double ts = smp->t[k];
            if (!isfinite(ts) || dir * (ts - t0) < 0.0 || dir * (ts - t_end) > 0.0)
                return 0;
            if (k > 0 && !(dir * (ts - smp->t[k - 1]) > 0.0))
                return 0;
        }
    }
    return 1;
}

/* ------------------------------------------------------------------------ */
/* Driver (scipy solve_ivp's main loop).                                     */

/* What hp_ode_step.solver points to. */
typedef struct {
    dp_solver *s;
    hp_dop853_dense *dense;
    int *dense_ok;
} dp_step_view;

int hp_dop853_step_dense(const hp_ode_step *step, hp_dop853_dense *out)
{
    dp_step_view *v;
    if (step == NULL || step->solver == NULL || out == NULL)
        return -1;
    v = (dp_step_view *)step->solver;
    if (!*v->dense_ok) {
        int saved_code = v->s->res->rhs_code;
        double saved_fail = v->s->res->t_fail;
        int rc = dp_build_dense(v->s, v->dense);
        v->s->res->rhs_code = saved_code;
        v->s->res->t_fail = saved_fail;
        if (rc != 0) {
            out->n = 0;
            return rc;
        }
        *v->dense_ok = 1;
    }
    *out = *v->dense;
    return 0;
}

int hp_dop853_ex(hp_rhs_fn rhs, void *ctx, int n, double t0, const double *y0, double t_end,
                 const hp_ode_options *opt, const hp_event *events, int nevents,
                 hp_ode_result *res, hp_ode_record *record, const hp_ode_extras *extras)
{
    dp_solver s;
    hp_dop853_dense dense;
    int dense_ok = 0;                 /* dense holds the last step's interpolant */
    double g[HP_ODE_MAX_EVENTS], g_new[HP_ODE_MAX_EVENTS];
    long ev_count[HP_ODE_MAX_EVENTS];
    hp_ode_event_log *log = extras != NULL ? extras->event_log : NULL;
    hp_ode_samples *smp = extras != NULL ? extras->samples : NULL;
    hp_dop853_dense *last_dense = extras != NULL ? extras->last_dense : NULL;
    hp_step_fn on_step = extras != NULL ? extras->on_step : NULL;
    int status = HP_ODE_SUCCESS, i, rc;
    double t_out;
    double y_out[HP_ODE_MAX_DIM];

    if (res == NULL)
        return HP_ODE_BAD_INPUT;
    memset(res, 0, sizeof *res);
    res->event_index = -1;
    res->t = t0;
    res->t_fail = t0;
    if (y0 != NULL && n >= 1 && n <= HP_ODE_MAX_DIM)
        memcpy(res->y, y0, (size_t)n * sizeof(double));
    if (last_dense != NULL)
        last_dense->n = 0;
    if (!dp_check_inputs(rhs, n, t0, y0, t_end, opt, events, nevents, record, extras)) {
        res->status = HP_ODE_BAD_INPUT;
        return HP_ODE_BAD_INPUT;
    }
    if (record != NULL) {
        record->count = 0;
        record->overflow = 0;
        record->total = 0;
    }
    if (log != NULL) {
        log->count = 0;
        log->overflow = 0;
        log->total = 0;
    }
    if (smp != NULL)
        smp->filled = 0;

    memset(&s, 0, sizeof s);
    s.rhs = rhs;
    s.ctx = ctx;
    s.n = n;
    s.dir = t_end >= t0 ? 1.0 : -1.0;
    s.t_bound = t_end;
    s.rtol = opt != NULL ? opt->rtol : 1e-3;
    s.atol = opt != NULL ? opt->atol : 1e-6;
    if (s.rtol < 100.0 * DBL_EPSILON)
        s.rtol = 100.0 * DBL_EPSILON;
    s.max_step = (opt != NULL && opt->max_step > 0.0) ? opt->max_step : (double)INFINITY;
    s.max_steps = (opt != NULL && opt->max_steps > 0) ? opt->max_steps : DP_DEFAULT_MAX_STEPS;
    s.res = res;
    s.t = t0;
    memcpy(s.y, y0, (size_t)n * sizeof(double));
    t_out = t0;
    memcpy(y_out, y0, (size_t)n * sizeof(double));

    rc = dp_eval(&s, t0, s.y, s.f);
    if (rc != 0) {
        status = rc;
        goto done;
    }
    dp_record_point(record, n, t0, y0);
    for (i = 0; i < nevents; i++) {
        g[i] = events[i].fn(ctx, t0, y0);
        ev_count[i] = 0;
    }

    if (t0 == t_end) {
        /* scipy: a zero-length "step"; events exactly 0 at t0 occur at t0. */
        for (i = 0; i < nevents; i++) {
            if (!dp_event_active(g[i], g[i], events[i].direction))
                continue;
            ev_count[i]++;
            dp_log_event(log, n, i, t0, y0);
            res->nevents++;
            if (events[i].terminal > 0 && ev_count[i] >= events[i].terminal) {
                status = HP_ODE_TERMINATED;
                res->event_index = i;
                break;
            }
        }
        if (smp != NULL) {
            for (; smp->filled < smp->count; smp->filled++)
                memcpy(smp->y + smp->filled * n, y0, (size_t)n * sizeof(double));
        }
        goto done;
    }

    if (opt != NULL && opt->first_step > 0.0) {
        s.h_abs = opt->first_step;
    } else {
        rc = dp_initial_step(&s, &s.h_abs);
        if (rc != 0) {
            status = rc;
            goto done;
        }
    }

    for (;;) {
        int terminate = 0;
        rc = dp_step(&s);
        if (rc != 0) {
            status = rc;
            t_out = s.t;
            memcpy(y_out, s.y, (size_t)n * sizeof(double));
            break;
        }
        dense_ok = 0;
        t_out = s.t;
        memcpy(y_out, s.y, (size_t)n * sizeof(double));

        if (nevents > 0) {
            int active[HP_ODE_MAX_EVENTS];
            double roots[HP_ODE_MAX_EVENTS], lo[HP_ODE_MAX_EVENTS], hi[HP_ODE_MAX_EVENTS];
            int nact = 0, nkeep, k;
            rc = 0;
            for (i = 0; i < nevents && rc == 0; i++) {
                g_new[i] = events[i].fn(ctx, s.t, s.y);
                lo[i] = s.t_old;
                hi[i] = s.t;
                if (dp_event_active(g[i], g_new[i], events[i].direction)) {
                    active[nact++] = i;
                } else if (hp_ode_inside_wanted(&events[i], g[i], g_new[i])) {
                    /* A zero pair inside the step: look at interior points. */
                    dp_root_fn rf;
                    rc = dp_ensure_dense(&s, &dense, &dense_ok);
                    if (rc != 0)
                        break;
                    rf.ev = &events[i];
                    rf.ctx = ctx;
                    rf.d = &dense;
                    if (hp_ode_inside_bracket(&events[i], s.t_old, s.t, g[i], g_new[i],
                                              dp_root_fn_eval, &rf, &lo[i], &hi[i]))
                        active[nact++] = i;
                }
            }
            if (rc != 0) {
                status = rc;
                break;
            }
            if (nact > 0) {
                dp_root_fn rf;
                rc = dp_ensure_dense(&s, &dense, &dense_ok);
                if (rc != 0) {
                    status = rc;
                    break;
                }
                rf.ctx = ctx;
                rf.d = &dense;
                for (k = 0; k < nact; k++) {
                    ev_count[active[k]]++;
                    rf.ev = &events[active[k]];
                    roots[k] = hp_ode_brent(dp_root_fn_eval, &rf, lo[active[k]], hi[active[k]],
                                            4.0 * DBL_EPSILON, 4.0 * DBL_EPSILON);
                }
                /* Chronological order along the integration; a stable
                 * insertion sort keeps ties in index order (like numpy's
                 * argsort on such short arrays). */
                for (k = 1; k < nact; k++) {
                    int ai = active[k], m = k;
                    double ri = roots[k];
                    while (m > 0 && s.dir * (roots[m - 1] - ri) > 0.0) {
                        active[m] = active[m - 1];
                        roots[m] = roots[m - 1];
                        m--;
                    }
                    active[m] = ai;
                    roots[m] = ri;
                }
                nkeep = nact;
                for (k = 0; k < nact; k++) {
                    const hp_event *ev = &events[active[k]];
                    if (ev->terminal > 0 && ev_count[active[k]] >= ev->terminal) {
                        nkeep = k + 1;
                        terminate = 1;
                        break;
                    }
                }
                for (k = 0; k < nkeep; k++) {
                    double ye[HP_ODE_MAX_DIM];
                    hp_dop853_dense_eval(&dense, roots[k], ye);
                    dp_log_event(log, n, active[k], roots[k], ye);
                    res->nevents++;
                }
                if (terminate) {
                    status = HP_ODE_TERMINATED;
                    res->event_index = active[nkeep - 1];
                    t_out = roots[nkeep - 1];
                    hp_dop853_dense_eval(&dense, t_out, y_out);
                }
            }
            for (i = 0; i < nevents; i++)
                g[i] = g_new[i];
        }

        if (dp_samples_due(smp, s.dir, t_out)) {
            rc = dp_ensure_dense(&s, &dense, &dense_ok);
            if (rc != 0) {
                status = rc;
                break;
            }
            dp_fill_samples(smp, n, s.dir, t_out, &dense);
        }

        dp_record_point(record, n, t_out, y_out);
        if (on_step != NULL) {
            hp_ode_step step;
            dp_step_view view;
            view.s = &s;
            view.dense = &dense;
            view.dense_ok = &dense_ok;
            step.t_old = s.t_old;
            step.t = s.t;
            step.t_end = t_out;
            step.y_old = s.y_old;
            step.y = s.y;
            step.y_end = y_out;
            step.last = terminate || s.dir * (s.t - s.t_bound) >= 0.0;
            step.solver = &view;
            on_step(ctx, &step);
        }
        if (terminate)
            break;
        if (s.dir * (s.t - s.t_bound) >= 0.0)
            break;
    }

    if (status < 0) {
        /* Report the last accepted (finite) point. */
        t_out = s.t;
        memcpy(y_out, s.y, (size_t)n * sizeof(double));
    } else if (last_dense != NULL && res->naccepted > 0) {
        if (dense_ok) {
            *last_dense = dense;
        } else {
            int saved_code = res->rhs_code;
            double saved_fail = res->t_fail;
            if (dp_build_dense(&s, last_dense) != 0)
                last_dense->n = 0;
            res->rhs_code = saved_code;
            res->t_fail = saved_fail;
        }
    }

done:
    res->status = status;
    res->t = t_out;
    memcpy(res->y, y_out, (size_t)n * sizeof(double));
    if (status != HP_ODE_RHS_FAILED && status != HP_ODE_NONFINITE)
        res->t_fail = t_out;
    return status;
}

int hp_dop853(hp_rhs_fn rhs, void *ctx, int n, double t0, const double *y0, double t_end,
              const hp_ode_options *opt, const hp_event *events, int nevents,
              hp_ode_result *res, hp_ode_record *record)
{
    return hp_dop853_ex(rhs, ctx, n, t0, y0, t_end, opt, events, nevents, res, record, NULL);
}

const char *hp_ode_status_message(int status)
{
    switch (status) {
    case HP_ODE_SUCCESS:
        return "the integrator reached the end of the interval";
    case HP_ODE_TERMINATED:
        return "a terminal event occurred";
    case HP_ODE_BAD_INPUT:
        return "invalid input to the integrator";
    case HP_ODE_STEP_TOO_SMALL:
        return "required step size is less than the spacing between numbers";
    case HP_ODE_MAX_STEPS:
        return "the maximum number of steps was reached before the end of the interval";
    case HP_ODE_RHS_FAILED:
        return "the right-hand side reported a failure";
    case HP_ODE_NONFINITE:
        return "a non-finite value (NaN or Inf) appeared in the state or its derivative";
    default:
        return "unknown status";
    }
}
