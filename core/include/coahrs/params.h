/**
 * @file params.h
 * @brief The observer's user parameters (one flat struct, the public API), their two default sets
 *        and their range check.
 *
 * Every unit of the core reads its settings from here: the paper observer (observer.h), and each
 * extension of the extended variant (rest.h, bias.h, acc_filter.h, mag_monitor.h, hard_iron.h)
 * names the fields it reads. Kept as one struct so that the API (and the Python binding's names)
 * does not depend on how the core is divided.
 */
#ifndef COAHRS_PARAMS_H
#define COAHRS_PARAMS_H

#include "coahrs/common.h"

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
    coahrs_real bias_acc_tol;      /**< the inclination part of that action only on samples with
                                        | ‖a‖/‖g‖ − 1 | ≤ this (fraction of g; ≥ 100: on every sample). */
    coahrs_real bias_gyr_max;      /**< and only while ‖ω‖ ≤ this (rad/s, > 0): a lever arm's accelerations grow
                                        with ω², and where their sum with gravity happens to have g's norm
                                        the test above passes them. Default 6 rad/s. */
    coahrs_real bias_max;          /**< bound on each bias component (rad/s, > 0). */
    coahrs_real warmup_k_lin_head; /**< until the first rest (an unlearned gyro bias): the heading gain k_lin[2]
                                        is at least this (1/s; 0: no warm-up gain). */
    coahrs_real warmup_bias_gain_head; /**< the same for bias_gain_head (1/s²; 0: none). */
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

    /* ---- Paper variant: an initialisation phase, off by default (the published behaviour). ---- */
    /* ---- Extended variant: the gyro bias in motion as a Kalman filter (bias.h). ---- */
    coahrs_real bias_sigma_motion; /**< rad/s, ≥ 0: the error of the bias measured from the inclination corrections
                                        in motion (VQF's biasSigmaMotion); 0: the integral action of bias_gain
                                        instead. Default 0.1 °/s. */
    coahrs_real bias_forgetting_time; /**< s, > 0: the bias's variance grows by (0.1 °/s)² in this time (a slow
                                        drift; VQF's biasForgettingTime). Default 100 s. */
    coahrs_real bias_sigma_init;   /**< rad/s, > 0: the bias's standard deviation at the start, the filter's prior
                                        (VQF's biasSigmaInit). Default 0.5 °/s (VQF's: the recordings of BROAD and
                                        OpenAXES do best with it). Below bias_max / 2, a second filter from that wide
                                        prior runs until the first rest and is taken over where the two differ by
                                        more than this (bias.h): a consumer MEMS gyro needs no setting; half its
                                        datasheet's zero-rate offset starts there at once (docs/algorithm.md). */
    /* ---- Extended variant: the accelerometer filter's time constant follows the data (acc_filter.h). ---- */
    coahrs_real acc_filter_tau_clean; /**< s, ≥ 0: the accelerometer filter's time constant while the specific
                                        force stays within acc_clean_tol of the filtered gravity (rotation without
                                        acceleration: a shorter filter follows the inclination, and the bias filter
                                        sees more of it); acc_filter_tau from that tolerance on, linear between.
                                        0, or not below acc_filter_tau: off. Default 0.5 s (docs/algorithm.md). */
    coahrs_real acc_clean_tol;     /**< fraction of g, > 0: the RMS deviation ‖a_I − ā_I‖/g of the specific force
                                        from the filter's output (over about 1 s) at which the time constant is
                                        acc_filter_tau again. Default 0.03 (1.7° of tilt, or 3 % of the norm). */

    coahrs_real init_time;         /**< s, ≥ 0: for this long after each initialisation (from data, an explicit
                                        attitude, after a gap) the linear gains are at least 20/s·(1 − t/init_time)
                                        (t since then; as Fusion's ramp), so a start of any error is forgotten
                                        within it. 0 (default): the published gains from the start. The extended
                                        variant's start needs no option (its heading is the running mean of the
                                        fields from any start). */
} CoahrsParams;

/** Result of coahrs_params_check: which parameter is wrong, and its allowed range. */
typedef struct {
    int status;                    /**< COAHRS_OK or COAHRS_ERR_PARAM. */
    const char *name;              /**< name of the offending field (NULL when OK). */
    double min;                    /**< smallest allowed value. */
    double max;                    /**< largest allowed value. */
    double value;                  /**< the offending value. */
} CoahrsParamCheck;

/** One parameter's allowed range for coahrs_check_ranges: lo < value ≤ hi (open_lo) or lo ≤ value ≤ hi. */
typedef struct {
    const char *name;
    double value;
    double lo, hi;
    int open_lo;
} CoahrsParamRange;

/** The first of n ranges that fails (COAHRS_ERR_PARAM with its name, range and value; NaN fails),
 *  else COAHRS_OK: the range check of the joint and axes estimators' parameter sets. */
CoahrsParamCheck coahrs_check_ranges(const CoahrsParamRange *ranges, size_t n);

/** Default parameters (NED, paper variant, gains chosen by bench/tune_defaults.py, see docs/algorithm.md). */
extern const CoahrsParams coahrs_params_default;

/** Default parameters of the extended variant (NED, chosen by `coahrs tune`, see docs/algorithm.md). */
extern const CoahrsParams coahrs_params_extended_default;

/** Check every parameter against its allowed range; the first violation is reported. */
CoahrsParamCheck coahrs_params_check(const CoahrsParams *params);

#ifdef __cplusplus
}
#endif

#endif /* COAHRS_PARAMS_H */
