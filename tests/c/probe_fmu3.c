/* Probe3: a small FMI 3.0 co-simulation FMU in C for the type tests of the master.
 *
 * Variables (value references):
 *   0 time     independent Float64
 *   1 e_param  Enumeration (Int64) tunable parameter, start 2^40 + 5
 *   2 e_out    Enumeration output = e_param
 *   3 e_in     Enumeration input
 *   4 e_echo   Enumeration output = e_in
 *   5 f        Float32 tunable parameter
 *   6 f_out    Float32 output = f
 *   7 label    String tunable parameter, start "ok"
 *   8 s        String output = label
 *   9 x        Float64 output = time
 * The state (get, set, serialize) is the instance's values, strings included.
 */
#include <stdint.h>
#include <stdlib.h>
#include <string.h>

#include "fmi3Functions.h"

#define TOKEN "{4e1f7c2a-93b5-4d7e-8a61-5c0b2f9d3e48}"

typedef struct {
    double time;
    int64_t e_param, e_in;
    float f;
    char label[64];
} Numbers;

#include "probe_state.h"

typedef struct {
    Numbers n;
} Instance;

FMI3_Export const char *fmi3GetVersion(void) { return fmi3Version; }

FMI3_Export fmi3Status fmi3SetDebugLogging(fmi3Instance c, fmi3Boolean on, size_t n,
                                           const fmi3String cats[]) { return fmi3OK; }

static void defaults(Numbers *n) {
    memset(n, 0, sizeof *n);
    n->e_param = ((int64_t)1 << 40) + 5;
    n->e_in = 1;
    n->f = 1.0f;
    strcpy(n->label, "ok");
}

FMI3_Export fmi3Instance fmi3InstantiateCoSimulation(
    fmi3String name, fmi3String token, fmi3String resources, fmi3Boolean visible,
    fmi3Boolean loggingOn, fmi3Boolean eventModeUsed, fmi3Boolean earlyReturnAllowed,
    const fmi3ValueReference required[], size_t nRequired, fmi3InstanceEnvironment env,
    fmi3LogMessageCallback log, fmi3IntermediateUpdateCallback intermediate) {
    Instance *s;
    if (strcmp(token, TOKEN)) return NULL;
    s = calloc(1, sizeof(Instance));
    if (!s) return NULL;
    defaults(&s->n);
    return s;
}

FMI3_Export void fmi3FreeInstance(fmi3Instance c) { free(c); }

FMI3_Export fmi3Status fmi3EnterInitializationMode(fmi3Instance c, fmi3Boolean tolDefined,
                                                   fmi3Float64 tol, fmi3Float64 start,
                                                   fmi3Boolean stopDefined, fmi3Float64 stop) {
    ((Instance *)c)->n.time = start;
    return fmi3OK;
}
FMI3_Export fmi3Status fmi3ExitInitializationMode(fmi3Instance c) { return fmi3OK; }
FMI3_Export fmi3Status fmi3EnterStepMode(fmi3Instance c) { return fmi3OK; }
FMI3_Export fmi3Status fmi3Terminate(fmi3Instance c) { return fmi3OK; }
FMI3_Export fmi3Status fmi3Reset(fmi3Instance c) {
    defaults(&((Instance *)c)->n);
    return fmi3OK;
}

FMI3_Export fmi3Status fmi3GetFloat64(fmi3Instance c, const fmi3ValueReference vr[], size_t n,
                                      fmi3Float64 values[], size_t nValues) {
    size_t i;
    for (i = 0; i < n; i++) {
        if (vr[i] != 0 && vr[i] != 9) return fmi3Error;
        values[i] = ((Instance *)c)->n.time;
    }
    return fmi3OK;
}

FMI3_Export fmi3Status fmi3GetInt64(fmi3Instance c, const fmi3ValueReference vr[], size_t n,
                                    fmi3Int64 values[], size_t nValues) {
    Numbers *s = &((Instance *)c)->n;
    size_t i;
    for (i = 0; i < n; i++) {
        if (vr[i] == 1 || vr[i] == 2) values[i] = s->e_param;
        else if (vr[i] == 3 || vr[i] == 4) values[i] = s->e_in;
        else return fmi3Error;
    }
    return fmi3OK;
}

FMI3_Export fmi3Status fmi3SetInt64(fmi3Instance c, const fmi3ValueReference vr[], size_t n,
                                    const fmi3Int64 values[], size_t nValues) {
    Numbers *s = &((Instance *)c)->n;
    size_t i;
    for (i = 0; i < n; i++) {
        if (vr[i] == 1) s->e_param = values[i];
        else if (vr[i] == 3) s->e_in = values[i];
        else return fmi3Error;
    }
    return fmi3OK;
}

FMI3_Export fmi3Status fmi3GetFloat32(fmi3Instance c, const fmi3ValueReference vr[], size_t n,
                                      fmi3Float32 values[], size_t nValues) {
    size_t i;
    for (i = 0; i < n; i++) {
        if (vr[i] != 5 && vr[i] != 6) return fmi3Error;
        values[i] = ((Instance *)c)->n.f;
    }
    return fmi3OK;
}

FMI3_Export fmi3Status fmi3SetFloat32(fmi3Instance c, const fmi3ValueReference vr[], size_t n,
                                      const fmi3Float32 values[], size_t nValues) {
    size_t i;
    for (i = 0; i < n; i++) {
        if (vr[i] != 5) return fmi3Error;
        ((Instance *)c)->n.f = values[i];
    }
    return fmi3OK;
}

FMI3_Export fmi3Status fmi3GetString(fmi3Instance c, const fmi3ValueReference vr[], size_t n,
                                     fmi3String values[], size_t nValues) {
    size_t i;
    for (i = 0; i < n; i++) {
        if (vr[i] != 7 && vr[i] != 8) return fmi3Error;
        values[i] = ((Instance *)c)->n.label;
    }
    return fmi3OK;
}

FMI3_Export fmi3Status fmi3SetString(fmi3Instance c, const fmi3ValueReference vr[], size_t n,
                                     const fmi3String values[], size_t nValues) {
    Numbers *s = &((Instance *)c)->n;
    size_t i;
    for (i = 0; i < n; i++) {
        if (vr[i] != 7 || strlen(values[i]) >= sizeof s->label) return fmi3Error;
        strcpy(s->label, values[i]);
    }
    return fmi3OK;
}

FMI3_Export fmi3Status fmi3DoStep(fmi3Instance c, fmi3Float64 t, fmi3Float64 h,
                                  fmi3Boolean noSetPrior, fmi3Boolean *eventNeeded,
                                  fmi3Boolean *terminate, fmi3Boolean *earlyReturn,
                                  fmi3Float64 *lastTime) {
    Instance *s = c;
    s->n.time = t + h;
    *eventNeeded = fmi3False;
    *terminate = fmi3False;
    *earlyReturn = fmi3False;
    *lastTime = s->n.time;
    return fmi3OK;
}

FMI3_Export fmi3Status fmi3GetFMUState(fmi3Instance c, fmi3FMUState *st) {
    return state_get(st, &((Instance *)c)->n) ? fmi3Error : fmi3OK;
}
FMI3_Export fmi3Status fmi3SetFMUState(fmi3Instance c, fmi3FMUState st) {
    ((Instance *)c)->n = *(Numbers *)st;
    return fmi3OK;
}
FMI3_Export fmi3Status fmi3FreeFMUState(fmi3Instance c, fmi3FMUState *st) {
    state_free(st);
    return fmi3OK;
}
FMI3_Export fmi3Status fmi3SerializedFMUStateSize(fmi3Instance c, fmi3FMUState st, size_t *n) {
    *n = sizeof(Numbers);
    return fmi3OK;
}
FMI3_Export fmi3Status fmi3SerializeFMUState(fmi3Instance c, fmi3FMUState st, fmi3Byte b[],
                                             size_t n) {
    return state_serialize(st, b, n) ? fmi3Error : fmi3OK;
}
FMI3_Export fmi3Status fmi3DeserializeFMUState(fmi3Instance c, const fmi3Byte b[], size_t n,
                                               fmi3FMUState *st) {
    if (state_deserialize(b, n, st)) return fmi3Error;
    ((Numbers *)*st)->label[sizeof ((Numbers *)*st)->label - 1] = 0;  /* a C string, always */
    return fmi3OK;
}
