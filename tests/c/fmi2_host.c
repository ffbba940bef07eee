/* A small FMI 2.0 co-simulation host in C, for the tests: dlopen, the FMI functions, a
 * fixed-step loop, CSV out. It knows nothing of lidar-esc.
 *
 * usage: fmi2_host UNZIPDIR MODEL_IDENTIFIER GUID STOP STEP OUT.csv [ARG ...]
 *        [-- UNZIPDIR MODEL_IDENTIFIER GUID STOP STEP OUT.csv [ARG ...]] ...
 *   ARG  start values and output columns, as host_args.h describes; after each "--" another
 *        FMU, run in the same process once the one before has ended (and all stay loaded)
 * Exit 0 when the run reaches STOP or the FMU asks to stop (fmi2Discard with fmi2Terminated),
 * 1 on any FMI error, 2 on bad arguments.
 */
#include <dlfcn.h>
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi2Functions.h"
#include "host_args.h"
#define GET(name) (name##TYPE *)load(lib, #name)

static void *load(void *lib, const char *name) {
    void *f = dlsym(lib, name);
    if (!f) {
        fprintf(stderr, "fmi2_host: %s missing: %s\n", name, dlerror());
        exit(1);
    }
    return f;
}

static void logger(fmi2ComponentEnvironment env, fmi2String instance, fmi2Status status,
                   fmi2String category, fmi2String message, ...) {
    va_list args;
    fprintf(stderr, "[%s] %s (%d): ", instance ? instance : "?", category ? category : "",
            (int)status);
    va_start(args, message);
    vfprintf(stderr, message, args);
    va_end(args);
    fputc('\n', stderr);
}

static void check(fmi2Status status, const char *what) {
    if (status > fmi2Warning) {
        fprintf(stderr, "fmi2_host: %s returned status %d\n", what, (int)status);
        exit(1);
    }
}

static int run(int argc, char **argv, int keep) {
    char path[4096], uri[4096];
    static HostArgs args;
    int i;
    void *lib;
    fmi2Component c;
    fmi2CallbackFunctions cb = {logger, calloc, free, NULL, NULL};
    double stop, step;
    long n, k;
    FILE *out;

    if (argc < 7) {
        fprintf(stderr, "usage: fmi2_host UNZIPDIR MODEL GUID STOP STEP OUT.csv [ARG ...]\n");
        return 2;
    }
    if (parse_host_args(argc, argv, 7, &args)) return 2;
    stop = atof(argv[4]);
    step = atof(argv[5]);
    snprintf(path, sizeof path, "%s/binaries/linux64/%s.so", argv[1], argv[2]);
    snprintf(uri, sizeof uri, "file://%s/resources", argv[1]);
    lib = dlopen(path, RTLD_NOW | RTLD_LOCAL);
    if (!lib) {
        fprintf(stderr, "fmi2_host: %s\n", dlerror());
        return 1;
    }
    fmi2InstantiateTYPE *instantiate = GET(fmi2Instantiate);
    fmi2SetupExperimentTYPE *setup = GET(fmi2SetupExperiment);
    fmi2EnterInitializationModeTYPE *enter = GET(fmi2EnterInitializationMode);
    fmi2ExitInitializationModeTYPE *exit_init = GET(fmi2ExitInitializationMode);
    fmi2SetRealTYPE *setReal = GET(fmi2SetReal);
    fmi2SetIntegerTYPE *setInteger = GET(fmi2SetInteger);
    fmi2SetBooleanTYPE *setBoolean = GET(fmi2SetBoolean);
    fmi2SetStringTYPE *setString = GET(fmi2SetString);
    fmi2GetRealTYPE *getReal = GET(fmi2GetReal);
    fmi2GetIntegerTYPE *getInteger = GET(fmi2GetInteger);
    fmi2GetBooleanTYPE *getBoolean = GET(fmi2GetBoolean);
    fmi2DoStepTYPE *doStep = GET(fmi2DoStep);
    fmi2GetBooleanStatusTYPE *booleanStatus = GET(fmi2GetBooleanStatus);
    fmi2TerminateTYPE *terminate = GET(fmi2Terminate);
    fmi2FreeInstanceTYPE *freeInstance = GET(fmi2FreeInstance);

    c = instantiate("host", fmi2CoSimulation, argv[3], uri, &cb, fmi2False, fmi2True);
    if (!c) {
        fprintf(stderr, "fmi2_host: fmi2Instantiate failed\n");
        return 1;
    }
    check(setup(c, fmi2False, 0.0, 0.0, fmi2True, stop), "fmi2SetupExperiment");
    check(enter(c), "fmi2EnterInitializationMode");
    for (i = 0; i < args.nstarts; i++) {
        const HostArg *s = &args.starts[i];
        fmi2ValueReference vr = s->vr;
        if (s->kind == 'r') {
            fmi2Real v = atof(s->text);
            check(setReal(c, &vr, 1, &v), "fmi2SetReal");
        } else if (s->kind == 's') {
            fmi2String v = s->text;
            check(setString(c, &vr, 1, &v), "fmi2SetString");
        } else {
            int v = atoi(s->text);
            check(s->kind == 'i' ? setInteger(c, &vr, 1, &v) : setBoolean(c, &vr, 1, &v),
                  "fmi2SetInteger/Boolean");
        }
    }
    check(exit_init(c), "fmi2ExitInitializationMode");

    out = fopen(argv[6], "w");
    if (!out) return 1;
    write_header(out, &args);
    n = lround(stop / step);
    for (k = 0;; k++) {
        double t = k * step;
        fprintf(out, "%.17g", t);
        for (i = 0; i < args.ncolumns; i++) {
            fmi2ValueReference vr = args.columns[i].vr;
            if (args.columns[i].kind == 'r') {
                fmi2Real v;
                check(getReal(c, &vr, 1, &v), "fmi2GetReal");
                fprintf(out, ",%.17g", v);
            } else {
                fmi2Integer v;
                check(args.columns[i].kind == 'i' ? getInteger(c, &vr, 1, &v)
                                                  : getBoolean(c, &vr, 1, &v), "fmi2GetInteger");
                fprintf(out, ",%d", v);
            }
        }
        fputc('\n', out);
        if (k == n) break;
        fmi2Status status = doStep(c, t, step, fmi2True);
        if (status == fmi2Discard) {
            fmi2Boolean stopped = fmi2False;
            if (booleanStatus(c, fmi2Terminated, &stopped) == fmi2OK && stopped) {
                n = k + 1;  /* record the step's end, then end normally */
                continue;
            }
        }
        check(status, "fmi2DoStep");
    }
    fclose(out);
    check(terminate(c), "fmi2Terminate");
    freeInstance(c);
    if (!keep) dlclose(lib);
    return 0;
}

int main(int argc, char **argv) { return run_each(argc, argv, run); }
