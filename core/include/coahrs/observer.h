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

#include "coahrs/common.h"
#include "coahrs/lma.h"

#ifdef __cplusplus
extern "C" {
#endif

/** User parameters. Start from coahrs_params_default and change what you need. */
typedef struct {
    CoahrsFrame frame;             /**< earth frame of the output. Default NED. */
    coahrs_real k_sat[3];          /**< switching gains k1, k2, k3 of eq. 11 (1/s; ≥ 0). Scaled by dt
                                        inside, so results do not depend on the sampling rate. */
    coahrs_real k_lin[3];          /**< linear gains k4, k5, k6 of eq. 11 (1/s; ≥ 0). */
    coahrs_real boundary_layer;    /**< ρ of eq. 13 (dimensionless, on quaternion vector parts; > 0). */
    coahrs_real lma_lambda;        /**< λ of LMA step 5 (dimensionless; > 0). */
    coahrs_real lma_alpha;         /**< α of LMA step 6 (dimensionless; (0, 1]). */
    int lma_iterations;            /**< LMA iterations per sample (≥ 1; paper: 1). */
    coahrs_real mag_weight;        /**< magnetometer residual weight relative to the accelerometer (≥ 0). */
    coahrs_real mag_inclination;   /**< magnetic inclination θ of eq. 16 (rad, in [−π/2, π/2],
                                        positive when the field points below the horizon). */
    int mag_inclination_from_data; /**< 1: learn θ from the first sample with usable acc and mag
                                        (asin of −f̂·ĥ); 0: use mag_inclination. Default 1. */
    coahrs_real mount_gyr[9];      /**< row-major rotation sensor axes → body axes for the gyroscope. */
    coahrs_real mount_acc[9];      /**< same for the accelerometer. */
    coahrs_real mount_mag[9];      /**< same for the magnetometer. */

    /* ---- Extended variant (ignored when variant is COAHRS_VARIANT_PAPER). In the extended variant
     * k_sat and k_lin act on the earth-frame error: [0], [1] on inclination, [2] on heading. ---- */
    CoahrsVariant variant;         /**< COAHRS_VARIANT_PAPER (default) or COAHRS_VARIANT_EXTENDED. */
    coahrs_real acc_filter_tau;    /**< time constant (s, ≥ 0) of the low-pass filter applied to the
                                        accelerometer in a gyro-integrated, almost inertial frame, where
                                        the body's accelerations average out; 0: raw accelerometer. */
    int acc_rejection;             /**< 1: skip the inclination correction on samples whose accelerometer
                                        norm or rate are out of bounds (below). */
    coahrs_real acc_rejection_norm;/**< tolerated | ‖a‖/g − 1 | (dimensionless, > 0; g learned at rest). */
    coahrs_real acc_rejection_gyr; /**< tolerated ‖ω‖ (rad/s, > 0). */
    int bias_at_rest;              /**< 1: learn the gyro bias while at rest. */
    coahrs_real rest_gyr_th;       /**< rest: low-passed ω and the RMS of ω about it both below this (rad/s). */
    coahrs_real rest_acc_th;       /**< rest: RMS of a about low-passed a below this fraction of g. */
    coahrs_real rest_min_time;     /**< rest: both conditions held for this long (s). */
    coahrs_real rest_filter_tau;   /**< time constant of the rest detector's low-pass filters (s, > 0). */
    coahrs_real bias_rest_tau;     /**< time constant of the bias average while at rest (s, > 0). */
    int bias_in_motion;            /**< 1: integral action on the observer error outside rest. */
    coahrs_real bias_gain;         /**< integral gain of that action on the inclination error (1/s²: rad/s
                                        of bias per rad of error per s). */
    coahrs_real bias_gain_head;    /**< the same on the heading error, while the field agrees with the
                                        reference (1/s²; 0: the vertical bias only from inclination). */
    coahrs_real bias_max;          /**< bound on each bias component (rad/s, > 0). */
    int mag_rejection;             /**< 1: no heading correction while the field departs from the learned one. */
    coahrs_real mag_norm_tol;      /**< tolerated | ‖m‖/‖m_ref‖ − 1 | (dimensionless, > 0). */
    coahrs_real mag_dip_tol;       /**< tolerated |dip − dip_ref| (rad, > 0). */
    coahrs_real mag_ref_tau;       /**< time constant for learning the field's norm and dip (s, > 0). */
    coahrs_real mag_disturbed_gain;/**< fraction (in [0, 1]) of the heading gains kept while the field
                                        is disturbed: 0 stops, a small value weakens the corrections. */
    coahrs_real mag_recover_time;  /**< after a disturbance, the field must agree with the reference
                                        this long (s) before heading corrections resume. */
    coahrs_real mag_new_field_time;/**< a disturbance whose norm and dip stay within the tolerances of
                                        their own running mean this long (s) becomes the new
                                        reference; 0: never. */
    int mag_hard_iron_tracking;    /**< 1: track a hard-iron offset online (sphere fit of the field),
                                        subtracted from m before everything else. Default 0. */
    coahrs_real mag_hard_iron_tau; /**< forgetting time constant of that fit (s, > 0). Default 60. */
    /* The fit b is adopted when, with F² the window's mean ‖m‖² and σ_min² the smallest Cholesky
     * pivot of Cov(m) (the spread in the direction the motion explored least), all three hold: */
    coahrs_real mag_hard_iron_min_spread;   /**< σ_min ≥ this·F (≥ 0; default 0.03). */
    coahrs_real mag_hard_iron_max_error;    /**< likely error of b there, ρ/(2σ_min) ≤ this·F (> 0;
                                                 default 0.05), ρ the residual RMS below. */
    coahrs_real mag_hard_iron_max_residual; /**< the samples lie on a sphere: ρ, the RMS of
                                                 ‖m − b‖² − r², ≤ this·F² (> 0; default 0.05).
                                                 When not, the offset changed within the window:
                                                 the fit starts again from the next sample. Once
                                                 a fit is adopted, a new one replaces it only on
                                                 samples within 3 × this·F² of its sphere. */

    /* ---- Both variants: bad data. ---- */
    coahrs_real gyr_range;         /**< the gyroscope's measuring range (rad/s, ≥ 0): a raw axis reading
                                        with |ω_i| ≥ this is flagged COAHRS_FLAG_GYR_SATURATED; 0: unknown
                                        (no test). Default 0. */
    coahrs_real max_dt;            /**< longest time step integrated (s, ≥ 0): a larger finite dt is a gap in
                                        the data, flagged COAHRS_FLAG_GAP, and the attitude is initialised
                                        again from the accelerometer/magnetometer; 0: no limit.
                                        Default 1 s. */
} CoahrsParams;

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
                                        a correction stands for the whole interval (slower sensors, gaps). */
    coahrs_real mag_elapsed;       /**< the same for the magnetometer. */
    coahrs_real last_error[3];     /**< q_e vector part of the last corrected sample (diagnostic). */
    uint32_t last_flags;           /**< flags of the last sample (diagnostic). */

    /* ---- Extended variant (untouched in paper mode). ---- */
    coahrs_real gyr_bias[3];       /**< estimated gyroscope bias (rad/s, body axes), subtracted from ω. */
    coahrs_real quat_gyr[4];       /**< gyro-only attitude: the almost inertial frame of the acc filter. */
    coahrs_real acc_lp[9];         /**< states of the acc filter (2nd-order Butterworth), in that frame:
                                        e1, e2 (deviations of the direct form's states), m (last output). */
    coahrs_real acc_filter_dt;     /**< time step (s) the filter's coefficients are computed for. */
    coahrs_real acc_filter_coef[5];/**< those coefficients, [b0, b1, b2, a1, a2] (a cache of τ and dt:
                                        coahrs_observer_set_params computes them again for a new τ). */
    coahrs_real rest_gyr_lp[3];    /**< rest detector: low-passed rate (rad/s). */
    coahrs_real rest_acc_lp[3];    /**< rest detector: low-passed accelerometer. */
    coahrs_real rest_dev[2];       /**< rest detector: low-passed squared deviations of rate, acc. */
    coahrs_real rest_time;         /**< how long the rest conditions have held (s). */
    coahrs_real acc_norm_ref;      /**< learned ‖g‖ in the accelerometer's unit (0: unknown). */
    coahrs_real mag_norm_ref;      /**< learned field norm (magnetometer unit; 0: unknown). */
    coahrs_real mag_dip_ref;       /**< learned dip angle (rad, positive below the horizon). */
    coahrs_real mag_cand_norm;     /**< running mean norm of a lasting disturbance (new-field candidate). */
    coahrs_real mag_cand_dip;      /**< running mean dip of that candidate (rad). */
    coahrs_real mag_cand_time;     /**< how long the candidate has stayed self-consistent (s). */
    coahrs_real mag_ok_time;       /**< how long the field has agreed with the reference (s). */
    coahrs_real mag_hard_iron[3];  /**< adopted hard-iron offset (magnetometer unit, body axes). */
    coahrs_real mag_hi_scale;      /**< the fit's unit: norm of the first field seen (0: none yet). */
    coahrs_real mag_hi_radius;     /**< radius r of the adopted fit (magnetometer unit); 0: none adopted
                                        since the fit last (re)started. */
    coahrs_real mag_hi_sums[15];   /**< exponentially weighted sums of the fit (weight dt, forgetting
                                        mag_hard_iron_tau), m in units of mag_hi_scale, y = ‖m‖²:
                                        Σw, Σw m (3), Σw m mᵀ (6: xx xy xz yy yz zz), Σw y m (3),
                                        Σw y, Σw y². */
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

/** Result of coahrs_params_check: which parameter is wrong, and its allowed range. */
typedef struct {
    int status;                    /**< COAHRS_OK or COAHRS_ERR_PARAM. */
    const char *name;              /**< name of the offending field (NULL when OK). */
    double min;                    /**< smallest allowed value. */
    double max;                    /**< largest allowed value. */
    double value;                  /**< the offending value. */
} CoahrsParamCheck;

/** Default parameters (NED, paper variant, gains chosen by bench/tune_defaults.py, see docs/algorithm.md). */
extern const CoahrsParams coahrs_params_default;

/** Default parameters of the extended variant (NED, chosen by `coahrs tune`, see docs/algorithm.md). */
extern const CoahrsParams coahrs_params_extended_default;

/** Check every parameter against its allowed range; the first violation is reported. */
CoahrsParamCheck coahrs_params_check(const CoahrsParams *params);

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
