/* The FMI entry points cosync's test FMUs share (tests/fmus/vdp.c, lure2.c): the few FMI
 * declarations they need, written here after the FMI 2.0 and 3.0 standards' C signatures
 * (fmi2Functions.h / fmi3Functions.h), and every function whose body does not depend on the
 * model. Included by a model source after it defines
 *
 *   typedef struct { double v[...]; double time; } Model;
 *   static void reset(Model *);
 *   static int get(Model *, unsigned vr, double *value);   0 ok, 1 error
 *   static int set(Model *, unsigned vr, double value);    0 ok, 1 error
 *
 * and GUID; the model then writes its own instantiation, state and step functions.
 *   -DFMI3  FMI 3.0 (else FMI 2.0)
 *   -DCS    Co-Simulation (else Model Exchange): the Model Exchange-only functions are left out.
 *   -DNO_FMU_STATE  the FMU state functions (get/set/free/serialise) are error stubs, for an
 *           FMU without canGetAndSetFMUstate / canSerializeFMUstate (cosync's refusal tests).
 * Functions a model without events, discrete states or FMU state serialisation does not
 * support are exported as stubs returning an error status, so that importers that bind
 * every function load it.
 */
#ifndef COSYNC_FMI_COMMON_H
#define COSYNC_FMI_COMMON_H

#include <stddef.h>
#include <stdlib.h>
#include <string.h>

#define EXPORT __attribute__((visibility("default")))

/* An unsupported function: any arguments, an error status (3 is Error in both versions). */
#define STUB(name) EXPORT int name(void) { return 3; }

/* Hostile variants for cosync's fault tests (tests/hostile.rs):
 *   -DHANG_ON_LOAD          the library's constructor never returns (a load that hangs)
 *   -DSEGV_IN_INSTANTIATE   instantiating dereferences a null pointer */
#ifdef HANG_ON_LOAD
#include <unistd.h>
__attribute__((constructor)) static void hang_on_load(void) {
    for (;;) pause();
}
#endif

/* A fresh instance for `token` (the GUID / instantiation token), NULL for another model's. */
static Model *instantiate(const char *token) {
#ifdef SEGV_IN_INSTANTIATE
    *(volatile int *)0 = 0;
#endif
    if (token == NULL || strcmp(token, GUID) != 0) return NULL;
    Model *m = malloc(sizeof *m);
    if (m) reset(m);
    return m;
}

/* The event update at the model's current time (called at the end of initialization and in
 * every event iteration): a model with time events defines MODEL_EVENTS and
 *   static void event_update(Model *, int *values_changed, int *next_defined, double *next);
 * the others have none. */
/* A model with state events defines EVENT_INDICATORS (their count) and
 *   static void indicators(Model *, double *z);
 * the others have none. */
/* A model with step events defines MODEL_STEP_EVENTS and
 *   static int step_event(Model *);     1: completedIntegratorStep asks for event mode
 * a model with nominals other than 1 defines MODEL_NOMINALS and
 *   static void nominals(Model *, double *x, size_t n);
 *   static int nominals_changed(Model *);   after an update: they changed since last asked
 * the others have none. */
#ifndef MODEL_STEP_EVENTS
__attribute__((unused)) static int step_event(Model *m) { (void)m; return 0; }
#endif
#ifndef MODEL_NOMINALS
__attribute__((unused)) static void nominals(Model *m, double *x, size_t n) {
    (void)m;
    for (size_t i = 0; i < n; i++) x[i] = 1.0;
}
__attribute__((unused)) static int nominals_changed(Model *m) { (void)m; return 0; }
#endif
#ifndef EVENT_INDICATORS
#define EVENT_INDICATORS 0
__attribute__((unused)) static void indicators(Model *m, double *z) { (void)m; (void)z; }
#endif
#ifndef MODEL_EVENTS
__attribute__((unused)) static void event_update(Model *m, int *values_changed, int *next_defined,
                                                 double *next) {
    (void)m;
    *values_changed = *next_defined = 0;
    *next = 0.0;
}
#endif


/* The FMU state: a copy of the whole Model (continuous and discrete variables, the time and
 * what decides the next event: the model keeps no pointers, so a copy is all of it). The
 * serialised form is the GUID's bytes followed by the Model's, so that another model's state
 * (or a truncated one) is refused rather than read. */
#ifndef NO_FMU_STATE
static int state_get(Model *m, void **state) {
    if (*state == NULL) *state = malloc(sizeof(Model));
    if (*state == NULL) return 1;
    memcpy(*state, m, sizeof(Model));
    return 0;
}
static int state_set(Model *m, const void *state) {
    if (state == NULL) return 1;
    memcpy(m, state, sizeof(Model));
    return 0;
}
static void state_free(void **state) {
    free(*state);
    *state = NULL;
}
static size_t state_size(void) { return strlen(GUID) + sizeof(Model); }
static int state_serialize(const void *state, unsigned char *out, size_t size) {
    if (state == NULL || size != state_size()) return 1;
    memcpy(out, GUID, strlen(GUID));
    memcpy(out + strlen(GUID), state, sizeof(Model));
    return 0;
}
static int state_deserialize(const unsigned char *in, size_t size, void **state) {
    if (size != state_size() || memcmp(in, GUID, strlen(GUID)) != 0) return 1;
    if (*state == NULL) *state = malloc(sizeof(Model));
    if (*state == NULL) return 1;
    memcpy(*state, in + strlen(GUID), sizeof(Model));
    return 0;
}
#endif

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
    return instantiate(guid);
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
#ifdef NO_FMU_STATE
STUB(fmi2GetFMUstate) STUB(fmi2SetFMUstate) STUB(fmi2FreeFMUstate)
STUB(fmi2SerializedFMUstateSize) STUB(fmi2SerializeFMUstate) STUB(fmi2DeSerializeFMUstate)
#else
typedef void *fmi2FMUstate;
EXPORT fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *state) {
    return state_get(c, state) ? fmi2Error : fmi2OK;
}
EXPORT fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate state) {
    return state_set(c, state) ? fmi2Error : fmi2OK;
}
EXPORT fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *state) {
    (void)c;
    state_free(state);
    return fmi2OK;
}
EXPORT fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate state, size_t *size) {
    (void)c; (void)state;
    *size = state_size();
    return fmi2OK;
}
EXPORT fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate state, char out[], size_t size) {
    (void)c;
    return state_serialize(state, (unsigned char *)out, size) ? fmi2Error : fmi2OK;
}
EXPORT fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const char in[], size_t size, fmi2FMUstate *state) {
    (void)c;
    return state_deserialize((const unsigned char *)in, size, state) ? fmi2Error : fmi2OK;
}
#endif
STUB(fmi2GetDirectionalDerivative)
#ifndef CS
EXPORT fmi2Status fmi2EnterEventMode(fmi2Component c) { (void)c; return fmi2OK; }
EXPORT fmi2Status fmi2NewDiscreteStates(fmi2Component c, fmi2EventInfo *info) {
    int changed, defined;
    double next;
    event_update(c, &changed, &defined, &next);
    memset(info, 0, sizeof *info);
    info->valuesOfContinuousStatesChanged = changed;
    info->nominalsOfContinuousStatesChanged = nominals_changed(c);
    info->nextEventTimeDefined = defined;
    info->nextEventTime = next;
    return fmi2OK;
}
EXPORT fmi2Status fmi2EnterContinuousTimeMode(fmi2Component c) { (void)c; return fmi2OK; }
EXPORT fmi2Status fmi2CompletedIntegratorStep(fmi2Component c, fmi2Boolean noSet,
                                              fmi2Boolean *enterEventMode, fmi2Boolean *terminate) {
    (void)noSet;
    *enterEventMode = step_event(c);
    *terminate = 0;
    return fmi2OK;
}
EXPORT fmi2Status fmi2SetTime(fmi2Component c, double t) { ((Model *)c)->time = t; return fmi2OK; }
EXPORT fmi2Status fmi2GetEventIndicators(fmi2Component c, double ind[], size_t n) {
    if (n != EVENT_INDICATORS) return fmi2Error;
    indicators(c, ind);
    return fmi2OK;
}
EXPORT fmi2Status fmi2GetNominalsOfContinuousStates(fmi2Component c, double x[], size_t n) {
    nominals(c, x, n);
    return fmi2OK;
}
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
#ifdef NO_FMU_STATE
STUB(fmi3GetFMUState) STUB(fmi3SetFMUState) STUB(fmi3FreeFMUState)
STUB(fmi3SerializedFMUStateSize) STUB(fmi3SerializeFMUState) STUB(fmi3DeserializeFMUState)
#else
typedef void *fmi3FMUState;
EXPORT fmi3Status fmi3GetFMUState(fmi3Instance c, fmi3FMUState *state) {
    return state_get(c, state) ? fmi3Error : fmi3OK;
}
EXPORT fmi3Status fmi3SetFMUState(fmi3Instance c, fmi3FMUState state) {
    return state_set(c, state) ? fmi3Error : fmi3OK;
}
EXPORT fmi3Status fmi3FreeFMUState(fmi3Instance c, fmi3FMUState *state) {
    (void)c;
    state_free(state);
    return fmi3OK;
}
EXPORT fmi3Status fmi3SerializedFMUStateSize(fmi3Instance c, fmi3FMUState state, size_t *size) {
    (void)c; (void)state;
    *size = state_size();
    return fmi3OK;
}
EXPORT fmi3Status fmi3SerializeFMUState(fmi3Instance c, fmi3FMUState state, uint8_t out[], size_t size) {
    (void)c;
    return state_serialize(state, out, size) ? fmi3Error : fmi3OK;
}
EXPORT fmi3Status fmi3DeserializeFMUState(fmi3Instance c, const uint8_t in[], size_t size, fmi3FMUState *state) {
    (void)c;
    return state_deserialize(in, size, state) ? fmi3Error : fmi3OK;
}
#endif
STUB(fmi3GetDirectionalDerivative) STUB(fmi3GetAdjointDerivative)
STUB(fmi3EnterConfigurationMode) STUB(fmi3ExitConfigurationMode)
STUB(fmi3GetIntervalDecimal) STUB(fmi3GetIntervalFraction) STUB(fmi3GetShiftDecimal)
STUB(fmi3GetShiftFraction) STUB(fmi3SetIntervalDecimal) STUB(fmi3SetIntervalFraction)
STUB(fmi3SetShiftDecimal) STUB(fmi3SetShiftFraction) STUB(fmi3EvaluateDiscreteStates)
STUB(fmi3ActivateModelPartition)
EXPORT fmi3Status fmi3UpdateDiscreteStates(fmi3Instance c, bool *needUpdate, bool *terminate,
                                           bool *nominalsChanged, bool *valuesChanged,
                                           bool *nextTimeDefined, double *nextTime) {
    int changed, defined;
    event_update(c, &changed, &defined, nextTime);
    *needUpdate = *terminate = false;
    *nominalsChanged = nominals_changed(c);
    *valuesChanged = changed;
    *nextTimeDefined = defined;
    return fmi3OK;
}
#ifndef CS
EXPORT fmi3Status fmi3EnterContinuousTimeMode(fmi3Instance c) { (void)c; return fmi3OK; }
EXPORT fmi3Status fmi3CompletedIntegratorStep(fmi3Instance c, bool noSet, bool *enterEventMode,
                                              bool *terminate) {
    (void)noSet;
    *enterEventMode = step_event(c);
    *terminate = false;
    return fmi3OK;
}
EXPORT fmi3Status fmi3SetTime(fmi3Instance c, double t) { ((Model *)c)->time = t; return fmi3OK; }
EXPORT fmi3Status fmi3GetEventIndicators(fmi3Instance c, double ind[], size_t n) {
    if (n != EVENT_INDICATORS) return fmi3Error;
    indicators(c, ind);
    return fmi3OK;
}
EXPORT fmi3Status fmi3GetNominalsOfContinuousStates(fmi3Instance c, double x[], size_t n) {
    nominals(c, x, n);
    return fmi3OK;
}
EXPORT fmi3Status fmi3GetNumberOfEventIndicators(fmi3Instance c, size_t *n) { (void)c; *n = EVENT_INDICATORS; return fmi3OK; }
STUB(fmi3DoStep) STUB(fmi3EnterStepMode) STUB(fmi3GetOutputDerivatives)
#endif
#endif

#endif
