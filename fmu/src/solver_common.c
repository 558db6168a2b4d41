/*
 * What both solvers (solver.c, rosenbrock.c) share: the set-up of a Solver and
 * what an accepted step does.
 * Compiled with the model's config.h in reach, so that SOLVER_ROSENBROCK, where
 * the model defines it, gives the same Solver layout as the solver's own file.
 */
#include "model.h"
#include "solver.h"
#include <float.h>
#include <math.h>

void solver_init(Solver *s, int n, double rtol, double atol, double h_max,
                 const double *weights) {
    int i;
    for (i = 0; i < n; i++) s->weight[i] = weights ? weights[i] : 1.0;
    s->n = n;
    s->rtol = rtol;
    s->atol = atol;
    s->h_max = h_max;
    s->h = 0.0;
    s->n_steps = 0;
    s->n_rejected = 0;
}

void solver_accept(Solver *s, double *y, double *f, const double *f_new, double h,
                   double fac, int last) {
    int i;
    for (i = 0; i < s->n; i++) {
        /* A state that decays to zero (the PV filter at night) would pass
         * through subnormal doubles, where every operation is ~100x slower:
         * such a value is zero, far below atol. */
        y[i] = fabs(s->y_new[i]) < DBL_MIN ? 0.0 : s->y_new[i];
        f[i] = fabs(f_new[i]) < DBL_MIN ? 0.0 : f_new[i];
    }
    s->n_steps++;
    /* keep the proposal of the last full step, not of a shortened one */
    if (!last || h >= s->h) s->h = fmin(h * fac, s->h_max);
}

/* Above the floors of both methods (DOPRI: 1e-10 s or 32 ulps of t; Rosenbrock:
 * 1e-12 of the span), so every span the methods are given they can step. */
double solver_floor(double t0) { return fmax(1e-9, 64.0 * DBL_EPSILON * fabs(t0)); }

long solver_work_bound(double span) { return 100000L + (long)fmin(span * 1e6, 1e12); }

int solver_euler(Solver *s, SolverRhs f, void *ctx, double t0, double t1, double *y) {
    int i, status;
    s->t = t0;
    if ((status = f(ctx, t0, y, s->y_new))) {
        for (i = 0; i < s->n; i++) s->y_new[i] = y[i];  /* the state it failed at */
        return status;
    }
    for (i = 0; i < s->n; i++) y[i] += (t1 - t0) * s->y_new[i];
    for (i = 0; i < s->n; i++) s->y_new[i] = y[i];
    s->n_steps++;
    s->t = t1;
    return 0;
}
