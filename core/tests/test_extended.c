/**
 * Unit tests of the extended variant of the observer (params.variant = COAHRS_VARIANT_EXTENDED,
 * defaults coahrs_params_extended_default), built for both precisions:
 * gyro bias learned at rest, the bias_max bound, reset, state save/restore and batch = repeated
 * update (bit for bit, bias included), the magnetometer never tilting the estimate, 6D operation,
 * magnetic disturbance flags (detection, recovery time, new field), and the paper variant being
 * unaffected by the extended fields. Every sample of every test checks a unit, finite quaternion.
 *
 * Sensor data are simulated in double with deterministic pseudo-noise (check.h's splitmix64), over
 * random orientations, both earth frames and random bias signs. Each bound is stated next to the
 * check; the measured values are printed.
 */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "check.h"
#include "coahrs/observer.h"
#include "coahrs/quaternion.h"

#define RATE_HZ 100.0
#define DT (1.0 / RATE_HZ)
#define N_MAX 6000 /* 60 s at 100 Hz */

/* |‖q‖ − 1| on every sample. */
#define NORM_TOL CHECK_TOL(1e-12, 1e-6)

#define G 9.81
#define B_EARTH 0.5 /* field norm (any unit) */

/* Sensor noise (standard deviations; small, deterministic). */
#define SIGMA_GYR (0.05 * CHECK_DEG) /* rad/s */
#define SIGMA_ACC 0.01               /* m/s² */
#define SIGMA_MAG 0.002              /* field units (0.4 % of the norm) */

/* ---------------------------------------------------------------------------------------------
 * Helpers
 * ------------------------------------------------------------------------------------------- */

static double g_worst_norm = 0.0; /* worst |‖q‖ − 1| seen in the whole run */
static long g_norm_samples = 0;

/** Every output attitude: finite and unit within NORM_TOL (counted over the whole run). */
static void check_unit(const coahrs_real q[4]) {
    const double d = fabs(check_quat_norm_d(q) - 1.0);
    const int ok = check_all_finite(q, 4) && d <= NORM_TOL;
    ++g_norm_samples;
    if (!ok || d > g_worst_norm) {
        g_worst_norm = ok ? d : (double)INFINITY;
    }
    CHECK_MSG(ok, "|q| - 1 = %.3g (q = %g %g %g %g)", d, (double)q[0], (double)q[1], (double)q[2], (double)q[3]);
}

/** One update, then the unit-norm check on the new attitude. */
static uint32_t upd(CoahrsObserver *obs, const coahrs_real gyr[3], const coahrs_real acc[3], const coahrs_real *mag,
                    coahrs_real dt) {
    coahrs_real q[4];
    const uint32_t f = coahrs_observer_update(obs, gyr, acc, mag, dt);
    coahrs_observer_get_quat(obs, q);
    check_unit(q);
    return f;
}

/** "Up" (direction of the specific force at rest) and the unit field of dip theta, in earth axes. */
static void make_refs(int frame, double theta, double up[3], double mag_ref[3]) {
    if (frame == COAHRS_FRAME_NED) {
        up[0] = 0.0;
        up[1] = 0.0;
        up[2] = -1.0;
        mag_ref[0] = cos(theta);
        mag_ref[1] = 0.0;
        mag_ref[2] = sin(theta);
    } else {
        up[0] = 0.0;
        up[1] = 0.0;
        up[2] = 1.0;
        mag_ref[0] = 0.0;
        mag_ref[1] = cos(theta);
        mag_ref[2] = -sin(theta);
    }
}

static CoahrsParams ext_params(int frame) {
    CoahrsParams p = coahrs_params_extended_default;
    p.frame = frame ? COAHRS_FRAME_ENU : COAHRS_FRAME_NED;
    return p;
}

static const char *frame_name(int frame) { return frame ? "ENU" : "NED"; }

/** Body-axis readings at the true attitude q: acc = g Rᵀ up, mag = Rᵀ m_earth, plus noise. */
static void sense_noisy(CheckRng *rng, const double q[4], const double up[3], const double m_earth[3],
                        coahrs_real acc[3], coahrs_real mag[3]) {
    double m[9], a[3], h[3];
    int i;
    check_quat_to_matrix_d(q, m);
    check_mat_t_vec_d(m, up, a);
    check_mat_t_vec_d(m, m_earth, h);
    for (i = 0; i < 3; ++i) {
        acc[i] = (coahrs_real)(G * a[i] + SIGMA_ACC * check_rng_normal(rng));
        mag[i] = (coahrs_real)(h[i] + SIGMA_MAG * check_rng_normal(rng));
    }
}

/** Random gyro bias: magnitude `mag` (rad/s) on each axis, random signs. */
static void rand_bias(CheckRng *rng, double magnitude, double b[3]) {
    int i;
    for (i = 0; i < 3; ++i) {
        b[i] = check_rng_uniform(rng) < 0.5 ? -magnitude : magnitude;
    }
}

static void gyro_noisy(CheckRng *rng, const double w[3], coahrs_real gyr[3]) {
    int i;
    for (i = 0; i < 3; ++i) {
        gyr[i] = (coahrs_real)(w[i] + SIGMA_GYR * check_rng_normal(rng));
    }
}

/** The estimated "up" direction in body axes, R(q)ᵀ up, in double. */
static void up_in_body(const coahrs_real q[4], const double up[3], double u[3]) {
    double qd[4], m[9], n;
    int i;
    n = check_quat_norm_d(q);
    for (i = 0; i < 4; ++i) {
        qd[i] = (double)q[i] / n;
    }
    check_quat_to_matrix_d(qd, m);
    check_mat_t_vec_d(m, up, u);
}

static double vec_angle(const double a[3], const double b[3]) {
    const double c0 = a[1] * b[2] - a[2] * b[1];
    const double c1 = a[2] * b[0] - a[0] * b[2];
    const double c2 = a[0] * b[1] - a[1] * b[0];
    return atan2(sqrt(c0 * c0 + c1 * c1 + c2 * c2), a[0] * b[0] + a[1] * b[1] + a[2] * b[2]);
}

/** Inclination error (rad): angle between the estimated and the true up direction in body axes. */
static double incl_error(const coahrs_real q[4], const double qt[4], const double up[3]) {
    double u[3], ut[3], m[9];
    up_in_body(q, up, u);
    check_quat_to_matrix_d(qt, m);
    check_mat_t_vec_d(m, up, ut);
    return vec_angle(u, ut);
}

/** Inclination difference (rad) between two estimates. */
static double incl_diff(const coahrs_real qa[4], const coahrs_real qb[4], const double up[3]) {
    double ua[3], ub[3];
    up_in_body(qa, up, ua);
    up_in_body(qb, up, ub);
    return vec_angle(ua, ub);
}

/** Rotate a double 3-vector by angle about a unit axis (Rodrigues). */
static void rotate_vec_d(const double axis[3], double angle, const double v[3], double r[3]) {
    double q[4], m[9];
    check_quat_axis_angle_d(axis, angle, q);
    check_quat_to_matrix_d(q, m);
    check_mat_vec_d(m, v, r);
}

static double max_abs_diff3(const coahrs_real a[3], const double b[3]) {
    double w = 0.0;
    int i;
    for (i = 0; i < 3; ++i) {
        const double d = fabs((double)a[i] - b[i]);
        if (!(d <= w)) {
            w = d;
        }
    }
    return w;
}

/** Field-by-field bitwise comparison of two whole states, extended fields included. */
static int state_equal(const CoahrsState *a, const CoahrsState *b) {
#define SAME(f) (memcmp(&a->f, &b->f, sizeof a->f) == 0)
    return SAME(quat) && SAME(mag_ref) && SAME(initialised) && SAME(mag_ref_set) && SAME(last_error) &&
           SAME(last_flags) && SAME(bias.gyr) && SAME(acc_filter.quat_gyr) && SAME(acc_filter.z) && SAME(acc_filter.dt) &&
           SAME(rest.gyr_lp) && SAME(rest.acc_lp) && SAME(rest.dev) && SAME(rest.time) && SAME(rest.acc_norm_ref) &&
           SAME(mag_monitor.norm_ref) && SAME(mag_monitor.dip_ref) && SAME(mag_monitor.cand_norm) && SAME(mag_monitor.cand_dip) &&
           SAME(mag_monitor.cand_time) && SAME(mag_monitor.ok_time);
#undef SAME
}

/* ---------------------------------------------------------------------------------------------
 * A recorded motion: n samples of gyr/acc/mag/dt (row-major) and the true attitude.
 * ------------------------------------------------------------------------------------------- */

typedef struct {
    size_t n;
    coahrs_real gyr[N_MAX * 3];
    coahrs_real acc[N_MAX * 3];
    coahrs_real mag[N_MAX * 3];
    coahrs_real dt[N_MAX];
    double truth[N_MAX * 4];
} Motion;

static Motion g_mo_a;
static Motion g_mo_b;

/**
 * Rest for rest_s seconds, then a random rotation (rate redrawn every 0.5 s, up to w_max rad/s per
 * axis) with 1 m/s² bursts of linear acceleration (1 s in 7). Gyro bias `bias`, noise as above; the
 * field is m_earth (earth axes, with its norm). jitter: dt varies by ±jitter (relative) and, if
 * gaps, one sample in 500 has 3 dt (restarts the acc filter).
 */
static void make_motion(Motion *mo, size_t n, uint64_t seed, int frame, double rest_s, double w_max,
                        const double bias[3], const double m_earth[3], double jitter, int gaps) {
    CheckRng rng = check_rng(seed);
    double up[3], unused[3], q[4], w[3] = {0.0, 0.0, 0.0};
    size_t k;
    int i;
    make_refs(frame, 0.0, up, unused);
    check_rand_quat_d(&rng, q);
    mo->n = n;
    for (k = 0; k < n; ++k) {
        double dt = DT * (1.0 + jitter * check_rng_range(&rng, -1.0, 1.0));
        double wb[3];
        coahrs_real acc[3], mag[3];
        const double t = (double)k * DT;
        if (gaps && k % 500 == 250) {
            dt = 3.0 * DT;
        }
        if (t >= rest_s && k % 50 == 0) {
            for (i = 0; i < 3; ++i) {
                w[i] = check_rng_range(&rng, -w_max, w_max);
            }
        }
        sense_noisy(&rng, q, up, m_earth, acc, mag);
        for (i = 0; i < 3; ++i) {
            wb[i] = w[i] + bias[i];
        }
        gyro_noisy(&rng, wb, mo->gyr + 3 * k);
        for (i = 0; i < 3; ++i) {
            mo->acc[3 * k + (size_t)i] =
                (coahrs_real)((double)acc[i] + (t >= rest_s && ((k / 100) % 7 == 3) ? 1.0 : 0.0));
            mo->mag[3 * k + (size_t)i] = mag[i];
            mo->truth[4 * k + (size_t)i] = q[i];
        }
        mo->truth[4 * k + 3] = q[3];
        mo->dt[k] = (coahrs_real)dt;
        /* integrate the true attitude with the rate held over dt (the observer's own model) */
        check_quat_integrate_d(q, w, dt);
    }
}

/* ---------------------------------------------------------------------------------------------
 * 1. Gyro bias learned at rest
 * ------------------------------------------------------------------------------------------- */

#define REST_T_S 60.0                    /* length of each run */
#define REST_BIAS (0.5 * CHECK_DEG)      /* true bias per axis, random signs */
#define REST_DETECT_MAX_S 3.0            /* REST must be flagged by then (rest_min_time = 1.5 s) */
#define REST_BIAS_TOL (0.01 * CHECK_DEG) /* every component at the end of the run */
#define REST_CONV_TOL (0.05 * CHECK_DEG) /* ... and within this from REST_CONV_S on */
#define REST_CONV_S 30.0
#define REST_INCL_PEAK (3.0 * CHECK_DEG) /* inclination error, every sample (see below) */
#define REST_INCL_LATE_S 30.0
#define REST_INCL_TOL (0.1 * CHECK_DEG)  /* inclination error, every sample from REST_INCL_LATE_S on */
#define REST_TOTAL_TOL (1.0 * CHECK_DEG) /* total attitude error at the end (heading included) */

static void test_bias_at_rest(void) {
    CheckRng rng = check_rng(1001);
    const coahrs_real dt = (coahrs_real)DT;
    const int n_samples = (int)(REST_T_S * RATE_HZ + 0.5);
    double worst_end = 0.0, worst_incl = 0.0, worst_peak = 0.0, worst_total = 0.0, worst_t_rest = 0.0;
    double best_t_rest = 1e9, worst_t_conv = 0.0;
    int n;
    for (n = 0; n < 24; ++n) {
        const int frame = n % 2;
        const int six_d = (n % 4) == 3;
        double qt[4], up[3], mref[3], m_earth[3], bias[3];
        coahrs_real qtr[4], gyr[3], acc[3], mag[3], b[3], q[4];
        CoahrsParams p = ext_params(frame);
        CoahrsObserver obs;
        const coahrs_real min_rest = p.rest_min_time;
        double t_rest = -1.0, t_conv = -1.0, incl_w = 0.0, incl_peak = 0.0;
        int k, i, rest_lost = 0;
        check_context("bias at rest, case %d (%s%s)", n, frame_name(frame), six_d ? ", 6D" : "");
        check_rand_quat_d(&rng, qt);
        check_to_real(qt, qtr, 4);
        make_refs(frame, check_rng_range(&rng, 0.0, 70.0) * CHECK_DEG, up, mref);
        for (i = 0; i < 3; ++i) {
            m_earth[i] = B_EARTH * mref[i];
        }
        rand_bias(&rng, REST_BIAS, bias);
        CHECK_EQ_INT(coahrs_observer_init(&obs, &p), COAHRS_OK);
        for (k = 0; k < n_samples; ++k) {
            const double t = (double)k * DT;
            uint32_t fl;
            gyro_noisy(&rng, bias, gyr);
            sense_noisy(&rng, qt, up, m_earth, acc, mag);
            fl = upd(&obs, gyr, acc, six_d ? NULL : mag, dt);
            coahrs_observer_get_bias(&obs, b);
            coahrs_observer_get_quat(&obs, q);
            if (fl & COAHRS_FLAG_REST) {
                if (t_rest < 0.0) {
                    t_rest = t;
                }
            } else if (t_rest >= 0.0) {
                rest_lost = 1;
            }
            {
                const double e = incl_error(q, qt, up);
                if (!(e <= incl_peak)) {
                    incl_peak = e;
                }
                if (t >= REST_INCL_LATE_S && !(e <= incl_w)) {
                    incl_w = e;
                }
            }
            if (max_abs_diff3(b, bias) > REST_CONV_TOL) {
                t_conv = -1.0;
            } else if (t_conv < 0.0) {
                t_conv = t;
            }
        }
        /* rest is not declared before rest_min_time of quiet data, but soon after, and is kept */
        CHECK_MSG(t_rest >= (double)min_rest - DT, "REST flagged at %.3f s < rest_min_time %.3f s", t_rest,
                  (double)min_rest);
        CHECK_MSG(t_rest >= 0.0 && t_rest <= REST_DETECT_MAX_S, "REST first flagged at %.3f s", t_rest);
        CHECK(!rest_lost);
        coahrs_observer_get_bias(&obs, b);
        coahrs_observer_get_quat(&obs, q);
        CHECK_LE(max_abs_diff3(b, bias), REST_BIAS_TOL);
        CHECK_MSG(t_conv >= 0.0 && t_conv <= REST_CONV_S, "bias within %.3g deg/s for good only from %.2f s",
                  REST_CONV_TOL / CHECK_DEG, t_conv);
        /* Until the bias is learned, the gyro-integrated frame of the accelerometer filter turns at
         * the bias rate and the filtered gravity lags by ~ |b| acc_filter_tau: a transient tilt error
         * of ~1.5 deg for 0.87 deg/s that fades as the bias is learned. */
        CHECK_LE(incl_peak, REST_INCL_PEAK);
        CHECK_LE(incl_w, REST_INCL_TOL);
        if (!six_d) {
            CHECK_LE(check_quat_angle_between(q, qtr), REST_TOTAL_TOL);
            if (check_quat_angle_between(q, qtr) > worst_total) {
                worst_total = check_quat_angle_between(q, qtr);
            }
        }
        if (max_abs_diff3(b, bias) > worst_end) {
            worst_end = max_abs_diff3(b, bias);
        }
        if (t_conv > worst_t_conv) {
            worst_t_conv = t_conv;
        }
        if (incl_w > worst_incl) {
            worst_incl = incl_w;
        }
        if (incl_peak > worst_peak) {
            worst_peak = incl_peak;
        }
        if (t_rest > worst_t_rest) {
            worst_t_rest = t_rest;
        }
        if (t_rest < best_t_rest) {
            best_t_rest = t_rest;
        }
    }
    check_context("");
    printf("  bias at rest (0.5 deg/s per axis, 24 cases, %.0f s): REST first flagged at %.2f..%.2f s (bound "
           "[%.2f, %.1f]);\n    bias error at the end %.4f deg/s (bound %.3g); within %.3g deg/s from %.2f s on "
           "(bound %.0f s);\n    inclination error: peak %.3f deg (bound %.3g), from %.0f s on %.4f deg (bound "
           "%.3g); total error at the end %.3f deg (bound %.3g)\n",
           REST_T_S, best_t_rest, worst_t_rest, (double)coahrs_params_extended_default.rest_min_time,
           REST_DETECT_MAX_S, worst_end / CHECK_DEG, REST_BIAS_TOL / CHECK_DEG, REST_CONV_TOL / CHECK_DEG,
           worst_t_conv, REST_CONV_S, worst_peak / CHECK_DEG, REST_INCL_PEAK / CHECK_DEG, REST_INCL_LATE_S,
           worst_incl / CHECK_DEG, REST_INCL_TOL / CHECK_DEG, worst_total / CHECK_DEG, REST_TOTAL_TOL / CHECK_DEG);
}

/* ---------------------------------------------------------------------------------------------
 * 2. The bias stays within bias_max
 * ------------------------------------------------------------------------------------------- */

#define HUGE_BIAS (20.0 * CHECK_DEG)
#define HUGE_INCL_TOL (0.5 * CHECK_DEG) /* raw accelerometer: inclination held against ~18 deg/s */

static void test_bias_max(void) {
    static const double bias_max_dps[3] = {2.0, 0.5, 5.0};
    static const char *const mode_names[3] = {"rest", "in motion", "in motion, raw acc"};
    CheckRng rng = check_rng(1002);
    const coahrs_real dt = (coahrs_real)DT;
    const int n_samples = 3000; /* 30 s */
    double worst_over = -1e9, worst_incl_raw = 0.0, worst_incl_filtered = 0.0;
    int n;
    for (n = 0; n < 36; ++n) {
        const int frame = n % 2;
        /* 0: the rest detector accepts the rate, the rest average saturates; 1: no rest (defaults),
         * the integral action alone; 2: as 1 with the raw accelerometer (acc_filter_tau = 0) */
        const int mode = (n / 2) % 3;
        const double bmax = bias_max_dps[(n / 6) % 3] * CHECK_DEG;
        double qt[4], up[3], mref[3], m_earth[3], bias[3];
        coahrs_real gyr[3], acc[3], mag[3], b[3], q[4];
        CoahrsParams p = ext_params(frame);
        CoahrsObserver obs;
        double over = -1e9, incl_w = 0.0;
        int k, i, saw_rest = 0, all_saturated_end;
        p.bias_max = (coahrs_real)bmax;
        if (mode == 0) {
            p.rest_gyr_th = COAHRS_R(1.0); /* 57 deg/s: a 20 deg/s offset counts as rest */
        } else if (mode == 2) {
            p.acc_filter_tau = COAHRS_R(0.0);
        }
        check_context("bias_max case %d (%s, bias_max %.1f deg/s, %s)", n, frame_name(frame), bmax / CHECK_DEG,
                      mode_names[mode]);
        check_rand_quat_d(&rng, qt);
        make_refs(frame, 60.0 * CHECK_DEG, up, mref);
        for (i = 0; i < 3; ++i) {
            m_earth[i] = B_EARTH * mref[i];
        }
        rand_bias(&rng, HUGE_BIAS, bias);
        CHECK_EQ_INT(coahrs_observer_init(&obs, &p), COAHRS_OK);
        for (k = 0; k < n_samples; ++k) {
            uint32_t fl;
            gyro_noisy(&rng, bias, gyr);
            sense_noisy(&rng, qt, up, m_earth, acc, mag);
            fl = upd(&obs, gyr, acc, mag, dt);
            saw_rest |= (fl & COAHRS_FLAG_REST) != 0;
            coahrs_observer_get_bias(&obs, b);
            for (i = 0; i < 3; ++i) {
                /* exact: the bound is applied by clamping */
                const double o = fabs((double)b[i]) - (double)p.bias_max;
                if (!(o <= over)) {
                    over = o;
                }
            }
            if (k >= 1000) {
                coahrs_observer_get_quat(&obs, q);
                if (!(incl_error(q, qt, up) <= incl_w)) {
                    incl_w = incl_error(q, qt, up);
                }
            }
        }
        CHECK_MSG(over <= 0.0, "a bias component exceeds bias_max by %.3g rad/s", over);
        coahrs_observer_get_bias(&obs, b);
        all_saturated_end = 1;
        for (i = 0; i < 3; ++i) {
            all_saturated_end &= b[i] == (bias[i] > 0.0 ? p.bias_max : -p.bias_max);
        }
        if (mode == 0) {
            /* the rest average pushes every component to the bound, on the side of the true bias */
            CHECK(saw_rest);
            CHECK_MSG(all_saturated_end, "bias %g %g %g deg/s, true %g %g %g", (double)b[0] / CHECK_DEG,
                      (double)b[1] / CHECK_DEG, (double)b[2] / CHECK_DEG, bias[0] / CHECK_DEG, bias[1] / CHECK_DEG,
                      bias[2] / CHECK_DEG);
        } else {
            /* |lp(ω)| = 35 deg/s is no rest; the integral action (on the inclination error only, so
             * not necessarily on the side of the true bias along the vertical) reaches the bound. With
             * the acc filter on, the bias is the Kalman filter's (bias_sigma_motion), whose innovations
             * are clipped to 2 deg/s: with a bias beyond the bound the filtered gravity is meaningless
             * (below), and only the bound itself is asserted (over, above) */
            CHECK(!saw_rest);
            if (mode == 2 || !(p.bias_sigma_motion > COAHRS_R(0.0))) {
                CHECK_MSG(fabs((double)b[0]) == (double)p.bias_max || fabs((double)b[1]) == (double)p.bias_max ||
                              fabs((double)b[2]) == (double)p.bias_max,
                          "no component at the bound: bias %g %g %g deg/s", (double)b[0] / CHECK_DEG,
                          (double)b[1] / CHECK_DEG, (double)b[2] / CHECK_DEG);
            }
            if (mode == 2) {
                /* with the raw accelerometer the inclination loop holds the tilt against the rest */
                CHECK_LE(incl_w, HUGE_INCL_TOL);
                if (incl_w > worst_incl_raw) {
                    worst_incl_raw = incl_w;
                }
            } else if (incl_w > worst_incl_filtered) {
                /* not asserted: with the acc filter on, its gyro-integrated frame spins at the
                 * unlearnable rest of the bias (> 15 deg/s) and the filtered gravity is meaningless */
                worst_incl_filtered = incl_w;
            }
        }
        if (over > worst_over) {
            worst_over = over;
        }
    }
    check_context("");
    printf("  bias_max (20 deg/s true bias, 36 cases): max(|b_i|) - bias_max = %.3g rad/s (bound 0); inclination "
           "error from 10 s on, raw acc %.3f deg (bound %.3g); [not asserted: with acc_filter_tau default %.1f deg]\n",
           worst_over, worst_incl_raw / CHECK_DEG, HUGE_INCL_TOL / CHECK_DEG, worst_incl_filtered / CHECK_DEG);
}

/* ---------------------------------------------------------------------------------------------
 * 3. Reset clears the bias and the rest state
 * ------------------------------------------------------------------------------------------- */

#define RESET_Q0_REST_MAX_S 6.0              /* REST after reset(q0) (see below) */
#define RESET_RELEARN_TOL (0.1 * CHECK_DEG) /* bias error 20 s after the reset */

static void test_reset(void) {
    CheckRng rng = check_rng(1003);
    const coahrs_real dt = (coahrs_real)DT;
    double worst_t_rest = 0.0, worst_t_rest_q0 = 0.0, worst_relearn = 0.0;
    int n;
    for (n = 0; n < 8; ++n) {
        const int frame = n % 2;
        const int explicit_q = (n / 2) % 2;
        double qt[4], up[3], mref[3], m_earth[3], bias[3];
        coahrs_real qtr[4], gyr[3], acc[3], mag[3], b[3];
        CoahrsParams p = ext_params(frame);
        CoahrsObserver obs;
        CoahrsState st;
        const double min_rest = (double)p.rest_min_time;
        double t_rest = -1.0;
        int k, i;
        uint32_t fl = 0;
        check_context("reset case %d (%s, %s)", n, frame_name(frame), explicit_q ? "reset(q0)" : "reset(NULL)");
        check_rand_quat_d(&rng, qt);
        check_to_real(qt, qtr, 4);
        make_refs(frame, 60.0 * CHECK_DEG, up, mref);
        for (i = 0; i < 3; ++i) {
            m_earth[i] = B_EARTH * mref[i];
        }
        rand_bias(&rng, REST_BIAS, bias);
        CHECK_EQ_INT(coahrs_observer_init(&obs, &p), COAHRS_OK);
        for (k = 0; k < 2000; ++k) {
            gyro_noisy(&rng, bias, gyr);
            sense_noisy(&rng, qt, up, m_earth, acc, mag);
            fl = upd(&obs, gyr, acc, mag, dt);
        }
        CHECK(fl & COAHRS_FLAG_REST);
        coahrs_observer_get_bias(&obs, b);
        CHECK_LE(max_abs_diff3(b, bias), 0.1 * CHECK_DEG); /* learned (20 s at rest) */

        CHECK_EQ_INT(coahrs_observer_reset(&obs, explicit_q ? qtr : NULL), COAHRS_OK);
        coahrs_observer_get_bias(&obs, b);
        for (i = 0; i < 3; ++i) {
            CHECK(b[i] == COAHRS_R(0.0));
        }
        coahrs_observer_get_state(&obs, &st);
        CHECK(st.rest.time == COAHRS_R(0.0));
        CHECK(st.initialised == explicit_q);
        CHECK(st.last_flags == 0u);
        for (i = 0; i < 3; ++i) {
            CHECK(st.rest.gyr_lp[i] == COAHRS_R(0.0));
            CHECK(st.bias.gyr[i] == COAHRS_R(0.0));
        }
        CHECK(st.rest.dev[0] == COAHRS_R(0.0) && st.rest.dev[1] == COAHRS_R(0.0));
        CHECK(st.rest.acc_norm_ref == COAHRS_R(0.0) && st.mag_monitor.norm_ref == COAHRS_R(0.0));
        /* the rest must be seen again for rest_min_time before REST and bias learning resume */
        for (k = 0; k < 2000; ++k) {
            const double t = (double)k * DT;
            gyro_noisy(&rng, bias, gyr);
            sense_noisy(&rng, qt, up, m_earth, acc, mag);
            fl = upd(&obs, gyr, acc, mag, dt);
            if (k == 0 && !explicit_q) {
                CHECK(fl & COAHRS_FLAG_INITIALISED);
            }
            if ((fl & COAHRS_FLAG_REST) && t_rest < 0.0) {
                t_rest = t;
            }
        }
        /* first REST: rest_min_time after the first sample that can count (k = 1 after reset(NULL));
         * after reset(q0) the rest detector's low-pass filters start from zero instead of from the
         * first sample, and the accelerometer's deviation needs ~3.7 s more to fall below threshold */
        CHECK_MSG(t_rest >= min_rest - DT && t_rest <= (explicit_q ? RESET_Q0_REST_MAX_S : REST_DETECT_MAX_S),
                  "REST again at %.3f s after reset", t_rest);
        if (explicit_q && t_rest > worst_t_rest_q0) {
            worst_t_rest_q0 = t_rest;
        } else if (!explicit_q && t_rest > worst_t_rest) {
            worst_t_rest = t_rest;
        }
        coahrs_observer_get_bias(&obs, b);
        CHECK_LE(max_abs_diff3(b, bias), RESET_RELEARN_TOL); /* learned again, from zero */
        if (max_abs_diff3(b, bias) > worst_relearn) {
            worst_relearn = max_abs_diff3(b, bias);
        }
    }
    check_context("");
    printf("  reset (8 cases): bias and rest state cleared; REST again after %.2f s (reset(NULL), bound %.1f), "
           "%.2f s (reset(q0), bound %.1f); bias error 20 s later %.4f deg/s (bound %.3g)\n",
           worst_t_rest, REST_DETECT_MAX_S, worst_t_rest_q0, RESET_Q0_REST_MAX_S, worst_relearn / CHECK_DEG,
           RESET_RELEARN_TOL / CHECK_DEG);
}

/* ---------------------------------------------------------------------------------------------
 * 4. State save/restore and batch (with bias) = repeated update, bit for bit
 * ------------------------------------------------------------------------------------------- */

static coahrs_real g_q_ref[N_MAX * 4];
static coahrs_real g_b_ref[N_MAX * 3];
static uint32_t g_f_ref[N_MAX];
static coahrs_real g_q_out[N_MAX * 4];
static coahrs_real g_b_out[N_MAX * 3];
static uint32_t g_f_out[N_MAX];

/** Add disturbances to a motion: a magnet (field ×1.5) for 5 s, a body-fixed offset for 6 s, a 0.5 s
 * shake (1.6 g), and bad samples (NaN/zero acc, zero mag, NaN gyro, dt = 0). */
static void disturb_motion(Motion *mo) {
    size_t k;
    for (k = 0; k < mo->n; ++k) {
        coahrs_real *m = mo->mag + 3 * k;
        if (k >= 1500 && k < 2000) {
            m[0] *= COAHRS_R(1.5);
            m[1] *= COAHRS_R(1.5);
            m[2] *= COAHRS_R(1.5);
        } else if (k >= 3000 && k < 3600) {
            /* a fixed offset in body axes, larger than the field */
            m[0] += COAHRS_R(0.6);
            m[1] -= COAHRS_R(0.3);
        }
        if (k >= 2500 && k < 2550) {
            /* a hard shake: specific force 1.6 g (rejected with acc_rejection on) */
            mo->acc[3 * k] *= COAHRS_R(1.6);
            mo->acc[3 * k + 1] *= COAHRS_R(1.6);
            mo->acc[3 * k + 2] *= COAHRS_R(1.6);
        }
        if (k >= 1000) { /* after the rest: an unusable sample restarts the rest timer */
            switch (k % 211) {
            case 17: mo->acc[3 * k + 1] = (coahrs_real)NAN; break;
            case 43: m[0] = m[1] = m[2] = COAHRS_R(0.0); break;
            case 71: mo->gyr[3 * k + 2] = (coahrs_real)NAN; break;
            case 97: mo->dt[k] = COAHRS_R(0.0); break;
            case 131: mo->acc[3 * k] = mo->acc[3 * k + 1] = mo->acc[3 * k + 2] = COAHRS_R(0.0); break;
            default: break;
            }
        }
    }
}

static void test_state_and_batch(void) {
    static const size_t splits[4] = {1, 137, 1700, 3300};
    CheckRng rng = check_rng(1004);
    uint32_t seen_all = 0;
    int variant;
    for (variant = 0; variant < 8; ++variant) {
        const int frame = variant % 2;
        const int use_mag = variant != 6;
        const size_t split = splits[(variant / 2) % 4];
        const size_t n = 5000;
        double bias[3], up[3], mref[3], m_earth[3];
        CoahrsParams p = ext_params(frame);
        CoahrsObserver a, b, c;
        CoahrsState saved, sa, sb;
        size_t k;
        int i;
        uint32_t seen = 0;
        check_context("state/batch variant %d (%s, %s, split %lu)", variant, frame_name(frame), use_mag ? "9D" : "6D",
                      (unsigned long)split);
        /* exercise every branch: acc rejection on, a short new-field time, a partial-gain variant */
        p.acc_rejection = 1;
        p.mag_new_field_time = COAHRS_R(2.0);
        if (variant == 7) {
            p.mag_disturbed_gain = COAHRS_R(0.0);
            p.acc_filter_tau = COAHRS_R(0.0);
            p.lma_iterations = 2;
        }
        rand_bias(&rng, REST_BIAS, bias);
        make_refs(frame, 60.0 * CHECK_DEG, up, mref);
        for (i = 0; i < 3; ++i) {
            m_earth[i] = B_EARTH * mref[i];
        }
        make_motion(&g_mo_a, n, 2000u + (uint64_t)variant, frame, 10.0, 1.5, bias, m_earth, 0.05, 1);
        disturb_motion(&g_mo_a);

        /* reference: per-sample updates */
        CHECK_EQ_INT(coahrs_observer_init(&a, &p), COAHRS_OK);
        for (k = 0; k < n; ++k) {
            g_f_ref[k] = upd(&a, g_mo_a.gyr + 3 * k, g_mo_a.acc + 3 * k, use_mag ? g_mo_a.mag + 3 * k : NULL,
                             g_mo_a.dt[k]);
            coahrs_observer_get_quat(&a, g_q_ref + 4 * k);
            coahrs_observer_get_bias(&a, g_b_ref + 3 * k);
            seen |= g_f_ref[k];
            if (k + 1 == split) {
                coahrs_observer_get_state(&a, &saved);
            }
        }
        seen_all |= seen;
        CHECK(seen & COAHRS_FLAG_REST);
        CHECK(seen & COAHRS_FLAG_ACC_DISTURBED);
        if (use_mag) {
            CHECK(seen & COAHRS_FLAG_MAG_DISTURBED);
            CHECK(seen & COAHRS_FLAG_MAG_NEW_FIELD);
        }
        /* the bias was learned during the 10 s rest, so the bias outputs compare something */
        CHECK_LE(max_abs_diff3(g_b_ref + 3 * 999, bias), 0.2 * CHECK_DEG);
        CHECK(g_b_ref[3 * (n - 1)] != COAHRS_R(0.0));

        /* batch with bias output from a fresh observer = per-sample updates */
        CHECK_EQ_INT(coahrs_observer_init(&c, &p), COAHRS_OK);
        CHECK_EQ_INT(coahrs_observer_update_batch_bias(&c, g_mo_a.gyr, g_mo_a.acc, use_mag ? g_mo_a.mag : NULL,
                                                       g_mo_a.dt, COAHRS_R(0.01), n, g_q_out, g_f_out, g_b_out),
                     COAHRS_OK);
        CHECK_BITWISE_EQ(g_q_out, g_q_ref, n * 4 * sizeof(coahrs_real));
        CHECK_BITWISE_EQ(g_f_out, g_f_ref, n * sizeof(uint32_t));
        CHECK_BITWISE_EQ(g_b_out, g_b_ref, n * 3 * sizeof(coahrs_real));
        for (k = 0; k < n; ++k) {
            check_unit(g_q_out + 4 * k);
        }
        coahrs_observer_get_state(&a, &sa);
        coahrs_observer_get_state(&c, &sb);
        CHECK(state_equal(&sa, &sb));
        /* the bias-less batch: same attitudes and flags */
        CHECK_EQ_INT(coahrs_observer_init(&c, &p), COAHRS_OK);
        CHECK_EQ_INT(coahrs_observer_update_batch(&c, g_mo_a.gyr, g_mo_a.acc, use_mag ? g_mo_a.mag : NULL, g_mo_a.dt,
                                                  COAHRS_R(0.01), n, g_q_out, g_f_out),
                     COAHRS_OK);
        CHECK_BITWISE_EQ(g_q_out, g_q_ref, n * 4 * sizeof(coahrs_real));
        CHECK_BITWISE_EQ(g_f_out, g_f_ref, n * sizeof(uint32_t));

        /* a fresh observer (other parameters and data first) resumes from the saved state */
        {
            CoahrsParams other = ext_params(frame);
            other.k_lin[0] = COAHRS_R(3.0);
            other.bias_max = COAHRS_R(0.1);
            CHECK_EQ_INT(coahrs_observer_init(&b, &other), COAHRS_OK);
            CHECK_EQ_INT(coahrs_observer_update_batch(&b, g_mo_a.gyr + 300, g_mo_a.acc + 300, g_mo_a.mag + 300,
                                                      g_mo_a.dt + 100, COAHRS_R(0.01), 700, NULL, NULL),
                         COAHRS_OK);
            CHECK_EQ_INT(coahrs_observer_set_params(&b, &p), COAHRS_OK);
        }
        coahrs_observer_set_state(&b, &saved);
        coahrs_observer_get_state(&b, &sb);
        CHECK(state_equal(&saved, &sb));
        CHECK_EQ_INT(coahrs_observer_update_batch_bias(&b, g_mo_a.gyr + 3 * split, g_mo_a.acc + 3 * split,
                                                       use_mag ? g_mo_a.mag + 3 * split : NULL, g_mo_a.dt + split,
                                                       COAHRS_R(0.01), n - split, g_q_out + 4 * split,
                                                       g_f_out + split, g_b_out + 3 * split),
                     COAHRS_OK);
        CHECK_BITWISE_EQ(g_q_out + 4 * split, g_q_ref + 4 * split, (n - split) * 4 * sizeof(coahrs_real));
        CHECK_BITWISE_EQ(g_f_out + split, g_f_ref + split, (n - split) * sizeof(uint32_t));
        CHECK_BITWISE_EQ(g_b_out + 3 * split, g_b_ref + 3 * split, (n - split) * 3 * sizeof(coahrs_real));
        coahrs_observer_get_state(&b, &sb);
        CHECK(state_equal(&sa, &sb));

        /* rewinding the original observer replays the tail exactly, sample by sample */
        coahrs_observer_set_state(&a, &saved);
        {
            int same_q = 1, same_b = 1, same_f = 1;
            for (k = split; k < n; ++k) {
                coahrs_real q[4], bb[3];
                const uint32_t f = upd(&a, g_mo_a.gyr + 3 * k, g_mo_a.acc + 3 * k,
                                       use_mag ? g_mo_a.mag + 3 * k : NULL, g_mo_a.dt[k]);
                coahrs_observer_get_quat(&a, q);
                coahrs_observer_get_bias(&a, bb);
                same_q &= memcmp(q, g_q_ref + 4 * k, sizeof q) == 0;
                same_b &= memcmp(bb, g_b_ref + 3 * k, sizeof bb) == 0;
                same_f &= f == g_f_ref[k];
            }
            CHECK(same_q);
            CHECK(same_b);
            CHECK(same_f);
        }
        /* set_params keeps the state (bias included) */
        coahrs_observer_get_state(&a, &sa);
        {
            CoahrsParams p2 = p;
            p2.bias_gain = COAHRS_R(0.5);
            CHECK_EQ_INT(coahrs_observer_set_params(&a, &p2), COAHRS_OK);
        }
        coahrs_observer_get_state(&a, &sb);
        CHECK(state_equal(&sa, &sb));
    }
    check_context("");
    printf("  state/batch: flags seen 0x%x (REST 0x%x, ACC_DISTURBED 0x%x, MAG_DISTURBED 0x%x, MAG_NEW_FIELD 0x%x)\n",
           (unsigned)seen_all, (unsigned)COAHRS_FLAG_REST, (unsigned)COAHRS_FLAG_ACC_DISTURBED,
           (unsigned)COAHRS_FLAG_MAG_DISTURBED, (unsigned)COAHRS_FLAG_MAG_NEW_FIELD);
}

/* ---------------------------------------------------------------------------------------------
 * 5. The magnetometer never tilts the estimate
 * ------------------------------------------------------------------------------------------- */

/*
 * The inclination correction sees the accelerometer only, and the heading correction turns the
 * estimate about the vertical, so two runs with the same gyro/acc data and different fields agree
 * on the inclination. Exactly so up to rounding, except for one coupling: the switching term
 * sat(e/ρ) of eq. 13 is clipped per earth axis (north, east), which is not invariant under a
 * rotation about the vertical, so a different heading clips a saturated inclination error along
 * another direction (at most k_sat·dt per sample). Hence two bounds: the defaults, and with the
 * inclination switching gains k_sat[0], k_sat[1] set to 0, where only rounding is left.
 */
#define TILT_TOL_STATIC (0.05 * CHECK_DEG)     /* defaults, static sensor */
#define TILT_TOL_MOVING (0.25 * CHECK_DEG)     /* defaults, moving */
#define TILT_TOL_NO_SAT CHECK_TOL(1e-6, 1e-3)  /* rad, k_sat[0] = k_sat[1] = 0 */
#define HEAD_TOL_STATIC (0.5 * CHECK_DEG)      /* |heading difference − φ|, field turned by φ */
#define HEAD_TOL_MOVING (5.0 * CHECK_DEG)

static void test_mag_never_tilts(void) {
    CheckRng rng = check_rng(1005);
    double worst[2][2] = {{0.0, 0.0}, {0.0, 0.0}}; /* [no_sat][moving] */
    double worst_head_err[2] = {0.0, 0.0}, min_head = 1e9;
    int n;
    for (n = 0; n < 32; ++n) {
        const int frame = n % 2;
        const int kind = (n / 2) % 4; /* 0: field turned about the vertical, 1: about a random axis,
                                         2: + body-fixed offset mid-run, 3: field ×1.5 and turned mid-run */
        const int moving = (n / 8) % 2;
        const int no_sat = n >= 16;
        const size_t len = 3000;
        double bias[3], up[3], mref[3], ma[3], mb[3], axis[3], phi, tol;
        CoahrsParams p = ext_params(frame);
        CoahrsObserver oa, ob;
        size_t k;
        int i;
        double d_w = 0.0;
        double head_at_end_of_disturbance = 0.0;
        if (no_sat) {
            /* The direct path only: no switching term on the inclination, and no bias integral:
             * its heading part lets the heading error tilt the estimate once the body turns, and
             * its inclination part takes the earth-frame error into body axes through the
             * estimate's heading, so two runs whose headings differ (the warm-up's heading gain,
             * 1/t, follows each field's noise for the first seconds) learn slightly different
             * biases (3e-6 rad of tilt apart after 5 s). */
            p.k_sat[0] = p.k_sat[1] = COAHRS_R(0.0);
            p.bias_gain_head = COAHRS_R(0.0);
            p.bias_in_motion = 0;
        }
        tol = no_sat ? TILT_TOL_NO_SAT : (moving ? TILT_TOL_MOVING : TILT_TOL_STATIC);
        check_context("never tilts, case %d (%s, kind %d, %s%s)", n, frame_name(frame), kind,
                      moving ? "moving" : "static", no_sat ? ", k_sat incl 0" : "");
        rand_bias(&rng, REST_BIAS, bias);
        make_refs(frame, check_rng_range(&rng, 20.0, 70.0) * CHECK_DEG, up, mref);
        phi = check_rng_range(&rng, 20.0, 120.0) * CHECK_DEG * (check_rng_uniform(&rng) < 0.5 ? -1.0 : 1.0);
        for (i = 0; i < 3; ++i) {
            ma[i] = B_EARTH * mref[i];
        }
        if (kind == 0) {
            rotate_vec_d(up, phi, ma, mb);
        } else if (kind == 1) {
            check_rand_unit_vec_d(&rng, axis);
            rotate_vec_d(axis, phi, ma, mb);
        } else {
            for (i = 0; i < 3; ++i) {
                mb[i] = ma[i];
            }
        }
        {
            const uint64_t seed = 3000u + (uint64_t)n;
            make_motion(&g_mo_a, len, seed, frame, moving ? 3.0 : 1e9, 1.0, bias, ma, 0.0, 0);
            make_motion(&g_mo_b, len, seed, frame, moving ? 3.0 : 1e9, 1.0, bias, mb, 0.0, 0);
        }
        /* the same gyroscope and accelerometer data */
        CHECK_BITWISE_EQ(g_mo_a.gyr, g_mo_b.gyr, len * 3 * sizeof(coahrs_real));
        CHECK_BITWISE_EQ(g_mo_a.acc, g_mo_b.acc, len * 3 * sizeof(coahrs_real));
        if (kind >= 2) {
            for (k = 1000; k < 1600; ++k) {
                coahrs_real *m = g_mo_b.mag + 3 * k;
                if (kind == 2) {
                    m[0] += COAHRS_R(0.4);
                    m[2] -= COAHRS_R(0.3);
                } else {
                    double v[3], r[3];
                    for (i = 0; i < 3; ++i) {
                        v[i] = 1.5 * (double)m[i];
                    }
                    rotate_vec_d(up, phi, v, r); /* turned by φ about a body axis (any axis will do) */
                    check_to_real(r, m, 3);
                }
            }
        }
        CHECK_EQ_INT(coahrs_observer_init(&oa, &p), COAHRS_OK);
        CHECK_EQ_INT(coahrs_observer_init(&ob, &p), COAHRS_OK);
        for (k = 0; k < len; ++k) {
            coahrs_real qa[4], qb[4];
            double d;
            (void)upd(&oa, g_mo_a.gyr + 3 * k, g_mo_a.acc + 3 * k, g_mo_a.mag + 3 * k, g_mo_a.dt[k]);
            (void)upd(&ob, g_mo_b.gyr + 3 * k, g_mo_b.acc + 3 * k, g_mo_b.mag + 3 * k, g_mo_b.dt[k]);
            coahrs_observer_get_quat(&oa, qa);
            coahrs_observer_get_quat(&ob, qb);
            d = incl_diff(qa, qb, up);
            if (!(d <= d_w)) {
                d_w = d;
            }
            if (k == 1599) {
                head_at_end_of_disturbance = check_quat_angle_between(qa, qb);
            }
        }
        CHECK_LE(d_w, tol);
        if (d_w > worst[no_sat][moving]) {
            worst[no_sat][moving] = d_w;
        }
        /* ... while the heading differs: the magnetometer is used, for heading only */
        {
            coahrs_real qa[4], qb[4];
            double head;
            coahrs_observer_get_quat(&oa, qa);
            coahrs_observer_get_quat(&ob, qb);
            head = check_quat_angle_between(qa, qb); /* same inclination: a rotation about the vertical */
            if (kind == 0) {
                /* a field turned by φ about the vertical turns the estimate by φ */
                CHECK_NEAR(head, fabs(phi), moving ? HEAD_TOL_MOVING : HEAD_TOL_STATIC);
                if (fabs(head - fabs(phi)) > worst_head_err[moving]) {
                    worst_head_err[moving] = fabs(head - fabs(phi));
                }
            } else if (kind != 1) {
                /* the disturbance moved the heading while it lasted (mag_disturbed_gain > 0). Checked
                 * at its end, in the moving cases: in the static ones the rest average has taken it
                 * back below 1e-3° by then, within the float build's rounding of two runs (±2e-3°);
                 * 14 s later, with the bias learned at the first rest, the heading correction has
                 * taken it back in the moving ones too (3e-4°) */
                if (moving) {
                    CHECK(head_at_end_of_disturbance > CHECK_TOL(1e-3, 5e-4) * CHECK_DEG);
                }
                if (head_at_end_of_disturbance < min_head) {
                    min_head = head_at_end_of_disturbance;
                }
            }
        }
    }
    check_context("");
    printf("  mag never tilts (32 cases): inclination difference, defaults: static %.4f deg (bound %.3g), moving "
           "%.4f deg (bound %.3g);\n    k_sat[0..1] = 0: static %.3g rad, moving %.3g rad (bound %.0e); heading "
           "difference - field turn: static %.3f deg (bound %.2g), moving %.3f deg (bound %.2g); heading moved by a "
           "disturbance at its end >= %.3f deg\n",
           worst[0][0] / CHECK_DEG, TILT_TOL_STATIC / CHECK_DEG, worst[0][1] / CHECK_DEG, TILT_TOL_MOVING / CHECK_DEG,
           worst[1][0], worst[1][1], (double)TILT_TOL_NO_SAT, worst_head_err[0] / CHECK_DEG,
           HEAD_TOL_STATIC / CHECK_DEG, worst_head_err[1] / CHECK_DEG, HEAD_TOL_MOVING / CHECK_DEG,
           min_head / CHECK_DEG);
}

/* ---------------------------------------------------------------------------------------------
 * 6. 6D (no magnetometer)
 * ------------------------------------------------------------------------------------------- */

#define SIXD_T_S 60.0
#define SIXD_CONV_S 0.1                  /* explicit start 5..80 deg off: inclination error below 1 deg within */
#define SIXD_LATE_S 50.0
/* Inclination error from SIXD_LATE_S on. Float: after the start transient the accelerometer
 * filter's states (2nd-order Butterworth, transposed direct form II, corner ~7e-4 of the sampling
 * rate) can settle on a slightly wrong value in single precision (|state| ~1 % off g, direction
 * ~0.14 deg off in the worst case here, where the double build converges to 0.05 deg). */
#define SIXD_LATE_TOL CHECK_TOL(0.15 * CHECK_DEG, 0.3 * CHECK_DEG)
#define SIXD_CLEAN_TOL (0.2 * CHECK_DEG) /* from data, no bias: inclination error on every sample */
#define SIXD_PEAK_TOL (15.0 * CHECK_DEG) /* any case, after the first convergence (see below) */

static void test_6d(void) {
    CheckRng rng = check_rng(1006);
    const coahrs_real dt = (coahrs_real)DT;
    const int n_samples = (int)(SIXD_T_S * RATE_HZ + 0.5);
    double worst_late = 0.0, worst_t1 = 0.0, worst_clean = 0.0, worst_peak[2] = {0.0, 0.0};
    int n;
    for (n = 0; n < 24; ++n) {
        const int frame = n % 2;
        const int from_data = (n % 4) < 2;
        const int biased = n >= 12;
        double qt[4], up[3], mref[3], bias[3], axis[3], dq[4], qs[4], start;
        coahrs_real gyr[3], acc[3], mag[3], q[4], q0[4];
        CoahrsParams p = ext_params(frame);
        CoahrsObserver obs;
        double late = 0.0, peak = 0.0, t1 = -1.0;
        int k;
        uint32_t all_flags = ~0u;
        start = check_rng_range(&rng, 5.0, 80.0) * CHECK_DEG;
        check_context("6D case %d (%s, %s, start %.1f deg%s)", n, frame_name(frame),
                      from_data ? "from data" : "explicit start", from_data ? 0.0 : start / CHECK_DEG,
                      biased ? ", 0.5 deg/s bias" : "");
        check_rand_quat_d(&rng, qt);
        make_refs(frame, 60.0 * CHECK_DEG, up, mref);
        rand_bias(&rng, biased ? REST_BIAS : 0.0, bias);
        CHECK_EQ_INT(coahrs_observer_init(&obs, &p), COAHRS_OK);
        if (!from_data) {
            check_rand_unit_vec_d(&rng, axis);
            check_quat_axis_angle_d(axis, start, dq);
            check_quat_mul_d(qt, dq, qs);
            check_to_real(qs, q0, 4);
            CHECK_EQ_INT(coahrs_observer_reset(&obs, q0), COAHRS_OK);
        }
        for (k = 0; k < n_samples; ++k) {
            const double t = (double)k * DT;
            uint32_t fl;
            double e;
            gyro_noisy(&rng, bias, gyr);
            sense_noisy(&rng, qt, up, mref, acc, mag);
            fl = upd(&obs, gyr, acc, NULL, dt);
            all_flags &= fl;
            coahrs_observer_get_quat(&obs, q);
            e = incl_error(q, qt, up);
            if (t1 < 0.0 && e < CHECK_DEG) {
                t1 = t;
            }
            if (t1 >= 0.0 && !(e <= peak)) {
                peak = e;
            }
            if (t >= SIXD_LATE_S && !(e <= late)) {
                late = e;
            }
            if (!from_data && k == 0) {
                CHECK(!(fl & COAHRS_FLAG_INITIALISED)); /* an explicit start is kept */
            }
        }
        CHECK(all_flags & COAHRS_FLAG_NO_MAG);
        {
            CoahrsState st;
            coahrs_observer_get_state(&obs, &st);
            CHECK(check_all_finite(st.quat, 4) && check_all_finite(st.bias.gyr, 3) &&
                  check_all_finite(st.acc_filter.quat_gyr, 4) && check_all_finite(st.acc_filter.z, 9) &&
                  check_all_finite(st.last_error, 3));
        }
        CHECK_MSG(t1 >= 0.0 && t1 <= (from_data ? 0.0 : SIXD_CONV_S), "inclination error below 1 deg only at %.2f s",
                  t1);
        CHECK_LE(late, SIXD_LATE_TOL);
        /* After an explicit start far off, the first samples' large error winds the in-motion bias
         * integral up (towards bias_max) before the rest is detected; through the accelerometer
         * filter's gyro-integrated frame that wrong bias tilts the estimate again for a while (up
         * to ~11 deg here) until the rest average unlearns it (bias_rest_tau). */
        CHECK_LE(peak, SIXD_PEAK_TOL);
        if (from_data && !biased) {
            CHECK_LE(peak, SIXD_CLEAN_TOL);
            if (peak > worst_clean) {
                worst_clean = peak;
            }
        }
        if (peak > worst_peak[from_data]) {
            worst_peak[from_data] = peak;
        }
        if (late > worst_late) {
            worst_late = late;
        }
        if (t1 > worst_t1) {
            worst_t1 = t1;
        }
    }
    check_context("");
    printf("  6D (24 cases): time to 1 deg from 5..80 deg off %.2f s (bound %.2g); inclination error from %.0f s on "
           "%.4f deg (bound %.3g);\n    peak after first convergence: from data %.3f deg (no bias: %.3f, bound %.3g), "
           "explicit start %.3f deg (bound %.3g)\n",
           worst_t1, SIXD_CONV_S, SIXD_LATE_S, worst_late / CHECK_DEG, SIXD_LATE_TOL / CHECK_DEG,
           worst_peak[1] / CHECK_DEG, worst_clean / CHECK_DEG, SIXD_CLEAN_TOL / CHECK_DEG, worst_peak[0] / CHECK_DEG,
           SIXD_PEAK_TOL / CHECK_DEG);
}

/* ---------------------------------------------------------------------------------------------
 * 7. Magnetic disturbance flags
 * ------------------------------------------------------------------------------------------- */

#define DIST_FLAG_SAMPLES 3 /* a step beyond the tolerances is flagged within this many samples */
#define RECOVER_SLACK 2     /* the flag clears within this many samples of mag_recover_time */

static void test_mag_disturbance_flags(void) {
    CheckRng rng = check_rng(1007);
    const coahrs_real dt = (coahrs_real)DT;
    int worst_detect = 0, worst_recover_err = 0, worst_new_err = 0;
    int n;
    for (n = 0; n < 24; ++n) {
        const int frame = n % 2;
        const int kind = (n / 2) % 4; /* 0: norm ×1.5, 1: norm ×0.6, 2: dip + (dip tol + 10°), 3: norm ×1.1 (tolerated) */
        const int long_window = n >= 16 && kind != 3; /* longer than mag_new_field_time: adopted */
        double qt[4], up[3], mref[3], m_earth[3], m_dist[3], axis[3], zero3d[3] = {0.0, 0.0, 0.0};
        coahrs_real gyr[3], acc[3], mag[3];
        CoahrsParams p = ext_params(frame);
        CoahrsObserver obs;
        const int k_on = 1000;
        const int window = long_window ? (int)((double)p.mag_new_field_time * RATE_HZ) + 500 : 500;
        const int k_off = k_on + window;
        const int n_samples = k_off + 1000;
        const int recover = (int)((double)p.mag_recover_time * RATE_HZ + 0.5); /* samples */
        const int new_field = (int)((double)p.mag_new_field_time * RATE_HZ + 0.5);
        int k, i, first_flag = -1, last_flag_after = -1, flagged_in_window = 0, flagged_before = 0, k_new = -1;
        check_context("mag flags case %d (%s, kind %d%s)", n, frame_name(frame), kind, long_window ? ", long" : "");
        check_rand_quat_d(&rng, qt);
        make_refs(frame, check_rng_range(&rng, 30.0, 65.0) * CHECK_DEG, up, mref);
        for (i = 0; i < 3; ++i) {
            m_earth[i] = B_EARTH * mref[i];
        }
        if (kind == 2) {
            /* turn the field downwards, 10° beyond the dip tolerance, about the horizontal axis across it */
            const double turn = (double)p.mag_dip_tol + 10.0 * CHECK_DEG;
            double c[3];
            c[0] = up[1] * mref[2] - up[2] * mref[1];
            c[1] = up[2] * mref[0] - up[0] * mref[2];
            c[2] = up[0] * mref[1] - up[1] * mref[0];
            {
                const double nn = sqrt(c[0] * c[0] + c[1] * c[1] + c[2] * c[2]);
                for (i = 0; i < 3; ++i) {
                    axis[i] = c[i] / nn;
                }
            }
            rotate_vec_d(axis, turn, m_earth, m_dist);
            {
                /* check the direction: the dip grew */
                const double s0 = -(up[0] * m_earth[0] + up[1] * m_earth[1] + up[2] * m_earth[2]);
                const double s1 = -(up[0] * m_dist[0] + up[1] * m_dist[1] + up[2] * m_dist[2]);
                if (s1 < s0) {
                    rotate_vec_d(axis, -turn, m_earth, m_dist);
                }
            }
        } else {
            const double f = kind == 0 ? 1.5 : (kind == 1 ? 0.6 : 1.1);
            for (i = 0; i < 3; ++i) {
                m_dist[i] = f * m_earth[i];
            }
        }
        CHECK_EQ_INT(coahrs_observer_init(&obs, &p), COAHRS_OK);
        for (k = 0; k < n_samples; ++k) {
            const int in_window = k >= k_on && k < k_off;
            uint32_t fl;
            gyro_noisy(&rng, zero3d, gyr);
            sense_noisy(&rng, qt, up, in_window ? m_dist : m_earth, acc, mag);
            fl = upd(&obs, gyr, acc, mag, dt);
            if (fl & COAHRS_FLAG_MAG_NEW_FIELD) {
                CHECK_MSG(k_new < 0, "second MAG_NEW_FIELD at sample %d", k);
                k_new = k;
            }
            if (fl & COAHRS_FLAG_MAG_DISTURBED) {
                if (k < k_on) {
                    flagged_before = 1;
                } else if (first_flag < 0) {
                    first_flag = k;
                }
                if (in_window) {
                    ++flagged_in_window;
                } else if (k >= k_off) {
                    last_flag_after = k;
                }
            }
        }
        CHECK(!flagged_before); /* a clean field is never flagged */
        if (kind == 3) {
            /* 10 % is within mag_norm_tol (24 %): not a disturbance */
            CHECK_EQ_INT(first_flag, -1);
            CHECK_EQ_INT(k_new, -1);
            continue;
        }
        CHECK_MSG(first_flag >= k_on && first_flag < k_on + DIST_FLAG_SAMPLES, "first flagged %d samples after the step",
                  first_flag - k_on);
        if (first_flag - k_on > worst_detect) {
            worst_detect = first_flag - k_on;
        }
        if (!long_window) {
            /* flagged on every sample of the window, never adopted (window < mag_new_field_time) */
            CHECK_EQ_INT(flagged_in_window, window);
            CHECK_EQ_INT(k_new, -1);
            /* back to the reference field: flagged while recovering, clear after mag_recover_time */
            {
                const int cleared_after = last_flag_after + 1 - k_off; /* samples of clean field flagged */
                CHECK_MSG(abs(cleared_after - recover) <= RECOVER_SLACK,
                          "flag cleared %d samples after the field returned, mag_recover_time = %d samples",
                          cleared_after, recover);
                if (abs(cleared_after - recover) > worst_recover_err) {
                    worst_recover_err = abs(cleared_after - recover);
                }
            }
        } else {
            /* a lasting, self-consistent field becomes the reference after mag_new_field_time */
            CHECK_MSG(k_new >= 0 && abs(k_new - k_on + 1 - new_field) <= RECOVER_SLACK,
                      "new field accepted %d samples after the step, mag_new_field_time = %d samples", k_new - k_on + 1,
                      new_field);
            if (k_new >= 0 && abs(k_new - k_on + 1 - new_field) > worst_new_err) {
                worst_new_err = abs(k_new - k_on + 1 - new_field);
            }
            /* flagged up to that sample, not after it; the old field is then a disturbance again */
            CHECK_EQ_INT(flagged_in_window, k_new - k_on + 1);
            CHECK(last_flag_after >= k_off);
        }
    }
    check_context("");
    printf("  mag flags (24 cases): flagged %d samples after the step (bound < %d); recovery off by %d samples of "
           "mag_recover_time = %.4g s (bound %d); new field off by %d samples of %.3g s (bound %d)\n",
           worst_detect, DIST_FLAG_SAMPLES, worst_recover_err, (double)coahrs_params_extended_default.mag_recover_time,
           RECOVER_SLACK, worst_new_err, (double)coahrs_params_extended_default.mag_new_field_time, RECOVER_SLACK);
}

/* ---------------------------------------------------------------------------------------------
 * 8. The paper variant ignores every extended field
 * ------------------------------------------------------------------------------------------- */

static void test_paper_unaffected(void) {
    CheckRng rng = check_rng(1008);
    int variant;
    for (variant = 0; variant < 4; ++variant) {
        const int frame = variant % 2;
        const int use_mag = variant < 2;
        const size_t n = 4000;
        double bias[3], up[3], mref[3], m_earth[3];
        CoahrsParams p = coahrs_params_default;
        CoahrsParams pe;
        CoahrsObserver a, b;
        CoahrsState sa, sb, s0;
        size_t k;
        int i;
        uint32_t seen = 0;
        check_context("paper unaffected, variant %d (%s, %s)", variant, frame_name(frame), use_mag ? "9D" : "6D");
        CHECK_EQ_INT(p.variant, COAHRS_VARIANT_PAPER);
        p.frame = frame ? COAHRS_FRAME_ENU : COAHRS_FRAME_NED;
        /* every extended field changed to another valid value */
        pe = p;
        pe.acc_filter_tau = (coahrs_real)check_rng_range(&rng, 0.0, 5.0);
        pe.acc_rejection = 1;
        pe.acc_rejection_norm = COAHRS_R(0.01);
        pe.acc_rejection_gyr = COAHRS_R(0.1);
        pe.bias_at_rest = 1;
        pe.rest_gyr_th = COAHRS_R(1.0);
        pe.rest_acc_th = COAHRS_R(1.0);
        pe.rest_min_time = COAHRS_R(0.0);
        pe.rest_filter_tau = COAHRS_R(0.1);
        pe.bias_rest_tau = COAHRS_R(0.1);
        pe.bias_in_motion = 1;
        pe.bias_gain = COAHRS_R(50.0);
        pe.bias_max = COAHRS_R(10.0);
        pe.mag_rejection = 1;
        pe.mag_norm_tol = COAHRS_R(1e-5);
        pe.mag_dip_tol = COAHRS_R(1e-5);
        pe.mag_ref_tau = COAHRS_R(0.01);
        pe.mag_disturbed_gain = COAHRS_R(0.0);
        pe.mag_recover_time = COAHRS_R(100.0);
        pe.mag_new_field_time = COAHRS_R(0.1);
        CHECK_EQ_INT(coahrs_params_check(&pe).status, COAHRS_OK);
        rand_bias(&rng, 1.0 * CHECK_DEG, bias);
        make_refs(frame, 60.0 * CHECK_DEG, up, mref);
        for (i = 0; i < 3; ++i) {
            m_earth[i] = B_EARTH * mref[i];
        }
        make_motion(&g_mo_a, n, 4000u + (uint64_t)variant, frame, 10.0, 1.5, bias, m_earth, 0.05, 1);
        disturb_motion(&g_mo_a);
        CHECK_EQ_INT(coahrs_observer_init(&a, &p), COAHRS_OK);
        CHECK_EQ_INT(coahrs_observer_init(&b, &pe), COAHRS_OK);
        coahrs_observer_get_state(&a, &s0);
        CHECK_EQ_INT(coahrs_observer_update_batch_bias(&a, g_mo_a.gyr, g_mo_a.acc, use_mag ? g_mo_a.mag : NULL,
                                                       g_mo_a.dt, COAHRS_R(0.01), n, g_q_ref, g_f_ref, g_b_ref),
                     COAHRS_OK);
        for (k = 0; k < n; ++k) {
            g_f_out[k] = upd(&b, g_mo_a.gyr + 3 * k, g_mo_a.acc + 3 * k, use_mag ? g_mo_a.mag + 3 * k : NULL,
                             g_mo_a.dt[k]);
            coahrs_observer_get_quat(&b, g_q_out + 4 * k);
            coahrs_observer_get_bias(&b, g_b_out + 3 * k);
            check_unit(g_q_ref + 4 * k);
            seen |= g_f_ref[k] | g_f_out[k];
        }
        /* identical output whatever the extended fields */
        CHECK_BITWISE_EQ(g_q_out, g_q_ref, n * 4 * sizeof(coahrs_real));
        CHECK_BITWISE_EQ(g_f_out, g_f_ref, n * sizeof(uint32_t));
        /* the bias is zero on every sample (the gyro has a 1 deg/s bias and 10 s of rest) */
        {
            int all_zero = 1;
            for (k = 0; k < 3 * n; ++k) {
                all_zero &= g_b_ref[k] == COAHRS_R(0.0) && g_b_out[k] == COAHRS_R(0.0);
            }
            CHECK(all_zero);
        }
        /* no extended flag, and the extended state is left as reset made it */
        CHECK_EQ_INT(seen & (COAHRS_FLAG_REST | COAHRS_FLAG_ACC_DISTURBED | COAHRS_FLAG_MAG_DISTURBED |
                             COAHRS_FLAG_MAG_NEW_FIELD),
                     0);
        coahrs_observer_get_state(&a, &sa);
        coahrs_observer_get_state(&b, &sb);
#define SAME_AS_RESET(st, f) CHECK(memcmp(&(st).f, &s0.f, sizeof s0.f) == 0)
        /* each extension's state, whole */
        SAME_AS_RESET(sa, bias);
        SAME_AS_RESET(sa, acc_filter);
        SAME_AS_RESET(sa, rest);
        SAME_AS_RESET(sa, mag_monitor);
        SAME_AS_RESET(sa, hard_iron);
        {   /* (the bias filter's start depends on bias_max, which pe sets) */
            CoahrsBias rb;
            coahrs_bias_reset(&rb, &pe);
            CHECK(memcmp(&sb.bias, &rb, sizeof rb) == 0);
        }
        SAME_AS_RESET(sb, rest);
        SAME_AS_RESET(sb, mag_monitor);
#undef SAME_AS_RESET
        /* and the paper run is not the extended run (the comparison above can fail) */
        {
            CoahrsObserver e;
            CoahrsParams px = p;
            px.variant = COAHRS_VARIANT_EXTENDED;
            CHECK_EQ_INT(coahrs_observer_init(&e, &px), COAHRS_OK);
            CHECK_EQ_INT(coahrs_observer_update_batch_bias(&e, g_mo_a.gyr, g_mo_a.acc, use_mag ? g_mo_a.mag : NULL,
                                                           g_mo_a.dt, COAHRS_R(0.01), n, g_q_out, NULL, g_b_out),
                         COAHRS_OK);
            CHECK(memcmp(g_q_out, g_q_ref, n * 4 * sizeof(coahrs_real)) != 0);
            CHECK(g_b_out[3 * (n - 1)] != COAHRS_R(0.0));
        }
    }
    check_context("");
}

/* The state and the coefficients it remembers per dt: free of NaN and Inf where they must be. */
static void check_state_finite(const CoahrsObserver *obs) {
    const CoahrsState *st = &obs->state;
    const CoahrsCoeffs *c = &obs->coeffs;
    CHECK(check_all_finite(st->quat, 4));
    CHECK(check_all_finite(st->last_error, 3));
    CHECK(check_all_finite(st->acc_filter.coef, 5));
    CHECK(check_all_finite(&st->acc_filter.dt, 1));
    CHECK(check_all_finite(&st->acc_elapsed, 1) && check_all_finite(&st->mag_elapsed, 1));
    CHECK(check_all_finite(&st->acc_interval, 1) && check_all_finite(&st->mag_interval, 1));
    CHECK(check_all_finite(c->k_sat_dt, 3) && check_all_finite(c->k_lin_dt, 3));
    CHECK(check_all_finite(c->inv_rho_dt, 3) && check_all_finite(c->gain_dt, 3));
}

/* Huge time steps with no gap limit (max_dt 0), as fuzzing found them: after every sample the state
 * and the remembered coefficients are finite, and ordinary samples after them are estimated.
 * Regressions of core/fuzz/regressions/extended_huge_dt_acc_filter_nan_double (the accelerometer
 * filter's coefficients from tan of a huge argument: tan(Inf) or a huge tan squared, NaN) and of
 * its sibling, a sensor's interval summed past the largest coahrs_real (then k·dt of a zero gain
 * is 0·Inf). */
static void test_huge_steps(void) {
    const coahrs_real huge[3] = {COAHRS_R(1e30), COAHRS_REAL_MAX / COAHRS_R(4.0), COAHRS_REAL_MAX};
    const coahrs_real gyr[3] = {COAHRS_R(0.0), COAHRS_R(0.0), COAHRS_R(0.0)};
    const coahrs_real acc[3] = {COAHRS_R(0.0), COAHRS_R(0.0), COAHRS_R(9.81)};
    const coahrs_real mag[3] = {COAHRS_R(0.2), COAHRS_R(0.0), COAHRS_R(0.4)};
    const coahrs_real none[3] = {(coahrs_real)NAN, (coahrs_real)NAN, (coahrs_real)NAN};
    int variant, zero_gains, h, j;
    for (variant = 0; variant < 2; ++variant) {
        for (zero_gains = 0; zero_gains < 2; ++zero_gains) {
            for (h = 0; h < 3; ++h) {
                CoahrsParams p = variant ? coahrs_params_extended_default : coahrs_params_default;
                CoahrsObserver obs;
                CoahrsState st;
                check_context("huge steps: %s, %s gains, dt %g", variant ? "extended" : "paper",
                              zero_gains ? "zero" : "default", (double)huge[h]);
                p.max_dt = COAHRS_R(0.0);
                if (zero_gains) {
                    for (j = 0; j < 3; ++j) {
                        p.k_sat[j] = COAHRS_R(0.0);
                        p.k_lin[j] = COAHRS_R(0.0);
                    }
                }
                CHECK_EQ_INT(coahrs_observer_init(&obs, &p), COAHRS_OK);
                (void)upd(&obs, gyr, acc, mag, COAHRS_R(0.01));
                (void)upd(&obs, gyr, acc, mag, huge[h]); /* one huge step with every sensor */
                check_state_finite(&obs);
                for (j = 0; j < 4; ++j) { /* huge steps without accelerometer and magnetometer */
                    (void)upd(&obs, gyr, none, NULL, huge[h]);
                    check_state_finite(&obs);
                }
                (void)upd(&obs, gyr, acc, mag, COAHRS_R(0.01)); /* the first sample after them */
                check_state_finite(&obs);
                /* the state restores into a fresh observer (the restore recomputes the filter's coefficients) */
                coahrs_observer_get_state(&obs, &st);
                CHECK_EQ_INT(coahrs_observer_init(&obs, &p), COAHRS_OK);
                coahrs_observer_set_state(&obs, &st);
                check_state_finite(&obs);
                for (j = 0; j < 50; ++j) {
                    (void)upd(&obs, gyr, acc, mag, COAHRS_R(0.01));
                }
                check_state_finite(&obs);
            }
        }
    }
    check_context("");
}

/* A subnormal acc_filter_tau (valid): the filter's corner frequency √2/(2πτ) would overflow;
 * the coefficients stay finite on every sample (core/fuzz/regressions/extended_acc_filter_tiny_tau_nan_*). */
static void test_tiny_filter_tau(void) {
    /* the smallest subnormal of the precision, and a larger subnormal */
    const coahrs_real taus[2] = {(coahrs_real)(CHECK_IS_FLOAT ? 1.401298464324817e-45 : 4.9406564584124654e-324),
                                 (coahrs_real)(CHECK_IS_FLOAT ? (double)FLT_MIN : DBL_MIN) / COAHRS_R(64.0)};
    const coahrs_real gyr[3] = {COAHRS_R(0.0), COAHRS_R(0.01), COAHRS_R(0.0)};
    const coahrs_real acc[3] = {COAHRS_R(0.0), COAHRS_R(0.0), COAHRS_R(9.81)};
    const coahrs_real mag[3] = {COAHRS_R(0.2), COAHRS_R(0.0), COAHRS_R(0.4)};
    int t, k;
    for (t = 0; t < 2; ++t) {
        CoahrsParams p = coahrs_params_extended_default;
        CoahrsObserver obs;
        check_context("acc_filter_tau %g s", (double)taus[t]);
        p.acc_filter_tau = taus[t];
        CHECK(taus[t] > COAHRS_R(0.0));
        CHECK_EQ_INT(coahrs_observer_init(&obs, &p), COAHRS_OK);
        for (k = 0; k < 20; ++k) {
            (void)upd(&obs, gyr, acc, mag, COAHRS_R(0.01) * (coahrs_real)(1 + k % 3));
            check_state_finite(&obs);
        }
    }
    check_context("");
}

int main(void) {
    test_huge_steps();
    test_tiny_filter_tau();
    test_bias_at_rest();
    test_bias_max();
    test_reset();
    test_state_and_batch();
    test_mag_never_tilts();
    test_6d();
    test_mag_disturbance_flags();
    test_paper_unaffected();
    CHECK_LE(g_worst_norm, NORM_TOL);
    printf("  unit norm: worst | |q| - 1 | = %.3g over %ld samples (bound %.0e)\n", g_worst_norm, g_norm_samples,
           (double)NORM_TOL);
    return check_report("test_extended");
}
