/*
 * ride.h -- the forward problem in compiled code: ramps, the right-hand side of
 * the ride ODE (ramp + pumping + model in one call), events, the junction rule
 * and a driver over hp_dop853.
 *
 * C99, re-entrant: no globals and no static mutable state.  Every function
 * works only on its arguments; a const hp_ride may be shared by concurrent
 * calls.  See docs/forward.md for the physics.
 *
 * State of the ride ODE (HP_RIDE_NSTATE = 8 values):
 *   y[0] = u       ramp parameter of the feet (arc length for arc-length ramps)
 *   y[1] = sigma   feet arc length from the start of the ramp (m)
 *   y[2] = sigma'  feet arc-length speed d sigma/dt (m/s)
 *   y[3] = W/m     pumping work per mass, int lambda/m h_sigma sigma' dt (J/kg),
 *                  plus the energy change at junctions (see hp_ride_junction)
 *   y[4] = z       feet (and CoM) position along the pipe's axis, downhill (m)
 *   y[5] = z'      speed along the pipe (m/s)
 *   y[6] = W_f/m   work of friction on the CoM per mass (J/kg, <= 0)
 *   y[7] = W_d/m   work of drag per mass (J/kg, <= 0)
 * A frictionless ride (mu = drag = incline = axial_speed = 0: hp_ride_dimension 4) is
 * integrated in its first 4 values only (the others stay 0): the frictionless fast path,
 * with the step sequence of a 4-value state.  Records and samples of hp_ride_run hold
 * hp_ride_dimension values per point; every other function takes HP_RIDE_NSTATE.
 *
 * Ramps (hp_ramp) give, at a parameter u, the feet position (x, y), the
 * tangent angle theta, the signed curvature kappa, d kappa/d sigma and the
 * metric |d phi/du|:
 *   HP_RAMP_ARC_LENGTH  pieces of polynomials theta(sigma), x(sigma), y(sigma)
 *                       (u = sigma, metric 1; kappa = theta', kappa_s = theta'')
 *   HP_RAMP_PARAMETRIC  pieces of polynomials x(u), y(u) (e.g. a quintic spline)
 *   HP_RAMP_FUNCTION    a compiled function u -> x, x', x'', x''', y, y', y'', y'''
 * Polynomial coefficients are in ascending powers of the local variable
 * t = u - breaks[i], stored as coef[(i*ncomp + comp)*(degree+1) + k] with
 * ncomp = 3 (theta, x, y) for arc-length ramps and 2 (x, y) for parametric ones.
 *
 * Junctions are piece boundaries where the curvature (or its derivative) jumps.
 * They cut the ramp into segments (segment k lies between junction k-1 and
 * junction k); within a segment every evaluation uses that segment's own
 * pieces, extrapolated smoothly past its ends, so the right-hand side is smooth
 * within each integration.  The driver stops at each junction and restarts
 * with the jump rule of hp_ride_junction.
 */
#ifndef HALFPIPE_RIDE_H
#define HALFPIPE_RIDE_H

#include "dop853.h"

#ifdef __cplusplus
extern "C" {
#endif

/* BEGIN CDEF */

#define HP_RAMP_ARC_LENGTH 1
#define HP_RAMP_PARAMETRIC 2
#define HP_RAMP_FUNCTION   3
/* Largest polynomial degree of a ramp piece. */
#define HP_RAMP_MAX_DEGREE 31

/* The signature of every emitted function (generated C, user modules). */
typedef void (*hp_point_fn)(const double *in, const double *par, double *out);

typedef struct {
    int kind;                   /* HP_RAMP_* */
    int npieces;                /* pieces kinds: number of pieces (>= 1) */
    int degree;                 /* pieces kinds: degree of every polynomial */
    const double *breaks;       /* npieces + 1 increasing values of u */
    const double *coef;         /* see the top of this file */
    hp_point_fn curve;          /* HP_RAMP_FUNCTION: in[0] = u; 8 outputs */
    const double *curve_par;    /* its parameters (may be NULL) */
    double u_start, u_end;      /* the ramp runs from u_start to u_end (the lip) */
    int njunctions;             /* pieces kinds only; segments = njunctions + 1 */
    const int *junction_piece;  /* index of the first piece after each junction */
    /* > 0: cross each segment in at least about this many steps (hp_ride_segment_max_step;
     * a spline's pieces, one a segment: longer steps missed the tolerance); 0: no bound. */
    int segment_steps;
} hp_ramp;

typedef struct {
    double x, y;        /* feet position (m) */
    double theta;       /* tangent angle (rad) */
    double kappa;       /* signed curvature (1/m) */
    double kappa_s;     /* d kappa / d sigma (1/m^2) */
    double metric;      /* |d phi / du| (m per unit of u) */
} hp_ramp_point;

/* Evaluates the ramp at u using the pieces of `segment` (0..njunctions), or,
 * with segment = -1, the piece containing u (the right-hand one at a break).
 * Returns 0, or -1 for bad arguments. */
int hp_ramp_eval(const hp_ramp *ramp, int segment, double u, hp_ramp_point *out);
/* As hp_ramp_eval, with x left unset (NaN) on arc-length pieces, where that saves work:
 * what the local quantities of a ride need (the same bits otherwise). */
int hp_ramp_eval_local(const hp_ramp *ramp, int segment, double u, hp_ramp_point *out);
/* n points; out holds 6 values per point in the order of hp_ramp_point. */
int hp_ramp_eval_batch(const hp_ramp *ramp, int segment, long n, const double *u, double *out);
/* The parameter range [lo, hi] of a segment. Returns 0, or -1. */
int hp_ramp_segment_bounds(const hp_ramp *ramp, int segment, double *lo, double *hi);

#define HP_MODEL_EXACT 0
#define HP_MODEL_PAPER 1
#define HP_CURVATURE_APPROX 0
#define HP_CURVATURE_EXACT  1
#define HP_GRAVITY_FULL       0
#define HP_GRAVITY_TANGENTIAL 1

typedef struct {
    hp_ramp ramp;
    hp_point_fn pump;           /* pumping law: in (y, s) -> 8 outputs (codegen.pumping) */
    const double *pump_par;
    int model;                  /* HP_MODEL_* */
    int curvature;              /* paper model: HP_CURVATURE_* */
    int gravity;                /* paper model: HP_GRAVITY_* */
    double g;                   /* gravitational acceleration (m/s^2) */
    double mass;                /* rider mass (kg) */
    double v0;                  /* CoM speed at the start (m/s) */
    double origin_x, origin_y;  /* torque origin O (paper model; m) */
    /* Real snow (physics.md 5; exact model only), all 0 for the frictionless model. */
    double mu;                  /* Coulomb friction coefficient, 0..1 */
    double drag;                /* drag per mass c = rho C_dA / (2 m) (1/m) */
    double incline;             /* incline of the pipe's axis below the horizontal (rad) */
    double axial_speed;         /* speed along the pipe at the start (m/s) */
    /* The line (physics.md 6): HP_LINE_FREE, or HP_LINE_CARVE, where the board holds the
     * feet's velocity on the snow at line_angle (rad, in (0, pi/2]) to the pipe's axis
     * (hp_forward_carve; the start's z' must be sigma' cos/sin of it: the caller's). */
    int line;
    double line_angle;
    /* Feet heights where the pumping law changes formula (its derivatives jump there):
     * the indices in pump_par of the npump_breaks (0..2) parameters that are such
     * heights.  A numerical hint: the quadrature (ride_quadrature.h) ends panels there. */
    int npump_breaks;
    int pump_break[2];
} hp_ride;

#define HP_LINE_FREE 0
#define HP_LINE_CARVE 1

#define HP_RIDE_NSTATE 8

/* How many state values hp_ride_run integrates: 4 frictionless, 8 with real snow. */
int hp_ride_dimension(const hp_ride *ride);

/* Columns of hp_ride_observe. */
#define HP_RIDE_NOBS 25
#define HP_OBS_FEET_X 0
#define HP_OBS_FEET_Y 1
#define HP_OBS_THETA 2
#define HP_OBS_KAPPA 3
#define HP_OBS_KAPPA_S 4
#define HP_OBS_H 5
#define HP_OBS_H_S 6
#define HP_OBS_H_SS 7
#define HP_OBS_COM_X 8
#define HP_OBS_COM_Y 9
#define HP_OBS_COM_VX 10
#define HP_OBS_COM_VY 11
#define HP_OBS_ACCEL 12
#define HP_OBS_NORMAL_FORCE 13
#define HP_OBS_ENERGY 14
#define HP_OBS_PUMPING_POWER 15
#define HP_OBS_ONE_MINUS_HK 16
#define HP_OBS_DENOMINATOR 17
#define HP_OBS_LEVER 18
#define HP_OBS_LEVER_RATIO 19
#define HP_OBS_Z 20                 /* position along the pipe (m) */
#define HP_OBS_AXIAL_SPEED 21       /* z' (m/s) */
#define HP_OBS_FRICTION_POWER 22    /* friction power on the CoM per mass (W/kg) */
#define HP_OBS_DRAG_POWER 23        /* drag power per mass (W/kg) */
#define HP_OBS_COM_SPEED 24         /* |v| in 3-D (m/s) */
/* HP_OBS_ENERGY is e = |v|^2/2 + g (p_y cos beta - z sin beta) (physics.md 5). */

/* Events, in the order of hp_ride_event_values. */
#define HP_RIDE_NEVENTS 4
#define HP_EVENT_SEGMENT_END 0  /* u - (end of the segment) (see ride.c); the lip on the last one */
#define HP_EVENT_LEAVE 1        /* lambda/(m g) + hp_ride_leave_tolerance: the rider leaves the ramp */
#define HP_EVENT_STALL 2        /* sigma': the rider stops and would slide back */
#define HP_EVENT_SINGULAR 3     /* min of the singularity margins (see ride.c) */

/* The loss-of-contact test, defined in ride.c (simulation.py reads the tolerance), and
 * applied to both integrators' solutions by the C here (hp_ride_run, hp_ride_leave_inside).
 * lambda/(m g) below -hp_ride_leave_tolerance is a loss of contact; the tolerance
 * absorbs roundoff on vertical sections, where lambda = 0 exactly. */
extern const double hp_ride_leave_tolerance;
/* Interior points per step where the loss-of-contact event is also evaluated: lambda
 * can dip below zero and recover within one step (a stand-up that ends quickly), with
 * no sign change at the step ends (docs/forward.md) ... */
extern const int hp_ride_leave_samples;
/* ... in steps where lambda/(m g) is below this at one end (bench/README.md: the sweep
 * keeps its speed; the outcomes of its 10,000 rides are those of looking in every step) ... */
extern const double hp_ride_leave_samples_below;
/* ... and at least every hp_ride_leave_sample_dt seconds (at most HP_ODE_MAX_INSIDE
 * points): on a flat or a vert the motion does not feel the pumping (kappa = 0), so the
 * steps grow to tenths of a second while lambda follows h'' (a quick crouch there needs
 * a pull for a few milliseconds). */
extern const double hp_ride_leave_sample_dt;
/* Golden-section iterations when locating a maximum of lambda in one step (track_peak,
 * hp_ride_segment_peak): the bracket shrinks to 0.618^30 = 5e-7 of the step, so
 * the value is within ~1e-13 relative of the maximum of the interpolant. */
extern const int hp_ride_peak_iterations;

/* Which singularity margin ran out (hp_ride_result.singular_reason). */
#define HP_SINGULAR_NONE 0
#define HP_SINGULAR_CENTRE 1       /* 1 - h kappa: the CoM reached the centre of curvature */
#define HP_SINGULAR_LEVER 2        /* paper: R x P_sigma -> 0 (CoM moving along R) */
#define HP_SINGULAR_DENOMINATOR 3  /* paper, approx: 1 - h kappa - h_sigma^2/2 -> 0 */
#define HP_SINGULAR_FRICTION 4     /* real snow: 1 - h kappa + mu h_sigma sigma'/|v_f| -> 0 */

/* Ride outcomes (hp_ride_result.status); negative values are faults. */
#define HP_RIDE_LIP 1
#define HP_RIDE_LEFT 2
#define HP_RIDE_STALLED 3
#define HP_RIDE_TIME_LIMIT 4
#define HP_RIDE_SINGULAR -1
#define HP_RIDE_NONFINITE -2
#define HP_RIDE_INTEGRATOR -3
#define HP_RIDE_BAD_INPUT -4

/* Most segments of a ramp (junctions + 1) the compiled driver takes: a spline ramp has
 * one per piece (SplineRamp in ramps.py: the ride restarts at each knot). */
#define HP_RIDE_MAX_SEGMENTS 1024

typedef struct {
    hp_ode_options ode;   /* tolerances and step limits of hp_dop853 */
    double t_max;         /* time limit (s), > 0 */
    int stop_on_leave;    /* 1: lambda < 0 ends the ride; 0: the ramp may pull */
    /* 1: locate the largest normal force of the ride (hp_ride_result.peak_*):
     * lambda at every step end, each local maximum of those refined by a
     * golden-section search on the dense output of the steps on both sides
     * (their dense outputs cost 3 rhs evaluations each, counted in nfev). */
    int track_peak;
} hp_ride_options;

typedef struct {
    int status;           /* HP_RIDE_* */
    int ode_status;       /* status of the last hp_dop853 call */
    int singular_reason;  /* HP_SINGULAR_* when status is HP_RIDE_SINGULAR */
    int segment;          /* segment where the ride ended */
    /* End of the ride: the lip, the take-off, the stall or the time limit; on
     * a fault the last good (finite) state. */
    double t;
    double y[HP_RIDE_NSTATE];
    double t_fault;       /* on a fault: when it happened */
    /* First loss of contact (lambda < 0), also when the ride went on. */
    int left;
    int left_segment;
    double t_left;
    double y_left[HP_RIDE_NSTATE];
    int nsegments;        /* segments started (>= 1) */
    long nsamples;        /* samples filled */
    /* Integrator counters, summed over the segments. */
    long nsteps, naccepted, nrejected, nfev;
    /* With hp_ride_options.track_peak: the largest lambda/m (m/s^2) up to the
     * end of the ride, when and on which segment (have_peak = 0 if none). */
    int have_peak;
    int peak_segment;
    double peak_lambda;
    double t_peak;
    /* Per segment, the first nsegments entries only (hp_ride_run does not clear the
     * rest: they come last, so that it clears the fields above alone): the state at
     * each segment start (after the junction rule) and just before its end (before
     * the rule); the index of its first record point and of its first sample. */
    double t_segment[HP_RIDE_MAX_SEGMENTS];
    double y_segment[HP_RIDE_MAX_SEGMENTS][HP_RIDE_NSTATE];
    double y_before[HP_RIDE_MAX_SEGMENTS][HP_RIDE_NSTATE];
    long record_start[HP_RIDE_MAX_SEGMENTS];
    long sample_start[HP_RIDE_MAX_SEGMENTS];
} hp_ride_result;

/* The start state: u = u_start, sigma = 0, sigma' = v0/|P_sigma|, W = 0.
 * Returns 0, or HP_RIDE_BAD_INPUT / HP_RIDE_NONFINITE. */
int hp_ride_initial_state(const hp_ride *ride, double *y0);
/* dy/dt on `segment`. Returns 0, or 1 if a value is not finite. */
int hp_ride_rhs(const hp_ride *ride, int segment, double t, const double *y, double *dydt);
/* hp_ride_rhs at n states (y and dydt: n*HP_RIDE_NSTATE values, row-major) in
 * one call.  Returns how many had a non-finite value. */
long hp_ride_rhs_many(const hp_ride *ride, int segment, long n, const double *y, double *dydt);
/* The HP_RIDE_NEVENTS event function values on `segment`. */
void hp_ride_event_values(const hp_ride *ride, int segment, double t, const double *y,
                          double *values);
/* Which margin is smallest at y (HP_SINGULAR_*), for messages. */
int hp_ride_singular_reason(const hp_ride *ride, int segment, const double *y);
/* The jump at the junction ending `segment`: exact model, the tangential
 * component of the CoM momentum is continuous (the impulse is along the ramp
 * normal); paper model, the angular momentum about O is continuous.  Both make
 * the CoM velocity continuous wherever h_sigma = 0 there.  y_plus[3] gains the
 * energy change.  Returns 0, or HP_RIDE_SINGULAR / HP_RIDE_NONFINITE. */
int hp_ride_junction(const hp_ride *ride, int segment, const double *y_minus, double *y_plus);
/* The step bound on `segment` for a ride that starts it in state y: its u-span over
 * (ramp.segment_steps * du/dt at y); +infinity without ramp.segment_steps, or where u does
 * not increase at y.  Both drivers apply it from the segment start. */
double hp_ride_segment_max_step(const hp_ride *ride, int segment, const double *y);
/* HP_RIDE_NOBS observation columns for n states (segment[i] of each). */
void hp_ride_observe(const hp_ride *ride, long n, const int *segment, const double *y,
                     double *out);

/* Integrates the ride with hp_dop853 from the start state until the lip, a
 * loss of contact (if opt->stop_on_leave), a stall, the time limit or a
 * fault, stopping and restarting at every junction.  record (step ends of
 * every segment, both sides of each junction) and samples (requested times,
 * increasing, within [0, t_max]) may be NULL.  Returns res->status. */
int hp_ride_run(const hp_ride *ride, const hp_ride_options *opt, hp_ride_result *res,
                hp_ode_record *record, hp_ode_samples *samples);

/* The dense outputs of a ride's accepted steps, kept by hp_ride_run_dense so that output
 * samples can be taken once the end of the ride is known (hp_ride_dense_samples) instead
 * of riding it again with them.  Row layout (HP_RIDE_DENSE_COLS doubles): n (0: the start
 * of a segment; else the step's dense output of n values), segment, t_upto (a step's end,
 * or the time of the event that ended the ride on it; a segment's start time), t_old, t,
 * h, y_old[HP_RIDE_NSTATE], F[7][HP_RIDE_NSTATE] (hp_dop853_dense). */
#define HP_RIDE_DENSE_COLS 70
typedef struct {
    double *rows;       /* capacity rows of HP_RIDE_DENSE_COLS */
    long capacity;
    long count;         /* out: rows written */
    int overflow;       /* out: 1 if rows did not fit or a dense output failed: the rows
                         * are incomplete (ride again with samples) */
} hp_ride_dense_record;

/* hp_ride_run without samples, keeping the dense output of every accepted step in
 * dense (3 rhs evaluations a step, counted in nfev; the integration is the same). */
int hp_ride_run_dense(const hp_ride *ride, const hp_ride_options *opt, hp_ride_result *res,
                      hp_ode_record *record, hp_ride_dense_record *dense);

/* The samples at times t (count, increasing, within the ride) that hp_ride_run would have
 * filled, from the rows of hp_ride_run_dense, bit for bit: y (count*dim values) and, per
 * segment (nsegments of the ride), the index of its first sample.  Returns how many were
 * filled, or -1 if the record is incomplete. */
long hp_ride_dense_samples(const hp_ride_dense_record *dense, int dim, long count,
                           const double *t, double *y, int nsegments, long *sample_start);

/* ---- The flight after the lip -------------------------------------------- */

/* Flight with drag from the CoM's state at the end of a ride (segment, y: the lip),
 * p'' = (0, -g cos beta, g sin beta) - c |v| p' (hp_flight_rhs), until the CoM comes back
 * to its height at the lip.  out: apex above the lip in the cross-section plane (m), air
 * time (s), landing speed (m/s), distance along the pipe (m); a CoM that does not rise
 * (vertical speed <= 0) flies for 0 s.  Returns 0, or an HP_ODE_* failure. */
#define HP_FLIGHT_NOUT 4
int hp_ride_flight(const hp_ride *ride, int segment, const double *y, double *out);

/* The same flight for a run (run.py), with what the landing needs: out[0..1] the apex
 * above the lip (m) and the air time (s); out[2..8] the CoM when it is back at the lip's
 * height: x, y, z (m), vx, vy, vz (m/s) and the work of drag over the flight per mass
 * (J/kg, <= 0, integrated beside the state). npath > 0: times (npath values, evenly from
 * 0 to the air time) and path (npath rows of those 7 values there).  A CoM that does not
 * rise flies for 0 s.  Returns 0, or an HP_ODE_* failure. */
#define HP_FLIGHT_LANDING_NOUT 9
int hp_ride_flight_landing(const hp_ride *ride, int segment, const double *y, double *out,
                           long npath, double *times, double *path);

/* ---- The event searches on another integrator's solution ---------------- */

/* The state y(t) (HP_RIDE_NSTATE values) of a solution at t, from its interpolant
 * (scipy: solve_ivp's dense output, through hp_python_state below).  Returns 0, or
 * nonzero if it cannot (that point then counts as NaN: never a peak, never a root). */
typedef int (*hp_state_fn)(void *ctx, double t, double *y);

/* The largest lambda/m (m/s^2) along one segment's solution, by the rule of
 * hp_ride_options.track_peak: t, y are its n step ends (increasing t; the last one the
 * event that ended it, if any), state its interpolant.  Returns 1 with *peak and
 * *t_peak, or 0 if no value was finite. */
int hp_ride_segment_peak(const hp_ride *ride, int segment, long n, const double *t,
                         const double *y, hp_state_fn state, void *ctx, double *peak,
                         double *t_peak);

/* The first loss of contact along one segment's solution (t, y: its n step ends; state:
 * its interpolant) that its integrator's own leave event, first reported at t_seen (NaN:
 * never), did not see: inside a step whose ends show none (the interior points of
 * hp_ride_leave_samples...), or at the end of a step that another event cut short.
 * Returns 1 with *t_cross and y_cross (HP_RIDE_NSTATE values), else 0 (also when the
 * solution starts off the ramp: that is the segment start's check). */
int hp_ride_leave_inside(const hp_ride *ride, int segment, long n, const double *t,
                         const double *y, double t_seen, hp_state_fn state, void *ctx,
                         double *t_cross, double *y_cross);

/* ---- Many rides in one call (sweeps) ------------------------------------ */

/* A batch of rides: each ride is a template (ramp, pumping law, model,
 * constants) with its own start speed and pumping parameters.  The arrays are
 * the caller's; nothing is copied or kept. */
typedef struct {
    const hp_ride *templates;   /* ntemplates rides */
    int ntemplates;
    long nrides;
    const int *template_index;  /* nrides indices into templates, or NULL: all use 0 */
    const double *v0;           /* nrides start speeds (m/s), or NULL: the template's */
    int npump;                  /* pumping parameters per ride; 0: the template's */
    const double *pump_par;     /* nrides*npump, row-major */
} hp_ride_batch;

/* Columns of the per-ride summary written by hp_ride_batch_run (doubles). */
#define HP_SUMMARY_NCOLS 36
#define HP_SUM_STATUS 0           /* HP_RIDE_* */
#define HP_SUM_SEGMENT 1          /* segment where the ride ended */
#define HP_SUM_SINGULAR_REASON 2  /* HP_SINGULAR_* */
#define HP_SUM_T_END 3            /* end of the ride (s); on a fault the last good time */
#define HP_SUM_U_END 4            /* the state there: u, sigma, sigma', W/m */
#define HP_SUM_S_END 5
#define HP_SUM_DS_END 6
#define HP_SUM_WORK 7
#define HP_SUM_COM_X 8            /* the CoM there (hp_com_state): x, y, vx, vy, E/m */
#define HP_SUM_COM_Y 9
#define HP_SUM_COM_VX 10
#define HP_SUM_COM_VY 11
#define HP_SUM_ENERGY 12
#define HP_SUM_ENERGY_START 13    /* E/m at the start */
#define HP_SUM_LEFT 14            /* 1 if the rider lost contact (lambda < 0) */
#define HP_SUM_T_LEFT 15          /* where first: time, feet arc length, feet x, y */
#define HP_SUM_S_LEFT 16
#define HP_SUM_LEFT_X 17
#define HP_SUM_LEFT_Y 18
#define HP_SUM_PEAK 19            /* largest lambda/m (with track_peak; else NaN) */
#define HP_SUM_T_PEAK 20
#define HP_SUM_NFEV 21
#define HP_SUM_NACCEPTED 22
#define HP_SUM_NREJECTED 23
#define HP_SUM_T_FAULT 24
#define HP_SUM_NSEGMENTS 25
#define HP_SUM_ODE_STATUS 26
#define HP_SUM_Z_END 27           /* the end state's z, z', W_f/m, W_d/m */
#define HP_SUM_DZ_END 28
#define HP_SUM_WORK_FRICTION 29
#define HP_SUM_WORK_DRAG 30
/* The flight from the lip (hp_ride_flight) of a ride with real snow; else NaN (without drag
 * or incline the flight has a closed form: apex v_y^2/(2g), time 2 v_y/g, no distance). */
#define HP_SUM_APEX 31
#define HP_SUM_AIR_TIME 32
#define HP_SUM_LANDING_SPEED 33
#define HP_SUM_AIR_DISTANCE 34
/* 1 if the ride was ridden by quadrature (hp_quad_batch_run), 0 by hp_ride_run. */
#define HP_SUM_BY_QUADRATURE 35

/* Rides batch rides first .. first+count-1 with hp_ride_run (no record, no
 * samples) and writes HP_SUMMARY_NCOLS values per ride to summary (row k for
 * ride first+k).  Every ride is independent of the others and of how the
 * batch is split: the same ride gives the same row in any call.  Returns 0,
 * or HP_RIDE_BAD_INPUT if the batch or the range is invalid (nothing done). */
int hp_ride_batch_run(const hp_ride_batch *batch, long first, long count,
                      const hp_ride_options *opt, double *summary);

/* END CDEF */

/* For the other drivers of batches (ride_quadrature.c); not part of the Python API. */
/* The summary row (HP_SUMMARY_NCOLS values) of a ride's result. */
void hp_ride_summary_row(const hp_ride *ride, const hp_ride_result *res, double *row);
/* 1 if the arguments of hp_ride_batch_run are valid, else 0. */
int hp_ride_batch_valid(const hp_ride_batch *batch, long first, long count,
                        const hp_ride_options *opt, const double *summary);
/* Ride r of a batch (its template with its own v0 and pumping parameters).  Returns 0,
 * or HP_RIDE_BAD_INPUT with row filled as a bad-input summary row. */
int hp_ride_batch_ride(const hp_ride_batch *batch, long r, hp_ride *ride, double *row);

/* What the cffi module declares for Python to define (halfpipe_cli/native/build.py reads it
 * from between these markers; C never sees it): the hp_state_fn of a Python solution.
BEGIN PYTHON CDEF
extern "Python" int hp_python_state(void *ctx, double t, double *y);
END PYTHON CDEF */

#ifdef __cplusplus
}
#endif

#endif /* HALFPIPE_RIDE_H */
