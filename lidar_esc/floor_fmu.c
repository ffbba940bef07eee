/* A trivial FMI 2.0 co-simulation FMU: the variables of one of our FMUs and no model.
 *
 * `make bench` compiles it once per FMU of the loop (lidar_esc/floor.py writes floor_vars.h
 * from that FMU's model description: its value references, types and start values), so the
 * same master runs the same scenario with the same calls, and what remains is the cost of the
 * FMI calls themselves: the floor under any implementation of the loop.
 *
 * fmi2DoStep sets every Real output to the time it stepped to, so that every Real input
 * downstream changes at every step (the master sets a group of inputs only when it changed);
 * the Integer and Boolean outputs keep their start values.
 */
#include <stdlib.h>
#include <string.h>

#include "fmi2Functions.h"
#include "floor_vars.h"

typedef struct {
    double r[NV];
    int i[NV];
    int b[NV];
    char *s[NV];
} Instance;

static int has(fmi2ValueReference vr, int kind) { return vr < NV && KIND[vr] == kind; }

FMI2_Export const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
FMI2_Export const char *fmi2GetVersion(void) { return fmi2Version; }

FMI2_Export fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean on, size_t n,
                                           const fmi2String cats[]) { return fmi2OK; }

static char *copy(const char *text) {
    char *out = malloc(strlen(text) + 1);
    if (out) strcpy(out, text);
    return out;
}

static void start_values(Instance *s) {
    for (int k = 0; k < NV; k++) {
        s->r[k] = REAL_START[k];
        s->i[k] = INT_START[k];
        s->b[k] = INT_START[k];
        free(s->s[k]);
        s->s[k] = KIND[k] == 4 ? copy(STRING_START[k]) : NULL;
    }
}

FMI2_Export fmi2Component fmi2Instantiate(fmi2String name, fmi2Type type, fmi2String guid,
                                          fmi2String resources,
                                          const fmi2CallbackFunctions *cb, fmi2Boolean visible,
                                          fmi2Boolean loggingOn) {
    Instance *s;
    if (type != fmi2CoSimulation || strcmp(guid, FLOOR_GUID)) return NULL;
    s = calloc(1, sizeof(Instance));
    if (s) start_values(s);
    return s;
}

FMI2_Export void fmi2FreeInstance(fmi2Component c) {
    Instance *s = c;
    for (int k = 0; k < NV; k++) free(s->s[k]);
    free(s);
}

FMI2_Export fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean tolDefined,
                                           fmi2Real tol, fmi2Real start,
                                           fmi2Boolean stopDefined, fmi2Real stop) {
    return fmi2OK;
}
FMI2_Export fmi2Status fmi2EnterInitializationMode(fmi2Component c) { return fmi2OK; }
FMI2_Export fmi2Status fmi2ExitInitializationMode(fmi2Component c) { return fmi2OK; }
FMI2_Export fmi2Status fmi2Terminate(fmi2Component c) { return fmi2OK; }
FMI2_Export fmi2Status fmi2Reset(fmi2Component c) {
    start_values(c);
    return fmi2OK;
}

#define GETTER(NAME, TYPE, KIND_ID, FIELD)                                                  \
    FMI2_Export fmi2Status NAME(fmi2Component c, const fmi2ValueReference vr[], size_t n,   \
                                TYPE value[]) {                                             \
        Instance *s = c;                                                                    \
        for (size_t k = 0; k < n; k++) {                                                    \
            if (!has(vr[k], KIND_ID)) return fmi2Error;                                     \
            value[k] = s->FIELD[vr[k]];                                                     \
        }                                                                                   \
        return fmi2OK;                                                                      \
    }
#define SETTER(NAME, TYPE, KIND_ID, FIELD)                                                  \
    FMI2_Export fmi2Status NAME(fmi2Component c, const fmi2ValueReference vr[], size_t n,   \
                                const TYPE value[]) {                                       \
        Instance *s = c;                                                                    \
        for (size_t k = 0; k < n; k++) {                                                    \
            if (!has(vr[k], KIND_ID)) return fmi2Error;                                     \
            s->FIELD[vr[k]] = value[k];                                                     \
        }                                                                                   \
        return fmi2OK;                                                                      \
    }
GETTER(fmi2GetReal, fmi2Real, 1, r)
GETTER(fmi2GetInteger, fmi2Integer, 2, i)
GETTER(fmi2GetBoolean, fmi2Boolean, 3, b)
SETTER(fmi2SetReal, fmi2Real, 1, r)
SETTER(fmi2SetInteger, fmi2Integer, 2, i)
SETTER(fmi2SetBoolean, fmi2Boolean, 3, b)

FMI2_Export fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                                     fmi2String value[]) {
    Instance *s = c;
    for (size_t k = 0; k < n; k++) {
        if (!has(vr[k], 4)) return fmi2Error;
        value[k] = s->s[vr[k]];
    }
    return fmi2OK;
}
FMI2_Export fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                                     const fmi2String value[]) {
    Instance *s = c;
    for (size_t k = 0; k < n; k++) {
        char *text;
        if (!has(vr[k], 4) || !value[k] || !(text = copy(value[k]))) return fmi2Error;
        free(s->s[vr[k]]);
        s->s[vr[k]] = text;
    }
    return fmi2OK;
}

FMI2_Export fmi2Status fmi2DoStep(fmi2Component c, fmi2Real t, fmi2Real h,
                                  fmi2Boolean noSetPrior) {
    Instance *s = c;
    for (int k = 0; k < N_REAL_OUTPUTS; k++) s->r[REAL_OUTPUTS[k]] = t + h;
    return fmi2OK;
}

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
