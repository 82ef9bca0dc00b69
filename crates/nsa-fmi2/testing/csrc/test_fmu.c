/* A small FMI 2.0 co-simulation FMU in plain C, for the importer's and the master's tests and
 * benchmarks (built by nsa_fmi2::import::fixture). It is a scalar linear block
 *     dx/dt = a x + b u,   y = c x + d u
 * advanced exactly over each communication step (x(t+h) = e^{ah} x + (e^{ah}-1)/a b u).
 * With d != 0 the output depends directly on the input (direct feedthrough).
 * Written against the FMI 2.0 signatures with plain C types, so no FMI header is needed.
 *
 * Real vrs: 0 u (input), 1 y (output), 2 a, 3 b, 4 c, 5 d, 6 x0, 7 discard_after (parameters),
 *           8 x (local state)
 * Integer vr 0: steps (output, number of completed DoSteps)
 * Boolean vr 0: flag (parameter)     String vr 0: label (parameter)
 *
 * Compile-time options: FMU_GUID (string, required), OMIT_CANCEL_STEP (drop fmi2CancelStep),
 * P_A, P_B, P_C, P_D, P_X0 (start values). */
#include <math.h>
#include <stdarg.h>
#include <stdlib.h>
#include <string.h>

#ifndef FMU_GUID
#error "FMU_GUID must be defined"
#endif

/* Start values of a, b, c, d, x0 (must match the modelDescription.xml the builder writes). */
#ifndef P_A
#define P_A 0.0
#endif
#ifndef P_B
#define P_B 1.0
#endif
#ifndef P_C
#define P_C 1.0
#endif
#ifndef P_D
#define P_D 0.0
#endif
#ifndef P_X0
#define P_X0 0.0
#endif

#define EXPORT __attribute__((visibility("default")))

typedef enum { OK = 0, WARNING, DISCARD, ERROR, FATAL, PENDING } status_t;
typedef void (*logger_t)(void *, const char *, int, const char *, const char *, ...);
typedef struct {
    logger_t logger;
    void *(*alloc)(size_t, size_t);
    void (*free)(void *);
    void (*step_finished)(void *, int);
    void *env;
} callbacks_t;

#define NREAL 9
typedef struct {
    double r[NREAL];
    int steps;
    int flag;
    char label[256];
    double time;
    double last_ok;
    int initialized;
} data_t;

typedef struct {
    data_t d;
    callbacks_t cb;
    char name[128];
    int logging;
} comp_t;

#define LOG(c, st, ...)                                                            \
    do {                                                                           \
        if ((c)->cb.logger && ((c)->logging || (st) >= ERROR))                     \
            (c)->cb.logger((c)->cb.env, (c)->name, (st), "logAll", __VA_ARGS__);  \
    } while (0)

EXPORT const char *fmi2GetTypesPlatform(void) { return "default"; }
EXPORT const char *fmi2GetVersion(void) { return "2.0"; }

EXPORT int fmi2SetDebugLogging(void *c, int on, size_t n, const char *const *cats) {
    (void)n; (void)cats;
    ((comp_t *)c)->logging = on;
    return OK;
}

static void set_defaults(data_t *d) {
    memset(d, 0, sizeof *d);
    d->r[2] = P_A; d->r[3] = P_B; d->r[4] = P_C; d->r[5] = P_D; d->r[6] = P_X0;
    d->r[7] = 1e300;
    strcpy(d->label, "none");
}

EXPORT void *fmi2Instantiate(const char *name, int type, const char *guid, const char *res,
                             const callbacks_t *cb, int visible, int logging) {
    (void)res; (void)visible;
    if (cb == NULL || name == NULL) return NULL;
    if (type != 1) {
        if (cb->logger) cb->logger(cb->env, name, ERROR, "logAll", "only co-simulation is supported");
        return NULL;
    }
    if (guid == NULL || strcmp(guid, FMU_GUID) != 0) {
        if (cb->logger)
            cb->logger(cb->env, name, ERROR, "logAll", "wrong GUID %s, expected %s",
                       guid ? guid : "(null)", FMU_GUID);
        return NULL;
    }
    comp_t *c = (comp_t *)calloc(1, sizeof(comp_t));
    if (!c) return NULL;
    c->cb = *cb;
    strncpy(c->name, name, sizeof c->name - 1);
    c->logging = logging;
    set_defaults(&c->d);
    LOG(c, OK, "instantiated '%s' (GUID %s)", name, guid);
    return c;
}

EXPORT void fmi2FreeInstance(void *c) { free(c); }

EXPORT int fmi2SetupExperiment(void *cv, int tol_def, double tol, double start, int stop_def,
                               double stop) {
    comp_t *c = (comp_t *)cv;
    (void)tol_def; (void)tol; (void)stop_def; (void)stop;
    c->d.time = start;
    c->d.last_ok = start;
    return OK;
}

EXPORT int fmi2EnterInitializationMode(void *c) { (void)c; return OK; }
EXPORT int fmi2ExitInitializationMode(void *cv) {
    comp_t *c = (comp_t *)cv;
    c->d.r[8] = c->d.r[6];
    c->d.initialized = 1;
    return OK;
}
EXPORT int fmi2Terminate(void *c) { (void)c; return OK; }
EXPORT int fmi2Reset(void *cv) {
    comp_t *c = (comp_t *)cv;
    set_defaults(&c->d);
    return OK;
}

static double output_y(const data_t *d) { return d->r[4] * d->r[8] + d->r[5] * d->r[0]; }

EXPORT int fmi2GetReal(void *cv, const unsigned *vr, size_t n, double *v) {
    comp_t *c = (comp_t *)cv;
    for (size_t i = 0; i < n; i++) {
        if (vr[i] >= NREAL) { LOG(c, ERROR, "fmi2GetReal: unknown value reference %u", vr[i]); return ERROR; }
        if (vr[i] == 8 && !c->d.initialized) v[i] = c->d.r[6];
        else v[i] = vr[i] == 1 ? output_y(&c->d) : c->d.r[vr[i]];
    }
    return OK;
}
EXPORT int fmi2SetReal(void *cv, const unsigned *vr, size_t n, const double *v) {
    comp_t *c = (comp_t *)cv;
    for (size_t i = 0; i < n; i++) {
        if (vr[i] >= NREAL || vr[i] == 1 || vr[i] == 8) {
            LOG(c, ERROR, "fmi2SetReal: value reference %u cannot be set", vr[i]);
            return ERROR;
        }
        c->d.r[vr[i]] = v[i];
    }
    return OK;
}
EXPORT int fmi2GetInteger(void *cv, const unsigned *vr, size_t n, int *v) {
    comp_t *c = (comp_t *)cv;
    for (size_t i = 0; i < n; i++) {
        if (vr[i] != 0) { LOG(c, ERROR, "fmi2GetInteger: unknown value reference %u", vr[i]); return ERROR; }
        v[i] = c->d.steps;
    }
    return OK;
}
EXPORT int fmi2SetInteger(void *cv, const unsigned *vr, size_t n, const int *v) {
    comp_t *c = (comp_t *)cv;
    (void)vr; (void)v;
    if (n == 0) return OK;
    LOG(c, ERROR, "fmi2SetInteger: steps is an output");
    return ERROR;
}
EXPORT int fmi2GetBoolean(void *cv, const unsigned *vr, size_t n, int *v) {
    comp_t *c = (comp_t *)cv;
    for (size_t i = 0; i < n; i++) {
        if (vr[i] != 0) return ERROR;
        v[i] = c->d.flag;
    }
    return OK;
}
EXPORT int fmi2SetBoolean(void *cv, const unsigned *vr, size_t n, const int *v) {
    comp_t *c = (comp_t *)cv;
    for (size_t i = 0; i < n; i++) {
        if (vr[i] != 0) return ERROR;
        c->d.flag = v[i] != 0;
    }
    return OK;
}
EXPORT int fmi2GetString(void *cv, const unsigned *vr, size_t n, const char **v) {
    comp_t *c = (comp_t *)cv;
    for (size_t i = 0; i < n; i++) {
        if (vr[i] != 0) return ERROR;
        v[i] = c->d.label;
    }
    return OK;
}
EXPORT int fmi2SetString(void *cv, const unsigned *vr, size_t n, const char *const *v) {
    comp_t *c = (comp_t *)cv;
    for (size_t i = 0; i < n; i++) {
        if (vr[i] != 0 || v[i] == NULL) return ERROR;
        strncpy(c->d.label, v[i], sizeof c->d.label - 1);
        c->d.label[sizeof c->d.label - 1] = 0;
    }
    return OK;
}

EXPORT int fmi2GetFMUstate(void *cv, void **state) {
    comp_t *c = (comp_t *)cv;
    if (*state == NULL) {
        *state = malloc(sizeof(data_t));
        if (*state == NULL) return ERROR;
    }
    memcpy(*state, &c->d, sizeof(data_t));
    return OK;
}
EXPORT int fmi2SetFMUstate(void *cv, void *state) {
    comp_t *c = (comp_t *)cv;
    if (state == NULL) return ERROR;
    memcpy(&c->d, state, sizeof(data_t));
    return OK;
}
EXPORT int fmi2FreeFMUstate(void *cv, void **state) {
    (void)cv;
    if (state && *state) { free(*state); *state = NULL; }
    return OK;
}
EXPORT int fmi2SerializedFMUstateSize(void *cv, void *state, size_t *size) {
    (void)cv; (void)state;
    *size = sizeof(data_t);
    return OK;
}
EXPORT int fmi2SerializeFMUstate(void *cv, void *state, char *bytes, size_t size) {
    (void)cv;
    if (size < sizeof(data_t)) return ERROR;
    memcpy(bytes, state, sizeof(data_t));
    return OK;
}
EXPORT int fmi2DeSerializeFMUstate(void *cv, const char *bytes, size_t size, void **state) {
    comp_t *c = (comp_t *)cv;
    if (size != sizeof(data_t)) { LOG(c, ERROR, "serialized state has %zu bytes, expected %zu", size, sizeof(data_t)); return ERROR; }
    if (*state == NULL) *state = malloc(sizeof(data_t));
    if (*state == NULL) return ERROR;
    memcpy(*state, bytes, size);
    return OK;
}
EXPORT int fmi2GetDirectionalDerivative(void *c, const unsigned *a, size_t na, const unsigned *b,
                                        size_t nb, const double *dv, double *df) {
    (void)c; (void)a; (void)na; (void)b; (void)nb; (void)dv; (void)df;
    return ERROR;
}
EXPORT int fmi2SetRealInputDerivatives(void *c, const unsigned *vr, size_t n, const int *o,
                                       const double *v) {
    (void)c; (void)vr; (void)n; (void)o; (void)v;
    return ERROR;
}
EXPORT int fmi2GetRealOutputDerivatives(void *c, const unsigned *vr, size_t n, const int *o,
                                        double *v) {
    (void)c; (void)vr; (void)n; (void)o; (void)v;
    return ERROR;
}

static void advance(data_t *d, double h) {
    double a = d->r[2], bu = d->r[3] * d->r[0];
    if (a == 0.0) {
        d->r[8] += h * bu;
    } else {
        double e = exp(a * h);
        d->r[8] = e * d->r[8] + (e - 1.0) / a * bu;
    }
}

EXPORT int fmi2DoStep(void *cv, double t, double h, int no_prior) {
    comp_t *c = (comp_t *)cv;
    (void)no_prior;
    if (fabs(t - c->d.time) > 1e-12 * (1.0 + fabs(t))) {
        LOG(c, ERROR, "fmi2DoStep: currentCommunicationPoint %.17g != FMU time %.17g", t, c->d.time);
        return ERROR;
    }
    if (h <= 0.0) { LOG(c, ERROR, "fmi2DoStep: step size %g <= 0", h); return ERROR; }
    if (t + h > c->d.r[7]) {
        double part = c->d.r[7] - t;
        if (part > 0.0) { advance(&c->d, part); c->d.time = c->d.r[7]; }
        c->d.last_ok = c->d.time;
        LOG(c, DISCARD, "fmi2DoStep: cannot pass t=%g", c->d.r[7]);
        return DISCARD;
    }
    advance(&c->d, h);
    c->d.time = t + h;
    c->d.last_ok = c->d.time;
    c->d.steps += 1;
#ifdef WARN_EVERY_STEP
    LOG(c, WARNING, "fmi2DoStep: step to t=%g done, with a warning", c->d.time);
    return WARNING;
#else
    return OK;
#endif
}
#ifndef OMIT_CANCEL_STEP
EXPORT int fmi2CancelStep(void *c) { (void)c; return ERROR; }
#endif
EXPORT int fmi2GetStatus(void *c, int k, int *v) { (void)c; (void)k; (void)v; return DISCARD; }
EXPORT int fmi2GetRealStatus(void *cv, int k, double *v) {
    comp_t *c = (comp_t *)cv;
    if (k != 2) return DISCARD;
    *v = c->d.last_ok;
    return OK;
}
EXPORT int fmi2GetIntegerStatus(void *c, int k, int *v) { (void)c; (void)k; (void)v; return DISCARD; }
EXPORT int fmi2GetBooleanStatus(void *c, int k, int *v) {
    (void)c;
    if (k != 3) return DISCARD;
    *v = 0;
    return OK;
}
EXPORT int fmi2GetStringStatus(void *c, int k, const char **v) { (void)c; (void)k; (void)v; return DISCARD; }
