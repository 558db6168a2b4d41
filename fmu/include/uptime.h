/*
 * Minimum up time (src/uptime.c): the run timer of every switched unit with the
 * role up_time (UP_TIME_UNITS in config.h, N_UP of them).
 */
#ifndef FMU_UPTIME_H
#define FMU_UPTIME_H

#include "model.h"
#include "internal.h"

INTERNAL_BEGIN

/* At the start: a unit that is on has been on for on_time_0 h. */
void uptime_initialize(ModelData *m);
/* At a communication point t, before the model connects or disconnects its
 * switched units: start the timer of a unit switched on, and flag a stop that
 * comes before the unit's minimum up time. */
void uptime_event(ModelData *m, double t);
/* The outputs at time t: each unit's time on. */
void uptime_outputs(ModelData *m, double t);

INTERNAL_END

#endif
