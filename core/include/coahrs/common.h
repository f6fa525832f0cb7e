/**
 * @file common.h
 * @brief Scalar type, earth frames, status codes and per-sample flags shared by the coahrs core.
 *
 * The core builds in double precision by default; define COAHRS_USE_FLOAT (e.g. -DCOAHRS_USE_FLOAT)
 * for a single-precision build (microcontrollers with a single-precision FPU).
 */
#ifndef COAHRS_COMMON_H
#define COAHRS_COMMON_H

#include <float.h>
#include <stddef.h>
#include <stdint.h>

#ifdef __cplusplus
extern "C" {
#endif

#ifdef COAHRS_USE_FLOAT
typedef float coahrs_real;
#define COAHRS_R(x) x##f
#define COAHRS_SQRT sqrtf
#define COAHRS_SIN sinf
#define COAHRS_COS cosf
#define COAHRS_ASIN asinf
#define COAHRS_FABS fabsf
#define COAHRS_EXP expf
#define COAHRS_TAN tanf
#define COAHRS_ATAN2 atan2f
#define COAHRS_ACOS acosf
#define COAHRS_FLOOR floorf
#define COAHRS_COPYSIGN copysignf
#define COAHRS_EPS COAHRS_R(1.1920929e-7)
#define COAHRS_REAL_MAX FLT_MAX
/* Sine of the angle below which two directions count as parallel (above float round-off). */
#define COAHRS_PARALLEL_TOL COAHRS_R(1e-4)
#else
typedef double coahrs_real;
#define COAHRS_R(x) x
#define COAHRS_SQRT sqrt
#define COAHRS_SIN sin
#define COAHRS_COS cos
#define COAHRS_ASIN asin
#define COAHRS_FABS fabs
#define COAHRS_EXP exp
#define COAHRS_TAN tan
#define COAHRS_ATAN2 atan2
#define COAHRS_ACOS acos
#define COAHRS_FLOOR floor
#define COAHRS_COPYSIGN copysign
#define COAHRS_EPS 2.220446049250313e-16
#define COAHRS_REAL_MAX DBL_MAX
/* Sine of the angle below which two directions count as parallel (about 0.00006 deg). */
#define COAHRS_PARALLEL_TOL 1e-6
#endif

/** Earth-fixed frame the attitude is expressed in. */
typedef enum {
    COAHRS_FRAME_NED = 0, /**< x north, y east, z down (the paper's frame). */
    COAHRS_FRAME_ENU = 1  /**< x east, y north, z up. */
} CoahrsFrame;

/** Status codes returned by functions that can fail (0 = success, negative = error). */
typedef enum {
    COAHRS_OK = 0,
    COAHRS_ERR_NULL = -1,      /**< a required pointer argument is NULL. */
    COAHRS_ERR_PARAM = -2,     /**< a parameter is outside its allowed range (see coahrs_params_check). */
    COAHRS_ERR_ARGUMENT = -3   /**< an argument other than the parameters is invalid (e.g. a non-unit quaternion). */
} CoahrsStatus;

/** Bits of the per-sample flag word returned by coahrs_observer_update(). */
enum {
    COAHRS_FLAG_INITIALISED = 1u << 0, /**< the attitude was (re)initialised from acc/mag on this sample
                                            (extended: also levelled from the accelerometer after a
                                            gyroscope outage or saturation). */
    COAHRS_FLAG_NO_ACC = 1u << 1,      /**< accelerometer unusable (zero or non-finite): no correction. */
    COAHRS_FLAG_NO_MAG = 1u << 2,      /**< magnetometer absent or unusable: LMA used gravity only. */
    COAHRS_FLAG_BAD_GYR = 1u << 3,     /**< gyroscope non-finite: no prediction on this sample. */
    COAHRS_FLAG_BAD_DT = 1u << 4,      /**< dt not finite or not positive: no prediction on this sample. */
    COAHRS_FLAG_SATURATED = 1u << 5,   /**< the switching term of eq. 10 saturated on at least one axis. */
    COAHRS_FLAG_UNINITIALISED = 1u << 6, /**< no attitude yet (waiting for a usable accelerometer sample). */
    /* Extended variant only: */
    COAHRS_FLAG_REST = 1u << 7,           /**< rest detected: the gyro bias is learned from the raw rate. */
    COAHRS_FLAG_ACC_DISTURBED = 1u << 8,  /**< accelerometer rejected (norm far from g or fast rotation). */
    COAHRS_FLAG_MAG_DISTURBED = 1u << 9,  /**< magnetic field departs from the learned one: no heading correction. */
    COAHRS_FLAG_MAG_NEW_FIELD = 1u << 10, /**< a lasting, self-consistent new field was accepted as reference. */
    /* Both variants: */
    COAHRS_FLAG_GYR_SATURATED = 1u << 11, /**< a gyro axis reads at or beyond gyr_range: the prediction is
                                               unreliable; no gyro bias is learned from this sample. */
    COAHRS_FLAG_GAP = 1u << 12,           /**< dt above max_dt: not integrated; the attitude is initialised
                                               again from this sample (or the next usable one). */
    COAHRS_FLAG_HEADING_SET = 1u << 13,   /**< the heading was set from the field on this sample: the first
                                               usable one after a start from gravity alone (extended: also
                                               the first trusted one after a gyro saturation). */
    COAHRS_FLAG_BIAS_CONVERGED = 1u << 14 /**< extended: the gyro bias is known within about 0.2 °/s
                                               (coahrs_bias_converged: a rest less than
                                               bias_forgetting_time ago, or the filter's σ on every axis). */
};

/** Algorithm variant run by the observer. */
typedef enum {
    COAHRS_VARIANT_PAPER = 0,   /**< the observer of Fourati et al. 2014 as published (eqs. 7-13). */
    COAHRS_VARIANT_EXTENDED = 1 /**< CO structure plus bias estimation, disturbance handling (docs/algorithm.md). */
} CoahrsVariant;

#ifdef __cplusplus
}
#endif

#endif /* COAHRS_COMMON_H */
