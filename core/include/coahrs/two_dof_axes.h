/**
 * @file two_dof_axes.h
 * @brief A 2-DoF joint's two axes in the sensors' axes, fitted on the fly (Laidig, Weygers, Seel
 *        2022) over a window of the two sensors' rates and own attitudes; no heap.
 *
 * A 2-DoF joint turns the child about j1 fixed in the parent, then about j2 fixed in the child.
 * With a1 = R_p j1 and a2 = R_z(δ) R_c j2 (δ the offset between the two own headings, unknown in
 * 6D), two residuals per sample vanish:
 *
 *   e_ori  = ∠(a1, a2) − γ                                   (the angle between the axes is fixed),
 *   e_rate = (R_z(δ) R_c ω_c − R_p ω_p) · n / w_ref            (the relative rate lies in their plane),
 *
 * n = a1 × a2 / ‖a1 × a2‖, w_ref the RMS of the two rates. j1, j2 (each moved on its tangent
 * plane), γ and δ (6D) minimise Σ w e² (Levenberg–Marquardt, Huber weights, a numeric Jacobian),
 * from the last fit or, before one, from a grid of 4 × 4 axis pairs × 4 offsets screened on every
 * few samples. The quality figures of coahrs.body.two_dof_axes_laidig2022 (excitation, the axes'
 * standard deviations, the tilt that the residuals could cause) decide whether the movement
 * determined the axes (problems == 0). Twin: python/coahrs/body/two_dof_axes.py (the fit) and
 * python/coahrs/reference_two_dof_axes.py (the window and its schedule).
 *
 * The window keeps the last window_s of samples at rate_hz (a ring of COAHRS_TWO_DOF_MAX_ROWS
 * rows: define it before including this header, the same for the library and its users, to
 * change it; 750 rows are 42 KB in float). coahrs_two_dof_axes_update keeps a sample and says when
 * a fit is due: at first_fit_s of data, then at twice the data after each refused fit until one
 * is accepted, then every fit_period_s. A fault at either sensor (a gap, a gyroscope not finite or
 * saturated, an attitude initialised again) breaks the relation between the two own headings that
 * the window's rows share: coahrs_two_dof_axes_restart empties the window and keeps the axes, and
 * the schedule starts again (the next accepted fit is FIRST, so that the chain takes its δ). coahrs_two_dof_axes_solve fits (a microcontroller may run
 * it in a low-priority task); coahrs_chain_update_fitting (chain.h) does both in a chain's step.
 */
#ifndef COAHRS_TWO_DOF_AXES_H
#define COAHRS_TWO_DOF_AXES_H

#include <stddef.h>

#include "coahrs/common.h"
#include "coahrs/params.h"

#ifdef __cplusplus
extern "C" {
#endif

#ifndef COAHRS_TWO_DOF_MAX_ROWS
#define COAHRS_TWO_DOF_MAX_ROWS 750
#endif

/** Columns of a window row: gyr_parent (rad/s), gyr_child, quat_parent, quat_child (own attitudes, [w,x,y,z]). */
#define COAHRS_TWO_DOF_COLUMNS 14

/** Bits of coahrs_two_dof_axes_update and _solve. */
enum {
    COAHRS_TWO_DOF_KEPT = 1u << 0,     /**< the sample went into the window. */
    COAHRS_TWO_DOF_DUE = 1u << 1,      /**< a fit is due (call coahrs_two_dof_axes_solve). */
    COAHRS_TWO_DOF_ACCEPTED = 1u << 2, /**< the fit determined the axes: state.fit holds it. */
    COAHRS_TWO_DOF_FIRST = 1u << 3     /**< ... and it is the first one accepted since the reset or a restart. */
};

/** Why a fit does not determine the axes (CoahrsTwoDofFit.problems). */
enum {
    COAHRS_TWO_DOF_TOO_FEW = 1u << 0,    /**< fewer than 10 usable rows. */
    COAHRS_TWO_DOF_NO_MOTION = 1u << 1,  /**< the gyroscopes read zero throughout. */
    COAHRS_TWO_DOF_EXCITATION = 1u << 2, /**< excitation < min_excitation: a direction left undetermined. */
    COAHRS_TWO_DOF_LOOSE = 1u << 3,      /**< residual_axis_tilt > max_residual_tilt. */
    COAHRS_TWO_DOF_UNCERTAIN = 1u << 4,  /**< an axis' standard deviation > max_axis_std. */
    COAHRS_TWO_DOF_NOT_FINITE = 1u << 5  /**< the fit ran into values not finite (rates or attitudes so large that
                                              their products overflow). */
};

/** User parameters (SI units; reasons for the defaults in docs/body.md). */
typedef struct {
    coahrs_real window_s;          /**< the window's length (s, > 0; window_s × rate_hz ≤ COAHRS_TWO_DOF_MAX_ROWS).
                                        30 s: δ between two 6D attitudes is taken as constant over it. */
    coahrs_real rate_hz;           /**< rows kept per second (Hz, > 0). 25 Hz: the axes as at 100 Hz. */
    coahrs_real first_fit_s;       /**< the first fit at this much data (s, > 0). 2 s. */
    coahrs_real fit_period_s;      /**< once a fit is accepted, the next ones this often (s, > 0). 10 s. */
    coahrs_real min_excitation;    /**< below it the movement left a direction undetermined (> 0). 0.04. */
    coahrs_real max_residual_tilt; /**< above it the residuals could tilt the axes too far (rad, > 0). 15°. */
    coahrs_real max_axis_std;      /**< above it an axis is too uncertain (rad, > 0). 3°. */
    int iterations;                /**< Levenberg–Marquardt iterations of the final fit (1..1000). 25. */
    coahrs_real delta_sigma;       /**< coahrs_chain_update_fitting, 6D: the first accepted fit's δ goes to the
                                        joint with this standard deviation (rad, > 0). 5°: it is the mean over a
                                        few seconds while δ drifts with the vertical biases; the constraint
                                        corrects it within a second. */
} CoahrsTwoDofAxesParams;

/** A fit's result (angles in rad). */
typedef struct {
    coahrs_real parent_axis[3];     /**< j1, in the parent sensor's axes (unit). */
    coahrs_real child_axis[3];      /**< j2, in the child sensor's axes (unit). */
    coahrs_real heading_offset;     /**< δ (rad, (−π, π]; 0 without heading_offset): the child's own attitudes
                                         turned by δ about the vertical share the parent's own heading. */
    coahrs_real axes_angle;         /**< γ between the axes (rad). */
    coahrs_real orientation_residual_rms; /**< of e_ori (rad). */
    coahrs_real rate_residual_rms;  /**< of e_rate before normalisation (rad/s). */
    coahrs_real excitation;         /**< √(λ_min(JᵀJ) / n) (no unit). */
    coahrs_real residual_axis_tilt; /**< orientation_residual_rms / excitation (rad). */
    coahrs_real axis_std_parent;    /**< j1's standard deviation (rad, independent residuals assumed). */
    coahrs_real axis_std_child;     /**< j2's. */
    int samples_used;               /**< rows fitted. */
    uint32_t problems;              /**< COAHRS_TWO_DOF_TOO_FEW.. bits; 0: the axes are determined. */
} CoahrsTwoDofFit;

/** Everything that changes from sample to sample; saving and restoring it resumes exactly. */
typedef struct {
    coahrs_real rows[COAHRS_TWO_DOF_MAX_ROWS][COAHRS_TWO_DOF_COLUMNS]; /**< the window, a ring. */
    int first;                /**< the oldest row's index. */
    int count;                /**< rows in use. */
    coahrs_real since_kept;   /**< s since the last row kept. */
    coahrs_real elapsed;      /**< s of data since the reset. */
    coahrs_real since_fit;    /**< s since the last fit. */
    int refused;              /**< fits refused since the reset or restart, before one accepted. */
    int have_fit;             /**< 1 once a fit is accepted (kept by a restart: the axes are the sensors'). */
    int pending;              /**< 1 from the reset or a restart until a fit is accepted. */
    CoahrsTwoDofFit fit;      /**< the latest accepted fit (valid once have_fit): the next one starts from it. */
} CoahrsTwoDofAxesState;

typedef struct {
    CoahrsTwoDofAxesParams params;
    CoahrsTwoDofAxesState state;
    int sensor;                                   /**< for coahrs_chain_update_fitting: the chain's joint
                                                       parent[sensor] → sensor (set by init). */
    int capacity;                                 /**< derived: the window's rows, ⌈window_s × rate_hz⌉ (init). */
    coahrs_real scratch[2 * COAHRS_TWO_DOF_MAX_ROWS]; /**< the residuals' medians (Huber), not state. */
} CoahrsTwoDofAxes;

/** Defaults (see CoahrsTwoDofAxesParams). */
extern const CoahrsTwoDofAxesParams coahrs_two_dof_axes_params_default;

/** Check every parameter; the first violation is reported. */
CoahrsParamCheck coahrs_two_dof_axes_params_check(const CoahrsTwoDofAxesParams *params);

/** Set up (NULL: the defaults) for the joint to chain sensor `sensor` (any value outside a chain), and reset.
 * @return COAHRS_OK, COAHRS_ERR_NULL or COAHRS_ERR_PARAM. */
int coahrs_two_dof_axes_init(CoahrsTwoDofAxes *ta, const CoahrsTwoDofAxesParams *params, int sensor);

/** Forget the window and every fit. */
void coahrs_two_dof_axes_reset(CoahrsTwoDofAxes *ta);

/** A fault at either sensor: empty the window, keep the latest fit as the next one's start, and
 * schedule fits as after the reset. */
void coahrs_two_dof_axes_restart(CoahrsTwoDofAxes *ta);

/**
 * @brief One sample: the two rates (rad/s, each sensor's axes) and own attitudes (sensor → own earth frame).
 * @param dt time since the last sample (s; not finite or ≤ 0 counts as 0). A row not finite is not kept.
 * @return COAHRS_TWO_DOF_KEPT, COAHRS_TWO_DOF_DUE bits.
 */
uint32_t coahrs_two_dof_axes_update(CoahrsTwoDofAxes *ta, const coahrs_real gyr_parent[3],
                                    const coahrs_real gyr_child[3], const coahrs_real quat_parent[4],
                                    const coahrs_real quat_child[4], coahrs_real dt);

/**
 * @brief Fit on the window (from the last accepted fit, else from the grid); an accepted fit goes
 *        into state.fit.
 * @param heading_offset 1: estimate δ (6D: the two own headings are independent); 0: δ = 0.
 * @param out the fit, accepted or not (may be NULL).
 * @return COAHRS_TWO_DOF_ACCEPTED and COAHRS_TWO_DOF_FIRST bits.
 */
uint32_t coahrs_two_dof_axes_solve(CoahrsTwoDofAxes *ta, int heading_offset, CoahrsTwoDofFit *out);

/**
 * @brief The fit on n rows of COAHRS_TWO_DOF_COLUMNS (rows with a value not finite or a zero
 *        quaternion left out), as coahrs.body.two_dof_axes_laidig2022(..., strict=False).
 * @param start NULL (search the grid) or an estimate to refine (its axes also fix the signs).
 * @param scratch 2 n reals.
 * @return COAHRS_OK, COAHRS_ERR_NULL or COAHRS_ERR_PARAM; the verdict is in out->problems.
 */
int coahrs_two_dof_axes_fit(const CoahrsTwoDofAxesParams *params, const coahrs_real *rows, size_t n,
                            int heading_offset, const CoahrsTwoDofFit *start, coahrs_real *scratch,
                            CoahrsTwoDofFit *out);

#ifdef __cplusplus
}
#endif

#endif /* COAHRS_TWO_DOF_AXES_H */
