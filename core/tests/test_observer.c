/**
 * Unit tests of the complementary observer (coahrs/observer.h), built for both precisions:
 * parameter checking, initialisation from data, convergence from far away, the linear crossover
 * rate, batch = repeated update (bit for bit), state save/restore (bit for bit), unit output,
 * robustness to NaN/zero/huge inputs with the documented flags, mounting rotations.
 * Sensor data are simulated noise-free (or with deterministic pseudo-noise) in double.
 */
#include <math.h>
#include <stdio.h>
#include <string.h>

#include "check.h"
#include "coahrs/observer.h"
#include "coahrs/quaternion.h"

#define EPS ((double)COAHRS_EPS)
#define N_DYN 3000

/* ---------------------------------------------------------------------------------------------
 * Simulation
 * ------------------------------------------------------------------------------------------- */

static void make_refs(int frame, double theta, double acc_ref[3], double mag_ref[3]) {
    if (frame == COAHRS_FRAME_NED) {
        acc_ref[0] = 0.0;
        acc_ref[1] = 0.0;
        acc_ref[2] = -1.0;
        mag_ref[0] = cos(theta);
        mag_ref[1] = 0.0;
        mag_ref[2] = sin(theta);
    } else {
        acc_ref[0] = 0.0;
        acc_ref[1] = 0.0;
        acc_ref[2] = 1.0;
        mag_ref[0] = 0.0;
        mag_ref[1] = cos(theta);
        mag_ref[2] = -sin(theta);
    }
}

/** Readings of a sensor at attitude q (double): acc = 9.81 R(q)ᵀ acc_ref, mag = 0.5 R(q)ᵀ mag_ref. */
static void sense(const double q[4], const double acc_ref[3], const double mag_ref[3], coahrs_real acc[3],
                  coahrs_real mag[3]) {
    double m[9], a[3], h[3];
    int i;
    check_quat_to_matrix_d(q, m);
    check_mat_t_vec_d(m, acc_ref, a);
    check_mat_t_vec_d(m, mag_ref, h);
    for (i = 0; i < 3; ++i) {
        acc[i] = (coahrs_real)(9.81 * a[i]);
        mag[i] = (coahrs_real)(0.5 * h[i]);
    }
}

/** A recorded motion: n samples of gyr/acc/mag/dt (row-major) and the true attitude. */
typedef struct {
    size_t n;
    coahrs_real gyr[N_DYN * 3];
    coahrs_real acc[N_DYN * 3];
    coahrs_real mag[N_DYN * 3];
    coahrs_real dt[N_DYN];
    double truth[N_DYN * 4];
} Motion;

static Motion g_motion;
static Motion g_motion_mounted;

/**
 * Random smooth motion: the body rate changes every 50 samples (up to 3 rad/s per axis), dt jitters
 * around 10 ms, small pseudo-noise on every sensor, linear-acceleration bursts, and (if `defects`)
 * a few bad samples: NaN/zero accelerometer, NaN/zero/absent magnetometer, NaN gyroscope, bad dt.
 */
static void make_motion(Motion *mo, size_t n, uint64_t seed, int frame, int defects) {
    CheckRng rng = check_rng(seed);
    double acc_ref[3], mag_ref[3], q[4], w[3] = {0.0, 0.0, 0.0};
    size_t k;
    int i;
    make_refs(frame, 60.0 * CHECK_DEG, acc_ref, mag_ref);
    check_rand_quat_d(&rng, q);
    mo->n = n;
    for (k = 0; k < n; ++k) {
        double dt = 0.01 * (1.0 + 0.2 * check_rng_range(&rng, -1.0, 1.0));
        coahrs_real acc[3], mag[3];
        if (k % 50 == 0) {
            for (i = 0; i < 3; ++i) {
                w[i] = check_rng_range(&rng, -3.0, 3.0);
            }
        }
        sense(q, acc_ref, mag_ref, acc, mag);
        for (i = 0; i < 3; ++i) {
            mo->gyr[3 * k + (size_t)i] = (coahrs_real)(w[i] + 0.01 * check_rng_normal(&rng));
            mo->acc[3 * k + (size_t)i] = (coahrs_real)((double)acc[i] + 0.05 * check_rng_normal(&rng) +
                                                       ((k / 100) % 7 == 3 ? 0.5 : 0.0));
            mo->mag[3 * k + (size_t)i] = (coahrs_real)((double)mag[i] + 0.005 * check_rng_normal(&rng));
        }
        mo->dt[k] = (coahrs_real)dt;
        for (i = 0; i < 4; ++i) {
            mo->truth[4 * k + (size_t)i] = q[i];
        }
        if (defects && k > 0) {
            switch (k % 97) {
            case 11: mo->acc[3 * k + 1] = (coahrs_real)NAN; break;
            case 23: mo->acc[3 * k] = mo->acc[3 * k + 1] = mo->acc[3 * k + 2] = COAHRS_R(0.0); break;
            case 37: mo->mag[3 * k + 2] = (coahrs_real)NAN; break;
            case 41: mo->mag[3 * k] = mo->mag[3 * k + 1] = mo->mag[3 * k + 2] = COAHRS_R(0.0); break;
            case 53: mo->gyr[3 * k] = (coahrs_real)INFINITY; break;
            case 61: mo->dt[k] = COAHRS_R(0.0); break;
            case 67: mo->dt[k] = (coahrs_real)NAN; break;
            case 71: mo->dt[k] = COAHRS_R(-0.01); break;
            default: break;
            }
        }
        /* integrate the true attitude with the rate held over dt (the observer's own model) */
        check_quat_integrate_d(q, w, dt);
    }
}

static CoahrsParams params_for(int frame) {
    CoahrsParams p = coahrs_params_default;
    p.frame = frame ? COAHRS_FRAME_ENU : COAHRS_FRAME_NED;
    return p;
}

/** Field-by-field bitwise comparison of two states (the struct may contain padding). */
static int state_equal(const CoahrsState *a, const CoahrsState *b) {
    return memcmp(a->quat, b->quat, sizeof a->quat) == 0 && memcmp(a->mag_ref, b->mag_ref, sizeof a->mag_ref) == 0 &&
           a->initialised == b->initialised && a->mag_ref_set == b->mag_ref_set &&
           memcmp(a->last_error, b->last_error, sizeof a->last_error) == 0 && a->last_flags == b->last_flags;
}

/** The whole state is finite and the attitude is a unit quaternion. */
static int state_finite_unit(const CoahrsObserver *obs) {
    coahrs_real q[4];
    CoahrsState st;
    coahrs_observer_get_quat(obs, q);
    coahrs_observer_get_state(obs, &st);
    return check_all_finite(q, 4) && fabs(check_quat_norm_d(q) - 1.0) <= 8.0 * EPS &&
           check_all_finite(st.quat, 4) && check_all_finite(st.mag_ref, 3) && check_all_finite(st.last_error, 3);
}

/** Angle (rad) between the measured specific force rotated to earth, R(q) f̂, and acc_ref. */
static double tilt_error(const coahrs_real q[4], const coahrs_real acc[3], const double acc_ref[3]) {
    coahrs_real fh[3], fn[3];
    double c[3], d;
    (void)coahrs_vec_normalize(acc, fh);
    coahrs_quat_rotate(q, fh, fn);
    c[0] = (double)fn[1] * acc_ref[2] - (double)fn[2] * acc_ref[1];
    c[1] = (double)fn[2] * acc_ref[0] - (double)fn[0] * acc_ref[2];
    c[2] = (double)fn[0] * acc_ref[1] - (double)fn[1] * acc_ref[0];
    d = (double)fn[0] * acc_ref[0] + (double)fn[1] * acc_ref[1] + (double)fn[2] * acc_ref[2];
    return atan2(sqrt(c[0] * c[0] + c[1] * c[1] + c[2] * c[2]), d);
}

/* ---------------------------------------------------------------------------------------------
 * Parameters
 * ------------------------------------------------------------------------------------------- */

typedef void (*ParamMutator)(CoahrsParams *p, double v);

static void set_frame(CoahrsParams *p, double v) { p->frame = (CoahrsFrame)(int)v; }
static void set_k_sat0(CoahrsParams *p, double v) { p->k_sat[0] = (coahrs_real)v; }
static void set_k_sat1(CoahrsParams *p, double v) { p->k_sat[1] = (coahrs_real)v; }
static void set_k_sat2(CoahrsParams *p, double v) { p->k_sat[2] = (coahrs_real)v; }
static void set_k_lin0(CoahrsParams *p, double v) { p->k_lin[0] = (coahrs_real)v; }
static void set_k_lin1(CoahrsParams *p, double v) { p->k_lin[1] = (coahrs_real)v; }
static void set_k_lin2(CoahrsParams *p, double v) { p->k_lin[2] = (coahrs_real)v; }
static void set_rho(CoahrsParams *p, double v) { p->boundary_layer = (coahrs_real)v; }
static void set_lambda(CoahrsParams *p, double v) { p->lma_lambda = (coahrs_real)v; }
static void set_alpha(CoahrsParams *p, double v) { p->lma_alpha = (coahrs_real)v; }
static void set_iter(CoahrsParams *p, double v) { p->lma_iterations = (int)v; }
static void set_weight(CoahrsParams *p, double v) { p->mag_weight = (coahrs_real)v; }
static void set_incl(CoahrsParams *p, double v) { p->mag_inclination = (coahrs_real)v; }
static void set_from_data(CoahrsParams *p, double v) { p->mag_inclination_from_data = (int)v; }
/* Mounting matrices: v selects a defect (0: 2·I, 1: zero, 2: reflection, 3: NaN entry, 4: shear). */
static void bad_mount(coahrs_real m[9], double v) {
    int i;
    for (i = 0; i < 9; ++i) {
        m[i] = (i % 4 == 0) ? COAHRS_R(1.0) : COAHRS_R(0.0);
    }
    switch ((int)v) {
    case 0: m[0] = m[4] = m[8] = COAHRS_R(2.0); break;
    case 1: m[0] = m[4] = m[8] = COAHRS_R(0.0); break;
    case 2: m[8] = COAHRS_R(-1.0); break;
    case 3: m[4] = (coahrs_real)NAN; break;
    default: m[1] = COAHRS_R(0.1); break;
    }
}
static void set_mount_gyr(CoahrsParams *p, double v) { bad_mount(p->mount_gyr, v); }
static void set_mount_acc(CoahrsParams *p, double v) { bad_mount(p->mount_acc, v); }
static void set_mount_mag(CoahrsParams *p, double v) { bad_mount(p->mount_mag, v); }

typedef struct {
    const char *field; /* expected (sub)string of CoahrsParamCheck.name */
    ParamMutator set;
    int is_mount;      /* the reported value is a defect measure, not the field's value */
    int n_bad;
    double bad[5];
    int n_good;
    double good[4];
} ParamCase;

static void test_params_check(void) {
    const double nan = (double)NAN;
    const ParamCase cases[] = {
        {"frame", set_frame, 0, 2, {2.0, -1.0}, 2, {0.0, 1.0}},
        {"k_sat", set_k_sat0, 0, 2, {-1.0, nan}, 2, {0.0, 5.0}},
        {"k_sat", set_k_sat1, 0, 2, {-1e-3, nan}, 1, {0.0}},
        {"k_sat", set_k_sat2, 0, 2, {-1.0, nan}, 1, {0.0}},
        {"k_lin", set_k_lin0, 0, 2, {-1.0, nan}, 2, {0.0, 5.0}},
        {"k_lin", set_k_lin1, 0, 2, {-1e-3, nan}, 1, {0.0}},
        {"k_lin", set_k_lin2, 0, 2, {-1.0, nan}, 1, {0.0}},
        {"boundary_layer", set_rho, 0, 3, {0.0, -0.1, nan}, 2, {0.01, 0.5}},
        {"lma_lambda", set_lambda, 0, 3, {0.0, -0.01, nan}, 2, {0.01, 0.1}},
        {"lma_alpha", set_alpha, 0, 4, {0.0, -0.5, 1.5, nan}, 2, {0.5, 1.0}},
        {"lma_iterations", set_iter, 0, 2, {0.0, -3.0}, 2, {1.0, 5.0}},
        {"mag_weight", set_weight, 0, 2, {-0.1, nan}, 2, {0.0, 2.0}},
        {"mag_inclination", set_incl, 0, 3, {2.0, -2.0, nan}, 3, {1.5, -1.5, 0.0}},
        {"mag_inclination_from_data", set_from_data, 0, 2, {2.0, -1.0}, 2, {0.0, 1.0}},
        {"mount_gyr", set_mount_gyr, 1, 5, {0, 1, 2, 3, 4}, 0, {0}},
        {"mount_acc", set_mount_acc, 1, 5, {0, 1, 2, 3, 4}, 0, {0}},
        {"mount_mag", set_mount_mag, 1, 5, {0, 1, 2, 3, 4}, 0, {0}},
    };
    const size_t n_cases = sizeof cases / sizeof cases[0];
    size_t c;
    int j;
    {
        CoahrsParamCheck r = coahrs_params_check(&coahrs_params_default);
        CHECK_EQ_INT(r.status, COAHRS_OK);
        CHECK(r.name == NULL);
    }
    for (c = 0; c < n_cases; ++c) {
        for (j = 0; j < cases[c].n_bad; ++j) {
            CoahrsParams p = coahrs_params_default;
            CoahrsParamCheck r;
            CoahrsObserver obs, before;
            const double v = cases[c].bad[j];
            int rc;
            check_context("bad %s = %g", cases[c].field, v);
            cases[c].set(&p, v);
            r = coahrs_params_check(&p);
            CHECK_EQ_INT(r.status, COAHRS_ERR_PARAM);
            CHECK_MSG(r.name != NULL && strstr(r.name, cases[c].field) != NULL, "reported name '%s'",
                      r.name ? r.name : "(null)");
            CHECK_MSG(r.min <= r.max, "range [%g, %g]", r.min, r.max);
            CHECK_MSG(!(r.value >= r.min && r.value <= r.max), "value %g reported inside [%g, %g]", r.value, r.min,
                      r.max);
            if (!cases[c].is_mount) {
                CHECK_MSG((isnan(v) && isnan(r.value)) || r.value == (double)(coahrs_real)v,
                          "reported value %g, set %g", r.value, v);
            }
            /* init and set_params refuse them and leave the observer as it was */
            memset(&obs, 0x5a, sizeof obs);
            before = obs;
            rc = coahrs_observer_init(&obs, &p);
            CHECK_EQ_INT(rc, COAHRS_ERR_PARAM);
            CHECK(memcmp(&obs, &before, sizeof obs) == 0);
            CHECK_EQ_INT(coahrs_observer_init(&obs, NULL), COAHRS_OK);
            before = obs;
            CHECK_EQ_INT(coahrs_observer_set_params(&obs, &p), COAHRS_ERR_PARAM);
            CHECK(memcmp(&obs, &before, sizeof obs) == 0);
        }
        for (j = 0; j < cases[c].n_good; ++j) {
            CoahrsParams p = coahrs_params_default;
            CoahrsParamCheck r;
            CoahrsObserver obs;
            check_context("good %s = %g", cases[c].field, cases[c].good[j]);
            cases[c].set(&p, cases[c].good[j]);
            r = coahrs_params_check(&p);
            CHECK_MSG(r.status == COAHRS_OK, "rejected as '%s' (value %g, range [%g, %g])", r.name ? r.name : "?",
                      r.value, r.min, r.max);
            CHECK_EQ_INT(coahrs_observer_init(&obs, &p), COAHRS_OK);
        }
    }
    check_context("");
    /* a proper (non-identity) rotation is a valid mounting */
    {
        CoahrsParams p = coahrs_params_default;
        const double qd[4] = {0.5, 0.5, -0.5, 0.5};
        double m[9];
        check_quat_to_matrix_d(qd, m);
        check_to_real(m, p.mount_acc, 9);
        CHECK_EQ_INT(coahrs_params_check(&p).status, COAHRS_OK);
    }
    CHECK(coahrs_params_check(NULL).status != COAHRS_OK);
    CHECK_EQ_INT(coahrs_observer_init(NULL, NULL), COAHRS_ERR_NULL);
    CHECK_EQ_INT(coahrs_observer_set_params(NULL, NULL), COAHRS_ERR_NULL);
    CHECK_EQ_INT(coahrs_observer_reset(NULL, NULL), COAHRS_ERR_NULL);
}

static void test_crossover(void) {
    CHECK_NEAR(coahrs_crossover_rad_s(COAHRS_R(1.0), COAHRS_R(2.0), COAHRS_R(0.5)), 4.0, 4.0 * EPS);
    CHECK_NEAR(coahrs_crossover_rad_s(COAHRS_R(0.02), COAHRS_R(0.5), COAHRS_R(0.01)), 2.5, 8.0 * EPS);
    CHECK_NEAR(coahrs_crossover_rad_s(COAHRS_R(0.0), COAHRS_R(0.0), COAHRS_R(0.1)), 0.0, 0.0);
    CHECK_NEAR(coahrs_crossover_rad_s(COAHRS_R(0.0), COAHRS_R(3.0), COAHRS_R(0.1)), 3.0, 0.0);
}

/* ---------------------------------------------------------------------------------------------
 * Initialisation and convergence
 * ------------------------------------------------------------------------------------------- */

static void test_init_from_data(void) {
    CheckRng rng = check_rng(21);
    const coahrs_real zero3[3] = {COAHRS_R(0.0), COAHRS_R(0.0), COAHRS_R(0.0)};
    int n;
    for (n = 0; n < 400; ++n) {
        const int frame = n % 2;
        const int mode = (n / 2) % 4; /* 0: θ learned, 1: θ given, 2: no magnetometer, 3: after bad samples */
        double qt[4], acc_ref[3], mag_ref[3];
        const double theta = check_rng_range(&rng, -80.0, 80.0) * CHECK_DEG;
        coahrs_real acc[3], mag[3], q[4], qtr[4];
        CoahrsParams p = params_for(frame);
        CoahrsObserver obs;
        uint32_t fl;
        check_context("init case %d (%s, mode %d)", n, frame ? "ENU" : "NED", mode);
        check_rand_quat_d(&rng, qt);
        check_to_real(qt, qtr, 4);
        make_refs(frame, theta, acc_ref, mag_ref);
        sense(qt, acc_ref, mag_ref, acc, mag);
        if (mode == 1) {
            p.mag_inclination_from_data = 0;
            p.mag_inclination = (coahrs_real)theta;
        }
        CHECK_EQ_INT(coahrs_observer_init(&obs, &p), COAHRS_OK);
        if (mode == 3) {
            /* without a usable accelerometer there is nothing to initialise from */
            coahrs_real acc_nan[3];
            acc_nan[0] = acc[0];
            acc_nan[1] = (coahrs_real)NAN;
            acc_nan[2] = acc[2];
            fl = coahrs_observer_update(&obs, zero3, zero3, mag, COAHRS_R(0.01));
            CHECK(fl & COAHRS_FLAG_UNINITIALISED);
            CHECK(fl & COAHRS_FLAG_NO_ACC);
            CHECK(!(fl & COAHRS_FLAG_INITIALISED));
            fl = coahrs_observer_update(&obs, zero3, acc_nan, mag, COAHRS_R(0.01));
            CHECK(fl & COAHRS_FLAG_UNINITIALISED);
            CHECK(fl & COAHRS_FLAG_NO_ACC);
            CHECK(state_finite_unit(&obs));
            CHECK_EQ_INT(coahrs_observer_diagnostics(&obs).flags, fl);
        }
        fl = coahrs_observer_update(&obs, zero3, acc, mode == 2 ? NULL : mag, COAHRS_R(0.01));
        CHECK_MSG(fl & COAHRS_FLAG_INITIALISED, "flags 0x%x", (unsigned)fl);
        CHECK(!(fl & COAHRS_FLAG_UNINITIALISED));
        CHECK(!(fl & COAHRS_FLAG_NO_ACC));
        CHECK_EQ_INT(coahrs_observer_diagnostics(&obs).flags, fl);
        coahrs_observer_get_quat(&obs, q);
        CHECK(state_finite_unit(&obs));
        if (mode == 2) {
            /* gravity only: the tilt is right */
            CHECK(fl & COAHRS_FLAG_NO_MAG);
            CHECK_LE(tilt_error(q, acc, acc_ref), CHECK_TOL(1e-12, 2e-6));
        } else {
            CHECK(!(fl & COAHRS_FLAG_NO_MAG));
            CHECK_LE(check_quat_angle_between(q, qtr), CHECK_TOL(1e-9, 5e-6));
            /* the second sample (same data, no motion) keeps it there and does not re-initialise */
            fl = coahrs_observer_update(&obs, zero3, acc, mag, COAHRS_R(0.01));
            CHECK(!(fl & COAHRS_FLAG_INITIALISED));
            coahrs_observer_get_quat(&obs, q);
            CHECK_LE(check_quat_angle_between(q, qtr), CHECK_TOL(1e-9, 1e-5));
        }
    }
    check_context("");

    /* upside down, gravity only: the specific force points exactly opposite to acc_ref */
    {
        int frame;
        for (frame = 0; frame < 2; ++frame) {
            double acc_ref[3], mag_ref[3];
            coahrs_real acc[3];
            CoahrsObserver obs;
            CoahrsParams p = params_for(frame);
            uint32_t fl;
            int i;
            check_context("upside-down init (%s)", frame ? "ENU" : "NED");
            make_refs(frame, 1.0, acc_ref, mag_ref);
            for (i = 0; i < 3; ++i) {
                acc[i] = (coahrs_real)(-9.81 * acc_ref[i]);
            }
            CHECK_EQ_INT(coahrs_observer_init(&obs, &p), COAHRS_OK);
            fl = coahrs_observer_update(&obs, zero3, acc, NULL, COAHRS_R(0.01));
            CHECK(fl & COAHRS_FLAG_INITIALISED);
            CHECK(state_finite_unit(&obs));
            fl = coahrs_observer_update(&obs, zero3, acc, NULL, COAHRS_R(0.01));
            CHECK(state_finite_unit(&obs));
        }
        check_context("");
    }

    /* explicit initial attitude: reset(q0) normalises, refuses zero / non-finite quaternions */
    {
        CoahrsObserver obs;
        coahrs_real q0[4] = {COAHRS_R(2.0), COAHRS_R(0.0), COAHRS_R(0.0), COAHRS_R(2.0)};
        coahrs_real q[4];
        const coahrs_real expect[4] = {(coahrs_real)0.70710678118654752, COAHRS_R(0.0), COAHRS_R(0.0),
                                       (coahrs_real)0.70710678118654752};
        const coahrs_real zero4[4] = {COAHRS_R(0.0), COAHRS_R(0.0), COAHRS_R(0.0), COAHRS_R(0.0)};
        coahrs_real nan4[4] = {COAHRS_R(1.0), COAHRS_R(0.0), COAHRS_R(0.0), COAHRS_R(0.0)};
        const coahrs_real acc[3] = {COAHRS_R(0.0), COAHRS_R(0.0), COAHRS_R(-9.81)};
        uint32_t fl;
        nan4[2] = (coahrs_real)NAN;
        CHECK_EQ_INT(coahrs_observer_init(&obs, NULL), COAHRS_OK);
        CHECK_EQ_INT(coahrs_observer_reset(&obs, q0), COAHRS_OK);
        coahrs_observer_get_quat(&obs, q);
        CHECK_VEC_NEAR(q, expect, 4, 4.0 * EPS);
        fl = coahrs_observer_update(&obs, zero3, acc, NULL, COAHRS_R(0.01));
        CHECK(!(fl & COAHRS_FLAG_INITIALISED));
        CHECK(!(fl & COAHRS_FLAG_UNINITIALISED));
        CHECK_EQ_INT(coahrs_observer_reset(&obs, zero4), COAHRS_ERR_ARGUMENT);
        CHECK_EQ_INT(coahrs_observer_reset(&obs, nan4), COAHRS_ERR_ARGUMENT);
        CHECK(state_finite_unit(&obs));
        /* reset(NULL): waits for the next usable accelerometer sample */
        CHECK_EQ_INT(coahrs_observer_reset(&obs, NULL), COAHRS_OK);
        fl = coahrs_observer_update(&obs, zero3, zero3, NULL, COAHRS_R(0.01));
        CHECK(fl & COAHRS_FLAG_UNINITIALISED);
        fl = coahrs_observer_update(&obs, zero3, acc, NULL, COAHRS_R(0.01));
        CHECK(fl & COAHRS_FLAG_INITIALISED);
    }
}

/** Static sensor, started 90°..179° away: converges to the truth (9D) or to the right tilt (6D). */
static void test_static_convergence(void) {
    CheckRng rng = check_rng(22);
    const coahrs_real zero3[3] = {COAHRS_R(0.0), COAHRS_R(0.0), COAHRS_R(0.0)};
    const coahrs_real dt = COAHRS_R(0.01);
    const int n_samples = 30000; /* 300 s at 100 Hz: the default heading time constant is ~20 s */
    double worst = 0.0, worst_t1 = 0.0;
    int n;
    for (n = 0; n < 60; ++n) {
        const int frame = n % 2;
        const int six_d = (n % 6) >= 4;
        double qt[4], acc_ref[3], mag_ref[3], axis[3], dq[4], qs[4];
        coahrs_real acc[3], mag[3], q0[4], q[4], qtr[4];
        const double start = check_rng_range(&rng, 90.0, 179.0) * CHECK_DEG;
        CoahrsParams p = params_for(frame);
        CoahrsObserver obs;
        double err = 0.0, t_below_1deg = -1.0;
        int k, saw_saturated = 0;
        check_context("static case %d (%s%s, start %.1f deg)", n, frame ? "ENU" : "NED", six_d ? ", 6D" : "",
                      start / CHECK_DEG);
        check_rand_quat_d(&rng, qt);
        check_to_real(qt, qtr, 4);
        make_refs(frame, 60.0 * CHECK_DEG, acc_ref, mag_ref);
        sense(qt, acc_ref, mag_ref, acc, mag);
        check_rand_unit_vec_d(&rng, axis);
        check_quat_axis_angle_d(axis, start, dq);
        check_quat_mul_d(qt, dq, qs);
        check_to_real(qs, q0, 4);
        p.mag_inclination_from_data = 0; /* the start is wrong, the field model is right */
        CHECK_EQ_INT(coahrs_observer_init(&obs, &p), COAHRS_OK);
        CHECK_EQ_INT(coahrs_observer_reset(&obs, q0), COAHRS_OK);
        for (k = 0; k < n_samples; ++k) {
            const uint32_t fl = coahrs_observer_update(&obs, zero3, acc, six_d ? NULL : mag, dt);
            if (fl & COAHRS_FLAG_SATURATED) {
                saw_saturated = 1;
            }
            coahrs_observer_get_quat(&obs, q);
            if (six_d) {
                err = tilt_error(q, acc, acc_ref);
            } else {
                err = check_quat_angle_between(q, qtr);
            }
            if (t_below_1deg < 0.0 && err < CHECK_DEG) {
                t_below_1deg = (double)k * (double)dt;
            }
        }
        CHECK(state_finite_unit(&obs));
        CHECK_LE(err, 0.01 * CHECK_DEG);
        CHECK(saw_saturated);
        /* once converged the switching term is inside its boundary layer */
        {
            const uint32_t fl = coahrs_observer_update(&obs, zero3, acc, six_d ? NULL : mag, dt);
            CHECK(!(fl & COAHRS_FLAG_SATURATED));
            CHECK_LE(coahrs_observer_diagnostics(&obs).error_angle, 0.01 * CHECK_DEG);
        }
        if (err > worst) {
            worst = err;
        }
        if (t_below_1deg > worst_t1) {
            worst_t1 = t_below_1deg;
        }
    }
    check_context("");
    printf("  static convergence from 90..179 deg: worst final error %.3g deg, worst time to 1 deg %.2f s\n",
           worst / CHECK_DEG, worst_t1);
}

/**
 * Inside the boundary layer the loop is linear with rate K = k_sat/ρ + k_lin
 * (coahrs_crossover_rad_s): a small initial error decays like exp(−K t), at any sampling rate.
 */
static void test_linear_rate(void) {
    static const double gains[3][3] = {{0.02, 0.5, 0.01}, {0.0, 1.0, 0.01}, {0.01, 0.0, 0.005}};
    static const double rates[2] = {100.0, 400.0};
    CheckRng rng = check_rng(23);
    const coahrs_real zero3[3] = {COAHRS_R(0.0), COAHRS_R(0.0), COAHRS_R(0.0)};
    int g, r, n;
    for (g = 0; g < 3; ++g) {
        for (r = 0; r < 2; ++r) {
            for (n = 0; n < 4; ++n) {
                const int frame = n % 2;
                double qt[4], acc_ref[3], mag_ref[3], axis[3], dq[4], qs[4], e0, e1, expected, K;
                coahrs_real acc[3], mag[3], q0[4], q[4], qtr[4];
                CoahrsParams p = params_for(frame);
                CoahrsObserver obs;
                const coahrs_real dt = (coahrs_real)(1.0 / rates[r]);
                int k, n_steps;
                p.k_sat[0] = p.k_sat[1] = p.k_sat[2] = (coahrs_real)gains[g][0];
                p.k_lin[0] = p.k_lin[1] = p.k_lin[2] = (coahrs_real)gains[g][1];
                p.boundary_layer = (coahrs_real)gains[g][2];
                p.lma_alpha = COAHRS_R(1.0);
                p.lma_lambda = COAHRS_R(0.01);
                p.mag_inclination_from_data = 0;
                K = (double)coahrs_crossover_rad_s(p.k_sat[0], p.k_lin[0], p.boundary_layer);
                n_steps = (int)(rates[r] / K + 0.5); /* one time constant */
                check_context("linear rate: gains %d, %g Hz, case %d (K = %g rad/s)", g, rates[r], n, K);
                check_rand_quat_d(&rng, qt);
                check_to_real(qt, qtr, 4);
                make_refs(frame, 60.0 * CHECK_DEG, acc_ref, mag_ref);
                sense(qt, acc_ref, mag_ref, acc, mag);
                check_rand_unit_vec_d(&rng, axis);
                /* error angle 0.5 ρ (|q_e vec| = ρ/4): well inside the boundary layer */
                check_quat_axis_angle_d(axis, 0.5 * (double)p.boundary_layer, dq);
                check_quat_mul_d(qt, dq, qs);
                check_to_real(qs, q0, 4);
                CHECK_EQ_INT(coahrs_observer_init(&obs, &p), COAHRS_OK);
                CHECK_EQ_INT(coahrs_observer_reset(&obs, q0), COAHRS_OK);
                e0 = check_quat_angle_between(q0, qtr);
                for (k = 0; k < n_steps; ++k) {
                    const uint32_t fl = coahrs_observer_update(&obs, zero3, acc, mag, dt);
                    CHECK(!(fl & COAHRS_FLAG_SATURATED));
                }
                coahrs_observer_get_quat(&obs, q);
                e1 = check_quat_angle_between(q, qtr);
                expected = e0 * exp(-K * (double)n_steps * (double)dt);
                /* 10 %: the single LMA step leaves ~λ/(1+λ) of the error in q_m, discretisation */
                CHECK_MSG(fabs(e1 / expected - 1.0) < 0.1, "error %.4g -> %.4g rad, expected %.4g (ratio %.3f)", e0, e1,
                          expected, e1 / expected);
            }
        }
    }
    check_context("");
}

/* ---------------------------------------------------------------------------------------------
 * Batch, state, norm
 * ------------------------------------------------------------------------------------------- */

static coahrs_real g_q_batch[N_DYN * 4];
static coahrs_real g_q_single[N_DYN * 4];
static uint32_t g_f_batch[N_DYN];
static uint32_t g_f_single[N_DYN];

static void test_batch_equals_update(void) {
    int variant;
    for (variant = 0; variant < 6; ++variant) {
        const int frame = variant % 2;
        const int use_dt_array = variant < 4;
        const int use_mag = variant != 2 && variant != 3;
        const coahrs_real dt_fixed = COAHRS_R(0.01);
        CoahrsParams p = params_for(frame);
        CoahrsObserver a, b, c;
        CoahrsState sa, sb, sc;
        size_t k, n;
        double worst_norm = 0.0;
        check_context("batch variant %d (%s, %s dt, %s)", variant, frame ? "ENU" : "NED",
                      use_dt_array ? "per-sample" : "fixed", use_mag ? "9D" : "6D");
        make_motion(&g_motion, N_DYN, 100u + (uint64_t)variant, frame, 1);
        n = g_motion.n;
        if (variant == 5) {
            p.lma_iterations = 3;
        }
        CHECK_EQ_INT(coahrs_observer_init(&a, &p), COAHRS_OK);
        CHECK_EQ_INT(coahrs_observer_init(&b, &p), COAHRS_OK);
        CHECK_EQ_INT(coahrs_observer_init(&c, &p), COAHRS_OK);
        for (k = 0; k < n; ++k) {
            g_f_single[k] = coahrs_observer_update(&a, g_motion.gyr + 3 * k, g_motion.acc + 3 * k,
                                                   use_mag ? g_motion.mag + 3 * k : NULL,
                                                   use_dt_array ? g_motion.dt[k] : dt_fixed);
            coahrs_observer_get_quat(&a, g_q_single + 4 * k);
        }
        CHECK_EQ_INT(coahrs_observer_update_batch(&b, g_motion.gyr, g_motion.acc, use_mag ? g_motion.mag : NULL,
                                                  use_dt_array ? g_motion.dt : NULL, dt_fixed, n, g_q_batch,
                                                  g_f_batch),
                     COAHRS_OK);
        CHECK_BITWISE_EQ(g_q_batch, g_q_single, n * 4 * sizeof(coahrs_real));
        CHECK_BITWISE_EQ(g_f_batch, g_f_single, n * sizeof(uint32_t));
        coahrs_observer_get_state(&a, &sa);
        coahrs_observer_get_state(&b, &sb);
        CHECK(state_equal(&sa, &sb));

        /* chunked batches without outputs end in the same state */
        {
            size_t start = 0, chunk = 1;
            while (start < n) {
                const size_t m = (start + chunk > n) ? n - start : chunk;
                CHECK_EQ_INT(coahrs_observer_update_batch(&c, g_motion.gyr + 3 * start, g_motion.acc + 3 * start,
                                                          use_mag ? g_motion.mag + 3 * start : NULL,
                                                          use_dt_array ? g_motion.dt + start : NULL, dt_fixed, m,
                                                          NULL, NULL),
                             COAHRS_OK);
                start += m;
                chunk = chunk * 3 + 1;
            }
            coahrs_observer_get_state(&c, &sc);
            CHECK(state_equal(&sa, &sc));
        }
        /* n = 0 changes nothing */
        CHECK_EQ_INT(coahrs_observer_update_batch(&c, NULL, NULL, NULL, NULL, dt_fixed, 0, NULL, NULL), COAHRS_OK);
        coahrs_observer_get_state(&c, &sc);
        CHECK(state_equal(&sa, &sc));

        /* every output is a unit quaternion, finite */
        for (k = 0; k < n; ++k) {
            const double nn = fabs(check_quat_norm_d(g_q_batch + 4 * k) - 1.0);
            if (!(nn <= worst_norm)) {
                worst_norm = nn;
            }
            CHECK(check_all_finite(g_q_batch + 4 * k, 4));
        }
        CHECK_LE(worst_norm, 8.0 * EPS);
        /* the defects were flagged */
        for (k = 1; k < n; ++k) {
            const uint32_t f = g_f_batch[k];
            switch (k % 97) {
            case 11:
            case 23: CHECK(f & COAHRS_FLAG_NO_ACC); break;
            case 37:
            case 41: CHECK(f & COAHRS_FLAG_NO_MAG); break;
            case 53: CHECK(f & COAHRS_FLAG_BAD_GYR); break;
            case 61:
            case 67:
            case 71:
                if (use_dt_array) {
                    CHECK(f & COAHRS_FLAG_BAD_DT);
                }
                break;
            default:
                CHECK(!(f & (COAHRS_FLAG_NO_ACC | COAHRS_FLAG_BAD_GYR | COAHRS_FLAG_BAD_DT |
                             COAHRS_FLAG_UNINITIALISED | COAHRS_FLAG_INITIALISED)));
                CHECK(use_mag ? !(f & COAHRS_FLAG_NO_MAG) : (f & COAHRS_FLAG_NO_MAG) != 0);
                break;
            }
        }
        CHECK(g_f_batch[0] & COAHRS_FLAG_INITIALISED);
        /* and the estimate tracks the motion (noise, bad samples and 0.5 m/s² bursts included) */
        if (use_mag) {
            double worst = 0.0;
            for (k = n / 2; k < n; ++k) {
                double qd[4];
                int i;
                double e;
                for (i = 0; i < 4; ++i) {
                    qd[i] = (double)g_q_batch[4 * k + (size_t)i];
                }
                e = check_quat_angle_between_d(qd, g_motion.truth + 4 * k);
                if (e > worst) {
                    worst = e;
                }
            }
            /* loose: bad dt/gyro samples drop a 10 ms step of a 3 rad/s motion, and the fixed-dt
             * variants ignore ±20 % jitter; a wrong convention would be off by tens of degrees */
            CHECK_LE(worst, 25.0 * CHECK_DEG);
        }
    }
    check_context("");
}

static void test_state_round_trip(void) {
    int variant;
    for (variant = 0; variant < 4; ++variant) {
        const int frame = variant % 2;
        const size_t split = variant < 2 ? 1 : 1234; /* right after initialisation, and mid-run */
        CoahrsParams p = params_for(frame);
        CoahrsObserver a, b;
        CoahrsState saved, sa, sb;
        size_t k, n;
        check_context("state variant %d (%s, split %lu)", variant, frame ? "ENU" : "NED", (unsigned long)split);
        make_motion(&g_motion, N_DYN, 200u + (uint64_t)variant, frame, 1);
        n = g_motion.n;
        CHECK_EQ_INT(coahrs_observer_init(&a, &p), COAHRS_OK);
        CHECK_EQ_INT(coahrs_observer_update_batch(&a, g_motion.gyr, g_motion.acc, g_motion.mag, g_motion.dt,
                                                  COAHRS_R(0.01), split, NULL, NULL),
                     COAHRS_OK);
        coahrs_observer_get_state(&a, &saved);

        /* a fresh observer (other parameters first, then the same ones) resumes from the state */
        {
            CoahrsParams other = coahrs_params_default;
            other.frame = frame ? COAHRS_FRAME_ENU : COAHRS_FRAME_NED;
            other.k_lin[0] = COAHRS_R(3.0);
            CHECK_EQ_INT(coahrs_observer_init(&b, &other), COAHRS_OK);
            CHECK_EQ_INT(coahrs_observer_update_batch(&b, g_motion.gyr + 300, g_motion.acc + 300, g_motion.mag + 300,
                                                      g_motion.dt + 100, COAHRS_R(0.01), 50, NULL, NULL),
                         COAHRS_OK);
            CHECK_EQ_INT(coahrs_observer_set_params(&b, &p), COAHRS_OK);
        }
        coahrs_observer_set_state(&b, &saved);
        coahrs_observer_get_state(&b, &sb);
        CHECK(state_equal(&saved, &sb));
        for (k = split; k < n; ++k) {
            g_f_single[k] = coahrs_observer_update(&a, g_motion.gyr + 3 * k, g_motion.acc + 3 * k,
                                                   g_motion.mag + 3 * k, g_motion.dt[k]);
            coahrs_observer_get_quat(&a, g_q_single + 4 * k);
        }
        CHECK_EQ_INT(coahrs_observer_update_batch(&b, g_motion.gyr + 3 * split, g_motion.acc + 3 * split,
                                                  g_motion.mag + 3 * split, g_motion.dt + split, COAHRS_R(0.01),
                                                  n - split, g_q_batch + 4 * split, g_f_batch + split),
                     COAHRS_OK);
        CHECK_BITWISE_EQ(g_q_batch + 4 * split, g_q_single + 4 * split, (n - split) * 4 * sizeof(coahrs_real));
        CHECK_BITWISE_EQ(g_f_batch + split, g_f_single + split, (n - split) * sizeof(uint32_t));
        coahrs_observer_get_state(&a, &sa);
        coahrs_observer_get_state(&b, &sb);
        CHECK(state_equal(&sa, &sb));

        /* rewinding the original observer to the saved state replays the tail exactly */
        coahrs_observer_set_state(&a, &saved);
        CHECK_EQ_INT(coahrs_observer_update_batch(&a, g_motion.gyr + 3 * split, g_motion.acc + 3 * split,
                                                  g_motion.mag + 3 * split, g_motion.dt + split, COAHRS_R(0.01),
                                                  n - split, g_q_batch + 4 * split, NULL),
                     COAHRS_OK);
        CHECK_BITWISE_EQ(g_q_batch + 4 * split, g_q_single + 4 * split, (n - split) * 4 * sizeof(coahrs_real));

        /* set_params keeps the state */
        coahrs_observer_get_state(&a, &sa);
        {
            CoahrsParams p2 = p;
            p2.k_sat[1] = COAHRS_R(0.5);
            CHECK_EQ_INT(coahrs_observer_set_params(&a, &p2), COAHRS_OK);
        }
        coahrs_observer_get_state(&a, &sb);
        CHECK(state_equal(&sa, &sb));
    }
    check_context("");
}

/** Clean motion (noise and 0.5 m/s² bursts only, exact dt): the estimate follows the truth. */
static void test_tracking(void) {
    int frame;
    for (frame = 0; frame < 2; ++frame) {
        CoahrsParams p = params_for(frame);
        CoahrsObserver obs;
        size_t k, n;
        double worst = 0.0, sum2 = 0.0;
        check_context("tracking (%s)", frame ? "ENU" : "NED");
        make_motion(&g_motion, N_DYN, 400u + (uint64_t)frame, frame, 0);
        n = g_motion.n;
        CHECK_EQ_INT(coahrs_observer_init(&obs, &p), COAHRS_OK);
        CHECK_EQ_INT(coahrs_observer_update_batch(&obs, g_motion.gyr, g_motion.acc, g_motion.mag, g_motion.dt,
                                                  COAHRS_R(0.01), n, g_q_batch, g_f_batch),
                     COAHRS_OK);
        for (k = 0; k < n; ++k) {
            double qd[4], e;
            int i;
            for (i = 0; i < 4; ++i) {
                qd[i] = (double)g_q_batch[4 * k + (size_t)i];
            }
            e = check_quat_angle_between_d(qd, g_motion.truth + 4 * k);
            if (k == 0) {
                CHECK_LE(e, 3.0 * CHECK_DEG); /* initialised from one noisy sample */
            }
            if (k >= n / 10) {
                if (!(e <= worst)) {
                    worst = e;
                }
                sum2 += e * e;
            }
        }
        /* the bursts tilt q_m by ~5° for 1 s in 7: a sanity bound, not a benchmark */
        CHECK_LE(worst, 10.0 * CHECK_DEG);
        CHECK_LE(sqrt(sum2 / (double)(n - n / 10)), 3.0 * CHECK_DEG);
        printf("  tracking (%s): worst %.3g deg, rms %.3g deg\n", frame ? "ENU" : "NED", worst / CHECK_DEG,
               sqrt(sum2 / (double)(n - n / 10)) / CHECK_DEG);
    }
    check_context("");
}

/* ---------------------------------------------------------------------------------------------
 * Bad inputs
 * ------------------------------------------------------------------------------------------- */

static void test_bad_inputs(void) {
    const coahrs_real nanr = (coahrs_real)NAN;
    const coahrs_real infr = (coahrs_real)INFINITY;
    const coahrs_real zero3[3] = {COAHRS_R(0.0), COAHRS_R(0.0), COAHRS_R(0.0)};
    const coahrs_real gyr[3] = {COAHRS_R(0.3), COAHRS_R(-0.2), COAHRS_R(1.0)};
    const coahrs_real gyr_nan[3] = {COAHRS_R(0.3), nanr, COAHRS_R(1.0)};
    const coahrs_real gyr_inf[3] = {infr, COAHRS_R(0.0), COAHRS_R(1.0)};
    const coahrs_real gyr_huge[3] = {COAHRS_R(1e30), COAHRS_R(-1e30), COAHRS_R(3e29)};
    const coahrs_real acc_nan[3] = {COAHRS_R(0.1), nanr, COAHRS_R(-9.8)};
    const coahrs_real acc_inf[3] = {COAHRS_R(0.1), COAHRS_R(0.0), -infr};
    const coahrs_real acc_huge[3] = {COAHRS_R(1e30), COAHRS_R(1e30), COAHRS_R(-1e30)};
    const coahrs_real acc_tiny[3] = {COAHRS_R(1e-30), COAHRS_R(-1e-30), COAHRS_R(1e-30)};
    const coahrs_real mag_nan[3] = {nanr, COAHRS_R(0.1), COAHRS_R(0.3)};
    const coahrs_real mag_inf[3] = {COAHRS_R(0.2), infr, COAHRS_R(0.3)};
    int frame;
    for (frame = 0; frame < 2; ++frame) {
        double qt[4] = {0.9, 0.1, -0.3, 0.2}, acc_ref[3], mag_ref[3];
        coahrs_real acc[3], mag[3], mag_par[3], q_before[4], q_after[4];
        CoahrsParams p = params_for(frame);
        CoahrsObserver obs;
        uint32_t fl;
        int i, k;
        {
            const double nn = sqrt(qt[0] * qt[0] + qt[1] * qt[1] + qt[2] * qt[2] + qt[3] * qt[3]);
            for (i = 0; i < 4; ++i) {
                qt[i] /= nn;
            }
        }
        make_refs(frame, 60.0 * CHECK_DEG, acc_ref, mag_ref);
        sense(qt, acc_ref, mag_ref, acc, mag);
        for (i = 0; i < 3; ++i) {
            mag_par[i] = (coahrs_real)(0.05 * (double)acc[i]);
        }
        CHECK_EQ_INT(coahrs_observer_init(&obs, &p), COAHRS_OK);

        /* before initialisation */
        check_context("%s: uninitialised", frame ? "ENU" : "NED");
        fl = coahrs_observer_update(&obs, gyr_nan, acc_nan, mag_nan, nanr);
        CHECK(fl & COAHRS_FLAG_UNINITIALISED);
        CHECK(fl & COAHRS_FLAG_NO_ACC);
        CHECK(state_finite_unit(&obs));
        fl = coahrs_observer_update(&obs, gyr, acc, mag, COAHRS_R(0.01));
        CHECK(fl & COAHRS_FLAG_INITIALISED);

#define EXPECT_FLAGS(gyr_, acc_, mag_, dt_, must_have, must_not)                                            \
    do {                                                                                                   \
        fl = coahrs_observer_update(&obs, (gyr_), (acc_), (mag_), (dt_));                                  \
        CHECK_MSG((fl & (uint32_t)(must_have)) == (uint32_t)(must_have), "flags 0x%x lack 0x%x", (unsigned)fl, \
                  (unsigned)(must_have));                                                                  \
        CHECK_MSG((fl & (uint32_t)(must_not)) == 0u, "flags 0x%x have 0x%x", (unsigned)fl,                 \
                  (unsigned)(fl & (uint32_t)(must_not)));                                                  \
        CHECK(state_finite_unit(&obs));                                                                    \
        CHECK_EQ_INT(coahrs_observer_diagnostics(&obs).flags, fl);                                         \
        CHECK(isfinite(coahrs_observer_diagnostics(&obs).error_angle));                                    \
    } while (0)

        check_context("%s: accelerometer", frame ? "ENU" : "NED");
        EXPECT_FLAGS(gyr, acc, mag, COAHRS_R(0.01), 0, COAHRS_FLAG_NO_ACC | COAHRS_FLAG_NO_MAG);
        EXPECT_FLAGS(gyr, zero3, mag, COAHRS_R(0.01), COAHRS_FLAG_NO_ACC, COAHRS_FLAG_BAD_GYR);
        EXPECT_FLAGS(gyr, acc_nan, mag, COAHRS_R(0.01), COAHRS_FLAG_NO_ACC, COAHRS_FLAG_BAD_GYR);
        EXPECT_FLAGS(gyr, acc_inf, mag, COAHRS_R(0.01), COAHRS_FLAG_NO_ACC, 0);
        EXPECT_FLAGS(gyr, acc_huge, mag, COAHRS_R(0.01), 0, 0);
        EXPECT_FLAGS(gyr, acc_tiny, mag, COAHRS_R(0.01), 0, 0);

        check_context("%s: magnetometer", frame ? "ENU" : "NED");
        EXPECT_FLAGS(gyr, acc, NULL, COAHRS_R(0.01), COAHRS_FLAG_NO_MAG, COAHRS_FLAG_NO_ACC);
        EXPECT_FLAGS(gyr, acc, zero3, COAHRS_R(0.01), COAHRS_FLAG_NO_MAG, COAHRS_FLAG_NO_ACC);
        EXPECT_FLAGS(gyr, acc, mag_nan, COAHRS_R(0.01), COAHRS_FLAG_NO_MAG, COAHRS_FLAG_NO_ACC);
        EXPECT_FLAGS(gyr, acc, mag_inf, COAHRS_R(0.01), COAHRS_FLAG_NO_MAG, COAHRS_FLAG_NO_ACC);
        EXPECT_FLAGS(gyr, acc, mag_par, COAHRS_R(0.01), COAHRS_FLAG_NO_MAG, COAHRS_FLAG_NO_ACC);

        check_context("%s: gyroscope", frame ? "ENU" : "NED");
        EXPECT_FLAGS(gyr_nan, acc, mag, COAHRS_R(0.01), COAHRS_FLAG_BAD_GYR, COAHRS_FLAG_NO_ACC);
        EXPECT_FLAGS(gyr_inf, acc, mag, COAHRS_R(0.01), COAHRS_FLAG_BAD_GYR, 0);

        check_context("%s: time step", frame ? "ENU" : "NED");
        EXPECT_FLAGS(gyr, acc, mag, COAHRS_R(0.0), COAHRS_FLAG_BAD_DT, 0);
        EXPECT_FLAGS(gyr, acc, mag, COAHRS_R(-0.01), COAHRS_FLAG_BAD_DT, 0);
        EXPECT_FLAGS(gyr, acc, mag, nanr, COAHRS_FLAG_BAD_DT, 0);
        EXPECT_FLAGS(gyr, acc, mag, infr, COAHRS_FLAG_BAD_DT, 0);
        EXPECT_FLAGS(gyr, acc, mag, -infr, COAHRS_FLAG_BAD_DT, 0);

        /* no prediction on BAD_GYR/BAD_DT: with no accelerometer either, nothing moves */
        check_context("%s: no prediction", frame ? "ENU" : "NED");
        coahrs_observer_get_quat(&obs, q_before);
        fl = coahrs_observer_update(&obs, gyr, zero3, NULL, nanr);
        coahrs_observer_get_quat(&obs, q_after);
        CHECK(fl & COAHRS_FLAG_BAD_DT);
        CHECK_VEC_NEAR(q_after, q_before, 4, 0.0);
        fl = coahrs_observer_update(&obs, gyr_nan, zero3, NULL, COAHRS_R(0.01));
        coahrs_observer_get_quat(&obs, q_after);
        CHECK(fl & COAHRS_FLAG_BAD_GYR);
        CHECK_VEC_NEAR(q_after, q_before, 4, 8.0 * EPS);
        /* ... and with a good sample but no accelerometer, the gyro alone moves it */
        fl = coahrs_observer_update(&obs, gyr, zero3, mag, COAHRS_R(0.01));
        coahrs_observer_get_quat(&obs, q_after);
        CHECK(fl & COAHRS_FLAG_NO_ACC);
        CHECK(check_quat_angle_between(q_after, q_before) > 0.5 * 0.01 * 1.06);

        check_context("%s: everything bad", frame ? "ENU" : "NED");
        {
            int all_finite = 1;
            uint32_t all_flags = ~0u;
            for (k = 0; k < 50; ++k) {
                fl = coahrs_observer_update(&obs, gyr_nan, acc_nan, mag_nan, nanr);
                all_finite &= state_finite_unit(&obs);
                all_flags &= fl;
            }
            CHECK(all_finite);
            CHECK(all_flags & COAHRS_FLAG_NO_ACC);
            CHECK(all_flags & COAHRS_FLAG_NO_MAG);
            CHECK(all_flags & (COAHRS_FLAG_BAD_GYR | COAHRS_FLAG_BAD_DT));
        }
        /* not poisoned: good static data brings it back to the truth */
        check_context("%s: recovery", frame ? "ENU" : "NED");
        for (k = 0; k < 6000; ++k) {
            (void)coahrs_observer_update(&obs, zero3, acc, mag, COAHRS_R(0.01));
        }
        {
            coahrs_real q[4], qtr[4];
            coahrs_observer_get_quat(&obs, q);
            check_to_real(qt, qtr, 4);
            CHECK_LE(check_quat_angle_between(q, qtr), 0.01 * CHECK_DEG);
            CHECK_LE(coahrs_observer_diagnostics(&obs).error_angle, 0.01 * CHECK_DEG);
        }

        /* finite but extreme: |ω dt| beyond the range of the squared norm */
        check_context("%s: extreme gyroscope / time step", frame ? "ENU" : "NED");
        EXPECT_FLAGS(gyr_huge, acc, mag, COAHRS_R(0.01), 0, 0);
        CHECK_EQ_INT(coahrs_observer_reset(&obs, NULL), COAHRS_OK);
        (void)coahrs_observer_update(&obs, gyr, acc, mag, COAHRS_R(0.01));
        EXPECT_FLAGS(gyr, acc, mag, COAHRS_R(1e30), 0, 0);
#undef EXPECT_FLAGS
    }
    check_context("");
}

/* ---------------------------------------------------------------------------------------------
 * Mounting
 * ------------------------------------------------------------------------------------------- */

/**
 * Sensors mounted rotated (v_body = M v_sensor): feeding sensor-axis data with the mounting
 * matrices gives the same body attitude as feeding body-axis data with identity mountings.
 */
static void test_mounting(void) {
    CheckRng rng = check_rng(24);
    int variant;
    for (variant = 0; variant < 2; ++variant) {
        const int frame = variant;
        double qm_d[3][4], m_d[3][9];
        CoahrsParams pb = params_for(frame), ps = params_for(frame);
        CoahrsObserver ob, os;
        size_t k, n;
        double worst = 0.0;
        int s;
        check_context("mounting (%s)", frame ? "ENU" : "NED");
        make_motion(&g_motion, N_DYN, 300u + (uint64_t)variant, frame, 0);
        n = g_motion.n;
        for (s = 0; s < 3; ++s) {
            check_rand_quat_d(&rng, qm_d[s]);
            check_quat_to_matrix_d(qm_d[s], m_d[s]);
        }
        check_to_real(m_d[0], ps.mount_gyr, 9);
        check_to_real(m_d[1], ps.mount_acc, 9);
        check_to_real(m_d[2], ps.mount_mag, 9);
        CHECK_EQ_INT(coahrs_params_check(&ps).status, COAHRS_OK);
        /* sensor-axis data: v_s = Mᵀ v_b */
        g_motion_mounted.n = n;
        for (k = 0; k < n; ++k) {
            double vb[3], vs[3];
            int i;
            const coahrs_real *src[3] = {g_motion.gyr + 3 * k, g_motion.acc + 3 * k, g_motion.mag + 3 * k};
            coahrs_real *dst[3] = {g_motion_mounted.gyr + 3 * k, g_motion_mounted.acc + 3 * k,
                                   g_motion_mounted.mag + 3 * k};
            for (s = 0; s < 3; ++s) {
                for (i = 0; i < 3; ++i) {
                    vb[i] = (double)src[s][i];
                }
                check_mat_t_vec_d(m_d[s], vb, vs);
                check_to_real(vs, dst[s], 3);
            }
            g_motion_mounted.dt[k] = g_motion.dt[k];
        }
        CHECK_EQ_INT(coahrs_observer_init(&ob, &pb), COAHRS_OK);
        CHECK_EQ_INT(coahrs_observer_init(&os, &ps), COAHRS_OK);
        CHECK_EQ_INT(coahrs_observer_update_batch(&ob, g_motion.gyr, g_motion.acc, g_motion.mag, g_motion.dt,
                                                  COAHRS_R(0.01), n, g_q_single, NULL),
                     COAHRS_OK);
        CHECK_EQ_INT(coahrs_observer_update_batch(&os, g_motion_mounted.gyr, g_motion_mounted.acc,
                                                  g_motion_mounted.mag, g_motion_mounted.dt, COAHRS_R(0.01), n,
                                                  g_q_batch, NULL),
                     COAHRS_OK);
        for (k = 0; k < n; ++k) {
            const double e = check_quat_angle_between(g_q_single + 4 * k, g_q_batch + 4 * k);
            if (!(e <= worst)) {
                worst = e;
            }
        }
        CHECK_LE(worst, CHECK_TOL(1e-9, 1e-3));
    }
    check_context("");
}

int main(void) {
    test_params_check();
    test_crossover();
    test_init_from_data();
    test_static_convergence();
    test_linear_rate();
    test_batch_equals_update();
    test_state_round_trip();
    test_tracking();
    test_bad_inputs();
    test_mounting();
    return check_report("test_observer");
}
