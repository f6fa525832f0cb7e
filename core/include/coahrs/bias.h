/**
 * @file bias.h
 * @brief Gyroscope bias estimate of the extended variant (docs/algorithm.md, "Gyro bias at rest",
 *        "Gyro bias in motion, and the bias bound").
 *
 * Two ways in: at rest, the bias is the low-passed rate (its running mean from the rest's start,
 * then averaged over bias_rest_tau); in motion, a Kalman filter on the inclination corrections
 * (coahrs_bias_filter_step; or, bias_sigma_motion = 0, integral action on the observer's error)
 * and integral action on the heading error. Both keep every component within ±bias_max.
 *
 * Settings (CoahrsParams, params.h): bias_max (rad/s), bias_gain, bias_gain_head (1/s²),
 * bias_sigma_motion (rad/s), bias_forgetting_time (s); bias_rest_tau (s) reaches it as the gain of
 * the average at rest.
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
    /* In motion, the Kalman filter (bias_sigma_motion > 0): */
    coahrs_real p[9];     /**< covariance of the bias (rad²/s², row-major). */
    coahrs_real r_lp[12]; /**< the first two rows of the attitude's rotation matrix R (body → earth),
                               low-passed as the specific force is (the accelerometer filter's
                               coefficients): two states per entry. */
    coahrs_real rb_lp[4]; /**< the same of (R b)ₓ, (R b)ᵧ; both start from zero at the reset (below). */
    /* Until the first rest, the same filter from the wide prior (coahrs_bias_filter_step): */
    coahrs_real wide_gyr[3]; /**< its bias (rad/s, body axes). */
    coahrs_real wide_p[9];   /**< its covariance (rad²/s²), from (bias_max / 2)². */
    coahrs_real wide;        /**< 1 while it runs: bias_sigma_init < bias_max / 2, no rest yet, not adopted. */
    coahrs_real rest_age;   /**< time since the bias was last averaged at a rest (s; 1e30: never since the
                                 reset): the estimate counts as converged for bias_forgetting_time after. */
    /* A rest's end takes back what its last samples taught (coahrs_bias_rest_mark, _rest_end): */
    coahrs_real back_gyr[3]; /**< the bias as it was one to two mark periods ago in this rest (rad/s). */
    coahrs_real mark_gyr[3]; /**< the bias at the last mark (rad/s). */
    coahrs_real mark_age;    /**< time since the last mark (s). */
} CoahrsBias;

/** The largest of the Kalman filter's variances on the three body axes (rad²/s²); while the wide
 *  prior's filter runs, of both filters' (the prior is in question until then). */
coahrs_real coahrs_bias_variance_max(const CoahrsBias *bias);

/**
 * @brief 1 when the bias is known within about 0.2 °/s on every axis (COAHRS_FLAG_BIAS_CONVERGED):
 *        averaged at a rest less than bias_forgetting_time ago, or the Kalman filter's standard
 *        deviation (√ of P's diagonal) at most 0.2 °/s on all three body axes.
 */
int coahrs_bias_converged(const CoahrsBias *bias, const CoahrsParams *p);

/**
 * @brief In motion, the Kalman filter (as VQF's, Laidig & Seel 2023): one step per accelerometer sample.
 *
 * A bias error turns the gyro-integrated attitude at R (b − b̂) in the earth frame; the
 * accelerometer filter passes that through its low-pass, and the inclination correction undoes
 * it: the correction's rate c (earth frame, horizontal) is −LP(R (b − b̂)). So
 * z = −c + LP(R b̂) = LP(R b) ≈ LP(R) b for a bias constant over the filter's time, a measurement
 * of b through H = the horizontal rows of LP(R) (the inclination does not see the vertical: the
 * heading's integral does). The low-passes start at zero, not steady: the drift acts from the
 * accelerometer filter's start, so H grows over its time constant and the first measurements
 * count for little (started steady, they counted in full while the filter showed only part of the
 * drift: the filter believed a third of a 4.5 °/s bias for 10 s); and they start again wherever
 * that filter starts again from a steady state (coahrs_bias_filter_restart). Its error is bias_sigma_motion;
 * the variance grows by (0.1 °/s)² per bias_forgetting_time (VQF's), starts at σ₀² =
 * bias_sigma_init², and each innovation is clipped to ±bias_max (no bias is larger). 2×2 per sample.
 *
 * The prior is a property of the sensor, and a wrong one is costly either way: σ₀ = 0.5 °/s (VQF's)
 * for a calibrated gyro pulls a consumer gyro's 4.5 °/s bias towards zero for minutes (0.4 °/s
 * left after 60 s); a wide prior takes a calibrated gyro's first accelerations for bias (OpenAXES:
 * docs/algorithm.md). So until the first rest a second filter runs on the same measurements from
 * the wide prior, σ = bias_max / 2 (a gyro specified at the bound), and where the two biases differ
 * by more than σ₀ the prior was wrong: this filter takes the wide one's bias and covariance (for
 * good, until a reset). σ₀ because on the calibrated gyros of OpenAXES the two stay within
 * 0.41 °/s of each other, and half of it switched there and lost what the narrow prior is for.
 *
 * @param q       the corrected attitude; coef the accelerometer filter's coefficients for dt (s).
 * @param rate    c: the inclination correction's rate on this sample (rad/s, earth x, y).
 * @param measure 0: the filters and the variance go on, no measurement (at rest, a gated sample).
 */
void coahrs_bias_filter_step(CoahrsBias *bias, const CoahrsParams *p, const coahrs_real q[4], const coahrs_real coef[5],
                             const coahrs_real rate[2], int measure, coahrs_real dt);

/** Zero bias, the filter's variance at σ₀². */
void coahrs_bias_reset(CoahrsBias *bias, const CoahrsParams *p);

/**
 * @brief The accelerometer filter starts from a steady state (at a gap's or a levelling's sample,
 *        and where its warm-up's running mean ends): the low-passes that model it, H = LP(R) and
 *        LP(R b̂), start from zero there too, as at the reset.
 *
 * A filter held steady at a level and then fed a drift shows that drift from then on, through its
 * own step response; low-passes that had run through the warm-up claimed part of it at once, and
 * the first measurements, which showed none yet, taught the filter that there was no bias (a
 * start from data in motion, the MTi's bias: 5.9° off 8 s in and 0.6 °/s left after 10 s,
 * against 4.4° and 0.3 °/s with the restart; bench/convergence.py). The caller restarts them at
 * the warm-up only on samples with a trusted field (core/src/extended.c): without one, those
 * first measurements confirm the prior, and the prior is what a start in motion needs there, where
 * no field brings back the heading that the vertical part of a wrong bias turns (OpenAXES, 6D,
 * the robot's first accelerations: with the restart half the sensors took them for a bias of
 * 0.65-1.18 °/s, and the relative rotation angle went from 1.41° to 2.17°; docs/algorithm.md).
 */
void coahrs_bias_filter_restart(CoahrsBias *bias);

/**
 * @brief At rest: b ← clamp(b + k (ω_lp − b), ±bias_max), the rest detector's low-passed rate
 *        ω_lp (rad/s) averaged with gain k (the caller's: the running mean's from the rest's start,
 *        at least 1 − exp(−Δt/bias_rest_tau)).
 *
 * With the Kalman filter on (bias_sigma_motion > 0), the rest also measures b directly for its
 * variance: P ← P − P (P + w I)⁻¹ P, w of VQF's form for a steady state of (0.2 °/s)² (VQF's
 * 0.03 °/s left the filter so sure after a rest that it no longer followed BROAD's bias in motion:
 * 1.85° instead of 1.82°, 7 of 10 trials better than VQF instead of 9). dt: the step (s).
 */
void coahrs_bias_learn_at_rest(CoahrsBias *bias, const CoahrsParams *p, const coahrs_real rate_lp[3], coahrs_real k,
                               coahrs_real dt);

/**
 * @brief At each sample of a rest, after it is averaged: marks the bias every `period` seconds
 *        (first: the rest's first sample, whose averaged bias is then both marks), so that back_gyr
 *        is the bias one to two periods ago, and never the bias from before the rest (period:
 *        rest_filter_tau / 2, s; dt the step, s).
 *
 * A movement starts slowly: its first samples pass the rest detector's tests, whose low-passes
 * see a deviation only some rest_filter_tau later, and the bias averaged them (the simulator's
 * robot, moves ending and starting smoothly with pauses of 0.5-2 s: 6D inclination 1.13° in the
 * median of 16 seeds, the bias 0.149 °/s off, VQF 0.82°; with the rest's end taken back 0.72° and
 * 0.091 °/s; docs/algorithm.md). One to two periods of τ/2: τ/5 left 0.85°, τ/3 0.83°, 0.7 τ 0.83°
 * (τ/2 0.80°; measured with the marks before the averaging).
 * The rest's first sample keeps what it learned (the running mean takes the low-passed rate in
 * full there): taken back to the bias from before the rest, a consumer gyro's 3-5 °/s bias on the
 * same path was never learned at a short pause (9D 6.2° in the median against 1.1°).
 */
void coahrs_bias_rest_mark(CoahrsBias *bias, int first, coahrs_real period, coahrs_real dt);

/** @brief The first sample after a rest: the bias goes back to back_gyr (coahrs_bias_rest_mark). */
void coahrs_bias_rest_end(CoahrsBias *bias);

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
            if (bias->wide != COAHRS_R(0.0)) {
                /* the wide prior's filter gets the same steps (the vertical from the heading), so that
                 * the two differ by what the prior makes of the inclination only */
                bias->wide_gyr[i] = coahrs_bias_clamp_(bias->wide_gyr[i] - step, p->bias_max);
            }
        }
    }
}

#ifdef __cplusplus
}
#endif

#endif /* COAHRS_BIAS_H */
