/* A chain of sensors through their joints (chain.h); twin: ReferenceChain in python/coahrs/reference_joint.py. */
#include "coahrs/chain.h"

static const uint32_t field_untrusted = COAHRS_FLAG_NO_MAG | COAHRS_FLAG_MAG_DISTURBED | COAHRS_FLAG_UNINITIALISED;
/* A sensor's own attitude did not follow its motion on this sample: the heading it shares with
 * its neighbour's may have jumped (coahrs_two_dof_axes_restart). */
static const uint32_t attitude_fault = COAHRS_FLAG_BAD_GYR | COAHRS_FLAG_BAD_DT | COAHRS_FLAG_GYR_SATURATED |
                                       COAHRS_FLAG_GAP | COAHRS_FLAG_INITIALISED | COAHRS_FLAG_UNINITIALISED;

int coahrs_chain_init(CoahrsChain *chain, int n_sensors, const int *parent, const CoahrsParams *sensor_params,
                      const CoahrsJointParams *joint_params) {
    int i, status;
    if (chain == NULL || parent == NULL) {
        return COAHRS_ERR_NULL;
    }
    if (n_sensors < 1 || n_sensors > COAHRS_CHAIN_MAX_SENSORS) {
        return COAHRS_ERR_ARGUMENT;
    }
    for (i = 0; i < n_sensors; ++i) {
        if (parent[i] < -1 || parent[i] >= i) {
            return COAHRS_ERR_ARGUMENT;
        }
    }
    for (i = 0; i < n_sensors; ++i) {
        CoahrsJointParams jp = joint_params != NULL ? joint_params[i] : coahrs_joint_params_default;
        if (joint_params == NULL) {
            jp.type = COAHRS_JOINT_BALL;
        }
        if (parent[i] >= 0 && coahrs_joint_params_check(&jp).status != COAHRS_OK) {
            return COAHRS_ERR_PARAM;
        }
        if (parent[i] < 0) {
            jp = coahrs_joint_params_default;
        }
        status = coahrs_observer_init(&chain->sensor[i],
                                      sensor_params != NULL ? sensor_params : &coahrs_params_extended_default);
        if (status != COAHRS_OK) {
            return status;
        }
        (void)coahrs_joint_heading_init(&chain->joint[i], &jp);
        {
            CoahrsHingeAxesParams ap = coahrs_hinge_axes_params_default;
            ap.window_tau = jp.axes_window_tau;
            ap.ready_sigma = jp.axes_ready_sigma;
            (void)coahrs_hinge_axes_init(&chain->axes[i], &ap);
        }
        chain->parent[i] = parent[i];
    }
    chain->n_sensors = n_sensors;
    coahrs_chain_reset(chain);
    return COAHRS_OK;
}

void coahrs_chain_reset(CoahrsChain *chain) {
    int i, k;
    for (i = 0; i < chain->n_sensors; ++i) {
        (void)coahrs_observer_reset(&chain->sensor[i], NULL);
        coahrs_joint_heading_reset(&chain->joint[i]);
        coahrs_hinge_axes_reset(&chain->axes[i]);
        for (k = 0; k < 4; ++k) {
            chain->quat[i][k] = k == 0 ? COAHRS_R(1.0) : COAHRS_R(0.0);
        }
        chain->sensor_flags[i] = 0;
        chain->joint_flags[i] = 0;
    }
}

/* The joint parent[sensor] → sensor where it is a hinge or a 2-DoF joint, else NULL. */
static CoahrsJointHeading *settable_joint(CoahrsChain *chain, int sensor) {
    if (sensor < 0 || sensor >= chain->n_sensors || chain->parent[sensor] < 0
        || chain->joint[sensor].params.type == COAHRS_JOINT_BALL) {
        return NULL;
    }
    return &chain->joint[sensor];
}

int coahrs_chain_set_joint_axes(CoahrsChain *chain, int sensor, const coahrs_real parent_axis[3],
                                const coahrs_real child_axis[3], coahrs_real axis_angle) {
    CoahrsJointHeading *jh;
    if (chain == NULL) {
        return COAHRS_ERR_NULL;
    }
    jh = settable_joint(chain, sensor);
    return jh == NULL ? COAHRS_ERR_ARGUMENT : coahrs_joint_heading_set_axes(jh, parent_axis, child_axis, axis_angle);
}

int coahrs_chain_set_joint_delta(CoahrsChain *chain, int sensor, coahrs_real delta, coahrs_real sigma) {
    CoahrsJointHeading *jh;
    if (chain == NULL) {
        return COAHRS_ERR_NULL;
    }
    jh = settable_joint(chain, sensor);
    return jh == NULL ? COAHRS_ERR_ARGUMENT : coahrs_joint_heading_set_delta(jh, delta, sigma);
}

static int field_trusted(const CoahrsChain *chain, int i, const coahrs_real *mag) {
    return mag != NULL && (chain->sensor_flags[i] & field_untrusted) == 0 && !chain->sensor[i].state.heading_pending;
}

uint32_t coahrs_chain_update(CoahrsChain *chain, const coahrs_real *gyr, const coahrs_real *acc,
                             const coahrs_real *mag, coahrs_real dt) {
    uint32_t all = 0;
    int i;
    if (chain == NULL || gyr == NULL || acc == NULL) {
        return 0;
    }
    for (i = 0; i < chain->n_sensors; ++i) {
        chain->sensor_flags[i] = coahrs_observer_update(&chain->sensor[i], gyr + 3 * i, acc + 3 * i,
                                                        mag != NULL ? mag + 3 * i : NULL, dt);
    }
    for (i = 0; i < chain->n_sensors; ++i) {
        const int p = chain->parent[i];
        coahrs_real q[4];
        coahrs_real parent_delta;
        uint32_t axes_flags;
        coahrs_observer_get_quat(&chain->sensor[i], q);
        if (p < 0) {
            int k;
            for (k = 0; k < 4; ++k) {
                chain->quat[i][k] = q[k];
            }
            chain->joint_flags[i] = 0;
            continue;
        }
        /* a joint nothing has measured yet takes its parent's offset: the two own headings taken to
         * agree (as two fields do), until the constraint or the fields say otherwise */
        parent_delta = chain->parent[p] < 0 ? COAHRS_R(0.0) : chain->joint[p].state.delta;
        axes_flags = 0;
        if (chain->joint[i].params.estimate_axes && chain->joint[i].params.type == COAHRS_JOINT_HINGE) {
            const uint32_t f = coahrs_hinge_axes_update(&chain->axes[i], gyr + 3 * p, gyr + 3 * i, dt);
            /* rates no hinge explains: the joint is not one, whether its axes were trusted before or not */
            axes_flags = (f & COAHRS_HINGE_AXES_MISMATCH) ? COAHRS_JOINT_FLAG_MISMATCH : 0u;
            if ((f & COAHRS_HINGE_AXES_READY) && ((f & COAHRS_HINGE_AXES_SOLVED) || !chain->joint[i].state.axes_known)) {
                (void)coahrs_joint_heading_set_axes(&chain->joint[i], chain->axes[i].state.parent_axis,
                                                    chain->axes[i].state.child_axis, chain->joint[i].params.axis_angle);
            }
        }
        if ((chain->sensor_flags[i] | chain->sensor_flags[p]) & attitude_fault) {
            /* the two own headings' relation may have jumped: δ is found again */
            coahrs_joint_heading_restart(&chain->joint[i]);
        }
        if (!chain->joint[i].state.initialised) {
            chain->joint[i].state.delta = parent_delta;
        }
        if (((chain->sensor_flags[i] | chain->sensor_flags[p]) & COAHRS_FLAG_UNINITIALISED) == 0) {
            /* the parent's offset is the target where both fields say the two headings agree */
            const int agree = field_trusted(chain, i, mag) && field_trusted(chain, p, mag);
            chain->joint_flags[i] = coahrs_joint_heading_update(&chain->joint[i], chain->quat[p], q, dt,
                                                                agree ? &parent_delta : NULL);
        } else {
            chain->joint_flags[i] = 0;
        }
        chain->joint_flags[i] |= axes_flags;
        coahrs_joint_heading_apply(&chain->joint[i], q, chain->quat[i]);
        all |= chain->joint_flags[i];
    }
    return all;
}

uint32_t coahrs_chain_update_fitting(CoahrsChain *chain, CoahrsTwoDofAxes *fits, int n_fits, const coahrs_real *gyr,
                                     const coahrs_real *acc, const coahrs_real *mag, coahrs_real dt) {
    const uint32_t all = coahrs_chain_update(chain, gyr, acc, mag, dt);
    int k;
    if (chain == NULL || gyr == NULL || acc == NULL || fits == NULL) {
        return all;
    }
    for (k = 0; k < n_fits; ++k) {
        CoahrsTwoDofAxes *fa = &fits[k];
        const int i = fa->sensor;
        int p;
        coahrs_real qp[4], qc[4];
        if (settable_joint(chain, i) == NULL || chain->joint[i].params.type != COAHRS_JOINT_2DOF) {
            continue;
        }
        p = chain->parent[i];
        if ((chain->sensor_flags[p] | chain->sensor_flags[i]) & attitude_fault) {
            coahrs_two_dof_axes_restart(fa);
            continue;
        }
        /* the fit wants each sensor's own attitude: the chain's heading taken off again */
        coahrs_observer_get_quat(&chain->sensor[p], qp);
        coahrs_observer_get_quat(&chain->sensor[i], qc);
        if (coahrs_two_dof_axes_update(fa, gyr + 3 * p, gyr + 3 * i, qp, qc, dt) & COAHRS_TWO_DOF_DUE) {
            const uint32_t r = coahrs_two_dof_axes_solve(fa, mag == NULL, NULL);
            const CoahrsTwoDofFit *f = &fa->state.fit;
            if (r & COAHRS_TWO_DOF_ACCEPTED) {
                (void)coahrs_chain_set_joint_axes(chain, i, f->parent_axis, f->child_axis, f->axes_angle);
                if ((r & COAHRS_TWO_DOF_FIRST) && mag == NULL) {
                    /* 6D: the fit's offset between the two own headings is δ at once, on top of the
                     * parent's; the joint need not gather its own acquisition window first */
                    const coahrs_real parent_delta = chain->parent[p] < 0 ? COAHRS_R(0.0) : chain->joint[p].state.delta;
                    (void)coahrs_chain_set_joint_delta(chain, i, parent_delta + f->heading_offset,
                                                       fa->params.delta_sigma);
                }
            }
        }
    }
    return all;
}

int coahrs_chain_update_batch(CoahrsChain *chain, const coahrs_real *gyr, const coahrs_real *acc,
                              const coahrs_real *mag, const coahrs_real *dt, coahrs_real dt_fixed, size_t n,
                              coahrs_real *quat_out, coahrs_real *delta_out, uint32_t *joint_flags_out,
                              uint32_t *sensor_flags_out, coahrs_real *residual_out, coahrs_real *sigma_out) {
    return coahrs_chain_update_batch_fitting(chain, NULL, 0, gyr, acc, mag, dt, dt_fixed, n, quat_out, delta_out,
                                             joint_flags_out, sensor_flags_out, residual_out, sigma_out);
}

int coahrs_chain_update_batch_fitting(CoahrsChain *chain, CoahrsTwoDofAxes *fits, int n_fits, const coahrs_real *gyr,
                                      const coahrs_real *acc, const coahrs_real *mag, const coahrs_real *dt,
                                      coahrs_real dt_fixed, size_t n, coahrs_real *quat_out, coahrs_real *delta_out,
                                      uint32_t *joint_flags_out, uint32_t *sensor_flags_out, coahrs_real *residual_out,
                                      coahrs_real *sigma_out) {
    size_t t;
    int i, k;
    size_t s;
    if (chain == NULL || (n > 0 && (gyr == NULL || acc == NULL))) {
        return COAHRS_ERR_NULL;
    }
    s = (size_t)chain->n_sensors;
    for (t = 0; t < n; ++t) {
        (void)coahrs_chain_update_fitting(chain, fits, n_fits, gyr + 3 * s * t, acc + 3 * s * t,
                                          mag != NULL ? mag + 3 * s * t : NULL, dt != NULL ? dt[t] : dt_fixed);
        for (i = 0; i < chain->n_sensors; ++i) {
            const size_t j = s * t + (size_t)i;
            if (quat_out != NULL) {
                for (k = 0; k < 4; ++k) {
                    quat_out[4 * j + (size_t)k] = chain->quat[i][k];
                }
            }
            if (delta_out != NULL) {
                delta_out[j] = chain->parent[i] < 0 ? COAHRS_R(0.0) : chain->joint[i].state.delta;
            }
            if (joint_flags_out != NULL) {
                joint_flags_out[j] = chain->joint_flags[i];
            }
            if (sensor_flags_out != NULL) {
                sensor_flags_out[j] = chain->sensor_flags[i];
            }
            if (residual_out != NULL) {
                residual_out[j] = chain->parent[i] < 0 ? COAHRS_R(0.0) : chain->joint[i].state.residual;
            }
            if (sigma_out != NULL) {
                sigma_out[j] = chain->parent[i] < 0 ? COAHRS_R(0.0)
                                                    : coahrs_joint_heading_diagnostics(&chain->joint[i]).delta_sigma;
            }
        }
    }
    return COAHRS_OK;
}
