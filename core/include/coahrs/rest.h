/**
 * @file rest.h
 * @brief Rest detector of the extended variant (docs/algorithm.md, "Gyro bias at rest").
 *
 * At rest the rate and the accelerometer are both quiet, for rest_min_time. Quiet means close to
 * their own low-passed values (a deviation grows as soon as motion starts, where the low-passed
 * rate alone lags, so the bias does not learn from the first samples of a movement) and a
 * low-passed rate that is small. The detector also holds g_ref, the norm of the specific force
 * learned at rest: the unit of its accelerometer threshold and of the accelerometer rejection.
 *
 * Settings (CoahrsParams, params.h): rest_gyr_th (rad/s), rest_acc_th (fraction of g),
 * rest_min_time (s); rest_filter_tau (s) reaches it as the gains of its filters.
 */
#ifndef COAHRS_REST_H
#define COAHRS_REST_H

#include <math.h>

#include "coahrs/common.h"
#include "coahrs/params.h"
#include "coahrs/quaternion.h"

#ifdef __cplusplus
extern "C" {
#endif

/** State of the rest detector (part of CoahrsState). */
typedef struct {
    coahrs_real gyr_lp[3];    /**< low-passed rate (rad/s). */
    coahrs_real acc_lp[3];    /**< low-passed specific force (accelerometer unit). */
    coahrs_real dev[2];       /**< low-passed squared deviations from those: rate ((rad/s)²), acc (unit²). */
    coahrs_real weight[2];    /**< the share of each filter's memory (rate, acc) that lies in the current
                                   quiet stretch (0 … 1; 0: the next sample restarts it). */
    coahrs_real time;         /**< how long the rest conditions have held (s). */
    coahrs_real acc_norm_ref; /**< learned ‖g‖ in the accelerometer's unit (0: unknown). */
} CoahrsRest;

/** Forget everything (g_ref included). */
void coahrs_rest_reset(CoahrsRest *rest);

/**
 * @brief Start the filters afresh (the observer's initialisation): their weights to 0, so the next
 *        sample is the first of their memory; g_ref from acc_norm (> 0, the specific force's norm)
 *        where none is known.
 */
void coahrs_rest_start(CoahrsRest *rest, coahrs_real acc_norm);

/* The per-sample pieces are inline (like quaternion.h and lma.h), so that the observer's loop
 * inlines them. */

/* The filters and the squared deviations, y ← y + (k / w) (x − y), w ← w + k (1 − w) the filter's
 * weight since the current quiet stretch began (returns 0 for a reading whose square overflows, the
 * filters restored): the gyroscope's step with each gyro sample, the accelerometer's with each of
 * its own (a slower accelerometer holds its deviation in between). Mean squared deviations over the
 * same time constant: one noisy sample does not end a rest, and the test does not depend on the
 * sampling rate. The gain k / w makes each filter the mean of the stretch's samples until they fill
 * its memory: a filter that remembered the motion before the stretch (a turn at 90 °/s) took 4 s
 * to forget it, so a rest was found 4 s in, not rest_min_time in (bench/bias_motion.py: the bias
 * error 3 s into a rest 0.215 → 0.057 °/s, the noise's floor 0.052). */
static inline int coahrs_rest_filters_(CoahrsRest *rest, const coahrs_real gyr[3], const coahrs_real *acc, coahrs_real k_g,
                                       coahrs_real k_a) {
    coahrs_real dev[3];
    coahrs_real saved[8];
    coahrs_real g; /* a filter's gain k / w */
    int i;
    for (i = 0; i < 3; ++i) {
        saved[i] = rest->gyr_lp[i];
        saved[3 + i] = rest->acc_lp[i];
    }
    saved[6] = rest->dev[0];
    saved[7] = rest->dev[1];
    rest->weight[0] += k_g * (COAHRS_R(1.0) - rest->weight[0]);
    g = rest->weight[0] > COAHRS_R(0.0) ? k_g / rest->weight[0] : COAHRS_R(0.0);
    for (i = 0; i < 3; ++i) {
        rest->gyr_lp[i] += g * (gyr[i] - rest->gyr_lp[i]);
        dev[i] = gyr[i] - rest->gyr_lp[i];
    }
    rest->dev[0] += g * (coahrs_vec_dot(dev, dev) - rest->dev[0]);
    if (acc != NULL) {
        rest->weight[1] += k_a * (COAHRS_R(1.0) - rest->weight[1]);
        g = rest->weight[1] > COAHRS_R(0.0) ? k_a / rest->weight[1] : COAHRS_R(0.0);
        for (i = 0; i < 3; ++i) {
            rest->acc_lp[i] += g * (acc[i] - rest->acc_lp[i]);
            dev[i] = acc[i] - rest->acc_lp[i];
        }
        rest->dev[1] += g * (coahrs_vec_dot(dev, dev) - rest->dev[1]);
    }
    /* The low-passed values were finite; one that overflowed makes its squared deviation
     * infinite or NaN, so the two deviations tell. */
    if (!(isfinite(rest->dev[0]) && isfinite(rest->dev[1]))) {
        /* A reading so large that its square overflows: not rest, and the filters keep their
         * values (an Inf in them would never wash out). */
        for (i = 0; i < 3; ++i) {
            rest->gyr_lp[i] = saved[i];
            rest->acc_lp[i] = saved[3 + i];
        }
        rest->dev[0] = saved[6];
        rest->dev[1] = saved[7];
        return 0;
    }
    return 1;
}

/**
 * @brief One sample of the detector.
 * @param gyr rate (rad/s), or NULL when the gyro sample is unusable (then not rest).
 * @param acc specific force, or NULL when there is no accelerometer sample (its filter holds).
 * @param k_g, k_a gains 1 − exp(−Δt/rest_filter_tau) of the rate's and the accelerometer's
 *            filters (Δt and Δt_a: the time since each sensor's previous sample).
 * @param dt  the gyro's time step (s): how much longer rest has lasted.
 * @param bias, margin the gyro bias estimate (rad/s; NULL: none) and how far it may be off (rad/s,
 *            ≥ 0): the low-passed rate is small when it is within rest_gyr_th of zero, or within
 *            rest_gyr_th + margin of the bias (a consumer gyro's bias of 3 °/s is above
 *            rest_gyr_th: without the second test such a sensor never rests).
 * @return 1 at rest: the conditions hold on this sample and have held for rest_min_time (to
 *         half a step).
 *         Where they do not, the stretch starts again: time, weights and deviations to 0, so the
 *         next sample is the first of the filters' new memory.
 */
static inline int coahrs_rest_update(CoahrsRest *rest, const CoahrsParams *p, const coahrs_real *gyr,
                                     const coahrs_real *acc, coahrs_real k_g, coahrs_real k_a, coahrs_real dt,
                                     const coahrs_real bias[3], coahrs_real margin) {
    if (gyr != NULL) {
        const int finite = coahrs_rest_filters_(rest, gyr, acc, k_g, k_a);
        const coahrs_real th_a = p->rest_acc_th * rest->acc_norm_ref;
        const coahrs_real th_b = p->rest_gyr_th + margin;
        int small = coahrs_vec_dot(rest->gyr_lp, rest->gyr_lp) < p->rest_gyr_th * p->rest_gyr_th;
        if (!small && bias != NULL) {
            const coahrs_real d[3] = {rest->gyr_lp[0] - bias[0], rest->gyr_lp[1] - bias[1], rest->gyr_lp[2] - bias[2]};
            small = coahrs_vec_dot(d, d) < th_b * th_b;
        }
        if (finite && rest->dev[0] < p->rest_gyr_th * p->rest_gyr_th && small &&
            rest->dev[1] < th_a * th_a) {
            rest->time += dt;
            /* half a step's slack: the sample that completes rest_min_time, whichever way the sum
             * of the steps rounds (float and double flagged a rest a sample apart, and a rest that
             * ended on that sample in one precision only); time > 0: the conditions hold on this
             * sample too (matters when rest_min_time is 0) */
            return rest->time > COAHRS_R(0.0) && rest->time + COAHRS_R(0.5) * dt >= p->rest_min_time;
        }
    }
    rest->time = COAHRS_R(0.0);
    rest->weight[0] = COAHRS_R(0.0);
    rest->weight[1] = COAHRS_R(0.0);
    rest->dev[0] = COAHRS_R(0.0);
    rest->dev[1] = COAHRS_R(0.0);
    return 0;
}

/** g_ref from this sample's norm if none is known yet (an attitude set explicitly, not from data). */
static inline void coahrs_rest_gravity_if_unknown(CoahrsRest *rest, coahrs_real acc_norm) {
    if (rest->acc_norm_ref <= COAHRS_R(0.0)) {
        rest->acc_norm_ref = acc_norm;
    }
}

/** At rest the specific force is g: average its norm acc_norm into g_ref with gain k. */
static inline void coahrs_rest_learn_gravity(CoahrsRest *rest, coahrs_real acc_norm, coahrs_real k) {
    rest->acc_norm_ref += k * (acc_norm - rest->acc_norm_ref);
}

#ifdef __cplusplus
}
#endif

#endif /* COAHRS_REST_H */
