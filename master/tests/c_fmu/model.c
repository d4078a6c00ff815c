/* A small FMI 2.0 Co-Simulation FMU for the master's tests, written from scratch.
 *
 * The FMI 2.0 types and prototypes are declared here directly (this file
 * includes no FMI header). The model identifier is set when compiling with
 * -DMODEL_IDENTIFIER=name only as a label; the exported names are the plain
 * fmi2* names.
 *
 * Real variables (value references):
 *   0 u          input      continuous, start 0
 *   1 y          output     y = k * u + b, u held over the step
 *   2 x          output     x' = u, exact for the held input: x += u * h
 *   3 k          parameter  start 1
 *   4 b          parameter  start 0
 *   5 x0         parameter  start 0: initial value of x
 *   6 discard_at parameter  start -1: doStep returns fmi2Discard once t >= discard_at >= 0
 *   7 error_at   parameter  start -1: doStep returns fmi2Error once t >= error_at >= 0
 *   8 nan_at     parameter  start -1: y becomes NaN once t >= nan_at >= 0
 *   9 time_out   output     the end time of the last step (t + h)
 *  10 fatal_at   parameter  start -1: doStep returns fmi2Fatal once t >= fatal_at >= 0; after
 *                          that every call on the instance is appended (its name, one per
 *                          line) to the file named by the environment variable
 *                          CFMU_CALLS_AFTER_FATAL, so a test can check that none is made
 *  11 busy_us    parameter  start 0: every doStep spins for this many microseconds of the
 *                          calling thread's CPU time (a stand-in for an expensive plant, e.g.
 *                          a commercial export, in the master's benchmark)
 *  12 discard_after parameter start -1: like the Reference-FMUs' Stair, the step that reaches
 *                          t + h >= discard_after >= 0 is computed, then the FMU terminates and
 *                          returns fmi2Discard (fmi2LastSuccessfulTime = t + h)
 *  13 init_fail  parameter  start 0: fmi2ExitInitializationMode returns fmi2Error when > 0
 * Calls the FMI 2.0 state machine forbids (fmi2Terminate before initialisation ended) are
 * appended to the file named by CFMU_BAD_CALLS, so a test can check that none is made.
 * Integer: 0 steps (output, number of doStep calls), 1 n_in (input), 2 n_out = 2 * n_in (output)
 * Boolean: 0 flag (input), 1 flag_out = flag (output)
 */
#define _POSIX_C_SOURCE 199309L
#include <math.h>
#include <stdlib.h>
#include <string.h>
#include <stddef.h>
#include <stdio.h>
#include <time.h>

typedef void *fmi2Component;
typedef void *fmi2ComponentEnvironment;
typedef void *fmi2FMUstate;
typedef unsigned int fmi2ValueReference;
typedef double fmi2Real;
typedef int fmi2Integer;
typedef int fmi2Boolean;
typedef char fmi2Char;
typedef const fmi2Char *fmi2String;
typedef char fmi2Byte;

typedef enum { fmi2OK, fmi2Warning, fmi2Discard, fmi2Error, fmi2Fatal, fmi2Pending } fmi2Status;
typedef enum { fmi2ModelExchange, fmi2CoSimulation } fmi2Type;
typedef enum { fmi2DoStepStatus, fmi2PendingStatus, fmi2LastSuccessfulTime, fmi2Terminated } fmi2StatusKind;

typedef void (*fmi2CallbackLogger)(fmi2ComponentEnvironment, fmi2String, fmi2Status, fmi2String, fmi2String, ...);
typedef void *(*fmi2CallbackAllocateMemory)(size_t, size_t);
typedef void (*fmi2CallbackFreeMemory)(void *);
typedef void (*fmi2StepFinished)(fmi2ComponentEnvironment, fmi2Status);

typedef struct {
    fmi2CallbackLogger logger;
    fmi2CallbackAllocateMemory allocateMemory;
    fmi2CallbackFreeMemory freeMemory;
    fmi2StepFinished stepFinished;
    fmi2ComponentEnvironment componentEnvironment;
} fmi2CallbackFunctions;

#define EXPORT __attribute__((visibility("default")))

#define NR 14
#define NI 3
#define NB 2

enum { U, Y, X, K, B, X0, DISCARD_AT, ERROR_AT, NAN_AT, TIME_OUT, FATAL_AT, BUSY_US, DISCARD_AFTER, INIT_FAIL };
enum { STEPS, N_IN, N_OUT };
enum { FLAG, FLAG_OUT };
enum { S_INSTANTIATED, S_INIT, S_STEP, S_TERMINATED, S_ERROR };

typedef struct {
    double r[NR];
    int i[NI];
    int b[NB];
    double time;
    int state;
    int terminated;
    int fatal;
    fmi2CallbackFunctions cb; /* copied: the environment may free its struct */
    char name[128];
} Model;

static void say(Model *m, fmi2Status s, const char *category, const char *fmt, double v) {
    if (m->cb.logger) {
        m->cb.logger(m->cb.componentEnvironment, m->name, s, category, fmt, v);
    }
}

/* Records a call made on an instance after it returned fmi2Fatal (see fatal_at). */
static void after_fatal(fmi2Component c, const char *fn) {
    const char *path;
    FILE *f;
    if (c == NULL || !((Model *)c)->fatal) return;
    path = getenv("CFMU_CALLS_AFTER_FATAL");
    if (path == NULL) return;
    f = fopen(path, "a");
    if (f == NULL) return;
    fprintf(f, "%s\n", fn);
    fclose(f);
}

/* Spins until this thread has used `us` microseconds of CPU time (a fixed amount of work,
 * whatever else the machine runs). */
static void busy_wait(double us) {
    struct timespec t0, t;
    double elapsed;
    if (!(us > 0)) return;
    clock_gettime(CLOCK_THREAD_CPUTIME_ID, &t0);
    do {
        clock_gettime(CLOCK_THREAD_CPUTIME_ID, &t);
        elapsed = (double)(t.tv_sec - t0.tv_sec) * 1e6 + (double)(t.tv_nsec - t0.tv_nsec) * 1e-3;
    } while (elapsed < us);
}

static void outputs(Model *m) {
    m->r[Y] = m->r[K] * m->r[U] + m->r[B];
    if (m->r[NAN_AT] >= 0 && m->time >= m->r[NAN_AT] - 1e-12) {
        m->r[Y] = NAN;
    }
    m->i[N_OUT] = 2 * m->i[N_IN];
    m->b[FLAG_OUT] = m->b[FLAG];
}

EXPORT const char *fmi2GetTypesPlatform(void) { return "default"; }
EXPORT const char *fmi2GetVersion(void) { return "2.0"; }

EXPORT fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean on, size_t n, const fmi2String cats[]) {
    (void)c; (void)on; (void)n; (void)cats;
    return fmi2OK;
}

EXPORT fmi2Component fmi2Instantiate(fmi2String name, fmi2Type type, fmi2String guid,
                                     fmi2String resources, const fmi2CallbackFunctions *cb,
                                     fmi2Boolean visible, fmi2Boolean logging) {
    Model *m;
    (void)resources; (void)visible; (void)logging;
    if (type != fmi2CoSimulation || cb == NULL || guid == NULL) return NULL;
    m = (Model *)calloc(1, sizeof(Model));
    if (!m) return NULL;
    m->cb = *cb;
    strncpy(m->name, name ? name : "?", sizeof m->name - 1);
    if (strcmp(guid, "{yawguard-test-c-fmu}") != 0) {
        say(m, fmi2Error, "logStatusError", "wrong GUID (code %g)", 1.0);
        free(m);
        return NULL;
    }
    m->r[K] = 1.0;
    m->r[DISCARD_AT] = -1.0;
    m->r[ERROR_AT] = -1.0;
    m->r[NAN_AT] = -1.0;
    m->r[FATAL_AT] = -1.0;
    m->r[DISCARD_AFTER] = -1.0;
    m->state = S_INSTANTIATED;
    return m;
}

EXPORT void fmi2FreeInstance(fmi2Component c) { after_fatal(c, "fmi2FreeInstance"); free(c); }

EXPORT fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean tolDef, fmi2Real tol,
                                      fmi2Real start, fmi2Boolean stopDef, fmi2Real stop) {
    Model *m = (Model *)c;
    (void)tolDef; (void)tol; (void)stopDef; (void)stop;
    m->time = start;
    return fmi2OK;
}

EXPORT fmi2Status fmi2EnterInitializationMode(fmi2Component c) {
    Model *m = (Model *)c;
    m->state = S_INIT;
    m->r[X] = m->r[X0];
    outputs(m);
    return fmi2OK;
}

EXPORT fmi2Status fmi2ExitInitializationMode(fmi2Component c) {
    Model *m = (Model *)c;
    if (m->r[INIT_FAIL] > 0) {
        say(m, fmi2Error, "logStatusError", "init_fail = %g: refusing to leave initialisation", m->r[INIT_FAIL]);
        m->state = S_ERROR;
        return fmi2Error;
    }
    m->r[X] = m->r[X0];
    m->r[TIME_OUT] = m->time;
    outputs(m);
    m->state = S_STEP;
    return fmi2OK;
}

EXPORT fmi2Status fmi2Terminate(fmi2Component c) {
    Model *m = (Model *)c;
    after_fatal(c, "fmi2Terminate");
    if (m->state == S_INSTANTIATED || m->state == S_INIT) {
        const char *path = getenv("CFMU_BAD_CALLS");
        FILE *f = path ? fopen(path, "a") : NULL;
        say(m, fmi2Error, "logStatusError", "fmi2Terminate is not allowed in state %g", (double)m->state);
        if (f) { fprintf(f, "%s: fmi2Terminate in state %d\n", m->name, m->state); fclose(f); }
        return fmi2Error;
    }
    m->state = S_TERMINATED;
    return fmi2OK;
}
EXPORT fmi2Status fmi2Reset(fmi2Component c) { (void)c; return fmi2Error; }

#define CHECK_VR(vr, n) if ((vr) >= (n)) { say(m, fmi2Error, "logStatusError", "unknown value reference %g", (double)(vr)); return fmi2Error; }

EXPORT fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Real v[]) {
    Model *m = (Model *)c; size_t k;
    after_fatal(c, "fmi2GetReal");
    for (k = 0; k < n; k++) { CHECK_VR(vr[k], NR); v[k] = m->r[vr[k]]; }
    return fmi2OK;
}
EXPORT fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Integer v[]) {
    Model *m = (Model *)c; size_t k;
    after_fatal(c, "fmi2GetInteger");
    for (k = 0; k < n; k++) { CHECK_VR(vr[k], NI); v[k] = m->i[vr[k]]; }
    return fmi2OK;
}
EXPORT fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Boolean v[]) {
    Model *m = (Model *)c; size_t k;
    after_fatal(c, "fmi2GetBoolean");
    for (k = 0; k < n; k++) { CHECK_VR(vr[k], NB); v[k] = m->b[vr[k]]; }
    return fmi2OK;
}
EXPORT fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2String v[]) {
    (void)c; (void)vr; (void)v;
    return n == 0 ? fmi2OK : fmi2Error;
}
EXPORT fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Real v[]) {
    Model *m = (Model *)c; size_t k;
    after_fatal(c, "fmi2SetReal");
    for (k = 0; k < n; k++) {
        CHECK_VR(vr[k], NR);
        if (vr[k] == Y || vr[k] == X || vr[k] == TIME_OUT) {
            say(m, fmi2Error, "logStatusError", "cannot set an output (vr %g)", (double)vr[k]);
            return fmi2Error;
        }
        m->r[vr[k]] = v[k];
    }
    if (m->state != S_INSTANTIATED) outputs(m);
    return fmi2OK;
}
EXPORT fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Integer v[]) {
    Model *m = (Model *)c; size_t k;
    for (k = 0; k < n; k++) { CHECK_VR(vr[k], NI); m->i[vr[k]] = v[k]; }
    if (m->state != S_INSTANTIATED) outputs(m);
    return fmi2OK;
}
EXPORT fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Boolean v[]) {
    Model *m = (Model *)c; size_t k;
    for (k = 0; k < n; k++) { CHECK_VR(vr[k], NB); m->b[vr[k]] = v[k]; }
    if (m->state != S_INSTANTIATED) outputs(m);
    return fmi2OK;
}
EXPORT fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2String v[]) {
    (void)c; (void)vr; (void)v;
    return n == 0 ? fmi2OK : fmi2Error;
}

EXPORT fmi2Status fmi2DoStep(fmi2Component c, fmi2Real t, fmi2Real h, fmi2Boolean noSetPrior) {
    Model *m = (Model *)c;
    after_fatal(c, "fmi2DoStep");
    (void)noSetPrior;
    if (m->state != S_STEP) {
        say(m, fmi2Error, "logStatusError", "fmi2DoStep called in the wrong state (%g)", (double)m->state);
        return fmi2Error;
    }
    if (m->r[FATAL_AT] >= 0 && t >= m->r[FATAL_AT] - 1e-12) {
        say(m, fmi2Fatal, "logStatusFatal", "fatal_at reached at t = %g", t);
        m->fatal = 1;
        return fmi2Fatal;
    }
    if (m->r[ERROR_AT] >= 0 && t >= m->r[ERROR_AT] - 1e-12) {
        say(m, fmi2Error, "logStatusError", "error_at reached at t = %g", t);
        m->state = S_ERROR;
        return fmi2Error;
    }
    if (m->r[DISCARD_AT] >= 0 && t >= m->r[DISCARD_AT] - 1e-12) {
        say(m, fmi2Warning, "logStatusDiscard", "discarding the step at t = %g", t);
        m->terminated = 1;
        return fmi2Discard;
    }
    busy_wait(m->r[BUSY_US]);
    m->r[X] += m->r[U] * h;
    m->time = t + h;
    m->r[TIME_OUT] = t + h;
    m->i[STEPS] += 1;
    outputs(m);
    if (m->r[DISCARD_AFTER] >= 0 && t + h >= m->r[DISCARD_AFTER] - 1e-12) {
        m->terminated = 1;
        return fmi2Discard;
    }
    return fmi2OK;
}

EXPORT fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *s) { (void)c; (void)s; return fmi2Error; }
EXPORT fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate s) { (void)c; (void)s; return fmi2Error; }
EXPORT fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *s) { (void)c; (void)s; return fmi2Error; }
EXPORT fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate s, size_t *n) { (void)c; (void)s; (void)n; return fmi2Error; }
EXPORT fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate s, fmi2Byte b[], size_t n) { (void)c; (void)s; (void)b; (void)n; return fmi2Error; }
EXPORT fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte b[], size_t n, fmi2FMUstate *s) { (void)c; (void)b; (void)n; (void)s; return fmi2Error; }
EXPORT fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference u[], size_t nu,
                                               const fmi2ValueReference k[], size_t nk,
                                               const fmi2Real dk[], fmi2Real du[]) {
    (void)c; (void)u; (void)nu; (void)k; (void)nk; (void)dk; (void)du; return fmi2Error;
}
EXPORT fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                                              const fmi2Integer o[], const fmi2Real v[]) {
    (void)c; (void)vr; (void)n; (void)o; (void)v; return fmi2Error;
}
EXPORT fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                                               const fmi2Integer o[], fmi2Real v[]) {
    (void)c; (void)vr; (void)n; (void)o; (void)v; return fmi2Error;
}
EXPORT fmi2Status fmi2CancelStep(fmi2Component c) { (void)c; return fmi2Error; }
EXPORT fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind s, fmi2Status *v) { (void)c; (void)s; (void)v; return fmi2Discard; }
EXPORT fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind s, fmi2Real *v) {
    Model *m = (Model *)c;
    if (s == fmi2LastSuccessfulTime) { *v = m->time; return fmi2OK; }
    return fmi2Discard;
}
EXPORT fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind s, fmi2Integer *v) { (void)c; (void)s; (void)v; return fmi2Discard; }
EXPORT fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind s, fmi2Boolean *v) {
    Model *m = (Model *)c;
    if (s == fmi2Terminated) { *v = m->terminated; return fmi2OK; }
    return fmi2Discard;
}
EXPORT fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind s, fmi2String *v) { (void)c; (void)s; (void)v; return fmi2Discard; }
