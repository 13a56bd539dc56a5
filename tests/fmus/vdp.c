/* The Van der Pol test FMU of cosync (tests/fmus/, built by scripts/build-test-fmus.sh).
 *
 *   der(x1) = x2
 *   der(x2) = -x1 + mu * (x2 - x2*x2*x2/3.0) + u + d
 *   y       = x2
 *
 * exactly the arithmetic, in the same order, of cosync_core::models::Plant::VanDerPol, so that
 * a run with this FMU (compiled with -O2 -ffp-contract=off: no fused multiply-add) is bit for
 * bit the run with the built-in plant. One source for every variant:
 *   -DFMI3      FMI 3.0 (else FMI 2.0)
 *   -DCS        Co-Simulation (else Model Exchange): fmi*DoStep takes one classic RK4 step
 *               of the communication step size with u and d held.
 * Faults for cosync's bad-input tests, from the real parameters `fault` and `fault_time`: at
 * the first derivative evaluation with time >= fault_time, fault = 1 returns an error status,
 * 2 returns NaN derivatives, 3 dereferences a null pointer (segfault).
 *
 * The FMI declarations below are written here, the few this model needs; they follow the FMI
 * 2.0 and 3.0 standards' C signatures (fmi2Functions.h / fmi3Functions.h). Functions a model
 * without events, discrete states or FMU state serialisation does not support are exported
 * as stubs returning an error status, so that importers that bind every function load it.
 */
#include <math.h>
#include <stddef.h>
#include <stdlib.h>
#include <string.h>

#define EXPORT __attribute__((visibility("default")))

enum { VR_X1 = 1, VR_X2 = 2, VR_DX1 = 3, VR_DX2 = 4, VR_U = 5, VR_D = 6, VR_Y = 7,
       VR_MU = 8, VR_FAULT = 9, VR_FAULT_TIME = 10, VR_MAX = 10 };

typedef struct {
    double v[VR_MAX + 1];
    double time;
} Model;

static void reset(Model *m) {
    memset(m, 0, sizeof *m);
    m->v[VR_X1] = 2.0;
    m->v[VR_X2] = 0.0;
    m->v[VR_MU] = 1.0;
    m->v[VR_FAULT_TIME] = INFINITY;
}

/* The built-in plant's expression, operand for operand. */
static void field(const Model *m, const double *x, double *dx) {
    double x1 = x[0], x2 = x[1], nu = m->v[VR_MU], u = m->v[VR_U], d = m->v[VR_D];
    dx[0] = x2;
    dx[1] = -x1 + nu * (x2 - x2 * x2 * x2 / 3.0) + u + d;
}

/* 0 ok, 1 error status; writes der(x1), der(x2) into m. */
static int evaluate(Model *m) {
    double dx[2];
    field(m, &m->v[VR_X1], dx);
    if (m->time >= m->v[VR_FAULT_TIME]) {
        int fault = (int)m->v[VR_FAULT];
        if (fault == 1) return 1;
        if (fault == 2) dx[0] = dx[1] = NAN;
        if (fault == 3) *(volatile int *)0 = 0;
    }
    m->v[VR_DX1] = dx[0];
    m->v[VR_DX2] = dx[1];
    return 0;
}

static int get(Model *m, unsigned vr, double *value) {
    if (vr == 0) { /* time, FMI 3.0's independent variable */
        *value = m->time;
        return 0;
    }
    if (vr > VR_MAX) return 1;
    if (vr == VR_DX1 || vr == VR_DX2) {
        if (evaluate(m)) return 1;
    }
    *value = vr == VR_Y ? m->v[VR_X2] : m->v[vr];
    return 0;
}

static int set(Model *m, unsigned vr, double value) {
    if (vr < 1 || vr > VR_MAX || vr == VR_DX1 || vr == VR_DX2 || vr == VR_Y) return 1;
    m->v[vr] = value;
    return 0;
}

/* One classic RK4 step of size h with the inputs held (Co-Simulation). */
__attribute__((unused)) static int rk4(Model *m, double h) {
    double x[2] = {m->v[VR_X1], m->v[VR_X2]}, k1[2], k2[2], k3[2], k4[2], s[2];
    int i;
    field(m, x, k1);
    for (i = 0; i < 2; i++) s[i] = x[i] + h / 2.0 * k1[i];
    field(m, s, k2);
    for (i = 0; i < 2; i++) s[i] = x[i] + h / 2.0 * k2[i];
    field(m, s, k3);
    for (i = 0; i < 2; i++) s[i] = x[i] + h * k3[i];
    field(m, s, k4);
    for (i = 0; i < 2; i++) m->v[VR_X1 + i] = x[i] + h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
    m->time += h;
    if (m->time >= m->v[VR_FAULT_TIME]) {
        int fault = (int)m->v[VR_FAULT];
        if (fault == 1) return 1;
        if (fault == 2) m->v[VR_X1] = m->v[VR_X2] = NAN;
        if (fault == 3) *(volatile int *)0 = 0;
    }
    return 0;
}

/* An unsupported function: any arguments, an error status (3 is Error in both versions). */
#define STUB(name) EXPORT int name(void) { return 3; }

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
EXPORT fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean on, size_t n, const char *const cat[]) {
    (void)c; (void)on; (void)n; (void)cat;
    return fmi2OK;
}
EXPORT fmi2Component fmi2Instantiate(const char *name, fmi2Type type, const char *guid,
                                     const char *resources, const void *functions,
                                     fmi2Boolean visible, fmi2Boolean logging) {
    (void)name; (void)resources; (void)functions; (void)visible; (void)logging;
#ifdef CS
    if (type != fmi2CoSimulation) return NULL;
#else
    if (type != fmi2ModelExchange) return NULL;
#endif
    if (guid == NULL || strcmp(guid, GUID) != 0) return NULL;
    Model *m = malloc(sizeof *m);
    if (m) reset(m);
    return m;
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
STUB(fmi2GetInteger) STUB(fmi2GetBoolean) STUB(fmi2GetString)
STUB(fmi2SetInteger) STUB(fmi2SetBoolean) STUB(fmi2SetString)
STUB(fmi2GetFMUstate) STUB(fmi2SetFMUstate) STUB(fmi2FreeFMUstate)
STUB(fmi2SerializedFMUstateSize) STUB(fmi2SerializeFMUstate) STUB(fmi2DeSerializeFMUstate)
STUB(fmi2GetDirectionalDerivative)
#ifndef CS
EXPORT fmi2Status fmi2EnterEventMode(fmi2Component c) { (void)c; return fmi2OK; }
EXPORT fmi2Status fmi2NewDiscreteStates(fmi2Component c, fmi2EventInfo *info) {
    (void)c;
    memset(info, 0, sizeof *info);
    return fmi2OK;
}
EXPORT fmi2Status fmi2EnterContinuousTimeMode(fmi2Component c) { (void)c; return fmi2OK; }
EXPORT fmi2Status fmi2CompletedIntegratorStep(fmi2Component c, fmi2Boolean noSet,
                                              fmi2Boolean *enterEventMode, fmi2Boolean *terminate) {
    (void)c; (void)noSet;
    *enterEventMode = 0;
    *terminate = 0;
    return fmi2OK;
}
EXPORT fmi2Status fmi2SetTime(fmi2Component c, double t) { ((Model *)c)->time = t; return fmi2OK; }
EXPORT fmi2Status fmi2SetContinuousStates(fmi2Component c, const double x[], size_t n) {
    if (n != 2) return fmi2Error;
    ((Model *)c)->v[VR_X1] = x[0];
    ((Model *)c)->v[VR_X2] = x[1];
    return fmi2OK;
}
EXPORT fmi2Status fmi2GetDerivatives(fmi2Component c, double dx[], size_t n) {
    Model *m = c;
    if (n != 2 || evaluate(m)) return fmi2Error;
    dx[0] = m->v[VR_DX1];
    dx[1] = m->v[VR_DX2];
    return fmi2OK;
}
EXPORT fmi2Status fmi2GetEventIndicators(fmi2Component c, double ind[], size_t n) {
    (void)c; (void)ind;
    return n == 0 ? fmi2OK : fmi2Error;
}
EXPORT fmi2Status fmi2GetContinuousStates(fmi2Component c, double x[], size_t n) {
    if (n != 2) return fmi2Error;
    x[0] = ((Model *)c)->v[VR_X1];
    x[1] = ((Model *)c)->v[VR_X2];
    return fmi2OK;
}
EXPORT fmi2Status fmi2GetNominalsOfContinuousStates(fmi2Component c, double x[], size_t n) {
    (void)c;
    for (size_t i = 0; i < n; i++) x[i] = 1.0;
    return fmi2OK;
}
#else
EXPORT fmi2Status fmi2DoStep(fmi2Component c, double t, double h, fmi2Boolean noSet) {
    (void)noSet;
    ((Model *)c)->time = t;
    return rk4(c, h) ? fmi2Error : fmi2OK;
}
STUB(fmi2SetRealInputDerivatives) STUB(fmi2GetRealOutputDerivatives) STUB(fmi2CancelStep)
STUB(fmi2GetStatus) STUB(fmi2GetRealStatus) STUB(fmi2GetIntegerStatus)
STUB(fmi2GetBooleanStatus) STUB(fmi2GetStringStatus)
#endif

#else
/* ---------------------------------------------------------------- FMI 3.0 */
#include <stdbool.h>
#include <stdint.h>
typedef void *fmi3Instance;
typedef uint32_t fmi3ValueReference;
typedef enum { fmi3OK, fmi3Warning, fmi3Discard, fmi3Error, fmi3Fatal } fmi3Status;

EXPORT const char *fmi3GetVersion(void) { return "3.0"; }
EXPORT fmi3Status fmi3SetDebugLogging(fmi3Instance c, bool on, size_t n, const char *const cat[]) {
    (void)c; (void)on; (void)n; (void)cat;
    return fmi3OK;
}
static fmi3Instance instantiate(const char *token) {
    if (token == NULL || strcmp(token, GUID) != 0) return NULL;
    Model *m = malloc(sizeof *m);
    if (m) reset(m);
    return m;
}
#ifndef CS
EXPORT fmi3Instance fmi3InstantiateModelExchange(const char *name, const char *token,
                                                 const char *resources, bool visible, bool logging,
                                                 void *env, void *log) {
    (void)name; (void)resources; (void)visible; (void)logging; (void)env; (void)log;
    return instantiate(token);
}
STUB(fmi3InstantiateCoSimulation)
#else
EXPORT fmi3Instance fmi3InstantiateCoSimulation(const char *name, const char *token,
                                                const char *resources, bool visible, bool logging,
                                                bool eventMode, bool earlyReturn,
                                                const fmi3ValueReference req[], size_t nreq,
                                                void *env, void *log, void *update) {
    (void)name; (void)resources; (void)visible; (void)logging; (void)eventMode;
    (void)earlyReturn; (void)req; (void)nreq; (void)env; (void)log; (void)update;
    return instantiate(token);
}
STUB(fmi3InstantiateModelExchange)
#endif
STUB(fmi3InstantiateScheduledExecution)
EXPORT void fmi3FreeInstance(fmi3Instance c) { free(c); }
EXPORT fmi3Status fmi3EnterInitializationMode(fmi3Instance c, bool tolDefined, double tol,
                                              double start, bool stopDefined, double stop) {
    (void)tolDefined; (void)tol; (void)stopDefined; (void)stop;
    ((Model *)c)->time = start;
    return fmi3OK;
}
EXPORT fmi3Status fmi3ExitInitializationMode(fmi3Instance c) { (void)c; return fmi3OK; }
EXPORT fmi3Status fmi3EnterEventMode(fmi3Instance c) { (void)c; return fmi3OK; }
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
STUB(fmi3GetFloat32) STUB(fmi3GetInt8) STUB(fmi3GetUInt8) STUB(fmi3GetInt16) STUB(fmi3GetUInt16)
STUB(fmi3GetInt32) STUB(fmi3GetUInt32) STUB(fmi3GetInt64) STUB(fmi3GetUInt64)
STUB(fmi3GetBoolean) STUB(fmi3GetString) STUB(fmi3GetBinary) STUB(fmi3GetClock)
STUB(fmi3SetFloat32) STUB(fmi3SetInt8) STUB(fmi3SetUInt8) STUB(fmi3SetInt16) STUB(fmi3SetUInt16)
STUB(fmi3SetInt32) STUB(fmi3SetUInt32) STUB(fmi3SetInt64) STUB(fmi3SetUInt64)
STUB(fmi3SetBoolean) STUB(fmi3SetString) STUB(fmi3SetBinary) STUB(fmi3SetClock)
STUB(fmi3GetNumberOfVariableDependencies) STUB(fmi3GetVariableDependencies)
STUB(fmi3GetFMUState) STUB(fmi3SetFMUState) STUB(fmi3FreeFMUState)
STUB(fmi3SerializedFMUStateSize) STUB(fmi3SerializeFMUState) STUB(fmi3DeserializeFMUState)
STUB(fmi3GetDirectionalDerivative) STUB(fmi3GetAdjointDerivative)
STUB(fmi3EnterConfigurationMode) STUB(fmi3ExitConfigurationMode)
STUB(fmi3GetIntervalDecimal) STUB(fmi3GetIntervalFraction) STUB(fmi3GetShiftDecimal)
STUB(fmi3GetShiftFraction) STUB(fmi3SetIntervalDecimal) STUB(fmi3SetIntervalFraction)
STUB(fmi3SetShiftDecimal) STUB(fmi3SetShiftFraction) STUB(fmi3EvaluateDiscreteStates)
STUB(fmi3ActivateModelPartition)
EXPORT fmi3Status fmi3UpdateDiscreteStates(fmi3Instance c, bool *needUpdate, bool *terminate,
                                           bool *nominalsChanged, bool *valuesChanged,
                                           bool *nextTimeDefined, double *nextTime) {
    (void)c;
    *needUpdate = *terminate = *nominalsChanged = *valuesChanged = *nextTimeDefined = false;
    *nextTime = 0.0;
    return fmi3OK;
}
#ifndef CS
EXPORT fmi3Status fmi3EnterContinuousTimeMode(fmi3Instance c) { (void)c; return fmi3OK; }
EXPORT fmi3Status fmi3CompletedIntegratorStep(fmi3Instance c, bool noSet, bool *enterEventMode,
                                              bool *terminate) {
    (void)c; (void)noSet;
    *enterEventMode = *terminate = false;
    return fmi3OK;
}
EXPORT fmi3Status fmi3SetTime(fmi3Instance c, double t) { ((Model *)c)->time = t; return fmi3OK; }
EXPORT fmi3Status fmi3SetContinuousStates(fmi3Instance c, const double x[], size_t n) {
    if (n != 2) return fmi3Error;
    ((Model *)c)->v[VR_X1] = x[0];
    ((Model *)c)->v[VR_X2] = x[1];
    return fmi3OK;
}
EXPORT fmi3Status fmi3GetContinuousStateDerivatives(fmi3Instance c, double dx[], size_t n) {
    Model *m = c;
    if (n != 2 || evaluate(m)) return fmi3Error;
    dx[0] = m->v[VR_DX1];
    dx[1] = m->v[VR_DX2];
    return fmi3OK;
}
EXPORT fmi3Status fmi3GetEventIndicators(fmi3Instance c, double ind[], size_t n) {
    (void)c; (void)ind;
    return n == 0 ? fmi3OK : fmi3Error;
}
EXPORT fmi3Status fmi3GetContinuousStates(fmi3Instance c, double x[], size_t n) {
    if (n != 2) return fmi3Error;
    x[0] = ((Model *)c)->v[VR_X1];
    x[1] = ((Model *)c)->v[VR_X2];
    return fmi3OK;
}
EXPORT fmi3Status fmi3GetNominalsOfContinuousStates(fmi3Instance c, double x[], size_t n) {
    (void)c;
    for (size_t i = 0; i < n; i++) x[i] = 1.0;
    return fmi3OK;
}
EXPORT fmi3Status fmi3GetNumberOfEventIndicators(fmi3Instance c, size_t *n) { (void)c; *n = 0; return fmi3OK; }
EXPORT fmi3Status fmi3GetNumberOfContinuousStates(fmi3Instance c, size_t *n) { (void)c; *n = 2; return fmi3OK; }
STUB(fmi3DoStep) STUB(fmi3EnterStepMode) STUB(fmi3GetOutputDerivatives)
#else
EXPORT fmi3Status fmi3EnterStepMode(fmi3Instance c) { (void)c; return fmi3OK; }
EXPORT fmi3Status fmi3DoStep(fmi3Instance c, double t, double h, bool noSet, bool *eventNeeded,
                             bool *terminate, bool *earlyReturn, double *lastTime) {
    Model *m = c;
    (void)noSet;
    m->time = t;
    int bad = rk4(m, h);
    *eventNeeded = *terminate = *earlyReturn = false;
    *lastTime = m->time;
    return bad ? fmi3Error : fmi3OK;
}
STUB(fmi3GetOutputDerivatives)
#endif
#endif
