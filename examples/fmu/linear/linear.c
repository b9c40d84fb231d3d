/* An FMI 2.0 co-simulation FMU: the bench's `controller.kind = "linear"` law
 * (processes/stages/src/controller.rs), operation for operation, so that a run with this FMU in
 * the controller's place is bit-identical to the run of the Rust law (tests/fmu.rs):
 *
 *     fa_raw    = -(k1 x1 + k2 x2 + k3 x3 + k4 x4)   summed left to right (build with
 *                                                    -ffp-contract=off: no fused multiply-add)
 *     fa        = fa_raw clamped to [-fa_max, fa_max] (NaN stays NaN, -0.0 stays -0.0)
 *     saturated = |fa_raw| > fa_max
 *
 * Inputs x1..x4 (the estimated states), parameters k1..k4 and fa_max, outputs fa, fa_raw and
 * saturated; the value references are those of modelDescription.xml. fmi2DoStep computes the
 * outputs from the inputs set before it (direct feedthrough, no state).
 *
 * Built by tests/fmu.rs (and examples/fmu/build.sh) with the system C compiler against the
 * vendored FMI 2.0 headers (processes/fmu/fmi2/headers). Three test-only switches, off by
 * default:
 *   -DQCB_FAIL_AT=N -DQCB_FAIL_STATUS=fmi2Error|fmi2Discard   the Nth fmi2DoStep (from 0) logs a
 *                                                           message and returns that status;
 *   -DQCB_SLOW_US=N                                         every fmi2DoStep busy-waits N us;
 *   -DQCB_NAN_AT=N                                          the Nth fmi2DoStep outputs fa = NaN. */
#include <math.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>
#include "fmi2Functions.h"

enum { VR_X1 = 0, VR_X2, VR_X3, VR_X4, VR_K1, VR_K2, VR_K3, VR_K4, VR_FA_MAX, VR_FA, VR_FA_RAW,
       VR_SATURATED, N_REAL = VR_SATURATED };

typedef struct {
    double r[N_REAL];            /* the Real variables, by value reference */
    int saturated;
    unsigned long steps;         /* fmi2DoStep calls so far */
    const fmi2CallbackFunctions *cb;
    char name[64];
} Model;

#define GUID "{8c4e810f-3df3-4a00-8276-176fa3c9f1e0}"

static void law(Model *m) {
    const double *r = m->r;
    double fa_raw = -(r[VR_K1] * r[VR_X1] + r[VR_K2] * r[VR_X2] + r[VR_K3] * r[VR_X3]
                      + r[VR_K4] * r[VR_X4]);
    double fa = fa_raw;
    double lim = r[VR_FA_MAX];
    if (fa < -lim) fa = -lim;
    if (fa > lim) fa = lim;
    m->r[VR_FA] = fa;
    m->r[VR_FA_RAW] = fa_raw;
    m->saturated = fabs(fa_raw) > lim;
}

static void log_error(Model *m, fmi2Status st, const char *category, const char *msg) {
    if (m->cb != NULL && m->cb->logger != NULL)
        m->cb->logger(m->cb->componentEnvironment, m->name, st, category, "%s", msg);
}

const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
const char *fmi2GetVersion(void) { return fmi2Version; }

fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean on, size_t n, const fmi2String cat[]) {
    (void)c; (void)on; (void)n; (void)cat;
    return fmi2OK;
}

fmi2Component fmi2Instantiate(fmi2String name, fmi2Type type, fmi2String guid, fmi2String res,
                              const fmi2CallbackFunctions *cb, fmi2Boolean visible,
                              fmi2Boolean logging) {
    (void)res; (void)visible; (void)logging;
    if (type != fmi2CoSimulation || guid == NULL || strcmp(guid, GUID) != 0) {
        if (cb != NULL && cb->logger != NULL)
            cb->logger(cb->componentEnvironment, name, fmi2Error, "logStatusError",
                       "linear: wrong interface type %d or GUID %s", (int)type,
                       guid != NULL ? guid : "(null)");
        return NULL;
    }
    Model *m = calloc(1, sizeof(Model));
    if (m == NULL) return NULL;
    m->cb = cb;
    strncpy(m->name, name != NULL ? name : "linear", sizeof m->name - 1);
    m->r[VR_K4] = 2500.0;
    m->r[VR_FA_MAX] = 2100.0;
    return m;
}

void fmi2FreeInstance(fmi2Component c) { free(c); }

fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean tolDef, fmi2Real tol, fmi2Real t0,
                               fmi2Boolean stopDef, fmi2Real t1) {
    (void)c; (void)tolDef; (void)tol; (void)t0; (void)stopDef; (void)t1;
    return fmi2OK;
}
fmi2Status fmi2EnterInitializationMode(fmi2Component c) { (void)c; return fmi2OK; }
fmi2Status fmi2ExitInitializationMode(fmi2Component c) { law((Model *)c); return fmi2OK; }
fmi2Status fmi2Terminate(fmi2Component c) { (void)c; return fmi2OK; }
fmi2Status fmi2Reset(fmi2Component c) {
    Model *m = (Model *)c;
    memset(m->r, 0, sizeof m->r);
    m->r[VR_K4] = 2500.0;
    m->r[VR_FA_MAX] = 2100.0;
    m->saturated = 0;
    m->steps = 0;
    return fmi2OK;
}

fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Real v[]) {
    Model *m = (Model *)c;
    for (size_t i = 0; i < n; i++) {
        if (vr[i] >= N_REAL) { log_error(m, fmi2Error, "logStatusError", "bad Real vr"); return fmi2Error; }
        v[i] = m->r[vr[i]];
    }
    return fmi2OK;
}
fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Real v[]) {
    Model *m = (Model *)c;
    for (size_t i = 0; i < n; i++) {
        if (vr[i] > VR_FA_MAX) { log_error(m, fmi2Error, "logStatusError", "not an input or parameter"); return fmi2Error; }
        m->r[vr[i]] = v[i];
    }
    return fmi2OK;
}
fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Integer v[]) {
    Model *m = (Model *)c;
    for (size_t i = 0; i < n; i++) {
        if (vr[i] != VR_SATURATED) { log_error(m, fmi2Error, "logStatusError", "bad Integer vr"); return fmi2Error; }
        v[i] = m->saturated;
    }
    return fmi2OK;
}
fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Integer v[]) {
    (void)vr; (void)v;
    if (n == 0) return fmi2OK;
    log_error((Model *)c, fmi2Error, "logStatusError", "no Integer input");
    return fmi2Error;
}
fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Boolean v[]) {
    (void)vr; (void)v;
    if (n == 0) return fmi2OK;
    log_error((Model *)c, fmi2Error, "logStatusError", "no Boolean variable");
    return fmi2Error;
}
fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Boolean v[]) {
    return fmi2GetBoolean(c, vr, n, (fmi2Boolean *)v);
}
fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2String v[]) {
    (void)vr; (void)v;
    if (n == 0) return fmi2OK;
    log_error((Model *)c, fmi2Error, "logStatusError", "no String variable");
    return fmi2Error;
}
fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2String v[]) {
    return fmi2GetString(c, vr, n, (fmi2String *)v);
}

/* Not supported (canGetAndSetFMUstate and the rest are false in modelDescription.xml). */
#define UNSUPPORTED(c) do { log_error((Model *)(c), fmi2Error, "logStatusError", "not supported"); return fmi2Error; } while (0)
fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *s) { (void)s; UNSUPPORTED(c); }
fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate s) { (void)s; UNSUPPORTED(c); }
fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *s) { (void)s; UNSUPPORTED(c); }
fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate s, size_t *n) { (void)s; (void)n; UNSUPPORTED(c); }
fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate s, fmi2Byte b[], size_t n) { (void)s; (void)b; (void)n; UNSUPPORTED(c); }
fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte b[], size_t n, fmi2FMUstate *s) { (void)b; (void)n; (void)s; UNSUPPORTED(c); }
fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference u[], size_t nu,
                                        const fmi2ValueReference z[], size_t nz,
                                        const fmi2Real dv[], fmi2Real dz[]) {
    (void)u; (void)nu; (void)z; (void)nz; (void)dv; (void)dz; UNSUPPORTED(c);
}
fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                                       const fmi2Integer order[], const fmi2Real v[]) {
    (void)vr; (void)n; (void)order; (void)v; UNSUPPORTED(c);
}
fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                                        const fmi2Integer order[], fmi2Real v[]) {
    (void)vr; (void)n; (void)order; (void)v; UNSUPPORTED(c);
}
fmi2Status fmi2CancelStep(fmi2Component c) { UNSUPPORTED(c); }
fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind k, fmi2Status *v) { (void)k; (void)v; UNSUPPORTED(c); }
fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind k, fmi2Real *v) { (void)k; (void)v; UNSUPPORTED(c); }
fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind k, fmi2Integer *v) { (void)k; (void)v; UNSUPPORTED(c); }
fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind k, fmi2Boolean *v) { (void)k; (void)v; UNSUPPORTED(c); }
fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind k, fmi2String *v) { (void)k; (void)v; UNSUPPORTED(c); }

fmi2Status fmi2DoStep(fmi2Component c, fmi2Real t, fmi2Real h, fmi2Boolean noSetPrior) {
    Model *m = (Model *)c;
    (void)noSetPrior;
#ifdef QCB_SLOW_US
    {
        struct timespec a, b;
        clock_gettime(CLOCK_MONOTONIC, &a);
        do {
            clock_gettime(CLOCK_MONOTONIC, &b);
        } while ((b.tv_sec - a.tv_sec) * 1000000000L + (b.tv_nsec - a.tv_nsec) < QCB_SLOW_US * 1000L);
    }
#endif
#ifdef QCB_FAIL_AT
    if (m->steps == (unsigned long)(QCB_FAIL_AT)) {
        if (m->cb != NULL && m->cb->logger != NULL)
            m->cb->logger(m->cb->componentEnvironment, m->name, QCB_FAIL_STATUS, "logStatusError",
                          "linear: injected failure at step %lu (t = %g s, h = %g s)", m->steps, t, h);
        m->steps++;
        return QCB_FAIL_STATUS;
    }
#endif
    (void)t; (void)h;
    law(m);
#ifdef QCB_NAN_AT
    if (m->steps == (unsigned long)(QCB_NAN_AT)) m->r[VR_FA] = NAN;
#endif
    m->steps++;
    return fmi2OK;
}
