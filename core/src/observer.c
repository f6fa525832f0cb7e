/* The complementary observer, eqs. 7-13, with the LMA output of Section II-C as measurement.
 * The readable twin of this file is python/coahrs/reference.py (ReferenceObserver). */
#include "coahrs/observer.h"

#include <math.h>

#include "coahrs/quaternion.h"

#define COAHRS_PI 3.14159265358979323846

#define COAHRS_IDENTITY3 {1, 0, 0, 0, 1, 0, 0, 0, 1}

/* Extended-variant gains (earth-frame axes: inclination, heading). */
#define COAHRS_EXT_K_SAT_INCL COAHRS_R(0.02395)
#define COAHRS_EXT_K_SAT_HEAD COAHRS_R(0.001458)
#define COAHRS_EXT_K_LIN_INCL COAHRS_R(66.14)
#define COAHRS_EXT_K_LIN_HEAD COAHRS_R(0.02556)
#define COAHRS_EXT_BOUNDARY_LAYER COAHRS_R(3.046e-05)

/* Fields after `variant`, shared by both default instances (paper mode ignores them). */
#define COAHRS_EXTENDED_FIELDS_DEFAULT                                                              \
    COAHRS_R(3.159), /* acc_filter_tau, s */                                           \
    0,                           /* acc_rejection */                                               \
    COAHRS_R(0.2),               /* acc_rejection_norm */                                          \
    COAHRS_R(10.0),              /* acc_rejection_gyr, rad/s */                                    \
    1,                           /* bias_at_rest */                                                \
    COAHRS_R(0.03490658503988659), /* rest_gyr_th, rad/s (2 deg/s) */                                \
    COAHRS_R(0.02475), /* rest_acc_th, fraction of g */                       \
    COAHRS_R(1.5),               /* rest_min_time, s */                                            \
    COAHRS_R(0.5),               /* rest_filter_tau, s */                                          \
    COAHRS_R(6.107), /* bias_rest_tau, s */                                            \
    1,                           /* bias_in_motion */                                              \
    COAHRS_R(5.752), /* bias_gain, 1/s² */                                             \
    COAHRS_R(0.0003),            /* bias_gain_head, 1/s² (chosen by hand: docs/algorithm.md) */   \
    COAHRS_R(0.03490658503988659), /* bias_max, rad/s (2 deg/s) */                                   \
    1,                           /* mag_rejection */                                               \
    COAHRS_R(0.2527), /* mag_norm_tol */                                                \
    COAHRS_R(0.4270820679630124), /* mag_dip_tol, rad (24.47 deg) */                                    \
    COAHRS_R(20.0),              /* mag_ref_tau, s */                                              \
    COAHRS_R(0.01456), /* mag_disturbed_gain */                                          \
    COAHRS_R(1.705), /* mag_recover_time, s */                                         \
    COAHRS_R(20.0),              /* mag_new_field_time, s */                                       \
    0,                           /* mag_hard_iron_tracking */                                      \
    COAHRS_R(60.0),              /* mag_hard_iron_tau, s */                                        \
    COAHRS_R(0.03),              /* mag_hard_iron_min_spread, fraction of F (RMS ‖m‖) */           \
    COAHRS_R(0.05),              /* mag_hard_iron_max_error, fraction of F */                      \
    COAHRS_R(0.05)               /* mag_hard_iron_max_residual, fraction of F² (mean ‖m‖²) */

/* Fields after the extended ones, used by both variants (docs/robustness.md). */
#define COAHRS_BAD_DATA_FIELDS_DEFAULT                                                              \
    COAHRS_R(0.0),               /* gyr_range, rad/s: unknown */                                  \
    COAHRS_R(1.0)                /* max_dt, s */

/* Defaults: chosen by bench/tune_defaults.py (one set for all BROAD trials, with the paper's robot
 * result on the simulator as a constraint); see docs/algorithm.md, "Defaults". */
const CoahrsParams coahrs_params_default = {
    COAHRS_FRAME_NED,
    {COAHRS_R(0.0025), COAHRS_R(0.0025), COAHRS_R(0.0025)}, /* k_sat, 1/s: at most 2·k_sat = 0.29 °/s */
    {COAHRS_R(0.28), COAHRS_R(0.28), COAHRS_R(0.28)},       /* k_lin, 1/s */
    COAHRS_R(0.0005),                                       /* boundary_layer ρ (≈ 0.06° of error) */
    COAHRS_R(1.0),                                          /* lma_lambda λ */
    COAHRS_R(1.0),                                          /* lma_alpha α */
    1,                                                      /* lma_iterations */
    COAHRS_R(0.81),                                         /* mag_weight */
    COAHRS_R(1.0471975511965976),                           /* mag_inclination: the paper's 60° */
    1,                                                      /* mag_inclination_from_data */
    COAHRS_IDENTITY3,
    COAHRS_IDENTITY3,
    COAHRS_IDENTITY3,
    COAHRS_VARIANT_PAPER,
    COAHRS_EXTENDED_FIELDS_DEFAULT,
    COAHRS_BAD_DATA_FIELDS_DEFAULT,
};

/* The extended variant's defaults: chosen by `coahrs tune` (command and data in docs/algorithm.md,
 * "Extended variant: defaults"). */
const CoahrsParams coahrs_params_extended_default = {
    COAHRS_FRAME_NED,
    {COAHRS_EXT_K_SAT_INCL, COAHRS_EXT_K_SAT_INCL, COAHRS_EXT_K_SAT_HEAD}, /* k_sat, 1/s, earth axes */
    {COAHRS_EXT_K_LIN_INCL, COAHRS_EXT_K_LIN_INCL, COAHRS_EXT_K_LIN_HEAD}, /* k_lin, 1/s, earth axes */
    COAHRS_EXT_BOUNDARY_LAYER,
    COAHRS_R(0.01),                                         /* lma_lambda: near Gauss-Newton */
    COAHRS_R(1.0),                                          /* lma_alpha */
    1,                                                      /* lma_iterations */
    COAHRS_R(0.81),                                         /* mag_weight (unused: heading is separate) */
    COAHRS_R(1.0471975511965976),                           /* mag_inclination */
    1,                                                      /* mag_inclination_from_data */
    COAHRS_IDENTITY3,
    COAHRS_IDENTITY3,
    COAHRS_IDENTITY3,
    COAHRS_VARIANT_EXTENDED,
    COAHRS_EXTENDED_FIELDS_DEFAULT,
    COAHRS_BAD_DATA_FIELDS_DEFAULT,
};

static CoahrsParamCheck check_range(const char *name, double value, double lo, double hi) {
    CoahrsParamCheck c;
    /* Written so that NaN fails too. */
    c.status = (value >= lo && value <= hi) ? COAHRS_OK : COAHRS_ERR_PARAM;
    c.name = c.status == COAHRS_OK ? NULL : name;
    c.min = lo;
    c.max = hi;
    c.value = value;
    return c;
}

/* Largest |MᵀM − I| entry plus |det M − 1|: zero for a proper rotation. */
static double rotation_defect(const coahrs_real mr[9]) {
    double m[9];
    double worst = 0.0;
    double det;
    int i;
    int j;
    int k;
    for (i = 0; i < 9; ++i) {
        m[i] = (double)mr[i];
    }
    for (i = 0; i < 3; ++i) {
        for (j = 0; j < 3; ++j) {
            double s = 0.0;
            for (k = 0; k < 3; ++k) {
                s += m[3 * k + i] * m[3 * k + j];
            }
            s -= (i == j) ? 1.0 : 0.0;
            if (!(fabs(s) <= worst)) {
                worst = fabs(s);
            }
        }
    }
    det = m[0] * (m[4] * m[8] - m[5] * m[7]) - m[1] * (m[3] * m[8] - m[5] * m[6]) +
          m[2] * (m[3] * m[7] - m[4] * m[6]);
    if (!(fabs(det - 1.0) <= worst)) {
        worst = fabs(det - 1.0);
    }
    return worst;
}

CoahrsParamCheck coahrs_params_check(const CoahrsParams *p) {
    static const char *const k_sat_names[3] = {"k_sat[0]", "k_sat[1]", "k_sat[2]"};
    static const char *const k_lin_names[3] = {"k_lin[0]", "k_lin[1]", "k_lin[2]"};
    CoahrsParamCheck c;
    int i;
    if (p == NULL) {
        c = check_range("params", 0.0, 1.0, 1.0);
        c.status = COAHRS_ERR_NULL;
        return c;
    }
#define COAHRS_CHECK(name, value, lo, hi)                           \
    do {                                                            \
        c = check_range((name), (double)(value), (lo), (hi));       \
        if (c.status != COAHRS_OK) {                                \
            return c;                                               \
        }                                                           \
    } while (0)
    COAHRS_CHECK("frame", (int)p->frame, 0.0, 1.0);
    for (i = 0; i < 3; ++i) {
        COAHRS_CHECK(k_sat_names[i], p->k_sat[i], 0.0, 1000.0);
        COAHRS_CHECK(k_lin_names[i], p->k_lin[i], 0.0, 1000.0);
    }
    COAHRS_CHECK("boundary_layer", p->boundary_layer, 1e-6, 1.0);
    COAHRS_CHECK("lma_lambda", p->lma_lambda, 1e-9, 1e6);
    COAHRS_CHECK("lma_alpha", p->lma_alpha, 1e-6, 1.0);
    COAHRS_CHECK("lma_iterations", p->lma_iterations, 1.0, 100.0);
    COAHRS_CHECK("mag_weight", p->mag_weight, 0.0, 100.0);
    /* A hair beyond ±π/2 so that the float value nearest to π/2 is accepted. */
    COAHRS_CHECK("mag_inclination", p->mag_inclination, -COAHRS_PI / 2.0 - 1e-6, COAHRS_PI / 2.0 + 1e-6);
    COAHRS_CHECK("mag_inclination_from_data", p->mag_inclination_from_data, 0.0, 1.0);
    COAHRS_CHECK("mount_gyr", rotation_defect(p->mount_gyr), 0.0, 1e-6);
    COAHRS_CHECK("mount_acc", rotation_defect(p->mount_acc), 0.0, 1e-6);
    COAHRS_CHECK("mount_mag", rotation_defect(p->mount_mag), 0.0, 1e-6);
    COAHRS_CHECK("variant", (int)p->variant, 0.0, 1.0);
    COAHRS_CHECK("acc_filter_tau", p->acc_filter_tau, 0.0, 1e4);
    COAHRS_CHECK("acc_rejection", p->acc_rejection, 0.0, 1.0);
    COAHRS_CHECK("acc_rejection_norm", p->acc_rejection_norm, 1e-6, 100.0);
    COAHRS_CHECK("acc_rejection_gyr", p->acc_rejection_gyr, 1e-6, 1e4);
    COAHRS_CHECK("bias_at_rest", p->bias_at_rest, 0.0, 1.0);
    COAHRS_CHECK("rest_gyr_th", p->rest_gyr_th, 0.0, 100.0);
    COAHRS_CHECK("rest_acc_th", p->rest_acc_th, 0.0, 100.0);
    COAHRS_CHECK("rest_min_time", p->rest_min_time, 0.0, 1e4);
    COAHRS_CHECK("rest_filter_tau", p->rest_filter_tau, 1e-6, 1e4);
    COAHRS_CHECK("bias_rest_tau", p->bias_rest_tau, 1e-6, 1e5);
    COAHRS_CHECK("bias_in_motion", p->bias_in_motion, 0.0, 1.0);
    COAHRS_CHECK("bias_gain", p->bias_gain, 0.0, 1e3);
    COAHRS_CHECK("bias_gain_head", p->bias_gain_head, 0.0, 1e3);
    COAHRS_CHECK("bias_max", p->bias_max, 1e-9, 100.0);
    COAHRS_CHECK("mag_rejection", p->mag_rejection, 0.0, 1.0);
    COAHRS_CHECK("mag_norm_tol", p->mag_norm_tol, 1e-6, 100.0);
    COAHRS_CHECK("mag_dip_tol", p->mag_dip_tol, 1e-6, COAHRS_PI);
    COAHRS_CHECK("mag_ref_tau", p->mag_ref_tau, 1e-6, 1e6);
    COAHRS_CHECK("mag_disturbed_gain", p->mag_disturbed_gain, 0.0, 1.0);
    COAHRS_CHECK("mag_recover_time", p->mag_recover_time, 0.0, 1e6);
    COAHRS_CHECK("mag_new_field_time", p->mag_new_field_time, 0.0, 1e6);
    COAHRS_CHECK("mag_hard_iron_tracking", p->mag_hard_iron_tracking, 0.0, 1.0);
    COAHRS_CHECK("mag_hard_iron_tau", p->mag_hard_iron_tau, 1e-6, 1e7);
    COAHRS_CHECK("mag_hard_iron_min_spread", p->mag_hard_iron_min_spread, 0.0, 1.0);
    COAHRS_CHECK("mag_hard_iron_max_error", p->mag_hard_iron_max_error, 1e-9, 1.0);
    COAHRS_CHECK("mag_hard_iron_max_residual", p->mag_hard_iron_max_residual, 1e-9, 100.0);
    COAHRS_CHECK("gyr_range", p->gyr_range, 0.0, 1e6);
    COAHRS_CHECK("max_dt", p->max_dt, 0.0, 1e9);
#undef COAHRS_CHECK
    return c;
}

static int is_identity3(const coahrs_real m[9]) {
    int i;
    for (i = 0; i < 9; ++i) {
        if (m[i] != ((i % 4 == 0) ? COAHRS_R(1.0) : COAHRS_R(0.0))) {
            return 0;
        }
    }
    return 1;
}

/* Eq. 16 and the specific-force "up" vector, for the chosen earth frame. */
static void reference_vectors(CoahrsFrame frame, coahrs_real inclination, coahrs_real acc_ref[3],
                              coahrs_real mag_ref[3]) {
    const coahrs_real c = COAHRS_COS(inclination);
    const coahrs_real s = COAHRS_SIN(inclination);
    if (frame == COAHRS_FRAME_ENU) {
        acc_ref[0] = COAHRS_R(0.0);
        acc_ref[1] = COAHRS_R(0.0);
        acc_ref[2] = COAHRS_R(1.0);
        mag_ref[0] = COAHRS_R(0.0);
        mag_ref[1] = c;
        mag_ref[2] = -s;
    } else {
        acc_ref[0] = COAHRS_R(0.0);
        acc_ref[1] = COAHRS_R(0.0);
        acc_ref[2] = COAHRS_R(-1.0);
        mag_ref[0] = c;
        mag_ref[1] = COAHRS_R(0.0);
        mag_ref[2] = s;
    }
}

static void butterworth_coeffs(coahrs_real tau, coahrs_real dt, coahrs_real coef[5]);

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
    reference_vectors(params->frame, params->mag_inclination, c->acc_ref, c->mag_ref_fixed);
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
    if (status == COAHRS_OK && obs->state.acc_filter_dt > COAHRS_R(0.0)) {
        butterworth_coeffs(obs->params.acc_filter_tau, obs->state.acc_filter_dt, obs->state.acc_filter_coef);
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
    for (i = 0; i < 3; ++i) {
        s->gyr_bias[i] = COAHRS_R(0.0);
        s->rest_gyr_lp[i] = COAHRS_R(0.0);
        s->rest_acc_lp[i] = COAHRS_R(0.0);
    }
    for (i = 0; i < 4; ++i) {
        s->quat_gyr[i] = q[i];
    }
    for (i = 0; i < 9; ++i) {
        s->acc_lp[i] = COAHRS_R(0.0);
    }
    s->rest_time = COAHRS_R(0.0);
    s->acc_norm_ref = COAHRS_R(0.0);
    s->mag_norm_ref = COAHRS_R(0.0);
    s->mag_dip_ref = obs->params.mag_inclination;
    s->mag_cand_norm = COAHRS_R(0.0);
    s->mag_cand_dip = COAHRS_R(0.0);
    s->mag_cand_time = COAHRS_R(0.0);
    s->mag_ok_time = COAHRS_R(1e30); /* no disturbance seen yet */
    s->acc_filter_dt = COAHRS_R(0.0);
    for (i = 0; i < 5; ++i) {
        s->acc_filter_coef[i] = COAHRS_R(0.0);
    }
    s->rest_dev[0] = COAHRS_R(0.0);
    s->rest_dev[1] = COAHRS_R(0.0);
    for (i = 0; i < 3; ++i) {
        s->mag_hard_iron[i] = COAHRS_R(0.0);
    }
    s->mag_hi_scale = COAHRS_R(0.0);
    s->mag_hi_radius = COAHRS_R(0.0);
    s->acc_elapsed = COAHRS_R(0.0);
    s->mag_elapsed = COAHRS_R(0.0);
    for (i = 0; i < 15; ++i) {
        s->mag_hi_sums[i] = COAHRS_R(0.0);
    }
    return COAHRS_OK;
}

static int all_finite3(const coahrs_real v[3]) {
    return isfinite(v[0]) && isfinite(v[1]) && isfinite(v[2]);
}

/* Both variants' per-sample helpers are inlined into them (GCC would not inline a function with
 * two callers this large by itself: the call and its pointer arguments cost more than its body),
 * except where the build optimises for size (-Os: a firmware keeps one copy). */
#if (defined(__GNUC__) || defined(__clang__)) && !defined(__OPTIMIZE_SIZE__)
#define COAHRS_FORCE_INLINE static inline __attribute__((always_inline))
#else
#define COAHRS_FORCE_INLINE static inline
#endif

static coahrs_real clamp(coahrs_real x, coahrs_real lo, coahrs_real hi) {
    return x < lo ? lo : (x > hi ? hi : x);
}

/* The time since a sensor's previous sample, elapsed + dt, held finite: only a recording with no
 * gap limit (max_dt 0) and huge steps gets there, and an infinite interval would make k·dt of a
 * zero gain (0·Inf) and the rest of that sensor's coefficients NaN. */
static coahrs_real sensor_interval(coahrs_real elapsed, coahrs_real dt) {
    const coahrs_real t = elapsed + dt;
    return t <= COAHRS_REAL_MAX ? t : COAHRS_REAL_MAX;
}

/* Eq. 13 with the inequality signs restored: element-wise clip to [−1, 1]. */
static coahrs_real saturation(coahrs_real x) {
    return clamp(x, COAHRS_R(-1.0), COAHRS_R(1.0));
}

/* Apply a mounting rotation unless it is the identity (bitwise the same result as skipping it). */
static void mount(const coahrs_real m[9], int identity, const coahrs_real v[3], coahrs_real r[3]) {
    if (identity) {
        r[0] = v[0];
        r[1] = v[1];
        r[2] = v[2];
    } else {
        coahrs_mat3_mul_vec(m, v, r);
    }
}

/* Eq. 1 integrated over one sample with the rate held constant: dq = exp(½ ω dt), to be applied
 * as q ⊗ dq. Returns 0 (dq unusable) for a non-finite rate, or a finite but astronomically large
 * ω·dt that overflows the rotation angle. */
COAHRS_FORCE_INLINE int rotation_increment(const coahrs_real omega[3], coahrs_real dt, coahrs_real dq[4]) {
    coahrs_real rv[3];
    rv[0] = omega[0] * dt;
    rv[1] = omega[1] * dt;
    rv[2] = omega[2] * dt;
    /* One test for both: a NaN or infinite rate, or an angle that overflows, makes |ω dt|² non-finite;
     * for any finite angle exp(½ ω dt) is finite (sin and cos of a finite argument are). */
    if (!isfinite(coahrs_vec_dot(rv, rv))) {
        return 0;
    }
    coahrs_quat_from_rotvec(rv, dq);
    return 1;
}

/* The LMA iterations' corrections composed into one error quaternion: q_e ← q_e ⊗ [1, x] (body
 * axes, the corrections are right factors of q) or [1, x] ⊗ q_e (earth axes, left factors),
 * normalised; the first iteration's is [1, x] itself. */
static void compose_correction(coahrs_real q_e[4], const coahrs_real x[3], int first, int left) {
    const coahrs_real c[4] = {COAHRS_R(1.0), x[0], x[1], x[2]};
    int i;
    if (first) {
        for (i = 0; i < 4; ++i) {
            q_e[i] = c[i];
        }
    } else if (left) {
        coahrs_quat_mul(c, q_e, q_e);
    } else {
        coahrs_quat_mul(q_e, c, q_e);
    }
    (void)coahrs_quat_normalize(q_e);
}

/* R(q)ᵀ ẑ, the earth's vertical axis in body axes: R(q)'s third row. acc_ref is ±ẑ in both frames,
 * so this is the gravity reference in body axes at a third of a rotation's cost. */
static void earth_z_in_body(const coahrs_real q[4], coahrs_real r[3]) {
    r[0] = COAHRS_R(2.0) * (q[1] * q[3] - q[0] * q[2]);
    r[1] = COAHRS_R(2.0) * (q[2] * q[3] + q[0] * q[1]);
    r[2] = q[0] * q[0] - q[1] * q[1] - q[2] * q[2] + q[3] * q[3];
}

/* k·dt of the switching and linear corrections of axis i for a correction interval dt, capped at 1
 * (the whole error in one sample): the cap matters for the first sample after a long outage of a
 * sensor, or, with the extended variant's large inclination gain, at a low rate. Remembered for the
 * last dt of each axis. */
static void correction_gains(CoahrsCoeffs *c, const CoahrsParams *p, int i, coahrs_real dt, coahrs_real *k_sat,
                             coahrs_real *k_lin) {
    if (dt != c->gain_dt[i]) {
        c->gain_dt[i] = dt;
        c->k_sat_dt[i] = clamp(p->k_sat[i] * dt, COAHRS_R(0.0), COAHRS_R(1.0));
        c->k_lin_dt[i] = clamp(p->k_lin[i] * dt, COAHRS_R(0.0), COAHRS_R(1.0));
        /* The extended variant's boundary layer is at least one sample's switching step. */
        c->inv_rho_dt[i] = COAHRS_R(1.0) / (c->k_sat_dt[i] > p->boundary_layer ? c->k_sat_dt[i] : p->boundary_layer);
    }
    *k_sat = c->k_sat_dt[i];
    *k_lin = c->k_lin_dt[i];
}

/* The unit field direction h_b and the field's norm; 0 (and norm 0) when there is none, or when it
 * is parallel to the specific force f_b (given when known): then it says nothing about heading. */
COAHRS_FORCE_INLINE int mag_direction(const coahrs_real mag[3], const coahrs_real *f_b, coahrs_real h_b[3], coahrs_real *norm) {
    *norm = COAHRS_R(0.0);
    if (!coahrs_vec_normalize_n(mag, h_b, norm)) {
        return 0;
    }
    if (f_b != NULL) {
        coahrs_real x[3];
        coahrs_vec_cross(f_b, h_b, x);
        if (coahrs_vec_dot(x, x) < COAHRS_PARALLEL_TOL * COAHRS_PARALLEL_TOL) {
            *norm = COAHRS_R(0.0);
            return 0;
        }
    }
    return 1;
}

/* Both variants start alike: the mounted sensor vectors, the unit directions of acc and mag, their
 * norms, and which of them are usable (a magnetometer parallel to the accelerometer gives no
 * heading). Returns the NO_ACC / NO_MAG flags; mag and h_b are written only when mag_s is given,
 * a norm only when its sensor is usable (0 otherwise). */
COAHRS_FORCE_INLINE uint32_t read_sensors(const CoahrsObserver *obs, const coahrs_real gyr_s[3], const coahrs_real acc_s[3],
                                          const coahrs_real *mag_s, coahrs_real gyr[3], coahrs_real acc[3],
                                          coahrs_real mag[3], coahrs_real f_b[3], coahrs_real h_b[3], int *have_acc,
                                          int *have_mag, coahrs_real *acc_norm, coahrs_real *mag_norm) {
    const CoahrsParams *p = &obs->params;
    const CoahrsCoeffs *c = &obs->coeffs;
    uint32_t flags = 0;
    if (p->gyr_range > COAHRS_R(0.0) &&
        (COAHRS_FABS(gyr_s[0]) >= p->gyr_range || COAHRS_FABS(gyr_s[1]) >= p->gyr_range ||
         COAHRS_FABS(gyr_s[2]) >= p->gyr_range)) {
        flags |= COAHRS_FLAG_GYR_SATURATED;
    }
    mount(p->mount_gyr, c->mount_identity[0], gyr_s, gyr);
    mount(p->mount_acc, c->mount_identity[1], acc_s, acc);
    *acc_norm = COAHRS_R(0.0);
    *mag_norm = COAHRS_R(0.0);
    *have_acc = coahrs_vec_normalize_n(acc, f_b, acc_norm);
    *have_mag = 0;
    if (mag_s != NULL) {
        mount(p->mount_mag, c->mount_identity[2], mag_s, mag);
        *have_mag = mag_direction(mag, *have_acc ? f_b : NULL, h_b, mag_norm);
    }
    if (!*have_mag) {
        flags |= COAHRS_FLAG_NO_MAG;
    }
    if (!*have_acc) {
        flags |= COAHRS_FLAG_NO_ACC;
    }
    return flags;
}

/* Earth-frame heading error (half-angle sine about the vertical) that turns the horizontal part
 * of the field m_e (earth axes) onto the reference's north; 0 when the field is vertical. */
static coahrs_real heading_error(const CoahrsObserver *obs, const coahrs_real m_e[3]) {
    coahrs_real hx;
    coahrs_real hy;
    coahrs_real r;
    /* North is +x in NED, +y in ENU; the vertical axis is z in both (down in NED, up in ENU). */
    if (obs->params.frame == COAHRS_FRAME_ENU) {
        hx = m_e[1];  /* along north */
        hy = -m_e[0]; /* along west: ENU's +z rotation takes north towards west */
    } else {
        hx = m_e[0];  /* along north */
        hy = m_e[1];  /* along east: NED's +z rotation takes north towards east */
    }
    /* Relative test: the magnetometer may be in any unit (tesla in a float build included). */
    if (hx * hx + hy * hy <= COAHRS_EPS * coahrs_vec_dot(m_e, m_e)) {
        return COAHRS_R(0.0);
    }
    /* Rotating the field's horizontal direction onto north needs −ψ about +z, ψ = atan2(hy, hx) its
     * heading: the result is −sin(ψ/2), here by the half-angle formulas (no library call), each
     * where it does not cancel: hy / √(2r(r + hx)) for hx ≥ 0, sign(hy) √((r − hx)/(2r)) else. */
    r = COAHRS_SQRT(hx * hx + hy * hy);
    if (hx >= COAHRS_R(0.0)) {
        return -hy / COAHRS_SQRT(COAHRS_R(2.0) * r * (r + hx));
    }
    return -COAHRS_COPYSIGN(COAHRS_SQRT((r - hx) / (COAHRS_R(2.0) * r)), hy);
}

/* Sets the heading from the field: q ← r ⊗ q with r the whole rotation about the earth vertical
 * that turns the horizontal part of the field through q, R(q) mag, onto north (mag in body axes,
 * any norm). Leaves the tilt as it is. For an attitude whose heading is not known (see
 * CoahrsState.heading_pending). */
static void set_heading(const CoahrsObserver *obs, const coahrs_real mag[3], coahrs_real q[4]) {
    coahrs_real m_e[3];
    coahrs_real e;
    coahrs_quat_rotate(q, mag, m_e);
    e = heading_error(obs, m_e);
    {
        /* [cos(ψ/2), 0, 0, −sin(ψ/2)]: ψ ∈ (−π, π], so the cosine is the non-negative root. */
        const coahrs_real r[4] = {COAHRS_SQRT(COAHRS_R(1.0) - e * e), COAHRS_R(0.0), COAHRS_R(0.0), e};
        coahrs_quat_mul(r, q, q);
        (void)coahrs_quat_normalize(q);
    }
}

static uint32_t update_paper(CoahrsObserver *obs, const coahrs_real gyr_s[3], const coahrs_real acc_s[3],
                             const coahrs_real *mag_s, coahrs_real dt) {
    const CoahrsParams *p = &obs->params;
    CoahrsCoeffs *cm = &obs->coeffs; /* its gains k·dt are remembered per dt (correction_gains) */
    const CoahrsCoeffs *c = cm;
    CoahrsState *s = &obs->state;
    uint32_t flags;
    coahrs_real gyr[3];
    coahrs_real acc[3];
    coahrs_real mag[3];
    coahrs_real f_b[3];
    coahrs_real h_b[3];
    coahrs_real q[4];
    coahrs_real dt_acc;
    coahrs_real dt_mag;
    coahrs_real acc_norm;
    coahrs_real mag_norm;
    int have_acc;
    int have_mag;
    int i;

    flags = read_sensors(obs, gyr_s, acc_s, mag_s, gyr, acc, mag, f_b, h_b, &have_acc, &have_mag, &acc_norm,
                         &mag_norm);
    if (have_acc && have_mag && !s->mag_ref_set) {
        /* Learn θ: the field's angle below the horizontal plane, sin θ = −f̂·ĥ (frame independent). */
        coahrs_real sn = -coahrs_vec_dot(f_b, h_b);
        coahrs_real unused[3];
        if (sn > COAHRS_R(1.0)) {
            sn = COAHRS_R(1.0);
        } else if (sn < COAHRS_R(-1.0)) {
            sn = COAHRS_R(-1.0);
        }
        reference_vectors(p->frame, COAHRS_ASIN(sn), unused, s->mag_ref);
        s->mag_ref_set = 1;
    }
    if (have_mag && !s->mag_ref_set) {
        have_mag = 0;
        flags |= COAHRS_FLAG_NO_MAG;
    }

    if (!s->initialised) {
        if (!have_acc) {
            flags |= COAHRS_FLAG_UNINITIALISED;
        } else {
            (void)coahrs_attitude_from_vectors(f_b, have_mag ? h_b : NULL, c->acc_ref, s->mag_ref, s->quat);
            s->initialised = 1;
            s->heading_pending = !have_mag; /* gravity alone: the heading is arbitrary */
            flags |= COAHRS_FLAG_INITIALISED;
        }
        s->last_flags = flags;
        return flags;
    }

    if (!(isfinite(dt) && dt > COAHRS_R(0.0))) {
        /* Without a time step neither the integration nor the per-sample gains k·dt exist. */
        flags |= COAHRS_FLAG_BAD_DT;
        s->last_flags = flags;
        return flags;
    }
    /* A correction stands for the whole time since the previous accelerometer sample (one with a
     * slower accelerometer, or after missing samples), so its gains use that interval. */
    dt_acc = sensor_interval(s->acc_elapsed, dt);
    s->acc_elapsed = have_acc ? COAHRS_R(0.0) : dt_acc;
    dt_mag = sensor_interval(s->mag_elapsed, dt);
    s->mag_elapsed = have_mag ? COAHRS_R(0.0) : dt_mag;
    for (i = 0; i < 4; ++i) {
        q[i] = s->quat[i];
    }
    {
        coahrs_real dq[4];
        if (rotation_increment(gyr, dt, dq)) {
            coahrs_quat_mul(q, dq, q);
        } else {
            flags |= COAHRS_FLAG_BAD_GYR;
        }
    }

    if (have_acc) {
        coahrs_real q_e[4] = {COAHRS_R(1.0), COAHRS_R(0.0), COAHRS_R(0.0), COAHRS_R(0.0)};
        coahrs_real q_m[4];
        coahrs_real qc[4];
        coahrs_real d1[4];
        coahrs_real d2[4];
        CoahrsLmaGain gain;
        int it;
        /* The LMA (Section II-C) in body axes (coahrs_lma_error): its gain depends on f_b and h_b
         * only, and each iteration's correction is a right factor of q, so their product is eq. 12's
         * q_e = q̄ ⊗ q_m itself, and q_m need not be formed. */
        coahrs_lma_gain(f_b, have_mag ? h_b : NULL, &c->lma, &gain);
        for (it = 0; it < p->lma_iterations; ++it) {
            coahrs_real f_ref[3];
            coahrs_real h_ref[3] = {COAHRS_R(0.0), COAHRS_R(0.0), COAHRS_R(0.0)};
            coahrs_real x[3];
            const coahrs_real *q_it = it == 0 ? q : q_m;
            earth_z_in_body(q_it, f_ref);
            f_ref[0] *= c->acc_ref[2];
            f_ref[1] *= c->acc_ref[2];
            f_ref[2] *= c->acc_ref[2];
            if (have_mag) {
                coahrs_quat_conj(q_it, qc);
                coahrs_quat_rotate(qc, s->mag_ref, h_ref);
            }
            /* Finite: unit vectors, a finite gain (λ has a floor); the final normalisation would
             * still keep a non-finite q out of the state. */
            coahrs_lma_error(&gain, f_b, have_mag ? h_b : NULL, f_ref, h_ref, x);
            compose_correction(q_e, x, it == 0, 0);
            if (it + 1 < p->lma_iterations) {
                coahrs_quat_mul(q, q_e, q_m);
            }
        }
        /* Eq. 12: q_e lives in body axes; q and −q are one attitude, take the shorter. */
        if (q_e[0] < COAHRS_R(0.0)) {
            for (i = 0; i < 4; ++i) {
                q_e[i] = -q_e[i];
            }
        }
        for (i = 0; i < 3; ++i) {
            s->last_error[i] = q_e[i + 1];
        }
        /* Eqs. 9-11: χ1 = [1, k_sat dt sat(q_e/ρ)], χ2 = [1, k_lin dt q_e]. Their forced
         * normalisation is left to the end: a scale factor commutes with the products. */
        {
            coahrs_real sv[3]; /* sat(q_e/ρ), eq. 13 */
            coahrs_real lv[3]; /* q_e */
            for (i = 0; i < 3; ++i) {
                lv[i] = q_e[i + 1];
                sv[i] = saturation(lv[i] * c->inv_boundary_layer);
                if (COAHRS_FABS(lv[i]) > p->boundary_layer) {
                    flags |= COAHRS_FLAG_SATURATED;
                }
            }
            if (have_mag && dt_mag > dt_acc) {
                /* A magnetometer slower than the accelerometer: only its samples see the heading,
                 * the part of the corrections about f_b (gravity cannot). That part stands for the
                 * whole time since the previous field sample, as the rest stands for dt_acc: it is
                 * scaled by dt_mag/dt_acc (capped so that the linear correction steps at most the
                 * whole error, like k·dt). */
                const coahrs_real k_max = coahrs_max_abs_(p->k_lin, 3); /* gains are ≥ 0 */
                coahrs_real r = dt_mag / dt_acc;
                if (k_max * dt_acc * r > COAHRS_R(1.0)) {
                    r = k_max * dt_acc < COAHRS_R(1.0) ? COAHRS_R(1.0) / (k_max * dt_acc) : COAHRS_R(1.0);
                }
                {
                    const coahrs_real hs = (r - COAHRS_R(1.0)) * coahrs_vec_dot(sv, f_b);
                    const coahrs_real hl = (r - COAHRS_R(1.0)) * coahrs_vec_dot(lv, f_b);
                    for (i = 0; i < 3; ++i) {
                        sv[i] += hs * f_b[i];
                        lv[i] += hl * f_b[i];
                    }
                }
            }
            d1[0] = COAHRS_R(1.0);
            d2[0] = COAHRS_R(1.0);
            for (i = 0; i < 3; ++i) {
                coahrs_real k_sat;
                coahrs_real k_lin;
                correction_gains(cm, p, i, dt_acc, &k_sat, &k_lin);
                d1[i + 1] = k_sat * sv[i];
                d2[i + 1] = k_lin * lv[i];
            }
        }
        /* Eq. 7, applied on the right where q_e lives: q ← q ⊗ δ_K1 ⊗ δ_K2. */
        coahrs_quat_mul(d1, d2, d1);
        coahrs_quat_mul(q, d1, q);
    }
    if (s->heading_pending && have_mag && have_acc && coahrs_quat_normalize(q)) {
        /* The first magnetometer sample after a start from gravity alone: the correction would
         * take the arbitrary heading to the field's at the heading gain's pace; set it instead. */
        set_heading(obs, h_b, q);
        s->heading_pending = 0;
        flags |= COAHRS_FLAG_HEADING_SET;
    }
    if (coahrs_quat_normalize(q)) {
        for (i = 0; i < 4; ++i) {
            s->quat[i] = q[i];
        }
    }
    s->last_flags = flags;
    return flags;
}


/* ============================================================================================
 * Extended variant (docs/algorithm.md, "Extended variant"). The CO structure is kept: gyro
 * prediction, an LMA measurement and the switching + linear corrections of eqs. 9-11 and 13. What
 * changes: the rate is bias-corrected; the LMA sees the accelerometer low-passed in an almost
 * inertial frame; the error is taken in the earth frame so that the magnetometer's part (a yaw
 * angle from the horizontal field) corrects heading only; disturbed samples are left out.
 * ============================================================================================ */

/* 1 − exp(−dt/τ): the discrete gain of a first-order low-pass filter, exact for any dt. */
static coahrs_real lowpass_gain(coahrs_real dt, coahrs_real tau) {
    return COAHRS_R(1.0) - COAHRS_EXP(-dt / tau);
}

/* The same for the time constant `which` (COAHRS_LOWPASS_*), remembered for the last dt it was
 * asked for: at a steady rate the exponential is computed once, not on every sample. */
static coahrs_real lowpass_gain_memo(CoahrsCoeffs *c, int which, coahrs_real dt) {
    if (dt != c->lowpass_dt[which]) {
        c->lowpass_dt[which] = dt;
        c->lowpass_gain[which] = lowpass_gain(dt, c->lowpass_tau[which]);
    }
    return c->lowpass_gain[which];
}

static void rotate_inverse(const coahrs_real q[4], const coahrs_real v[3], coahrs_real r[3]) {
    coahrs_real qc[4];
    coahrs_quat_conj(q, qc);
    coahrs_quat_rotate(qc, v, r);
}

/* Dip angle of the field m_e (earth axes, norm `norm`): positive below the horizon. */
static coahrs_real dip_angle(const CoahrsCoeffs *c, const coahrs_real m_e[3], coahrs_real norm) {
    /* acc_ref is "up" in either frame, so −up·m̂ is the sine of the dip. */
    return COAHRS_ASIN(clamp(-coahrs_vec_dot(c->acc_ref, m_e) / norm, COAHRS_R(-1.0), COAHRS_R(1.0)));
}

/* Second-order Butterworth low-pass (bilinear transform, transposed direct form II) with corner
 * frequency f_c = √2/(2πτ), so that the non-oscillating part of its step response has time
 * constant τ. coef = [b0, b1, b2, a1, a2] for a step of dt; z holds two states per axis.
 * The prewarped argument π f_c dt is computed as (√2/2)·dt/τ, since f_c alone overflows for a
 * subnormal τ (then Inf·dt, tan(Inf) = NaN). A step of 2τ or more is beyond the filter's useful
 * range (update_extended bypasses the filter there): its coefficients are those of 2τ, finite
 * whatever dt is (tan of a huge argument, squared, overflowed: Inf/Inf = NaN in the state). */
static void butterworth_coeffs(coahrs_real tau, coahrs_real dt, coahrs_real coef[5]) {
    const coahrs_real sqrt2 = COAHRS_R(1.4142135623730951);
    const coahrs_real steps = dt < COAHRS_R(2.0) * tau ? dt / tau : COAHRS_R(2.0); /* dt/τ, at most 2 */
    const coahrs_real cc = COAHRS_TAN(COAHRS_R(0.5) * sqrt2 * steps);
    const coahrs_real d = cc * cc + sqrt2 * cc + COAHRS_R(1.0);
    coef[0] = cc * cc / d;
    coef[1] = COAHRS_R(2.0) * coef[0];
    coef[2] = coef[0];
    coef[3] = COAHRS_R(2.0) * (cc * cc - COAHRS_R(1.0)) / d;
    coef[4] = (COAHRS_R(1.0) - sqrt2 * cc + cc * cc) / d;
}

/* The transposed direct form II, y = b0 x + z1, z1 ← b1 x − a1 y + z2, z2 ← b2 x − a2 y, written
 * about the previous output m: with e1 = z1 − (1 − b0) m and e2 = z2 − (b2 − a2) m (zero when
 * steady, since b0 + b1 + b2 = 1 + a1 + a2), y = m + b0 (x − m) + e1, e1 ← b1 (x − y) + e2 +
 * (b2 − a2)(m − y), e2 ← b2 (x − y), m ← y. The same filter; but where the direct form sums terms
 * of the size of g that cancel to the size of g (a1 ≈ −2, a2 ≈ 1 for τ ≫ dt) and so loses, in
 * float, ε·g per sample to an integrator with a gain near 1/(1 − p)², this form only carries the
 * deviations, and its DC gain is exactly 1. z = [e1 (3 axes), e2 (3), m (3)]. */
static void acc_filter_step(const coahrs_real coef[5], const coahrs_real x[3], coahrs_real z[9], coahrs_real y[3]) {
    int i;
    for (i = 0; i < 3; ++i) {
        const coahrs_real m = z[6 + i];
        y[i] = m + coef[0] * (x[i] - m) + z[i];
        z[i] = coef[1] * (x[i] - y[i]) + z[3 + i] + (coef[2] - coef[4]) * (m - y[i]);
        z[3 + i] = coef[2] * (x[i] - y[i]);
        z[6 + i] = y[i];
    }
}

/* The filter's states for a steady input x (output x from the first sample on). */
static void acc_filter_init(const coahrs_real x[3], coahrs_real z[9]) {
    int i;
    for (i = 0; i < 3; ++i) {
        z[i] = COAHRS_R(0.0);
        z[3 + i] = COAHRS_R(0.0);
        z[6 + i] = x[i];
    }
}

/* The level the filter holds: its output if the input stayed at it, m + e1/(1 − b0) (the direct
 * form's z1/(1 − b0)). */
static coahrs_real acc_filter_level(const coahrs_real coef[5], const coahrs_real z[9], int i) {
    return z[6 + i] + z[i] / (COAHRS_R(1.0) - coef[0]);
}

/* Online hard-iron tracking (docs/algorithm.md, "Online hard-iron tracking"). An offset b fixed to
 * the sensor puts the field samples on a sphere ‖m − b‖ = r, i.e. ‖m‖² = 2 m·b + c with
 * c = r² − ‖b‖²: linear least squares in (b, c), here exponentially weighted. It is solved in its
 * centred form, b = ½ Cov(m)⁻¹ Cov(m, ‖m‖²), with m in units of the first field's norm, so that
 * every sum stays near 1 and the float build keeps its digits. The fit is adopted only when the
 * samples lie on a sphere (an earth-fixed disturbance or soft iron does not) and its residual,
 * spread over the direction the motion explored least (the smallest Cholesky pivot of Cov(m)),
 * leaves b well determined; that direction must also be explored at all (a cloud of noise about
 * one orientation fits any sphere). */
static void hard_iron_track(CoahrsObserver *obs, const coahrs_real mag[3], coahrs_real dt) {
    const CoahrsParams *p = &obs->params;
    CoahrsState *s = &obs->state;
    coahrs_real *S = s->mag_hi_sums;
    coahrs_real m[3];
    coahrs_real mean[3];
    coahrs_real cmy[3];
    coahrs_real b[3];
    coahrs_real y;
    coahrs_real f;
    coahrs_real w;
    coahrs_real inv_w;
    coahrs_real y_mean;
    coahrs_real l00, l10, l11, l20, l21, l22; /* Cholesky factor of Cov(m); pivots are their squares */
    coahrs_real p0, p1, p2;
    coahrs_real r2;
    coahrs_real res;
    int i;
    if (s->mag_hi_scale <= COAHRS_R(0.0)) {
        s->mag_hi_scale = coahrs_vec_norm(mag);
    }
    for (i = 0; i < 3; ++i) {
        m[i] = mag[i] / s->mag_hi_scale;
    }
    y = coahrs_vec_dot(m, m);
    f = COAHRS_EXP(-dt / p->mag_hard_iron_tau);
    w = dt;
    for (i = 0; i < 15; ++i) {
        S[i] *= f;
    }
    S[0] += w;
    S[1] += w * m[0];
    S[2] += w * m[1];
    S[3] += w * m[2];
    S[4] += w * m[0] * m[0];
    S[5] += w * m[0] * m[1];
    S[6] += w * m[0] * m[2];
    S[7] += w * m[1] * m[1];
    S[8] += w * m[1] * m[2];
    S[9] += w * m[2] * m[2];
    S[10] += w * y * m[0];
    S[11] += w * y * m[1];
    S[12] += w * y * m[2];
    S[13] += w * y;
    S[14] += w * y * y;
    for (i = 0; i < 15; ++i) {
        if (!isfinite(S[i])) {
            /* A reading or step so large that a sum overflowed: start the fit again. */
            for (i = 0; i < 15; ++i) {
                S[i] = COAHRS_R(0.0);
            }
            s->mag_hi_radius = COAHRS_R(0.0);
            return;
        }
    }

    inv_w = COAHRS_R(1.0) / S[0];
    for (i = 0; i < 3; ++i) {
        mean[i] = S[1 + i] * inv_w;
    }
    y_mean = S[13] * inv_w;
    for (i = 0; i < 3; ++i) {
        cmy[i] = S[10 + i] * inv_w - y_mean * mean[i];
    }
    p0 = S[4] * inv_w - mean[0] * mean[0];
    if (!(p0 > COAHRS_EPS)) {
        return;
    }
    l00 = COAHRS_SQRT(p0);
    l10 = (S[5] * inv_w - mean[0] * mean[1]) / l00;
    l20 = (S[6] * inv_w - mean[0] * mean[2]) / l00;
    p1 = S[7] * inv_w - mean[1] * mean[1] - l10 * l10;
    if (!(p1 > COAHRS_EPS)) {
        return;
    }
    l11 = COAHRS_SQRT(p1);
    l21 = (S[8] * inv_w - mean[1] * mean[2] - l20 * l10) / l11;
    p2 = S[9] * inv_w - mean[2] * mean[2] - l20 * l20 - l21 * l21;
    if (!(p2 > COAHRS_EPS)) {
        return;
    }
    l22 = COAHRS_SQRT(p2);
    /* Cov(m) · 2b = Cov(m, y): forward, then back substitution. */
    b[0] = cmy[0] / l00;
    b[1] = (cmy[1] - l10 * b[0]) / l11;
    b[2] = (cmy[2] - l20 * b[0] - l21 * b[1]) / l22;
    b[2] = b[2] / l22;
    b[1] = (b[1] - l21 * b[2]) / l11;
    b[0] = (b[0] - l10 * b[1] - l20 * b[2]) / l00;
    for (i = 0; i < 3; ++i) {
        b[i] *= COAHRS_R(0.5);
    }
    /* r² = c + ‖b‖², c = mean(y) − 2 mean(m)·b; the residual variance is Var(y) − 2 b·Cov(m, y). */
    r2 = y_mean - COAHRS_R(2.0) * coahrs_vec_dot(mean, b) + coahrs_vec_dot(b, b);
    res = S[14] * inv_w - y_mean * y_mean - COAHRS_R(2.0) * coahrs_vec_dot(b, cmy);
    if (!(r2 > COAHRS_R(0.0))) {
        return;
    }
    {
        const coahrs_real min_pivot = p0 < p1 ? (p0 < p2 ? p0 : p2) : (p1 < p2 ? p1 : p2);
        /* Scales from the mean squared field ‖m‖² (not the fitted r², which a cloud of noise about
         * one orientation makes as small as it likes). */
        const coahrs_real max_res = p->mag_hard_iron_max_residual * y_mean;
        const coahrs_real max_err = p->mag_hard_iron_max_error;
        if (!(res <= max_res * max_res)) {
            /* Not one sphere: the offset changed within the window. Start the fit again from the
             * next sample; forgetting alone would leave a mixture of both spheres for several τ. */
            for (i = 0; i < 15; ++i) {
                S[i] = COAHRS_R(0.0);
            }
            s->mag_hi_radius = COAHRS_R(0.0);
            return;
        }
        /* An error δy in ‖m‖² moves b by about δy/(2σ) along a direction of standard deviation σ:
         * with res ≤ (2 max_err)² ‖m‖² min_pivot the likely error is at most max_err·‖m‖. */
        if (min_pivot < p->mag_hard_iron_min_spread * p->mag_hard_iron_min_spread * y_mean ||
            res > COAHRS_R(4.0) * max_err * max_err * y_mean * min_pivot) {
            return;
        }
        if (s->mag_hi_radius > COAHRS_R(0.0)) {
            /* Since the last restart an offset has been adopted: this sample must lie on its sphere.
             * At the start of a change the window still passes as one sphere, pulled towards the
             * newest samples, which do not. */
            coahrs_real u[3];
            const coahrs_real r_a = s->mag_hi_radius / s->mag_hi_scale;
            for (i = 0; i < 3; ++i) {
                u[i] = m[i] - s->mag_hard_iron[i] / s->mag_hi_scale;
            }
            if (COAHRS_FABS(coahrs_vec_dot(u, u) - r_a * r_a) > COAHRS_R(3.0) * max_res) {
                return;
            }
        }
    }
    if (s->mag_hi_radius <= COAHRS_R(0.0)) {
        /* A new sphere, not a drift of the old one: the field's norm and dip are learned again
         * from the corrected samples (the old ones describe the uncorrected field). */
        s->mag_norm_ref = COAHRS_R(0.0);
    }
    for (i = 0; i < 3; ++i) {
        s->mag_hard_iron[i] = b[i] * s->mag_hi_scale;
    }
    s->mag_hi_radius = COAHRS_SQRT(r2) * s->mag_hi_scale;
}

static void init_extended(CoahrsObserver *obs, const coahrs_real acc[3], coahrs_real acc_norm, const coahrs_real f_b[3],
                          const coahrs_real *mag, coahrs_real mag_norm, const coahrs_real *h_b, const coahrs_real gyr[3],
                          coahrs_real dt) {
    const CoahrsCoeffs *c = &obs->coeffs;
    CoahrsState *s = &obs->state;
    coahrs_real mag_dir[3];
    coahrs_real a_i[3];
    int i;
    /* After a gap (the field and ‖g‖ already learned) they are kept: the gap did not change them. */
    const int relearn = s->mag_norm_ref <= COAHRS_R(0.0);
    if (mag != NULL) {
        if (obs->params.mag_inclination_from_data && relearn) {
            s->mag_dip_ref = COAHRS_ASIN(clamp(-coahrs_vec_dot(f_b, h_b), COAHRS_R(-1.0), COAHRS_R(1.0)));
        }
        if (relearn) {
            s->mag_norm_ref = mag_norm;
        }
        reference_vectors(obs->params.frame, s->mag_dip_ref, a_i, mag_dir);
        (void)coahrs_attitude_from_vectors(f_b, h_b, c->acc_ref, mag_dir, s->quat);
    } else {
        (void)coahrs_attitude_from_vectors(f_b, NULL, c->acc_ref, c->mag_ref_fixed, s->quat);
    }
    s->heading_pending = mag == NULL; /* gravity alone: the heading is arbitrary */
    for (i = 0; i < 4; ++i) {
        s->quat_gyr[i] = s->quat[i];
    }
    coahrs_quat_rotate(s->quat_gyr, acc, a_i);
    if (obs->params.acc_filter_tau > COAHRS_R(0.0)) {
        s->acc_filter_dt = dt > COAHRS_R(0.0) ? dt : COAHRS_R(0.01);
        butterworth_coeffs(obs->params.acc_filter_tau, s->acc_filter_dt, s->acc_filter_coef);
        acc_filter_init(a_i, s->acc_lp);
    }
    for (i = 0; i < 3; ++i) {
        s->rest_acc_lp[i] = acc[i];
        s->rest_gyr_lp[i] = all_finite3(gyr) ? gyr[i] : COAHRS_R(0.0);
    }
    if (s->acc_norm_ref <= COAHRS_R(0.0)) {
        s->acc_norm_ref = acc_norm;
    }
    s->initialised = 1;
}

static uint32_t update_extended(CoahrsObserver *obs, const coahrs_real gyr_s[3], const coahrs_real acc_s[3],
                                const coahrs_real *mag_s, coahrs_real dt) {
    const CoahrsParams *p = &obs->params;
    CoahrsCoeffs *cm = &obs->coeffs; /* it remembers gains per dt (lowpass_gain_memo, correction_gains) */
    const CoahrsCoeffs *c = cm;
    CoahrsState *s = &obs->state;
    uint32_t flags;
    coahrs_real gyr[3];
    coahrs_real acc[3];
    coahrs_real mag[3];
    coahrs_real f_b[3];
    coahrs_real h_b[3];
    coahrs_real omega[3] = {COAHRS_R(0.0), COAHRS_R(0.0), COAHRS_R(0.0)};
    coahrs_real q[4];
    coahrs_real e[3] = {COAHRS_R(0.0), COAHRS_R(0.0), COAHRS_R(0.0)};
    coahrs_real f_n0[3] = {COAHRS_R(0.0), COAHRS_R(0.0), COAHRS_R(0.0)}; /* unit specific force, earth axes */
    coahrs_real acc_norm;
    coahrs_real mag_norm;
    coahrs_real dt_acc; /* time since the previous accelerometer sample: the inclination's interval */
    coahrs_real dt_mag; /* the same for the magnetometer: the heading's */
    int have_gyr;
    int have_acc;
    int have_mag;
    int incl_ok;
    int head_ok = 0;
    int head_trusted = 0; /* heading corrected at full gain: the field agrees with the reference */
    coahrs_real head_scale = COAHRS_R(1.0);
    int at_rest = 0;
    int i;

    flags = read_sensors(obs, gyr_s, acc_s, mag_s, gyr, acc, mag, f_b, h_b, &have_acc, &have_mag, &acc_norm,
                         &mag_norm);
    if (p->mag_hard_iron_tracking && mag_s != NULL && all_finite3(mag)) {
        if (isfinite(dt) && dt > COAHRS_R(0.0) && coahrs_vec_norm(mag) > COAHRS_R(0.0)) {
            hard_iron_track(obs, mag, dt);
        }
        for (i = 0; i < 3; ++i) {
            mag[i] -= s->mag_hard_iron[i];
        }
        have_mag = mag_direction(mag, have_acc ? f_b : NULL, h_b, &mag_norm);
        flags = have_mag ? (flags & ~(uint32_t)COAHRS_FLAG_NO_MAG) : (flags | COAHRS_FLAG_NO_MAG);
    }
    have_gyr = all_finite3(gyr);

    if (!s->initialised) {
        if (!have_acc) {
            flags |= COAHRS_FLAG_UNINITIALISED;
        } else {
            init_extended(obs, acc, acc_norm, f_b, have_mag ? mag : NULL, mag_norm, have_mag ? h_b : NULL, gyr, dt);
            flags |= COAHRS_FLAG_INITIALISED;
        }
        s->last_flags = flags;
        return flags;
    }
    if (!(isfinite(dt) && dt > COAHRS_R(0.0))) {
        flags |= COAHRS_FLAG_BAD_DT;
        s->last_flags = flags;
        return flags;
    }
    if (s->acc_norm_ref <= COAHRS_R(0.0) && have_acc) {
        s->acc_norm_ref = acc_norm; /* initialised from an explicit quaternion */
    }
    /* Sensors slower than the gyroscope (or missing samples) give NaN rows in between: each
     * correction, filter and timer of a sensor then steps over the time since its previous sample. */
    dt_acc = sensor_interval(s->acc_elapsed, dt);
    dt_mag = sensor_interval(s->mag_elapsed, dt);
    s->acc_elapsed = have_acc ? COAHRS_R(0.0) : dt_acc;
    s->mag_elapsed = have_mag ? COAHRS_R(0.0) : dt_mag;

    /* Prediction (eq. 1) with the bias-corrected rate, for the estimate and the inertial frame. */
    for (i = 0; i < 4; ++i) {
        q[i] = s->quat[i];
    }
    if (have_gyr) {
        coahrs_real dq[4];
        for (i = 0; i < 3; ++i) {
            omega[i] = gyr[i] - s->gyr_bias[i];
        }
        have_gyr = rotation_increment(omega, dt, dq);
        if (have_gyr) {
            coahrs_quat_mul(q, dq, q);
            coahrs_quat_mul(s->quat_gyr, dq, s->quat_gyr);
            (void)coahrs_quat_normalize(s->quat_gyr);
        }
    }
    if (!have_gyr) {
        flags |= COAHRS_FLAG_BAD_GYR;
    }

    /* Rest detection: rate and accelerometer both quiet for rest_min_time. Quiet means close to
     * their own low-passed values (a deviation grows as soon as motion starts, where the low-passed
     * rate alone lags, so the bias does not learn from the first samples of a movement) and a
     * low-passed rate that is small. */
    if (have_gyr) {
        /* The gyroscope's filters step with each gyro sample, the accelerometer's with each of its
         * own (a slower accelerometer holds its deviation in between). */
        const coahrs_real k_g = lowpass_gain_memo(cm, COAHRS_LOWPASS_REST_FILTER, dt);
        /* dt_acc is dt whenever the accelerometer kept pace: one gain then serves both. */
        const coahrs_real k_a = dt_acc == dt ? k_g : lowpass_gain(dt_acc, p->rest_filter_tau);
        coahrs_real dev[3];
        coahrs_real th_a;
        coahrs_real saved[8];
        for (i = 0; i < 3; ++i) {
            saved[i] = s->rest_gyr_lp[i];
            saved[3 + i] = s->rest_acc_lp[i];
        }
        saved[6] = s->rest_dev[0];
        saved[7] = s->rest_dev[1];
        for (i = 0; i < 3; ++i) {
            s->rest_gyr_lp[i] += k_g * (gyr[i] - s->rest_gyr_lp[i]);
            dev[i] = gyr[i] - s->rest_gyr_lp[i];
        }
        /* Mean squared deviations over the same time constant: one noisy sample does not end a
         * rest, and the test does not depend on the sampling rate. */
        s->rest_dev[0] += k_g * (coahrs_vec_dot(dev, dev) - s->rest_dev[0]);
        if (have_acc) {
            for (i = 0; i < 3; ++i) {
                s->rest_acc_lp[i] += k_a * (acc[i] - s->rest_acc_lp[i]);
                dev[i] = acc[i] - s->rest_acc_lp[i];
            }
            s->rest_dev[1] += k_a * (coahrs_vec_dot(dev, dev) - s->rest_dev[1]);
        }
        /* The low-passed values were finite; one that overflowed makes its squared deviation
         * infinite or NaN, so the two deviations tell. */
        if (!(isfinite(s->rest_dev[0]) && isfinite(s->rest_dev[1]))) {
            /* A reading so large that its square overflows: not rest, and the filters keep their
             * values (an Inf in them would never wash out). */
            for (i = 0; i < 3; ++i) {
                s->rest_gyr_lp[i] = saved[i];
                s->rest_acc_lp[i] = saved[3 + i];
            }
            s->rest_dev[0] = saved[6];
            s->rest_dev[1] = saved[7];
        }
        th_a = p->rest_acc_th * s->acc_norm_ref;
        if (s->rest_dev[0] < p->rest_gyr_th * p->rest_gyr_th &&
            coahrs_vec_dot(s->rest_gyr_lp, s->rest_gyr_lp) < p->rest_gyr_th * p->rest_gyr_th &&
            s->rest_dev[1] < th_a * th_a) {
            s->rest_time += dt;
        } else {
            s->rest_time = COAHRS_R(0.0);
        }
    } else {
        s->rest_time = COAHRS_R(0.0);
    }
    /* rest_time > 0: the conditions hold on this sample too (matters when rest_min_time is 0). */
    at_rest = s->rest_time > COAHRS_R(0.0) && s->rest_time >= p->rest_min_time;
    if (at_rest) {
        const coahrs_real k = lowpass_gain_memo(cm, COAHRS_LOWPASS_BIAS_REST, dt);
        flags |= COAHRS_FLAG_REST;
        if (have_acc) {
            /* At rest the specific force is g: a better estimate of its norm than the first sample's. */
            s->acc_norm_ref += (dt_acc == dt ? k : lowpass_gain(dt_acc, p->bias_rest_tau)) * (acc_norm - s->acc_norm_ref);
        }
        if (p->bias_at_rest && !(flags & COAHRS_FLAG_GYR_SATURATED)) {
            for (i = 0; i < 3; ++i) {
                s->gyr_bias[i] = clamp(s->gyr_bias[i] + k * (s->rest_gyr_lp[i] - s->gyr_bias[i]), -p->bias_max,
                                       p->bias_max);
            }
        }
    }

    /* Inclination: the LMA step on the accelerometer alone (filtered, see the file comment). */
    incl_ok = have_acc;
    if (have_acc && p->acc_rejection) {
        const coahrs_real rel = acc_norm / s->acc_norm_ref - COAHRS_R(1.0);
        if (COAHRS_FABS(rel) > p->acc_rejection_norm || (have_gyr && coahrs_vec_norm(omega) > p->acc_rejection_gyr)) {
            incl_ok = 0;
            flags |= COAHRS_FLAG_ACC_DISTURBED;
        }
    }
    if (have_acc && p->acc_filter_tau > COAHRS_R(0.0)) {
        /* Specific force in the gyro-integrated frame: there, the body's accelerations integrate
         * to velocity changes and average out, while gravity stays put; low-passed there and taken
         * back to body axes through the same frame, it carries no lag with respect to the motion. */
        coahrs_real a_i[3];
        coahrs_real a_f[3];
        coahrs_quat_rotate(s->quat_gyr, acc, a_i);
        /* Coefficients for this step, computed again only when the step changes. Jitter and a
         * missing sample or two (within a factor 2.5) keep the states: the filter goes on. A larger
         * change (a new rate, the first step after an initialisation) re-seeds them, steady, at the
         * level the filter holds, z0/(1 − b0) (exact when steady): the filtered gravity does not
         * restart from a raw sample. */
        if (dt_acc != s->acc_filter_dt) {
            const int jitter = dt_acc < COAHRS_R(2.5) * s->acc_filter_dt && dt_acc > s->acc_filter_dt / COAHRS_R(2.5);
            coahrs_real level[3];
            for (i = 0; i < 3; ++i) {
                /* Never seeded (started from an explicit attitude): from this sample. */
                level[i] = s->acc_filter_dt > COAHRS_R(0.0) ? acc_filter_level(s->acc_filter_coef, s->acc_lp, i) : a_i[i];
            }
            butterworth_coeffs(p->acc_filter_tau, dt_acc, s->acc_filter_coef);
            s->acc_filter_dt = dt_acc;
            if (!jitter) {
                acc_filter_init(level, s->acc_lp);
            }
        }
        if (dt_acc >= COAHRS_R(2.0) * p->acc_filter_tau) {
            /* Beyond the bilinear transform's useful range (its coefficients turn unstable near
             * 3 τ): nothing to filter, and the filter waits at this sample. */
            acc_filter_init(a_i, s->acc_lp);
            for (i = 0; i < 3; ++i) {
                a_f[i] = a_i[i];
            }
        } else {
            acc_filter_step(s->acc_filter_coef, a_i, s->acc_lp, a_f);
        }
        /* Back to body axes through the gyro frame, then to earth axes through q, as one rotation
         * by q ⊗ q̄_gyr; its direction is the LMA's specific force. */
        {
            coahrs_real q_rel[4];
            coahrs_quat_conj(s->quat_gyr, q_rel);
            coahrs_quat_mul(q, q_rel, q_rel);
            coahrs_quat_rotate(q_rel, a_f, a_i);
        }
        if (!coahrs_vec_normalize(a_i, f_n0)) {
            incl_ok = 0;
        }
    } else if (have_acc) {
        coahrs_quat_rotate(q, f_b, f_n0);
    }
    if (incl_ok) {
        coahrs_real q_e[4] = {COAHRS_R(1.0), COAHRS_R(0.0), COAHRS_R(0.0), COAHRS_R(0.0)};
        CoahrsLmaGain gain;
        int it;
        /* The LMA on gravity alone, in earth axes (coahrs_lma_error): each iteration's correction is
         * a left factor of q, so their product is the earth-frame error q_m ⊗ q̄ itself. */
        coahrs_lma_gain(f_n0, NULL, &c->lma, &gain);
        for (it = 0; it < p->lma_iterations; ++it) {
            coahrs_real f_n[3];
            coahrs_real x[3];
            if (it == 0) {
                f_n[0] = f_n0[0];
                f_n[1] = f_n0[1];
                f_n[2] = f_n0[2];
            } else {
                coahrs_quat_rotate(q_e, f_n0, f_n);
            }
            coahrs_lma_error(&gain, f_n, NULL, c->acc_ref, NULL, x);
            compose_correction(q_e, x, it == 0, 1);
        }
        /* Its vertical part (second order for a pure tilt) is dropped: only the magnetometer
         * speaks about heading. */
        if (q_e[0] < COAHRS_R(0.0)) {
            for (i = 0; i < 4; ++i) {
                q_e[i] = -q_e[i];
            }
        }
        e[0] = q_e[1];
        e[1] = q_e[2];
    }

    /* Heading: the magnetometer, checked against the learned field. */
    if (have_mag) {
        coahrs_real m_e[3];
        coahrs_real dip;
        int disturbed = 0;
        /* The field through the predicted attitude, for both the disturbance test and the heading. */
        coahrs_quat_rotate(q, mag, m_e);
        dip = dip_angle(c, m_e, mag_norm);
        if (s->mag_norm_ref <= COAHRS_R(0.0)) {
            /* First field seen (the attitude came from acc only or an explicit quaternion). */
            s->mag_norm_ref = mag_norm;
            if (p->mag_inclination_from_data) {
                s->mag_dip_ref = dip;
            }
        }
        if (p->mag_rejection) {
            disturbed = COAHRS_FABS(mag_norm / s->mag_norm_ref - COAHRS_R(1.0)) > p->mag_norm_tol ||
                        COAHRS_FABS(dip - s->mag_dip_ref) > p->mag_dip_tol;
        }
        if (!disturbed) {
            s->mag_ok_time += dt_mag;
            s->mag_cand_time = COAHRS_R(0.0);
        } else {
            s->mag_ok_time = COAHRS_R(0.0);
        }
        if (!disturbed && s->mag_ok_time >= p->mag_recover_time) {
            const coahrs_real k = lowpass_gain_memo(cm, COAHRS_LOWPASS_MAG_REF, dt_mag);
            s->mag_norm_ref += k * (mag_norm - s->mag_norm_ref);
            if (p->mag_inclination_from_data) {
                s->mag_dip_ref += k * (dip - s->mag_dip_ref);
            }
            head_ok = 1;
            head_trusted = 1;
        } else if (!disturbed) {
            flags |= COAHRS_FLAG_MAG_DISTURBED; /* still recovering */
        } else {
            flags |= COAHRS_FLAG_MAG_DISTURBED;
            if (p->mag_new_field_time > COAHRS_R(0.0)) {
                /* A field that departs from the reference but agrees with itself for long enough is
                 * the new local field (the sensor moved), not a passing disturbance. */
                const int consistent = s->mag_cand_time > COAHRS_R(0.0) &&
                                       COAHRS_FABS(mag_norm / s->mag_cand_norm - COAHRS_R(1.0)) <= p->mag_norm_tol &&
                                       COAHRS_FABS(dip - s->mag_cand_dip) <= p->mag_dip_tol;
                if (!consistent) {
                    s->mag_cand_norm = mag_norm;
                    s->mag_cand_dip = dip;
                    s->mag_cand_time = dt_mag;
                } else {
                    const coahrs_real k = lowpass_gain_memo(cm, COAHRS_LOWPASS_MAG_REF, dt_mag);
                    s->mag_cand_norm += k * (mag_norm - s->mag_cand_norm);
                    s->mag_cand_dip += k * (dip - s->mag_cand_dip);
                    s->mag_cand_time += dt_mag;
                }
                if (s->mag_cand_time >= p->mag_new_field_time) {
                    s->mag_norm_ref = s->mag_cand_norm;
                    if (p->mag_inclination_from_data) {
                        s->mag_dip_ref = s->mag_cand_dip;
                    }
                    s->mag_cand_time = COAHRS_R(0.0);
                    s->mag_ok_time = COAHRS_R(1e30);
                    flags |= COAHRS_FLAG_MAG_NEW_FIELD;
                    head_ok = 1;
                    head_trusted = 1;
                }
            }
        }
        if (!head_ok && p->mag_disturbed_gain > COAHRS_R(0.0)) {
            head_ok = 1;
            head_scale = p->mag_disturbed_gain;
        }
        if (head_ok) {
            e[2] = heading_error(obs, m_e);
        }
    }

    if (incl_ok || head_ok) {
        /* Eqs. 9-11 and 13 on the earth-frame error, applied from the left: q ← δ_K2 ⊗ δ_K1 ⊗ q. */
        coahrs_real d1[4];
        coahrs_real d2[4];
        coahrs_real e_b[3];
        coahrs_real k1[3];
        coahrs_real rho[3];
        coahrs_real inv_rho[3];
        coahrs_real e_incl; /* norm of the inclination error */
        d1[0] = COAHRS_R(1.0);
        d2[0] = COAHRS_R(1.0);
        for (i = 0; i < 3; ++i) {
            /* k·dt is capped at 1 (the whole error in one sample): with the large inclination gain
             * the tuning chose, a low sampling rate would otherwise overshoot. */
            coahrs_real k_lin;
            correction_gains(cm, p, i, i < 2 ? dt_acc : dt_mag, &k1[i], &k_lin);
            d2[i + 1] = k_lin * e[i];
            /* The boundary layer is at least one sample's switching step: inside it the correction
             * k1·e/ρ must not exceed e, or the sliding mode chatters at the sampling rate. */
            rho[i] = k1[i] > p->boundary_layer ? k1[i] : p->boundary_layer;
            inv_rho[i] = cm->inv_rho_dt[i];
        }
        /* Eq. 13 on the inclination error as one horizontal vector (its norm clipped, not each
         * axis): a heading change turns that vector about the vertical, and the correction turns
         * with it, so the magnetometer, which moves only the heading, cannot move the tilt. */
        e_incl = COAHRS_SQRT(e[0] * e[0] + e[1] * e[1]);
        if (e_incl > p->boundary_layer || COAHRS_FABS(e[2]) > p->boundary_layer) {
            flags |= COAHRS_FLAG_SATURATED;
        }
        {
            const coahrs_real scale = e_incl > rho[0] ? k1[0] / e_incl : k1[0] * inv_rho[0];
            d1[1] = scale * e[0];
            d1[2] = scale * e[1];
        }
        d1[3] = k1[2] * saturation(e[2] * inv_rho[2]);
        d1[3] *= head_scale;
        d2[3] *= head_scale;
        /* Forced normalisation once, after both products (a scale factor commutes with them). */
        coahrs_quat_mul(d2, d1, d1);
        coahrs_quat_mul(d1, q, q);
        (void)coahrs_quat_normalize(q);
        rotate_inverse(q, e, e_b);
        for (i = 0; i < 3; ++i) {
            s->last_error[i] = e_b[i];
        }
        /* Not while the heading waits for a known field after a saturation either: the error then
         * holds what the clipped rate missed, not a bias. */
        const int after_saturation = s->heading_pending && s->mag_norm_ref > COAHRS_R(0.0);
        if (p->bias_in_motion && !at_rest && have_gyr && (incl_ok || head_trusted) &&
            !(flags & COAHRS_FLAG_GYR_SATURATED) && !after_saturation) {
            /* Integral action on the observer error: a bias b makes the prediction run ahead by
             * b·dt per sample, which the error (half-angle vector) shows as −b/2 per second. The
             * inclination error sees the horizontal part of the bias; the heading error, with its
             * own gain and only while the field agrees with the reference (a disturbance would wind
             * the integrator up), the vertical part, which the inclination sees only as far as the
             * body turns it away from the vertical. A sensor interval over 0.2 s gives no step:
             * after an outage the error holds the drift of the whole outage, not a bias. */
            const coahrs_real k_i = incl_ok && dt_acc <= COAHRS_R(0.2) ? COAHRS_R(2.0) * p->bias_gain * dt_acc
                                                                     : COAHRS_R(0.0);
            const coahrs_real k_h = head_trusted && dt_mag <= COAHRS_R(0.2)
                                        ? COAHRS_R(2.0) * p->bias_gain_head * dt_mag
                                        : COAHRS_R(0.0);
            /* R(q)ᵀ [k_i e₀, k_i e₁, k_h e₂] = k_i R(q)ᵀ e + (k_h − k_i) e₂ R(q)ᵀ ẑ. */
            const coahrs_real kz = (k_h - k_i) * e[2];
            coahrs_real z_b[3];
            earth_z_in_body(q, z_b);
            for (i = 0; i < 3; ++i) {
                const coahrs_real step = k_i * s->last_error[i] + kz * z_b[i];
                const coahrs_real b = clamp(s->gyr_bias[i] - step, -p->bias_max, p->bias_max);
                if (isfinite(b)) { /* clamp lets NaN through */
                    s->gyr_bias[i] = b;
                }
            }
        }
    }
    if (flags & COAHRS_FLAG_GYR_SATURATED) {
        /* A clipped rate turned the prediction by less than the body turned: the heading, which
         * only the (slow) magnetometer correction brings back, is not known any more. */
        s->heading_pending = 1;
    } else if (s->heading_pending && head_trusted && coahrs_quat_normalize(q)) {
        /* The first trusted field after a start from gravity alone or a saturation: set the
         * heading from it instead of correcting it at the heading gain's pace. */
        set_heading(obs, mag, q);
        s->heading_pending = 0;
        flags |= COAHRS_FLAG_HEADING_SET;
    }
    if (coahrs_quat_normalize(q)) {
        for (i = 0; i < 4; ++i) {
            s->quat[i] = q[i];
        }
    }
    s->last_flags = flags;
    return flags;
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
        flags = update_extended(obs, gyr_s, acc_s, mag_s, dt);
    } else {
        flags = update_paper(obs, gyr_s, acc_s, mag_s, dt);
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
    bias[0] = obs->state.gyr_bias[0];
    bias[1] = obs->state.gyr_bias[1];
    bias[2] = obs->state.gyr_bias[2];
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
            bias_out[3 * k + 0] = obs->state.gyr_bias[0];
            bias_out[3 * k + 1] = obs->state.gyr_bias[1];
            bias_out[3 * k + 2] = obs->state.gyr_bias[2];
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
