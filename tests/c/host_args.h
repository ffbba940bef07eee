/* What the tests' two C hosts (FMI 2.0 and FMI 3.0) share: their command-line arguments.
 *   r:VR=VALUE  i:VR=VALUE  b:VR=0|1  s:VR=TEXT   a start value (set in Initialization Mode)
 *   out:r:VR:NAME  out:i:VR:NAME  out:b:VR:NAME    a column of OUT.csv
 * and "--" between the argument lists of several FMUs that one process runs in turn.
 */
#ifndef HOST_ARGS_H
#define HOST_ARGS_H

#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#define MAX_ARGS 256

typedef struct {
    char kind;          /* r, i, b or s */
    unsigned int vr;
    const char *text;   /* a start value's text, or a column's name */
} HostArg;

typedef struct {
    HostArg starts[MAX_ARGS], columns[MAX_ARGS];
    int nstarts, ncolumns;
} HostArgs;

/* 0, or 2 for a bad argument (the hosts' exit code for bad arguments). */
static int parse_host_args(int argc, char **argv, int first, HostArgs *a) {
    int i;
    a->nstarts = a->ncolumns = 0;
    for (i = first; i < argc; i++) {
        const char *arg = argv[i];
        int column = !strncmp(arg, "out:", 4);
        const char *spec = column ? arg + 4 : arg;
        const char *sep = strchr(spec + 2, column ? ':' : '=');
        HostArg *h;
        if (!strchr("ribs", spec[0]) || spec[1] != ':' || !sep) return 2;
        if ((column ? a->ncolumns : a->nstarts) == MAX_ARGS) return 2;
        h = column ? &a->columns[a->ncolumns++] : &a->starts[a->nstarts++];
        h->kind = spec[0];
        h->vr = (unsigned int)strtoul(spec + 2, NULL, 10);
        h->text = sep + 1;
    }
    return 0;
}

static void write_header(FILE *out, const HostArgs *a) {
    int i;
    fprintf(out, "time");
    for (i = 0; i < a->ncolumns; i++) fprintf(out, ",%s", a->columns[i].text);
    fputc('\n', out);
}

/* Run each "--"-separated argument list with run() (its argv[0] is the program or the "--"),
 * in order, in this process; stops at the first that does not return 0. With more than one,
 * run() keeps each FMU loaded (keep = 1), as a master that holds them all does: every
 * binary is then still loaded when the process exits. */
static int run_each(int argc, char **argv, int (*run)(int, char **, int)) {
    int start = 0, i, rc, keep = 0;
    for (i = 1; i < argc; i++) keep |= !strcmp(argv[i], "--");
    for (i = 1; i <= argc; i++) {
        if (i < argc && strcmp(argv[i], "--")) continue;
        rc = run(i - start, argv + start, keep);
        if (rc) return rc;
        start = i;
    }
    return 0;
}

#endif
