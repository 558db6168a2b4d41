/*
 * Minimum up time, shared by every model whose ModelData has the switched
 * units' delta and fc_on, the parameters up_time and on_time_0 (h) and the
 * fields on_since, t_on and early of config.h.
 *
 * A unit with a minimum up time (a diesel set) carries a run timer: on_since is
 * the time it was last switched on, t_on = t - on_since while it is on and 0
 * while it is off. The controller plans with the minimum up time (its rows in
 * Problem 1); the plant measures it. A stop commanded before the unit has been
 * on for up_time is carried out, as a generator's breaker would be, and flagged:
 * early is true from that stop until the unit is next switched on, so a run
 * table shows every short run and the metrics count them.
 */
#include "uptime.h"

static const int up_switched[N_UP_ARR] = UP_TIME_UNITS;

void uptime_initialize(ModelData *m) {
    int k;
    for (k = 0; k < N_UP; k++) {
        m->on_since[k] = -3600.0 * m->on_time_0[k];
        m->early[k] = 0;
    }
}

void uptime_event(ModelData *m, double t) {
    int k;
    for (k = 0; k < N_UP; k++) {
        const int f = up_switched[k];
        if (m->delta[f] && !m->fc_on[f]) {
            m->on_since[k] = t;
            m->early[k] = 0;
        } else if (!m->delta[f] && m->fc_on[f]) {
            m->early[k] = t - m->on_since[k] < 3600.0 * m->up_time[k] - UP_TIME_TOL;
        }
    }
}

void uptime_outputs(ModelData *m, double t) {
    int k;
    for (k = 0; k < N_UP; k++)
        m->t_on[k] = m->fc_on[up_switched[k]] ? t - m->on_since[k] : 0.0;
}
