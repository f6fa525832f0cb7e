/**
 * @file observer.h
 * @brief The complementary observer (CO) of Fourati et al. 2014, eqs. 7-13, fed by the LMA step.
 *
 * Parameters (set by the user), derived coefficients (computed from them by
 * coahrs_observer_set_params) and state (changed by every update) are kept apart, so that the
 * state can be saved and restored exactly. No heap, no globals, no I/O: the caller owns the
 * CoahrsObserver object.
 *
 * Per sample: predict with the gyroscope (eq. 1, zero-order hold), compute the measured attitude
 * q_m by the LMA step (Section II-C), the error q_e = q̄ ⊗ q_m (eq. 12, shortest rotation), the
 * switching and linear corrections δ_K1, δ_K2 (eqs. 9-11, 13) and apply them on the right:
 * q ← normalise(q ⊗ δ_K1 ⊗ δ_K2) (eq. 7 written on the side where q_e lives).
 */
#ifndef COAHRS_OBSERVER_H
#define COAHRS_OBSERVER_H

#include "coahrs/acc_filter.h"
#include "coahrs/bias.h"
#include "coahrs/common.h"
#include "coahrs/hard_iron.h"
#include "coahrs/lma.h"
#include "coahrs/mag_monitor.h"
#include "coahrs/params.h"
#include "coahrs/rest.h"

#ifdef __cplusplus
extern "C" {
#endif


/** Derived coefficients: a pure function of the parameters (and of dt, for the gains it remembers; never
 * saved with the state). */
typedef struct {
    coahrs_real acc_ref[3];        /**< unit earth-frame direction of the specific force at rest ("up"). */
    coahrs_real mag_ref_fixed[3];  /**< unit earth-frame field direction from mag_inclination. */
    coahrs_real inv_boundary_layer;/**< 1/ρ. */
    CoahrsLmaSettings lma;         /**< λ, α and weight of the LMA step. */
    int mount_identity[3];         /**< 1 where the mounting rotation of gyr/acc/mag is the identity. */
    /* The low-pass gains 1 − exp(−dt/τ) of the extended variant, for τ = rest_filter_tau,
     * bias_rest_tau and mag_ref_tau (COAHRS_LOWPASS_*): remembered for the last dt each was needed
     * for, so that a steady rate computes each exponential once. A function of τ and dt only. */
    coahrs_real lowpass_tau[3];    /**< the three τ (s). */
    coahrs_real lowpass_dt[3];     /**< the dt (s) each gain below is for (−1: none yet). */
    coahrs_real lowpass_gain[3];   /**< 1 − exp(−lowpass_dt/lowpass_tau). */
    /* The per-sample gains of eqs. 9-10, min(k·dt, 1), remembered per axis for its last interval. */
    coahrs_real gain_dt[3];        /**< the interval (s) of each axis's gains below (−1: none yet). */
    coahrs_real k_sat_dt[3];       /**< min(k_sat·gain_dt, 1). */
    coahrs_real k_lin_dt[3];       /**< min(k_lin·gain_dt, 1). */
    coahrs_real inv_rho_dt[3];     /**< 1/max(k_sat_dt, boundary_layer) (extended variant). */
} CoahrsCoeffs;

/** Indices of CoahrsCoeffs.lowpass_*. */
enum { COAHRS_LOWPASS_REST_FILTER = 0, COAHRS_LOWPASS_BIAS_REST = 1, COAHRS_LOWPASS_MAG_REF = 2 };

/** Everything that changes from sample to sample; saving and restoring it resumes exactly. */
typedef struct {
    coahrs_real quat[4];           /**< attitude [w,x,y,z], sensor to earth. */
    coahrs_real mag_ref[3];        /**< unit earth-frame field direction in use. */
    int initialised;               /**< 1 once the attitude is set (from data or explicitly). */
    int mag_ref_set;               /**< 1 once mag_ref is known (fixed θ, or learned). */
    int heading_pending;           /**< 1 while the heading is not known: initialised from gravity alone
                                        (and, extended variant, after a saturated gyro sample); the next
                                        usable (extended: trusted) field sets it (COAHRS_FLAG_HEADING_SET). */
    coahrs_real acc_elapsed;       /**< time (s) since the last usable accelerometer sample, before this one:
                                        a correction stands for the interval (slower sensors, gaps). */
    coahrs_real mag_elapsed;       /**< the same for the magnetometer. */
    coahrs_real acc_interval;      /**< interval (s) the last accelerometer sample stood for (0: none yet):
                                        after an outage the next one stands for at most 2.5 times it. */
    coahrs_real mag_interval;      /**< the same for the magnetometer. */
    coahrs_real start_time;        /**< time (s) of the measurements used since an initialisation whose attitude
                                        is a start (from data: its sample's step; explicit: 0). Extended: of the
                                        fields, the heading gain at least dt/start_time, the field untested below
                                        acc_filter_tau, 1e30 after a gap; paper (init_time): of the
                                        accelerometer, the linear gains at least dt/start_time. */
    coahrs_real last_error[3];     /**< q_e vector part of the last corrected sample (diagnostic). */
    /* extended: levelling after a gyroscope outage or saturation (extended.c, relevel_step) */
    coahrs_real last_tilt_rate;    /**< the horizontal earth-frame part of ω − b̂, last usable gyroscope sample (rad/s). */
    coahrs_real outage_tilt;       /**< tilt (rad) missed since then at that rate, or integrated from clipped rates;
                                        over 10° the next 0.5 s of specific force is averaged to level the estimate. */
    coahrs_real relevel_time;      /**< time (s) averaged so far. */
    coahrs_real relevel_sum[3];    /**< Σ R(q) f̂ dt over it (earth axes). */
    uint32_t last_flags;           /**< flags of the last sample (diagnostic). */

    /* ---- Extended variant (untouched in paper mode): one struct per extension. ---- */
    CoahrsBias bias;               /**< gyroscope bias estimate (bias.h). */
    CoahrsAccFilter acc_filter;    /**< accelerometer filter and its gyro-integrated frame (acc_filter.h). */
    CoahrsRest rest;               /**< rest detector and the learned ‖g‖ (rest.h). */
    CoahrsMagMonitor mag_monitor;  /**< learned field and disturbance monitor (mag_monitor.h). */
    CoahrsHardIron hard_iron;      /**< online hard-iron fit (hard_iron.h). */
} CoahrsState;

/** The observer object: allocate it anywhere (stack, static, struct member). */
typedef struct {
    CoahrsParams params;
    CoahrsCoeffs coeffs;
    CoahrsState state;
} CoahrsObserver;

/** Diagnostics of the last sample, returned by value. */
typedef struct {
    coahrs_real error_angle;       /**< angle of q_e (rad) on the last corrected sample. */
    coahrs_real error[3];          /**< vector part of q_e (body frame). */
    uint32_t flags;                /**< COAHRS_FLAG_* bits of the last sample. */
} CoahrsDiagnostics;

/**
 * @brief Set up an observer with the given parameters (NULL for the defaults) and reset it.
 * @return COAHRS_OK, COAHRS_ERR_NULL or COAHRS_ERR_PARAM (parameters invalid; observer unchanged).
 */
int coahrs_observer_init(CoahrsObserver *obs, const CoahrsParams *params);

/** Change the parameters keeping the state. @return as coahrs_observer_init. */
int coahrs_observer_set_params(CoahrsObserver *obs, const CoahrsParams *params);

/**
 * @brief Reset the state.
 * @param quat0 initial attitude [w,x,y,z] (normalised here), or NULL to initialise from the first
 *              usable accelerometer/magnetometer sample.
 * @return COAHRS_OK, COAHRS_ERR_NULL, or COAHRS_ERR_ARGUMENT (quat0 zero or non-finite).
 */
int coahrs_observer_reset(CoahrsObserver *obs, const coahrs_real *quat0);

/**
 * @brief Process one sample.
 * @param gyr angular rate (rad/s, sensor axes).
 * @param acc specific force (m/s² or any unit: only its direction is used).
 * @param mag magnetic field (any unit) or NULL for 6D operation (heading from the gyro only).
 * @param dt  time since the previous sample (s); the gyro rate is held over it.
 * @return the COAHRS_FLAG_* bits of this sample.
 */
uint32_t coahrs_observer_update(CoahrsObserver *obs, const coahrs_real gyr[3], const coahrs_real acc[3],
                                const coahrs_real *mag, coahrs_real dt);

/**
 * @brief Process n samples in one call (same result as n calls of coahrs_observer_update).
 * @param gyr, acc  n×3 arrays, row-major.
 * @param mag       n×3 array or NULL (6D).
 * @param dt        n per-sample time steps (s), or NULL to use dt_fixed for every sample.
 * @param quat_out  n×4 output attitudes (may be NULL).
 * @param flags_out n output flag words (may be NULL).
 * @return COAHRS_OK or COAHRS_ERR_NULL.
 */
int coahrs_observer_update_batch(CoahrsObserver *obs, const coahrs_real *gyr, const coahrs_real *acc,
                                 const coahrs_real *mag, const coahrs_real *dt, coahrs_real dt_fixed,
                                 size_t n, coahrs_real *quat_out, uint32_t *flags_out);

/**
 * @brief As coahrs_observer_update_batch, also writing the gyro bias in effect after each sample.
 * @param bias_out n×3 output gyro bias (rad/s, body axes; zero in paper mode), or NULL.
 */
int coahrs_observer_update_batch_bias(CoahrsObserver *obs, const coahrs_real *gyr, const coahrs_real *acc,
                                      const coahrs_real *mag, const coahrs_real *dt, coahrs_real dt_fixed,
                                      size_t n, coahrs_real *quat_out, uint32_t *flags_out, coahrs_real *bias_out);

/** Current gyro bias estimate (rad/s, body axes). */
void coahrs_observer_get_bias(const CoahrsObserver *obs, coahrs_real bias[3]);

/** Current attitude [w,x,y,z], sensor to earth. */
void coahrs_observer_get_quat(const CoahrsObserver *obs, coahrs_real quat[4]);

/** Diagnostics of the last sample. */
CoahrsDiagnostics coahrs_observer_diagnostics(const CoahrsObserver *obs);

/** Copy the state out (for saving). */
void coahrs_observer_get_state(const CoahrsObserver *obs, CoahrsState *state);

/** Restore a saved state; later updates continue exactly as if never interrupted. */
void coahrs_observer_set_state(CoahrsObserver *obs, const CoahrsState *state);

/**
 * @brief Effective crossover (corner) angular frequency of the linearised observer (rad/s) for one
 *        axis: K = k_sat/ρ + k_lin inside the boundary layer (eqs. 18-21, see docs/algorithm.md).
 */
coahrs_real coahrs_crossover_rad_s(coahrs_real k_sat, coahrs_real k_lin, coahrs_real boundary_layer);

#ifdef __cplusplus
}
#endif

#endif /* COAHRS_OBSERVER_H */
