/* Accelerometer low-pass of the extended variant in the gyro-integrated frame (acc_filter.h;
 * docs/algorithm.md, "Accelerometer filter in the gyro-integrated frame"). */
#include "coahrs/acc_filter.h"

#include <math.h>

#include "coahrs/quaternion.h"
#include "steps.h"

/* Second-order Butterworth low-pass (bilinear transform, transposed direct form II) with corner
 * frequency f_c = √2/(2πτ), so that the non-oscillating part of its step response has time
 * constant τ. coef = [b0, b1, b2, a1, a2] for a step of dt; z holds two states per axis.
 * The prewarped argument π f_c dt is computed as (√2/2)·dt/τ, since f_c alone overflows for a
 * subnormal τ (then Inf·dt, tan(Inf) = NaN). A step of 2τ or more is beyond the filter's useful
 * range (coahrs_acc_filter_update bypasses the filter there): its coefficients are those of 2τ, finite
 * whatever dt is (tan of a huge argument, squared, overflowed: Inf/Inf = NaN in the state). */
void coahrs_acc_filter_coeffs(coahrs_real tau, coahrs_real dt, coahrs_real coef[5]) {
    const coahrs_real sqrt2 = COAHRS_R(1.4142135623730951);
    const coahrs_real steps = dt < COAHRS_R(2.0) * tau ? dt / tau : COAHRS_R(2.0); /* dt/τ, at most 2 */
    const coahrs_real cc = COAHRS_TAN(COAHRS_R(0.5) * sqrt2 * steps);
    const coahrs_real d = cc * cc + sqrt2 * cc + COAHRS_R(1.0);
    coef[0] = cc * cc / d;
    coef[1] = COAHRS_R(2.0) * coef[0];
    coef[2] = coef[0];
    coef[3] = COAHRS_R(2.0) * (cc * cc - COAHRS_R(1.0)) / d;
    coef[4] = (COAHRS_R(1.0) - sqrt2 * cc + cc * cc) / d;
}

void coahrs_acc_filter_reset(CoahrsAccFilter *f, const coahrs_real q[4]) {
    int i;
    for (i = 0; i < 4; ++i) {
        f->quat_gyr[i] = q[i];
    }
    for (i = 0; i < 9; ++i) {
        f->z[i] = COAHRS_R(0.0);
    }
    f->dt = COAHRS_R(0.0);
    for (i = 0; i < 5; ++i) {
        f->coef[i] = COAHRS_R(0.0);
    }
    f->warm_time = COAHRS_R(1e30); /* an explicit attitude needs no warm-up */
    f->dev2 = COAHRS_R(-1.0);
    f->tau_now = COAHRS_R(0.0);
    f->warm_n = COAHRS_R(0.0);
    for (i = 0; i < 3; ++i) {
        f->warm_mean[i] = COAHRS_R(0.0);
    }
}

void coahrs_acc_filter_start(CoahrsAccFilter *f, coahrs_real tau, const coahrs_real q[4], const coahrs_real acc[3],
                             coahrs_real dt) {
    coahrs_real a_i[3];
    int i;
    for (i = 0; i < 4; ++i) {
        f->quat_gyr[i] = q[i];
    }
    coahrs_quat_rotate(f->quat_gyr, acc, a_i);
    /* The warm-up's clock starts at one step: the first sample is the first of the means. */
    f->warm_time = dt > COAHRS_R(0.0) ? dt : COAHRS_R(0.01);
    f->warm_n = COAHRS_R(1.0);
    for (i = 0; i < 3; ++i) {
        f->warm_mean[i] = a_i[i];
    }
    if (tau > COAHRS_R(0.0)) {
        f->dt = dt > COAHRS_R(0.0) ? dt : COAHRS_R(0.01);
        coahrs_acc_filter_coeffs(tau, f->dt, f->coef);
        coahrs_acc_filter_init_(a_i, f->z);
        f->tau_now = tau;
    }
    f->dev2 = COAHRS_R(-1.0);
}

void coahrs_acc_filter_retune(CoahrsAccFilter *f, coahrs_real tau) {
    if (f->dt > COAHRS_R(0.0)) {
        coahrs_acc_filter_coeffs(tau, f->dt, f->coef);
        f->tau_now = tau;
    }
}

/* The departure's averaging time (s): 0.5 s and 1 s gave the same on the simulator (6D excess
 * 0.116 / 0.117° at a tolerance of 3 %); a shorter one lets noise peaks switch τ. */
#define ACC_CLEAN_AVERAGE COAHRS_R(1.0)
/* A new τ within this fraction of the coefficients' keeps them. */
#define ACC_TAU_STEP COAHRS_R(0.01)

void coahrs_acc_filter_adapt(CoahrsAccFilter *f, coahrs_real tau, coahrs_real tau_clean, coahrs_real clean_tol,
                             const coahrs_real a_i[3], coahrs_real g_ref, coahrs_real dt_acc) {
    coahrs_real d2 = COAHRS_R(0.0);
    coahrs_real k, x, t;
    int i;
    if (!(tau_clean > COAHRS_R(0.0)) || !(tau_clean < tau) || !(g_ref > COAHRS_R(0.0)) || !(f->dt > COAHRS_R(0.0)) ||
        !(dt_acc > COAHRS_R(0.0))) {
        return;
    }
    for (i = 0; i < 3; ++i) {
        const coahrs_real d = (a_i[i] - f->z[6 + i]) / g_ref;
        d2 += d * d;
    }
    if (!(d2 <= COAHRS_REAL_MAX)) {
        return; /* a non-finite or overflowing sample is left out, as the filter leaves it out */
    }
    if (f->dev2 < COAHRS_R(0.0)) {
        f->dev2 = clean_tol * clean_tol; /* the first departure measured: from the tolerance on */
    }
    k = dt_acc < ACC_CLEAN_AVERAGE ? dt_acc / ACC_CLEAN_AVERAGE : COAHRS_R(1.0);
    f->dev2 += k * (d2 - f->dev2);
    x = COAHRS_SQRT(f->dev2) / clean_tol;
    t = x < COAHRS_R(1.0) ? tau_clean + (tau - tau_clean) * x : tau;
    if (t != f->tau_now &&
        (t == tau || t == tau_clean || COAHRS_FABS(t - f->tau_now) > ACC_TAU_STEP * f->tau_now)) {
        f->tau_now = t;
        if (dt_acc == f->dt) {
            coahrs_acc_filter_coeffs(t, f->dt, f->coef);
        } /* else coahrs_acc_filter_update's new step computes them for tau_now */
    }
}

/* Coefficients for this step, computed again only when the step changes. Jitter and a missing
 * sample or two (within a factor 2.5) keep the states: the filter goes on. A larger change (a new
 * rate, the first step after an initialisation) re-seeds them, steady, at the level the filter
 * holds, z0/(1 − b0) (exact when steady): the filtered gravity does not restart from a raw
 * sample. a_i: this sample in the filter's frame. */
void coahrs_acc_filter_new_step_(CoahrsAccFilter *f, coahrs_real tau, const coahrs_real a_i[3], coahrs_real dt_acc) {
    const int jitter = dt_acc <= COAHRS_INTERVAL_GROWTH * f->dt && dt_acc >= f->dt / COAHRS_INTERVAL_GROWTH;
    coahrs_real level[3];
    int i;
    for (i = 0; i < 3; ++i) {
        /* Never seeded (started from an explicit attitude): from this sample. */
        level[i] = f->dt > COAHRS_R(0.0) ? coahrs_acc_filter_level_(f->coef, f->z, i) : a_i[i];
    }
    if (!(f->tau_now > COAHRS_R(0.0))) {
        f->tau_now = tau;
    }
    coahrs_acc_filter_coeffs(f->tau_now, dt_acc, f->coef);
    f->dt = dt_acc;
    if (!jitter) {
        coahrs_acc_filter_init_(level, f->z);
    }
}

