/*
 * Droop-controlled standalone microgrid: equations (the physics only; the
 * topology, the variable table and every constant live in config.h, the FMI
 * layer in src/).
 *
 * N_FC fuel cells and N_BAT batteries, the grid-forming droop units i (in the
 * topology's order; each unit's role, switched or storage, is data: config.h's
 * UNIT_SWITCH and UNIT_STORE), each behind its own coupling reactance
 * X_i, feed the point of common coupling (PCC), where the grid-following PV
 * unit and the load connect (droop law (7a), filter (7b)). Angles live in a
 * frame rotating at the reference frequency omega_d, so the frequency
 * deviation of unit i is -dtheta_i/dt.
 *
 *   droop (7a)      dtheta_i/dt = -chi_i (pm_i - u_i + xi_i^up + xi_i^lo)
 *   filter (7b)     tau_i dpm_i/dt = -pm_i + p_i
 *   network         p_i = (V_i V_0 / X_i) sin(theta_i - theta_0)
 *   PCC balance     sum_i p_i = P = w_L - p_PV (no inertia at the PCC):
 *                   with R e^{j psi} = sum_i (V_i V_0 / X_i) e^{j theta_i},
 *                   sum_i p_i = R sin(psi - theta_0) for any number of units
 *                   on the one PCC, so theta_0 = psi - asin(P / R) in closed
 *                   form; |P| >= R is loss of synchronism
 *   PV lag          tau_PV dp_PV/dt = -p_PV + min(u_PV, w_PV)
 *   battery b       dx_b/dt = -p_b / 3600      (x in pu h, p_b > 0 discharges)
 *
 * The first battery (REF) carries the absolute angle; every other unit's
 * angle is a state relative to it, phi_i = theta_i - theta_REF: only angle
 * differences set the powers, so the error control sees them directly.
 *
 * Limiters (a unit's own control). xi_i^up >= 0 and xi_i^lo <= 0 lower or
 * raise the unit's effective setpoint:
 *   dxi^up/dt = k_lim max(pm - p_max_eff, -xi^up),
 *   dxi^lo/dt = k_lim min(pm - p_min_eff, -xi^lo).
 * Stable iff k_lim tau_i < 1 (see model_initialize); default 0.5 1/s.
 * In steady state a saturated unit sits exactly on its limit, the other units
 * pick up the rest, and a released limiter decays back to zero. A battery's
 * energy limits enter as a continuous ramp of its power limits over the band
 * x_band next to x_min and x_max (no discharge at x_min, no charge at x_max).
 * Inside the band these limits are also hard: a battery whose network power
 * would pass them is held on them and the other connected units carry the
 * rest, so x never leaves [x_min, x_max] (the PI limiter alone lags and let x
 * settle above x_max); while held, its angle follows that of the first unit
 * not held (its leader) unless its droop turns back. What no unit can take is
 * shed load (p_shed) or extra PV curtailment (p_curt), computed algebraically
 * from the units' capacity.
 */
#include "model.h"
#include "ramps.h"
#include "uptime.h"

#include <float.h>
#include <math.h>
#include <stdio.h>
#include <string.h>

#define VAR(vr, name, type, kind, field, lo, hi) \
    {vr, name, type, kind, offsetof(ModelData, field), lo, hi},

const VarInfo model_variables[] = {MODEL_VARIABLES(VAR)};

/* theta_REF only carries the absolute phase (output theta_0): the powers depend
 * on angle differences alone, so its error is not controlled. */
const double model_error_weights[N_STATES] = ERROR_WEIGHTS;

const size_t model_n_variables = sizeof(model_variables) / sizeof(model_variables[0]);

/* Each unit's role is data of the topology (config.h), not its position: the
 * index of its on/off bit among the switched units and of its state of charge
 * among the storage units (-1: it has none), and the unit of each of those. */
static const int unit_switch[N_UNITS] = UNIT_SWITCH, unit_store[N_UNITS] = UNIT_STORE;
static const int switched_unit[N_FC] = SWITCHED_UNITS, storage_unit[N_BAT] = STORAGE_UNITS;
static int switched(int i) { return unit_switch[i] >= 0; }
static int stores(int i) { return unit_store[i] >= 0; }
static int connected(const ModelData *m, int i) {
    return !switched(i) || m->fc_on[unit_switch[i]];
}

/* The references the droop follows are ramped (T_ramp): src/ramps.c. */

void model_set_defaults(ModelData *m) {
    int i;
    SET_PARAMETER_DEFAULTS(m);
    for (i = 0; i < N_UNITS; i++) { m->u[i] = 0.0; m->chi[i] = DEFAULT_CHI; }
    m->u_PV = 0.0;
    m->w_PV = 0.0; m->w_L = 0.0;
    for (i = 0; i < N_FC; i++) { m->delta[i] = 0; m->fc_on[i] = 0; }
    ramps_settle(m);
}


static double clamp01(double v) { return v < 0.0 ? 0.0 : (v > 1.0 ? 1.0 : v); }

/* Everything algebraic that follows from the states at one instant. */
typedef struct {
    double a[N_UNITS];            /* V_i V_0 / X_i, zero for a disconnected unit */
    double pmax[N_UNITS], pmin[N_UNITS];    /* effective power limits */
    double dpmax[N_UNITS], dpmin[N_UNITS];  /* their time derivatives through x */
    double P, dP;                 /* power the grid-forming units carry */
    double p_shed, p_curt;
    double R, sin_t0, cos_t0;     /* PCC angle theta_0' relative to theta_REF */
    double p[N_UNITS];
    double p_net[N_UNITS];        /* power the network alone would give */
    int pinned[N_UNITS];          /* -1 / +1: battery held at its charge / discharge
                                     energy limit, 0: not */
    int n_pinned, leader;         /* the first unit not held (-1: none held) */
} Algebra;

/* sin and cos of theta_0' = psi - beta, sin(beta) = P/R, for Z = R e^{j psi} =
 * Zr + j Zi, without inverse trigonometry: sin theta_0' = (Zi c - Zr q) / R,
 * cos theta_0' = (Zr c + Zi q) / R with q = P/R and c = sqrt(1 - q^2). */
static void pcc_angle(double Zr, double Zi, double R, double P, double *st, double *ct) {
    const double q = P / R, c = sqrt(1.0 - q * q);
    *st = (Zi * c - Zr * q) / R;
    *ct = (Zr * c + Zi * q) / R;
}

/* The PCC frequency deviation -(d theta_REF/dt + d theta_0'/dt) for theta_0' =
 * psi - asin(P / R) of the phasor Z = Zr + j Zi (rate dZr + j dZi) of the units
 * that set the angle, P their power (rate dP); w_ref = d theta_REF/dt. */
static double pcc_mu(double w_ref, double Zr, double Zi, double dZr, double dZi, double R,
                     double P, double dP) {
    const double dR = (Zr * dZr + Zi * dZi) / R;
    const double dpsi = (Zr * dZi - Zi * dZr) / (R * R);
    const double q = P / R;
    const double dq = (dP * R - P * dR) / (R * R);
    return -(w_ref + dpsi - dq / sqrt(1.0 - q * q));
}

/* Network solution and balance. Returns MODEL_LOSS_OF_SYNC when |P| >= R. */
static int algebra(const ModelData *m, const Refs *r, const double *s, const double *dx,
                   Algebra *a) {
    const double p_pv = s[S_PV];
    const double demand = m->w_L - p_pv;
    double ramp_lo[N_UNITS], ramp_hi[N_UNITS], sphi[N_UNITS], cphi[N_UNITS];
    double cap_max = 0.0, cap_min = 0.0, dcap_max = 0.0, dcap_min = 0.0, Zr = 0.0, Zi = 0.0;
    int i;

    for (i = 0; i < N_UNITS; i++) {
        a->a[i] = connected(m, i) ? m->V[i] * m->V_0 / m->X[i] : 0.0;
        a->dpmax[i] = a->dpmin[i] = 0.0;
        ramp_lo[i] = ramp_hi[i] = 2.0;  /* FCs: outside any SoC band */
        if (switched(i)) {
            a->pmax[i] = m->fc_on[unit_switch[i]] ? m->p_max[i] : 0.0;
            a->pmin[i] = m->fc_on[unit_switch[i]] ? m->p_min[i] : 0.0;
        } else {
            const int b = unit_store[i];
            ramp_lo[i] = (s[S_X + b] - m->x_min[b]) / m->x_band;
            ramp_hi[i] = (m->x_max[b] - s[S_X + b]) / m->x_band;
            a->pmax[i] = m->p_max[i] * clamp01(ramp_lo[i]);
            a->pmin[i] = m->p_min[i] * clamp01(ramp_hi[i]);
            /* dx: the SoC rates (NULL: 0), only for the PCC frequency output */
            if (dx && ramp_lo[i] > 0.0 && ramp_lo[i] < 1.0)
                a->dpmax[i] = m->p_max[i] * dx[b] / m->x_band;
            if (dx && ramp_hi[i] > 0.0 && ramp_hi[i] < 1.0)
                a->dpmin[i] = -m->p_min[i] * dx[b] / m->x_band;
            dcap_max += a->dpmax[i];
            dcap_min += a->dpmin[i];
        }
        cap_max += a->pmax[i];
        cap_min += a->pmin[i];
    }

    a->p_shed = 0.0; a->p_curt = 0.0;
    if (demand > cap_max) {
        a->p_shed = demand - cap_max;
        a->P = cap_max;
        a->dP = dcap_max;
    } else if (demand < cap_min) {
        a->p_curt = cap_min - demand;
        if (a->p_curt < p_pv) {
            a->P = cap_min;
            a->dP = dcap_min;
        } else {  /* no PV left to curtail: the units are pushed below their minimum */
            a->p_curt = p_pv > 0.0 ? p_pv : 0.0;
            a->P = demand + a->p_curt;
            a->dP = 0.0;
        }
    } else {
        a->P = demand;
        a->dP = -(fmin(r->v[R_U_PV], m->w_PV) - p_pv) / m->tau_PV;
    }

    /* In the reference battery's frame, Z e^{-j theta_REF} = sum_i a_i e^{j phi_i}
     * (phi_REF = 0) = R e^{j psi}, and theta_0' = psi - beta with sin(beta) = P/R. */
    for (i = 0; i < N_UNITS; i++) {
        if (i == REF) { sphi[i] = 0.0; cphi[i] = 1.0; Zr += a->a[i]; continue; }
        sphi[i] = sin(s[S_ANG + i]);
        cphi[i] = cos(s[S_ANG + i]);
        Zr += a->a[i] * cphi[i];
        Zi += a->a[i] * sphi[i];
    }
    /* nothing held yet: also what a loss of synchronism below reports */
    for (i = 0; i < N_UNITS; i++) a->pinned[i] = 0;
    a->n_pinned = 0;
    a->leader = -1;
    a->R = sqrt(Zr * Zr + Zi * Zi);
    if (!(fabs(a->P) < a->R)) return MODEL_LOSS_OF_SYNC;
    pcc_angle(Zr, Zi, a->R, a->P, &a->sin_t0, &a->cos_t0);
    for (i = 0; i < N_UNITS; i++) {
        a->p[i] = i == REF ? -a->a[i] * a->sin_t0
                           : a->a[i] * (sphi[i] * a->cos_t0 - cphi[i] * a->sin_t0);
        a->p_net[i] = a->p[i];
    }
    /* Energy limits are hard: inside its SoC band a battery cannot charge beyond
     * pmin(x) nor discharge beyond pmax(x), both zero at the bound, so x never
     * leaves [x_min, x_max]. A battery at that limit injects exactly the limit
     * and the other connected units carry the rest, which fixes the PCC angle
     * through them. Holding one battery moves the angle, so the others are
     * checked again until none passes its limit; at least one connected unit
     * stays free. */
    for (;;) {
        double held = 0.0, Pr, Wr = 0.0, Wi = 0.0, Rr;
        int n_free = 0, k = -1, changed = 0;
        for (i = 0; i < N_UNITS; i++) {
            if (!stores(i) || a->pinned[i]) continue;  /* only storage is held */
            if ((ramp_hi[i] < 1.0 && a->p[i] < a->pmin[i]) ||
                (ramp_lo[i] < 1.0 && a->p[i] > a->pmax[i])) {
                int others = 0, j;
                for (j = 0; j < N_UNITS; j++)
                    others += j != i && connected(m, j) && !a->pinned[j];
                if (!others) continue;
                a->pinned[i] = a->p[i] < a->pmin[i] ? -1 : 1;
                a->n_pinned++;
                changed = 1;
            }
        }
        if (!changed) break;
        for (i = 0; i < N_UNITS; i++) {
            if (a->pinned[i]) {
                a->p[i] = a->pinned[i] < 0 ? a->pmin[i] : a->pmax[i];
                held += a->p[i];
            } else if (connected(m, i)) {
                if (k < 0) k = i;
                n_free++;
                Wr += a->a[i] * cphi[i];
                Wi += a->a[i] * sphi[i];
            }
        }
        a->leader = k;
        Pr = a->P - held;
        if (n_free == 1) {  /* theta_0' = phi_k - asin(qk): unit k carries the rest */
            const double qk = Pr / a->a[k];
            double ck;
            if (!(fabs(qk) < 1.0)) return MODEL_LOSS_OF_SYNC;
            ck = sqrt(1.0 - qk * qk);
            a->sin_t0 = sphi[k] * ck - cphi[k] * qk;
            a->cos_t0 = cphi[k] * ck + sphi[k] * qk;
            a->p[k] = Pr;
        } else {
            Rr = sqrt(Wr * Wr + Wi * Wi);
            if (!(fabs(Pr) < Rr)) return MODEL_LOSS_OF_SYNC;
            pcc_angle(Wr, Wi, Rr, Pr, &a->sin_t0, &a->cos_t0);
            for (i = 0; i < N_UNITS; i++)
                if (!a->pinned[i] && connected(m, i))
                    a->p[i] = i == REF ? -a->a[i] * a->sin_t0
                                       : a->a[i] * (sphi[i] * a->cos_t0 - cphi[i] * a->sin_t0);
        }
        /* a free battery may now pass its own limit: check again */
        for (i = 0; i < N_UNITS; i++)
            if (!a->pinned[i]) a->p_net[i] = a->p[i];
    }
    /* What the network would give a held battery: its power with it free and the
     * other held ones held. With one held, the full solution above; with several,
     * each is solved apart, so that p_net does not depend on the order in which
     * they were found (it reaches the limit exactly where the battery is
     * released, and the follow term of evaluate() stays continuous). */
    if (a->n_pinned > 1) {
        int j;
        for (i = 0; i < N_UNITS; i++) {
            double Wr = 0.0, Wi = 0.0, Pr = a->P, Rr, st, ct;
            if (!a->pinned[i]) continue;
            for (j = 0; j < N_UNITS; j++) {
                if (j != i && a->pinned[j]) { Pr -= a->p[j]; continue; }
                if (!connected(m, j)) continue;
                Wr += a->a[j] * cphi[j];
                Wi += a->a[j] * sphi[j];
            }
            Rr = sqrt(Wr * Wr + Wi * Wi);
            if (!(fabs(Pr) < Rr)) { a->p_net[i] = a->p[i]; continue; }
            pcc_angle(Wr, Wi, Rr, Pr, &st, &ct);
            a->p_net[i] = a->a[i] * (sphi[i] * ct - cphi[i] * st);
        }
    }
    return MODEL_OK;
}

/* State derivatives. The ramp derivatives (dP) only feed the PCC frequency
 * output, so they are left at zero here (no dx in algebra()). */
static int evaluate(const ModelData *m, const Refs *r, const double *s, double *ds,
                    Algebra *a) {
    int status = algebra(m, r, s, NULL, a);
    int i;
    if (status != MODEL_OK) return status;

    ds[S_ANG + REF] = -r->v[R_CHI + REF] * (s[S_PM + REF] - r->v[R_U + REF] +
                                           s[S_XI + 2 * REF] + s[S_XI + 2 * REF + 1]);
    for (i = 0; i < N_UNITS; i++) {
        double *xi_up = &ds[S_XI + 2 * i], *xi_lo = &ds[S_XI + 2 * i + 1];
        if (!connected(m, i)) {
            ds[S_ANG + i] = 0.0; ds[S_PM + i] = 0.0; *xi_up = 0.0; *xi_lo = 0.0;
            continue;
        }
        if (i != REF)
            ds[S_ANG + i] = -r->v[R_CHI + i] * (s[S_PM + i] - r->v[R_U + i] + s[S_XI + 2 * i] +
                                                s[S_XI + 2 * i + 1]) - ds[S_ANG + REF];
        ds[S_PM + i] = (a->p[i] - s[S_PM + i]) / m->tau[i];
        *xi_up = m->k_lim * fmax(s[S_PM + i] - a->pmax[i], -s[S_XI + 2 * i]);
        *xi_lo = m->k_lim * fmin(s[S_PM + i] - a->pmin[i], -s[S_XI + 2 * i + 1]);
    }
    /* A battery held on an energy limit stops moving further past it: over the
     * first PIN_DEPTH pu past the limit its angle is drawn in to follow its
     * leader's (the first unit not held), so it keeps synchronism without a
     * discontinuity in the right-hand side. It leaves the limit as soon as its
     * droop turns back. rho = theta_leader - theta_b growing means less battery
     * power. The reference battery first: drawing it in moves every relative
     * angle with it. */
    if (a->n_pinned) {
        const int k = a->leader;
        if (a->pinned[REF]) {
            const double drho = ds[S_ANG + k];
            if ((a->pinned[REF] < 0 && drho > 0.0) || (a->pinned[REF] > 0 && drho < 0.0)) {
                const double held = clamp01(fabs(a->p_net[REF] - a->p[REF]) / PIN_DEPTH);
                ds[S_ANG + REF] += held * drho;
                for (i = 0; i < N_UNITS; i++)
                    if (i != REF && connected(m, i)) ds[S_ANG + i] -= held * drho;
            }
        }
        for (i = 0; i < N_UNITS; i++) {
            double drho;
            if (i == REF || !a->pinned[i]) continue;
            drho = (k == REF ? 0.0 : ds[S_ANG + k]) - ds[S_ANG + i];
            if ((a->pinned[i] < 0 && drho > 0.0) || (a->pinned[i] > 0 && drho < 0.0))
                ds[S_ANG + i] += clamp01(fabs(a->p_net[i] - a->p[i]) / PIN_DEPTH) * drho;
        }
    }
    ds[S_PV] = (fmin(r->v[R_U_PV], m->w_PV) - s[S_PV]) / m->tau_PV;
    for (i = 0; i < N_BAT; i++) ds[S_X + i] = -a->p[storage_unit[i]] / 3600.0;
    for (i = 0; i < N_UNITS; i++) ds[S_E + i] = a->p[i] / 3600.0;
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
    int status, i, on = 0;
    refs_at(m, t, &r);
    status = evaluate(m, &r, s, ds, &a);
    for (i = 0; i < N_UNITS; i++) on += connected(m, i);
    if (status == MODEL_LOSS_OF_SYNC)
        snprintf(msg, len,
                 "loss of synchronism at t = %.6g s: the units must carry |P| = %.6g pu "
                 "(w_L = %.6g, p_PV = %.6g) but the network can transfer at most R = %.6g pu "
                 "(%d of %d grid-forming units connected, %d held on an energy limit)",
                 t, fabs(a.P), m->w_L, s[S_PV] - a.p_curt, a.R, on, N_UNITS, a.n_pinned);
    else if (status != MODEL_OK)
        snprintf(msg, len, "model error %d at t = %.6g s", status, t);
    return status;
}

int model_outputs(ModelData *m, double t, char *msg, size_t len) {
    double ds[N_STATES];
    Algebra a;
    const double *s = m->s;
    double dZr = 0.0, dZi = 0.0, Zr = 0.0, Zi = 0.0;
    Refs r;
    int status, i;
    refs_at(m, t, &r);
    status = evaluate(m, &r, s, ds, &a);

    if (status != MODEL_OK) return model_explain(m, t, s, msg, len);
    algebra(m, &r, s, &ds[S_X], &a);  /* again, now with dP through the SoC ramps */
    /* PCC frequency: d theta_0/dt = d theta_REF/dt + d theta_0'/dt with
     * theta_0' = psi - asin(P/R) in the reference battery's frame (algebra()).
     * The units that are not held set the angle; for the paper's two units the
     * sums below are the two-term expressions. */
    {
        double Pf = a.P, dPf = a.dP;
        for (i = 0; i < N_UNITS; i++) {
            if (a.pinned[i]) {
                Pf -= a.p[i];
                dPf -= a.pinned[i] < 0 ? a.dpmin[i] : a.dpmax[i];
                continue;
            }
            if (i == REF) { Zr += a.a[i]; continue; }
            Zr += a.a[i] * cos(s[S_ANG + i]);
            Zi += a.a[i] * sin(s[S_ANG + i]);
            dZr += -a.a[i] * sin(s[S_ANG + i]) * ds[S_ANG + i];
            dZi += a.a[i] * cos(s[S_ANG + i]) * ds[S_ANG + i];
        }
        if (a.n_pinned == 0) {
            m->mu = pcc_mu(ds[S_ANG + REF], Zr, Zi, dZr, dZi, a.R, a.P, a.dP);
        } else {
            /* units held: the free ones set the angle. One free unit k: theta_0' =
             * phi_k - asin((P - held) / a_k) as in algebra(); several: their phasor
             * in REF's frame */
            const int k = a.leader;
            int n_free = 0;
            for (i = 0; i < N_UNITS; i++) n_free += !a.pinned[i] && connected(m, i);
            if (n_free == 1) {
                const double qF = Pf / a.a[k];
                const double dphi_k = k == REF ? 0.0 : ds[S_ANG + k];
                m->mu = -(ds[S_ANG + REF] + dphi_k - dPf / a.a[k] / sqrt(1.0 - qF * qF));
            } else {
                m->mu = pcc_mu(ds[S_ANG + REF], Zr, Zi, dZr, dZi, sqrt(Zr * Zr + Zi * Zi), Pf,
                               dPf);
            }
        }
    }
    for (i = 0; i < N_UNITS; i++) {
        m->mu_unit[i] = i == REF ? -ds[S_ANG + REF]
                                 : (connected(m, i) ? -(ds[S_ANG + i] + ds[S_ANG + REF]) : 0.0);
        m->p[i] = a.p[i];
        m->pm[i] = s[S_PM + i];
        m->E[i] = s[S_E + i];
        m->u_ref[i] = r.v[R_U + i];
        m->chi_ref[i] = r.v[R_CHI + i];
        /* at a limit: the limiter acts, or shedding/extra curtailment holds every
         * connected unit exactly at its limit (then no limiter needs to integrate) */
        m->lim[i] = connected(m, i) &&
                    (s[S_XI + 2 * i] > LIMITER_ACTIVE || s[S_XI + 2 * i + 1] < -LIMITER_ACTIVE ||
                     a.pinned[i] || a.p_shed > 0.0 || a.p_curt > 0.0);
    }
    for (i = 0; i < N_BAT; i++) {
        m->x[i] = s[S_X + i];
        m->lim_soc[i] = (s[S_X + i] - m->x_min[i]) < m->x_band ||
                        (m->x_max[i] - s[S_X + i]) < m->x_band;
    }
    m->theta_0 = s[S_ANG + REF] + atan2(a.sin_t0, a.cos_t0);
    m->p_PV = s[S_PV] - a.p_curt;
    m->p_shed = a.p_shed;
    m->p_curt = a.p_curt;
    m->E_PV = s[S_E_PV]; m->E_L = s[S_E_L];
    m->E_shed = s[S_E_SHED]; m->E_curt = s[S_E_CURT];
    m->u_PV_ref = r.v[R_U_PV];
    m->shedding = a.p_shed > 0.0 || a.p_curt > 0.0;
    uptime_outputs(m, t);
    return MODEL_OK;
}

/* Connecting an FC: a synchronizing breaker closes at zero angle difference to
 * the PCC, so its power is 0 at the instant of connection and the network
 * solution does not jump. FCs switched on at the same instant all close at the
 * PCC angle before any of them. Disconnecting drops the FC's power to zero; the
 * other units take over at once. */
void model_event(ModelData *m, double t) {
    int i, connecting = 0;
    /* theta_REF only carries the absolute phase: keep it near zero */
    m->s[S_ANG + REF] -= 6.283185307179586 * floor(m->s[S_ANG + REF] / 6.283185307179586 + 0.5);
    ramps_follow_inputs(m, t);
    uptime_event(m, t);  /* before the switched units change */
    for (i = 0; i < N_FC; i++) connecting += m->delta[i] && !m->fc_on[i];
    if (connecting) {
        Algebra a;
        Refs r;
        int ok;
        refs_at(m, t, &r);
        ok = algebra(m, &r, m->s, NULL, &a) == MODEL_OK;
        for (i = 0; i < N_FC; i++) {
            const int u = switched_unit[i];
            if (!(m->delta[i] && !m->fc_on[i])) continue;
            if (ok) m->s[S_ANG + u] = atan2(a.sin_t0, a.cos_t0);
            m->s[S_PM + u] = 0.0; m->s[S_XI + 2 * u] = 0.0; m->s[S_XI + 2 * u + 1] = 0.0;
            m->fc_on[i] = 1;
            ramps_start_up(m, u, t);
        }
    }
    for (i = 0; i < N_FC; i++)
        if (!m->delta[i] && m->fc_on[i]) {
            const int u = switched_unit[i];
            m->fc_on[i] = 0;
            m->s[S_PM + u] = 0.0; m->s[S_XI + 2 * u] = 0.0; m->s[S_XI + 2 * u + 1] = 0.0;
        }
}

int model_initialize(ModelData *m, char *msg, size_t len) {
    double inv_sum, mu, p[N_UNITS], P, tau_max = 0.0;
    int i;

    static const char *const n_x_0[N_BAT] = NAMES_X_0, *const n_x_min[N_BAT] = NAMES_X_MIN,
                             *const n_x_max[N_BAT] = NAMES_X_MAX,
                             *const n_p_min[N_UNITS] = NAMES_P_MIN,
                             *const n_p_max[N_UNITS] = NAMES_P_MAX,
                             *const n_chi[N_UNITS] = NAMES_CHI, *const n_p[N_UNITS] = NAMES_P;
    for (i = 0; i < N_BAT; i++) {
        if (!(m->x_min[i] < m->x_max[i])) {
            snprintf(msg, len, "%s = %g must be below %s = %g", n_x_min[i], m->x_min[i],
                     n_x_max[i], m->x_max[i]);
            return MODEL_BAD_PARAMETERS;
        }
        if (!(m->x_0[i] >= m->x_min[i] && m->x_0[i] <= m->x_max[i])) {
            snprintf(msg, len, "%s = %g must lie in [%s, %s] = [%g, %g]", n_x_0[i], m->x_0[i],
                     n_x_min[i], n_x_max[i], m->x_min[i], m->x_max[i]);
            return MODEL_BAD_PARAMETERS;
        }
    }
    /* A limiter is a PI loop around the droop: for one unit against a stiff
     * grid the characteristic polynomial is tau s^3 + s^2 + a chi s + a chi k_lim
     * (a = V_i V_0 / X_i), which Routh-Hurwitz makes stable iff k_lim tau < 1. */
    for (i = 0; i < N_UNITS; i++) tau_max = fmax(tau_max, m->tau[i]);
    if (!(m->k_lim * tau_max < 1.0)) {
        snprintf(msg, len, "k_lim = %g must be below 1/max(%s) = %g 1/s for the "
                 "power limiters to be stable", m->k_lim, TAU_NAMES, 1.0 / tau_max);
        return MODEL_BAD_PARAMETERS;
    }
    for (i = 0; i < N_UNITS; i++)
        if (switched(i) && !(m->p_min[i] <= m->p_max[i])) {
            snprintf(msg, len, "%s = %g must not exceed %s = %g", n_p_min[i], m->p_min[i],
                     n_p_max[i], m->p_max[i]);
            return MODEL_BAD_PARAMETERS;
        }
    for (i = 0; i < N_STATES; i++) m->s[i] = 0.0;
    for (i = 0; i < N_BAT; i++) m->s[S_X + i] = m->x_0[i];
    m->s[S_PV] = fmin(m->u_PV, m->w_PV);
    for (i = 0; i < N_FC; i++) m->fc_on[i] = m->delta[i];
    uptime_initialize(m);
    ramps_settle(m);  /* the start is a synchronized steady state: no ramp */

    /* synchronized steady state, eq. (8)-(9): mu = (P - sum u_i) / sum 1/chi_i
     * over the connected units (the reference battery's terms first) */
    P = m->w_L - m->s[S_PV];
    for (i = 0; i < N_UNITS; i++)
        if (switched(i) && m->fc_on[unit_switch[i]] && !(m->chi[i] > 0.0)) {
            snprintf(msg, len, "%s = %g must be positive while the FC is on", n_chi[i],
                     m->chi[i]);
            return MODEL_BAD_PARAMETERS;
        }
    inv_sum = 1.0 / m->chi[REF];
    mu = P - m->u[REF];
    for (i = 0; i < N_UNITS; i++) {
        if (i == REF) continue;
        inv_sum = inv_sum + (connected(m, i) ? 1.0 / m->chi[i] : 0.0);
        mu = mu - (connected(m, i) ? m->u[i] : 0.0);
    }
    mu = mu / inv_sum;
    for (i = 0; i < N_UNITS; i++) {
        p[i] = connected(m, i) ? m->u[i] + mu / m->chi[i] : 0.0;
        if (connected(m, i) && fabs(p[i]) >= m->V[i] * m->V_0 / m->X[i]) {
            snprintf(msg, len, "no synchronized start: %s = %g exceeds what its coupling "
                     "reactance can carry (%g pu)", n_p[i], p[i],
                     m->V[i] * m->V_0 / m->X[i]);
            return MODEL_LOSS_OF_SYNC;
        }
    }
    m->s[S_ANG + REF] = asin(p[REF] * m->X[REF] / (m->V[REF] * m->V_0));  /* theta_0 = 0 */
    for (i = 0; i < N_UNITS; i++) {
        if (i == REF) continue;
        m->s[S_ANG + i] = connected(m, i) ? asin(p[i] * m->X[i] / (m->V[i] * m->V_0)) -
                                                m->s[S_ANG + REF] : 0.0;
    }
    for (i = 0; i < N_UNITS; i++) m->s[S_PM + i] = p[i];
    m->n_steps = 0;
    return model_outputs(m, 0.0, msg, len);
}
