/*
 * The generic solver, one of two behind the same interface, chosen when the FMU
 * is built (CMakeLists.txt, SOLVER): src/solver.c, explicit Dormand-Prince 5(4)
 * with adaptive step size, error per unit step, FSAL; or, with SOLVER_ROSENBROCK
 * defined, src/rosenbrock.c, the L-stable linearly implicit Rosenbrock 2(3) pair
 * of Shampine & Reichelt for stiff models (fast inner control loops). Both know
 * nothing of the model they integrate.
 */
#ifndef DROOP_SOLVER_H
#define DROOP_SOLVER_H

#include "internal.h"

#define SOLVER_MAX_STATES 128

INTERNAL_BEGIN

/* Right-hand side: returns 0 on success, the model's error code otherwise. */
typedef int (*SolverRhs)(void *ctx, double t, const double *y, double *dy);

typedef struct {
    int n;
    double rtol, atol, h_max;
    double weight[SOLVER_MAX_STATES];  /* error weight per state; 0: not controlled */
    double h;            /* step size proposed for the next step (0: choose) */
    double t;            /* time reached; on failure, where it failed */
    long n_steps, n_rejected;
#ifdef SOLVER_ROSENBROCK
    /* the iteration matrix W = I - h d J, LU-factored in place, row major */
    double w[SOLVER_MAX_STATES * SOLVER_MAX_STATES];
    int piv[SOLVER_MAX_STATES];
    double f0[SOLVER_MAX_STATES], f1[SOLVER_MAX_STATES], f2[SOLVER_MAX_STATES];
    double k1[SOLVER_MAX_STATES], k2[SOLVER_MAX_STATES], k3[SOLVER_MAX_STATES];
    double ft[SOLVER_MAX_STATES];   /* df/dt, by a difference in time */
    double work[SOLVER_MAX_STATES];
#else
    double k[7][SOLVER_MAX_STATES];
#endif
    double y_new[SOLVER_MAX_STATES];
#ifndef SOLVER_ROSENBROCK
    double y_stage6[SOLVER_MAX_STATES];
#endif
} Solver;

/* weights: per-state error weights (NULL: all 1). A state whose error does not
 * feed back into the others (e.g. an absolute phase) may be given weight 0. */
void solver_init(Solver *s, int n, double rtol, double atol, double h_max,
                 const double *weights);

/* An accepted step, as both solvers take it: y and the derivative carried to
 * the next step (f) become y_new and f_new, a value below DBL_MIN flushed to
 * zero, and the next step is h * fac (at most h_max); a step shortened to land
 * on t1 (last) keeps the proposal of the last full step if it was smaller. */
void solver_accept(Solver *s, double *y, double *f, const double *f_new, double h,
                   double fac, int last);

/* What solver_integrate returns besides 0 and the rhs's error codes. */
enum { SOLVER_UNDERFLOW = -1, SOLVER_NO_PROGRESS = -2 };

/* Advance y from t0 to t1 exactly (the last step is shortened to land on t1).
 * Returns 0; the rhs error code when the right-hand side keeps failing as the
 * step shrinks (y_new then holds the state it failed at, t the time);
 * SOLVER_UNDERFLOW when the step size underflows; or SOLVER_NO_PROGRESS when
 * the call has taken more steps (accepted and rejected) than
 * solver_work_bound allows for its span, t then the time it reached.
 * A span below solver_floor is one explicit Euler step: shorter than any step
 * the error control could take, and exact to far below the tolerance there. */
int solver_integrate(Solver *s, SolverRhs f, void *ctx, double t0, double t1, double *y);

/* The shortest span solver_integrate integrates with its own method at t0. */
double solver_floor(double t0);
/* The most steps one call may take for a span (s): a base for transients
 * plus a mean step of 1 us, far below what a synchronized plant needs. */
long solver_work_bound(double span);
/* One explicit Euler step from t0 to t1 (the short spans), y_new as scratch. */
int solver_euler(Solver *s, SolverRhs f, void *ctx, double t0, double t1, double *y);

#ifdef SOLVER_ROSENBROCK
/* Newton's method for a steady state: the m states listed in `unknowns` of y
 * are moved until their own derivatives vanish (max |f_j| <= tol), the others
 * held. The Jacobian is taken by differences and factored with partial
 * pivoting, in the solver's workspace (s is only scratch here). Returns 0, the
 * rhs error code, or -1 when Newton does not converge in max_iter steps or the
 * Jacobian is singular. */
int solver_steady_state(Solver *s, SolverRhs f, void *ctx, double t, double *y,
                        const int *unknowns, int m, double tol, int max_iter);
#endif

INTERNAL_END

#endif
