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
 *   -DTIME_EVENTS a scheduled bias b added to der(x2), with time events (FMI's nextEventTime):
 *               b = 0 before t = 1.3, 1 from 1.3, -0.5 from 2.7, where x2 is also halved (an
 *               event that changes a continuous state).
 *   -DSTATE_EVENTS a relay r added to der(x2): r = +1 while x1 > 0, -1 otherwise, switched at
 *               state events (one event indicator, x1).
 *   -DSTEP_EVENTS a hysteresis relay r added to der(x2), checked only at completed steps
 *               (step events): completedIntegratorStep asks for event mode when r = +1 and
 *               x1 < -0.25, or r = -1 and x1 > 0.25; the event update switches r.
 *   -DBAD_NOMINAL the nominal of x2 is 0 (cosync's bad-input tests).
 *   -DNOMINALS  (with -DTIME_EVENTS) the nominals of x1 and x2 are 4 before the first time
 *               event and 0.25 from it on, reported as nominalsOfContinuousStatesChanged.
 * Faults for cosync's bad-input tests, from the real parameters `fault` and `fault_time`: at
 * the first derivative evaluation with time >= fault_time, fault = 1 returns an error status,
 * 2 returns NaN derivatives, 3 dereferences a null pointer (segfault).
 *
 * The FMI declarations and the entry points every test FMU shares are in fmi_common.h; this
 * file adds the Van der Pol model's own.
 */
#include <math.h>
#include <string.h>

enum { VR_X1 = 1, VR_X2 = 2, VR_DX1 = 3, VR_DX2 = 4, VR_U = 5, VR_D = 6, VR_Y = 7,
       VR_MU = 8, VR_FAULT = 9, VR_FAULT_TIME = 10, VR_MAX = 10 };

typedef struct {
    double v[VR_MAX + 1];
    double time;
    /* TIME_EVENTS: the schedule's segment (0 before the first switch) and its bias;
     * STATE_EVENTS: the relay's value in `bias`. */
    int segment;
    double bias;
    /* NOMINALS: whether the nominals last reported are the later ones (0.25). */
    int nominal_state;
} Model;

#ifdef TIME_EVENTS
#define MODEL_EVENTS
static const double SWITCH[2] = {1.3, 2.7};
static const double BIAS[3] = {0.0, 1.0, -0.5};

/* The segment of the current time; entering segment 2 halves x2. */
__attribute__((unused)) static void event_update(Model *m, int *values_changed, int *next_defined, double *next) {
    int s = 0;
    while (s < 2 && m->time >= SWITCH[s]) s++;
    *values_changed = 0;
    if (s == 2 && m->segment < 2) {
        m->v[VR_X2] *= 0.5;
        *values_changed = 1;
    }
    m->segment = s;
    m->bias = BIAS[s];
    *next_defined = s < 2;
    *next = s < 2 ? SWITCH[s] : 0.0;
}
#endif

#ifdef STATE_EVENTS
#define MODEL_EVENTS
#define EVENT_INDICATORS 1
/* The relay's switch: its indicator is x1, its value (held in `bias`) switched at events. */
static void indicators(Model *m, double *z) { z[0] = m->v[VR_X1]; }
static void event_update(Model *m, int *values_changed, int *next_defined, double *next) {
    m->bias = m->v[VR_X1] > 0.0 ? 1.0 : -1.0;
    *values_changed = *next_defined = 0;
    *next = 0.0;
}
#endif

#ifdef STEP_EVENTS
#define MODEL_EVENTS
#define MODEL_STEP_EVENTS
#define BAND 0.25
/* The hysteresis relay: switched only in event mode, asked for at completed steps. */
static void event_update(Model *m, int *values_changed, int *next_defined, double *next) {
    double x1 = m->v[VR_X1];
    if (x1 < -BAND) m->bias = -1.0;
    else if (x1 > BAND) m->bias = 1.0;
    else if (m->bias == 0.0) m->bias = x1 > 0.0 ? 1.0 : -1.0;
    *values_changed = *next_defined = 0;
    *next = 0.0;
}
static int step_event(Model *m) {
    double x1 = m->v[VR_X1];
    return (m->bias > 0.0 && x1 < -BAND) || (m->bias < 0.0 && x1 > BAND);
}
#endif

#ifdef NOMINALS
#define MODEL_NOMINALS
static void nominals(Model *m, double *x, size_t n) {
    for (size_t i = 0; i < n; i++) x[i] = m->segment > 0 ? 0.25 : 4.0;
}
/* Whether the nominals changed since they were last reported (called after each update). */
static int nominals_changed(Model *m) {
    int now = m->segment > 0, changed = now != m->nominal_state;
    m->nominal_state = now;
    return changed;
}
#endif

#ifdef BAD_NOMINAL
#define MODEL_NOMINALS
/* A nominal of 0 for x2: not a scale, refused by cosync. */
static void nominals(Model *m, double *x, size_t n) {
    (void)m;
    for (size_t i = 0; i < n; i++) x[i] = i == 1 ? 0.0 : 1.0;
}
static int nominals_changed(Model *m) { (void)m; return 0; }
#endif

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
#ifdef TIME_EVENTS
    dx[1] += m->bias;
#endif
#ifdef STATE_EVENTS
    dx[1] += m->bias;
#endif
#ifdef STEP_EVENTS
    dx[1] += m->bias;
#endif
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

#include "fmi_common.h"

#ifndef FMI3
/* ---------------------------------------------------------------- FMI 2.0 */
#ifndef CS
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
EXPORT fmi2Status fmi2GetContinuousStates(fmi2Component c, double x[], size_t n) {
    if (n != 2) return fmi2Error;
    x[0] = ((Model *)c)->v[VR_X1];
    x[1] = ((Model *)c)->v[VR_X2];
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
#ifndef CS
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
EXPORT fmi3Status fmi3GetContinuousStates(fmi3Instance c, double x[], size_t n) {
    if (n != 2) return fmi3Error;
    x[0] = ((Model *)c)->v[VR_X1];
    x[1] = ((Model *)c)->v[VR_X2];
    return fmi3OK;
}
EXPORT fmi3Status fmi3GetNumberOfContinuousStates(fmi3Instance c, size_t *n) { (void)c; *n = 2; return fmi3OK; }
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
