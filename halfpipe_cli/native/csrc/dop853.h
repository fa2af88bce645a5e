/*
 * dop853.h -- Dormand-Prince 8(5,3) explicit Runge-Kutta integrator with
 * 7th-order dense output and event location.
 *
 * C99.  No globals and no static mutable state: every call works only on its
 * arguments and its own stack, so the integrator is re-entrant (an rhs may
 * itself call hp_dop853) and thread-safe (concurrent calls on distinct
 * argument objects need no locking).
 *
 * The algorithm follows scipy.integrate.solve_ivp(method="DOP853") step for
 * step, so that step sequences, counters and results agree with scipy (up to
 * roundoff: numpy's BLAS sums the stages in another order, and the
 * cancellation in the error estimate -- worst in the tiny first step -- makes
 * step sizes differ by up to ~1e-7 relative; a single accept/reject decision
 * can then flip in a roundoff-dominated case, e.g. rtol = 1e-12):
 *   - the same Butcher tableau, 5th/3rd-order blended error estimate and RMS
 *     error norm (scipy DOP853._estimate_error_norm);
 *   - the same step-size control: SAFETY = 0.9, MIN_FACTOR = 0.2,
 *     MAX_FACTOR = 10, error exponent -1/8, no growth right after a rejection,
 *     step clipped to max_step and to t_end, minimum step
 *     10*|nextafter(t, direction*inf) - t|;
 *   - the same automatic initial step (scipy common.select_initial_step);
 *   - the same dense output (scipy Dop853DenseOutput: 3 extra stages, 7
 *     coefficient rows), evaluated with the same Horner-like scheme;
 *   - the same event handling (scipy ivp.find_active_events, handle_events,
 *     solve_event_equation), the root being found by Brent's method with the
 *     algorithm and tolerances of scipy.optimize.brentq(xtol=4*DBL_EPSILON,
 *     rtol=4*DBL_EPSILON, maxiter=100; if that does not converge, the last
 *     iterate is used where scipy would raise).
 * nfev counts right-hand-side evaluations exactly as scipy's nfev does: one
 * at t0, one for the automatic initial step, 12 per attempted step and 3 each
 * time a step's dense output is built (only for a step with an event or with
 * requested samples, as solve_ivp does).
 *
 * Deliberate differences from scipy (all documented where they apply):
 *   - a NaN or Inf in a derivative or in a new state stops the integration at
 *     once with HP_ODE_NONFINITE (scipy instead keeps shrinking the step until
 *     "step size too small");
 *   - a step budget (hp_ode_options.max_steps);
 *   - scipy raises ValueError if brentq sees no sign change of g through the
 *     dense output although the step-end values changed sign (possible by
 *     rounding, as the dense output at the step end is y_old + (y - y_old)
 *     rather than y); here the step end is then taken as the root.
 *
 * Integration backwards in time (t_end < t0) is supported exactly as scipy
 * does it (all step sizes are then negative; "direction" of events still
 * refers to the sign change of the event function along the integration, as
 * in scipy: +1 means the function goes from negative to positive as the
 * solver advances, whichever way time runs).
 *
 * The region between the cffi-cdef markers below uses only declarations that
 * cffi's cdef() parser accepts, so bindings may paste it verbatim.
 */
#ifndef HALFPIPE_DOP853_H
#define HALFPIPE_DOP853_H

#ifdef __cplusplus
extern "C" {
#endif

/* BEGIN CDEF */

/* Largest state dimension n accepted. */
#define HP_ODE_MAX_DIM 16
/* Largest number of event functions accepted in one call. */
#define HP_ODE_MAX_EVENTS 32

/* Status codes: the return value of hp_dop853 and hp_ode_result.status. */
#define HP_ODE_SUCCESS          0   /* reached t_end */
#define HP_ODE_TERMINATED       1   /* a terminal event occurred */
#define HP_ODE_BAD_INPUT       -1   /* invalid arguments; nothing integrated */
#define HP_ODE_STEP_TOO_SMALL  -2   /* step below 10*|nextafter(t)-t| (scipy) */
#define HP_ODE_MAX_STEPS       -3   /* options.max_steps attempted steps used */
#define HP_ODE_RHS_FAILED      -4   /* the rhs returned nonzero: see rhs_code */
#define HP_ODE_NONFINITE       -5   /* NaN/Inf in a derivative or a state */

/*
 * Right-hand side dy/dt = f(t, y).  Writes n values to dydt.  Returns 0 on
 * success; any nonzero value aborts the integration with HP_ODE_RHS_FAILED
 * and is stored in hp_ode_result.rhs_code.  ctx is passed through untouched.
 * The rhs is also called at the stage points of trial steps, rejected ones
 * included, with t between t0 and t_end (up to the rounding of t + c*h, as in
 * scipy).  It must be deterministic for results to be reproducible.
 */
typedef int (*hp_rhs_fn)(void *ctx, double t, const double *y, double *dydt);

/* Event function g(t, y); an event is a zero of g along the solution.  It
 * receives the same ctx as the rhs.  A NaN value never triggers an event. */
typedef double (*hp_event_fn)(void *ctx, double t, const double *y);

typedef struct {
    hp_event_fn fn;
    /* As scipy's event.direction: +1 only g going - to +, -1 only + to -,
     * 0 either way.  Values > 0 are taken as +1 and < 0 as -1. */
    int direction;
    /* As scipy's event.terminal: 0 = never stops the integration; k > 0 =
     * the integration stops at the k-th occurrence of this event (1 is
     * scipy's terminal=True).  Negative values are HP_ODE_BAD_INPUT. */
    int terminal;
    /* Interior samples per step: 0 (scipy's behaviour) looks for sign changes
     * between step ends only.  k > 0 also evaluates g at k equally spaced
     * interior points of each step's dense output, where the ends show no
     * sign change, so that a pair of zeros inside one step (g dips below 0
     * and comes back) is found: the first sign change in the event's
     * direction is located.  Costs a dense output per step.  Negative values
     * are HP_ODE_BAD_INPUT. */
    int inside;
    /* With inside > 0: look inside only steps where g is below this at one of
     * the ends (a dip to zero from far above at both ends within one step is
     * not looked for); 0 means always. */
    double inside_below;
    /* With inside > 0: also at least one interior point every inside_dt of the
     * step (0: none), at most HP_ODE_MAX_INSIDE points in all, for g that
     * varies on a time scale the step size does not follow. */
    double inside_dt;
} hp_event;

/* Most interior points of one step for an event with inside > 0. */
#define HP_ODE_MAX_INSIDE 4096

typedef struct {
    /* Scalar tolerances as scipy: error scale = atol + rtol*max(|y_old|,|y_new|).
     * rtol below 100*DBL_EPSILON (including 0) is raised to 100*DBL_EPSILON as
     * scipy does (without a warning); negative or non-finite rtol, negative or
     * non-finite atol are HP_ODE_BAD_INPUT. */
    double rtol, atol;
    /* 0 = select automatically (scipy select_initial_step); otherwise the
     * magnitude of the first step, which must be > 0 and <= |t_end - t0|. */
    double first_step;
    /* Largest step magnitude; 0 = unlimited.  Must be >= 0. */
    double max_step;
    /* Budget of attempted (accepted + rejected) steps; 0 = 1000000.  When it
     * is used up before t_end the result is HP_ODE_MAX_STEPS.  Must be >= 0. */
    long   max_steps;
} hp_ode_options;

typedef struct {
    int    status;      /* HP_ODE_SUCCESS, HP_ODE_TERMINATED or a negative code */
    int    event_index; /* index of the terminal event, or -1 */
    int    rhs_code;    /* nonzero code returned by the rhs, if it failed; else 0 */
    /* Final time and state: t_end, or the terminal event time with the dense
     * output there.  On a failure (negative status other than BAD_INPUT):
     * the last accepted time and state, which are finite. */
    double t;
    double y[HP_ODE_MAX_DIM];
    /* Counters as scipy: nsteps = naccepted + nrejected (attempted steps; a
     * step aborted by a failure counts as rejected); nfev counts rhs
     * evaluations (see the top of this file). */
    long   nsteps, naccepted, nrejected, nfev;
    /* Fields beyond the original interface (kept last for layout stability). */
    long   nevents;     /* events that occurred (what scipy puts in t_events) */
    /* On HP_ODE_RHS_FAILED / HP_ODE_NONFINITE: the time argument of the rhs
     * evaluation that failed or returned a non-finite value, or the time of
     * the non-finite new state.  Otherwise equal to t. */
    double t_fail;
} hp_ode_result;

/*
 * Optional record of the solution at the step ends -- the same points as
 * scipy's sol.t / sol.y without t_eval: the initial point, the end of every
 * accepted step, and, when a terminal event stops the integration, the event
 * point in place of the last step end.  Caller-provided buffers; capacity is
 * in points.  hp_dop853 resets count/overflow/total at entry, then stores
 * (t, y) while count < capacity; points beyond capacity are dropped (the
 * integration continues), overflow is set to 1 and total still counts them.
 * y may be NULL to record times only.
 */
typedef struct {
    double *t;          /* capacity */
    double *y;          /* capacity*n, row-major (point i at y + i*n), or NULL */
    long    capacity;
    long    count;      /* out: points stored */
    int     overflow;   /* out: 1 if points were dropped */
    long    total;      /* out: points that would have been stored */
} hp_ode_record;

/*
 * Optional log of every event that occurred (terminal or not): the union of
 * scipy's t_events / y_events.  Within one step the events are logged in
 * chronological order (ties by event index); across steps in step order.
 * Like scipy, an event whose root falls exactly on a step end is seen by the
 * step ending there and, if the function then leaves zero in a matching
 * direction, again by the next step (same time, logged twice).
 * Same overflow convention as hp_ode_record.  y may be NULL.
 */
typedef struct {
    int    *index;      /* capacity: which event (index into events[]) */
    double *t;          /* capacity: event time */
    double *y;          /* capacity*n, row-major: dense-output state, or NULL */
    long    capacity;
    long    count;
    int     overflow;
    long    total;
} hp_ode_event_log;

/*
 * Optional samples of the solution at requested times (scipy's t_eval).  The
 * times must be finite, inside the closed interval between t0 and t_end, and
 * strictly monotone in the direction of integration (increasing when
 * t_end > t0).  Each is evaluated with the dense output of the step that
 * covers it (a time equal to a step end uses the step ending there), exactly
 * as scipy.  filled tells how many were reached: all of them on
 * HP_ODE_SUCCESS, those up to the event time on HP_ODE_TERMINATED, those up
 * to the last accepted step on a failure.
 */
typedef struct {
    const double *t;    /* count requested times */
    double       *y;    /* count*n, row-major output */
    long          count;
    long          filled; /* out */
} hp_ode_samples;

/*
 * The dense output (continuous extension, order 7) of one accepted step from
 * t_old to t = t_old + h: y(s) for s between t_old and t.  scipy's F array.
 */
typedef struct {
    int    n;
    double t_old, t, h;
    double y_old[HP_ODE_MAX_DIM];
    double F[7][HP_ODE_MAX_DIM];
} hp_dop853_dense;

/* Evaluates a dense output at time s (intended for s between t_old and t)
 * into y[0..n-1].  Pure function of its arguments. */
void hp_dop853_dense_eval(const hp_dop853_dense *d, double s, double *y);

/*
 * One accepted step, as shown to hp_ode_extras.on_step: the step from
 * (t_old, y_old) to (t, y), and where the integration stands after it --
 * (t_end, y_end) is (t, y), or the terminal event on the last step.  The
 * pointers are valid only during the call.  The step's dense output is
 * available through hp_dop853_step_dense (built on demand).
 */
typedef struct {
    double t_old, t, t_end;
    const double *y_old, *y, *y_end;
    int last;           /* 1 on the step that ends the integration (terminal event or t_end) */
    void *solver;       /* opaque, for hp_dop853_step_dense */
} hp_ode_step;

/* Called after every accepted step (its events, samples and record done),
 * with the ctx of the rhs.  Must not call hp_dop853 on the same ctx. */
typedef void (*hp_step_fn)(void *ctx, const hp_ode_step *step);

/* The dense output of the step being shown to on_step: built if not already
 * (3 rhs evaluations, counted in nfev; then reused for samples/last_dense).
 * Returns 0, or nonzero if an evaluation failed (out->n is then 0). */
int hp_dop853_step_dense(const hp_ode_step *step, hp_dop853_dense *out);

/* Optional extras for hp_dop853_ex; any pointer may be NULL. */
typedef struct {
    hp_ode_event_log *event_log;
    hp_ode_samples   *samples;
    /* If non-NULL and the integration made at least one step and ended with
     * HP_ODE_SUCCESS or HP_ODE_TERMINATED: the dense output of the last
     * accepted step (built if not already, costing 3 rhs evaluations counted
     * in nfev).  last_dense->n is set to 0 when none is available. */
    hp_dop853_dense  *last_dense;
    /* If non-NULL: called after every accepted step (see hp_ode_step). */
    hp_step_fn        on_step;
} hp_ode_extras;

/*
 * Integrates dy/dt = rhs(t, y), y(t0) = y0 (n values, 1 <= n <= HP_ODE_MAX_DIM)
 * from t0 to t_end (either direction; t0 == t_end returns at once, events
 * whose value at t0 is exactly 0 occurring there as in scipy).
 * opt may be NULL: scipy's defaults rtol = 1e-3, atol = 1e-6, automatic first
 * step, unlimited max_step, max_steps = 1000000.  events may be NULL when
 * nevents == 0 (0 <= nevents <= HP_ODE_MAX_EVENTS).  res is required and is
 * always fully written (also on HP_ODE_BAD_INPUT, with t = t0, y = y0 as far
 * as those were readable); with res == NULL nothing is done and
 * HP_ODE_BAD_INPUT is returned.  record may be NULL.
 * Returns res->status.
 */
int hp_dop853(hp_rhs_fn rhs, void *ctx, int n, double t0, const double *y0, double t_end,
              const hp_ode_options *opt, const hp_event *events, int nevents,
              hp_ode_result *res, hp_ode_record *record);

/* hp_dop853 with the optional extras (extras may be NULL). */
int hp_dop853_ex(hp_rhs_fn rhs, void *ctx, int n, double t0, const double *y0, double t_end,
                 const hp_ode_options *opt, const hp_event *events, int nevents,
                 hp_ode_result *res, hp_ode_record *record, const hp_ode_extras *extras);

/* A static, human-readable message for a status code ("unknown status" for
 * an unknown one). */
const char *hp_ode_status_message(int status);

/* END CDEF */

/* ---- The event searches, for callers that hold a step's interpolant themselves ----
 * (ride.c applies them to solve_ivp's dense output; hp_dop853_ex uses them on its own).
 * Not in the cdef: C callers only. */

/* A scalar function of time along one step (an event function on its interpolant).
 * NaN is never a sign change. */
typedef double (*hp_scalar_fn)(void *arg, double t);

/* Whether hp_event.inside asks to look inside a step whose end values g_old, g_new show
 * no sign change: inside > 0, both finite, and (inside_below <= 0 or one below it). */
int hp_ode_inside_wanted(const hp_event *ev, double g_old, double g_new);

/* The interior points of hp_event.inside on the step from t_old (g = g_old) to t
 * (g = g_new): ev->inside equally spaced points, more where inside_dt asks (at most
 * HP_ODE_MAX_INSIDE).  Returns 1 with [*lo, *hi] the first sub-interval where g changes
 * sign in ev->direction, else 0.  Call it only where hp_ode_inside_wanted says so. */
int hp_ode_inside_bracket(const hp_event *ev, double t_old, double t, double g_old,
                          double g_new, hp_scalar_fn g, void *arg, double *lo, double *hi);

/* The root of g between a and b by scipy.optimize.brentq's iteration (see the top of
 * this file); b if g has no sign change there. */
double hp_ode_brent(hp_scalar_fn g, void *arg, double a, double b, double xtol, double rtol);

#ifdef __cplusplus
}
#endif

#endif /* HALFPIPE_DOP853_H */
