/*
 * An FMI 2.0 co-simulation host in plain C for the conformance tests
 * (tests/test_fmi_host.py compiles and runs it). Each mode checks one part of
 * the standard against a binary and prints what it found; exit 0 means every
 * check of that mode held, a non-zero exit names the first that did not.
 *
 *   fmi_host init    LIB GUID VR_OUT EXPECTED   outputs in initialization mode
 *   fmi_host stop    LIB GUID                   a step past stopTime is refused
 *   fmi_host state   LIB GUID VR_OUT            FMU states from instantiation on;
 *                                               save, serialize, restore elsewhere
 *   fmi_host logging LIB GUID                   fmi2SetDebugLogging and messages
 *   fmi_host two     LIB_A GUID_A VR_A LIB_B GUID_B VR_B
 *                                               two FMUs loaded RTLD_GLOBAL into one
 *                                               process, stepped interleaved
 *   fmi_host null    LIB GUID                   NULL arrays, status pointers and
 *                                               instances, a double fmi2FreeInstance
 *   fmi_host tiny    LIB GUID VR_OUT            steps of 1e-13 s and 1e-15 s; a NaN
 *                                               communication point is refused
 *   fmi_host foreign LIB_A GUID_A LIB_B GUID_B  B's state, a freed state and a
 *                                               buffer are refused by A
 *   fmi_host stack   LIB GUID KIB               a run with states on a thread whose
 *                                               stack is KIB KiB
 */
#include <math.h>  /* NAN only: the host links no libm, an FMU must bring its own */
#include <pthread.h>
#include <dlfcn.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi2Functions.h"

static int n_messages = 0;

static double absval(double x) { return x < 0.0 ? -x : x; }
static double larger(double x, double y) { return x > y ? x : y; }

static void logger(fmi2ComponentEnvironment e, fmi2String name, fmi2Status s, fmi2String cat,
                   fmi2String msg, ...) {
    (void)e; (void)name;
    n_messages++;
    fprintf(stderr, "[%d %s] %s\n", s, cat, msg);
}

/* A function of the same name as one inside the FMU: if the FMU exported its
 * own and the dynamic linker bound the FMU's call to ours, this would run. */
void solver_init(void) {
    fprintf(stderr, "the FMU called the host's solver_init\n");
    exit(90);
}

typedef struct {
    void *lib;
    fmi2InstantiateTYPE *instantiate;
    fmi2FreeInstanceTYPE *free_instance;
    fmi2SetupExperimentTYPE *setup;
    fmi2EnterInitializationModeTYPE *enter_init;
    fmi2ExitInitializationModeTYPE *exit_init;
    fmi2DoStepTYPE *do_step;
    fmi2CancelStepTYPE *cancel_step;
    fmi2GetRealTYPE *get_real;
    fmi2SetDebugLoggingTYPE *set_debug_logging;
    fmi2GetFMUstateTYPE *get_state;
    fmi2SetFMUstateTYPE *set_state;
    fmi2FreeFMUstateTYPE *free_state;
    fmi2SerializedFMUstateSizeTYPE *state_size;
    fmi2SerializeFMUstateTYPE *serialize;
    fmi2DeSerializeFMUstateTYPE *deserialize;
    fmi2SetRealTYPE *set_real;
    fmi2GetIntegerTYPE *get_integer;
    fmi2SetIntegerTYPE *set_integer;
    fmi2GetBooleanTYPE *get_boolean;
    fmi2SetBooleanTYPE *set_boolean;
    fmi2GetStringTYPE *get_string;
    fmi2SetStringTYPE *set_string;
    fmi2GetStatusTYPE *get_status;
    fmi2GetRealStatusTYPE *get_real_status;
    fmi2GetIntegerStatusTYPE *get_integer_status;
    fmi2GetBooleanStatusTYPE *get_boolean_status;
    fmi2GetStringStatusTYPE *get_string_status;
} Api;

#define LOAD(field, name) \
    if (!(a->field = (name##TYPE *)dlsym(a->lib, #name))) { \
        fprintf(stderr, "missing %s\n", #name); exit(3); }

static void load(Api *a, const char *path, int flags) {
    a->lib = dlopen(path, RTLD_NOW | flags);
    if (!a->lib) { fprintf(stderr, "dlopen: %s\n", dlerror()); exit(4); }
    LOAD(instantiate, fmi2Instantiate) LOAD(free_instance, fmi2FreeInstance)
    LOAD(setup, fmi2SetupExperiment) LOAD(enter_init, fmi2EnterInitializationMode)
    LOAD(exit_init, fmi2ExitInitializationMode) LOAD(do_step, fmi2DoStep)
    LOAD(cancel_step, fmi2CancelStep) LOAD(get_real, fmi2GetReal)
    LOAD(set_debug_logging, fmi2SetDebugLogging) LOAD(get_state, fmi2GetFMUstate)
    LOAD(set_state, fmi2SetFMUstate) LOAD(free_state, fmi2FreeFMUstate)
    LOAD(state_size, fmi2SerializedFMUstateSize) LOAD(serialize, fmi2SerializeFMUstate)
    LOAD(deserialize, fmi2DeSerializeFMUstate)
    LOAD(set_real, fmi2SetReal) LOAD(get_integer, fmi2GetInteger)
    LOAD(set_integer, fmi2SetInteger) LOAD(get_boolean, fmi2GetBoolean)
    LOAD(set_boolean, fmi2SetBoolean) LOAD(get_string, fmi2GetString)
    LOAD(set_string, fmi2SetString) LOAD(get_status, fmi2GetStatus)
    LOAD(get_real_status, fmi2GetRealStatus) LOAD(get_integer_status, fmi2GetIntegerStatus)
    LOAD(get_boolean_status, fmi2GetBooleanStatus)
    LOAD(get_string_status, fmi2GetStringStatus)
}

static const fmi2CallbackFunctions callbacks = {logger, calloc, free, NULL, NULL};

static fmi2Component start(Api *a, const char *guid) {
    fmi2Component c = a->instantiate("host", fmi2CoSimulation, guid, "", &callbacks, fmi2False,
                                     fmi2False);
    if (!c) { fprintf(stderr, "fmi2Instantiate failed\n"); exit(5); }
    return c;
}

static void initialize(Api *a, fmi2Component c) {
    if (a->setup(c, fmi2False, 0.0, 0.0, fmi2False, 0.0) != fmi2OK) exit(6);
    if (a->enter_init(c) != fmi2OK) exit(7);
    if (a->exit_init(c) != fmi2OK) exit(8);
}

#define CHECK(cond, code, what) \
    if (!(cond)) { fprintf(stderr, "check failed: %s\n", what); return code; }

static int mode_init(Api *a, const char *guid, fmi2ValueReference vr, double expected) {
    fmi2Component c = start(a, guid);
    fmi2Real before, after;
    CHECK(a->setup(c, fmi2False, 0.0, 0.0, fmi2False, 0.0) == fmi2OK, 10, "setup");
    CHECK(a->enter_init(c) == fmi2OK, 11, "enter initialization mode");
    CHECK(a->get_real(c, &vr, 1, &before) == fmi2OK, 12, "get an output in initialization");
    CHECK(a->exit_init(c) == fmi2OK, 13, "exit initialization mode");
    CHECK(a->get_real(c, &vr, 1, &after) == fmi2OK, 14, "get the output after it");
    printf("initialization %.17g after %.17g\n", before, after);
    CHECK(before == expected, 15, "the output in initialization mode is its initial value");
    CHECK(before == after, 16, "the same value before and after leaving initialization");
    a->free_instance(c);
    return 0;
}

static int mode_stop(Api *a, const char *guid) {
    fmi2Component c = start(a, guid);
    int k;
    CHECK(a->setup(c, fmi2False, 0.0, 0.0, fmi2True, 10.0) == fmi2OK, 20, "setup with stop");
    CHECK(a->enter_init(c) == fmi2OK && a->exit_init(c) == fmi2OK, 21, "initialization");
    for (k = 0; k < 10; k++)
        CHECK(a->do_step(c, k, 1.0, fmi2True) == fmi2OK, 22, "a step up to the stop time");
    n_messages = 0;
    CHECK(a->do_step(c, 10.0, 1.0, fmi2True) == fmi2Error, 23, "a step past the stop time");
    CHECK(n_messages == 1, 24, "its refusal says why");
    printf("refused the step past stopTime\n");
    a->free_instance(c);
    return 0;
}

static int mode_state(Api *a, const char *guid, fmi2ValueReference vr) {
    fmi2Component c = start(a, guid), d;
    fmi2FMUstate s = NULL, t = NULL;
    size_t size = 0;
    fmi2Byte *bytes;
    fmi2Real x_c, x_d;
    int k;
    /* right after instantiation: the state table allows every FMU-state call */
    CHECK(a->get_state(c, &s) == fmi2OK, 30, "fmi2GetFMUstate after instantiation");
    CHECK(a->set_state(c, s) == fmi2OK, 31, "fmi2SetFMUstate after instantiation");
    CHECK(a->state_size(c, s, &size) == fmi2OK && size > 0, 32, "state size");
    bytes = (fmi2Byte *)malloc(size);
    CHECK(a->serialize(c, s, bytes, size) == fmi2OK, 33, "serialize after instantiation");
    a->free_state(c, &s);
    free(bytes);
    /* as fmusim saves a final state and restores it into a new instance */
    initialize(a, c);
    for (k = 0; k < 5; k++) CHECK(a->do_step(c, k, 1.0, fmi2True) == fmi2OK, 34, "step");
    CHECK(a->get_state(c, &s) == fmi2OK && a->state_size(c, s, &size) == fmi2OK, 35, "save");
    bytes = (fmi2Byte *)malloc(size);
    CHECK(a->serialize(c, s, bytes, size) == fmi2OK, 36, "serialize the final state");
    d = start(a, guid);  /* a new instance, still in the instantiated state */
    CHECK(a->deserialize(d, bytes, size, &t) == fmi2OK, 37, "deserialize into a new instance");
    CHECK(a->set_state(d, t) == fmi2OK, 38, "restore it right after instantiation");
    for (k = 5; k < 10; k++) {
        CHECK(a->do_step(c, k, 1.0, fmi2True) == fmi2OK, 39, "step the original");
        CHECK(a->do_step(d, k, 1.0, fmi2True) == fmi2OK, 40, "step the restored one");
    }
    CHECK(a->get_real(c, &vr, 1, &x_c) == fmi2OK && a->get_real(d, &vr, 1, &x_d) == fmi2OK,
          41, "read both");
    printf("original %.17g restored %.17g\n", x_c, x_d);
    CHECK(x_c == x_d, 42, "the restored instance continues bit for bit");
    a->free_state(c, &s);
    a->free_state(d, &t);
    free(bytes);
    a->free_instance(c);
    a->free_instance(d);
    return 0;
}

static int mode_logging(Api *a, const char *guid) {
    fmi2Component c = start(a, guid);
    fmi2String unknown[] = {"logNoSuchCategory"};
    fmi2String errors[] = {"logStatusError"};
    fmi2ValueReference bad = 999999;
    fmi2Real v;
    n_messages = 0;
    CHECK(a->set_debug_logging(c, fmi2True, 1, unknown) == fmi2Error, 50,
          "an unknown category is refused");
    CHECK(n_messages == 1, 51, "naming it");
    initialize(a, c);
    n_messages = 0;
    CHECK(a->get_real(c, &bad, 1, &v) == fmi2Error && n_messages == 1, 52,
          "an error is reported by default");
    CHECK(a->set_debug_logging(c, fmi2False, 0, NULL) == fmi2OK, 53, "logging off");
    n_messages = 0;
    CHECK(a->get_real(c, &bad, 1, &v) == fmi2Error && n_messages == 0, 54,
          "logging off stops the messages");
    CHECK(a->set_debug_logging(c, fmi2True, 0, NULL) == fmi2OK, 55, "logging on");
    CHECK(a->get_real(c, &bad, 1, &v) == fmi2Error && n_messages == 1, 56,
          "logging on brings them back");
    CHECK(a->set_debug_logging(c, fmi2False, 1, errors) == fmi2OK, 57,
          "logStatusError off");
    n_messages = 0;
    CHECK(a->get_real(c, &bad, 1, &v) == fmi2Error && n_messages == 0, 58,
          "logStatusError off stops the error messages");
    CHECK(a->set_debug_logging(c, fmi2True, 1, errors) == fmi2OK, 59, "logStatusError on");
    CHECK(a->cancel_step(c) == fmi2Error && n_messages == 1, 60,
          "fmi2CancelStep says why it fails");
    CHECK(a->serialize(c, NULL, NULL, 0) == fmi2Error && n_messages == 2, 61,
          "serializing a NULL state says why it fails");
    CHECK(a->deserialize(c, NULL, 0, NULL) == fmi2Error && n_messages == 3, 62,
          "deserializing into NULL says why it fails");
    printf("logging follows fmi2SetDebugLogging\n");
    a->free_instance(c);
    return 0;
}

static int mode_two(const char *lib_a, const char *guid_a, fmi2ValueReference vr_a,
                    const char *lib_b, const char *guid_b, fmi2ValueReference vr_b) {
    Api a, b;
    fmi2Component ca, cb, alone;
    fmi2Real xa, xb, x_alone;
    int k;
    load(&a, lib_a, RTLD_GLOBAL);
    load(&b, lib_b, RTLD_GLOBAL);
    ca = start(&a, guid_a);
    cb = start(&b, guid_b);
    initialize(&a, ca);
    initialize(&b, cb);
    for (k = 0; k < 10; k++) {
        CHECK(a.do_step(ca, k, 1.0, fmi2True) == fmi2OK, 70, "step the first FMU");
        CHECK(b.do_step(cb, k, 1.0, fmi2True) == fmi2OK, 71, "step the second FMU");
    }
    CHECK(a.get_real(ca, &vr_a, 1, &xa) == fmi2OK, 72, "read the first");
    CHECK(b.get_real(cb, &vr_b, 1, &xb) == fmi2OK, 73, "read the second");
    alone = start(&b, guid_b);  /* the second FMU stepped on its own */
    initialize(&b, alone);
    for (k = 0; k < 10; k++)
        CHECK(b.do_step(alone, k, 1.0, fmi2True) == fmi2OK, 74, "step it alone");
    CHECK(b.get_real(alone, &vr_b, 1, &x_alone) == fmi2OK, 75, "read it");
    printf("first %.17g second %.17g alone %.17g\n", xa, xb, x_alone);
    CHECK(xb == x_alone, 76, "interleaved with the other FMU, it steps as alone");
    a.free_instance(ca);
    b.free_instance(cb);
    b.free_instance(alone);
    return 0;
}

/* Every pointer argument is checked: NULL arrays with n > 0, NULL status
 * pointers, and instances that are not live are fmi2Error, never a crash. */
static int mode_null(Api *a, const char *guid) {
    fmi2Component c = start(a, guid), freed;
    fmi2ValueReference vr = 0;
    fmi2Real r = 0.0;
    fmi2Integer i = 0;
    fmi2Boolean b = fmi2False;
    fmi2String str = NULL;
    fmi2Status st;
    initialize(a, c);
    CHECK(a->do_step(c, 0.0, 1.0, fmi2True) == fmi2OK, 80, "a step");
    n_messages = 0;
    CHECK(a->get_real(c, NULL, 1, &r) == fmi2Error, 81, "fmi2GetReal, NULL value references");
    CHECK(a->get_real(c, &vr, 1, NULL) == fmi2Error, 81, "fmi2GetReal, NULL values");
    CHECK(a->set_real(c, NULL, 1, &r) == fmi2Error, 82, "fmi2SetReal, NULL value references");
    CHECK(a->set_real(c, &vr, 1, NULL) == fmi2Error, 82, "fmi2SetReal, NULL values");
    CHECK(a->get_integer(c, NULL, 1, &i) == fmi2Error, 83, "fmi2GetInteger, NULL");
    CHECK(a->set_integer(c, &vr, 1, NULL) == fmi2Error, 83, "fmi2SetInteger, NULL");
    CHECK(a->get_boolean(c, &vr, 1, NULL) == fmi2Error, 84, "fmi2GetBoolean, NULL");
    CHECK(a->set_boolean(c, NULL, 1, &b) == fmi2Error, 84, "fmi2SetBoolean, NULL");
    CHECK(a->get_string(c, NULL, 1, &str) == fmi2Error, 85, "fmi2GetString, NULL");
    CHECK(a->set_string(c, NULL, 1, &str) == fmi2Error, 85, "fmi2SetString, NULL");
    CHECK(n_messages == 10, 86, "each NULL array is named in the log");
    CHECK(a->get_real(c, NULL, 0, NULL) == fmi2OK, 87, "n = 0 needs no arrays");
    CHECK(a->get_status(c, fmi2DoStepStatus, NULL) == fmi2Error, 88, "fmi2GetStatus, NULL");
    CHECK(a->get_real_status(c, fmi2LastSuccessfulTime, NULL) == fmi2Error, 88,
          "fmi2GetRealStatus, NULL");
    CHECK(a->get_integer_status(c, fmi2DoStepStatus, NULL) == fmi2Error, 88,
          "fmi2GetIntegerStatus, NULL");
    CHECK(a->get_boolean_status(c, fmi2Terminated, NULL) == fmi2Error, 88,
          "fmi2GetBooleanStatus, NULL");
    CHECK(a->get_string_status(c, fmi2PendingStatus, NULL) == fmi2Error, 88,
          "fmi2GetStringStatus, NULL");
    CHECK(a->get_status(c, fmi2DoStepStatus, &st) == fmi2OK && st == fmi2OK, 89,
          "the instance still answers");
    CHECK(a->do_step(NULL, 1.0, 1.0, fmi2True) == fmi2Error, 90, "a NULL instance");
    freed = start(a, guid);
    a->free_instance(freed);
    a->free_instance(freed);  /* twice: must not free anything again */
    CHECK(a->do_step(freed, 0.0, 1.0, fmi2True) == fmi2Error, 91, "a freed instance");
    CHECK(a->get_real(freed, &vr, 1, &r) == fmi2Error, 91, "a freed instance's values");
    CHECK(a->do_step(c, 1.0, 1.0, fmi2True) == fmi2OK, 92, "the live one steps on");
    printf("NULL pointers and freed instances refused\n");
    a->free_instance(c);
    return 0;
}

/* A step far below the solver's smallest step is still a step; a communication
 * point that is not a number is refused without harm. */
static int mode_tiny(Api *a, const char *guid, fmi2ValueReference vr) {
    fmi2Component c = start(a, guid);
    fmi2Real t = 0.0, x0, x1, last;
    initialize(a, c);
    CHECK(a->do_step(c, t, 1.0, fmi2True) == fmi2OK, 100, "a step");
    t = 1.0;
    CHECK(a->get_real(c, &vr, 1, &x0) == fmi2OK, 101, "read");
    CHECK(a->do_step(c, t, 1e-13, fmi2True) == fmi2OK, 102, "a step of 1e-13 s");
    t += 1e-13;
    CHECK(a->do_step(c, t, 1e-15, fmi2True) == fmi2OK, 103, "a step of 1e-15 s");
    t += 1e-15;
    CHECK(a->get_real(c, &vr, 1, &x1) == fmi2OK, 104, "read");
    CHECK(absval(x1 - x0) <= 1e-12 * larger(1.0, absval(x0)), 105, "a tiny step changes little");
    n_messages = 0;
    CHECK(a->do_step(c, NAN, 1.0, fmi2True) == fmi2Error && n_messages == 1, 106,
          "a NaN communication point is refused, saying why");
    CHECK(a->do_step(c, t, 1.0, fmi2True) == fmi2OK, 107, "and the instance steps on");
    CHECK(a->get_real_status(c, fmi2LastSuccessfulTime, &last) == fmi2OK &&
          absval(last - (t + 1.0)) < 1e-12, 108, "to the time it was asked");
    printf("tiny steps taken, x %.17g -> %.17g; NaN refused\n", x0, x1);
    a->free_instance(c);
    return 0;
}

/* FMU states are checked before they are read: another FMU's state, a freed
 * one, and bytes of another FMU are refused. */
static int mode_foreign(Api *a, Api *b, const char *guid_a, const char *guid_b) {
    fmi2Component ca = start(a, guid_a), cb = start(b, guid_b);
    fmi2FMUstate sa = NULL, sb = NULL, gone = NULL;
    size_t size_b = 0;
    fmi2Byte *bytes_b;
    initialize(a, ca);
    initialize(b, cb);
    CHECK(a->get_state(ca, &sa) == fmi2OK && b->get_state(cb, &sb) == fmi2OK, 110, "states");
    n_messages = 0;
    CHECK(a->set_state(ca, sb) == fmi2Error && n_messages == 1, 111,
          "another FMU's state is refused, saying why");
    CHECK(a->free_state(ca, &sb) == fmi2Error && sb != NULL, 112,
          "and not freed by this one");
    CHECK(a->get_state(ca, &gone) == fmi2OK && a->free_state(ca, &gone) == fmi2OK, 113,
          "a state saved and freed");
    CHECK(b->state_size(cb, sb, &size_b) == fmi2OK, 114, "B's serialized size");
    bytes_b = (fmi2Byte *)calloc(1, size_b);
    CHECK(b->serialize(cb, sb, bytes_b, size_b) == fmi2OK, 115, "B serialized");
    {
        fmi2FMUstate t = NULL;
        fmi2Status st = a->deserialize(ca, bytes_b, size_b, &t);
        CHECK(st == fmi2Error && t == NULL, 116, "A refuses B's bytes");
    }
    CHECK(a->set_state(ca, sa) == fmi2OK, 117, "its own state is taken");
    CHECK(a->do_step(ca, 0.0, 1.0, fmi2True) == fmi2OK, 118, "and it steps on");
    printf("foreign and freed states refused\n");
    a->free_state(ca, &sa);
    b->free_state(cb, &sb);
    free(bytes_b);
    a->free_instance(ca);
    b->free_instance(cb);
    return 0;
}

typedef struct { Api *a; const char *guid; int result; } Job;

static void *run_job(void *arg) {
    Job *j = (Job *)arg;
    Api *a = j->a;
    fmi2Component c = start(a, j->guid), d;
    fmi2FMUstate s = NULL, t = NULL;
    fmi2Byte *bytes;
    size_t size = 0;
    int k;
    j->result = 120;
    if (a->setup(c, fmi2False, 0.0, 0.0, fmi2False, 0.0) != fmi2OK) return NULL;
    if (a->enter_init(c) != fmi2OK || a->exit_init(c) != fmi2OK) return NULL;
    j->result = 121;
    for (k = 0; k < 3; k++)
        if (a->do_step(c, k, 1.0, fmi2True) != fmi2OK) return NULL;
    j->result = 122;
    if (a->get_state(c, &s) != fmi2OK || a->state_size(c, s, &size) != fmi2OK) return NULL;
    bytes = (fmi2Byte *)malloc(size);
    j->result = 123;
    if (a->serialize(c, s, bytes, size) != fmi2OK) return NULL;
    d = start(a, j->guid);
    if (a->deserialize(d, bytes, size, &t) != fmi2OK || a->set_state(d, t) != fmi2OK)
        return NULL;
    j->result = 124;
    if (a->do_step(d, 3.0, 1.0, fmi2True) != fmi2OK) return NULL;
    a->free_state(c, &s);
    a->free_state(d, &t);
    free(bytes);
    a->free_instance(c);
    a->free_instance(d);
    j->result = 0;
    return NULL;
}

/* Hosts run FMUs on worker threads with small stacks. */
static int mode_stack(Api *a, const char *guid, long kib) {
    pthread_t th;
    pthread_attr_t attr;
    Job j;
    j.a = a; j.guid = guid; j.result = -1;
    pthread_attr_init(&attr);
    CHECK(pthread_attr_setstacksize(&attr, (size_t)kib * 1024) == 0, 125, "stack size");
    CHECK(pthread_create(&th, &attr, run_job, &j) == 0, 126, "thread");
    pthread_join(th, NULL);
    pthread_attr_destroy(&attr);
    if (j.result) fprintf(stderr, "check failed on the thread at %d\n", j.result);
    CHECK(j.result == 0, j.result, "a run with states on a small stack");
    printf("ran on a %ld KiB stack\n", kib);
    return 0;
}

int main(int argc, char **argv) {
    Api a;
    Api b;
    if (argc >= 4 && strcmp(argv[1], "two") != 0) load(&a, argv[2], RTLD_LOCAL);
    if (argc == 4 && strcmp(argv[1], "null") == 0) return mode_null(&a, argv[3]);
    if (argc == 5 && strcmp(argv[1], "tiny") == 0)
        return mode_tiny(&a, argv[3], (fmi2ValueReference)atol(argv[4]));
    if (argc == 6 && strcmp(argv[1], "foreign") == 0) {
        load(&b, argv[4], RTLD_LOCAL);
        return mode_foreign(&a, &b, argv[3], argv[5]);
    }
    if (argc == 5 && strcmp(argv[1], "stack") == 0) return mode_stack(&a, argv[3], atol(argv[4]));
    if (argc == 6 && strcmp(argv[1], "init") == 0)
        return mode_init(&a, argv[3], (fmi2ValueReference)atol(argv[4]), atof(argv[5]));
    if (argc == 4 && strcmp(argv[1], "stop") == 0) return mode_stop(&a, argv[3]);
    if (argc == 5 && strcmp(argv[1], "state") == 0)
        return mode_state(&a, argv[3], (fmi2ValueReference)atol(argv[4]));
    if (argc == 4 && strcmp(argv[1], "logging") == 0) return mode_logging(&a, argv[3]);
    if (argc == 8 && strcmp(argv[1], "two") == 0)
        return mode_two(argv[2], argv[3], (fmi2ValueReference)atol(argv[4]), argv[5], argv[6],
                        (fmi2ValueReference)atol(argv[7]));
    fprintf(stderr, "usage: see the comment at the top of fmi_host.c\n");
    return 2;
}
