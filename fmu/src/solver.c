/*
 * Dormand-Prince 5(4) (Dormand & Prince 1980, J. Comput. Appl. Math. 6).
 * The fifth-order solution is propagated; the embedded fourth-order one only
 * estimates the error. Inputs are constant over a communication step, so a
 * call integrates a smooth (up to limiter kinks) autonomous system.
 */
#include "solver.h"

#include <float.h>
#include <math.h>

static const double c2 = 1.0 / 5, c3 = 3.0 / 10, c4 = 4.0 / 5, c5 = 8.0 / 9;
static const double a21 = 1.0 / 5;
static const double a31 = 3.0 / 40, a32 = 9.0 / 40;
static const double a41 = 44.0 / 45, a42 = -56.0 / 15, a43 = 32.0 / 9;
static const double a51 = 19372.0 / 6561, a52 = -25360.0 / 2187, a53 = 64448.0 / 6561,
                    a54 = -212.0 / 729;
static const double a61 = 9017.0 / 3168, a62 = -355.0 / 33, a63 = 46732.0 / 5247,
                    a64 = 49.0 / 176, a65 = -5103.0 / 18656;
static const double b1 = 35.0 / 384, b3 = 500.0 / 1113, b4 = 125.0 / 192,
                    b5 = -2187.0 / 6784, b6 = 11.0 / 84;
/* b - b_hat (error weights) */
static const double e1 = 71.0 / 57600, e3 = -71.0 / 16695, e4 = 71.0 / 1920,
                    e5 = -17253.0 / 339200, e6 = 22.0 / 525, e7 = -1.0 / 40;

static int stage(Solver *s, SolverRhs f, void *ctx, double t, const double *y, double h,
                 int j, const double *a) {
    int i, l;
    for (i = 0; i < s->n; i++) {
        double acc = 0.0;
        for (l = 0; l < j; l++) acc += a[l] * s->k[l][i];
        s->y_new[i] = y[i] + h * acc;
    }
    return f(ctx, t, s->y_new, s->k[j]);
}

int solver_integrate(Solver *s, SolverRhs f, void *ctx, double t0, double t1, double *y) {
    const double A2[] = {a21}, A3[] = {a31, a32}, A4[] = {a41, a42, a43},
                 A5[] = {a51, a52, a53, a54}, A6[] = {a61, a62, a63, a64, a65};
    const long budget = solver_work_bound(t1 - t0);
    double t = t0;
    long work = 0;
    int i, status, n = s->n;

    if (t1 - t0 < solver_floor(t0)) return solver_euler(s, f, ctx, t0, t1, y);
    s->t = t0;
    for (i = 0; i < n; i++) s->y_new[i] = y[i];
    status = f(ctx, t, y, s->k[0]);
    if (status) return status;
    if (s->h <= 0.0) {  /* first step: a cautious guess, the controller adapts it */
        double d = 0.0;
        for (i = 0; i < n; i++) {
            double sc = s->atol + s->rtol * fabs(y[i]);
            d = fmax(d, s->weight[i] * fabs(s->k[0][i]) / sc);
        }
        s->h = d > 0.0 ? 0.01 * pow(d, -1.0) : 1e-3;
        s->h = fmin(fmax(s->h, 1e-6), s->h_max);
    }

    while (t < t1) {
        double h = fmin(s->h, s->h_max), err = 0.0, fac;
        int last = 0;
        s->t = t;
        if (++work > budget) return SOLVER_NO_PROGRESS;
        if (t + h >= t1 || t + 1.01 * h >= t1) {
            h = t1 - t;
            last = 1;
        }
        /* too small a step: below 1e-10 s, or 32 ulps of t, where t + h rounds
         * too coarsely for the stages (a floor relative to t alone would forbid
         * late in a run the steps a breaker's transient needs early in it) */
        if (h < fmax(1e-10, 32.0 * DBL_EPSILON * fabs(t)))
            return status ? status : SOLVER_UNDERFLOW;

        /* A stage the model cannot evaluate (outside its domain) rejects the
         * step; only a failure that persists down to a tiny step is reported,
         * with the failing stage state left in y_new. */
        if ((status = stage(s, f, ctx, t + c2 * h, y, h, 1, A2)) ||
            (status = stage(s, f, ctx, t + c3 * h, y, h, 2, A3)) ||
            (status = stage(s, f, ctx, t + c4 * h, y, h, 3, A4)) ||
            (status = stage(s, f, ctx, t + c5 * h, y, h, 4, A5)) ||
            (status = stage(s, f, ctx, t + h, y, h, 5, A6))) {
            s->h = 0.25 * h;
            s->n_rejected++;
            continue;
        }
        for (i = 0; i < n; i++) {
            s->y_stage6[i] = s->y_new[i];  /* stage 6 was evaluated here, at t + h */
            s->y_new[i] = y[i] + h * (b1 * s->k[0][i] + b3 * s->k[2][i] + b4 * s->k[3][i] +
                                      b5 * s->k[4][i] + b6 * s->k[5][i]);
        }
        if ((status = f(ctx, t + h, s->y_new, s->k[6]))) {
            s->h = 0.25 * h;
            s->n_rejected++;
            continue;
        }
        status = 0;

        for (i = 0; i < n; i++) {
            double sc = s->atol + s->rtol * fmax(fabs(y[i]), fabs(s->y_new[i]));
            double e = s->weight[i] * h *
                       (e1 * s->k[0][i] + e3 * s->k[2][i] + e4 * s->k[3][i] +
                        e5 * s->k[4][i] + e6 * s->k[5][i] + e7 * s->k[6][i]) / sc;
            err += e * e;
        }
        err = sqrt(err / n);

        fac = err > 0.0 ? 0.9 * pow(err, -0.2) : 5.0;
        fac = fmin(5.0, fmax(0.2, fac));
        /* Stability: stages 6 and 7 are both at t + h, so
         * rho = |k7 - k6| / |y7 - y6| estimates the Jacobian's spectral radius
         * (Hairer & Wanner, DOPRI5). Steps beyond ~3.3 / rho leave the method's
         * stability region: in a steady state the error estimate cannot see that
         * until rounding noise has grown to the tolerance, so cap the next step. */
        {
            double num = 0.0, den = 0.0;
            for (i = 0; i < n; i++) {
                double dk = s->weight[i] * (s->k[6][i] - s->k[5][i]);
                double dy = s->weight[i] * (s->y_new[i] - s->y_stage6[i]);
                num += dk * dk;
                den += dy * dy;
            }
            if (den > 0.0 && num > 0.0) {
                double h_stable = 3.0 / sqrt(num / den);
                if (h * fac > h_stable) fac = fmax(h_stable / h, 0.2);
            }
        }
        if (err <= 1.0) {
            t = last ? t1 : t + h;
            solver_accept(s, y, s->k[0], s->k[6], h, fac, last);  /* FSAL: k7 is k1 */
        } else {
            s->h = h * fmin(1.0, fac);
            s->n_rejected++;
        }
    }
    s->t = t1;
    return 0;
}
