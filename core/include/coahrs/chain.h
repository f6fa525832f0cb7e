/**
 * @file chain.h
 * @brief A chain (any tree) of sensors on body segments, one call per time step for all of them:
 *        each sensor's own observer (observer.h), and each joint's heading offset from its
 *        kinematic constraint (joint_heading.h), so that every sensor's heading agrees with the
 *        root's through the joints.
 *
 * Sensors are numbered in tree order: parent[i] < i, parent[0] = −1 (more roots: more −1). Sensor
 * i's attitude in the chain's heading is R_z(δ_i) ⊗ q_i, δ_i of its joint to parent[i] estimated
 * from the parent's attitude already in the chain's heading, so offsets add up along the tree.
 * With magnetometers, a joint's offset is pulled towards its parent's (the two fields agree)
 * only on samples where both sensors' fields are trusted (no COAHRS_FLAG_MAG_DISTURBED, no
 * COAHRS_FLAG_NO_MAG, heading known): the constraint decides elsewhere, and holds the offset
 * where the joint constrains nothing (a ball joint, a 2-DoF joint at rest). A fault at either
 * sensor of a joint (a gap, a gyroscope not finite or saturated, an attitude initialised again)
 * restarts its offset (coahrs_joint_heading_restart): the own headings' relation may have jumped.
 * A hinge with estimate_axes has its axes estimated from the two gyroscopes (hinge_axes.h); the
 * joint uses the latest trusted ones, and measures nothing before the first. A 2-DoF joint with
 * estimate_axes measures nothing until its axes are set: coahrs_chain_set_joint_axes, or a
 * CoahrsTwoDofAxes fit per such joint passed to coahrs_chain_update_fitting (its window of tens of
 * seconds is kept outside the chain, so that a chain without 2-DoF joints does not carry it).
 *
 * No heap: the chain holds COAHRS_CHAIN_MAX_SENSORS observers (define it before including this
 * header, the same for the library and its users, to change it).
 */
#ifndef COAHRS_CHAIN_H
#define COAHRS_CHAIN_H

#include "coahrs/hinge_axes.h"
#include "coahrs/joint_heading.h"
#include "coahrs/observer.h"
#include "coahrs/two_dof_axes.h"

#ifdef __cplusplus
extern "C" {
#endif

#ifndef COAHRS_CHAIN_MAX_SENSORS
#define COAHRS_CHAIN_MAX_SENSORS 8
#endif

/** The chain object: allocate it anywhere (it is large: COAHRS_CHAIN_MAX_SENSORS observers). */
typedef struct {
    int n_sensors;                                          /**< sensors in use (1..COAHRS_CHAIN_MAX_SENSORS). */
    int parent[COAHRS_CHAIN_MAX_SENSORS];                   /**< parent sensor of each, −1 for a root. */
    CoahrsObserver sensor[COAHRS_CHAIN_MAX_SENSORS];        /**< each sensor's own observer. */
    CoahrsJointHeading joint[COAHRS_CHAIN_MAX_SENSORS];     /**< joint[i]: parent[i] → i (unused for roots). */
    CoahrsHingeAxes axes[COAHRS_CHAIN_MAX_SENSORS];         /**< axes[i]: joint[i]'s axes (used with estimate_axes). */
    coahrs_real quat[COAHRS_CHAIN_MAX_SENSORS][4];          /**< attitudes in the chain's heading, last sample. */
    uint32_t sensor_flags[COAHRS_CHAIN_MAX_SENSORS];        /**< COAHRS_FLAG_* of each sensor, last sample. */
    uint32_t joint_flags[COAHRS_CHAIN_MAX_SENSORS];         /**< COAHRS_JOINT_FLAG_* of each joint, last sample. */
} CoahrsChain;

/**
 * @brief Set up a chain and reset it.
 * @param n_sensors 1..COAHRS_CHAIN_MAX_SENSORS.
 * @param parent    n_sensors parent indices: parent[i] in [0, i) or −1 (a root).
 * @param sensor_params parameters of every sensor's observer (one set for all; NULL: the extended defaults).
 * @param joint_params  n_sensors joint parameter sets (entry i for the joint parent[i] → i; ignored
 *                      for roots), or NULL (every joint a ball joint: no constraint).
 * @return COAHRS_OK, COAHRS_ERR_NULL, COAHRS_ERR_ARGUMENT (n_sensors or a parent index) or
 *         COAHRS_ERR_PARAM (a parameter set).
 */
int coahrs_chain_init(CoahrsChain *chain, int n_sensors, const int *parent, const CoahrsParams *sensor_params,
                      const CoahrsJointParams *joint_params);

/** Reset every observer and joint (parameters kept). */
void coahrs_chain_reset(CoahrsChain *chain);

/**
 * @brief The axes (and a 2-DoF joint's angle γ between them, rad) of the joint parent[sensor] →
 *        sensor from the next step on (coahrs_joint_heading_set_axes): for a 2-DoF joint with
 *        estimate_axes, whose axes the caller fits; allowed for any hinge or 2-DoF joint.
 * @return COAHRS_OK, COAHRS_ERR_NULL, COAHRS_ERR_ARGUMENT (no such joint, a root, a ball joint, or
 *         axes / angle refused by coahrs_joint_heading_set_axes; nothing changed).
 */
int coahrs_chain_set_joint_axes(CoahrsChain *chain, int sensor, const coahrs_real parent_axis[3],
                                const coahrs_real child_axis[3], coahrs_real axis_angle);

/** δ of the joint parent[sensor] → sensor from outside (coahrs_joint_heading_set_delta), in the
 * chain's heading: the parent's δ plus the offset from the child's own heading to the parent's.
 * @return COAHRS_OK, COAHRS_ERR_NULL or COAHRS_ERR_ARGUMENT (no such joint, a root, a ball joint, or
 *         values refused by coahrs_joint_heading_set_delta; nothing changed). */
int coahrs_chain_set_joint_delta(CoahrsChain *chain, int sensor, coahrs_real delta, coahrs_real sigma);

/**
 * @brief One time step of every sensor.
 * @param gyr, acc n_sensors×3 row-major (rad/s; specific force, any unit).
 * @param mag n_sensors×3 or NULL (6D); a row of NaN: that sensor has no field on this sample.
 * @param dt  time since the previous step (s), the same for all sensors (one time base).
 * @return OR of the joints' COAHRS_JOINT_FLAG_* bits (per joint: chain->joint_flags).
 */
uint32_t coahrs_chain_update(CoahrsChain *chain, const coahrs_real *gyr, const coahrs_real *acc,
                             const coahrs_real *mag, coahrs_real dt);

/**
 * @brief One time step of every sensor (coahrs_chain_update), then of each 2-DoF axes fit:
 *        fits[k] keeps the sample's rates and own attitudes of the joint parent[s] → s,
 *        s = fits[k].sensor, and when a fit is due solves (heading offset with mag == NULL); an
 *        accepted fit's axes and γ go to the joint from the next step on, and in 6D the first
 *        one's heading offset becomes its δ (with fits[k].params.delta_sigma). A fault at
 *        either sensor (a gap, a gyroscope not finite or saturated, an attitude initialised)
 *        restarts the fit's window (coahrs_two_dof_axes_restart), and its δ is taken again.
 * @param fits n_fits fits (may be NULL with n_fits 0); a fit whose sensor is no 2-DoF joint of the chain is skipped.
 * @return as coahrs_chain_update.
 */
uint32_t coahrs_chain_update_fitting(CoahrsChain *chain, CoahrsTwoDofAxes *fits, int n_fits, const coahrs_real *gyr,
                                     const coahrs_real *acc, const coahrs_real *mag, coahrs_real dt);

/**
 * @brief n time steps (the same as n calls of coahrs_chain_update).
 * @param gyr, acc n×n_sensors×3; mag the same or NULL; dt n steps or NULL for dt_fixed.
 * @param quat_out  n×n_sensors×4 attitudes in the chain's heading (may be NULL).
 * @param delta_out n×n_sensors joint offsets δ (rad; 0 for roots) (may be NULL).
 * @param joint_flags_out n×n_sensors joint flags (may be NULL); sensor_flags_out likewise.
 * @param residual_out n×n_sensors low-passed constraint residuals (rad) (may be NULL).
 * @param sigma_out n×n_sensors standard deviations of δ (rad; 0 for roots) (may be NULL).
 * @return COAHRS_OK or COAHRS_ERR_NULL.
 */
int coahrs_chain_update_batch(CoahrsChain *chain, const coahrs_real *gyr, const coahrs_real *acc,
                              const coahrs_real *mag, const coahrs_real *dt, coahrs_real dt_fixed, size_t n,
                              coahrs_real *quat_out, coahrs_real *delta_out, uint32_t *joint_flags_out,
                              uint32_t *sensor_flags_out, coahrs_real *residual_out, coahrs_real *sigma_out);

/** n time steps of coahrs_chain_update_fitting; the other arguments as coahrs_chain_update_batch. */
int coahrs_chain_update_batch_fitting(CoahrsChain *chain, CoahrsTwoDofAxes *fits, int n_fits, const coahrs_real *gyr,
                                      const coahrs_real *acc, const coahrs_real *mag, const coahrs_real *dt,
                                      coahrs_real dt_fixed, size_t n, coahrs_real *quat_out, coahrs_real *delta_out,
                                      uint32_t *joint_flags_out, uint32_t *sensor_flags_out, coahrs_real *residual_out,
                                      coahrs_real *sigma_out);

#ifdef __cplusplus
}
#endif

#endif /* COAHRS_CHAIN_H */
