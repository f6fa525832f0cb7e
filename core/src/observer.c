/* The observer object (observer.h): parameters and their derived coefficients, reset, the state,
 * and the entry points, which run one of the two variants per sample: the paper's observer
 * (core/src/paper.c, eqs. 7-13 with the LMA output of Section II-C as measurement) or the extended
 * one (core/src/extended.c). The readable twin is python/coahrs/reference.py. */
#include "coahrs/observer.h"

#include <math.h>

#include "coahrs/quaternion.h"
#include "steps.h"

static int is_identity3(const coahrs_real m[9]) {
    int i;
    for (i = 0; i < 9; ++i) {
        if (m[i] != ((i % 4 == 0) ? COAHRS_R(1.0) : COAHRS_R(0.0))) {
            return 0;
        }
    }
    return 1;
}

/* Parameters and derived coefficients, the state untouched (and not read: init calls this on an
 * observer whose state is not set yet). */
static int apply_params(CoahrsObserver *obs, const CoahrsParams *params) {
    CoahrsCoeffs *c;
    int i;
    if (obs == NULL) {
        return COAHRS_ERR_NULL;
    }
    if (params == NULL) {
        params = &coahrs_params_default;
    }
    if (coahrs_params_check(params).status != COAHRS_OK) {
        return COAHRS_ERR_PARAM;
    }
    obs->params = *params;
    c = &obs->coeffs;
    coahrs_reference_vectors_(params->frame, params->mag_inclination, c->acc_ref, c->mag_ref_fixed);
    c->inv_boundary_layer = COAHRS_R(1.0) / params->boundary_layer;
    c->lma.lambda = params->lma_lambda;
    c->lma.alpha = params->lma_alpha;
    c->lma.mag_weight = params->mag_weight;
    c->mount_identity[0] = is_identity3(params->mount_gyr);
    c->mount_identity[1] = is_identity3(params->mount_acc);
    c->mount_identity[2] = is_identity3(params->mount_mag);
    c->lowpass_tau[COAHRS_LOWPASS_REST_FILTER] = params->rest_filter_tau;
    c->lowpass_tau[COAHRS_LOWPASS_BIAS_REST] = params->bias_rest_tau;
    c->lowpass_tau[COAHRS_LOWPASS_MAG_REF] = params->mag_ref_tau;
    for (i = 0; i < 3; ++i) {
        /* no dt yet: the first call computes the gains */
        c->lowpass_dt[i] = COAHRS_R(-1.0);
        c->lowpass_gain[i] = COAHRS_R(0.0);
        c->gain_dt[i] = COAHRS_R(-1.0);
        c->k_sat_dt[i] = COAHRS_R(0.0);
        c->k_lin_dt[i] = COAHRS_R(0.0);
        c->inv_rho_dt[i] = COAHRS_R(0.0);
    }
    return COAHRS_OK;
}

int coahrs_observer_set_params(CoahrsObserver *obs, const CoahrsParams *params) {
    const int status = apply_params(obs, params);
    /* The accelerometer filter's coefficients in the state were computed for the old τ. */
    if (status == COAHRS_OK) {
        coahrs_acc_filter_retune(&obs->state.acc_filter, obs->params.acc_filter_tau);
    }
    return status;
}

int coahrs_observer_init(CoahrsObserver *obs, const CoahrsParams *params) {
    int status = apply_params(obs, params);
    if (status != COAHRS_OK) {
        return status;
    }
    return coahrs_observer_reset(obs, NULL);
}

int coahrs_observer_reset(CoahrsObserver *obs, const coahrs_real *quat0) {
    CoahrsState *s;
    coahrs_real q[4] = {COAHRS_R(1.0), COAHRS_R(0.0), COAHRS_R(0.0), COAHRS_R(0.0)};
    int i;
    if (obs == NULL) {
        return COAHRS_ERR_NULL;
    }
    if (quat0 != NULL) {
        for (i = 0; i < 4; ++i) {
            q[i] = quat0[i];
        }
        if (!coahrs_quat_normalize(q)) {
            return COAHRS_ERR_ARGUMENT; /* state untouched */
        }
    }
    s = &obs->state;
    for (i = 0; i < 4; ++i) {
        s->quat[i] = q[i];
    }
    s->initialised = quat0 != NULL;
    s->heading_pending = 0; /* an explicit attitude's heading is the caller's; init sets it */
    s->mag_ref_set = !obs->params.mag_inclination_from_data;
    for (i = 0; i < 3; ++i) {
        s->mag_ref[i] = s->mag_ref_set ? obs->coeffs.mag_ref_fixed[i] : COAHRS_R(0.0);
        s->last_error[i] = COAHRS_R(0.0);
    }
    s->last_flags = 0;
    s->last_tilt_rate = COAHRS_R(0.0);
    s->outage_tilt = COAHRS_R(0.0);
    s->relevel_time = COAHRS_R(0.0);
    for (i = 0; i < 3; ++i) {
        s->relevel_sum[i] = COAHRS_R(0.0);
    }
    s->acc_elapsed = COAHRS_R(0.0);
    s->mag_elapsed = COAHRS_R(0.0);
    s->acc_interval = COAHRS_R(0.0);
    s->mag_interval = COAHRS_R(0.0);
    /* An explicit attitude is a start: in 9D its heading is replaced by the first field used, then
     * by their running mean, as after a start from data (the clock counts the fields used) */
    s->start_time = quat0 != NULL ? COAHRS_R(0.0) : COAHRS_R(1e30);
    coahrs_bias_reset(&s->bias, &obs->params);
    coahrs_acc_filter_reset(&s->acc_filter, q);
    coahrs_rest_reset(&s->rest);
    coahrs_mag_monitor_reset(&s->mag_monitor, obs->params.mag_inclination);
    coahrs_hard_iron_reset(&s->hard_iron);
    return COAHRS_OK;
}

/* One sample, both entry points (inlined into the batch loop). */
static inline uint32_t update_one(CoahrsObserver *obs, const coahrs_real gyr_s[3], const coahrs_real acc_s[3],
                                  const coahrs_real *mag_s, coahrs_real dt) {
    uint32_t gap = 0;
    uint32_t flags;
    if (obs->params.max_dt > COAHRS_R(0.0) && isfinite(dt) && dt > obs->params.max_dt && obs->state.initialised) {
        /* Over a gap the held rate says nothing about the rotation: start again from the vectors
         * (the gyro bias and the learned field stay; they do not depend on the gap). */
        obs->state.initialised = 0;
        gap = COAHRS_FLAG_GAP;
    }
    if (obs->params.variant == COAHRS_VARIANT_EXTENDED) {
        flags = coahrs_update_extended(obs, gyr_s, acc_s, mag_s, dt);
    } else {
        flags = coahrs_update_paper(obs, gyr_s, acc_s, mag_s, dt);
    }
    obs->state.last_flags = flags | gap;
    return flags | gap;
}

uint32_t coahrs_observer_update(CoahrsObserver *obs, const coahrs_real gyr_s[3], const coahrs_real acc_s[3],
                                const coahrs_real *mag_s, coahrs_real dt) {
    return update_one(obs, gyr_s, acc_s, mag_s, dt);
}

int coahrs_observer_update_batch(CoahrsObserver *obs, const coahrs_real *gyr, const coahrs_real *acc,
                                 const coahrs_real *mag, const coahrs_real *dt, coahrs_real dt_fixed,
                                 size_t n, coahrs_real *quat_out, uint32_t *flags_out) {
    return coahrs_observer_update_batch_bias(obs, gyr, acc, mag, dt, dt_fixed, n, quat_out, flags_out, NULL);
}

void coahrs_observer_get_bias(const CoahrsObserver *obs, coahrs_real bias[3]) {
    bias[0] = obs->state.bias.gyr[0];
    bias[1] = obs->state.bias.gyr[1];
    bias[2] = obs->state.bias.gyr[2];
}

int coahrs_observer_update_batch_bias(CoahrsObserver *obs, const coahrs_real *gyr, const coahrs_real *acc,
                                      const coahrs_real *mag, const coahrs_real *dt, coahrs_real dt_fixed,
                                      size_t n, coahrs_real *quat_out, uint32_t *flags_out, coahrs_real *bias_out) {
    size_t k;
    if (obs == NULL || (n > 0 && (gyr == NULL || acc == NULL))) {
        return COAHRS_ERR_NULL;
    }
    for (k = 0; k < n; ++k) {
        const uint32_t f = update_one(obs, gyr + 3 * k, acc + 3 * k, mag != NULL ? mag + 3 * k : NULL,
                                                  dt != NULL ? dt[k] : dt_fixed);
        if (quat_out != NULL) {
            quat_out[4 * k + 0] = obs->state.quat[0];
            quat_out[4 * k + 1] = obs->state.quat[1];
            quat_out[4 * k + 2] = obs->state.quat[2];
            quat_out[4 * k + 3] = obs->state.quat[3];
        }
        if (flags_out != NULL) {
            flags_out[k] = f;
        }
        if (bias_out != NULL) {
            bias_out[3 * k + 0] = obs->state.bias.gyr[0];
            bias_out[3 * k + 1] = obs->state.bias.gyr[1];
            bias_out[3 * k + 2] = obs->state.bias.gyr[2];
        }
    }
    return COAHRS_OK;
}

void coahrs_observer_get_quat(const CoahrsObserver *obs, coahrs_real quat[4]) {
    int i;
    for (i = 0; i < 4; ++i) {
        quat[i] = obs->state.quat[i];
    }
}

CoahrsDiagnostics coahrs_observer_diagnostics(const CoahrsObserver *obs) {
    CoahrsDiagnostics d;
    const coahrs_real *e = obs->state.last_error;
    const coahrs_real n = coahrs_vec_norm(e);
    const coahrs_real w = COAHRS_SQRT(COAHRS_R(1.0) - (n < COAHRS_R(1.0) ? n * n : COAHRS_R(1.0)));
    d.error_angle = COAHRS_R(2.0) * COAHRS_ATAN2(n, w);
    d.error[0] = e[0];
    d.error[1] = e[1];
    d.error[2] = e[2];
    d.flags = obs->state.last_flags;
    return d;
}

void coahrs_observer_get_state(const CoahrsObserver *obs, CoahrsState *state) {
    *state = obs->state;
}

void coahrs_observer_set_state(CoahrsObserver *obs, const CoahrsState *state) {
    obs->state = *state;
}

coahrs_real coahrs_crossover_rad_s(coahrs_real k_sat, coahrs_real k_lin, coahrs_real boundary_layer) {
    return k_sat / boundary_layer + k_lin;
}
