/*
 * Ramped references, shared by every model whose ModelData has the inputs u,
 * u_PV, chi, w_PV, the parameter T_ramp and the ramp fields of config.h (the
 * references R_U.., R_U_PV, R_CHI.. of N_RAMPED), and model_next_kink.
 *
 * A unit's controller does not step its references: every change of u_i, u_PV
 * or chi_i seen at a communication point t moves the reference linearly from
 * its value at t to the new input over T_ramp,
 *   ref(t') = from + (to - from) (t' - t) / T_ramp,  t <= t' <= t + T_ramp.
 * A change during a ramp starts a new ramp from the reference's current value.
 * Switching an FC on ramps its u_i from 0 (its power starts at 0, a start-up);
 * its gain takes the new value at once (a droop with chi_i ramped from 0 would
 * let the angle drift). The PV limit ramps between the limits in effect: from
 * min(ref, w_PV) at the ramp's start to min(u_PV, w_PV) with w_PV as it is
 * (the input held over the step), and is u_PV itself once the ramp is over. A
 * limit above the available power does not bind, and ramping through that part
 * would first delay a curtailment and then apply it faster than T_ramp (the
 * droop units would take the difference). T_ramp = 0 is the paper's step, bit
 * for bit. Reference j: R_U + i the setpoint of unit i, R_U_PV the PV limit,
 * R_CHI + i the gain of unit i.
 */
#include "ramps.h"

#include <float.h>
#include <math.h>

static double *ramped_input(ModelData *m, int j) {
    if (j < R_U_PV) return &m->u[j - R_U];
    if (j == R_U_PV) return &m->u_PV;
    return &m->chi[j - R_CHI];
}

static double ramp_value(const ModelData *m, int j, double t) {
    double frac, aim;
    if (!(m->T_ramp > 0.0) || t >= m->ramp_t0[j] + m->T_ramp) return m->ramp_to[j];
    frac = (t - m->ramp_t0[j]) / m->T_ramp;
    if (frac < 0.0) frac = 0.0;
    /* the PV limit heads for the limit in effect now, so that the limit in
     * effect, min(ref, w_PV), is continuous where the ramp ends */
    aim = j == R_U_PV ? fmin(m->ramp_to[j], m->w_PV) : m->ramp_to[j];
    return m->ramp_from[j] + (aim - m->ramp_from[j]) * frac;
}

void refs_at(const ModelData *m, double t, Refs *r) {
    int j;
    for (j = 0; j < N_RAMPED; j++) r->v[j] = ramp_value(m, j, t);
}

/* Every reference at its input, no ramp under way (start, reset). */
void ramps_settle(ModelData *m) {
    int j;
    for (j = 0; j < N_RAMPED; j++) {
        m->ramp_to[j] = m->ramp_from[j] = *ramped_input(m, j);
        m->ramp_t0[j] = -DBL_MAX;
    }
}

static void ramp_start(ModelData *m, int j, double from, double t) {
    m->ramp_to[j] = *ramped_input(m, j);
    m->ramp_from[j] = j == R_U_PV ? fmin(from, m->w_PV) : from;  /* the limit in effect */
    m->ramp_t0[j] = t;
}

void ramps_follow_inputs(ModelData *m, double t) {
    int j;
    for (j = 0; j < N_RAMPED; j++)
        if (*ramped_input(m, j) != m->ramp_to[j]) ramp_start(m, j, ramp_value(m, j, t), t);
}

void ramps_start_up(ModelData *m, int i, double t) {
    if (i < 0 || i >= N_UNITS) return;      /* unit i: model_event starts up FCs only */
    ramp_start(m, R_U + i, 0.0, t);          /* start-up from 0 */
    ramp_start(m, R_CHI + i, m->chi[i], t);  /* the gain at once */
}

double model_next_kink(const ModelData *m, double t, double t1) {
    /* a kink closer than this to either end is no kink worth a solver call */
    const double eps = 1e-9 * fmax(1.0, fabs(t1));
    double next = t1;
    int j;
    if (!(m->T_ramp > 0.0)) return t1;
    for (j = 0; j < N_RAMPED; j++) {
        const double end = m->ramp_t0[j] + m->T_ramp;
        if (end > t + eps && end < next - eps) next = end;
    }
    return next;
}
