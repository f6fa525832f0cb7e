/* The observer's parameters: the two default sets and the range check (params.h). */
#include "coahrs/params.h"

#include <math.h>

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
    COAHRS_R(3.0),               /* bias_rest_tau, s (by hand over the tuned 6.107: docs/algorithm.md) */ \
    1,                           /* bias_in_motion */                                              \
    COAHRS_R(5.752), /* bias_gain, 1/s² */                                             \
    COAHRS_R(0.0003),            /* bias_gain_head, 1/s² (chosen by hand: docs/algorithm.md) */   \
    COAHRS_R(0.03),              /* bias_acc_tol, fraction of g (docs/algorithm.md) */             \
    COAHRS_R(6.0),               /* bias_gyr_max, rad/s (docs/algorithm.md) */                     \
    COAHRS_R(0.08726646259971647), /* bias_max, rad/s (5 deg/s: docs/algorithm.md) */                \
    COAHRS_R(0.3),               /* warmup_k_lin_head, 1/s (until the first rest: docs/algorithm.md) */ \
    COAHRS_R(0.03),              /* warmup_bias_gain_head, 1/s² (the same) */                       \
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
    COAHRS_R(1.0),               /* max_dt, s */                                                  \
    COAHRS_R(0.0017453292519943296), /* bias_sigma_motion, rad/s (0.1 deg/s: docs/algorithm.md) */   \
    COAHRS_R(100.0),             /* bias_forgetting_time, s */                                    \
    COAHRS_R(0.008726646259971648), /* bias_sigma_init, rad/s (0.5 deg/s: docs/algorithm.md) */      \
    COAHRS_R(0.5),               /* acc_filter_tau_clean, s (docs/algorithm.md) */                 \
    COAHRS_R(0.03),              /* acc_clean_tol, fraction of g (docs/algorithm.md) */            \
    COAHRS_R(0.0)                /* init_time, s: off (paper variant; the published behaviour) */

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

CoahrsParamCheck coahrs_check_ranges(const CoahrsParamRange *r, size_t n) {
    CoahrsParamCheck c = {COAHRS_OK, NULL, 0.0, 0.0, 0.0};
    size_t i;
    for (i = 0; i < n; ++i) {
        const double v = r[i].value;
        /* written so that NaN fails too */
        if (!(v <= r[i].hi && (r[i].open_lo ? v > r[i].lo : v >= r[i].lo))) {
            c.status = COAHRS_ERR_PARAM;
            c.name = r[i].name;
            c.min = r[i].lo;
            c.max = r[i].hi;
            c.value = v;
            return c;
        }
    }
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
    COAHRS_CHECK("acc_filter_tau_clean", p->acc_filter_tau_clean, 0.0, 1e4);
    COAHRS_CHECK("acc_clean_tol", p->acc_clean_tol, 1e-6, 100.0);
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
    COAHRS_CHECK("bias_acc_tol", p->bias_acc_tol, 0.0, 1e3);
    COAHRS_CHECK("bias_gyr_max", p->bias_gyr_max, 1e-6, 1e4);
    COAHRS_CHECK("bias_max", p->bias_max, 1e-9, 100.0);
    COAHRS_CHECK("warmup_k_lin_head", p->warmup_k_lin_head, 0.0, 1e3);
    COAHRS_CHECK("warmup_bias_gain_head", p->warmup_bias_gain_head, 0.0, 1e3);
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
    COAHRS_CHECK("init_time", p->init_time, 0.0, 1e6);
    COAHRS_CHECK("bias_sigma_motion", p->bias_sigma_motion, 0.0, 1e3);
    COAHRS_CHECK("bias_forgetting_time", p->bias_forgetting_time, 1e-3, 1e9);
    COAHRS_CHECK("bias_sigma_init", p->bias_sigma_init, 1e-9, 100.0);
#undef COAHRS_CHECK
    return c;
}
