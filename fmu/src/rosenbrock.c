/*
 * Linearly implicit Rosenbrock 2(3) solver for stiff models (L. F. Shampine and
 * M. W. Reichelt, "The MATLAB ODE Suite", SIAM J. Sci. Comput. 18 (1997) 1-22,
 * the pair behind ode23s). With d = 1 / (2 + sqrt 2), W = I - h d J:
 *
 *   F0 = f(t, y)                      k1 = W \ (F0 + h d T)
 *   F1 = f(t + h/2, y + h/2 k1)       k2 = W \ (F1 - k1) + k1
 *   y1 = y + h k2                     F2 = f(t + h, y1)
 *   k3 = W \ (F2 - e32 (k2 - F1) - 2 (k1 - F0) + h d T),  e32 = 6 + sqrt 2
 *   error estimate  h/6 (k1 - 2 k2 + k3)
 *
 * The second-order solution is L-stable, so steps are set by accuracy alone,
 * not by the fast modes of the model (inner current and voltage loops with
 * time constants of a millisecond next to droop dynamics of seconds). J and
 * T = df/dt are formed by differences at every step; F2 is the next step's F0.
 * Same interface and error norm as the explicit solver (solver.h).
 */
#define SOLVER_ROSENBROCK 1  /* the workspace of this solver in solver.h */
#include "solver.h"

#include <float.h>
#include <math.h>

/* LU factorisation with partial pivoting of the n x n row-major a, in place.
 * Returns -1 if a pivot vanishes. */
static int lu_factor(double *a, int *piv, int n) {
    int i, j, k;
    for (k = 0; k < n; k++) {
        int p = k;
        double big = fabs(a[k * n + k]);
        for (i = k + 1; i < n; i++)
            if (fabs(a[i * n + k]) > big) { big = fabs(a[i * n + k]); p = i; }
        piv[k] = p;
        if (!(big > 0.0)) return -1;
        if (p != k)
            for (j = 0; j < n; j++) {
                double tmp = a[k * n + j];
                a[k * n + j] = a[p * n + j];
                a[p * n + j] = tmp;
            }
        for (i = k + 1; i < n; i++) {
            const double l = a[i * n + k] / a[k * n + k];
            a[i * n + k] = l;
            if (l != 0.0)
                for (j = k + 1; j < n; j++) a[i * n + j] -= l * a[k * n + j];
        }
    }
    return 0;
}

static void lu_solve(const double *a, const int *piv, int n, double *b) {
    int i, j;
    for (i = 0; i < n; i++) {
        double tmp = b[piv[i]];
        b[piv[i]] = b[i];
        b[i] = tmp;
    }
    for (i = 1; i < n; i++)
        for (j = 0; j < i; j++) b[i] -= a[i * n + j] * b[j];
    for (i = n - 1; i >= 0; i--) {
        for (j = i + 1; j < n; j++) b[i] -= a[i * n + j] * b[j];
        b[i] /= a[i * n + i];
    }
}

/* The increment of a difference quotient in state y_j: relative to the state,
 * never below a floor that keeps it well above rounding of a state near 0. */
static double increment(double y) { return sqrt(DBL_EPSILON) * fmax(fabs(y), 1e-3); }

/* W = I - g J(t, y) into s->w (J by forward differences around f0 = f(t, y)),
 * factored. Returns the rhs error code, or -1 for a singular W. */
static int iteration_matrix(Solver *s, SolverRhs f, void *ctx, double t, double *y,
                            const double *f0, double g) {
    const int n = s->n;
    int i, j, status;
    for (j = 0; j < n; j++) {
        const double yj = y[j], dy = increment(yj);
        y[j] = yj + dy;
        status = f(ctx, t, y, s->work);
        y[j] = yj;
        if (status) return status;
        for (i = 0; i < n; i++) s->w[i * n + j] = -g * (s->work[i] - f0[i]) / ((yj + dy) - yj);
    }
    for (i = 0; i < n; i++) s->w[i * n + i] += 1.0;
    return lu_factor(s->w, s->piv, n);
}

int solver_integrate(Solver *s, SolverRhs f, void *ctx, double t0, double t1, double *y) {
    const double d = 1.0 / (2.0 + sqrt(2.0)), e32 = 6.0 + sqrt(2.0);
    /* The steps run in the time since t0 (tau in [0, span]): late in a run
     * (a year is 3e7 s, its ulp 4e-9 s) absolute times would round the
     * microsecond steps a breaker's transient needs. The model sees t0 + tau. */
    const double span = t1 - t0;
    const int n = s->n;
    const long budget = solver_work_bound(span);
    double tau = 0.0;
    long work = 0;
    int i, status;

    if (span < solver_floor(t0)) return solver_euler(s, f, ctx, t0, t1, y);
    s->t = t0;
    for (i = 0; i < n; i++) s->y_new[i] = y[i];
    if ((status = f(ctx, t0, y, s->f0))) return status;
    if (s->h <= 0.0) {  /* first step: a cautious guess, the controller adapts it */
        double r = 0.0;
        for (i = 0; i < n; i++) {
            double sc = s->atol + s->rtol * fabs(y[i]);
            r = fmax(r, s->weight[i] * fabs(s->f0[i]) / sc);
        }
        s->h = r > 0.0 ? 0.01 * pow(r, -1.0 / 3.0) : 1e-3;
        s->h = fmin(fmax(s->h, 1e-7), s->h_max);
    }

    while (tau < span) {
        double h = fmin(s->h, s->h_max), err = 0.0, fac, dt, t;
        int last = 0;
        t = t0 + tau;
        s->t = t;
        if (++work > budget) return SOLVER_NO_PROGRESS;
        if (tau + h >= span || tau + 1.01 * h >= span) {
            h = span - tau;
            last = 1;
        }
        if (h < 1e-12 * fmax(1.0, span)) return status ? status : SOLVER_UNDERFLOW;

        /* T = df/dt by a difference that stays inside [t0, t1], where the
         * right-hand side is smooth in t (the FMI layer cuts at ramp ends and
         * events happen at t0), on the step's scale, at least a few ulps of t
         * and taken as the difference the model sees. */
        dt = fmax(sqrt(DBL_EPSILON) * fmax(h, 1.0), 64.0 * DBL_EPSILON * fabs(t));
        if (tau + dt > span) dt = tau >= dt ? -dt : span - tau >= tau ? span - tau : -tau;
        dt = (t + dt) - t;
        /* a failure of the difference quotients below is one next to y: y_new
         * holds y, the state to explain if the failure persists */
        for (i = 0; i < n; i++) s->y_new[i] = y[i];
        if ((status = f(ctx, t + dt, y, s->ft))) { s->h = 0.25 * h; s->n_rejected++; continue; }
        for (i = 0; i < n; i++) s->ft[i] = (s->ft[i] - s->f0[i]) / dt;

        status = iteration_matrix(s, f, ctx, t, y, s->f0, h * d);
        if (status) { s->h = 0.25 * h; s->n_rejected++; continue; }

        for (i = 0; i < n; i++) s->k1[i] = s->f0[i] + h * d * s->ft[i];
        lu_solve(s->w, s->piv, n, s->k1);
        for (i = 0; i < n; i++) s->y_new[i] = y[i] + 0.5 * h * s->k1[i];
        if ((status = f(ctx, t0 + (tau + 0.5 * h), s->y_new, s->f1))) {
            s->h = 0.25 * h; s->n_rejected++; continue;
        }
        for (i = 0; i < n; i++) s->k2[i] = s->f1[i] - s->k1[i];
        lu_solve(s->w, s->piv, n, s->k2);
        for (i = 0; i < n; i++) {
            s->k2[i] += s->k1[i];
            s->y_new[i] = y[i] + h * s->k2[i];
        }
        if ((status = f(ctx, last ? t1 : t0 + (tau + h), s->y_new, s->f2))) {
            s->h = 0.25 * h; s->n_rejected++; continue;
        }
        status = 0;
        for (i = 0; i < n; i++)
            s->k3[i] = s->f2[i] - e32 * (s->k2[i] - s->f1[i]) - 2.0 * (s->k1[i] - s->f0[i]) +
                       h * d * s->ft[i];
        lu_solve(s->w, s->piv, n, s->k3);

        for (i = 0; i < n; i++) {
            double sc = s->atol + s->rtol * fmax(fabs(y[i]), fabs(s->y_new[i]));
            double e = s->weight[i] * h / 6.0 * (s->k1[i] - 2.0 * s->k2[i] + s->k3[i]) / sc;
            err += e * e;
        }
        err = sqrt(err / n);
        fac = err > 0.0 ? 0.8 * pow(err, -1.0 / 3.0) : 5.0;
        fac = fmin(5.0, fmax(0.2, fac));
        if (err <= 1.0) {
            tau = last ? span : tau + h;
            solver_accept(s, y, s->f0, s->f2, h, fac, last);  /* f2 is f at the new y */
        } else {
            s->h = h * fmin(1.0, fac);
            s->n_rejected++;
        }
    }
    s->t = t1;
    return 0;
}

int solver_steady_state(Solver *s, SolverRhs f, void *ctx, double t, double *y,
                        const int *unknowns, int m, double tol, int max_iter) {
    int it, i, j, status;
    if (m > SOLVER_MAX_STATES) return -1;
    for (it = 0; it < max_iter; it++) {
        double res = 0.0;
        if ((status = f(ctx, t, y, s->f0))) return status;
        for (i = 0; i < m; i++) res = fmax(res, fabs(s->f0[unknowns[i]]));
        if (res <= tol) return 0;
        for (j = 0; j < m; j++) {
            const int c = unknowns[j];
            const double yj = y[c], dy = increment(yj);
            y[c] = yj + dy;
            status = f(ctx, t, y, s->f1);
            y[c] = yj;
            if (status) return status;
            for (i = 0; i < m; i++)
                s->w[i * m + j] = (s->f1[unknowns[i]] - s->f0[unknowns[i]]) / ((yj + dy) - yj);
        }
        if (lu_factor(s->w, s->piv, m)) return -1;
        for (i = 0; i < m; i++) s->k1[i] = -s->f0[unknowns[i]];
        lu_solve(s->w, s->piv, m, s->k1);
        for (i = 0; i < m; i++) y[unknowns[i]] += s->k1[i];
    }
    return -1;
}
