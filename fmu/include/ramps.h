/*
 * Ramped references (src/ramps.c): every change of a setpoint u_i, the PV limit
 * u_PV or a gain chi_i seen at a communication point moves its reference
 * linearly to the new input over T_ramp. Reference j: R_U + i the setpoint of
 * unit i, R_U_PV the PV limit, R_CHI + i the gain of unit i (config.h).
 */
#ifndef FMU_RAMPS_H
#define FMU_RAMPS_H

#include "model.h"

typedef struct { double v[N_RAMPED]; } Refs;

/* The input reference j follows. */
double *ramped_input(ModelData *m, int j);
/* Reference j at time t. */
double ramp_value(const ModelData *m, int j, double t);
/* Every reference at time t. */
void refs_at(const ModelData *m, double t, Refs *r);
/* Every reference at its input, no ramp under way (start, reset). */
void ramps_settle(ModelData *m);
/* A new ramp of reference j from `from` at t to its input. */
void ramp_start(ModelData *m, int j, double from, double t);

#endif
