/**
 * Unit tests of the rest detector (rest.h) on its own, both precisions: rest is declared after
 * rest_min_time of quiet data and not before; a gyro bias below the threshold is still rest;
 * rotation, the start of a motion and a shaking accelerometer are not; an unusable gyro sample
 * ends rest; after motion a rest is found rest_min_time into it, its low-passed rate the rest's
 * own; a sample whose square overflows leaves no Inf or NaN in the filters; g_ref is learned.
 */
#include <math.h>
#include <string.h>

#include "check.h"
#include "coahrs/rest.h"

#define DT 0.01
#define G 9.81

/* The filters' gain for a step of DT, as the observer computes it. */
static coahrs_real gain(const CoahrsParams *p) {
    return COAHRS_R(1.0) - COAHRS_EXP(-(coahrs_real)DT / p->rest_filter_tau);
}

/* One noisy sample about a rate w (rad/s) and a specific force [0, 0, −G] + a_amp·noise. */
static void sample(CheckRng *r, const double w[3], double gyr_sigma, double acc_sigma, coahrs_real gyr[3],
                   coahrs_real acc[3]) {
    int i;
    for (i = 0; i < 3; ++i) {
        gyr[i] = (coahrs_real)(w[i] + gyr_sigma * check_rng_normal(r));
        acc[i] = (coahrs_real)((i == 2 ? -G : 0.0) + acc_sigma * check_rng_normal(r));
    }
}

/* The bias estimate and its margin passed to the detector (rest.h): zero, unless a test sets them. */
static coahrs_real g_bias[3] = {0, 0, 0};
static coahrs_real g_margin = 0;

/* Runs n samples; returns the index of the first sample at rest (−1: none) and the last verdict. */
static long run(CoahrsRest *rest, const CoahrsParams *p, CheckRng *r, long n, const double w[3], double gyr_sigma,
                double acc_sigma, int *last) {
    const coahrs_real k = gain(p);
    long first = -1;
    long i;
    *last = 0;
    for (i = 0; i < n; ++i) {
        coahrs_real gyr[3];
        coahrs_real acc[3];
        sample(r, w, gyr_sigma, acc_sigma, gyr, acc);
        *last = coahrs_rest_update(rest, p, gyr, acc, k, k, (coahrs_real)DT, g_bias, g_margin);
        if (*last && first < 0) {
            first = i;
        }
    }
    return first;
}

static void start(CoahrsRest *rest) {
    coahrs_rest_reset(rest);
    coahrs_rest_start(rest, (coahrs_real)G);
}

static void test_rest_after_min_time(void) {
    const CoahrsParams p = coahrs_params_extended_default;
    /* a bias of 0.5 °/s (threshold 2 °/s) and small noise: rest */
    const double w[3] = {0.5 * CHECK_DEG, -0.3 * CHECK_DEG, 0.2 * CHECK_DEG};
    const long n_min = (long)ceil((double)p.rest_min_time / DT);
    CheckRng r = check_rng(1);
    CoahrsRest rest;
    int last;
    long first;
    start(&rest);
    CHECK_NEAR(rest.acc_norm_ref, G, 1e-6);
    first = run(&rest, &p, &r, 3 * n_min, w, 0.05 * CHECK_DEG, 0.01, &last);
    /* rest_time adds DT per quiet sample: the first rest sample is the one that reaches
     * rest_min_time (±1 for the rounding of the sum) */
    CHECK_MSG(first >= n_min - 2 && first <= n_min + 1, "first rest sample %ld, expected about %ld", first, n_min);
    CHECK(last == 1);
    CHECK_NEAR(rest.time, (double)(3 * n_min) * DT, 1e-3);
    /* the low-passed rate is the bias */
    CHECK_NEAR(rest.gyr_lp[0], w[0], 0.05 * CHECK_DEG);
    CHECK_NEAR(rest.gyr_lp[2], w[2], 0.05 * CHECK_DEG);
}

static void test_not_rest_in_motion(void) {
    const CoahrsParams p = coahrs_params_extended_default;
    const double still[3] = {0.0, 0.0, 0.0};
    const double turning[3] = {0.0, 0.0, 5.0 * CHECK_DEG}; /* a slow, steady turn: above 2 °/s */
    CheckRng r = check_rng(2);
    CoahrsRest rest;
    int last;
    /* a steady turn: its deviation is small, its low-passed rate is not */
    start(&rest);
    CHECK_EQ_INT(run(&rest, &p, &r, 1000, turning, 0.05 * CHECK_DEG, 0.01, &last), -1);
    /* a shaking accelerometer (RMS 0.5 m/s², threshold 0.02475 g = 0.24 m/s²) */
    start(&rest);
    CHECK_EQ_INT(run(&rest, &p, &r, 1000, still, 0.05 * CHECK_DEG, 0.5, &last), -1);
    /* the first sample of a motion ends rest at once (the deviation grows before the mean) */
    start(&rest);
    (void)run(&rest, &p, &r, 400, still, 0.05 * CHECK_DEG, 0.01, &last);
    CHECK(last == 1);
    {
        const double jump[3] = {30.0 * CHECK_DEG, 0.0, 0.0};
        CHECK_EQ_INT(run(&rest, &p, &r, 1, jump, 0.0, 0.01, &last), -1);
        CHECK(rest.time == COAHRS_R(0.0));
    }
    /* no usable gyro sample: not rest */
    start(&rest);
    (void)run(&rest, &p, &r, 400, still, 0.05 * CHECK_DEG, 0.01, &last);
    CHECK(last == 1);
    CHECK(coahrs_rest_update(&rest, &p, NULL, NULL, gain(&p), gain(&p), (coahrs_real)DT, g_bias, g_margin) == 0);
    CHECK(rest.time == COAHRS_R(0.0));
}

static void test_overflow_keeps_filters(void) {
    const CoahrsParams p = coahrs_params_extended_default;
    const double still[3] = {0.0, 0.0, 0.0};
    /* finite, but its square overflows */
#ifdef COAHRS_USE_FLOAT
    const coahrs_real huge = COAHRS_R(1e30);
#else
    const coahrs_real huge = COAHRS_R(1e200);
#endif
    const coahrs_real gyr[3] = {huge, COAHRS_R(0.0), COAHRS_R(0.0)};
    const coahrs_real acc[3] = {COAHRS_R(0.0), COAHRS_R(0.0), (coahrs_real)-G};
    CheckRng r = check_rng(3);
    CoahrsRest rest;
    CoahrsRest before;
    int last;
    start(&rest);
    (void)run(&rest, &p, &r, 300, still, 0.05 * CHECK_DEG, 0.01, &last);
    before = rest;
    /* (the verdict is then that of the filters as they were: the sample is as if not seen) */
    CHECK(coahrs_rest_update(&rest, &p, gyr, acc, gain(&p), gain(&p), (coahrs_real)DT, g_bias, g_margin) == 0);
    CHECK(check_all_finite(rest.gyr_lp, 3) && check_all_finite(rest.dev, 2));
    CHECK(memcmp(rest.gyr_lp, before.gyr_lp, sizeof rest.gyr_lp) == 0);
    CHECK(memcmp(rest.acc_lp, before.acc_lp, sizeof rest.acc_lp) == 0);
    /* not rest: the quiet stretch starts again */
    CHECK(rest.time == COAHRS_R(0.0) && rest.weight[0] == COAHRS_R(0.0) && rest.weight[1] == COAHRS_R(0.0));
    /* and rest comes back after rest_min_time */
    CHECK(run(&rest, &p, &r, 300, still, 0.05 * CHECK_DEG, 0.01, &last) >= 0);
}

static void test_learn_gravity(void) {
    CoahrsRest rest;
    int i;
    coahrs_rest_reset(&rest);
    coahrs_rest_gravity_if_unknown(&rest, COAHRS_R(9.7));
    coahrs_rest_gravity_if_unknown(&rest, COAHRS_R(3.0)); /* known now: kept */
    CHECK_NEAR(rest.acc_norm_ref, 9.7, 1e-6);
    for (i = 0; i < 2000; ++i) {
        coahrs_rest_learn_gravity(&rest, COAHRS_R(9.81), COAHRS_R(0.01));
    }
    CHECK_NEAR(rest.acc_norm_ref, 9.81, CHECK_TOL(1e-9, 1e-4)); /* float: steps below half an ulp stop it */
}

/* A gyro bias above rest_gyr_th (a consumer gyro's 4 °/s): no rest by the rate alone; with the
 * bias's margin, rest while the rate is within rest_gyr_th + margin of the estimate; a steady turn
 * that far from the estimate is still motion. */
static void test_rest_relative_to_bias(void) {
    const CoahrsParams p = coahrs_params_extended_default;
    const double w[3] = {4.0 * CHECK_DEG, 0.0, 0.0};
    const long n_min = (long)ceil((double)p.rest_min_time / DT);
    CheckRng r = check_rng(4);
    CoahrsRest rest;
    int last;
    start(&rest);
    CHECK_EQ_INT(run(&rest, &p, &r, 3 * n_min, w, 0.05 * CHECK_DEG, 0.01, &last), -1);
    /* the bias not learned yet (0), but known to be within 3 °/s of it: 4 < 2 + 3 */
    g_margin = (coahrs_real)(3.0 * CHECK_DEG);
    start(&rest);
    CHECK(run(&rest, &p, &r, 3 * n_min, w, 0.05 * CHECK_DEG, 0.01, &last) >= 0);
    CHECK(last == 1);
    /* learned: 3.9 °/s, a small margin */
    g_bias[0] = (coahrs_real)(3.9 * CHECK_DEG);
    g_margin = (coahrs_real)(0.1 * CHECK_DEG);
    start(&rest);
    CHECK(run(&rest, &p, &r, 3 * n_min, w, 0.05 * CHECK_DEG, 0.01, &last) >= 0);
    /* a steady turn of 7 °/s about that axis is 3.1 °/s off the estimate: not rest */
    {
        const double turn[3] = {7.0 * CHECK_DEG, 0.0, 0.0};
        start(&rest);
        CHECK_EQ_INT(run(&rest, &p, &r, 3 * n_min, turn, 0.05 * CHECK_DEG, 0.01, &last), -1);
    }
    g_bias[0] = 0;
    g_margin = 0;
}

/* After motion (random rates 20–300 °/s for 0.5–5 s, the accelerometer shaken), a rest is found
 * rest_min_time into it, not later: the filters remember only the quiet stretch (a filter that
 * remembered a turn at 90 °/s took 4 s to forget it); their rate is
 * then the rest's bias, with nothing of the motion in it. */
static void test_rest_found_after_motion(void) {
    const CoahrsParams p = coahrs_params_extended_default;
    const long n_min = (long)ceil((double)p.rest_min_time / DT);
    CheckRng r = check_rng(5);
    int trial;
    for (trial = 0; trial < 20; ++trial) {
        double w[3], b[3];
        const double speed = check_rng_range(&r, 20.0, 300.0) * CHECK_DEG;
        const long n_motion = (long)(check_rng_range(&r, 0.5, 5.0) / DT);
        CoahrsRest rest;
        int last, i;
        long first;
        check_context("trial %d", trial);
        for (i = 0; i < 3; ++i) {
            w[i] = speed * check_rng_normal(&r) / 1.7320508;
            b[i] = check_rng_range(&r, -1.0, 1.0) * CHECK_DEG;
        }
        start(&rest);
        (void)run(&rest, &p, &r, n_motion, w, 0.5 * CHECK_DEG, 1.0, &last);
        first = run(&rest, &p, &r, 3 * n_min, b, 0.05 * CHECK_DEG, 0.01, &last);
        CHECK_MSG(first >= n_min - 2 && first <= n_min + 1, "first rest sample %ld after the motion, expected about %ld",
                  first, n_min);
        for (i = 0; i < 3; ++i) {
            CHECK_NEAR(rest.gyr_lp[i], b[i], 0.05 * CHECK_DEG);
        }
    }
    check_context("");
}

int main(void) {
    test_rest_after_min_time();
    test_rest_found_after_motion();
    test_rest_relative_to_bias();
    test_not_rest_in_motion();
    test_overflow_keeps_filters();
    test_learn_gravity();
    return check_report("test_rest");
}
