/**
 * @file hinge_axes.h
 * @brief A hinge joint's axis in the two sensors' axes, estimated on the fly from their
 *        gyroscopes (Seel, Schauer, Raisch 2012), with no buffer of samples.
 *
 * Seel's constraint: the angular rate of either segment perpendicular to the axis is the same,
 * ‖ω_p × j_p‖ = ‖ω_c × j_c‖, since the hinge passes on every rotation but the one about itself.
 * Squared, it is linear in the axes' outer products J = j jᵀ:
 *
 *     ω_pᵀ J_p ω_p − ω_cᵀ J_c ω_c = ‖ω_p‖² − ‖ω_c‖²        (one equation h·x = y per sample),
 *
 * x = (J_p, J_c) as 12 numbers (the six distinct entries of each). So the weighted least-squares
 * cost of *every* sample so far, C(j_p, j_c) = Σ w (h·x(j) − y)², is the quadratic form
 * xᵀ A x − 2 bᵀ x + c of a 12×12 matrix A = Σ w h hᵀ, b = Σ w h y and c = Σ w y², exponentially
 * forgotten over window_tau: the estimator keeps those (78 + 12 + 1 numbers), never the samples.
 * Each sample weighs w = 1 / (‖ω_p‖² + ‖ω_c‖² + rate_floor²): (a² − b²)² / (a² + b²) ≈ 2 (a − b)²
 * for a ≈ b, Seel's own residual, so fast movements do not outweigh slow ones.
 *
 * Every solve_period: (1) the linear solution (A + ε I) x = b, whose J_p and J_c have the axes as
 * their principal eigenvectors (A has one null direction, J = I for both, which does not move the
 * eigenvectors); (2) Gauss–Newton (Levenberg–Marquardt) steps on C over the axes themselves, each
 * on its unit sphere, from that solution and from the last estimate, the lower cost kept. Step (2)
 * matters where the movement leaves a direction weakly determined (a gait's near-planar knee),
 * where (1)'s unconstrained 12 numbers fit noise.
 *
 * Step (2) also starts from a grid of 16 axis pairs: a slow movement of a few seconds can leave a
 * second, distinct pair of axes that fits as well or better than the true one (a local standard
 * deviation cannot see it), so the axes are trusted (ready) only where every distinct minimum
 * costs at least 1/ambiguity_ratio times theirs, their standard deviation (from C and the
 * Gauss–Newton matrix with one independent residual per corr_time) is below ready_sigma, and the
 * fit explains the rates (fit_residual ≤ mismatch_ratio; above it, two segments that do not move
 * as one hinge). Each axis' sign is kept from
 * solve to solve; the sign of one relative to the other is not observable from the rates (the
 * joint's heading filter finds it from the axis' tilt, joint_heading.h).
 * Parameters and state are kept apart (observer.h); no heap. Twin: python/coahrs/reference_joint.py.
 */
#ifndef COAHRS_HINGE_AXES_H
#define COAHRS_HINGE_AXES_H

#include "coahrs/common.h"
#include "coahrs/params.h"

#ifdef __cplusplus
extern "C" {
#endif

/** Bits of the flag word of coahrs_hinge_axes_update. */
enum {
    COAHRS_HINGE_AXES_SOLVED = 1u << 0, /**< the axes were solved for on this sample. */
    COAHRS_HINGE_AXES_READY = 1u << 1,   /**< the axes are trusted: mismatch_time of data, sigma ≤ ready_sigma,
                                              fit_residual ≤ mismatch_ratio, ambiguity ≤ ambiguity_ratio. */
    COAHRS_HINGE_AXES_MISMATCH = 1u << 2 /**< fit_residual > mismatch_ratio with mismatch_time of data: no hinge. */
};

/** User parameters (SI units; reasons for the defaults in docs/body.md). */
typedef struct {
    coahrs_real window_tau;   /**< forgetting time of the accumulated cost (s, > 0). 60 s. */
    coahrs_real solve_period; /**< how often the axes are solved for (s, > 0). 0.5 s. */
    coahrs_real min_time;     /**< data the window must hold before the first solve (s, > 0). 1 s. */
    coahrs_real ready_sigma;  /**< axes trusted below this standard deviation (rad, > 0). 1°. */
    coahrs_real corr_time;    /**< time over which residuals are taken as correlated (s, > 0). 0.1 s. */
    coahrs_real rate_floor;   /**< in the sample weight, so that rest does not divide by zero (rad/s, > 0). 0.1. */
    coahrs_real mismatch_ratio; /**< fit_residual above which the two segments do not move as a hinge (> 0). 0.15. */
    coahrs_real mismatch_time;  /**< data the window must hold before either READY or MISMATCH (s, > 0): in 1 s
                                     two slow, unrelated movements can fit a hinge. 3 s. */
    coahrs_real ambiguity_ratio; /**< axes trusted only while no distinct minimum costs less than 1/this times
                                      theirs (ambiguity ≤ this, (0, 1]). 0.25. */
} CoahrsHingeAxesParams;

/** Everything that changes from sample to sample; saving and restoring it resumes exactly. */
typedef struct {
    coahrs_real info[78];       /**< A, packed upper triangle, row by row. */
    coahrs_real rhs[12];        /**< b. */
    coahrs_real y2;             /**< c. */
    coahrs_real count;          /**< Σ λ (samples in the window). */
    coahrs_real time;           /**< Σ λ dt (s in the window). */
    coahrs_real elapsed;        /**< since the last solve (s). */
    coahrs_real parent_axis[3]; /**< j_p (unit; valid once have_axes). */
    coahrs_real child_axis[3];  /**< j_c (unit). */
    coahrs_real motion;         /**< Σ λ w (‖ω_p‖² + ‖ω_c‖²): the rates' own weighted square. */
    coahrs_real sigma;          /**< the larger of the two axes' standard deviations (rad); +max before a solve. */
    coahrs_real fit_residual;   /**< √(C / motion) at the axes: the share of the rates Seel's constraint leaves
                                     unexplained (a simulated hinge 0.005–0.015, a ball or 2-DoF joint 0.3–0.5). */
    coahrs_real ambiguity;      /**< the axes' cost over that of the best distinct minimum (10° or more apart)
                                     from a grid of starts: near 1, the data cannot tell them apart; 1 before a solve. */
    int have_axes;              /**< 1 once solved for. */
} CoahrsHingeAxesState;

typedef struct {
    CoahrsHingeAxesParams params;
    CoahrsHingeAxesState state;
} CoahrsHingeAxes;

/** Defaults (see CoahrsHingeAxesParams). */
extern const CoahrsHingeAxesParams coahrs_hinge_axes_params_default;

/** Check every parameter; the first violation is reported. */
CoahrsParamCheck coahrs_hinge_axes_params_check(const CoahrsHingeAxesParams *params);

/** Set up (NULL: the defaults) and reset. @return COAHRS_OK, COAHRS_ERR_NULL or COAHRS_ERR_PARAM. */
int coahrs_hinge_axes_init(CoahrsHingeAxes *ha, const CoahrsHingeAxesParams *params);

/** Forget everything accumulated. */
void coahrs_hinge_axes_reset(CoahrsHingeAxes *ha);

/**
 * @brief One sample of both gyroscopes (rad/s, each in its own sensor's axes).
 * @param dt time since the last sample (s); not finite or ≤ 0, or a rate not finite: skipped.
 * @return COAHRS_HINGE_AXES_* bits.
 */
uint32_t coahrs_hinge_axes_update(CoahrsHingeAxes *ha, const coahrs_real gyr_parent[3],
                                  const coahrs_real gyr_child[3], coahrs_real dt);

#ifdef __cplusplus
}
#endif

#endif /* COAHRS_HINGE_AXES_H */
