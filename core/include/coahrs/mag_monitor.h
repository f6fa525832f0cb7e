/**
 * @file mag_monitor.h
 * @brief Magnetic field reference and disturbance monitor of the extended variant
 *        (docs/algorithm.md, "Learned field, disturbance detection, new fields").
 *
 * The field's norm and dip are learned while they agree with the reference; a sample whose norm
 * or dip departs from it is disturbed (no heading correction, or a weakened one); after a
 * disturbance the field must agree again for mag_recover_time; a disturbance that agrees with its
 * own running mean for mag_new_field_time becomes the new reference (the sensor moved).
 *
 * Settings (CoahrsParams, params.h): mag_rejection, mag_norm_tol, mag_dip_tol (rad),
 * mag_disturbed_gain, mag_recover_time (s), mag_new_field_time (s), mag_inclination_from_data;
 * mag_ref_tau (s) reaches it as the gain of its running means.
 */
#ifndef COAHRS_MAG_MONITOR_H
#define COAHRS_MAG_MONITOR_H

#include <math.h>

#include "coahrs/common.h"
#include "coahrs/params.h"
#include "coahrs/quaternion.h"

#ifdef __cplusplus
extern "C" {
#endif

/** State of the monitor (part of CoahrsState). */
typedef struct {
    coahrs_real norm_ref;  /**< learned field norm (magnetometer unit; 0: unknown). */
    coahrs_real dip_ref;   /**< learned dip angle (rad, positive below the horizon). */
    coahrs_real cand_norm; /**< running mean norm of a lasting disturbance (new-field candidate). */
    coahrs_real cand_dip;  /**< running mean dip of that candidate (rad). */
    coahrs_real cand_time; /**< how long the candidate has stayed self-consistent (s). */
    coahrs_real ok_time;   /**< how long the field has agreed with the reference (s). */
    coahrs_real warm_field[3]; /**< during the accelerometer filter's warm-up after a start that learned the
                                    field: the sum of the unit field in the filter's gyro frame (zero: no
                                    warm-up of the field), whose angle to the mean specific force is the dip. */
} CoahrsMagMonitor;

/** Nothing learned; the dip starts at dip0 (rad: the parameter mag_inclination). */
void coahrs_mag_monitor_reset(CoahrsMagMonitor *m, coahrs_real dip0);

/**
 * @brief The observer's initialisation with a field: the reference from this sample, unless one
 *        is known already (after a gap: the gap did not change the field).
 * @param dip_from_data 1: the dip from this sample, asin(−f̂·ĥ); 0: keep dip_ref.
 * @param f_b, h_b unit specific force and field (body axes); mag_norm the field's norm.
 */
void coahrs_mag_monitor_start(CoahrsMagMonitor *m, int dip_from_data, const coahrs_real f_b[3], const coahrs_real h_b[3],
                              coahrs_real mag_norm);

/** A new hard-iron offset: the field's norm and dip are learned again from the corrected samples. */
static inline void coahrs_mag_monitor_forget(CoahrsMagMonitor *m) {
    m->norm_ref = COAHRS_R(0.0);
    m->warm_field[0] = m->warm_field[1] = m->warm_field[2] = COAHRS_R(0.0);
}

/**
 * @brief Warm-up (the accelerometer filter's first τ after a start that learned the field): one
 *        more field sample h_i (unit, in the filter's gyro frame) into the sum; with dip_from_data the
 *        dip is that of the mean field against the mean specific force f_i (same frame, any norm),
 *        not one sample's, which in motion is off by the angle of its linear acceleration.
 * @return 1 while the warm-up lasts (the field is then not tested as disturbed: the reference is
 *         still being learned), 0 when there is none.
 */
int coahrs_mag_monitor_warm(CoahrsMagMonitor *m, int dip_from_data, const coahrs_real f_i[3], const coahrs_real h_i[3]);

/** Dip angle (rad, positive below the horizon) of the field m_e (earth axes, norm `norm`), `up`
 * the unit vertical: −up·m̂ is the sine of the dip. */
static inline coahrs_real coahrs_mag_dip(const coahrs_real up[3], const coahrs_real m_e[3], coahrs_real norm) {
    const coahrs_real s = -coahrs_vec_dot(up, m_e) / norm;
    return COAHRS_ASIN(s < COAHRS_R(-1.0) ? COAHRS_R(-1.0) : (s > COAHRS_R(1.0) ? COAHRS_R(1.0) : s));
}

/* Private to the core (core/src/mag_monitor.c): a disturbed sample, tested as a new field. A
 * field that departs from the reference but agrees with itself for long enough (its own running
 * mean within the tolerances for mag_new_field_time) is the new local field (the sensor moved),
 * not a passing disturbance. Returns 1 when it is adopted now. */
int coahrs_mag_monitor_candidate_(CoahrsMagMonitor *m, const CoahrsParams *p, coahrs_real mag_norm, coahrs_real dip,
                                  coahrs_real dt_mag, coahrs_real k);

/* The per-sample step is inline (like quaternion.h and lma.h), so that the observer's loop inlines
 * it; the new-field test, on disturbed samples only, is not. */

/**
 * @brief One field sample: learn, test, decide how the heading may be corrected.
 * @param mag_norm, dip the sample's norm and dip (coahrs_mag_dip through the predicted attitude).
 * @param dt_mag time since the previous field sample (s).
 * @param k      gain 1 − exp(−dt_mag/mag_ref_tau) of the running means.
 * @param flags  COAHRS_FLAG_MAG_DISTURBED and COAHRS_FLAG_MAG_NEW_FIELD are or-ed in.
 * @param trusted 1 when the field agrees with the reference (full heading gains; the bias may
 *               learn from the heading error).
 * @param gain_scale fraction of the heading gains to apply: 1, or mag_disturbed_gain while disturbed.
 * @param warm   1 during the warm-up (coahrs_mag_monitor_warm): no disturbance test.
 * @return 1 when the heading is corrected from this sample.
 */
static inline int coahrs_mag_monitor_update(CoahrsMagMonitor *m, const CoahrsParams *p, coahrs_real mag_norm,
                                            coahrs_real dip, coahrs_real dt_mag, coahrs_real k, uint32_t *flags,
                                            int *trusted, coahrs_real *gain_scale, int warm) {
    int disturbed = 0;
    int use = 0;
    *trusted = 0;
    *gain_scale = COAHRS_R(1.0);
    if (m->norm_ref <= COAHRS_R(0.0)) {
        /* First field seen (the attitude came from acc only or an explicit quaternion). */
        m->norm_ref = mag_norm;
        if (p->mag_inclination_from_data) {
            m->dip_ref = dip;
        }
    }
    if (p->mag_rejection && !warm) {
        disturbed = COAHRS_FABS(mag_norm / m->norm_ref - COAHRS_R(1.0)) > p->mag_norm_tol ||
                    COAHRS_FABS(dip - m->dip_ref) > p->mag_dip_tol;
    }
    if (!disturbed) {
        m->ok_time += dt_mag;
        m->cand_time = COAHRS_R(0.0);
    } else {
        m->ok_time = COAHRS_R(0.0);
    }
    if (!disturbed && m->ok_time >= p->mag_recover_time) {
        /* Agrees with the reference: learn it (slowly) and trust the heading. */
        m->norm_ref += k * (mag_norm - m->norm_ref);
        if (p->mag_inclination_from_data) {
            m->dip_ref += k * (dip - m->dip_ref);
        }
        use = 1;
        *trusted = 1;
    } else if (!disturbed) {
        *flags |= COAHRS_FLAG_MAG_DISTURBED; /* still recovering */
    } else {
        *flags |= COAHRS_FLAG_MAG_DISTURBED;
        if (p->mag_new_field_time > COAHRS_R(0.0) && coahrs_mag_monitor_candidate_(m, p, mag_norm, dip, dt_mag, k)) {
            *flags |= COAHRS_FLAG_MAG_NEW_FIELD;
            use = 1;
            *trusted = 1;
        }
    }
    if (!use && p->mag_disturbed_gain > COAHRS_R(0.0)) {
        use = 1;
        *gain_scale = p->mag_disturbed_gain;
    }
    return use;
}

#ifdef __cplusplus
}
#endif

#endif /* COAHRS_MAG_MONITOR_H */
