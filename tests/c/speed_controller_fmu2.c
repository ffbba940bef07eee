/* SpeedControllerC: the lidar-esc speed controller (the `pid` slot) as a hand-written FMI 2.0
 * co-simulation FMU in C, written for the swap tests (not by pythonfmu, no Python at run time).
 *
 * It computes what fmus/lidar_esc_pid.py computes with models/speed_controller.py, in the same
 * floating-point operations in the same order, so that a loop with it equals the loop with the
 * Python FMU (tests/test_swap_c_pid.py). Every constant below is that module's, which cites its
 * sources (thesis-facts: the robot's speed nodes; models/pid_design.py: the designed PID).
 *
 * Variables (value references as in the Python FMU):
 *   0 R  1 R_ref  2 v_protect  3 heading       Real inputs
 *   4 mode (Integer: 0 look-up, 1 ESC, 2 protection)  5 hold_lateral (Boolean)  inputs
 *   6 controller (String)  7 lateral_speed (Real)      tunable parameters
 *   8 v_x  9 v_y  10 w_z                               Real outputs, set by fmi2DoStep only
 *
 * The FMU state is one flat struct of numbers (no pointers), so fmi2GetFMUstate is a copy and
 * fmi2SerializeFMUstate its bytes behind a magic tag; a deserialized state is range-checked.
 * Errors are always logged (category logStatusError), with the reason.
 */
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi2Functions.h"

#define GUID "{3f6b2a1e-8c4d-4e7a-9b15-0d2c6e8f4a71}"

enum { LOOKUP = 0, ESC = 1, PROTECT = 2 };  /* models/supervisor.py: Mode */

typedef struct {
    double bound, factor;
} Tier;  /* factor * u for the first bound above |u| */

/* models/speed_controller.py: _ESC_SCHEDULE, _LOOKUP_SCHEDULE, _ESC_ONLY_SCHEDULE. In ESC
 * mode no tier for |u| >= 1.2: the carrier keeps its last speed there (the robot's nodes). */
static const Tier ESC_SCHEDULE[] = {{0.01, 0.0}, {0.15, 2.0}, {0.4, 1.0}, {0.8, 0.5},
                                    {1.2, 0.2}};
static const Tier LOOKUP_SCHEDULE[] = {{0.4, 1.0}, {0.8, 0.5}, {INFINITY, 0.1}};
static const Tier ESC_ONLY_SCHEDULE[] = {{0.01, 0.0}, {0.15, 2.0}, {0.3, 1.0}, {0.6, 0.5},
                                         {1.2, 0.2}};

/* models/speed_controller.py: DeployedLawParams (the robot's twist.py) and PIDParams */
static const double LAW_KP = 0.15, LAW_KS = 0.15, LAW_KD = 0.2;
static const double LAW_RETURNS = 3;  /* one R_d message per 3 scans with a return */
static const double LAW_ZERO_ERROR = 0.01;
static const double PID_KP = 1.8, PID_KI = 0.01, PID_KD = 0.1, PID_TF = 0.2, PID_UMAX = 1.2;

typedef struct {
    const char *name;
    const Tier *esc;  /* NULL: the designed PID */
    size_t n_esc;
    double lookup_stop;  /* look-up stops within this error; < 0: never */
} Controller;

/* models/speed_controller.py: CONTROLLERS and speed_law() */
static const Controller CONTROLLERS[] = {
    {"thesis-deployed", ESC_SCHEDULE, sizeof ESC_SCHEDULE / sizeof(Tier), 0.4},
    {"thesis-esc-only", ESC_ONLY_SCHEDULE, sizeof ESC_ONLY_SCHEDULE / sizeof(Tier), -1.0},
    {"pid", NULL, 0, -1.0},
};
#define N_CONTROLLERS ((int)(sizeof CONTROLLERS / sizeof CONTROLLERS[0]))
#define VALID_CONTROLLERS "thesis-deployed, thesis-esc-only, pid"

enum { VR_R, VR_R_REF, VR_V_PROTECT, VR_HEADING, VR_MODE, VR_HOLD_LATERAL, VR_CONTROLLER,
       VR_LATERAL_SPEED, VR_V_X, VR_V_Y, VR_W_Z, N_VR };
static const char *const NAMES[N_VR] = {"R", "R_ref", "v_protect", "heading", "mode",
                                        "hold_lateral", "controller", "lateral_speed", "v_x",
                                        "v_y", "w_z"};

/* Everything fmi2GetFMUstate saves: numbers only. */
typedef struct {
    double R, R_ref, v_protect, heading, lateral_speed, v_x, v_y, w_z;
    int mode, hold_lateral, controller;
    int law;  /* the controller whose law runs (-1 before Initialization Mode ends) */
    /* DeployedSpeedLaw: e_prev, the returns since its last R_d message, the speed it holds */
    double law_e_prev, law_returns, law_v;
    /* DiscretePID: integral, filtered derivative, e_prev (valid when pid_has_prev) */
    double pid_integral, pid_d_state, pid_e_prev;
    int pid_has_prev;
    double time;
    int phase;  /* where the instance is in FMI's state machine: a restored state goes back */
} State;

enum { INSTANTIATED, INITIALIZATION, STEPPING, TERMINATED, FAILED, N_PHASES };

typedef struct {
    fmi2CallbackFunctions cb;
    char *name;
    State s;
} Instance;

static const char MAGIC[8] = {'L', 'E', 'S', 'C', 'P', 'I', 'D', '1'};
#define BLOB_SIZE (sizeof MAGIC + sizeof(State))

/* --- logging ------------------------------------------------------------------------------ */
/* The message goes out formatted here, each '%' doubled, as the logger's format argument: a '%'
 * in a value the host gave (a controller's name) cannot be read as a conversion. */
static fmi2Status fail(Instance *c, const char *fmt, ...) {
    char text[512], escaped[1024];
    size_t i, j = 0;
    va_list args;
    va_start(args, fmt);
    vsnprintf(text, sizeof text, fmt, args);
    va_end(args);
    for (i = 0; text[i] && j + 2 < sizeof escaped; i++) {
        if (text[i] == '%') escaped[j++] = '%';
        escaped[j++] = text[i];
    }
    escaped[j] = '\0';
    if (c->cb.logger)
        c->cb.logger(c->cb.componentEnvironment, c->name, fmi2Error, "logStatusError", escaped);
    c->s.phase = FAILED;
    return fmi2Error;
}

/* --- the model (models/rate.py, models/speed_controller.py) ------------------------------- */
static void defaults(State *s) {
    memset(s, 0, sizeof *s);
    s->hold_lateral = fmi2True;
    s->controller = 0;  /* thesis-deployed */
    s->law = -1;
    s->phase = INSTANTIATED;
}

static void law_reset(State *s) {  /* DeployedSpeedLaw.reset */
    s->law_e_prev = 0.0;
    s->law_returns = 0.0;
    s->law_v = 0.0;
}

static void pid_reset(State *s) {  /* DiscretePID.reset */
    s->pid_integral = 0.0;
    s->pid_d_state = 0.0;
    s->pid_e_prev = 0.0;
    s->pid_has_prev = 0;
}

static void law_start(State *s) {  /* speed_law(controller): a fresh law, a zero command */
    s->law = s->controller;
    law_reset(s);
    pid_reset(s);
    s->v_x = s->v_y = s->w_z = 0.0;
}

/* DeployedSpeedLaw.due: once per R_d message, the 3rd scan with a return (R > 0) */
static int law_due(State *s) {
    if (s->R <= 0.0) return 0;
    s->law_returns += 1.0;
    if (s->law_returns < LAW_RETURNS) return 0;
    s->law_returns = 0.0;
    return 1;
}

static double deployed_step(State *s, const Controller *k, double e, int mode) {
    double u;
    const Tier *tiers = mode == ESC ? k->esc : LOOKUP_SCHEDULE;
    size_t i, n = mode == ESC ? k->n_esc : sizeof LOOKUP_SCHEDULE / sizeof(Tier);
    u = LAW_KP * e + LAW_KS * (e + s->law_e_prev) + LAW_KD * (e - s->law_e_prev);
    s->law_e_prev = e;
    if (fabs(e) <= LAW_ZERO_ERROR) s->law_v = 0.0;
    if (mode == LOOKUP && k->lookup_stop >= 0.0 && fabs(e) <= k->lookup_stop) {
        s->law_v = 0.0;
        return s->law_v;
    }
    for (i = 0; i < n; i++) {
        if (fabs(u) < tiers[i].bound) {
            s->law_v = tiers[i].factor * u;
            break;
        }
    }
    return s->law_v;
}

static double pid_step(State *s, double e, double dt) {
    double de = s->pid_has_prev ? (e - s->pid_e_prev) / dt : 0.0;
    double alpha, u, v;
    s->pid_e_prev = e;
    s->pid_has_prev = 1;
    alpha = dt / (PID_TF + dt);  /* backward-Euler first-order filter on the derivative */
    s->pid_d_state += alpha * (de - s->pid_d_state);
    u = PID_KP * e + PID_KI * s->pid_integral + PID_KD * s->pid_d_state;
    v = u;  /* min(max(u, -u_max), u_max), as Python's max and min compare */
    if (-PID_UMAX > v) v = -PID_UMAX;
    if (PID_UMAX < v) v = PID_UMAX;
    if (v == u || (u > v) != (e > 0)) s->pid_integral += dt * e;  /* conditional integration */
    return v;
}

/* CarrierCommand.configure (a new controller starts its law afresh) and CarrierCommand.step */
static void command_step(State *s, double dt) {
    const Controller *k;
    double e = s->R - s->R_ref;
    if (s->controller != s->law) law_start(s);
    k = &CONTROLLERS[s->law];
    if (k->esc && !law_due(s)) {  /* the robot re-sends its last command */
        if (s->mode == PROTECT) {
            s->v_x = s->v_protect;
            s->v_y = 0.0;
        }
        return;
    }
    if (s->mode == PROTECT) {
        if (k->esc) {  /* DeployedSpeedLaw.override: the robot keeps its error history */
            s->law_e_prev = e;
            s->law_v = s->v_protect;
        } else {
            pid_reset(s);
        }
        s->v_x = s->v_protect;
    } else {
        s->v_x = k->esc ? deployed_step(s, k, e, s->mode) : pid_step(s, e, dt);
    }
    s->v_y = s->hold_lateral || s->mode == PROTECT ? 0.0 : s->lateral_speed;
    s->w_z = -sin(s->heading / 2.0);  /* heading_hold, thesis-facts */
}

/* --- FMI: life cycle ---------------------------------------------------------------------- */
FMI2_Export const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
FMI2_Export const char *fmi2GetVersion(void) { return fmi2Version; }

FMI2_Export fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean on, size_t n,
                                           const fmi2String cats[]) {
    size_t i;
    for (i = 0; i < n; i++)  /* errors are always logged: the one category is always on */
        if (!cats[i] || strcmp(cats[i], "logStatusError"))
            return fail(c, "fmi2SetDebugLogging: unknown log category '%.60s'; valid: "
                        "logStatusError", cats[i] ? cats[i] : "(null)");
    return fmi2OK;
}

FMI2_Export fmi2Component fmi2Instantiate(fmi2String name, fmi2Type type, fmi2String guid,
                                          fmi2String resources,
                                          const fmi2CallbackFunctions *cb, fmi2Boolean visible,
                                          fmi2Boolean loggingOn) {
    Instance *c;
    const char *why = NULL;
    size_t len = strlen(name ? name : "");
    if (!cb || !cb->logger) return NULL;  /* FMI 2.0: the logger is required */
    if (type != fmi2CoSimulation) why = "is a co-simulation FMU only (fmi2CoSimulation)";
    else if (!guid || strcmp(guid, GUID)) why = "was given another GUID than " GUID;
    if (why) {
        cb->logger(cb->componentEnvironment, name, fmi2Error, "logStatusError",
                   "fmi2Instantiate: SpeedControllerC %s", why);
        return NULL;
    }
    c = calloc(1, sizeof *c);
    if (c) c->name = malloc(len + 1);
    if (!c || !c->name) {
        free(c);
        cb->logger(cb->componentEnvironment, name, fmi2Error, "logStatusError",
                   "fmi2Instantiate: out of memory");
        return NULL;
    }
    memcpy(c->name, name ? name : "", len + 1);
    c->cb = *cb;
    defaults(&c->s);
    return c;
}

FMI2_Export void fmi2FreeInstance(fmi2Component c) {
    if (!c) return;
    free(((Instance *)c)->name);
    free(c);
}

/* fmi2OK if the instance is in one of the phases in ``allowed`` (a bit set), else an error. */
static fmi2Status in_phase(Instance *c, int allowed, const char *call) {
    static const char *const PHASES[N_PHASES] = {
        "instantiated", "in Initialization Mode", "in Step Mode", "terminated",
        "failed (reset it or set a saved state)"};
    if (allowed & (1 << c->s.phase)) return fmi2OK;
    return fail(c, "%s: not allowed when the instance is %s", call, PHASES[c->s.phase]);
}
#define IN(phase) (1 << (phase))

FMI2_Export fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean tolDefined,
                                           fmi2Real tol, fmi2Real start,
                                           fmi2Boolean stopDefined, fmi2Real stop) {
    if (in_phase(c, IN(INSTANTIATED), "fmi2SetupExperiment")) return fmi2Error;
    ((Instance *)c)->s.time = start;
    return fmi2OK;
}

FMI2_Export fmi2Status fmi2EnterInitializationMode(fmi2Component c) {
    if (in_phase(c, IN(INSTANTIATED), "fmi2EnterInitializationMode")) return fmi2Error;
    ((Instance *)c)->s.phase = INITIALIZATION;
    return fmi2OK;
}

FMI2_Export fmi2Status fmi2ExitInitializationMode(fmi2Component c) {
    Instance *s = c;
    if (in_phase(c, IN(INITIALIZATION), "fmi2ExitInitializationMode")) return fmi2Error;
    law_start(&s->s);  /* the Python FMU builds its CarrierCommand here */
    s->s.phase = STEPPING;
    return fmi2OK;
}

FMI2_Export fmi2Status fmi2Terminate(fmi2Component c) {
    if (in_phase(c, IN(INITIALIZATION) | IN(STEPPING), "fmi2Terminate")) return fmi2Error;
    ((Instance *)c)->s.phase = TERMINATED;
    return fmi2OK;
}

FMI2_Export fmi2Status fmi2Reset(fmi2Component c) {  /* as if just instantiated */
    defaults(&((Instance *)c)->s);
    return fmi2OK;
}

/* --- FMI: values -------------------------------------------------------------------------- */
static double *real_slot(State *s, fmi2ValueReference vr) {
    switch (vr) {
    case VR_R: return &s->R;
    case VR_R_REF: return &s->R_ref;
    case VR_V_PROTECT: return &s->v_protect;
    case VR_HEADING: return &s->heading;
    case VR_LATERAL_SPEED: return &s->lateral_speed;
    case VR_V_X: return &s->v_x;
    case VR_V_Y: return &s->v_y;
    case VR_W_Z: return &s->w_z;
    default: return NULL;
    }
}

static fmi2Status not_of_type(Instance *c, const char *call, fmi2ValueReference vr,
                              const char *type) {
    if (vr < N_VR)
        return fail(c, "%s: %s (value reference %u) is not a %s variable", call, NAMES[vr],
                    (unsigned)vr, type);
    return fail(c, "%s: no variable has value reference %u", call, (unsigned)vr);
}

static fmi2Status settable(Instance *c, const char *call, fmi2ValueReference vr) {
    if (in_phase(c, IN(INSTANTIATED) | IN(INITIALIZATION) | IN(STEPPING), call))
        return fmi2Error;
    if (vr == VR_V_X || vr == VR_V_Y || vr == VR_W_Z)
        return fail(c, "%s: %s is an output; it cannot be set", call, NAMES[vr]);
    return fmi2OK;
}

FMI2_Export fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                                   fmi2Real value[]) {
    size_t i;
    for (i = 0; i < n; i++) {
        double *p = real_slot(&((Instance *)c)->s, vr[i]);
        if (!p) return not_of_type(c, "fmi2GetReal", vr[i], "Real");
        value[i] = *p;
    }
    return fmi2OK;
}

FMI2_Export fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                                   const fmi2Real value[]) {
    size_t i;
    for (i = 0; i < n; i++) {
        double *p = real_slot(&((Instance *)c)->s, vr[i]);
        if (!p) return not_of_type(c, "fmi2SetReal", vr[i], "Real");
        if (settable(c, "fmi2SetReal", vr[i])) return fmi2Error;
        *p = value[i];
    }
    return fmi2OK;
}

FMI2_Export fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                                      fmi2Integer value[]) {
    size_t i;
    for (i = 0; i < n; i++) {
        if (vr[i] != VR_MODE) return not_of_type(c, "fmi2GetInteger", vr[i], "Integer");
        value[i] = ((Instance *)c)->s.mode;
    }
    return fmi2OK;
}

FMI2_Export fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                                      const fmi2Integer value[]) {
    size_t i;
    for (i = 0; i < n; i++) {
        if (vr[i] != VR_MODE) return not_of_type(c, "fmi2SetInteger", vr[i], "Integer");
        if (settable(c, "fmi2SetInteger", vr[i])) return fmi2Error;
        ((Instance *)c)->s.mode = value[i];  /* checked where it is used, in fmi2DoStep */
    }
    return fmi2OK;
}

FMI2_Export fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                                      fmi2Boolean value[]) {
    size_t i;
    for (i = 0; i < n; i++) {
        if (vr[i] != VR_HOLD_LATERAL) return not_of_type(c, "fmi2GetBoolean", vr[i], "Boolean");
        value[i] = ((Instance *)c)->s.hold_lateral ? fmi2True : fmi2False;
    }
    return fmi2OK;
}

FMI2_Export fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                                      const fmi2Boolean value[]) {
    size_t i;
    for (i = 0; i < n; i++) {
        if (vr[i] != VR_HOLD_LATERAL) return not_of_type(c, "fmi2SetBoolean", vr[i], "Boolean");
        if (settable(c, "fmi2SetBoolean", vr[i])) return fmi2Error;
        ((Instance *)c)->s.hold_lateral = value[i] ? fmi2True : fmi2False;
    }
    return fmi2OK;
}

FMI2_Export fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                                     fmi2String value[]) {
    size_t i;
    for (i = 0; i < n; i++) {
        if (vr[i] != VR_CONTROLLER) return not_of_type(c, "fmi2GetString", vr[i], "String");
        value[i] = CONTROLLERS[((Instance *)c)->s.controller].name;
    }
    return fmi2OK;
}

static int controller_index(const char *name) {  /* -1: unknown */
    int k;
    for (k = 0; k < N_CONTROLLERS; k++)
        if (name && !strcmp(name, CONTROLLERS[k].name)) return k;
    return -1;
}

/* An unknown controller is refused here, and the current one kept. */
FMI2_Export fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                                     const fmi2String value[]) {
    size_t i;
    int k;
    for (i = 0; i < n; i++) {
        if (vr[i] != VR_CONTROLLER) return not_of_type(c, "fmi2SetString", vr[i], "String");
        if (settable(c, "fmi2SetString", vr[i])) return fmi2Error;
        k = controller_index(value[i]);
        if (k < 0)
            return fail(c, "unknown controller '%.60s'; valid: " VALID_CONTROLLERS,
                        value[i] ? value[i] : "(null)");
        ((Instance *)c)->s.controller = k;  /* takes effect at the next step, as in Python */
    }
    return fmi2OK;
}

/* --- FMI: stepping ------------------------------------------------------------------------ */
FMI2_Export fmi2Status fmi2DoStep(fmi2Component c, fmi2Real t, fmi2Real h,
                                  fmi2Boolean noSetPrior) {
    Instance *s = c;
    if (in_phase(c, IN(STEPPING), "fmi2DoStep")) return fmi2Error;
    if (!(h > 0.0))
        return fail(c, "fmi2DoStep: the communication step size must be > 0, got %g", h);
    if (s->s.mode < LOOKUP || s->s.mode > PROTECT)
        return fail(c, "fmi2DoStep at t=%g: mode %d is not 0 (look-up), 1 (ESC) or 2 "
                    "(protection)", t, (int)s->s.mode);
    command_step(&s->s, h);
    s->s.time = t + h;
    return fmi2OK;
}

FMI2_Export fmi2Status fmi2CancelStep(fmi2Component c) {
    return fail(c, "fmi2CancelStep: fmi2DoStep never runs asynchronously here");
}

FMI2_Export fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind k,
                                     fmi2Status *value) { return fmi2Discard; }
FMI2_Export fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind k,
                                         fmi2Real *value) {
    if (k != fmi2LastSuccessfulTime) return fmi2Discard;
    *value = ((Instance *)c)->s.time;
    return fmi2OK;
}
FMI2_Export fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind k,
                                            fmi2Integer *value) { return fmi2Discard; }
FMI2_Export fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind k,
                                            fmi2Boolean *value) {
    if (k != fmi2Terminated) return fmi2Discard;
    *value = fmi2False;  /* it never asks to end the simulation */
    return fmi2OK;
}
FMI2_Export fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind k,
                                           fmi2String *value) { return fmi2Discard; }

/* --- FMI: states -------------------------------------------------------------------------- */
FMI2_Export fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *st) {
    State *copy;
    if (in_phase(c, ~IN(FAILED), "fmi2GetFMUstate")) return fmi2Error;
    copy = *st ? (State *)*st : malloc(sizeof(State));  /* a given state is reused */
    if (!copy) return fail(c, "fmi2GetFMUstate: out of memory");
    memcpy(copy, &((Instance *)c)->s, sizeof(State));
    *st = copy;
    return fmi2OK;
}

FMI2_Export fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate st) {
    if (!st) return fail(c, "fmi2SetFMUstate: no state given");
    memcpy(&((Instance *)c)->s, st, sizeof(State));  /* the phase it was saved in, too */
    return fmi2OK;
}

FMI2_Export fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *st) {
    if (st) {
        free(*st);
        *st = NULL;
    }
    return fmi2OK;
}

FMI2_Export fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate st, size_t *n) {
    *n = BLOB_SIZE;
    return fmi2OK;
}

FMI2_Export fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate st, fmi2Byte b[],
                                             size_t n) {
    if (!st || n < BLOB_SIZE)
        return fail(c, "fmi2SerializeFMUstate: needs a state and %u bytes, got %u",
                    (unsigned)BLOB_SIZE, (unsigned)n);
    memcpy(b, MAGIC, sizeof MAGIC);
    memcpy(b + sizeof MAGIC, st, sizeof(State));
    return fmi2OK;
}

FMI2_Export fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte b[], size_t n,
                                               fmi2FMUstate *st) {
    State s;
    if (n != BLOB_SIZE || memcmp(b, MAGIC, sizeof MAGIC))
        return fail(c, "fmi2DeSerializeFMUstate: not a state of this FMU (%u bytes, expected %u "
                    "starting with LESCPID1)", (unsigned)n, (unsigned)BLOB_SIZE);
    memcpy(&s, b + sizeof MAGIC, sizeof s);
    if (s.controller < 0 || s.controller >= N_CONTROLLERS || s.law < -1 ||
        s.law >= N_CONTROLLERS || (s.pid_has_prev != 0 && s.pid_has_prev != 1) ||
        s.phase < INSTANTIATED || s.phase >= FAILED)
        return fail(c, "fmi2DeSerializeFMUstate: the state is damaged (controller %d, law %d, "
                    "phase %d)", s.controller, s.law, s.phase);
    *st = malloc(sizeof s);
    if (!*st) return fail(c, "fmi2DeSerializeFMUstate: out of memory");
    memcpy(*st, &s, sizeof s);
    return fmi2OK;
}

/* --- FMI: what a co-simulation FMU without these capabilities answers --------------------- */
FMI2_Export fmi2Status fmi2GetDirectionalDerivative(fmi2Component c,
                                                    const fmi2ValueReference a[], size_t na,
                                                    const fmi2ValueReference b[], size_t nb,
                                                    const fmi2Real dv[], fmi2Real d[]) {
    return fail(c, "fmi2GetDirectionalDerivative: not provided (see modelDescription.xml)");
}

FMI2_Export fmi2Status fmi2SetRealInputDerivatives(fmi2Component c,
                                                   const fmi2ValueReference vr[], size_t n,
                                                   const fmi2Integer order[],
                                                   const fmi2Real value[]) {
    return fail(c, "fmi2SetRealInputDerivatives: inputs are not interpolated "
                "(canInterpolateInputs is false)");
}

FMI2_Export fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c,
                                                    const fmi2ValueReference vr[], size_t n,
                                                    const fmi2Integer order[],
                                                    fmi2Real value[]) {
    return fail(c, "fmi2GetRealOutputDerivatives: not provided (maxOutputDerivativeOrder 0)");
}
