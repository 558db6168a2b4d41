/*
 * DroopMicrogrid: everything model-specific the generic FMI layer and solver
 * need, and the model's constants: identifier, GUID, value references, states,
 * the model data and the defaults (the start values of modelDescription.xml).
 *
 * Units: powers in pu (10 kW base), angles in rad, frequencies in rad/s,
 * droop gains in rad/(s pu), energies in pu h, time in s.
 */
#ifndef DROOP_CONFIG_H
#define DROOP_CONFIG_H

#define MODEL_IDENTIFIER "DroopMicrogrid"
#define MODEL_GUID "{6d0f4f0e-3b1a-4c55-9a57-4d4750440002}"
/* Identity of this build, stored in serialized FMU states so that a state
 * from another build is refused. The build passes the SHA-256 of the sources;
 * a rebuild from the FMU's sources/ by another tool falls back to the GUID. */
#ifndef MODEL_BUILD_ID
#define MODEL_BUILD_ID MODEL_GUID
#endif

/* Value references. Inputs 1.., parameters 100.., outputs 200.. */
typedef enum {
    /* inputs */
    vr_u_F = 1, vr_u_B = 2, vr_u_PV = 3, vr_chi_F = 4, vr_chi_B = 5,
    vr_w_PV = 6, vr_w_L = 7, vr_delta_F = 8,
    /* parameters */
    vr_tau_F = 100, vr_tau_B = 101, vr_tau_PV = 102, vr_X_F = 103, vr_X_B = 104,
    vr_V_F = 105, vr_V_B = 106, vr_V_0 = 107, vr_x_0 = 108, vr_x_min = 109,
    vr_x_max = 110, vr_x_band = 111, vr_p_F_min = 112, vr_p_F_max = 113,
    vr_p_B_min = 114, vr_p_B_max = 115, vr_k_lim = 116, vr_rtol = 117,
    vr_atol = 118, vr_h_max = 119, vr_T_ramp = 120,
    /* outputs */
    vr_p_F = 200, vr_p_B = 201, vr_p_PV = 202, vr_pm_F = 203, vr_pm_B = 204,
    vr_mu = 205, vr_mu_F = 206, vr_mu_B = 207, vr_x = 208, vr_E_F = 209,
    vr_E_B = 210, vr_E_PV = 211, vr_E_L = 212, vr_E_shed = 213, vr_E_curt = 214,
    vr_p_shed = 215, vr_p_curt = 216, vr_theta_0 = 217,
    vr_u_F_ref = 218, vr_u_B_ref = 219, vr_u_PV_ref = 220, vr_chi_F_ref = 221,
    vr_chi_B_ref = 222,
    vr_lim_F = 230, vr_lim_B = 231, vr_lim_soc = 232, vr_shedding = 233,
    vr_n_steps = 240
} ValueReference;

/* The parameter that fmi2SetupExperiment's tolerance sets, unless the parameter
 * itself was set (an explicit parameter wins over the experiment tolerance). */
#define TOLERANCE_VR vr_rtol

/* Continuous states, in this order. S_PHI_F is the FC angle relative to the
 * battery, theta_F - theta_B: only angle differences set the powers, so the
 * error control sees them directly instead of two drifting absolute angles. */
enum {
    S_PHI_F, S_THETA_B, S_PM_F, S_PM_B, S_PV, S_X,
    S_XI_F_UP, S_XI_F_LO, S_XI_B_UP, S_XI_B_LO,
    S_E_F, S_E_B, S_E_PV, S_E_L, S_E_SHED, S_E_CURT,
    N_STATES
};

/* The references a unit's controller ramps (T_ramp), in this order. */
enum { R_U_F, R_U_B, R_U_PV, R_CHI_F, R_CHI_B, N_RAMPED };

typedef struct {
    /* parameters */
    double tau_F, tau_B, tau_PV, X_F, X_B, V_F, V_B, V_0;
    double x_0, x_min, x_max, x_band;
    double p_F_min, p_F_max, p_B_min, p_B_max, k_lim;
    double rtol, atol, h_max;
    double T_ramp;  /* s, a reference moves linearly to a new input over T_ramp */
    /* inputs */
    double u_F, u_B, u_PV, chi_F, chi_B, w_PV, w_L;
    int delta_F;
    /* discrete state: FC connected to the PCC */
    int fc_on;
    /* discrete state: the ramps of the references, each from ramp_from at
     * ramp_t0 to ramp_to (the input as last seen) at ramp_t0 + T_ramp; the
     * PV limit ramps to min(ramp_to, w_PV) (model.c) */
    double ramp_from[N_RAMPED], ramp_to[N_RAMPED], ramp_t0[N_RAMPED];
    /* continuous states */
    double s[N_STATES];
    /* outputs (algebraic, evaluated after every step) */
    double p_F, p_B, p_PV, mu, mu_F, mu_B, p_shed, p_curt, theta_0;
    double x, pm_F, pm_B, E_F, E_B, E_PV, E_L, E_shed, E_curt;
    double u_F_ref, u_B_ref, u_PV_ref, chi_F_ref, chi_B_ref;
    int lim_F, lim_B, lim_soc, shedding, n_steps;
} ModelData;

/* Defaults: the start values of modelDescription.xml (tests check they agree). */
#define DEFAULT_TAU 0.5       /* s, power measurement filters (7b) */
#define DEFAULT_TAU_PV 1.0    /* s, PV current-control lag */
#define DEFAULT_X 0.1         /* pu, coupling reactances */
#define DEFAULT_V 1.0         /* pu, voltage magnitudes */
#define DEFAULT_X_0 0.3       /* pu h, initial SoC */
#define DEFAULT_X_MIN 0.2     /* pu h */
#define DEFAULT_X_MAX 3.0     /* pu h */
#define DEFAULT_X_BAND 1e-2   /* pu h, SoC band of the energy limiter */
#define DEFAULT_P_F_MIN 0.2   /* pu */
#define DEFAULT_P_F_MAX 2.0   /* pu */
#define DEFAULT_P_B_MIN -1.0  /* pu */
#define DEFAULT_P_B_MAX 1.0   /* pu */
#define DEFAULT_K_LIM 0.5     /* 1/s, limiter gain (stable iff k_lim tau < 1) */
#define DEFAULT_RTOL 1e-8
#define DEFAULT_ATOL 1e-10
#define DEFAULT_H_MAX 1.0     /* s */
#define DEFAULT_CHI 0.5       /* rad/(s pu) */
#define DEFAULT_T_RAMP 0.0    /* s: references step, as the paper's model */

/* pu past an energy limit over which a held battery's angle is drawn in to
 * follow the FC's (see evaluate() in model.c) */
#define PIN_DEPTH 0.01
/* limiter states below this magnitude count as inactive for the limit flags */
#define LIMITER_ACTIVE 1e-9

#endif
