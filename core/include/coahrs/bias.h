/**
 * @file bias.h
 * @brief Gyroscope bias estimate of the extended variant (docs/algorithm.md, "Gyro bias at rest",
 *        "Gyro bias in motion, and the bias bound").
 *
 * Two ways in: at rest, the bias is the low-passed rate (averaged over bias_rest_tau); in motion,
 * integral action on the observer's error. Both keep every component within ±bias_max.
 *
 * Settings (CoahrsParams, params.h): bias_max (rad/s), bias_gain, bias_gain_head (1/s²);
 * bias_rest_tau (s) reaches it as the gain of the average at rest.
 */
#ifndef COAHRS_BIAS_H
#define COAHRS_BIAS_H

#include <math.h>

#include "coahrs/common.h"
#include "coahrs/params.h"

#ifdef __cplusplus
extern "C" {
#endif

/** State of the bias estimate (part of CoahrsState). */
typedef struct {
    coahrs_real gyr[3]; /**< estimated gyroscope bias (rad/s, body axes), subtracted from ω. */
    coahrs_real rested; /**< 1 once a rest was detected since the reset (the bias learned there; the
                             warm-up gains warmup_k_lin_head, warmup_bias_gain_head end), else 0. */
} CoahrsBias;

/** Zero bias. */
void coahrs_bias_reset(CoahrsBias *bias);

/**
 * @brief At rest: b ← clamp(b + k (ω_lp − b), ±bias_max), the rest detector's low-passed rate
 *        ω_lp (rad/s) averaged with gain k = 1 − exp(−Δt/bias_rest_tau).
 */
void coahrs_bias_learn_at_rest(CoahrsBias *bias, const CoahrsParams *p, const coahrs_real rate_lp[3], coahrs_real k);

/**
 * @brief In motion: one step of the integral action on the observer's error.
 *
 * A bias b makes the prediction run ahead by b·dt per sample, which the error (half-angle vector)
 * shows as −b/2 per second: b ← b − 2 k_i dt_a R(q)ᵀ [e₁, e₂, 0] − 2 k_h dt_m R(q)ᵀ [0, 0, e₃], with
 * k_i = bias_gain while the inclination was corrected and k_h = gain_head while the field is
 * trusted (each 0 otherwise, and for a sensor interval over 0.2 s: after an outage the error holds
 * the drift of the whole outage, not a bias).
 *
 * @param z_b        the earth's vertical axis in body axes, R(q)ᵀ ẑ, q the corrected attitude.
 * @param e          earth-frame error [e₁, e₂, e₃] (inclination, heading).
 * @param e_b        the same error in body axes, R(q)ᵀ e.
 * @param incl_ok    1 when e₁, e₂ came from an accelerometer sample; dt_acc its interval (s).
 * @param head_trusted 1 when e₃ came from a trusted field; dt_mag its interval (s).
 * @param gain_head  k_h (1/s²): bias_gain_head, or more before the first rest (warmup_bias_gain_head).
 */
/* Inline (like quaternion.h and lma.h), so that the observer's loop inlines it. clamp to ±max as
 * x < −max ? −max : (x > max ? max : x), which lets NaN through. */
static inline coahrs_real coahrs_bias_clamp_(coahrs_real x, coahrs_real max) {
    return x < -max ? -max : (x > max ? max : x);
}

static inline void coahrs_bias_learn_in_motion(CoahrsBias *bias, const CoahrsParams *p, const coahrs_real z_b[3],
                                               const coahrs_real e[3], const coahrs_real e_b[3], int incl_ok,
                                               coahrs_real dt_acc, int head_trusted, coahrs_real dt_mag,
                                               coahrs_real gain_head) {
    /* The inclination error sees the horizontal part of the bias; the heading error, with its own
     * gain and only while the field agrees with the reference (a disturbance would wind the
     * integrator up), the vertical part, which the inclination sees only as far as the body turns
     * it away from the vertical. */
    const coahrs_real k_i = incl_ok && dt_acc <= COAHRS_R(0.2) ? COAHRS_R(2.0) * p->bias_gain * dt_acc
                                                             : COAHRS_R(0.0);
    const coahrs_real k_h = head_trusted && dt_mag <= COAHRS_R(0.2)
                                ? COAHRS_R(2.0) * gain_head * dt_mag
                                : COAHRS_R(0.0);
    /* R(q)ᵀ [k_i e₀, k_i e₁, k_h e₂] = k_i R(q)ᵀ e + (k_h − k_i) e₂ R(q)ᵀ ẑ. */
    const coahrs_real kz = (k_h - k_i) * e[2];
    int i;
    for (i = 0; i < 3; ++i) {
        const coahrs_real step = k_i * e_b[i] + kz * z_b[i];
        const coahrs_real b = coahrs_bias_clamp_(bias->gyr[i] - step, p->bias_max);
        if (isfinite(b)) { /* clamp lets NaN through */
            bias->gyr[i] = b;
        }
    }
}

#ifdef __cplusplus
}
#endif

#endif /* COAHRS_BIAS_H */
