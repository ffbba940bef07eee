/* Stopper3: a small FMI 3.0 co-simulation FMU in C, written for the tests (not by pythonfmu3).
 *
 * Variables (value references): 0 time (independent), 1 y = time at the end of the last step
 * (output), 2 u (input), 3 echo = 2 u + 1 (output, direct feedthrough), 4 stop_at (tunable
 * parameter): the first step ending at or after stop_at sets terminateSimulation.
 * Every doStep logs a warning. Only the functions a co-simulation host calls are here; the
 * others are absent, as a host that needs them would find at once.
 */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi3Functions.h"

typedef struct {
    fmi3InstanceEnvironment env;
    fmi3LogMessageCallback log;
    double time, y, u, echo, stop_at;
} Instance;

static void update(Instance *s) { s->echo = 2.0 * s->u + 1.0; }

static double *slot(Instance *s, fmi3ValueReference vr) {
    switch (vr) {
    case 0: return &s->time;
    case 1: return &s->y;
    case 2: return &s->u;
    case 3: return &s->echo;
    case 4: return &s->stop_at;
    default: return NULL;
    }
}

FMI3_Export const char *fmi3GetVersion(void) { return fmi3Version; }

FMI3_Export fmi3Status fmi3SetDebugLogging(fmi3Instance c, fmi3Boolean on, size_t n,
                                           const fmi3String cats[]) { return fmi3OK; }

FMI3_Export fmi3Instance fmi3InstantiateCoSimulation(
    fmi3String name, fmi3String token, fmi3String resources, fmi3Boolean visible,
    fmi3Boolean loggingOn, fmi3Boolean eventModeUsed, fmi3Boolean earlyReturnAllowed,
    const fmi3ValueReference required[], size_t nRequired, fmi3InstanceEnvironment env,
    fmi3LogMessageCallback log, fmi3IntermediateUpdateCallback intermediate) {
    Instance *s;
    if (strcmp(token, "{b8a3e4d2-5c61-4f0e-9a7d-3e2f1c0b9a83}")) return NULL;
    s = calloc(1, sizeof(Instance));
    if (!s) return NULL;
    s->env = env;
    s->log = log;
    s->stop_at = 1e300;
    update(s);
    return s;
}

FMI3_Export void fmi3FreeInstance(fmi3Instance c) { free(c); }

FMI3_Export fmi3Status fmi3EnterInitializationMode(fmi3Instance c, fmi3Boolean tolDefined,
                                                   fmi3Float64 tol, fmi3Float64 start,
                                                   fmi3Boolean stopDefined, fmi3Float64 stop) {
    Instance *s = c;
    s->time = s->y = start;
    return fmi3OK;
}

FMI3_Export fmi3Status fmi3ExitInitializationMode(fmi3Instance c) {
    update(c);
    return fmi3OK;
}

FMI3_Export fmi3Status fmi3EnterStepMode(fmi3Instance c) { return fmi3OK; }
FMI3_Export fmi3Status fmi3Terminate(fmi3Instance c) { return fmi3OK; }

FMI3_Export fmi3Status fmi3Reset(fmi3Instance c) {
    Instance *s = c;
    s->time = s->y = s->u = 0.0;
    s->stop_at = 1e300;
    update(s);
    return fmi3OK;
}

FMI3_Export fmi3Status fmi3GetFloat64(fmi3Instance c, const fmi3ValueReference vr[], size_t n,
                                      fmi3Float64 values[], size_t nValues) {
    size_t i;
    for (i = 0; i < n; i++) {
        double *p = slot(c, vr[i]);
        if (!p) return fmi3Error;
        values[i] = *p;
    }
    return fmi3OK;
}

FMI3_Export fmi3Status fmi3SetFloat64(fmi3Instance c, const fmi3ValueReference vr[], size_t n,
                                      const fmi3Float64 values[], size_t nValues) {
    size_t i;
    for (i = 0; i < n; i++) {
        double *p = slot(c, vr[i]);
        if (!p || vr[i] == 0 || vr[i] == 1 || vr[i] == 3) return fmi3Error;
        *p = values[i];
    }
    update(c);
    return fmi3OK;
}

FMI3_Export fmi3Status fmi3DoStep(fmi3Instance c, fmi3Float64 t, fmi3Float64 h,
                                  fmi3Boolean noSetPrior, fmi3Boolean *eventNeeded,
                                  fmi3Boolean *terminate, fmi3Boolean *earlyReturn,
                                  fmi3Float64 *lastTime) {
    Instance *s = c;
    char text[128];
    s->time = t + h;
    s->y = s->time;
    update(s);
    snprintf(text, sizeof text, "stepped to t=%g", s->time);
    if (s->log) s->log(s->env, fmi3Warning, "logStatusWarning", text);
    *eventNeeded = fmi3False;
    *earlyReturn = fmi3False;
    *lastTime = s->time;
    *terminate = s->time >= s->stop_at - 1e-9 ? fmi3True : fmi3False;
    return fmi3OK;
}
