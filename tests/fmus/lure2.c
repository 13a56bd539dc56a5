/* The q = 2 Lur'e test FMU of cosync (tests/fmus/, built by scripts/build-test-fmus.sh;
 * FMU plants with q outputs). The plant of topologies/mimo-theorem1.toml:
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
 * The FMI declarations and the entry points every test FMU shares are in fmi_common.h; this
 * file adds the Lur'e model's own.
 */
#include <stddef.h>
#include <string.h>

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

#include "fmi_common.h"

#ifndef FMI3
/* ---------------------------------------------------------------- FMI 2.0 */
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
/* ---------------------------------------------------------------- FMI 3.0 */
EXPORT fmi3Status fmi3SetContinuousStates(fmi3Instance c, const double x[], size_t n) {
    return set_states(c, x, n) ? fmi3Error : fmi3OK;
}
EXPORT fmi3Status fmi3GetContinuousStates(fmi3Instance c, double x[], size_t n) {
    return get_states(c, x, n) ? fmi3Error : fmi3OK;
}
EXPORT fmi3Status fmi3GetContinuousStateDerivatives(fmi3Instance c, double dx[], size_t n) {
    return derivatives(c, dx, n) ? fmi3Error : fmi3OK;
}
EXPORT fmi3Status fmi3GetNumberOfContinuousStates(fmi3Instance c, size_t *n) { (void)c; *n = N; return fmi3OK; }
#endif
