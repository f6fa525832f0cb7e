/**
 * @file acc_filter.h
 * @brief Accelerometer low-pass of the extended variant, in a gyro-integrated frame
 *        (docs/algorithm.md, "Accelerometer filter in the gyro-integrated frame").
 *
 * The specific force is taken into the gyro-only attitude q_g, an almost inertial frame: there the
 * body's accelerations integrate to velocity changes and average out, while gravity stays put.
 * It is low-passed there by a second-order Butterworth filter and taken back to body axes through
 * the same frame, so it carries no lag with respect to the motion.
 *
 * Its time constant follows the data (coahrs_acc_filter_adapt): acc_filter_tau where the specific
 * force departs from the filtered gravity (accelerations), down to acc_filter_tau_clean where it
 * stays within acc_clean_tol of it (rotation alone).
 *
 * Settings (CoahrsParams, params.h): acc_filter_tau (s; 0: no filter, the raw accelerometer),
 * acc_filter_tau_clean (s; 0: a fixed τ), acc_clean_tol (fraction of g).
 */
#ifndef COAHRS_ACC_FILTER_H
#define COAHRS_ACC_FILTER_H

#include <math.h>

#include "coahrs/common.h"
#include "coahrs/quaternion.h"

#ifdef __cplusplus
extern "C" {
#endif

/** State of the filter (part of CoahrsState). */
typedef struct {
    coahrs_real quat_gyr[4]; /**< gyro-only attitude [w,x,y,z] (never corrected): the filter's frame. */
    coahrs_real z[9];        /**< filter states in that frame (2nd-order Butterworth): e1, e2 (deviations
                                  of the direct form's states, 3 axes each), m (last output). */
    coahrs_real dt;          /**< time step (s) the coefficients below are computed for (0: never seeded). */
    coahrs_real coef[5];     /**< those coefficients, [b0, b1, b2, a1, a2] (a cache of τ and dt:
                                  coahrs_acc_filter_retune computes them again for a new τ). */
    /* Warm-up after an initialisation from data: for its first τ the filter holds the running
     * mean of the specific force in its frame instead of a raw sample, so that a start in
     * motion does not take one sample's linear acceleration (26-66 % of g in the chain
     * simulations) for gravity. */
    coahrs_real warm_time;    /**< time since the initialisation from data (s), that sample's step
                                   counted as its own (1e30: started from an explicit attitude). */
    coahrs_real warm_n;       /**< number of samples in warm_mean. */
    coahrs_real warm_mean[3]; /**< their mean in the filter's frame (same unit as acc). */
    /* The time constant that follows the data (coahrs_acc_filter_adapt): */
    coahrs_real dev2;    /**< ‖a_I − ā_I‖² / g², the specific force's squared departure from the filter's
                              last output in its frame, averaged over about 1 s; −1 at a reset and a
                              start: none measured yet, the first starts the average at acc_clean_tol²,
                              the boundary, so that the data must show they are clean. */
    coahrs_real tau_now; /**< the time constant (s) coef is computed for; 0: none yet. */
} CoahrsAccFilter;

/** Frame at attitude q [w,x,y,z], no coefficients, states zero. */
void coahrs_acc_filter_reset(CoahrsAccFilter *f, const coahrs_real q[4]);

/**
 * @brief Start at the observer's initialisation: frame q, and (tau > 0) the filter steady at this
 *        specific force acc (body axes), with coefficients for the step dt (s; 0.01 s when dt is
 *        not a positive number).
 */
void coahrs_acc_filter_start(CoahrsAccFilter *f, coahrs_real tau, const coahrs_real q[4], const coahrs_real acc[3],
                             coahrs_real dt);

/** Count the time since the initialisation (dt in s, positive): the warm-up's clock. */
static inline void coahrs_acc_filter_tick(CoahrsAccFilter *f, coahrs_real dt) {
    if (f->warm_time < COAHRS_R(1e30)) {
        f->warm_time += dt;
    }
}

/** 1 while the filter warms up: less than τ (s) since the initialisation from data. */
static inline int coahrs_acc_filter_warming(const CoahrsAccFilter *f, coahrs_real tau) {
    return f->warm_time < tau;
}

/** After a change of τ (s): the coefficients for the step they were computed for, if any (and the
 *  time constant that follows the data starts again from τ). */
void coahrs_acc_filter_retune(CoahrsAccFilter *f, coahrs_real tau);

/**
 * @brief In coahrs_acc_filter_update, once the filter runs (not over its warm-up): the time
 *        constant for this sample, from how far the specific force a_i (in the filter's frame)
 *        departs from the filter's last output.
 *
 * d² = ‖a_I − ā_I‖² / g_ref² (a_I = a_i; g_ref: the norm of gravity, same unit)
 * is averaged over about 1 s into D, and τ = tau_clean + (tau − tau_clean) min(1, √D / clean_tol).
 * Without accelerations a_I departs from the filtered gravity by the accelerometer's noise alone,
 * and a shorter filter follows the inclination closer, and so shows the bias filter more of a
 * gyro bias's drift (H = LP(R) of a turning body keeps more of R: bias.h). An acceleration departs
 * from it in direction, where the norm alone misses the horizontal part (2 m/s² across g change
 * the norm by 2 %): clean_tol (3 % of g) is 1.7° of tilt. The simulator's random rotation, 6D
 * with biases up to 5 °/s: inclination RMS over the bias-free run's 0.25° → 0.06°, the 60-s bias
 * error 0.061 → 0.044 °/s (9D); horizontal accelerations of 0.1-2 m/s² lasting 1-3 s: as with
 * the fixed τ or better in the mean, 3 % worse at worst; BROAD, OpenAXES, swinging limbs: within
 * 0.005° (docs/algorithm.md).
 * A new τ within 1 % of the coefficients' keeps them (a tan per sample otherwise), except at the
 * two ends. Off where tau_clean is 0 or not below tau, g_ref is not known or dt_acc is not positive.
 */
void coahrs_acc_filter_adapt(CoahrsAccFilter *f, coahrs_real tau, coahrs_real tau_clean, coahrs_real clean_tol,
                             const coahrs_real a_i[3], coahrs_real g_ref, coahrs_real dt_acc);

/** Predict the frame with the gyro's increment dq (eq. 1): q_g ← normalise(q_g ⊗ dq). */
static inline void coahrs_acc_filter_predict(CoahrsAccFilter *f, const coahrs_real dq[4]) {
    coahrs_quat_mul(f->quat_gyr, dq, f->quat_gyr);
    (void)coahrs_quat_normalize(f->quat_gyr);
}

/* Private to the core (used by coahrs_acc_filter_update below): a new step dt_acc (s) for the
 * coefficients, a_i the sample in the filter's frame (core/src/acc_filter.c). */
void coahrs_acc_filter_new_step_(CoahrsAccFilter *f, coahrs_real tau, const coahrs_real a_i[3], coahrs_real dt_acc);

/* The per-sample pieces are inline (like quaternion.h and lma.h), so that the observer's loop
 * inlines them. */

/* The transposed direct form II, y = b0 x + z1, z1 ← b1 x − a1 y + z2, z2 ← b2 x − a2 y, written
 * about the previous output m: with e1 = z1 − (1 − b0) m and e2 = z2 − (b2 − a2) m (zero when
 * steady, since b0 + b1 + b2 = 1 + a1 + a2), y = m + b0 (x − m) + e1, e1 ← b1 (x − y) + e2 +
 * (b2 − a2)(m − y), e2 ← b2 (x − y), m ← y. The same filter; but where the direct form sums terms
 * of the size of g that cancel to the size of g (a1 ≈ −2, a2 ≈ 1 for τ ≫ dt) and so loses, in
 * float, ε·g per sample to an integrator with a gain near 1/(1 − p)², this form only carries the
 * deviations, and its DC gain is exactly 1. z = [e1 (3 axes), e2 (3), m (3)]. */
static inline void coahrs_acc_filter_step_(const coahrs_real coef[5], const coahrs_real x[3], coahrs_real z[9], coahrs_real y[3]) {
    int i;
    for (i = 0; i < 3; ++i) {
        const coahrs_real m = z[6 + i];
        y[i] = m + coef[0] * (x[i] - m) + z[i];
        z[i] = coef[1] * (x[i] - y[i]) + z[3 + i] + (coef[2] - coef[4]) * (m - y[i]);
        z[3 + i] = coef[2] * (x[i] - y[i]);
        z[6 + i] = y[i];
    }
}

/* The filter's states for a steady input x (output x from the first sample on). */
static inline void coahrs_acc_filter_init_(const coahrs_real x[3], coahrs_real z[9]) {
    int i;
    for (i = 0; i < 3; ++i) {
        z[i] = COAHRS_R(0.0);
        z[3 + i] = COAHRS_R(0.0);
        z[6 + i] = x[i];
    }
}

/* The level the filter holds: its output if the input stayed at it, m + e1/(1 − b0) (the direct
 * form's z1/(1 − b0)). */
static inline coahrs_real coahrs_acc_filter_level_(const coahrs_real coef[5], const coahrs_real z[9], int i) {
    return z[6 + i] + z[i] / (COAHRS_R(1.0) - coef[0]);
}

/**
 * @brief One accelerometer sample through the filter (tau > 0), its time constant following the
 *        data once the filter runs (coahrs_acc_filter_adapt: tau_clean, clean_tol, g_ref; tau_clean
 *        0 keeps tau).
 * @param q      the predicted attitude [w,x,y,z].
 * @param acc    specific force (body axes, any unit).
 * @param dt_acc time since the previous accelerometer sample (s).
 * @param f_n    the filtered specific force's unit direction in earth axes (through q ⊗ q̄_g).
 * @return 0 when that direction does not exist (zero or non-finite).
 */
static inline int coahrs_acc_filter_update(CoahrsAccFilter *f, coahrs_real tau, coahrs_real tau_clean, coahrs_real clean_tol,
                                           coahrs_real g_ref, const coahrs_real q[4], const coahrs_real acc[3],
                                           coahrs_real dt_acc, coahrs_real f_n[3]) {
    coahrs_real a_i[3];
    coahrs_real a_f[3];
    int i;
    coahrs_quat_rotate(f->quat_gyr, acc, a_i);
    if (coahrs_acc_filter_warming(f, tau)) {
        /* Warm-up: the running mean of the samples so far, the filter held steady at it (the
         * coefficients stay those of the start's step until the filter runs). */
        const coahrs_real n = f->warm_n + COAHRS_R(1.0);
        for (i = 0; i < 3; ++i) {
            a_f[i] = f->warm_mean[i] + (a_i[i] - f->warm_mean[i]) / n;
        }
        if (isfinite(a_f[0]) && isfinite(a_f[1]) && isfinite(a_f[2])) {
            f->warm_n = n;
            for (i = 0; i < 3; ++i) {
                f->warm_mean[i] = a_f[i];
            }
        } else {
            /* A sample so large that the mean overflows: left out, the mean kept. */
            for (i = 0; i < 3; ++i) {
                a_f[i] = f->warm_mean[i];
            }
        }
        coahrs_acc_filter_init_(a_f, f->z);
    } else {
        coahrs_acc_filter_adapt(f, tau, tau_clean, clean_tol, a_i, g_ref, dt_acc);
        if (dt_acc != f->dt) {
            coahrs_acc_filter_new_step_(f, tau, a_i, dt_acc);
        }
        if (dt_acc >= COAHRS_R(2.0) * tau) {
            /* Beyond the bilinear transform's useful range (its coefficients turn unstable near
             * 3 τ): nothing to filter, and the filter waits at this sample. */
            coahrs_acc_filter_init_(a_i, f->z);
            for (i = 0; i < 3; ++i) {
                a_f[i] = a_i[i];
            }
        } else {
            coahrs_acc_filter_step_(f->coef, a_i, f->z, a_f);
        }
    }
    /* Back to body axes through the gyro frame, then to earth axes through q, as one rotation
     * by q ⊗ q̄_gyr; its direction is the LMA's specific force. */
    {
        coahrs_real q_rel[4];
        coahrs_quat_conj(f->quat_gyr, q_rel);
        coahrs_quat_mul(q, q_rel, q_rel);
        coahrs_quat_rotate(q_rel, a_f, a_i);
    }
    return coahrs_vec_normalize(a_i, f_n);
}

/**
 * @brief Coefficients [b0, b1, b2, a1, a2] of the second-order Butterworth low-pass (bilinear
 *        transform) with corner frequency f_c = √2/(2πτ), for a step of dt (s); a step of 2τ or
 *        more gets those of 2τ.
 */
void coahrs_acc_filter_coeffs(coahrs_real tau, coahrs_real dt, coahrs_real coef[5]);

#ifdef __cplusplus
}
#endif

#endif /* COAHRS_ACC_FILTER_H */
