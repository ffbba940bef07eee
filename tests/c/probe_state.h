/* The probes' FMU state, for FMI 2.0 and 3.0 alike: a malloc'ed copy of their Numbers. Each
 * function returns 0 on success, which the FMU turns into its own OK status. Include this
 * after the probe's Numbers type. */
#include <stdlib.h>
#include <string.h>

static int state_get(void **st, const Numbers *now) {
    Numbers *copy = *st ? (Numbers *)*st : malloc(sizeof(Numbers));
    if (!copy) return 1;
    *copy = *now;
    *st = copy;
    return 0;
}

static void state_free(void **st) {
    free(*st);
    *st = NULL;
}

static int state_serialize(const void *st, unsigned char *out, size_t n) {
    if (n != sizeof(Numbers)) return 1;
    memcpy(out, st, n);
    return 0;
}

static int state_deserialize(const unsigned char *in, size_t n, void **st) {
    Numbers *copy;
    if (n != sizeof(Numbers)) return 1;
    copy = malloc(sizeof(Numbers));
    if (!copy) return 1;
    memcpy(copy, in, n);
    *st = copy;
    return 0;
}
