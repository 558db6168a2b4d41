/*
 * What both solvers (solver.c, rosenbrock.c) share: the set-up of a Solver.
 * Compiled with the model's config.h in reach, so that SOLVER_ROSENBROCK, where
 * the model defines it, gives the same Solver layout as the solver's own file.
 */
#include "model.h"
#include "solver.h"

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
