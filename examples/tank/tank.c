/* tank: a one-state FMI 2.0 Co-Simulation FMU written by hand in C, as any
 * tool outside this project might deliver one. `cargo xtask example-fmu`
 * compiles it and packages it with modelDescription.xml as models/tank.fmu.
 *
 * A leaky tank: volume x (m3), inflow u (m3/s, 0..2), outflow k x:
 *     dx/dt = u - k x
 * integrated with explicit Euler in ceil(h/dt) equal substeps per
 * fmi2DoStep(t, h). The start volume is the parameter x_start, so a host can
 * start the tank anywhere before initialisation (what qimpc's receding mode
 * needs for df/dx). Every entry point checks its arguments and says what is
 * wrong through the logger.
 */
#include <math.h>
#include <stdlib.h>
#include <string.h>

/* The FMI 2.0 types (fmi2TypesPlatform.h, fmi2FunctionTypes.h). */
typedef void *fmi2Component;
typedef void *fmi2ComponentEnvironment;
typedef void *fmi2FMUstate;
typedef unsigned int fmi2ValueReference;
typedef double fmi2Real;
typedef int fmi2Integer;
typedef int fmi2Boolean;
typedef char fmi2Char;
typedef const fmi2Char *fmi2String;
typedef char fmi2Byte;
typedef enum { fmi2OK, fmi2Warning, fmi2Discard, fmi2Error, fmi2Fatal, fmi2Pending } fmi2Status;
typedef enum { fmi2ModelExchange, fmi2CoSimulation } fmi2Type;
typedef enum { fmi2DoStepStatus, fmi2PendingStatus, fmi2LastSuccessfulTime, fmi2Terminated } fmi2StatusKind;
typedef void (*fmi2CallbackLogger)(fmi2ComponentEnvironment, fmi2String, fmi2Status, fmi2String, fmi2String, ...);
typedef struct {
    fmi2CallbackLogger logger;
    void *(*allocateMemory)(size_t, size_t);
    void (*freeMemory)(void *);
    void (*stepFinished)(fmi2ComponentEnvironment, fmi2Status);
    fmi2ComponentEnvironment componentEnvironment;
} fmi2CallbackFunctions;

#define EXPORT __attribute__((visibility("default")))
#define GUID "{3f6b2a1e-5c0d-4e8a-9b7f-7a2c1f0e0001}"

/* Value references, as in modelDescription.xml. */
enum { VR_X, VR_U, VR_K, VR_X_START, VR_DT, N_REALS };

/* Everything that is saved and restored with an FMU state. */
typedef struct {
    double r[N_REALS];
    double time;
} Vars;

typedef struct {
    Vars v;
    fmi2CallbackFunctions cb;
    char name[64];
} Tank;

static void say(Tank *c, fmi2Status status, const char *message) {
    if (c->cb.logger)
        c->cb.logger(c->cb.componentEnvironment, c->name, status,
                     status == fmi2OK ? "logAll" : "logStatusError", "%s", message);
}

static void defaults(Vars *v) {
    v->r[VR_K] = 0.5;
    v->r[VR_X_START] = 0.5;
    v->r[VR_DT] = 0.01;
    v->r[VR_U] = 0.0;
    v->r[VR_X] = v->r[VR_X_START];
    v->time = 0.0;
}

/* The common checks of a get/set call. */
static int bad_call(Tank *c, const fmi2ValueReference vr[], size_t n, const void *values, const char *fn) {
    if (c == NULL) return 1;
    if (n > 0 && (vr == NULL || values == NULL)) {
        say(c, fmi2Error, fn);
        return 1;
    }
    return 0;
}

EXPORT const char *fmi2GetTypesPlatform(void) { return "default"; }
EXPORT const char *fmi2GetVersion(void) { return "2.0"; }

EXPORT fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean on, size_t n, const fmi2String cats[]) {
    (void)on; (void)n; (void)cats;
    return c ? fmi2OK : fmi2Error;
}

EXPORT fmi2Component fmi2Instantiate(fmi2String name, fmi2Type type, fmi2String guid, fmi2String location,
                                     const fmi2CallbackFunctions *cb, fmi2Boolean visible, fmi2Boolean logging) {
    Tank *c;
    (void)location; (void)visible; (void)logging;
    if (cb == NULL || cb->logger == NULL) return NULL;
    if (type != fmi2CoSimulation) {
        cb->logger(cb->componentEnvironment, name, fmi2Error, "logStatusError",
                   "fmi2Instantiate: tank is a Co-Simulation FMU only");
        return NULL;
    }
    if (guid == NULL || strcmp(guid, GUID) != 0) {
        cb->logger(cb->componentEnvironment, name, fmi2Error, "logStatusError",
                   "fmi2Instantiate: GUID %s is not tank's " GUID, guid ? guid : "(null)");
        return NULL;
    }
    c = (Tank *)calloc(1, sizeof *c);
    if (c == NULL) return NULL;
    c->cb = *cb;
    strncpy(c->name, name ? name : "tank", sizeof c->name - 1);
    defaults(&c->v);
    return c;
}

EXPORT void fmi2FreeInstance(fmi2Component c) { free(c); }

EXPORT fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean td, fmi2Real tol, fmi2Real start, fmi2Boolean sd,
                                      fmi2Real stop) {
    (void)td; (void)tol; (void)sd; (void)stop;
    if (c == NULL) return fmi2Error;
    ((Tank *)c)->v.time = start;
    return fmi2OK;
}

EXPORT fmi2Status fmi2EnterInitializationMode(fmi2Component c) { return c ? fmi2OK : fmi2Error; }

EXPORT fmi2Status fmi2ExitInitializationMode(fmi2Component c) {
    Tank *t = (Tank *)c;
    if (t == NULL) return fmi2Error;
    t->v.r[VR_X] = t->v.r[VR_X_START];
    return fmi2OK;
}

EXPORT fmi2Status fmi2Terminate(fmi2Component c) { return c ? fmi2OK : fmi2Error; }

EXPORT fmi2Status fmi2Reset(fmi2Component c) {
    if (c == NULL) return fmi2Error;
    defaults(&((Tank *)c)->v);
    return fmi2OK;
}

EXPORT fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Real value[]) {
    Tank *t = (Tank *)c;
    size_t j;
    if (bad_call(t, vr, n, value, "fmi2GetReal: null argument")) return fmi2Error;
    for (j = 0; j < n; j++) {
        if (vr[j] >= N_REALS) {
            say(t, fmi2Error, "fmi2GetReal: unknown value reference");
            return fmi2Error;
        }
        value[j] = t->v.r[vr[j]];
    }
    return fmi2OK;
}

EXPORT fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Real value[]) {
    Tank *t = (Tank *)c;
    size_t j;
    if (bad_call(t, vr, n, value, "fmi2SetReal: null argument")) return fmi2Error;
    for (j = 0; j < n; j++) {
        if (vr[j] == VR_X || vr[j] >= N_REALS) {
            say(t, fmi2Error, "fmi2SetReal: not a settable Real (x is an output)");
            return fmi2Error;
        }
        if (!isfinite(value[j]) || (vr[j] == VR_DT && value[j] <= 0.0)) {
            say(t, fmi2Error, "fmi2SetReal: value not finite (or dt <= 0)");
            return fmi2Error;
        }
    }
    for (j = 0; j < n; j++) t->v.r[vr[j]] = value[j];
    return fmi2OK;
}

/* tank has no Integer, Boolean or String variables. */
static fmi2Status none(fmi2Component c, size_t n, const char *fn) {
    if (c == NULL) return fmi2Error;
    if (n == 0) return fmi2OK;
    say((Tank *)c, fmi2Error, fn);
    return fmi2Error;
}
EXPORT fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Integer v[]) {
    (void)vr; (void)v;
    return none(c, n, "fmi2GetInteger: tank has no Integer variables");
}
EXPORT fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Integer v[]) {
    (void)vr; (void)v;
    return none(c, n, "fmi2SetInteger: tank has no Integer variables");
}
EXPORT fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Boolean v[]) {
    (void)vr; (void)v;
    return none(c, n, "fmi2GetBoolean: tank has no Boolean variables");
}
EXPORT fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Boolean v[]) {
    (void)vr; (void)v;
    return none(c, n, "fmi2SetBoolean: tank has no Boolean variables");
}
EXPORT fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2String v[]) {
    (void)vr; (void)v;
    return none(c, n, "fmi2GetString: tank has no String variables");
}
EXPORT fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2String v[]) {
    (void)vr; (void)v;
    return none(c, n, "fmi2SetString: tank has no String variables");
}

EXPORT fmi2Status fmi2DoStep(fmi2Component c, fmi2Real t, fmi2Real h, fmi2Boolean no_prior) {
    Tank *tank = (Tank *)c;
    double *r, dt, x;
    long k, substeps;
    (void)no_prior;
    if (tank == NULL) return fmi2Error;
    if (!(h > 0.0) || !isfinite(t) || !isfinite(h)) {
        say(tank, fmi2Error, "fmi2DoStep: the step size must be positive and finite");
        return fmi2Error;
    }
    r = tank->v.r;
    /* ceil(h/dt) equal substeps, tolerating rounding in h/dt. */
    substeps = (long)ceil(h / r[VR_DT] - 1e-9);
    if (substeps < 1) substeps = 1;
    dt = h / (double)substeps;
    x = r[VR_X];
    for (k = 0; k < substeps; k++) x += dt * (r[VR_U] - r[VR_K] * x);
    if (!isfinite(x)) {
        say(tank, fmi2Error, "fmi2DoStep: the volume x is not finite");
        return fmi2Error;
    }
    r[VR_X] = x;
    tank->v.time = t + h;
    return fmi2OK;
}

EXPORT fmi2Status fmi2CancelStep(fmi2Component c) { return none(c, 1, "fmi2CancelStep: steps are synchronous"); }

/* FMU states: a copy of Vars. */
EXPORT fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *s) {
    if (c == NULL || s == NULL) return fmi2Error;
    if (*s == NULL) *s = malloc(sizeof(Vars));
    if (*s == NULL) return fmi2Error;
    memcpy(*s, &((Tank *)c)->v, sizeof(Vars));
    return fmi2OK;
}
EXPORT fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate s) {
    if (c == NULL || s == NULL) return fmi2Error;
    memcpy(&((Tank *)c)->v, s, sizeof(Vars));
    return fmi2OK;
}
EXPORT fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *s) {
    if (c == NULL || s == NULL) return fmi2Error;
    free(*s);
    *s = NULL;
    return fmi2OK;
}
EXPORT fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate s, size_t *size) {
    if (c == NULL || s == NULL || size == NULL) return fmi2Error;
    *size = sizeof(Vars);
    return fmi2OK;
}
EXPORT fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate s, fmi2Byte bytes[], size_t size) {
    if (c == NULL || s == NULL || bytes == NULL || size != sizeof(Vars)) return fmi2Error;
    memcpy(bytes, s, sizeof(Vars));
    return fmi2OK;
}
EXPORT fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte bytes[], size_t size, fmi2FMUstate *s) {
    if (c == NULL || bytes == NULL || s == NULL) return fmi2Error;
    if (size != sizeof(Vars)) {
        say((Tank *)c, fmi2Error, "fmi2DeSerializeFMUstate: wrong size, not a tank state");
        return fmi2Error;
    }
    *s = malloc(sizeof(Vars));
    if (*s == NULL) return fmi2Error;
    memcpy(*s, bytes, sizeof(Vars));
    return fmi2OK;
}

/* Not provided (the capability flags say so). */
EXPORT fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference u[], size_t nu,
                                               const fmi2ValueReference z[], size_t nz, const fmi2Real du[],
                                               fmi2Real dz[]) {
    (void)u; (void)nu; (void)z; (void)nz; (void)du; (void)dz;
    return none(c, 1, "fmi2GetDirectionalDerivative: not provided");
}
EXPORT fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                                              const fmi2Integer order[], const fmi2Real v[]) {
    (void)vr; (void)n; (void)order; (void)v;
    return none(c, 1, "fmi2SetRealInputDerivatives: not provided");
}
EXPORT fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                                               const fmi2Integer order[], fmi2Real v[]) {
    (void)vr; (void)n; (void)order; (void)v;
    return none(c, 1, "fmi2GetRealOutputDerivatives: not provided");
}
EXPORT fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind s, fmi2Status *value) {
    (void)s; (void)value;
    return c ? fmi2Discard : fmi2Error;
}
EXPORT fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind s, fmi2Real *value) {
    if (c == NULL || value == NULL) return fmi2Error;
    if (s != fmi2LastSuccessfulTime) return fmi2Discard;
    *value = ((Tank *)c)->v.time;
    return fmi2OK;
}
EXPORT fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind s, fmi2Integer *value) {
    (void)s; (void)value;
    return c ? fmi2Discard : fmi2Error;
}
EXPORT fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind s, fmi2Boolean *value) {
    if (c == NULL || value == NULL) return fmi2Error;
    if (s != fmi2Terminated) return fmi2Discard;
    *value = 0;
    return fmi2OK;
}
EXPORT fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind s, fmi2String *value) {
    (void)s; (void)value;
    return c ? fmi2Discard : fmi2Error;
}
