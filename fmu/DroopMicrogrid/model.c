/*
 * Droop-controlled standalone microgrid: variable table and equations (the
 * physics only; constants live in config.h, the FMI layer in src/).
 *
 * Two grid-forming droop units i in {F, B} (fuel cell, battery) behind
 * coupling reactances X_i feed the point of common coupling (PCC), where the
 * grid-following PV unit and the load connect (droop law (7a), filter (7b)). Angles live in
 * a frame rotating at the reference frequency omega_d, so the frequency
 * deviation of unit i is -dtheta_i/dt.
 *
 *   droop (7a)      dtheta_i/dt = -chi_i (pm_i - u_i + xi_i^up + xi_i^lo)
 *   filter (7b)     tau_i dpm_i/dt = -pm_i + p_i
 *   network         p_i = (V_i V_0 / X_i) sin(theta_i - theta_0)
 *   PCC balance     sum_i p_i = P = w_L - p_PV (no inertia at the PCC):
 *                   with R e^{j psi} = sum_i (V_i V_0 / X_i) e^{j theta_i},
 *                   theta_0 = psi - asin(P / R); |P| >= R is loss of synchronism
 *   PV lag          tau_PV dp_PV/dt = -p_PV + min(u_PV, w_PV)
 *   battery         dx/dt = -p_B / 3600        (x in pu h, p_B > 0 discharges)
 *
 * Limiters (a unit's own control). xi_i^up >= 0 and xi_i^lo <= 0 lower or
 * raise the unit's effective setpoint:
 *   dxi^up/dt = k_lim max(pm - p_max_eff, -xi^up),
 *   dxi^lo/dt = k_lim min(pm - p_min_eff, -xi^lo).
 * Stable iff k_lim tau_i < 1 (see model_initialize); default 0.5 1/s.
 * In steady state a saturated unit sits exactly on its limit, the other unit
 * picks up the rest, and a released limiter decays back to zero. The
 * battery's energy limits enter as a continuous ramp of its power limits over
 * the band x_band next to x_min and x_max (no discharge at x_min, no charge at
 * x_max). Inside the band these limits are also hard: a battery whose network
 * power would pass them is held on them and the FC carries the rest, so x never
 * leaves [x_min, x_max] (the PI limiter alone lags and let x settle above
 * x_max); while held, its angle follows the FC's unless its droop turns back.
 * What neither unit can take is shed load (p_shed) or extra PV
 * curtailment (p_curt), computed algebraically from the units' capacity.
 */
#include "model.h"

#include <float.h>
#include <math.h>
#include <stdio.h>

#define VAR(vr, name, type, kind, field, lo, hi) \
    {vr, name, type, kind, offsetof(ModelData, field), lo, hi}

const VarInfo model_variables[] = {
    VAR(vr_u_F, "u_F", T_REAL, K_INPUT, u_F, -10.0, 10.0),
    VAR(vr_u_B, "u_B", T_REAL, K_INPUT, u_B, -10.0, 10.0),
    VAR(vr_u_PV, "u_PV", T_REAL, K_INPUT, u_PV, 0.0, 100.0),
    VAR(vr_chi_F, "chi_F", T_REAL, K_INPUT, chi_F, 0.0, 100.0),
    VAR(vr_chi_B, "chi_B", T_REAL, K_INPUT, chi_B, 1e-6, 100.0),
    VAR(vr_w_PV, "w_PV", T_REAL, K_INPUT, w_PV, 0.0, 100.0),
    VAR(vr_w_L, "w_L", T_REAL, K_INPUT, w_L, 0.0, 100.0),
    VAR(vr_delta_F, "delta_F", T_BOOLEAN, K_INPUT, delta_F, 0.0, 1.0),
    VAR(vr_tau_F, "tau_F", T_REAL, K_PARAMETER, tau_F, 1e-3, 100.0),
    VAR(vr_tau_B, "tau_B", T_REAL, K_PARAMETER, tau_B, 1e-3, 100.0),
    VAR(vr_tau_PV, "tau_PV", T_REAL, K_PARAMETER, tau_PV, 1e-3, 100.0),
    VAR(vr_X_F, "X_F", T_REAL, K_PARAMETER, X_F, 1e-3, 10.0),
    VAR(vr_X_B, "X_B", T_REAL, K_PARAMETER, X_B, 1e-3, 10.0),
    VAR(vr_V_F, "V_F", T_REAL, K_PARAMETER, V_F, 0.5, 1.5),
    VAR(vr_V_B, "V_B", T_REAL, K_PARAMETER, V_B, 0.5, 1.5),
    VAR(vr_V_0, "V_0", T_REAL, K_PARAMETER, V_0, 0.5, 1.5),
    VAR(vr_x_0, "x_0", T_REAL, K_PARAMETER, x_0, 0.0, 1000.0),
    VAR(vr_x_min, "x_min", T_REAL, K_PARAMETER, x_min, 0.0, 1000.0),
    VAR(vr_x_max, "x_max", T_REAL, K_PARAMETER, x_max, 0.0, 1000.0),
    VAR(vr_x_band, "x_band", T_REAL, K_PARAMETER, x_band, 1e-6, 1.0),
    VAR(vr_p_F_min, "p_F_min", T_REAL, K_PARAMETER, p_F_min, 0.0, 100.0),
    VAR(vr_p_F_max, "p_F_max", T_REAL, K_PARAMETER, p_F_max, 0.0, 100.0),
    VAR(vr_p_B_min, "p_B_min", T_REAL, K_PARAMETER, p_B_min, -100.0, 0.0),
    VAR(vr_p_B_max, "p_B_max", T_REAL, K_PARAMETER, p_B_max, 0.0, 100.0),
    VAR(vr_k_lim, "k_lim", T_REAL, K_PARAMETER, k_lim, 1e-3, 1000.0),
    VAR(vr_rtol, "rtol", T_REAL, K_PARAMETER, rtol, 1e-14, 1e-2),
    VAR(vr_atol, "atol", T_REAL, K_PARAMETER, atol, 1e-16, 1e-2),
    VAR(vr_h_max, "h_max", T_REAL, K_PARAMETER, h_max, 1e-4, 1800.0),
    VAR(vr_T_ramp, "T_ramp", T_REAL, K_PARAMETER, T_ramp, 0.0, 1800.0),
    VAR(vr_p_F, "p_F", T_REAL, K_OUTPUT, p_F, 0, 0),
    VAR(vr_p_B, "p_B", T_REAL, K_OUTPUT, p_B, 0, 0),
    VAR(vr_p_PV, "p_PV", T_REAL, K_OUTPUT, p_PV, 0, 0),
    VAR(vr_pm_F, "pm_F", T_REAL, K_OUTPUT, pm_F, 0, 0),
    VAR(vr_pm_B, "pm_B", T_REAL, K_OUTPUT, pm_B, 0, 0),
    VAR(vr_mu, "mu", T_REAL, K_OUTPUT, mu, 0, 0),
    VAR(vr_mu_F, "mu_F", T_REAL, K_OUTPUT, mu_F, 0, 0),
    VAR(vr_mu_B, "mu_B", T_REAL, K_OUTPUT, mu_B, 0, 0),
    VAR(vr_x, "x", T_REAL, K_OUTPUT, x, 0, 0),
    VAR(vr_E_F, "E_F", T_REAL, K_OUTPUT, E_F, 0, 0),
    VAR(vr_E_B, "E_B", T_REAL, K_OUTPUT, E_B, 0, 0),
    VAR(vr_E_PV, "E_PV", T_REAL, K_OUTPUT, E_PV, 0, 0),
    VAR(vr_E_L, "E_L", T_REAL, K_OUTPUT, E_L, 0, 0),
    VAR(vr_E_shed, "E_shed", T_REAL, K_OUTPUT, E_shed, 0, 0),
    VAR(vr_E_curt, "E_curt", T_REAL, K_OUTPUT, E_curt, 0, 0),
    VAR(vr_p_shed, "p_shed", T_REAL, K_OUTPUT, p_shed, 0, 0),
    VAR(vr_p_curt, "p_curt", T_REAL, K_OUTPUT, p_curt, 0, 0),
    VAR(vr_theta_0, "theta_0", T_REAL, K_OUTPUT, theta_0, 0, 0),
    VAR(vr_u_F_ref, "u_F_ref", T_REAL, K_OUTPUT, u_F_ref, 0, 0),
    VAR(vr_u_B_ref, "u_B_ref", T_REAL, K_OUTPUT, u_B_ref, 0, 0),
    VAR(vr_u_PV_ref, "u_PV_ref", T_REAL, K_OUTPUT, u_PV_ref, 0, 0),
    VAR(vr_chi_F_ref, "chi_F_ref", T_REAL, K_OUTPUT, chi_F_ref, 0, 0),
    VAR(vr_chi_B_ref, "chi_B_ref", T_REAL, K_OUTPUT, chi_B_ref, 0, 0),
    VAR(vr_lim_F, "lim_F", T_BOOLEAN, K_OUTPUT, lim_F, 0, 0),
    VAR(vr_lim_B, "lim_B", T_BOOLEAN, K_OUTPUT, lim_B, 0, 0),
    VAR(vr_lim_soc, "lim_soc", T_BOOLEAN, K_OUTPUT, lim_soc, 0, 0),
    VAR(vr_shedding, "shedding", T_BOOLEAN, K_OUTPUT, shedding, 0, 0),
    VAR(vr_n_steps, "n_steps", T_INTEGER, K_OUTPUT, n_steps, 0, 0),
};

/* theta_B only carries the absolute phase (output theta_0): the powers depend
 * on angle differences alone, so its error is not controlled. */
const double model_error_weights[N_STATES] = {
    1, 0, 1, 1, 1, 1, 1, 1, 1, 1, 1, 1, 1, 1, 1, 1,
};

const size_t model_n_variables = sizeof(model_variables) / sizeof(model_variables[0]);

/* -- ramped references ---------------------------------------------------------
 * A unit's controller does not step its references: every change of u_F, u_B,
 * u_PV, chi_F or chi_B seen at a communication point t moves the reference
 * linearly from its value at t to the new input over T_ramp,
 *   ref(t') = from + (to - from) (t' - t) / T_ramp,  t <= t' <= t + T_ramp.
 * A change during a ramp starts a new ramp from the reference's current value.
 * Switching the FC on ramps u_F from 0 (its power starts at 0, a start-up); its
 * gain takes the new value at once (a droop with chi_F ramped from 0 would let
 * the angle drift). The PV limit ramps between the limits in effect: from
 * min(ref, w_PV) at the ramp's start to min(u_PV, w_PV) with w_PV as it is
 * (the input held over the step), and is u_PV itself once the ramp is over. A
 * limit above the available power does not bind, and ramping through that part
 * would first delay a curtailment and then apply it faster than T_ramp (the
 * droop units would take the difference). T_ramp = 0 is the paper's step, bit
 * for bit. */
typedef struct { double v[N_RAMPED]; } Refs;

static double *ramped_input(ModelData *m, int j) {
    switch (j) {
    case R_U_F: return &m->u_F;
    case R_U_B: return &m->u_B;
    case R_U_PV: return &m->u_PV;
    case R_CHI_F: return &m->chi_F;
    default: return &m->chi_B;
    }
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

static void refs_at(const ModelData *m, double t, Refs *r) {
    int j;
    for (j = 0; j < N_RAMPED; j++) r->v[j] = ramp_value(m, j, t);
}

/* Every reference at its input, no ramp under way (start, reset). */
static void ramps_settle(ModelData *m) {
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

void model_set_defaults(ModelData *m) {
    m->tau_F = DEFAULT_TAU; m->tau_B = DEFAULT_TAU; m->tau_PV = DEFAULT_TAU_PV;
    m->X_F = DEFAULT_X; m->X_B = DEFAULT_X;
    m->V_F = DEFAULT_V; m->V_B = DEFAULT_V; m->V_0 = DEFAULT_V;
    m->x_0 = DEFAULT_X_0; m->x_min = DEFAULT_X_MIN; m->x_max = DEFAULT_X_MAX;
    m->x_band = DEFAULT_X_BAND;
    m->p_F_min = DEFAULT_P_F_MIN; m->p_F_max = DEFAULT_P_F_MAX;
    m->p_B_min = DEFAULT_P_B_MIN; m->p_B_max = DEFAULT_P_B_MAX;
    m->k_lim = DEFAULT_K_LIM;
    m->rtol = DEFAULT_RTOL; m->atol = DEFAULT_ATOL; m->h_max = DEFAULT_H_MAX;
    m->T_ramp = DEFAULT_T_RAMP;
    m->u_F = 0.0; m->u_B = 0.0; m->u_PV = 0.0;
    m->chi_F = DEFAULT_CHI; m->chi_B = DEFAULT_CHI;
    m->w_PV = 0.0; m->w_L = 0.0;
    m->delta_F = 0;
    m->fc_on = 0;
    ramps_settle(m);
}


static double clamp01(double v) { return v < 0.0 ? 0.0 : (v > 1.0 ? 1.0 : v); }

/* Everything algebraic that follows from the states at one instant. */
typedef struct {
    double a_F, a_B;              /* V_i V_0 / X_i, zero for a disconnected unit */
    double pmax_F, pmin_F, pmax_B, pmin_B;  /* effective power limits */
    double dpmax_B, dpmin_B;      /* their time derivatives through x */
    double P, dP;                 /* power the grid-forming units carry */
    double p_shed, p_curt;
    double R, sin_t0, cos_t0;  /* PCC angle theta_0' relative to theta_B */
    double p_F, p_B;
    double p_B_net;               /* battery power the network alone would give */
    int pinned;                   /* -1 / +1: battery held at its charge / discharge
                                     energy limit, 0: not */
} Algebra;

/* Network solution and balance. Returns MODEL_LOSS_OF_SYNC when |P| >= R. */
static int algebra(const ModelData *m, const Refs *r, const double *s, double dx, Algebra *a) {
    const double ramp_lo = (s[S_X] - m->x_min) / m->x_band;
    const double ramp_hi = (m->x_max - s[S_X]) / m->x_band;
    const double p_pv = s[S_PV];
    const double demand = m->w_L - p_pv;
    double cap_max, cap_min, Zr, Zi;

    a->a_F = m->fc_on ? m->V_F * m->V_0 / m->X_F : 0.0;
    a->a_B = m->V_B * m->V_0 / m->X_B;
    a->pmax_F = m->fc_on ? m->p_F_max : 0.0;
    a->pmin_F = m->fc_on ? m->p_F_min : 0.0;
    a->pmax_B = m->p_B_max * clamp01(ramp_lo);
    a->pmin_B = m->p_B_min * clamp01(ramp_hi);
    a->dpmax_B = (ramp_lo > 0.0 && ramp_lo < 1.0) ? m->p_B_max * dx / m->x_band : 0.0;
    a->dpmin_B = (ramp_hi > 0.0 && ramp_hi < 1.0) ? -m->p_B_min * dx / m->x_band : 0.0;
    cap_max = a->pmax_F + a->pmax_B;
    cap_min = a->pmin_F + a->pmin_B;

    a->p_shed = 0.0; a->p_curt = 0.0;
    if (demand > cap_max) {
        a->p_shed = demand - cap_max;
        a->P = cap_max;
        a->dP = a->dpmax_B;
    } else if (demand < cap_min) {
        a->p_curt = cap_min - demand;
        if (a->p_curt < p_pv) {
            a->P = cap_min;
            a->dP = a->dpmin_B;
        } else {  /* no PV left to curtail: the units are pushed below their minimum */
            a->p_curt = p_pv > 0.0 ? p_pv : 0.0;
            a->P = demand + a->p_curt;
            a->dP = 0.0;
        }
    } else {
        a->P = demand;
        a->dP = -(fmin(r->v[R_U_PV], m->w_PV) - p_pv) / m->tau_PV;
    }

    /* In the battery's frame, Z e^{-j theta_B} = a_F e^{j phi_F} + a_B = R e^{j psi}
     * and theta_0' = psi - beta with sin(beta) = P/R. The powers need only
     * sin and cos of theta_0', which follow without inverse trigonometry:
     *   sin theta_0' = (Zi c - Zr q) / R,  cos theta_0' = (Zr c + Zi q) / R,
     * with q = P/R and c = sqrt(1 - q^2). */
    {
        const double sphi = sin(s[S_PHI_F]), cphi = cos(s[S_PHI_F]);
        double q, c, st0, ct0;
        Zr = a->a_F * cphi + a->a_B;
        Zi = a->a_F * sphi;
        a->R = sqrt(Zr * Zr + Zi * Zi);
        if (!(fabs(a->P) < a->R)) return MODEL_LOSS_OF_SYNC;
        q = a->P / a->R;
        c = sqrt(1.0 - q * q);
        st0 = (Zi * c - Zr * q) / a->R;
        ct0 = (Zr * c + Zi * q) / a->R;
        a->p_B = -a->a_B * st0;
        a->p_F = a->a_F * (sphi * ct0 - cphi * st0);  /* sin(phi_F - theta_0') */
        a->sin_t0 = st0;
        a->cos_t0 = ct0;
        a->p_B_net = a->p_B;
        a->pinned = 0;
        /* Energy limits are hard: inside the SoC band the battery cannot charge
         * beyond pmin_B(x) nor discharge beyond pmax_B(x), both zero at the
         * bound, so x never leaves [x_min, x_max]. A battery at that limit
         * injects exactly the limit and the FC carries the rest, which fixes the
         * PCC angle through the FC: sin(phi_F - theta_0') = (P - p_B) / a_F. */
        if (m->fc_on && ((ramp_hi < 1.0 && a->p_B < a->pmin_B) ||
                         (ramp_lo < 1.0 && a->p_B > a->pmax_B))) {
            const double b = a->p_B < a->pmin_B ? a->pmin_B : a->pmax_B;
            const double qF = (a->P - b) / a->a_F;
            double cF;
            if (!(fabs(qF) < 1.0)) return MODEL_LOSS_OF_SYNC;
            cF = sqrt(1.0 - qF * qF);
            a->pinned = a->p_B < a->pmin_B ? -1 : 1;
            a->sin_t0 = sphi * cF - cphi * qF;   /* theta_0' = phi_F - asin(qF) */
            a->cos_t0 = cphi * cF + sphi * qF;
            a->p_B = b;
            a->p_F = a->P - b;
        }
    }
    return MODEL_OK;
}

/* State derivatives. The ramp derivatives (dP) only feed the PCC frequency
 * output, so they are left at zero here (dx = 0 in algebra()). */
static int evaluate(const ModelData *m, const Refs *r, const double *s, double *ds,
                    Algebra *a) {
    int status = algebra(m, r, s, 0.0, a);
    const double dx = -a->p_B / 3600.0;
    if (status != MODEL_OK) return status;

    ds[S_THETA_B] = -r->v[R_CHI_B] * (s[S_PM_B] - r->v[R_U_B] + s[S_XI_B_UP] + s[S_XI_B_LO]);
    if (m->fc_on) {
        ds[S_PHI_F] = -r->v[R_CHI_F] * (s[S_PM_F] - r->v[R_U_F] + s[S_XI_F_UP] + s[S_XI_F_LO]) -
                      ds[S_THETA_B];
        ds[S_PM_F] = (a->p_F - s[S_PM_F]) / m->tau_F;
        ds[S_XI_F_UP] = m->k_lim * fmax(s[S_PM_F] - a->pmax_F, -s[S_XI_F_UP]);
        ds[S_XI_F_LO] = m->k_lim * fmin(s[S_PM_F] - a->pmin_F, -s[S_XI_F_LO]);
    } else {
        ds[S_PHI_F] = 0.0; ds[S_PM_F] = 0.0; ds[S_XI_F_UP] = 0.0; ds[S_XI_F_LO] = 0.0;
    }
    ds[S_PM_B] = (a->p_B - s[S_PM_B]) / m->tau_B;
    ds[S_XI_B_UP] = m->k_lim * fmax(s[S_PM_B] - a->pmax_B, -s[S_XI_B_UP]);
    ds[S_XI_B_LO] = m->k_lim * fmin(s[S_PM_B] - a->pmin_B, -s[S_XI_B_LO]);
    /* A battery held on an energy limit stops moving further past it (phi_F
     * growing means less battery power): over the first PIN_DEPTH pu past the
     * limit its angle is drawn in to follow the FC's, so it keeps synchronism
     * without a discontinuity in the right-hand side. It leaves the limit as
     * soon as its droop turns back. */
    if ((a->pinned < 0 && ds[S_PHI_F] > 0.0) || (a->pinned > 0 && ds[S_PHI_F] < 0.0)) {
        const double held = clamp01(fabs(a->p_B_net - a->p_B) / PIN_DEPTH);
        ds[S_THETA_B] += held * ds[S_PHI_F];
        ds[S_PHI_F] -= held * ds[S_PHI_F];
    }
    ds[S_PV] = (fmin(r->v[R_U_PV], m->w_PV) - s[S_PV]) / m->tau_PV;
    ds[S_X] = dx;
    ds[S_E_F] = a->p_F / 3600.0;
    ds[S_E_B] = a->p_B / 3600.0;
    ds[S_E_PV] = (s[S_PV] - a->p_curt) / 3600.0;
    ds[S_E_L] = m->w_L / 3600.0;
    ds[S_E_SHED] = a->p_shed / 3600.0;
    ds[S_E_CURT] = a->p_curt / 3600.0;
    return MODEL_OK;
}

int model_derivatives(void *m, double t, const double *s, double *ds) {
    Algebra a;
    Refs r;
    refs_at((const ModelData *)m, t, &r);
    return evaluate((const ModelData *)m, &r, s, ds, &a);
}

int model_explain(const ModelData *m, double t, const double *s, char *msg, size_t len) {
    double ds[N_STATES];
    Algebra a;
    Refs r;
    int status;
    refs_at(m, t, &r);
    status = evaluate(m, &r, s, ds, &a);
    if (status == MODEL_LOSS_OF_SYNC)
        snprintf(msg, len,
                 "loss of synchronism at t = %.6g s: the units must carry |P| = %.6g pu "
                 "(w_L = %.6g, p_PV = %.6g) but the network can transfer at most R = %.6g pu "
                 "(theta_F - theta_B = %.6g rad, FC %s)",
                 t, fabs(a.P), m->w_L, s[S_PV] - a.p_curt, a.R, s[S_PHI_F],
                 m->fc_on ? "on" : "off");
    else if (status != MODEL_OK)
        snprintf(msg, len, "model error %d at t = %.6g s", status, t);
    return status;
}

int model_outputs(ModelData *m, double t, char *msg, size_t len) {
    double ds[N_STATES];
    Algebra a;
    const double *s = m->s;
    double dZr, dZi, Zr, Zi, dR, dpsi, q, dq;
    Refs r;
    int status;
    refs_at(m, t, &r);
    status = evaluate(m, &r, s, ds, &a);

    if (status != MODEL_OK) return model_explain(m, t, s, msg, len);
    algebra(m, &r, s, ds[S_X], &a);  /* again, now with dP through the SoC ramp */
    /* PCC frequency: d theta_0/dt = d theta_B/dt + d theta_0'/dt with
     * theta_0' = psi - asin(P/R) in the battery's frame (see algebra()). */
    Zr = a.a_F * cos(s[S_PHI_F]) + a.a_B;
    Zi = a.a_F * sin(s[S_PHI_F]);
    dZr = -a.a_F * sin(s[S_PHI_F]) * ds[S_PHI_F];
    dZi = a.a_F * cos(s[S_PHI_F]) * ds[S_PHI_F];
    dR = (Zr * dZr + Zi * dZi) / a.R;
    dpsi = (Zr * dZi - Zi * dZr) / (a.R * a.R);
    q = a.P / a.R;
    dq = (a.dP * a.R - a.P * dR) / (a.R * a.R);

    m->mu = -(ds[S_THETA_B] + dpsi - dq / sqrt(1.0 - q * q));
    if (a.pinned) {  /* theta_0' = phi_F - asin((P - p_B) / a_F), p_B on its limit */
        const double db = a.pinned < 0 ? a.dpmin_B : a.dpmax_B;
        const double qF = (a.P - a.p_B) / a.a_F;
        m->mu = -(ds[S_THETA_B] + ds[S_PHI_F] - (a.dP - db) / a.a_F / sqrt(1.0 - qF * qF));
    }
    m->mu_F = m->fc_on ? -(ds[S_PHI_F] + ds[S_THETA_B]) : 0.0;
    m->mu_B = -ds[S_THETA_B];
    m->theta_0 = s[S_THETA_B] + atan2(a.sin_t0, a.cos_t0);
    m->p_F = a.p_F;
    m->p_B = a.p_B;
    m->p_PV = s[S_PV] - a.p_curt;
    m->p_shed = a.p_shed;
    m->p_curt = a.p_curt;
    m->pm_F = s[S_PM_F];
    m->pm_B = s[S_PM_B];
    m->x = s[S_X];
    m->E_F = s[S_E_F]; m->E_B = s[S_E_B]; m->E_PV = s[S_E_PV]; m->E_L = s[S_E_L];
    m->E_shed = s[S_E_SHED]; m->E_curt = s[S_E_CURT];
    m->u_F_ref = r.v[R_U_F]; m->u_B_ref = r.v[R_U_B]; m->u_PV_ref = r.v[R_U_PV];
    m->chi_F_ref = r.v[R_CHI_F]; m->chi_B_ref = r.v[R_CHI_B];
    /* at a limit: the limiter acts, or shedding/extra curtailment holds every
     * connected unit exactly at its limit (then no limiter needs to integrate) */
    m->lim_F = m->fc_on && (s[S_XI_F_UP] > LIMITER_ACTIVE || s[S_XI_F_LO] < -LIMITER_ACTIVE ||
                            a.p_shed > 0.0 || a.p_curt > 0.0);
    m->lim_B = s[S_XI_B_UP] > LIMITER_ACTIVE || s[S_XI_B_LO] < -LIMITER_ACTIVE || a.pinned || a.p_shed > 0.0 ||
               a.p_curt > 0.0;
    m->lim_soc = (s[S_X] - m->x_min) < m->x_band || (m->x_max - s[S_X]) < m->x_band;
    m->shedding = a.p_shed > 0.0 || a.p_curt > 0.0;
    return MODEL_OK;
}

/* Connecting the FC: a synchronizing breaker closes at zero angle difference,
 * so p_F = 0 at the instant of connection and the network solution does not
 * jump. Disconnecting drops p_F to zero; the battery takes over at once. */
void model_event(ModelData *m, double t) {
    int j;
    /* theta_B only carries the absolute phase: keep it near zero */
    m->s[S_THETA_B] -= 6.283185307179586 * floor(m->s[S_THETA_B] / 6.283185307179586 + 0.5);
    /* a changed input starts a new ramp from where its reference is now */
    for (j = 0; j < N_RAMPED; j++)
        if (*ramped_input(m, j) != m->ramp_to[j]) ramp_start(m, j, ramp_value(m, j, t), t);
    if (m->delta_F && !m->fc_on) {
        Algebra a;
        Refs r;
        refs_at(m, t, &r);
        if (algebra(m, &r, m->s, 0.0, &a) == MODEL_OK)
            m->s[S_PHI_F] = atan2(a.sin_t0, a.cos_t0);
        m->s[S_PM_F] = 0.0; m->s[S_XI_F_UP] = 0.0; m->s[S_XI_F_LO] = 0.0;
        m->fc_on = 1;
        ramp_start(m, R_U_F, 0.0, t);                        /* start-up from 0 */
        ramp_start(m, R_CHI_F, m->chi_F, t);                 /* the gain at once */
    } else if (!m->delta_F && m->fc_on) {
        m->fc_on = 0;
        m->s[S_PM_F] = 0.0; m->s[S_XI_F_UP] = 0.0; m->s[S_XI_F_LO] = 0.0;
    }
}

int model_initialize(ModelData *m, char *msg, size_t len) {
    double inv_sum, mu, p_F = 0.0, p_B, P;
    int i;

    if (!(m->x_min < m->x_max)) {
        snprintf(msg, len, "x_min = %g must be below x_max = %g", m->x_min, m->x_max);
        return MODEL_BAD_PARAMETERS;
    }
    if (!(m->x_0 >= m->x_min && m->x_0 <= m->x_max)) {
        snprintf(msg, len, "x_0 = %g must lie in [x_min, x_max] = [%g, %g]", m->x_0, m->x_min, m->x_max);
        return MODEL_BAD_PARAMETERS;
    }
    /* A limiter is a PI loop around the droop: for one unit against a stiff
     * grid the characteristic polynomial is tau s^3 + s^2 + a chi s + a chi k_lim
     * (a = V_i V_0 / X_i), which Routh-Hurwitz makes stable iff k_lim tau < 1. */
    if (!(m->k_lim * fmax(m->tau_F, m->tau_B) < 1.0)) {
        snprintf(msg, len, "k_lim = %g must be below 1/max(tau_F, tau_B) = %g 1/s for the "
                 "power limiters to be stable", m->k_lim, 1.0 / fmax(m->tau_F, m->tau_B));
        return MODEL_BAD_PARAMETERS;
    }
    if (!(m->p_F_min <= m->p_F_max)) {
        snprintf(msg, len, "p_F_min = %g must not exceed p_F_max = %g", m->p_F_min, m->p_F_max);
        return MODEL_BAD_PARAMETERS;
    }
    for (i = 0; i < N_STATES; i++) m->s[i] = 0.0;
    m->s[S_X] = m->x_0;
    m->s[S_PV] = fmin(m->u_PV, m->w_PV);
    m->fc_on = m->delta_F;
    ramps_settle(m);  /* the start is a synchronized steady state: no ramp */

    /* synchronized steady state, eq. (8)-(9): mu = (P - sum u_i) / sum 1/chi_i */
    P = m->w_L - m->s[S_PV];
    if (m->fc_on && !(m->chi_F > 0.0)) {
        snprintf(msg, len, "chi_F = %g must be positive while the FC is on", m->chi_F);
        return MODEL_BAD_PARAMETERS;
    }
    inv_sum = 1.0 / m->chi_B + (m->fc_on ? 1.0 / m->chi_F : 0.0);
    mu = (P - m->u_B - (m->fc_on ? m->u_F : 0.0)) / inv_sum;
    p_B = m->u_B + mu / m->chi_B;
    if (m->fc_on) p_F = m->u_F + mu / m->chi_F;

    if (fabs(p_B) >= m->V_B * m->V_0 / m->X_B ||
        (m->fc_on && fabs(p_F) >= m->V_F * m->V_0 / m->X_F)) {
        snprintf(msg, len, "no synchronized start: p_B = %g, p_F = %g exceed what the coupling "
                 "reactances can carry", p_B, p_F);
        return MODEL_LOSS_OF_SYNC;
    }
    m->s[S_THETA_B] = asin(p_B * m->X_B / (m->V_B * m->V_0));  /* theta_0 = 0 */
    m->s[S_PHI_F] = m->fc_on ? asin(p_F * m->X_F / (m->V_F * m->V_0)) - m->s[S_THETA_B] : 0.0;
    m->s[S_PM_B] = p_B;
    m->s[S_PM_F] = p_F;
    m->n_steps = 0;
    return model_outputs(m, 0.0, msg, len);
}
