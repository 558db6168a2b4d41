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
 */
#include <dlfcn.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi2Functions.h"

static int n_messages = 0;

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

int main(int argc, char **argv) {
    Api a;
    if (argc >= 4 && strcmp(argv[1], "two") != 0) load(&a, argv[2], RTLD_LOCAL);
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
