/*
 * ride_quadrature.h -- rides by quadrature along the ramp (sweeps).
 *
 * Without speed along the pipe, and with a pumping law of position only, the exact
 * model (friction and drag included) is linear in w = ((1 - h kappa) sigma')^2 along
 * the ramp: dw/dsigma = A w + B (physics.md 5, "The linear form"; A, B, lambda and
 * the rates below are emitted by codegen/arclength.py).  A ride is then a quadrature:
 * on each panel of the ramp parameter u, w at the 15 Gauss-Kronrod nodes by the
 * integrating factor w = e^{int A} (w_0 + int B e^{-int A}), the end values by the
 * Kronrod weights, and the time and the works as integrals of known functions of w
 * (dt = dsigma/sigma').
 *
 * The driver here holds only numerics: panels (the 7-point Gauss rule on the same
 * nodes, by collocation, as the error estimate against the integrator's rtol/atol;
 * panels end at the ramp's pieces and where the feet cross a height at which the
 * pumping law changes formula), the events on the nodes (loss of contact, stall, the
 * peak load) refined by root finding, and the junction rule of ride.c (w is
 * continuous where kappa jumps).  The rides of one call with the same template and
 * pumping parameters share their panels (a profile: w is linear in its start value on
 * a panel, and nothing else at the nodes depends on w).  Its summary rows are those of
 * hp_ride_batch_run (HP_SUM_*; nfev counts node evaluations, a profile's in the first
 * ride that used it; naccepted accepted panels).
 */
#ifndef HALFPIPE_RIDE_QUADRATURE_H
#define HALFPIPE_RIDE_QUADRATURE_H

#include "ride.h"

#ifdef __cplusplus
extern "C" {
#endif

/* BEGIN CDEF */

/* Gauss-Kronrod nodes per panel. */
#define HP_QUAD_NODES 15

/* 1 if a ride can be ridden by quadrature: the exact model, no speed along the pipe
 * at the start and a level pipe (incline 0: on an incline z' grows from rest, and
 * with friction or drag it feeds back on the cross-section); else 0. */
int hp_quad_qualifies(const hp_ride *ride);

/* Rides batch rides first .. first+count-1 as hp_ride_batch_run does (same
 * arguments, same summary columns), each by quadrature when hp_quad_qualifies and
 * the quadrature completes; a ride that does not qualify, and one whose quadrature
 * meets a singular margin, a non-finite value, the time limit or the panel limit,
 * is ridden by hp_ride_run instead (which then reports the fault or the limit);
 * the column HP_SUM_BY_QUADRATURE says which.  Returns 0, or HP_RIDE_BAD_INPUT
 * (nothing done). */
int hp_quad_batch_run(const hp_ride_batch *batch, long first, long count,
                      const hp_ride_options *opt, double *summary);

/* END CDEF */

#ifdef __cplusplus
}
#endif

#endif /* HALFPIPE_RIDE_QUADRATURE_H */
