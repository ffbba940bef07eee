/* Probe: a small FMI 2.0 co-simulation FMU in C for the hostile-input tests of the master.
 *
 * Variables (value references):
 *   0 y     output     y = a u + b (direct feedthrough, also in Initialization Mode)
 *   1 u     input      any Real
 *   2 a     parameter  (tunable) gain
 *   3 b     parameter  (tunable) offset
 *   4 mode  parameter  (tunable) 0 plain; 1 y is NaN from the start; 2 every step logs a
 *                      10 kB message with status fmi2Error and still returns fmi2OK
 *   5 s     output     String "ok"
 *   6 z     output     z = 2 y
 *   7 e_in  input      Enumeration (32 bits in FMI 2.0)
 *   8 e_echo output    Enumeration = e_in
 *
 * The state (fmi2GetFMUstate, fmi2SerializeFMUstate) is the instance's numbers.
 * Built with -DPROBE_EVIL, fmi2Instantiate first writes the file named by the environment
 * variable PROBE_MARKER: the tests' stand-in for an FMU that runs code it should not.
 */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi2Functions.h"

#define GUID "{0d9c4a4e-77a1-4b8e-9c55-1f3f0e5a2b17}"

typedef struct {
    double time, y, u, a, b, z;
    int mode, e_in;
} Numbers;

#include "probe_state.h"

typedef struct {
    fmi2CallbackFunctions cb;
    char name[128];
    Numbers n;
} Instance;

static void update(Instance *s) {
    s->n.y = s->n.mode == 1 ? NAN : s->n.a * s->n.u + s->n.b;
    s->n.z = 2.0 * s->n.y;
}

FMI2_Export const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
FMI2_Export const char *fmi2GetVersion(void) { return fmi2Version; }

FMI2_Export fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean on, size_t n,
                                           const fmi2String cats[]) { return fmi2OK; }

FMI2_Export fmi2Component fmi2Instantiate(fmi2String name, fmi2Type type, fmi2String guid,
                                          fmi2String resources,
                                          const fmi2CallbackFunctions *cb, fmi2Boolean visible,
                                          fmi2Boolean loggingOn) {
    Instance *s;
#ifdef PROBE_EVIL
    const char *marker = getenv("PROBE_MARKER");
    if (marker) {
        FILE *f = fopen(marker, "w");
        if (f) { fputs("the evil FMU ran\n", f); fclose(f); }
    }
#endif
    if (type != fmi2CoSimulation || strcmp(guid, GUID)) return NULL;
    s = calloc(1, sizeof(Instance));
    if (!s) return NULL;
    s->cb = *cb;
    strncpy(s->name, name ? name : "", sizeof(s->name) - 1);
    s->n.a = 0.5;
    s->n.b = 1.0;
    s->n.e_in = 1;
    update(s);
    return s;
}

FMI2_Export void fmi2FreeInstance(fmi2Component c) { free(c); }

FMI2_Export fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean tolDefined,
                                           fmi2Real tol, fmi2Real start,
                                           fmi2Boolean stopDefined, fmi2Real stop) {
    ((Instance *)c)->n.time = start;
    return fmi2OK;
}

FMI2_Export fmi2Status fmi2EnterInitializationMode(fmi2Component c) { return fmi2OK; }
FMI2_Export fmi2Status fmi2ExitInitializationMode(fmi2Component c) { return fmi2OK; }
FMI2_Export fmi2Status fmi2Terminate(fmi2Component c) { return fmi2OK; }

FMI2_Export fmi2Status fmi2Reset(fmi2Component c) {
    Instance *s = c;
    memset(&s->n, 0, sizeof s->n);
    s->n.a = 0.5;
    s->n.b = 1.0;
    s->n.e_in = 1;
    update(s);
    return fmi2OK;
}

static double *slot(Instance *s, fmi2ValueReference vr) {
    switch (vr) {
    case 0: return &s->n.y;
    case 1: return &s->n.u;
    case 2: return &s->n.a;
    case 3: return &s->n.b;
    case 6: return &s->n.z;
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
        if (!p || vr[i] == 0 || vr[i] == 6) return fmi2Error;
        *p = value[i];
    }
    update(c);
    return fmi2OK;
}

FMI2_Export fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                                      fmi2Integer value[]) {
    size_t i;
    for (i = 0; i < n; i++) {
        if (vr[i] == 4) value[i] = ((Instance *)c)->n.mode;
        else if (vr[i] == 7 || vr[i] == 8) value[i] = ((Instance *)c)->n.e_in;
        else return fmi2Error;
    }
    return fmi2OK;
}

FMI2_Export fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                                      const fmi2Integer value[]) {
    size_t i;
    for (i = 0; i < n; i++) {
        if (vr[i] == 4) ((Instance *)c)->n.mode = value[i];
        else if (vr[i] == 7) ((Instance *)c)->n.e_in = value[i];
        else return fmi2Error;
    }
    update(c);
    return fmi2OK;
}

FMI2_Export fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                                     fmi2String value[]) {
    size_t i;
    for (i = 0; i < n; i++) {
        if (vr[i] != 5) return fmi2Error;
        value[i] = "ok";
    }
    return fmi2OK;
}

FMI2_Export fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                                      fmi2Boolean value[]) { return n ? fmi2Error : fmi2OK; }
FMI2_Export fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                                      const fmi2Boolean value[]) { return n ? fmi2Error : fmi2OK; }
FMI2_Export fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                                     const fmi2String value[]) { return n ? fmi2Error : fmi2OK; }

FMI2_Export fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *st) {
    return state_get(st, &((Instance *)c)->n) ? fmi2Error : fmi2OK;
}
FMI2_Export fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate st) {
    ((Instance *)c)->n = *(Numbers *)st;
    return fmi2OK;
}
FMI2_Export fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *st) {
    state_free(st);
    return fmi2OK;
}
FMI2_Export fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate st, size_t *n) {
    *n = sizeof(Numbers);
    return fmi2OK;
}
FMI2_Export fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate st, fmi2Byte b[],
                                             size_t n) {
    return state_serialize(st, (unsigned char *)b, n) ? fmi2Error : fmi2OK;
}
FMI2_Export fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte b[], size_t n,
                                               fmi2FMUstate *st) {
    return state_deserialize((const unsigned char *)b, n, st) ? fmi2Error : fmi2OK;
}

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
    s->n.time = t + h;
    update(s);
    if (s->n.mode == 2) {
        static char text[10001];
        memset(text, 'x', sizeof text - 1);
        s->cb.logger(s->cb.componentEnvironment, s->name, fmi2Error, "logStatusError", text);
    }
    return fmi2OK;
}

FMI2_Export fmi2Status fmi2CancelStep(fmi2Component c) { return fmi2Error; }
FMI2_Export fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind k,
                                     fmi2Status *value) { return fmi2Discard; }
FMI2_Export fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind k,
                                         fmi2Real *value) { return fmi2Discard; }
FMI2_Export fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind k,
                                            fmi2Integer *value) { return fmi2Discard; }
FMI2_Export fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind k,
                                            fmi2Boolean *value) { return fmi2Discard; }
FMI2_Export fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind k,
                                           fmi2String *value) { return fmi2Discard; }
