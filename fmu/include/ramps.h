/*
 * Ramped references (src/ramps.c): every change of a setpoint u_i, the PV limit
 * u_PV or a gain chi_i seen at a communication point moves its reference
 * linearly to the new input over T_ramp. Reference j: R_U + i the setpoint of
 * unit i, R_U_PV the PV limit, R_CHI + i the gain of unit i (config.h).
 */
#ifndef FMU_RAMPS_H
#define FMU_RAMPS_H

#include "model.h"
#include "internal.h"

INTERNAL_BEGIN

typedef struct { double v[N_RAMPED]; } Refs;

/* Every reference at time t. */
void refs_at(const ModelData *m, double t, Refs *r);
/* Every reference at its input, no ramp under way (start, reset). */
void ramps_settle(ModelData *m);
/* At a communication point t: a changed input starts a new ramp from where its
 * reference is now. */
void ramps_follow_inputs(ModelData *m, double t);
/* Unit i (an FC) switched on at t: its setpoint ramps from 0 (its power starts
 * at 0, a start-up), its gain takes the new value at once. */
void ramps_start_up(ModelData *m, int i, double t);

INTERNAL_END

#endif
