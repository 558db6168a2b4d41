/*
 * Generic explicit Runge-Kutta solver: Dormand-Prince 5(4) with adaptive step
 * size, error per unit step, FSAL. Knows nothing of the model it integrates.
 */
#ifndef DROOP_SOLVER_H
#define DROOP_SOLVER_H

#define SOLVER_MAX_STATES 128

/* Right-hand side: returns 0 on success, the model's error code otherwise. */
typedef int (*SolverRhs)(void *ctx, double t, const double *y, double *dy);

typedef struct {
    int n;
    double rtol, atol, h_max;
    double weight[SOLVER_MAX_STATES];  /* error weight per state; 0: not controlled */
    double h;            /* step size proposed for the next step (0: choose) */
    double t;            /* time reached; on failure, where it failed */
    long n_steps, n_rejected;
    double k[7][SOLVER_MAX_STATES];
    double y_new[SOLVER_MAX_STATES];
    double y_stage6[SOLVER_MAX_STATES];
} Solver;

/* weights: per-state error weights (NULL: all 1). A state whose error does not
 * feed back into the others (e.g. an absolute phase) may be given weight 0. */
void solver_init(Solver *s, int n, double rtol, double atol, double h_max,
                 const double *weights);

/* Advance y from t0 to t1 exactly (the last step is shortened to land on t1).
 * Returns 0; the rhs error code when the right-hand side keeps failing as the
 * step shrinks (y_new then holds the state it failed at, t the time); or -1
 * when the step size underflows. */
int solver_integrate(Solver *s, SolverRhs f, void *ctx, double t0, double t1, double *y);

#endif
