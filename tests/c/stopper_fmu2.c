/* Stopper: a small FMI 2.0 co-simulation FMU in C, written for the tests (not by pythonfmu).
 *
 * Variables (value references):
 *   0 y        output   y = time at the end of the last step
 *   1 u        input    any Real
 *   2 echo     output   echo = 2 u + 1 (direct feedthrough, also in Initialization Mode)
 *   3 stop_at  parameter  (tunable) at the first step ending at or after stop_at the FMU asks
 *                         to stop: doStep returns fmi2Discard and fmi2Terminated reads true
 *
 * Every doStep logs a warning with printf-style arguments (the host must format them).
 */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi2Functions.h"

typedef struct {
    fmi2CallbackFunctions cb;
    char name[128];
    double time, y, u, echo, stop_at;
    int terminated;
    int initializing;
} Instance;

static void update(Instance *s) { s->echo = 2.0 * s->u + 1.0; }

FMI2_Export const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
FMI2_Export const char *fmi2GetVersion(void) { return fmi2Version; }

FMI2_Export fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean on, size_t n,
                                           const fmi2String cats[]) { return fmi2OK; }

FMI2_Export fmi2Component fmi2Instantiate(fmi2String name, fmi2Type type, fmi2String guid,
                                          fmi2String resources,
                                          const fmi2CallbackFunctions *cb, fmi2Boolean visible,
                                          fmi2Boolean loggingOn) {
    Instance *s;
    if (type != fmi2CoSimulation || strcmp(guid, "{5709a7f1-0c8d-4bd8-a3f0-7d3e6d2c3b01}"))
        return NULL;
    s = calloc(1, sizeof(Instance));
    if (!s) return NULL;
    s->cb = *cb;
    strncpy(s->name, name ? name : "", sizeof(s->name) - 1);
    s->stop_at = 1e300;
    return s;
}

FMI2_Export void fmi2FreeInstance(fmi2Component c) { free(c); }

FMI2_Export fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean tolDefined,
                                           fmi2Real tol, fmi2Real start,
                                           fmi2Boolean stopDefined, fmi2Real stop) {
    ((Instance *)c)->time = start;
    ((Instance *)c)->y = start;
    return fmi2OK;
}

FMI2_Export fmi2Status fmi2EnterInitializationMode(fmi2Component c) {
    ((Instance *)c)->initializing = 1;
    return fmi2OK;
}

FMI2_Export fmi2Status fmi2ExitInitializationMode(fmi2Component c) {
    ((Instance *)c)->initializing = 0;
    update(c);
    return fmi2OK;
}

FMI2_Export fmi2Status fmi2Terminate(fmi2Component c) { return fmi2OK; }

FMI2_Export fmi2Status fmi2Reset(fmi2Component c) {
    Instance *s = c;
    s->time = s->y = s->u = s->echo = 0.0;
    s->stop_at = 1e300;
    s->terminated = 0;
    return fmi2OK;
}

static double *slot(Instance *s, fmi2ValueReference vr) {
    switch (vr) {
    case 0: return &s->y;
    case 1: return &s->u;
    case 2: return &s->echo;
    case 3: return &s->stop_at;
    default: return NULL;
    }
}

FMI2_Export fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                                   fmi2Real value[]) {
    size_t i;
    for (i = 0; i < n; i++) {
        double *p = slot(c, vr[i]);
        if (!p) return fmi2Error;
        value[i] = *p;
    }
    return fmi2OK;
}

FMI2_Export fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                                   const fmi2Real value[]) {
    size_t i;
    for (i = 0; i < n; i++) {
        double *p = slot(c, vr[i]);
        if (!p || vr[i] == 0 || vr[i] == 2) return fmi2Error;
        *p = value[i];
    }
    update(c);  /* the feedthrough output follows its input at once */
    return fmi2OK;
}

FMI2_Export fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                                      fmi2Integer value[]) { return n ? fmi2Error : fmi2OK; }
FMI2_Export fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                                      fmi2Boolean value[]) { return n ? fmi2Error : fmi2OK; }
FMI2_Export fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                                     fmi2String value[]) { return n ? fmi2Error : fmi2OK; }
FMI2_Export fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                                      const fmi2Integer value[]) { return n ? fmi2Error : fmi2OK; }
FMI2_Export fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                                      const fmi2Boolean value[]) { return n ? fmi2Error : fmi2OK; }
FMI2_Export fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                                     const fmi2String value[]) { return n ? fmi2Error : fmi2OK; }

FMI2_Export fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *st) { return fmi2Error; }
FMI2_Export fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate st) { return fmi2Error; }
FMI2_Export fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *st) { return fmi2Error; }
FMI2_Export fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate st, size_t *n) {
    return fmi2Error;
}
FMI2_Export fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate st, fmi2Byte b[],
                                             size_t n) { return fmi2Error; }
FMI2_Export fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte b[], size_t n,
                                               fmi2FMUstate *st) { return fmi2Error; }
FMI2_Export fmi2Status fmi2GetDirectionalDerivative(fmi2Component c,
                                                    const fmi2ValueReference a[], size_t na,
                                                    const fmi2ValueReference b[], size_t nb,
                                                    const fmi2Real dv[], fmi2Real d[]) {
    return fmi2Error;
}

FMI2_Export fmi2Status fmi2SetRealInputDerivatives(fmi2Component c,
                                                   const fmi2ValueReference vr[], size_t n,
                                                   const fmi2Integer order[],
                                                   const fmi2Real value[]) { return fmi2Error; }
FMI2_Export fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c,
                                                    const fmi2ValueReference vr[], size_t n,
                                                    const fmi2Integer order[],
                                                    fmi2Real value[]) { return fmi2Error; }

FMI2_Export fmi2Status fmi2DoStep(fmi2Component c, fmi2Real t, fmi2Real h,
                                  fmi2Boolean noSetPrior) {
    Instance *s = c;
    if (s->terminated) return fmi2Error;
    s->time = t + h;
    s->y = s->time;
    update(s);
    s->cb.logger(s->cb.componentEnvironment, s->name, fmi2Warning, "logStatusWarning",
                 "%s stepped to t=%g", s->name, s->time);
    if (s->time >= s->stop_at - 1e-9) {
        s->terminated = 1;
        s->cb.logger(s->cb.componentEnvironment, s->name, fmi2Discard, "logStatusDiscard",
                     "%s asks to stop at t=%g", s->name, s->time);
        return fmi2Discard;
    }
    return fmi2OK;
}

FMI2_Export fmi2Status fmi2CancelStep(fmi2Component c) { return fmi2Error; }

FMI2_Export fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind k,
                                     fmi2Status *value) { return fmi2Discard; }
FMI2_Export fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind k,
                                         fmi2Real *value) {
    if (k != fmi2LastSuccessfulTime) return fmi2Discard;
    *value = ((Instance *)c)->time;
    return fmi2OK;
}
FMI2_Export fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind k,
                                            fmi2Integer *value) { return fmi2Discard; }
FMI2_Export fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind k,
                                            fmi2Boolean *value) {
    if (k != fmi2Terminated) return fmi2Discard;
    *value = ((Instance *)c)->terminated ? fmi2True : fmi2False;
    return fmi2OK;
}
FMI2_Export fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind k,
                                           fmi2String *value) { return fmi2Discard; }
