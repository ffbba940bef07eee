/* The FMI 3.0 mode of the tests' C host: dlopen, fmi3InstantiateCoSimulation, a fixed-step
 * loop with fmi3DoStep, CSV out. It knows nothing of lidar-esc.
 *
 * usage: fmi3_host UNZIPDIR MODEL_IDENTIFIER TOKEN STOP STEP OUT.csv [ARG ...]
 *        [-- UNZIPDIR MODEL_IDENTIFIER TOKEN STOP STEP OUT.csv [ARG ...]] ...
 *   ARG  start values and output columns, as host_args.h describes (r is Float64, i Int32);
 *        after each "--" another FMU, run in the same process once the one before has ended
 *        (and all stay loaded)
 * Exit 0 at STOP or when the FMU sets terminateSimulation, 1 on an FMI error, 2 bad arguments.
 */
#include <dlfcn.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi3Functions.h"
#include "host_args.h"
#define GET(name) (name##TYPE *)load(lib, #name)

static void *load(void *lib, const char *name) {
    void *f = dlsym(lib, name);
    if (!f) {
        fprintf(stderr, "fmi3_host: %s missing: %s\n", name, dlerror());
        exit(1);
    }
    return f;
}

static void logger(fmi3InstanceEnvironment env, fmi3Status status, fmi3String category,
                   fmi3String message) {
    fprintf(stderr, "%s (%d): %s\n", category ? category : "", (int)status,
            message ? message : "");
}

static void check(fmi3Status status, const char *what) {
    if (status > fmi3Warning) {
        fprintf(stderr, "fmi3_host: %s returned status %d\n", what, (int)status);
        exit(1);
    }
}

static int run(int argc, char **argv, int keep) {
    char path[4096], resources[4096];
    static HostArgs args;
    int i;
    double stop, step;
    long n, k;
    FILE *out;

    if (argc < 7) {
        fprintf(stderr, "usage: fmi3_host UNZIPDIR MODEL TOKEN STOP STEP OUT.csv [ARG ...]\n");
        return 2;
    }
    if (parse_host_args(argc, argv, 7, &args)) return 2;
    stop = atof(argv[4]);
    step = atof(argv[5]);
    snprintf(path, sizeof path, "%s/binaries/x86_64-linux/%s.so", argv[1], argv[2]);
    snprintf(resources, sizeof resources, "%s/resources/", argv[1]);
    void *lib = dlopen(path, RTLD_NOW | RTLD_LOCAL);
    if (!lib) {
        fprintf(stderr, "fmi3_host: %s\n", dlerror());
        return 1;
    }
    fmi3InstantiateCoSimulationTYPE *instantiate = GET(fmi3InstantiateCoSimulation);
    fmi3EnterInitializationModeTYPE *enter = GET(fmi3EnterInitializationMode);
    fmi3ExitInitializationModeTYPE *exit_init = GET(fmi3ExitInitializationMode);
    fmi3SetFloat64TYPE *setFloat64 = GET(fmi3SetFloat64);
    fmi3SetInt32TYPE *setInt32 = GET(fmi3SetInt32);
    fmi3SetBooleanTYPE *setBoolean = GET(fmi3SetBoolean);
    fmi3SetStringTYPE *setString = GET(fmi3SetString);
    fmi3GetFloat64TYPE *getFloat64 = GET(fmi3GetFloat64);
    fmi3GetInt32TYPE *getInt32 = GET(fmi3GetInt32);
    fmi3GetBooleanTYPE *getBoolean = GET(fmi3GetBoolean);
    fmi3DoStepTYPE *doStep = GET(fmi3DoStep);
    fmi3TerminateTYPE *terminate = GET(fmi3Terminate);
    fmi3FreeInstanceTYPE *freeInstance = GET(fmi3FreeInstance);

    fmi3Instance c = instantiate("host", argv[3], resources, fmi3False, fmi3True, fmi3False,
                                 fmi3False, NULL, 0, NULL, logger, NULL);
    if (!c) {
        fprintf(stderr, "fmi3_host: fmi3InstantiateCoSimulation failed\n");
        return 1;
    }
    check(enter(c, fmi3False, 0.0, 0.0, fmi3True, stop), "fmi3EnterInitializationMode");
    for (i = 0; i < args.nstarts; i++) {
        const HostArg *s = &args.starts[i];
        fmi3ValueReference vr = s->vr;
        if (s->kind == 'r') {
            fmi3Float64 v = atof(s->text);
            check(setFloat64(c, &vr, 1, &v, 1), "fmi3SetFloat64");
        } else if (s->kind == 'i') {
            fmi3Int32 v = atoi(s->text);
            check(setInt32(c, &vr, 1, &v, 1), "fmi3SetInt32");
        } else if (s->kind == 'b') {
            fmi3Boolean v = atoi(s->text) ? fmi3True : fmi3False;
            check(setBoolean(c, &vr, 1, &v, 1), "fmi3SetBoolean");
        } else {
            fmi3String v = s->text;
            check(setString(c, &vr, 1, &v, 1), "fmi3SetString");
        }
    }
    check(exit_init(c), "fmi3ExitInitializationMode");

    out = fopen(argv[6], "w");
    if (!out) return 1;
    write_header(out, &args);
    n = lround(stop / step);
    for (k = 0;; k++) {
        double t = k * step;
        fprintf(out, "%.17g", t);
        for (i = 0; i < args.ncolumns; i++) {
            fmi3ValueReference vr = args.columns[i].vr;
            if (args.columns[i].kind == 'r') {
                fmi3Float64 v;
                check(getFloat64(c, &vr, 1, &v, 1), "fmi3GetFloat64");
                fprintf(out, ",%.17g", v);
            } else if (args.columns[i].kind == 'i') {
                fmi3Int32 v;
                check(getInt32(c, &vr, 1, &v, 1), "fmi3GetInt32");
                fprintf(out, ",%d", v);
            } else {
                fmi3Boolean v;
                check(getBoolean(c, &vr, 1, &v, 1), "fmi3GetBoolean");
                fprintf(out, ",%d", v ? 1 : 0);
            }
        }
        fputc('\n', out);
        if (k == n) break;
        fmi3Boolean event = fmi3False, stopped = fmi3False, early = fmi3False;
        fmi3Float64 last = 0.0;
        check(doStep(c, t, step, fmi3True, &event, &stopped, &early, &last), "fmi3DoStep");
        if (stopped) n = k + 1;  /* record the step's end, then end normally */
    }
    fclose(out);
    check(terminate(c), "fmi3Terminate");
    freeInstance(c);
    if (!keep) dlclose(lib);
    return 0;
}

int main(int argc, char **argv) { return run_each(argc, argv, run); }
