/*
 * Generic FMI 2.0 co-simulation layer.
 *
 * Knows the model only through model.h and the model's config.h: a variable
 * table (value reference, type, causality, accepted range, offset into
 * ModelData) and the functions model_initialize, model_event,
 * model_derivatives and model_outputs. The continuous states are advanced by
 * the generic solver in solver.c.
 *
 * Which call is allowed in which state is one mask per function (MASK_...
 * below), following the FMI 2.0 co-simulation state machine: a call outside
 * its states returns fmi2Error with a message naming the call and the state.
 *
 * Errors never crash the host: every failure returns fmi2Error with a log
 * message saying what was wrong; a failed step leaves the instance in an
 * error state from which fmi2SetFMUstate or fmi2Reset recover.
 *
 * Logging: one flag per log category of the model description. Errors
 * (logStatusError) are reported from instantiation on, whatever loggingOn says,
 * because a host that gets fmi2Error needs the reason; fmi2SetDebugLogging
 * switches categories on and off as the standard says (n = 0: all of them) and
 * refuses a category the FMU does not declare.
 *
 * Pointers from the host are checked before use: an instance is used only if
 * it is one this binary made and has not freed (a registry of live instances,
 * so a freed or foreign pointer gives fmi2Error instead of a crash), an FMU
 * state likewise only if this binary made it and has not freed it, serialized
 * bytes only with this build's tag and size, and an array argument of a call
 * with n > 0 only if it is not NULL.
 *
 * Only the FMI functions are exported: the internal headers declare everything
 * else with hidden visibility (include/internal.h), so two FMUs in one process,
 * or a host with functions of the same names, never call each other's model_*
 * or solver_*, however the sources are built.
 */
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi2Functions.h"
#include "model.h"
#include "solver.h"

typedef enum { ST_INSTANTIATED, ST_INIT, ST_STEP, ST_FAILED, ST_TERMINATED } Phase;

static const char *const phase_names[] = {"instantiated", "initialization mode", "step mode",
                                          "error (a step failed)", "terminated"};

#define IN(p) (1 << (p))
#define MASK_ANY (IN(ST_INSTANTIATED) | IN(ST_INIT) | IN(ST_STEP) | IN(ST_FAILED) | IN(ST_TERMINATED))
#define MASK_fmi2SetupExperiment IN(ST_INSTANTIATED)
#define MASK_fmi2EnterInitializationMode IN(ST_INSTANTIATED)
#define MASK_fmi2ExitInitializationMode IN(ST_INIT)
#define MASK_fmi2Terminate (IN(ST_STEP) | IN(ST_FAILED))
#define MASK_fmi2Reset MASK_ANY
/* values can be read once initialization has begun (also after an error, for
 * diagnosis); set: parameters and inputs before the end of initialization,
 * inputs also in step mode (check_settable refines by causality) */
#define MASK_fmi2GetValue (IN(ST_INIT) | IN(ST_STEP) | IN(ST_FAILED) | IN(ST_TERMINATED))
#define MASK_fmi2SetValue (IN(ST_INSTANTIATED) | IN(ST_INIT) | IN(ST_STEP))
/* the state table allows the FMU-state functions in every state but after an
 * fmi2Fatal (which this FMU never returns) */
#define MASK_fmi2GetFMUstate MASK_ANY
#define MASK_fmi2SetFMUstate MASK_ANY
#define MASK_fmi2SerializeFMUstate MASK_fmi2GetFMUstate
#define MASK_fmi2DoStep IN(ST_STEP)
#define MASK_fmi2GetStatus (IN(ST_STEP) | IN(ST_FAILED) | IN(ST_TERMINATED))

/* The link of a registry of live objects (instances, FMU states; below): the
 * first member of what it holds, so a pointer to the object is one to its link. */
typedef struct Live {
    struct Live *next;
} Live;

/* Everything that defines the instance's evolution: copied for FMU states. */
typedef struct {
    ModelData m;
    Solver solver;
    double time;
    Phase phase;
} Snapshot;

/* the log categories of the model description, in its order */
static const char *const log_categories[] = {"logStatusError"};
#define N_LOG_CATEGORIES (sizeof log_categories / sizeof log_categories[0])

typedef struct {
    Live link;  /* first: the registry of live instances */
    Snapshot now;
    fmi2CallbackFunctions cb;
    char name[128];
    int log_on[N_LOG_CATEGORIES];
    int stop_defined;      /* fmi2SetupExperiment gave a stop time ... */
    double stop_time;      /* ... past which fmi2DoStep refuses to step */
    int tolerance_set;     /* fmi2SetupExperiment gave a tolerance ... */
    double tolerance;
    int tolerance_vr_set;  /* ... and the parameter it sets was not set itself */
} Instance;

#define SNAPSHOT_MAGIC 0x444d5043u /* "DMPC" */
#define BUILD_ID_LEN 80

/* An FMU state serialized: a header that tells a state of this build from any
 * other bytes (another FMU's or another build's state, a buffer of another
 * size), then the snapshot. */
typedef struct {
    unsigned magic;
    unsigned size;             /* sizeof(Snapshot) */
    char build[BUILD_ID_LEN];  /* MODEL_BUILD_ID of the build that saved it */
} StateHeader;

#define SERIALIZED_SIZE (sizeof(StateHeader) + sizeof(Snapshot))

/* An FMU state in memory; only boxes in the registry of live states (below)
 * are ever read, so another FMU's state or a freed one is refused unread. */
typedef struct {
    Live link;  /* first: the registry of live states */
    Snapshot snap;
} StateBox;

/* ---- live instances and states ---------------------------------------------
 * What this binary made and has not freed. A host's fmi2Component or
 * fmi2FMUstate is only dereferenced once found here; the lists are short (a host
 * has a few instances and states) and guarded by a spin lock, as hosts call
 * different instances from different threads. */
static Live *live_instances = NULL, *live_states = NULL;
#if defined(_MSC_VER)
#include <intrin.h>
static volatile long live_lock = 0;
#define LIVE_LOCK() while (_InterlockedExchange(&live_lock, 1)) {}
#define LIVE_UNLOCK() _InterlockedExchange(&live_lock, 0)
#else
static volatile char live_lock = 0;
#define LIVE_LOCK() while (__atomic_test_and_set(&live_lock, __ATOMIC_ACQUIRE)) {}
#define LIVE_UNLOCK() __atomic_clear(&live_lock, __ATOMIC_RELEASE)
#endif

static void enlist(Live **list, Live *x) {
    LIVE_LOCK();
    x->next = *list;
    *list = x;
    LIVE_UNLOCK();
}

/* Removes x from the list; 0 if it was not there (freed already, or foreign). */
static int delist(Live **list, const void *x) {
    Live **p;
    int found = 0;
    LIVE_LOCK();
    for (p = list; *p; p = &(*p)->next)
        if ((const void *)*p == x) {
            *p = (*p)->next;
            found = 1;
            break;
        }
    LIVE_UNLOCK();
    return found;
}

static int listed(Live *const *list, const void *x) {
    const Live *p;
    LIVE_LOCK();
    for (p = *list; p && (const void *)p != x; p = p->next) {}
    LIVE_UNLOCK();
    return p != NULL;
}

/* The instance behind a host's pointer, or NULL if it is not a live one. */
static Instance *live(fmi2Component comp) {
    return comp && listed(&live_instances, comp) ? (Instance *)comp : NULL;
}

static int category_index(const char *category) {
    size_t i;
    for (i = 0; i < N_LOG_CATEGORIES; i++)
        if (category && strcmp(category, log_categories[i]) == 0) return (int)i;
    return -1;
}

static void logf_(Instance *c, fmi2Status status, const char *category, const char *fmt, ...) {
    char buf[1024];
    va_list ap;
    size_t i;
    int k = category_index(category);
    (void)status;
    if (!c || !c->cb.logger) return;
    if (k < 0 || !c->log_on[k]) return;
    va_start(ap, fmt);
    vsnprintf(buf, sizeof buf, fmt, ap);
    va_end(ap);
    for (i = 0; buf[i]; i++)  /* the message is a format string for some loggers */
        if (buf[i] == '%') buf[i] = ' ';
    c->cb.logger(c->cb.componentEnvironment, c->name, status, category, buf);
}

static const VarInfo *find(unsigned vr, VarType type) {
    size_t i;
    for (i = 0; i < model_n_variables; i++)
        if (model_variables[i].vr == vr && model_variables[i].type == type)
            return &model_variables[i];
    return NULL;
}

static const char *type_name(VarType t) {
    return t == T_REAL ? "Real" : (t == T_BOOLEAN ? "Boolean" : "Integer");
}

static fmi2Status bad_vr(Instance *c, const char *fn, unsigned vr, VarType t) {
    logf_(c, fmi2Error, "logStatusError", "%s: unknown %s value reference %u", fn,
          type_name(t), vr);
    return fmi2Error;
}

/* An array argument of a call with n > 0 elements must not be NULL. */
static fmi2Status check_arrays(Instance *c, const char *fn, size_t n, const void *vr,
                               const void *value) {
    if (n == 0 || (vr && value)) return fmi2OK;
    logf_(c, fmi2Error, "logStatusError", "%s: %lu values but the %s array is NULL", fn,
          (unsigned long)n, vr ? "value" : "value reference");
    return fmi2Error;
}

static fmi2Status check_phase(Instance *c, const char *fn, int allowed_mask) {
    if (!c) return fmi2Error;
    if (!(IN(c->now.phase) & allowed_mask)) {
        logf_(c, fmi2Error, "logStatusError", "%s is not allowed in state '%s'", fn,
              phase_names[c->now.phase]);
        return fmi2Error;
    }
    return fmi2OK;
}

/* ---- common functions ---------------------------------------------------- */

const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
const char *fmi2GetVersion(void) { return fmi2Version; }

fmi2Status fmi2SetDebugLogging(fmi2Component comp, fmi2Boolean on, size_t n, const fmi2String cats[]) {
    Instance *c = live(comp);
    size_t i;
    if (!c) return fmi2Error;
    if (n > 0 && !cats) {
        logf_(c, fmi2Error, "logStatusError", "fmi2SetDebugLogging: %lu categories but NULL",
              (unsigned long)n);
        return fmi2Error;
    }
    for (i = 0; i < n; i++)  /* all or nothing: check every name first */
        if (category_index(cats[i]) < 0) {
            logf_(c, fmi2Error, "logStatusError",
                  "fmi2SetDebugLogging: unknown log category '%s' (this FMU has: logStatusError)",
                  cats[i] ? cats[i] : "NULL");
            return fmi2Error;
        }
    if (n == 0)
        for (i = 0; i < N_LOG_CATEGORIES; i++) c->log_on[i] = on ? 1 : 0;
    for (i = 0; i < n; i++) c->log_on[category_index(cats[i])] = on ? 1 : 0;
    return fmi2OK;
}

fmi2Component fmi2Instantiate(fmi2String name, fmi2Type type, fmi2String guid,
                              fmi2String location, const fmi2CallbackFunctions *cb,
                              fmi2Boolean visible, fmi2Boolean logging) {
    Instance *c;
    (void)location; (void)visible;
    if (!cb || !cb->allocateMemory || !cb->freeMemory) return NULL;
    c = (Instance *)cb->allocateMemory(1, sizeof(Instance));
    if (!c) return NULL;
    c->cb = *cb;
    snprintf(c->name, sizeof c->name, "%s", name ? name : "instance");
    (void)logging;  /* the only category is logStatusError, reported from the start */
    c->log_on[category_index("logStatusError")] = 1;
    if (type != fmi2CoSimulation) {
        logf_(c, fmi2Error, "logStatusError", "fmi2Instantiate: only co-simulation is supported");
        cb->freeMemory(c);
        return NULL;
    }
    if (!guid || strcmp(guid, MODEL_GUID) != 0) {
        logf_(c, fmi2Error, "logStatusError", "fmi2Instantiate: GUID mismatch (got %s, expected %s)",
              guid ? guid : "NULL", MODEL_GUID);
        cb->freeMemory(c);
        return NULL;
    }
    model_set_defaults(&c->now.m);
    c->now.time = 0.0;
    c->now.phase = ST_INSTANTIATED;
    enlist(&live_instances, &c->link);
    return c;
}

/* Freeing an instance that is not live (freed already, or not made here) does
 * nothing: the function returns void, and there is no live logger to tell. */
void fmi2FreeInstance(fmi2Component comp) {
    Instance *c = live(comp);
    if (c && delist(&live_instances, c)) c->cb.freeMemory(c);
}

fmi2Status fmi2SetupExperiment(fmi2Component comp, fmi2Boolean tol_defined, fmi2Real tol,
                               fmi2Real t0, fmi2Boolean stop_defined, fmi2Real t_stop) {
    Instance *c = live(comp);
    if (check_phase(c, "fmi2SetupExperiment", MASK_fmi2SetupExperiment)) return fmi2Error;
    if (!isfinite(t0)) {
        logf_(c, fmi2Error, "logStatusError", "fmi2SetupExperiment: start time %g is not finite",
              t0);
        return fmi2Error;
    }
    if (stop_defined && !(t_stop >= t0)) {
        logf_(c, fmi2Error, "logStatusError",
              "fmi2SetupExperiment: stop time %g is before the start time %g", t_stop, t0);
        return fmi2Error;
    }
    c->stop_defined = stop_defined ? 1 : 0;
    c->stop_time = t_stop;
    if (tol_defined) {  /* the same range as the parameter it sets */
        const VarInfo *v = find(TOLERANCE_VR, T_REAL);
        if (!(tol >= v->min && tol <= v->max)) {
            logf_(c, fmi2Error, "logStatusError",
                  "fmi2SetupExperiment: tolerance %g is outside [%g, %g] (the range of %s)", tol,
                  v->min, v->max, v->name);
            return fmi2Error;
        }
        c->tolerance_set = 1;
        c->tolerance = tol;
    }
    c->now.time = t0;
    return fmi2OK;
}

fmi2Status fmi2EnterInitializationMode(fmi2Component comp) {
    Instance *c = live(comp);
    if (check_phase(c, "fmi2EnterInitializationMode", MASK_fmi2EnterInitializationMode))
        return fmi2Error;
    c->now.phase = ST_INIT;
    return fmi2OK;
}

/* The model data an instance starts stepping from: the experiment's tolerance
 * applied (an explicit rtol parameter wins) and the synchronized steady state of
 * the parameters and inputs set (model_initialize). For the instance itself at
 * fmi2ExitInitializationMode, and for a copy that answers a get of an output in
 * initialization mode with the same values. */
static int start_model(const Instance *c, ModelData *m, char *msg, size_t len) {
    if (c->tolerance_set && !c->tolerance_vr_set)
        *(double *)((char *)m + find(TOLERANCE_VR, T_REAL)->offset) = c->tolerance;
    return model_initialize(m, msg, len);
}

fmi2Status fmi2ExitInitializationMode(fmi2Component comp) {
    Instance *c = live(comp);
    char msg[512];
    if (check_phase(c, "fmi2ExitInitializationMode", MASK_fmi2ExitInitializationMode))
        return fmi2Error;
    if (start_model(c, &c->now.m, msg, sizeof msg) != MODEL_OK) {
        logf_(c, fmi2Error, "logStatusError", "fmi2ExitInitializationMode: %s", msg);
        c->now.phase = ST_FAILED;
        return fmi2Error;
    }
    solver_init(&c->now.solver, N_STATES, c->now.m.rtol, c->now.m.atol, c->now.m.h_max,
                model_error_weights);
    c->now.phase = ST_STEP;
    return fmi2OK;
}

fmi2Status fmi2Terminate(fmi2Component comp) {
    Instance *c = live(comp);
    if (check_phase(c, "fmi2Terminate", MASK_fmi2Terminate)) return fmi2Error;
    c->now.phase = ST_TERMINATED;
    return fmi2OK;
}

fmi2Status fmi2Reset(fmi2Component comp) {
    Instance *c = live(comp);
    if (check_phase(c, "fmi2Reset", MASK_fmi2Reset)) return fmi2Error;
    memset(&c->now, 0, sizeof c->now);
    c->tolerance_set = c->tolerance_vr_set = 0;
    c->stop_defined = 0;
    model_set_defaults(&c->now.m);
    c->now.phase = ST_INSTANTIATED;
    return fmi2OK;
}

/* ---- getters and setters -------------------------------------------------- */

/* Where the values of a get call are read. In initialization mode the outputs
 * must already be those the instance will start from: start_model on a copy.
 * Outside initialization mode, and for inputs and parameters: the instance. */
static fmi2Status source_of(Instance *c, const char *fn, const VarInfo *v, ModelData *scratch,
                            int *ready, const ModelData **m) {
    char msg[512];
    if (c->now.phase != ST_INIT || v->kind != K_OUTPUT) {
        *m = &c->now.m;
        return fmi2OK;
    }
    if (!*ready) {
        *scratch = c->now.m;
        if (start_model(c, scratch, msg, sizeof msg) != MODEL_OK) {
            logf_(c, fmi2Error, "logStatusError", "%s of output %s in initialization mode: %s",
                  fn, v->name, msg);
            return fmi2Error;
        }
        *ready = 1;
    }
    *m = scratch;
    return fmi2OK;
}

fmi2Status fmi2GetReal(fmi2Component comp, const fmi2ValueReference vr[], size_t n, fmi2Real value[]) {
    Instance *c = live(comp);
    ModelData scratch;
    const ModelData *m;
    int ready = 0;
    size_t i;
    if (check_phase(c, "fmi2GetReal", MASK_fmi2GetValue)) return fmi2Error;
    if (check_arrays(c, "fmi2GetReal", n, vr, value)) return fmi2Error;
    for (i = 0; i < n; i++) {
        const VarInfo *v = find(vr[i], T_REAL);
        if (!v) return bad_vr(c, "fmi2GetReal", vr[i], T_REAL);
        if (source_of(c, "fmi2GetReal", v, &scratch, &ready, &m)) return fmi2Error;
        value[i] = *(const double *)((const char *)m + v->offset);
    }
    return fmi2OK;
}

static fmi2Status get_int(Instance *c, const char *fn, VarType t, const fmi2ValueReference vr[],
                          size_t n, int value[]) {
    ModelData scratch;
    const ModelData *m;
    int ready = 0;
    size_t i;
    if (check_phase(c, fn, MASK_fmi2GetValue)) return fmi2Error;
    if (check_arrays(c, fn, n, vr, value)) return fmi2Error;
    for (i = 0; i < n; i++) {
        const VarInfo *v = find(vr[i], t);
        if (!v) return bad_vr(c, fn, vr[i], t);
        if (source_of(c, fn, v, &scratch, &ready, &m)) return fmi2Error;
        value[i] = *(const int *)((const char *)m + v->offset);
    }
    return fmi2OK;
}

fmi2Status fmi2GetInteger(fmi2Component comp, const fmi2ValueReference vr[], size_t n, fmi2Integer value[]) {
    return get_int(live(comp), "fmi2GetInteger", T_INTEGER, vr, n, value);
}

fmi2Status fmi2GetBoolean(fmi2Component comp, const fmi2ValueReference vr[], size_t n, fmi2Boolean value[]) {
    return get_int(live(comp), "fmi2GetBoolean", T_BOOLEAN, vr, n, value);
}

static fmi2Status no_strings(Instance *c, const char *fn, const fmi2ValueReference vr[],
                             size_t n, int mask) {
    if (check_phase(c, fn, mask)) return fmi2Error;
    if (n == 0) return fmi2OK;
    if (!vr) return check_arrays(c, fn, n, vr, vr);
    logf_(c, fmi2Error, "logStatusError",
          "%s: unknown String value reference %u (this model has no String variables)", fn,
          vr[0]);
    return fmi2Error;
}

fmi2Status fmi2GetString(fmi2Component comp, const fmi2ValueReference vr[], size_t n, fmi2String value[]) {
    (void)value;
    return no_strings(live(comp), "fmi2GetString", vr, n, MASK_fmi2GetValue);
}

/* Whether a variable may be set now: inputs after instantiation, parameters
 * only before the end of initialization, outputs never. */
static fmi2Status check_settable(Instance *c, const char *fn, const VarInfo *v) {
    if (v->kind == K_OUTPUT) {
        logf_(c, fmi2Error, "logStatusError", "%s: %s is an output and cannot be set", fn, v->name);
        return fmi2Error;
    }
    if (v->kind == K_PARAMETER && c->now.phase == ST_STEP) {
        logf_(c, fmi2Error, "logStatusError",
              "%s: parameter %s is fixed after initialization", fn, v->name);
        return fmi2Error;
    }
    return fmi2OK;
}

fmi2Status fmi2SetReal(fmi2Component comp, const fmi2ValueReference vr[], size_t n, const fmi2Real value[]) {
    Instance *c = live(comp);
    size_t i;
    if (check_phase(c, "fmi2SetReal", MASK_fmi2SetValue)) return fmi2Error;
    if (check_arrays(c, "fmi2SetReal", n, vr, value)) return fmi2Error;
    /* validate all first, so a rejected call changes nothing */
    for (i = 0; i < n; i++) {
        const VarInfo *v = find(vr[i], T_REAL);
        if (!v) return bad_vr(c, "fmi2SetReal", vr[i], T_REAL);
        if (check_settable(c, "fmi2SetReal", v)) return fmi2Error;
        if (!isfinite(value[i])) {
            logf_(c, fmi2Error, "logStatusError", "fmi2SetReal: %s = %g is not a finite number",
                  v->name, value[i]);
            return fmi2Error;
        }
        if (value[i] < v->min || value[i] > v->max) {
            logf_(c, fmi2Error, "logStatusError", "fmi2SetReal: %s = %g is outside [%g, %g]",
                  v->name, value[i], v->min, v->max);
            return fmi2Error;
        }
    }
    for (i = 0; i < n; i++) {
        const VarInfo *v = find(vr[i], T_REAL);
        *(double *)((char *)&c->now.m + v->offset) = value[i];
        if (vr[i] == TOLERANCE_VR) c->tolerance_vr_set = 1;
    }
    return fmi2OK;
}

static fmi2Status set_int(Instance *c, const char *fn, VarType t, const fmi2ValueReference vr[],
                          size_t n, const int value[]) {
    size_t i;
    if (check_phase(c, fn, MASK_fmi2SetValue)) return fmi2Error;
    if (check_arrays(c, fn, n, vr, value)) return fmi2Error;
    for (i = 0; i < n; i++) {
        const VarInfo *v = find(vr[i], t);
        if (!v) return bad_vr(c, fn, vr[i], t);
        if (check_settable(c, fn, v)) return fmi2Error;
        if (t == T_BOOLEAN && value[i] != fmi2False && value[i] != fmi2True) {
            logf_(c, fmi2Error, "logStatusError", "%s: %s = %d is not a Boolean (%d or %d)",
                  fn, v->name, value[i], fmi2False, fmi2True);
            return fmi2Error;
        }
    }
    for (i = 0; i < n; i++) {
        const VarInfo *v = find(vr[i], t);
        *(int *)((char *)&c->now.m + v->offset) = value[i];
    }
    return fmi2OK;
}

fmi2Status fmi2SetInteger(fmi2Component comp, const fmi2ValueReference vr[], size_t n, const fmi2Integer value[]) {
    return set_int(live(comp), "fmi2SetInteger", T_INTEGER, vr, n, value);
}

fmi2Status fmi2SetBoolean(fmi2Component comp, const fmi2ValueReference vr[], size_t n, const fmi2Boolean value[]) {
    return set_int(live(comp), "fmi2SetBoolean", T_BOOLEAN, vr, n, value);
}

fmi2Status fmi2SetString(fmi2Component comp, const fmi2ValueReference vr[], size_t n, const fmi2String value[]) {
    (void)value;
    return no_strings(live(comp), "fmi2SetString", vr, n, MASK_fmi2SetValue);
}

/* ---- FMU states -----------------------------------------------------------
 * A state is a StateBox this binary allocated (the host's allocateMemory) and
 * has not freed; the serialized form is a StateHeader and the snapshot. Boxes
 * are never copied through the stack: a snapshot of the detailed plant is over
 * 128 KiB, more than a host's worker thread may have. */

static fmi2Status check_state(Instance *c, const char *fn, fmi2FMUstate state) {
    if (!state) {
        logf_(c, fmi2Error, "logStatusError", "%s: NULL state", fn);
        return fmi2Error;
    }
    if (!listed(&live_states, state)) {
        logf_(c, fmi2Error, "logStatusError",
              "%s: refused: not a state of this FMU (another FMU's, or freed)", fn);
        return fmi2Error;
    }
    return fmi2OK;
}

/* *state, a box of this FMU to overwrite, or a new one. */
static StateBox *box_for(Instance *c, const char *fn, fmi2FMUstate *state) {
    StateBox *box;
    if (*state) {
        if (check_state(c, fn, *state)) return NULL;
        return (StateBox *)*state;
    }
    box = (StateBox *)c->cb.allocateMemory(1, sizeof(StateBox));
    if (!box) {
        logf_(c, fmi2Error, "logStatusError", "%s: out of memory", fn);
        return NULL;
    }
    enlist(&live_states, &box->link);
    *state = box;
    return box;
}

fmi2Status fmi2GetFMUstate(fmi2Component comp, fmi2FMUstate *state) {
    Instance *c = live(comp);
    StateBox *box;
    if (check_phase(c, "fmi2GetFMUstate", MASK_fmi2GetFMUstate)) return fmi2Error;
    if (!state) {
        logf_(c, fmi2Error, "logStatusError", "fmi2GetFMUstate: NULL pointer to the state");
        return fmi2Error;
    }
    if (!(box = box_for(c, "fmi2GetFMUstate", state))) return fmi2Error;
    memcpy(&box->snap, &c->now, sizeof(Snapshot));
    return fmi2OK;
}

fmi2Status fmi2SetFMUstate(fmi2Component comp, fmi2FMUstate state) {
    Instance *c = live(comp);
    if (check_phase(c, "fmi2SetFMUstate", MASK_fmi2SetFMUstate)) return fmi2Error;
    if (check_state(c, "fmi2SetFMUstate", state)) return fmi2Error;
    memcpy(&c->now, &((const StateBox *)state)->snap, sizeof(Snapshot));
    return fmi2OK;
}

fmi2Status fmi2FreeFMUstate(fmi2Component comp, fmi2FMUstate *state) {
    Instance *c = live(comp);
    if (!c) return fmi2Error;
    if (!state) {
        logf_(c, fmi2Error, "logStatusError", "fmi2FreeFMUstate: NULL pointer to the state");
        return fmi2Error;
    }
    if (!*state) return fmi2OK;  /* freeing NULL is allowed */
    if (!delist(&live_states, *state)) return check_state(c, "fmi2FreeFMUstate", *state);
    c->cb.freeMemory(*state);
    *state = NULL;
    return fmi2OK;
}

fmi2Status fmi2SerializedFMUstateSize(fmi2Component comp, fmi2FMUstate state, size_t *size) {
    Instance *c = live(comp);
    if (!c) return fmi2Error;
    if (!size) {
        logf_(c, fmi2Error, "logStatusError", "fmi2SerializedFMUstateSize: NULL size");
        return fmi2Error;
    }
    if (check_state(c, "fmi2SerializedFMUstateSize", state)) return fmi2Error;
    *size = SERIALIZED_SIZE;
    return fmi2OK;
}

fmi2Status fmi2SerializeFMUstate(fmi2Component comp, fmi2FMUstate state, fmi2Byte bytes[], size_t size) {
    Instance *c = live(comp);
    StateHeader head;
    if (check_phase(c, "fmi2SerializeFMUstate", MASK_fmi2SerializeFMUstate)) return fmi2Error;
    if (!state || !bytes) {
        logf_(c, fmi2Error, "logStatusError", "fmi2SerializeFMUstate: NULL %s",
              state ? "buffer" : "state");
        return fmi2Error;
    }
    if (check_state(c, "fmi2SerializeFMUstate", state)) return fmi2Error;
    if (size < SERIALIZED_SIZE) {
        logf_(c, fmi2Error, "logStatusError", "fmi2SerializeFMUstate: buffer of %lu bytes is too small",
              (unsigned long)size);
        return fmi2Error;
    }
    memset(&head, 0, sizeof head);
    head.magic = SNAPSHOT_MAGIC;
    head.size = (unsigned)sizeof(Snapshot);
    snprintf(head.build, sizeof head.build, "%s", MODEL_BUILD_ID);
    memcpy(bytes, &head, sizeof head);
    memcpy(bytes + sizeof head, &((const StateBox *)state)->snap, sizeof(Snapshot));
    return fmi2OK;
}

fmi2Status fmi2DeSerializeFMUstate(fmi2Component comp, const fmi2Byte bytes[], size_t size, fmi2FMUstate *state) {
    Instance *c = live(comp);
    StateHeader head;
    StateBox *box;
    if (check_phase(c, "fmi2DeSerializeFMUstate", MASK_ANY)) return fmi2Error;
    if (!state || !bytes) {
        logf_(c, fmi2Error, "logStatusError", "fmi2DeSerializeFMUstate: NULL %s",
              state ? "buffer" : "pointer to the state");
        return fmi2Error;
    }
    if (size != SERIALIZED_SIZE) {
        logf_(c, fmi2Error, "logStatusError",
              "fmi2DeSerializeFMUstate: %lu bytes given, a state of this FMU has %lu",
              (unsigned long)size, (unsigned long)SERIALIZED_SIZE);
        return fmi2Error;
    }
    memcpy(&head, bytes, sizeof head);  /* the buffer need not be aligned */
    if (head.magic != SNAPSHOT_MAGIC || head.size != sizeof(Snapshot)) {
        logf_(c, fmi2Error, "logStatusError", "fmi2DeSerializeFMUstate: not a state of this FMU");
        return fmi2Error;
    }
    head.build[BUILD_ID_LEN - 1] = '\0';
    if (strcmp(head.build, MODEL_BUILD_ID) != 0) {
        logf_(c, fmi2Error, "logStatusError",
              "fmi2DeSerializeFMUstate: the state was saved by another build of the model "
              "(build %s; this is build %s)", head.build, MODEL_BUILD_ID);
        return fmi2Error;
    }
    if (!(box = box_for(c, "fmi2DeSerializeFMUstate", state))) return fmi2Error;
    memcpy(&box->snap, bytes + sizeof head, sizeof(Snapshot));
    return fmi2OK;
}

fmi2Status fmi2GetDirectionalDerivative(fmi2Component comp, const fmi2ValueReference u[], size_t nu,
                                        const fmi2ValueReference z[], size_t nz,
                                        const fmi2Real dv[], fmi2Real dz[]) {
    (void)u; (void)nu; (void)z; (void)nz; (void)dv; (void)dz;
    logf_(live(comp), fmi2Error, "logStatusError",
          "fmi2GetDirectionalDerivative is not provided by this FMU");
    return fmi2Error;
}

/* ---- co-simulation -------------------------------------------------------- */

fmi2Status fmi2SetRealInputDerivatives(fmi2Component comp, const fmi2ValueReference vr[], size_t n,
                                       const fmi2Integer order[], const fmi2Real value[]) {
    (void)vr; (void)n; (void)order; (void)value;
    logf_(live(comp), fmi2Error, "logStatusError", "input derivatives are not supported");
    return fmi2Error;
}

fmi2Status fmi2GetRealOutputDerivatives(fmi2Component comp, const fmi2ValueReference vr[], size_t n,
                                        const fmi2Integer order[], fmi2Real value[]) {
    (void)vr; (void)n; (void)order; (void)value;
    logf_(live(comp), fmi2Error, "logStatusError", "output derivatives are not supported");
    return fmi2Error;
}

fmi2Status fmi2DoStep(fmi2Component comp, fmi2Real t, fmi2Real h, fmi2Boolean no_prior) {
    Instance *c = live(comp);
    Snapshot *s;
    char msg[768];
    int status;
    long n_steps0, n_rejected0;
    (void)no_prior;
    if (!c) return fmi2Error;
    s = &c->now;
    if (s->phase == ST_FAILED) {
        logf_(c, fmi2Error, "logStatusError",
              "fmi2DoStep: an earlier step failed; restore a state (fmi2SetFMUstate) or reset");
        return fmi2Error;
    }
    if (check_phase(c, "fmi2DoStep", MASK_fmi2DoStep)) return fmi2Error;
    if (!(h > 0.0) || !isfinite(h)) {
        logf_(c, fmi2Error, "logStatusError", "fmi2DoStep: communication step size %g must be positive", h);
        return fmi2Error;
    }
    if (!isfinite(t) || fabs(t - s->time) > 1e-9 * fmax(1.0, fabs(s->time))) {
        logf_(c, fmi2Error, "logStatusError",
              "fmi2DoStep: communication point %.17g does not match the FMU time %.17g", t, s->time);
        return fmi2Error;
    }
    if (c->stop_defined && s->time + h > c->stop_time + 1e-9 * fmax(1.0, fabs(c->stop_time))) {
        logf_(c, fmi2Error, "logStatusError",
              "fmi2DoStep: a step to t = %.17g s would pass the stop time %.17g s set by "
              "fmi2SetupExperiment", s->time + h, c->stop_time);
        return fmi2Error;
    }
    model_event(&s->m, s->time);
    n_steps0 = s->solver.n_steps;
    n_rejected0 = s->solver.n_rejected;
    /* in pieces that end where the right-hand side has a kink (a ramp ends), so
     * the error control never steps across one */
    {
        double from = s->time, to;
        const double end = s->time + h;
        do {
            to = model_next_kink(&s->m, from, end);
            status = solver_integrate(&s->solver, model_derivatives, &s->m, from, to, s->m.s);
            from = to;
        } while (status == 0 && to < end);
    }
    if (status == 0) status = model_outputs(&s->m, s->time + h, msg, sizeof msg);
    else if (status > 0) {
        msg[0] = '\0';
        model_explain(&s->m, s->solver.t, s->solver.y_new, msg, sizeof msg);
        if (!msg[0])  /* the model has no words for the state next to y_new that failed */
            snprintf(msg, sizeof msg, "the model cannot be evaluated next to the state at "
                     "t = %.9g s (model error %d: %s)", s->solver.t, status,
                     status == MODEL_LOSS_OF_SYNC ? "loss of synchronism" : "bad parameters");
    }
    else if (status == SOLVER_UNDERFLOW)
        snprintf(msg, sizeof msg, "step size underflow at t = %.9g s", s->solver.t);
    else
        snprintf(msg, sizeof msg, "the solver made no progress: %ld steps (%ld rejected) "
                 "reached only t = %.9g s, beyond the work bound of a step of this "
                 "length; the state is diverging or too stiff for the solver",
                 s->solver.n_steps - n_steps0 + s->solver.n_rejected - n_rejected0,
                 s->solver.n_rejected - n_rejected0, s->solver.t);
    s->m.n_steps = (int)(s->solver.n_steps & 0x7fffffff);
    if (status != 0) {
        logf_(c, fmi2Error, "logStatusError", "fmi2DoStep from t = %.9g s, h = %g s: %s", t, h, msg);
        s->phase = ST_FAILED;
        return fmi2Error;
    }
    s->time += h;
    return fmi2OK;
}

fmi2Status fmi2CancelStep(fmi2Component comp) {
    Instance *c = live(comp);
    if (!c) return fmi2Error;
    logf_(c, fmi2Error, "logStatusError",
          "fmi2CancelStep: fmi2DoStep is synchronous, there is no pending step to cancel");
    return fmi2Error;
}

/* doStep is synchronous, so fmi2DoStepStatus and fmi2PendingStatus never have
 * anything to report; fmi2LastSuccessfulTime and fmi2Terminated do. */
fmi2Status fmi2GetStatus(fmi2Component comp, const fmi2StatusKind k, fmi2Status *value) {
    Instance *c = live(comp);
    if (check_phase(c, "fmi2GetStatus", MASK_fmi2GetStatus)) return fmi2Error;
    if (check_arrays(c, "fmi2GetStatus", 1, value, value)) return fmi2Error;
    if (k != fmi2DoStepStatus) return fmi2Discard;
    *value = c->now.phase == ST_FAILED ? fmi2Error : fmi2OK;
    return fmi2OK;
}

fmi2Status fmi2GetRealStatus(fmi2Component comp, const fmi2StatusKind k, fmi2Real *value) {
    Instance *c = live(comp);
    if (check_phase(c, "fmi2GetRealStatus", MASK_fmi2GetStatus)) return fmi2Error;
    if (check_arrays(c, "fmi2GetRealStatus", 1, value, value)) return fmi2Error;
    if (k == fmi2LastSuccessfulTime) {
        *value = c->now.time;
        return fmi2OK;
    }
    return fmi2Discard;
}

fmi2Status fmi2GetIntegerStatus(fmi2Component comp, const fmi2StatusKind k, fmi2Integer *value) {
    Instance *c = live(comp);
    (void)k;
    if (check_phase(c, "fmi2GetIntegerStatus", MASK_fmi2GetStatus)) return fmi2Error;
    if (check_arrays(c, "fmi2GetIntegerStatus", 1, value, value)) return fmi2Error;
    return fmi2Discard;  /* no integer status is defined for co-simulation */
}

fmi2Status fmi2GetBooleanStatus(fmi2Component comp, const fmi2StatusKind k, fmi2Boolean *value) {
    Instance *c = live(comp);
    if (check_phase(c, "fmi2GetBooleanStatus", MASK_fmi2GetStatus)) return fmi2Error;
    if (check_arrays(c, "fmi2GetBooleanStatus", 1, value, value)) return fmi2Error;
    if (k == fmi2Terminated) {  /* the slave never asks to end the simulation */
        *value = fmi2False;
        return fmi2OK;
    }
    return fmi2Discard;
}

fmi2Status fmi2GetStringStatus(fmi2Component comp, const fmi2StatusKind k, fmi2String *value) {
    Instance *c = live(comp);
    (void)k;
    if (check_phase(c, "fmi2GetStringStatus", MASK_fmi2GetStatus)) return fmi2Error;
    if (check_arrays(c, "fmi2GetStringStatus", 1, value, value)) return fmi2Error;
    return fmi2Discard;  /* fmi2PendingStatus: doStep is synchronous, nothing pends */
}
