/**
 * @file hard_iron.h
 * @brief Online hard-iron tracking of the extended variant (docs/algorithm.md, "Online hard-iron
 *        tracking").
 *
 * An offset b fixed to the sensor puts the field samples on a sphere ‖m − b‖ = r, i.e.
 * ‖m‖² = 2 m·b + c with c = r² − ‖b‖²: linear least squares in (b, c), here exponentially
 * weighted. The fit is adopted only when the samples lie on a sphere (an earth-fixed disturbance
 * or soft iron does not) and b is well determined (the motion explored every direction).
 *
 * Settings (CoahrsParams, params.h): mag_hard_iron_tau (s), mag_hard_iron_min_spread,
 * mag_hard_iron_max_error, mag_hard_iron_max_residual (fractions of F = RMS ‖m‖, or F²).
 */
#ifndef COAHRS_HARD_IRON_H
#define COAHRS_HARD_IRON_H

#include "coahrs/common.h"
#include "coahrs/params.h"

#ifdef __cplusplus
extern "C" {
#endif

/** State of the fit (part of CoahrsState). */
typedef struct {
    coahrs_real offset[3]; /**< adopted hard-iron offset (magnetometer unit, body axes). */
    coahrs_real scale;     /**< the fit's unit: norm of the first field seen (0: none yet). */
    coahrs_real radius;    /**< radius r of the adopted fit (magnetometer unit); 0: none adopted
                                since the fit last (re)started. */
    coahrs_real sums[15];  /**< exponentially weighted sums of the fit (weight dt, forgetting
                                mag_hard_iron_tau), m in units of `scale`, y = ‖m‖²:
                                Σw, Σw m (3), Σw m mᵀ (6: xx xy xz yy yz zz), Σw y m (3),
                                Σw y, Σw y². */
} CoahrsHardIron;

/** No offset, no fit. */
void coahrs_hard_iron_reset(CoahrsHardIron *h);

/**
 * @brief Add one field sample to the fit and adopt its offset when it is trustworthy.
 * @param mag finite field sample (body axes, any unit, not zero).
 * @param dt  its weight and forgetting step (s, > 0).
 * @return 1 when an offset was adopted on a new sphere (not a drift of the adopted one): the
 *         field's reference must then be learned again (coahrs_mag_monitor_forget).
 */
int coahrs_hard_iron_update(CoahrsHardIron *h, const CoahrsParams *p, const coahrs_real mag[3], coahrs_real dt);

#ifdef __cplusplus
}
#endif

#endif /* COAHRS_HARD_IRON_H */
