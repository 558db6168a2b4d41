/*
 * Droop-controlled standalone microgrid at the level of the inverters'
 * controls: equations (the physics only; the topology, the variable table and
 * every constant live in config.h, the FMI layer in src/). readme.md states the
 * model; this file follows it term by term.
 *
 * Per grid-forming unit i an averaged three-phase inverter in its own dq frame,
 * which turns at omega_i = omega_n + dtheta_i/dt (Pogaku, Prodanovic and Green,
 * IEEE Trans. Power Electron. 22(2), 2007):
 *
 *   P-f droop (7a)   dtheta_i/dt = -chi_i (pm_i - u_i + xi_i^up + xi_i^lo)
 *   filters (7b)     tau_i dpm_i/dt = p_i - pm_i,   tau_i dqm_i/dt = q_i - qm_i
 *   Q-V droop        E_i = V_i - n_q qm_i
 *   virtual imp.     v_o* = E_i - (r_v + j x_v,i) i_o,  x_v,i = X_i - x_c - x_line
 *   voltage PI       i_l* = F i_o + j b_f v_o + K_pv (v_o* - v_o) + K_iv phi
 *   current PI       v_i  = j x_f i_l + K_pc (i_l* - i_l) + K_ic gamma
 *   LC filter        (x_f/w_n) di_l/dt = v_i - v_o - r_f i_l - j (w_i/w_n) x_f i_l
 *                    (b_f/w_n) dv_o/dt = i_l - i_o - j (w_i/w_n) b_f v_o
 *
 * (complex d + jq; the cross terms of the controllers use omega_n). Every
 * impedance is the inverter's own per-unit value scaled to the microgrid's base
 * by its rating s_i = max(p_max_i, -p_min_i) (x_f / s_i, b_f s_i, K_pv s_i, ...),
 * so a unit of twice the power has the same inverter design at twice the size.
 * Each unit's
 * coupling inductor and line (r_k = r_c + r_line, x_k = x_c + x_line) carries
 * its current I_k to the point of common coupling, in the network frame (the
 * reference battery's, turning at omega_R):
 *
 *   (x_k/w_n) dI_k/dt = V_o,k - V - r_k I_k - j (w_R/w_n) x_k I_k
 *   (b_pcc/w_n) dV/dt = sum_k I_k + I_PV - I_L - j (w_R/w_n) b_pcc V
 *
 * The PV unit is grid-following: its power reference lags min(u_PV, w_PV) by
 * tau_PV (as in the phasor plant), an SRF-PLL gives its frame (angle theta_p,
 * frequency omega_n + k_p v_q + k_i eps, deps/dt = v_q), and its current loop,
 * closed, is a lag tau_i_PV to i* = (p_ref / v_d, 0). The load draws
 * P_L = w_L - p_shed and Q_L = tan_phi_L P_L, as constant power (load_Z = 0:
 * its power control draws (P_L - j Q_L) V / V_f^2, V_f^2 the squared PCC voltage
 * through a lag tau_L) or constant impedance at V_0 (load_Z = 1). Power limits, their PI limiters,
 * the SoC band and load shedding or extra curtailment where no unit can take
 * the power are those of the phasor plant; the batteries' energies integrate
 * the terminal power.
 */
#include "model.h"
#include "ramps.h"
#include "uptime.h"
#include "solver.h"

#include <float.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#define VAR(vr, name, type, kind, field, lo, hi) \
    {vr, name, type, kind, offsetof(ModelData, field), lo, hi},

const VarInfo model_variables[] = {MODEL_VARIABLES(VAR)};

/* theta_REF only carries the absolute phase (output theta_0): every other
 * state is in the reference battery's frame, so its error is not controlled. */
const double model_error_weights[N_STATES] = ERROR_WEIGHTS;

const size_t model_n_variables = sizeof(model_variables) / sizeof(model_variables[0]);

/* Below this PCC voltage (pu) a constant-power load and the PV current
 * reference are taken at this voltage (so a collapsing voltage does not ask for
 * unbounded currents) */
#define V_LOW 0.5

/* A voltage magnitude (pu) at the PCC or at an inverter's terminals above which
 * the plant has lost synchronism: twice nominal is far beyond where an
 * inverter's protection trips (1.1-1.2 pu) and beyond any transient of a
 * synchronized microgrid of this model; past it the states grow without bound
 * (readme.md, "Loss of synchronism"). */
#define V_DIVERGED 2.0

/* Each unit's role is data of the topology (config.h), not its position: the
 * index of its on/off bit among the switched units and of its state of charge
 * among the storage units (-1: it has none), and the unit of each of those. */
static const int unit_switch[N_UNITS] = UNIT_SWITCH, unit_store[N_UNITS] = UNIT_STORE;
static const int switched_unit[N_FC] = SWITCHED_UNITS, storage_unit[N_BAT] = STORAGE_UNITS;
static int switched(int i) { return unit_switch[i] >= 0; }
static int connected(const ModelData *m, int i) {
    return !switched(i) || m->fc_on[unit_switch[i]];
}
static double clamp01(double v) { return v < 0.0 ? 0.0 : (v > 1.0 ? 1.0 : v); }

/* A unit's inverter rating in pu of the base: its largest power (at least 0.1). */
static double rating(const ModelData *m, int i) {
    return fmax(fmax(m->p_max[i], -m->p_min[i]), 0.1);
}

/* One inverter's filter, coupling and controller values on the microgrid's base. */
typedef struct { double r_f, x_f, b_f, r_k, x_k, r_v, K_pv, K_iv, K_pc, K_ic, n_q; } Inverter;

static Inverter inverter(const ModelData *m, int i) {
    const double sr = rating(m, i);
    Inverter v;
    v.r_f = m->r_f / sr; v.x_f = m->x_f / sr; v.b_f = m->b_f * sr;
    v.r_k = m->r_c / sr + m->r_line; v.x_k = m->x_c / sr + m->x_line;
    v.r_v = m->r_v / sr;
    v.K_pv = m->K_pv * sr; v.K_iv = m->K_iv * sr;
    v.K_pc = m->K_pc / sr; v.K_ic = m->K_ic / sr;
    v.n_q = m->n_q / sr;
    return v;
}

void model_set_defaults(ModelData *m) {
    int i;
    SET_PARAMETER_DEFAULTS(m);
    for (i = 0; i < N_UNITS; i++) { m->u[i] = 0.0; m->chi[i] = DEFAULT_CHI; }
    m->u_PV = 0.0;
    m->w_PV = 0.0; m->w_L = 0.0;
    for (i = 0; i < N_FC; i++) { m->delta[i] = 0; m->fc_on[i] = 0; }
    ramps_settle(m);
}

/* Everything algebraic that follows from the states at one instant. */
typedef struct {
    double pmax[N_UNITS], pmin[N_UNITS];   /* effective power limits */
    double p_shed, p_curt;
    double p[N_UNITS], q[N_UNITS];         /* terminal powers */
    double iod[N_UNITS], ioq[N_UNITS];     /* output current, unit frame */
    double w_dev[N_UNITS];                 /* dtheta_i/dt, rad/s (0 when off) */
    double omega_R;                        /* the network frame's frequency */
    double I_pv[2], I_L[2];                /* PV and load currents, network frame */
    double p_pv, q_pv, p_load, q_load, p_loss, dw_pll;
} Algebra;

static void limits(const ModelData *m, const double *s, Algebra *a) {
    const double demand = m->w_L - s[S_PV];
    double cap_max = 0.0, cap_min = 0.0;
    int i;
    for (i = 0; i < N_UNITS; i++) {
        if (switched(i)) {
            a->pmax[i] = m->fc_on[unit_switch[i]] ? m->p_max[i] : 0.0;
            a->pmin[i] = m->fc_on[unit_switch[i]] ? m->p_min[i] : 0.0;
        } else {
            const int b = unit_store[i];
            a->pmax[i] = m->p_max[i] * clamp01((s[S_X + b] - m->x_min[b]) / m->x_band);
            a->pmin[i] = m->p_min[i] * clamp01((m->x_max[b] - s[S_X + b]) / m->x_band);
        }
        cap_max += a->pmax[i];
        cap_min += a->pmin[i];
    }
    a->p_shed = demand > cap_max ? demand - cap_max : 0.0;
    a->p_curt = demand < cap_min ? fmin(cap_min - demand, fmax(s[S_PV], 0.0)) : 0.0;
}

static int evaluate(const ModelData *m, const Refs *r, const double *s, double *ds,
                    Algebra *a) {
    const double wn = m->omega_n;
    const double VD = s[S_V], VQ = s[S_V + 1], V2 = VD * VD + VQ * VQ;
    double sum_ID = 0.0, sum_IQ = 0.0;
    int i;

    if (!(V2 > 0.0) || !(V2 <= V_DIVERGED * V_DIVERGED)) return MODEL_LOSS_OF_SYNC;
    for (i = 0; i < N_STATES; i++) ds[i] = 0.0;
    limits(m, s, a);
    for (i = 0; i < N_UNITS; i++)
        a->w_dev[i] = connected(m, i) ? -r->v[R_CHI + i] * (s[S_PM + i] - r->v[R_U + i] +
                                                           s[S_XI + 2 * i] +
                                                           s[S_XI + 2 * i + 1]) : 0.0;
    a->omega_R = wn + a->w_dev[REF];
    a->p_loss = 0.0;
    ds[S_ANG + REF] = a->w_dev[REF];

    for (i = 0; i < N_UNITS; i++) {
        const int d = 2 * i, q = 2 * i + 1;
        double phi, c, sn, ID, IQ, iod, ioq, vod, voq, ild, ilq, E, evd, evq, ild_r, ilq_r,
            eid, eiq, vid, viq, w_i, xv;
        Inverter v;
        a->p[i] = a->q[i] = a->iod[i] = a->ioq[i] = 0.0;
        if (!connected(m, i)) continue;   /* breaker open: every state held */
        v = inverter(m, i);
        phi = i == REF ? 0.0 : s[S_ANG + i];
        c = cos(phi); sn = sin(phi);
        ID = s[S_IO + d]; IQ = s[S_IO + q];
        iod = ID * c + IQ * sn;
        ioq = -ID * sn + IQ * c;
        vod = s[S_VO + d]; voq = s[S_VO + q];
        if (!(vod * vod + voq * voq <= V_DIVERGED * V_DIVERGED)) return MODEL_LOSS_OF_SYNC;
        ild = s[S_IL + d]; ilq = s[S_IL + q];
        a->iod[i] = iod; a->ioq[i] = ioq;
        a->p[i] = vod * iod + voq * ioq;
        a->q[i] = voq * iod - vod * ioq;
        w_i = wn + a->w_dev[i];
        if (i != REF) ds[S_ANG + i] = a->w_dev[i] - a->w_dev[REF];
        ds[S_PM + i] = (a->p[i] - s[S_PM + i]) / m->tau[i];
        ds[S_QM + i] = (a->q[i] - s[S_QM + i]) / m->tau[i];
        ds[S_XI + d] = m->k_lim * fmax(s[S_PM + i] - a->pmax[i], -s[S_XI + d]);
        ds[S_XI + q] = m->k_lim * fmin(s[S_PM + i] - a->pmin[i], -s[S_XI + q]);
        /* Q-V droop and virtual impedance */
        E = m->V[i] - v.n_q * s[S_QM + i];
        xv = m->X[i] - v.x_k;
        evd = E - v.r_v * iod + xv * ioq - vod;
        evq = -v.r_v * ioq - xv * iod - voq;
        ds[S_PHI + d] = evd;
        ds[S_PHI + q] = evq;
        ild_r = m->F_ff * iod - v.b_f * voq + v.K_pv * evd + v.K_iv * s[S_PHI + d];
        ilq_r = m->F_ff * ioq + v.b_f * vod + v.K_pv * evq + v.K_iv * s[S_PHI + q];
        eid = ild_r - ild;
        eiq = ilq_r - ilq;
        ds[S_GAM + d] = eid;
        ds[S_GAM + q] = eiq;
        vid = -v.x_f * ilq + v.K_pc * eid + v.K_ic * s[S_GAM + d];
        viq = v.x_f * ild + v.K_pc * eiq + v.K_ic * s[S_GAM + q];
        /* LC filter in the unit's frame */
        ds[S_IL + d] = wn / v.x_f * (vid - vod - v.r_f * ild) + w_i * ilq;
        ds[S_IL + q] = wn / v.x_f * (viq - voq - v.r_f * ilq) - w_i * ild;
        ds[S_VO + d] = wn / v.b_f * (ild - iod) + w_i * voq;
        ds[S_VO + q] = wn / v.b_f * (ilq - ioq) - w_i * vod;
        /* coupling inductor and line, network frame */
        ds[S_IO + d] = wn / v.x_k * (vod * c - voq * sn - VD - v.r_k * ID) + a->omega_R * IQ;
        ds[S_IO + q] = wn / v.x_k * (vod * sn + voq * c - VQ - v.r_k * IQ) - a->omega_R * ID;
        sum_ID += ID;
        sum_IQ += IQ;
        a->p_loss += v.r_k * (ID * ID + IQ * IQ);
        ds[S_E + i] = a->p[i] / 3600.0;
    }
    for (i = 0; i < N_BAT; i++) ds[S_X + i] = -a->p[storage_unit[i]] / 3600.0;

    /* PV: power reference, PLL, current loop */
    {
        const double tp = s[S_PLL], cp = cos(tp), sp = sin(tp);
        const double vpd = VD * cp + VQ * sp, vpq = -VD * sp + VQ * cp;
        const double p_ref = s[S_PV] - a->p_curt;
        const double id = s[S_IPV], iq = s[S_IPV + 1];
        ds[S_PV] = (fmin(r->v[R_U_PV], m->w_PV) - s[S_PV]) / m->tau_PV;
        a->dw_pll = m->k_p_pll * vpq + m->k_i_pll * s[S_PLL + 1];
        ds[S_PLL] = wn + a->dw_pll - a->omega_R;
        ds[S_PLL + 1] = vpq;
        ds[S_IPV] = (p_ref / fmax(vpd, V_LOW) - id) / m->tau_i_PV;
        ds[S_IPV + 1] = (0.0 - iq) / m->tau_i_PV;
        a->I_pv[0] = id * cp - iq * sp;
        a->I_pv[1] = id * sp + iq * cp;
        a->p_pv = VD * a->I_pv[0] + VQ * a->I_pv[1];
        a->q_pv = VQ * a->I_pv[0] - VD * a->I_pv[1];
    }
    /* load: a blend of constant power (through its control's lag) and constant
     * impedance at V_0 */
    {
        const double P = m->w_L - a->p_shed, Q = m->tan_phi_L * P;
        const double Vs = fmax(s[S_VL], V_LOW * V_LOW), G = P / (m->V_0 * m->V_0),
                     B = Q / (m->V_0 * m->V_0), kz = m->load_Z;
        a->I_L[0] = (1.0 - kz) * (P * VD + Q * VQ) / Vs + kz * (G * VD + B * VQ);
        a->I_L[1] = (1.0 - kz) * (P * VQ - Q * VD) / Vs + kz * (G * VQ - B * VD);
        a->p_load = VD * a->I_L[0] + VQ * a->I_L[1];
        a->q_load = VQ * a->I_L[0] - VD * a->I_L[1];
    }
    ds[S_V] = wn / m->b_pcc * (sum_ID + a->I_pv[0] - a->I_L[0]) + a->omega_R * VQ;
    ds[S_V + 1] = wn / m->b_pcc * (sum_IQ + a->I_pv[1] - a->I_L[1]) - a->omega_R * VD;
    ds[S_VL] = (V2 - s[S_VL]) / m->tau_L;
    ds[S_E_PV] = a->p_pv / 3600.0;
    ds[S_E_L] = m->w_L / 3600.0;
    ds[S_E_SHED] = a->p_shed / 3600.0;
    ds[S_E_CURT] = a->p_curt / 3600.0;
    ds[S_E_LOAD] = a->p_load / 3600.0;
    ds[S_E_LOSS] = a->p_loss / 3600.0;
    for (i = 0; i < N_STATES; i++)
        if (!isfinite(ds[i])) return MODEL_LOSS_OF_SYNC;
    return MODEL_OK;
}

int model_derivatives(void *m, double t, const double *s, double *ds) {
    Algebra a;
    Refs r;
    refs_at((const ModelData *)m, t, &r);
    return evaluate((const ModelData *)m, &r, s, ds, &a);
}

int model_explain(const ModelData *m, double t, const double *s, char *msg, size_t len) {
    static const char *const n_p[N_UNITS] = NAMES_P;  /* "p_F": the unit is "F" */
    double ds[N_STATES], v_max = 0.0;
    const double V = sqrt(s[S_V] * s[S_V] + s[S_V + 1] * s[S_V + 1]);
    Algebra a;
    Refs r;
    int status, i, worst = 0, finite = 1;
    refs_at(m, t, &r);
    status = evaluate(m, &r, s, ds, &a);
    for (i = 0; i < N_STATES; i++) finite = finite && isfinite(s[i]);
    for (i = 0; i < N_UNITS; i++) {
        const double vo = sqrt(s[S_VO + 2 * i] * s[S_VO + 2 * i] +
                               s[S_VO + 2 * i + 1] * s[S_VO + 2 * i + 1]);
        if (connected(m, i) && vo > v_max) { v_max = vo; worst = i; }
    }
    snprintf(msg, len, "loss of synchronism at t = %.6g s: %s (V_pcc = %.6g pu, the largest "
             "terminal voltage v_%s = %.6g pu, bound %g pu; w_L = %.6g, p_PV = %.6g)", t,
             !finite ? "a state is not a finite number"
             : !(V > 0.0) ? "the PCC voltage collapsed"
             : V > V_DIVERGED || v_max > V_DIVERGED ? "the voltages diverge"
             : status == MODEL_OK ? "the voltages reach their bound"
             : "the derivatives are not finite",
             V, n_p[worst] + 2, v_max, V_DIVERGED, m->w_L, s[S_PV]);
    return status;
}

/* Energy stored in the network's inductors and capacitor, pu h. */
static double network_energy(const ModelData *m, const double *s) {
    double w = 0.5 * m->b_pcc * (s[S_V] * s[S_V] + s[S_V + 1] * s[S_V + 1]);
    int i;
    for (i = 0; i < N_UNITS; i++)
        w += 0.5 * inverter(m, i).x_k * (s[S_IO + 2 * i] * s[S_IO + 2 * i] +
                                         s[S_IO + 2 * i + 1] * s[S_IO + 2 * i + 1]);
    return w / m->omega_n / 3600.0;
}

int model_outputs(ModelData *m, double t, char *msg, size_t len) {
    double ds[N_STATES];
    Algebra a;
    const double *s = m->s;
    const double VD = s[S_V], VQ = s[S_V + 1], V2 = VD * VD + VQ * VQ;
    Refs r;
    int status, i;
    refs_at(m, t, &r);
    status = evaluate(m, &r, s, ds, &a);
    if (status != MODEL_OK) return model_explain(m, t, s, msg, len);
    /* PCC frequency: the network frame's plus the rate of the voltage's angle */
    m->mu = m->omega_n - (a.omega_R + (VD * ds[S_V + 1] - VQ * ds[S_V]) / V2);
    m->mu_pll = -a.dw_pll;
    for (i = 0; i < N_UNITS; i++) {
        const int d = 2 * i, q = 2 * i + 1;
        m->mu_unit[i] = connected(m, i) ? -a.w_dev[i] : 0.0;
        m->p[i] = a.p[i];
        m->q[i] = a.q[i];
        m->pm[i] = s[S_PM + i];
        m->qm[i] = s[S_QM + i];
        m->v[i] = connected(m, i) ? sqrt(s[S_VO + d] * s[S_VO + d] + s[S_VO + q] * s[S_VO + q])
                                  : 0.0;
        m->i[i] = sqrt(a.iod[i] * a.iod[i] + a.ioq[i] * a.ioq[i]);
        m->E[i] = s[S_E + i];
        m->u_ref[i] = r.v[R_U + i];
        m->chi_ref[i] = r.v[R_CHI + i];
        m->lim[i] = connected(m, i) &&
                    (s[S_XI + d] > LIMITER_ACTIVE || s[S_XI + q] < -LIMITER_ACTIVE ||
                     a.p_shed > 0.0 || a.p_curt > 0.0);
    }
    for (i = 0; i < N_BAT; i++) {
        m->x[i] = s[S_X + i];
        m->lim_soc[i] = (s[S_X + i] - m->x_min[i]) < m->x_band ||
                        (m->x_max[i] - s[S_X + i]) < m->x_band;
    }
    m->theta_0 = s[S_ANG + REF] + atan2(VQ, VD);
    m->p_PV = a.p_pv;
    m->q_PV = a.q_pv;
    m->p_shed = a.p_shed;
    m->p_curt = a.p_curt;
    m->p_load = a.p_load;
    m->q_load = a.q_load;
    m->V_pcc = sqrt(V2);
    m->E_PV = s[S_E_PV]; m->E_L = s[S_E_L];
    m->E_shed = s[S_E_SHED]; m->E_curt = s[S_E_CURT];
    m->E_load = s[S_E_LOAD]; m->E_loss = s[S_E_LOSS];
    m->W_net = network_energy(m, s);
    m->u_PV_ref = r.v[R_U_PV];
    m->shedding = a.p_shed > 0.0 || a.p_curt > 0.0;
    uptime_outputs(m, t);
    return MODEL_OK;
}

/* The inverter states of unit i in the steady state of its controls for the
 * output current io and terminal voltage vo (both in the unit's frame) at
 * omega_n, with its filtered powers at the terminal powers. */
static void unit_steady(ModelData *m, int i, double vod, double voq, double iod, double ioq) {
    const int d = 2 * i, q = 2 * i + 1;
    const Inverter v = inverter(m, i);
    const double xv = m->X[i] - v.x_k;
    const double p = vod * iod + voq * ioq, qq = voq * iod - vod * ioq;
    const double ild = iod - v.b_f * voq, ilq = ioq + v.b_f * vod;
    const double vid = vod + v.r_f * ild - v.x_f * ilq, viq = voq + v.r_f * ilq + v.x_f * ild;
    const double E = m->V[i] - v.n_q * qq;
    const double evd = E - v.r_v * iod + xv * ioq - vod, evq = -v.r_v * ioq - xv * iod - voq;
    double *s = m->s;
    s[S_PM + i] = p;
    s[S_QM + i] = qq;
    s[S_VO + d] = vod; s[S_VO + q] = voq;
    s[S_IL + d] = ild; s[S_IL + q] = ilq;
    s[S_PHI + d] = (ild - m->F_ff * iod + v.b_f * voq - v.K_pv * evd) / v.K_iv;
    s[S_PHI + q] = (ilq - m->F_ff * ioq - v.b_f * vod - v.K_pv * evq) / v.K_iv;
    s[S_GAM + d] = (vid + v.x_f * ilq) / v.K_ic;
    s[S_GAM + q] = (viq - v.x_f * ild) / v.K_ic;
    s[S_XI + d] = s[S_XI + q] = 0.0;
}

/* Connecting an FC: a synchronizing breaker closes with the FC's filter
 * capacitor at the PCC voltage (its frame on the PCC's angle) and no current,
 * its controls in the steady state of that voltage, so its power starts at 0.
 * Disconnecting opens its breaker: its current drops to zero. */
void model_event(ModelData *m, double t) {
    int i;
    m->s[S_ANG + REF] -= 6.283185307179586 * floor(m->s[S_ANG + REF] / 6.283185307179586 + 0.5);
    ramps_follow_inputs(m, t);
    uptime_event(m, t);  /* before the switched units change */
    for (i = 0; i < N_FC; i++) {
        const int u = switched_unit[i];
        if (m->delta[i] && !m->fc_on[i]) {
            const double VD = m->s[S_V], VQ = m->s[S_V + 1];
            m->s[S_ANG + u] = atan2(VQ, VD);
            m->s[S_IO + 2 * u] = m->s[S_IO + 2 * u + 1] = 0.0;
            unit_steady(m, u, sqrt(VD * VD + VQ * VQ), 0.0, 0.0, 0.0);
            m->s[S_PM + u] = m->s[S_QM + u] = 0.0;
            m->fc_on[i] = 1;
            ramps_start_up(m, u, t);
        } else if (!m->delta[i] && m->fc_on[i]) {
            m->fc_on[i] = 0;
            m->s[S_IO + 2 * u] = m->s[S_IO + 2 * u + 1] = 0.0;
            m->s[S_PM + u] = m->s[S_QM + u] = 0.0;
            m->s[S_XI + 2 * u] = m->s[S_XI + 2 * u + 1] = 0.0;
        }
    }
}

static int check_parameters(const ModelData *m, char *msg, size_t len) {
    static const char *const n_x_0[N_BAT] = NAMES_X_0, *const n_x_min[N_BAT] = NAMES_X_MIN,
                             *const n_x_max[N_BAT] = NAMES_X_MAX,
                             *const n_p_min[N_UNITS] = NAMES_P_MIN,
                             *const n_p_max[N_UNITS] = NAMES_P_MAX,
                             *const n_chi[N_UNITS] = NAMES_CHI, *const n_X[N_UNITS] = NAMES_X;
    double tau_max = 0.0;
    int i;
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
    for (i = 0; i < N_UNITS; i++) {
        tau_max = fmax(tau_max, m->tau[i]);
        /* the unit's coupling reactance X_i is what the phasor plant and the MPC
         * see; the virtual reactance makes up what the inductors do not have */
        const double x_k = inverter(m, i).x_k;
        if (!(m->X[i] >= x_k)) {
            snprintf(msg, len, "%s = %g must be at least x_c / s + x_line = %g pu (the "
                     "physical reactance to the PCC, s the unit's rating; the virtual "
                     "reactance makes up the rest)", n_X[i], m->X[i], x_k);
            return MODEL_BAD_PARAMETERS;
        }
    }
    if (!(m->k_lim * tau_max < 1.0)) {
        snprintf(msg, len, "k_lim = %g must be below 1/max(%s) = %g 1/s for the "
                 "power limiters to be stable", m->k_lim, TAU_NAMES, 1.0 / tau_max);
        return MODEL_BAD_PARAMETERS;
    }
    for (i = 0; i < N_UNITS; i++) {
        if (!switched(i)) continue;
        if (!(m->p_min[i] <= m->p_max[i])) {
            snprintf(msg, len, "%s = %g must not exceed %s = %g", n_p_min[i], m->p_min[i],
                     n_p_max[i], m->p_max[i]);
            return MODEL_BAD_PARAMETERS;
        }
        if (m->delta[unit_switch[i]] && !(m->chi[i] > 0.0)) {
            snprintf(msg, len, "%s = %g must be positive while the FC is on", n_chi[i],
                     m->chi[i]);
            return MODEL_BAD_PARAMETERS;
        }
    }
    return MODEL_OK;
}

/* Start in the steady state of the inputs: a guess from the phasor plant's
 * synchronized steady state (eq. (8)-(9)) with the lines' currents through
 * X_i, then Newton on every state that has one (the reference angle, the
 * energies and a disconnected FC's states drift or are held). */
int model_initialize(ModelData *m, char *msg, size_t len) {
    static const char *const n_p[N_UNITS] = NAMES_P;
    double inv_sum = 0.0, mu = 0.0, p[N_UNITS], th[N_UNITS];
    int unknowns[N_STATES], n_unknowns = 0, i, status;
    Solver *work;

    if ((status = check_parameters(m, msg, len)) != MODEL_OK) return status;
    for (i = 0; i < N_STATES; i++) m->s[i] = 0.0;
    for (i = 0; i < N_BAT; i++) m->s[S_X + i] = m->x_0[i];
    for (i = 0; i < N_FC; i++) m->fc_on[i] = m->delta[i];
    uptime_initialize(m);
    ramps_settle(m);
    m->s[S_PV] = fmin(m->u_PV, m->w_PV);

    mu = m->w_L - m->s[S_PV];
    for (i = 0; i < N_UNITS; i++)
        if (connected(m, i)) { inv_sum += 1.0 / m->chi[i]; mu -= m->u[i]; }
    mu /= inv_sum;
    for (i = 0; i < N_UNITS; i++) {
        p[i] = connected(m, i) ? m->u[i] + mu / m->chi[i] : 0.0;
        if (connected(m, i) && fabs(p[i]) >= m->V[i] * m->V_0 / m->X[i]) {
            snprintf(msg, len, "no synchronized start: %s = %g exceeds what its coupling "
                     "reactance can carry (%g pu)", n_p[i], p[i], m->V[i] * m->V_0 / m->X[i]);
            return MODEL_LOSS_OF_SYNC;
        }
        th[i] = connected(m, i) ? asin(p[i] * m->X[i] / (m->V[i] * m->V_0)) : 0.0;
    }
    /* the PCC at angle 0 in the absolute frame; network frame = REF's */
    m->s[S_ANG + REF] = th[REF];
    m->s[S_V] = m->V_0 * cos(-th[REF]);
    m->s[S_V + 1] = m->V_0 * sin(-th[REF]);
    for (i = 0; i < N_UNITS; i++) {
        /* absolute frame: I = (V_i e^{j th} - V_0) / (r_v + r_k + j X_i), v_o = V_0 +
         * (r_k + j x_k) I; then into the unit's frame (e^{-j th}) and the network
         * frame (e^{-j th_REF}) */
        double er, ei, zr, zi, z2, Ir, Ii, vr, vi, c, sn, cR, sR;
        Inverter v;
        if (!connected(m, i)) continue;
        v = inverter(m, i);
        if (i != REF) m->s[S_ANG + i] = th[i] - th[REF];
        er = m->V[i] * cos(th[i]) - m->V_0; ei = m->V[i] * sin(th[i]);
        zr = v.r_v + v.r_k; zi = m->X[i]; z2 = zr * zr + zi * zi;
        Ir = (er * zr + ei * zi) / z2; Ii = (ei * zr - er * zi) / z2;
        vr = m->V_0 + v.r_k * Ir - v.x_k * Ii; vi = v.r_k * Ii + v.x_k * Ir;
        c = cos(th[i]); sn = sin(th[i]); cR = cos(th[REF]); sR = sin(th[REF]);
        m->s[S_IO + 2 * i] = Ir * cR + Ii * sR;
        m->s[S_IO + 2 * i + 1] = -Ir * sR + Ii * cR;
        unit_steady(m, i, vr * c + vi * sn, -vr * sn + vi * c, Ir * c + Ii * sn,
                    -Ir * sn + Ii * c);
    }
    m->s[S_PLL] = -th[REF];
    m->s[S_PLL + 1] = -mu / m->k_i_pll;
    m->s[S_IPV] = m->s[S_PV] / m->V_0;
    m->s[S_VL] = m->V_0 * m->V_0;

    for (i = 0; i < S_E_PV; i++) {
        int unit = -1;
        if (i == S_ANG + REF || (i >= S_E && i < S_PV)) continue;  /* drift or energies */
        if (i < S_E) {  /* a per-unit state: which unit? */
            if (i < S_PHI) unit = (i - S_ANG) % N_UNITS;
            else unit = ((i - S_PHI) % (2 * N_UNITS)) / 2;
        }
        if (unit >= 0 && !connected(m, unit)) continue;
        unknowns[n_unknowns++] = i;
    }
    /* work: only the Newton iteration's scratch space, on the heap: with its
     * 128 x 128 matrix it is larger than a host's worker thread may have as a
     * stack */
    if (!(work = (Solver *)malloc(sizeof *work))) {
        snprintf(msg, len, "out of memory for the steady state's Newton iteration");
        return MODEL_BAD_PARAMETERS;
    }
    status = solver_steady_state(work, model_derivatives, m, 0.0, m->s, unknowns, n_unknowns,
                                 1e-10, 50);
    free(work);
    if (status != 0) {
        snprintf(msg, len, "no steady state of the detailed plant for these inputs and "
                 "parameters (Newton from the synchronized steady state of the droop law "
                 "did not converge): w_L = %g, PV %g pu", m->w_L, m->s[S_PV]);
        return MODEL_LOSS_OF_SYNC;
    }
    for (i = S_E_PV; i < N_STATES; i++) m->s[i] = 0.0;
    for (i = 0; i < N_UNITS; i++) m->s[S_E + i] = 0.0;
    m->n_steps = 0;
    return model_outputs(m, 0.0, msg, len);
}
