/**
 * @file joint_heading.h
 * @brief The heading offset between the two sensors of a joint, from the joint's kinematic
 *        constraint: hinge (Laidig, Schauer, Seel 2017), 2-DoF joint (Laidig, Weygers, Seel 2022).
 *
 * Two sensors estimated alone disagree about the heading by an offset δ (rad) about the earth's
 * vertical: without magnetometers it drifts with the two gyroscopes' unlearned vertical biases;
 * with them it is the two fields' difference. The joint says what δ must be:
 *
 * - hinge: its axis is one line, j_p fixed in the parent sensor's axes and j_c in the child's, so
 *   R_p j_p = R_z(δ) R_c j_c. Each sample measures δ by the angle between the axis' horizontal
 *   projections, weighted by |a_h| |b_h| (nothing when the axis is vertical);
 * - 2-DoF joint: (R_p j_p) · R_z(δ) (R_c j_c) = cos γ, one scalar equation per sample
 *   α cos δ + β sin δ + g = 0 that the joint's movement makes informative; a windowed cost
 *   Σ (α cos δ + β sin δ + g)² (a 3×3 quadratic form in (cos δ, sin δ, 1), forgotten with
 *   acquire_tau) finds its global solution, to which δ jumps when that is clearly the best;
 * - ball joint: no constraint; δ is held (its variance grows) or follows the fields.
 *
 * A two-state Kalman filter (δ, δ̇) tracks the offset: each sample's constraint is one scalar
 * measurement. Where the caller says both fields are undisturbed (delta_target), a weak
 * measurement pulls δ towards the parent's: the constraint, far stronger wherever the joint is
 * excited, wins where the two disagree. The constraint's residual (hinge: the elevations of the
 * two axis ends apart, what no δ can fix; 2-DoF: |angle − γ| at δ), low-passed, says when the
 * joint is not of its type (COAHRS_JOINT_FLAG_MISMATCH).
 *
 * Parameters, derived coefficients and state are kept apart (observer.h); no heap, no globals.
 * The Python twin is python/coahrs/reference_joint.py (same names, within 1e-10).
 */
#ifndef COAHRS_JOINT_HEADING_H
#define COAHRS_JOINT_HEADING_H

#include "coahrs/common.h"
#include "coahrs/params.h"

#ifdef __cplusplus
extern "C" {
#endif

/** What the joint allows. */
typedef enum {
    COAHRS_JOINT_HINGE = 0, /**< one axis (1 DoF): δ from the axis' horizontal direction. */
    COAHRS_JOINT_2DOF = 1,  /**< two axes at a constant angle γ: δ from a scalar equation. */
    COAHRS_JOINT_BALL = 2   /**< three DoF: the joint says nothing about δ. */
} CoahrsJointType;

/** Bits of the flag word of coahrs_joint_heading_update. */
enum {
    COAHRS_JOINT_FLAG_CONSTRAINED = 1u << 0,  /**< the constraint measured δ on this sample. */
    COAHRS_JOINT_FLAG_ACQUIRED = 1u << 1,     /**< δ is known (hinge: an informative sample; 2-DoF: a global fit). */
    COAHRS_JOINT_FLAG_JUMPED = 1u << 2,       /**< the windowed cost moved δ to its global minimum. */
    COAHRS_JOINT_FLAG_MAG_USED = 1u << 3,     /**< the fields' agreement pulled δ on this sample. */
    COAHRS_JOINT_FLAG_MISMATCH = 1u << 4,     /**< residual above residual_limit: not a joint of this type. */
    COAHRS_JOINT_FLAG_SIGN_FLIPPED = 1u << 5, /**< the child axis' sign was turned (a hinge axis tilting oppositely). */
    COAHRS_JOINT_FLAG_AXES_ESTIMATED = 1u << 6 /**< estimate_axes: axes estimated on the fly are in use. */
};

/** User parameters of one joint (SI units; defaults in coahrs_joint_params_default, their reasons
 * in python/coahrs/reference_joint.py and docs/body.md). */
typedef struct {
    CoahrsJointType type;              /**< default COAHRS_JOINT_HINGE. */
    coahrs_real parent_axis[3];        /**< j_p, parent sensor's axes (any length > 0). Default z. */
    coahrs_real child_axis[3];         /**< j_c, child sensor's axes. Default z. */
    coahrs_real axis_angle;            /**< γ (rad, [0, π]) between a 2-DoF joint's axes. Default π/2. */
    coahrs_real constraint_sigma;      /**< error of an axis seen from both sensors (rad, > 0). 2°. */
    coahrs_real constraint_corr_time;  /**< time over which such errors hold (s, > 0). 1 s. */
    coahrs_real heading_noise;         /**< random walk of δ (rad/√s, ≥ 0). 1°/√s. */
    coahrs_real rate_noise;            /**< random walk of δ̇ (rad/s/√s, ≥ 0). 0.01°/s/√s. */
    coahrs_real rate_max;              /**< bound on δ̇ (rad/s, ≥ 0). 10°/s. */
    coahrs_real initial_rate_sigma;    /**< prior standard deviation of δ̇ (rad/s, ≥ 0). 1°/s. */
    coahrs_real acquire_tau;           /**< window of the 2-DoF cost and the hinge's sign evidence (s, > 0). 10 s. */
    coahrs_real acquire_min_time;      /**< data the window must hold before it is trusted (s, > 0). 2 s. */
    coahrs_real acquire_period;        /**< how often the 2-DoF cost's minimum is sought (s, > 0). 0.5 s. */
    coahrs_real acquire_ratio;         /**< trusted when best < this × best other minimum ((0, 1]). 0.25. */
    coahrs_real acquire_min_step;      /**< and at least this far from δ (rad, ≥ 0). 15°. */
    coahrs_real mag_sigma;             /**< error of the two fields' agreement (rad, > 0). 10°. */
    coahrs_real mag_corr_time;         /**< time over which it holds (s, > 0). 1 s. */
    coahrs_real residual_tau;          /**< low-pass of the residual (s, > 0). 1 s. */
    coahrs_real residual_limit;        /**< residual above which COAHRS_JOINT_FLAG_MISMATCH (rad, > 0). 4°. */
    coahrs_real min_weight;            /**< a hinge sample weighs |a_h||b_h|; below this it measures nothing ([0, 1)). 1e-3. */
    int estimate_axes;                 /**< 1: the axes are not known but estimated as the data come: a hinge's on the fly
                                            (hinge_axes.h; the chain does it from the two gyroscopes), a 2-DoF joint's by
                                            the caller (its fit needs the two orientations over a window, which the core
                                            does not keep: coahrs_chain_set_joint_axes or coahrs_joint_heading_set_axes;
                                            coahrs.body does it in Python). parent_axis, child_axis and axis_angle are
                                            ignored, and nothing is measured until the first axes are set. 0 (default):
                                            the axes given. Not for a ball joint. */
    coahrs_real axes_window_tau;       /**< estimate_axes: the estimator's window_tau (s, > 0). 60 s. */
    coahrs_real axes_ready_sigma;      /**< estimate_axes: axes used once their standard deviation is below (rad, > 0). 1°. */
} CoahrsJointParams;

/** Derived from the parameters (not saved with the state). */
typedef struct {
    coahrs_real parent_axis[3];  /**< unit j_p as given. */
    coahrs_real child_axis[3];   /**< unit j_c as given. */
    coahrs_real cos_angle;       /**< cos γ. */
    coahrs_real angle;           /**< γ as acos(cos γ), as the residual compares it. */
} CoahrsJointCoeffs;

/** Everything that changes from sample to sample; saving and restoring it resumes exactly. */
typedef struct {
    coahrs_real delta;           /**< δ (rad, [−π, π)): q_child in the parent's heading = R_z(δ) ⊗ q_child. */
    coahrs_real rate;            /**< δ̇ (rad/s). */
    coahrs_real p00, p01, p11;   /**< covariance of (δ, δ̇). */
    coahrs_real cost[6];         /**< 2-DoF window Σ λ u uᵀ, u = (α, β, g): m00 m01 m02 m11 m12 m22. */
    coahrs_real cost_weight;     /**< Σ λ (samples in the window). */
    coahrs_real acquire_elapsed; /**< time since the cost's minimum was last sought (s). */
    coahrs_real residual;        /**< low-passed residual (rad). */
    coahrs_real sign_evidence;   /**< hinge: Σ λ a_z b_z. */
    coahrs_real sign_weight;     /**< hinge: Σ λ (a_z² + b_z²)/2. */
    coahrs_real child_sign;      /**< ±1 applied to j_c. */
    coahrs_real settled_time;    /**< time since δ was acquired (or last jumped, or its sign turned) (s): the
                                      residual says MISMATCH only once it has settled, 3 residual_tau on. */
    coahrs_real parent_axis[3];  /**< unit j_p in use: the given one, or the last one set (estimate_axes). */
    coahrs_real child_axis[3];   /**< unit j_c in use (before child_sign). */
    coahrs_real cos_angle;       /**< cos γ in use (2-DoF): the given one, or the last one set (estimate_axes). */
    coahrs_real angle;           /**< γ in use as acos(cos γ), as the residual compares it (rad). */
    int axes_known;              /**< 1 once the axes are in use (at once unless estimate_axes). */
    int initialised;             /**< 1 once δ has a value from data. */
    int acquired;                /**< 1 once δ is known (COAHRS_JOINT_FLAG_ACQUIRED). */
} CoahrsJointState;

/** One joint's estimator: allocate it anywhere. */
typedef struct {
    CoahrsJointParams params;
    CoahrsJointCoeffs coeffs;
    CoahrsJointState state;
} CoahrsJointHeading;

/** Diagnostics, returned by value. */
typedef struct {
    coahrs_real delta;           /**< δ (rad). */
    coahrs_real delta_sigma;     /**< its standard deviation (rad): grows while nothing measures δ. */
    coahrs_real rate;            /**< δ̇ (rad/s). */
    coahrs_real residual;        /**< low-passed residual (rad). */
} CoahrsJointDiagnostics;

/** Defaults: a hinge about z in both sensors. */
extern const CoahrsJointParams coahrs_joint_params_default;

/** Check every parameter; the first violation is reported (CoahrsParamCheck of params.h). */
CoahrsParamCheck coahrs_joint_params_check(const CoahrsJointParams *params);

/** Set up with the given parameters (NULL: the defaults) and reset. @return COAHRS_OK, COAHRS_ERR_NULL
 * or COAHRS_ERR_PARAM (estimator unchanged). */
int coahrs_joint_heading_init(CoahrsJointHeading *jh, const CoahrsJointParams *params);

/** Forget the state (δ unknown). */
void coahrs_joint_heading_reset(CoahrsJointHeading *jh);

/** A fault at either sensor (its own attitude jumped: a gap, a gyroscope not finite or saturated,
 * an attitude initialised again): δ, its window and the residual start again as after the reset;
 * the axes in use and the hinge's relative axis sign, properties of the sensors, are kept. */
void coahrs_joint_heading_restart(CoahrsJointHeading *jh);

/**
 * @brief One sample.
 * @param q_parent the parent sensor's attitude [w,x,y,z] already in the chain's heading (unit).
 * @param q_child  the child sensor's own attitude (unit).
 * @param dt       time since the last sample (s); not finite or ≤ 0: nothing measured.
 * @param delta_target the parent's δ (rad) where both sensors' fields are undisturbed, else NULL.
 * @return the COAHRS_JOINT_FLAG_* bits.
 */
uint32_t coahrs_joint_heading_update(CoahrsJointHeading *jh, const coahrs_real q_parent[4],
                                     const coahrs_real q_child[4], coahrs_real dt, const coahrs_real *delta_target);

/** The axes to use from now on (estimate_axes; any length > 0, in the two sensors' axes), and a
 * 2-DoF joint's angle γ between them (rad, [0, π]; ignored for a hinge): δ, its sign evidence and
 * the child's sign are kept, so axes that move a little move δ a little.
 * @return COAHRS_OK, COAHRS_ERR_NULL or COAHRS_ERR_ARGUMENT (an axis of zero length or not finite, a
 *         2-DoF joint's axis_angle outside [0, π] or not finite; nothing changed). */
int coahrs_joint_heading_set_axes(CoahrsJointHeading *jh, const coahrs_real parent_axis[3],
                                  const coahrs_real child_axis[3], coahrs_real axis_angle);

/** δ from outside, acquired now (rad) with standard deviation sigma (rad, > 0): a 2-DoF fit over a
 * window estimates the heading offset together with the axes (coahrs.body.ChainAxesObserver), so the
 * joint need not gather its own acquisition window first. δ̇ restarts at 0 with its prior; the
 * joint's own acquisition stays on and jumps where its window's minimum is clearly elsewhere.
 * @return COAHRS_OK, COAHRS_ERR_NULL or COAHRS_ERR_ARGUMENT (delta not finite, sigma not > 0 and
 *         finite; nothing changed). */
int coahrs_joint_heading_set_delta(CoahrsJointHeading *jh, coahrs_real delta, coahrs_real sigma);

/** out = R_z(δ) ⊗ q_child: the child's attitude in the parent's heading. out may alias q_child. */
void coahrs_joint_heading_apply(const CoahrsJointHeading *jh, const coahrs_real q_child[4], coahrs_real out[4]);

/** Current δ, its uncertainty, δ̇ and the residual. */
CoahrsJointDiagnostics coahrs_joint_heading_diagnostics(const CoahrsJointHeading *jh);

#ifdef __cplusplus
}
#endif

#endif /* COAHRS_JOINT_HEADING_H */
