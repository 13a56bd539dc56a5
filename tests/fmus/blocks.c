/* cosync's test FMUs for FMUs as blocks (docs/fmi.md, "FMUs as blocks"; built by
 * scripts/build-test-fmus.sh, described by tests/fmus/package.py). One model per flag:
 *   -DSOURCE  no states, no inputs; y = amplitude * sin(omega * t)   (parameters amplitude, omega)
 *   -DGAIN    no states; y = k * u                                  (parameter k; feedthrough)
 *   -DLAG     one state x; der(x) = (u - x) / tau, y = x            (parameter tau; no feedthrough)
 *   -DSENSOR  no states; y = u + offset                             (parameter offset; feedthrough)
 *   -DFMI3    FMI 3.0 (else FMI 2.0)
 *   -DCS      Co-Simulation: fmi*DoStep takes one classic RK4 step of the communication step
 *             (LAG; the models without states only advance their time) with u held.
 * Value references (= FMI 2.0 indices): 1 y, 2 u, 3 the parameter, 4 x, 5 der(x), 6 a second
 * parameter (SOURCE's omega). Written for cosync; the FMI entry points every test FMU shares
 * are in fmi_common.h.
 */
#include <math.h>
#include <stddef.h>
#include <string.h>

enum { VR_Y = 1, VR_U = 2, VR_P = 3, VR_X = 4, VR_DX = 5, VR_P2 = 6, VR_MAX = 6 };

#ifdef LAG
#define NX 1
#else
#define NX 0
#endif

typedef struct {
    double v[VR_MAX + 1];
    double time;
} Model;

static void reset(Model *m) {
    memset(m, 0, sizeof *m);
#if defined(SOURCE)
    m->v[VR_P] = 1.0;  /* amplitude */
    m->v[VR_P2] = 1.0; /* omega */
#elif defined(GAIN)
    m->v[VR_P] = 2.0; /* k */
#elif defined(LAG)
    m->v[VR_P] = 0.5;  /* tau */
    m->v[VR_X] = 0.25; /* x start */
#elif defined(SENSOR)
    m->v[VR_P] = 0.1; /* offset */
#else
#error "one of -DSOURCE -DGAIN -DLAG -DSENSOR"
#endif
}

/* der(x) at state x with the model's input (LAG only). */
__attribute__((unused)) static double field(const Model *m, double x) {
    return (m->v[VR_U] - x) / m->v[VR_P];
}

static double output(const Model *m) {
#if defined(SOURCE)
    return m->v[VR_P] * sin(m->v[VR_P2] * m->time);
#elif defined(GAIN)
    return m->v[VR_P] * m->v[VR_U];
#elif defined(LAG)
    return m->v[VR_X];
#else
    return m->v[VR_U] + m->v[VR_P];
#endif
}

static int get(Model *m, unsigned vr, double *value) {
    if (vr == 0) { /* time, FMI 3.0's independent variable */
        *value = m->time;
        return 0;
    }
    if (vr > VR_MAX) return 1;
    if (vr == VR_Y) *value = output(m);
#ifdef LAG
    else if (vr == VR_DX) *value = field(m, m->v[VR_X]);
#endif
    else *value = m->v[vr];
    return 0;
}

static int set(Model *m, unsigned vr, double value) {
    if (vr < 1 || vr > VR_MAX || vr == VR_Y || vr == VR_DX) return 1;
    m->v[vr] = value;
    return 0;
}

#ifdef CS
/* One classic RK4 step of size h with u held (the models without states only advance t). */
static void step(Model *m, double t, double h) {
#ifdef LAG
    double x = m->v[VR_X];
    double k1 = field(m, x);
    double k2 = field(m, x + h / 2.0 * k1);
    double k3 = field(m, x + h / 2.0 * k2);
    double k4 = field(m, x + h * k3);
    m->v[VR_X] = x + h / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4);
#endif
    m->time = t + h;
}
#endif

#ifndef CS
static int set_states(Model *m, const double *x, size_t n) {
    if (n != NX) return 1;
#ifdef LAG
    m->v[VR_X] = x[0];
#else
    (void)m; (void)x;
#endif
    return 0;
}
static int get_states(const Model *m, double *x, size_t n) {
    if (n != NX) return 1;
#ifdef LAG
    x[0] = m->v[VR_X];
#else
    (void)m; (void)x;
#endif
    return 0;
}
static int derivatives(const Model *m, double *dx, size_t n) {
    if (n != NX) return 1;
#ifdef LAG
    dx[0] = field(m, m->v[VR_X]);
#else
    (void)m; (void)dx;
#endif
    return 0;
}
#endif

#include "fmi_common.h"

#ifndef FMI3
/* ---------------------------------------------------------------- FMI 2.0 */
#ifndef CS
EXPORT fmi2Status fmi2SetContinuousStates(fmi2Component c, const double x[], size_t n) {
    return set_states(c, x, n) ? fmi2Error : fmi2OK;
}
EXPORT fmi2Status fmi2GetContinuousStates(fmi2Component c, double x[], size_t n) {
    return get_states(c, x, n) ? fmi2Error : fmi2OK;
}
EXPORT fmi2Status fmi2GetDerivatives(fmi2Component c, double dx[], size_t n) {
    return derivatives(c, dx, n) ? fmi2Error : fmi2OK;
}
#else
EXPORT fmi2Status fmi2DoStep(fmi2Component c, double t, double h, fmi2Boolean noSet) {
    (void)noSet;
    step(c, t, h);
    return fmi2OK;
}
STUB(fmi2SetRealInputDerivatives) STUB(fmi2GetRealOutputDerivatives) STUB(fmi2CancelStep)
STUB(fmi2GetStatus) STUB(fmi2GetRealStatus) STUB(fmi2GetIntegerStatus)
STUB(fmi2GetBooleanStatus) STUB(fmi2GetStringStatus)
#endif

#else
/* ---------------------------------------------------------------- FMI 3.0 */
#ifndef CS
EXPORT fmi3Status fmi3SetContinuousStates(fmi3Instance c, const double x[], size_t n) {
    return set_states(c, x, n) ? fmi3Error : fmi3OK;
}
EXPORT fmi3Status fmi3GetContinuousStates(fmi3Instance c, double x[], size_t n) {
    return get_states(c, x, n) ? fmi3Error : fmi3OK;
}
EXPORT fmi3Status fmi3GetContinuousStateDerivatives(fmi3Instance c, double dx[], size_t n) {
    return derivatives(c, dx, n) ? fmi3Error : fmi3OK;
}
EXPORT fmi3Status fmi3GetNumberOfContinuousStates(fmi3Instance c, size_t *n) { (void)c; *n = NX; return fmi3OK; }
#else
EXPORT fmi3Status fmi3EnterStepMode(fmi3Instance c) { (void)c; return fmi3OK; }
EXPORT fmi3Status fmi3DoStep(fmi3Instance c, double t, double h, bool noSet, bool *eventNeeded,
                             bool *terminate, bool *earlyReturn, double *lastTime) {
    Model *m = c;
    (void)noSet;
    step(m, t, h);
    *eventNeeded = *terminate = *earlyReturn = false;
    *lastTime = m->time;
    return fmi3OK;
}
STUB(fmi3GetOutputDerivatives)
#endif
#endif
