/* The q = 2 Lur'e test FMU of cosync (tests/fmus/, built by scripts/build-test-fmus.sh;
 * issue #17: FMU plants with q outputs). The plant of topologies/mimo-theorem1.toml:
 *
 *   der(x) = A x + B (-phi(C x) + u + d),   y = C x,   phi(tau) = c3 tau^3 + c1 tau per channel,
 *   A = [[0, 1, 0, 0], [-1, 0, 0, 0.5], [0, 0, 0, 2], [0, -0.5, -2, 0]],
 *   B = [[0, 0], [1, 0], [0, 0], [0, 1]],  C = [[0, 1, 0, 0], [0, 0, 0, 1]],
 *   c3 = 0.3333333333333333, c1 = -1 (real parameters `c3`, `c1`),
 *
 * with inputs u1, u2, d1, d2 and outputs y1, y2, computed with exactly the operations, in the
 * same order, of cosync_core::models::Plant::Lure's derivative_q and output_into (every
 * product of a matrix row, zeros included), so that a run with this FMU (compiled with -O2
 * -ffp-contract=off: no fused multiply-add) is bit for bit the run with the built-in plant.
 *   -DFMI3      FMI 3.0 Model Exchange (else FMI 2.0 Model Exchange)
 * The few FMI declarations needed are written here, following the FMI 2.0 / 3.0 standards'
 * C signatures; only the functions a Model Exchange importer without events calls.
 */
#include <stddef.h>
#include <stdlib.h>
#include <string.h>

#define EXPORT __attribute__((visibility("default")))
#define N 4
#define Q 2

/* Value references: states 1..4, derivatives 5..8, u 9..10, d 11..12, y 13..14, c3, c1. */
enum { VR_X = 1, VR_DX = 5, VR_U = 9, VR_D = 11, VR_Y = 13, VR_C3 = 15, VR_C1 = 16, VR_MAX = 16 };

static const double A[N * N] = {0.0, 1.0, 0.0, 0.0, -1.0, 0.0, 0.0, 0.5,
                                0.0, 0.0, 0.0, 2.0, 0.0, -0.5, -2.0, 0.0};
static const double B[N * Q] = {0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0};
static const double C[Q * N] = {0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0};

typedef struct {
    double v[VR_MAX + 1];
    double time;
} Model;

static void reset(Model *m) {
    memset(m, 0, sizeof *m);
    m->v[VR_X] = 1.0;
    m->v[VR_X + 2] = -1.0;
    m->v[VR_C3] = 0.3333333333333333;
    m->v[VR_C1] = -1.0;
}

/* cosync_core's `dot`: acc = 0, acc += a[i] * b[i] in index order. */
static double dot(const double *a, const double *b) {
    double acc = 0.0;
    for (int i = 0; i < N; i++) acc += a[i] * b[i];
    return acc;
}

static void field(const Model *m, const double *x, double *dx) {
    double drive[Q];
    double c3 = m->v[VR_C3], c1 = m->v[VR_C1];
    for (int k = 0; k < Q; k++) {
        double tau = dot(&C[k * N], x);
        double phi = c3 * tau * tau * tau + c1 * tau;
        drive[k] = -phi + m->v[VR_U + k] + m->v[VR_D + k];
    }
    for (int r = 0; r < N; r++) {
        const double *brow = &B[r * Q];
        double acc = brow[0] * drive[0];
        for (int k = 1; k < Q; k++) acc += brow[k] * drive[k];
        dx[r] = dot(&A[r * N], x) + acc;
    }
}

static int get(Model *m, unsigned vr, double *value) {
    if (vr == 0) { /* time, FMI 3.0's independent variable */
        *value = m->time;
        return 0;
    }
    if (vr > VR_MAX) return 1;
    if (vr >= VR_DX && vr < VR_DX + N) {
        double dx[N];
        field(m, &m->v[VR_X], dx);
        *value = dx[vr - VR_DX];
    } else if (vr >= VR_Y && vr < VR_Y + Q) {
        *value = dot(&C[(vr - VR_Y) * N], &m->v[VR_X]);
    } else {
        *value = m->v[vr];
    }
    return 0;
}

static int set(Model *m, unsigned vr, double value) {
    if (vr < 1 || vr > VR_MAX || (vr >= VR_DX && vr < VR_DX + N) || (vr >= VR_Y && vr < VR_Y + Q))
        return 1;
    m->v[vr] = value;
    return 0;
}

static int set_states(Model *m, const double *x, size_t n) {
    if (n != N) return 1;
    for (int i = 0; i < N; i++) m->v[VR_X + i] = x[i];
    return 0;
}

static int get_states(const Model *m, double *x, size_t n) {
    if (n != N) return 1;
    for (int i = 0; i < N; i++) x[i] = m->v[VR_X + i];
    return 0;
}

static int derivatives(const Model *m, double *dx, size_t n) {
    if (n != N) return 1;
    field(m, &m->v[VR_X], dx);
    return 0;
}

static Model *create(const char *token) {
    if (token == NULL || strcmp(token, GUID) != 0) return NULL;
    Model *m = malloc(sizeof *m);
    if (m) reset(m);
    return m;
}

#ifndef FMI3
/* ---------------------------------------------------------------- FMI 2.0 */
typedef void *fmi2Component;
typedef unsigned int fmi2ValueReference;
typedef int fmi2Boolean;
typedef enum { fmi2OK, fmi2Warning, fmi2Discard, fmi2Error, fmi2Fatal, fmi2Pending } fmi2Status;
typedef enum { fmi2ModelExchange, fmi2CoSimulation } fmi2Type;
typedef struct {
    fmi2Boolean newDiscreteStatesNeeded, terminateSimulation, nominalsOfContinuousStatesChanged,
        valuesOfContinuousStatesChanged, nextEventTimeDefined;
    double nextEventTime;
} fmi2EventInfo;

EXPORT const char *fmi2GetTypesPlatform(void) { return "default"; }
EXPORT const char *fmi2GetVersion(void) { return "2.0"; }
EXPORT fmi2Component fmi2Instantiate(const char *name, fmi2Type type, const char *guid,
                                     const char *resources, const void *functions,
                                     fmi2Boolean visible, fmi2Boolean logging) {
    (void)name; (void)resources; (void)functions; (void)visible; (void)logging;
    if (type != fmi2ModelExchange) return NULL;
    return create(guid);
}
EXPORT void fmi2FreeInstance(fmi2Component c) { free(c); }
EXPORT fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean tolDefined, double tol,
                                      double start, fmi2Boolean stopDefined, double stop) {
    (void)tolDefined; (void)tol; (void)stopDefined; (void)stop;
    ((Model *)c)->time = start;
    return fmi2OK;
}
EXPORT fmi2Status fmi2EnterInitializationMode(fmi2Component c) { (void)c; return fmi2OK; }
EXPORT fmi2Status fmi2ExitInitializationMode(fmi2Component c) { (void)c; return fmi2OK; }
EXPORT fmi2Status fmi2Terminate(fmi2Component c) { (void)c; return fmi2OK; }
EXPORT fmi2Status fmi2Reset(fmi2Component c) { reset(c); return fmi2OK; }
EXPORT fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n, double value[]) {
    for (size_t i = 0; i < n; i++)
        if (get(c, vr[i], &value[i])) return fmi2Error;
    return fmi2OK;
}
EXPORT fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n, const double value[]) {
    for (size_t i = 0; i < n; i++)
        if (set(c, vr[i], value[i])) return fmi2Error;
    return fmi2OK;
}
EXPORT fmi2Status fmi2NewDiscreteStates(fmi2Component c, fmi2EventInfo *info) {
    (void)c;
    memset(info, 0, sizeof *info);
    return fmi2OK;
}
EXPORT fmi2Status fmi2EnterContinuousTimeMode(fmi2Component c) { (void)c; return fmi2OK; }
EXPORT fmi2Status fmi2SetTime(fmi2Component c, double t) { ((Model *)c)->time = t; return fmi2OK; }
EXPORT fmi2Status fmi2SetContinuousStates(fmi2Component c, const double x[], size_t n) {
    return set_states(c, x, n) ? fmi2Error : fmi2OK;
}
EXPORT fmi2Status fmi2GetContinuousStates(fmi2Component c, double x[], size_t n) {
    return get_states(c, x, n) ? fmi2Error : fmi2OK;
}
EXPORT fmi2Status fmi2GetDerivatives(fmi2Component c, double dx[], size_t n) {
    return derivatives(c, dx, n) ? fmi2Error : fmi2OK;
}
EXPORT fmi2Status fmi2GetEventIndicators(fmi2Component c, double ind[], size_t n) {
    (void)c; (void)ind;
    return n == 0 ? fmi2OK : fmi2Error;
}

#else
/* ---------------------------------------------------------------- FMI 3.0 */
#include <stdbool.h>
#include <stdint.h>
typedef void *fmi3Instance;
typedef uint32_t fmi3ValueReference;
typedef enum { fmi3OK, fmi3Warning, fmi3Discard, fmi3Error, fmi3Fatal } fmi3Status;

EXPORT const char *fmi3GetVersion(void) { return "3.0"; }
EXPORT fmi3Instance fmi3InstantiateModelExchange(const char *name, const char *token,
                                                 const char *resources, bool visible, bool logging,
                                                 void *env, void *log) {
    (void)name; (void)resources; (void)visible; (void)logging; (void)env; (void)log;
    return create(token);
}
EXPORT fmi3Instance fmi3InstantiateCoSimulation(void) { return NULL; }
EXPORT void fmi3FreeInstance(fmi3Instance c) { free(c); }
EXPORT fmi3Status fmi3EnterInitializationMode(fmi3Instance c, bool tolDefined, double tol,
                                              double start, bool stopDefined, double stop) {
    (void)tolDefined; (void)tol; (void)stopDefined; (void)stop;
    ((Model *)c)->time = start;
    return fmi3OK;
}
EXPORT fmi3Status fmi3ExitInitializationMode(fmi3Instance c) { (void)c; return fmi3OK; }
EXPORT fmi3Status fmi3Terminate(fmi3Instance c) { (void)c; return fmi3OK; }
EXPORT fmi3Status fmi3Reset(fmi3Instance c) { reset(c); return fmi3OK; }
EXPORT fmi3Status fmi3GetFloat64(fmi3Instance c, const fmi3ValueReference vr[], size_t n,
                                 double value[], size_t nvalues) {
    if (nvalues != n) return fmi3Error;
    for (size_t i = 0; i < n; i++)
        if (get(c, vr[i], &value[i])) return fmi3Error;
    return fmi3OK;
}
EXPORT fmi3Status fmi3SetFloat64(fmi3Instance c, const fmi3ValueReference vr[], size_t n,
                                 const double value[], size_t nvalues) {
    if (nvalues != n) return fmi3Error;
    for (size_t i = 0; i < n; i++)
        if (set(c, vr[i], value[i])) return fmi3Error;
    return fmi3OK;
}
EXPORT fmi3Status fmi3UpdateDiscreteStates(fmi3Instance c, bool *needUpdate, bool *terminate,
                                           bool *nominalsChanged, bool *valuesChanged,
                                           bool *nextTimeDefined, double *nextTime) {
    (void)c;
    *needUpdate = *terminate = *nominalsChanged = *valuesChanged = *nextTimeDefined = false;
    *nextTime = 0.0;
    return fmi3OK;
}
EXPORT fmi3Status fmi3EnterContinuousTimeMode(fmi3Instance c) { (void)c; return fmi3OK; }
EXPORT fmi3Status fmi3SetTime(fmi3Instance c, double t) { ((Model *)c)->time = t; return fmi3OK; }
EXPORT fmi3Status fmi3SetContinuousStates(fmi3Instance c, const double x[], size_t n) {
    return set_states(c, x, n) ? fmi3Error : fmi3OK;
}
EXPORT fmi3Status fmi3GetContinuousStates(fmi3Instance c, double x[], size_t n) {
    return get_states(c, x, n) ? fmi3Error : fmi3OK;
}
EXPORT fmi3Status fmi3GetContinuousStateDerivatives(fmi3Instance c, double dx[], size_t n) {
    return derivatives(c, dx, n) ? fmi3Error : fmi3OK;
}
EXPORT fmi3Status fmi3GetEventIndicators(fmi3Instance c, double ind[], size_t n) {
    (void)c; (void)ind;
    return n == 0 ? fmi3OK : fmi3Error;
}
EXPORT fmi3Status fmi3GetNumberOfContinuousStates(fmi3Instance c, size_t *n) { (void)c; *n = N; return fmi3OK; }
EXPORT fmi3Status fmi3GetNumberOfEventIndicators(fmi3Instance c, size_t *n) { (void)c; *n = 0; return fmi3OK; }
/* Model Exchange only: the Co-Simulation entry points the loader may bind fail. */
EXPORT fmi3Status fmi3EnterStepMode(void) { return fmi3Error; }
EXPORT fmi3Status fmi3DoStep(void) { return fmi3Error; }
#endif
