/**
 * Unit tests of the gyro bias estimate (bias.h) on its own, both precisions: the average at rest
 * converges to the low-passed rate and stays within ±bias_max, and a rest shrinks the filter's
 * variance and makes the estimate converged for bias_forgetting_time; the integral action in motion
 * steps against the error with the gains of docs/algorithm.md (2·bias_gain·Δt on the inclination,
 * 2·bias_gain_head·Δt on the heading, only while the field is trusted), not after an outage, and
 * never stores a non-finite bias; a rest's end restores the bias of one to two mark periods before.
 */
#include <math.h>
#include <string.h>

#include "check.h"
#include "coahrs/bias.h"

static void test_at_rest(void) {
    const CoahrsParams p = coahrs_params_extended_default;
    const coahrs_real rate[3] = {COAHRS_R(0.01), COAHRS_R(-0.02), COAHRS_R(0.005)}; /* rad/s, < bias_max */
    const coahrs_real fast[3] = {COAHRS_R(1.0), COAHRS_R(-1.0), COAHRS_R(0.0)};     /* beyond ±bias_max */
    const coahrs_real k = COAHRS_R(0.01);
    CoahrsBias b;
    int i;
    const coahrs_real dt = COAHRS_R(0.01);
    coahrs_real p0;
    coahrs_bias_reset(&b, &p);
    CHECK(b.gyr[0] == COAHRS_R(0.0) && b.gyr[1] == COAHRS_R(0.0) && b.gyr[2] == COAHRS_R(0.0));
    /* the filter starts at σ₀ = bias_sigma_init, not converged */
    CHECK_NEAR(b.p[0], (double)p.bias_sigma_init * (double)p.bias_sigma_init, CHECK_TOL(1e-15, 1e-9));
    CHECK(b.p[1] == COAHRS_R(0.0) && b.p[8] == b.p[0]);
    CHECK(!coahrs_bias_converged(&b, &p));
    p0 = b.p[0];
    coahrs_bias_learn_at_rest(&b, &p, rate, k, dt);
    CHECK_NEAR(b.gyr[0], 0.01 * 0.01, 1e-9); /* first step: k·rate */
    /* a rest measures the bias for the variance: it shrinks, stays symmetric, and the estimate is
     * converged from then on */
    CHECK(b.p[0] < p0 && b.p[0] > COAHRS_R(0.0));
    CHECK(b.p[1] == b.p[3] && b.p[2] == b.p[6] && b.p[5] == b.p[7]);
    CHECK(coahrs_bias_converged(&b, &p) && b.rest_age == COAHRS_R(0.0));
    for (i = 1; i < 3000; ++i) {
        coahrs_bias_learn_at_rest(&b, &p, rate, k, dt);
    }
    /* 30 s at rest: towards the rest's steady state of (0.2 °/s)², from above */
    CHECK(b.p[0] < p0 && (double)b.p[0] > pow(0.2 * CHECK_DEG, 2));
    /* converged until bias_forgetting_time after the rest */
    b.rest_age = p.bias_forgetting_time;
    CHECK(coahrs_bias_converged(&b, &p));
    b.rest_age = COAHRS_R(1.01) * p.bias_forgetting_time;
    CHECK(!coahrs_bias_converged(&b, &p));
    /* or by the filter's own variance, on every axis */
    b.p[0] = b.p[4] = b.p[8] = (coahrs_real)pow(0.19 * CHECK_DEG, 2);
    CHECK(coahrs_bias_converged(&b, &p));
    b.p[4] = (coahrs_real)pow(0.21 * CHECK_DEG, 2);
    CHECK(!coahrs_bias_converged(&b, &p));
    coahrs_bias_reset(&b, &p);
    for (i = 0; i < 3000; ++i) {
        coahrs_bias_learn_at_rest(&b, &p, rate, k, dt);
    }
    /* (1 − k)^3000 ≈ 8e-14 */
    for (i = 0; i < 3; ++i) {
        CHECK_NEAR(b.gyr[i], rate[i], CHECK_TOL(1e-12, 1e-7));
    }
    for (i = 0; i < 3000; ++i) {
        coahrs_bias_learn_at_rest(&b, &p, fast, k, dt);
    }
    CHECK(b.gyr[0] == p.bias_max);
    CHECK(b.gyr[1] == -p.bias_max);
    CHECK_NEAR(b.gyr[2], 0.0, CHECK_TOL(1e-12, 1e-7));
}

static void test_in_motion(void) {
    const CoahrsParams p = coahrs_params_extended_default;
    const coahrs_real z_b[3] = {COAHRS_R(0.0), COAHRS_R(0.0), COAHRS_R(1.0)}; /* body level: z_b = ẑ */
    const coahrs_real e[3] = {COAHRS_R(1e-4), COAHRS_R(-2e-4), COAHRS_R(3e-4)};
    const coahrs_real dt = COAHRS_R(0.01);
    CoahrsBias b;
    /* inclination and trusted heading: each axis with its own gain, against the error */
    coahrs_bias_reset(&b, &p);
    coahrs_bias_learn_in_motion(&b, &p, z_b, e, e, 1, dt, 1, dt, p.bias_gain_head);
    CHECK_NEAR(b.gyr[0], -2.0 * (double)p.bias_gain * 0.01 * 1e-4, CHECK_TOL(1e-15, 1e-9));
    CHECK_NEAR(b.gyr[1], 2.0 * (double)p.bias_gain * 0.01 * 2e-4, CHECK_TOL(1e-15, 1e-9));
    CHECK_NEAR(b.gyr[2], -2.0 * (double)p.bias_gain_head * 0.01 * 3e-4, CHECK_TOL(1e-15, 1e-11));
    /* a field not trusted: the vertical part does not move (the inclination cannot see it here) */
    coahrs_bias_reset(&b, &p);
    coahrs_bias_learn_in_motion(&b, &p, z_b, e, e, 1, dt, 0, dt, p.bias_gain_head);
    CHECK(b.gyr[0] < COAHRS_R(0.0) && b.gyr[1] > COAHRS_R(0.0));
    CHECK_NEAR(b.gyr[2], 0.0, CHECK_TOL(1e-18, 1e-12));
    /* after an outage (an interval over 0.2 s) no step at all */
    coahrs_bias_reset(&b, &p);
    coahrs_bias_learn_in_motion(&b, &p, z_b, e, e, 1, COAHRS_R(0.5), 1, COAHRS_R(0.5), p.bias_gain_head);
    CHECK(b.gyr[0] == COAHRS_R(0.0) && b.gyr[1] == COAHRS_R(0.0) && b.gyr[2] == COAHRS_R(0.0));
    /* a non-finite step is not stored */
    {
        const coahrs_real nan_e[3] = {(coahrs_real)NAN, COAHRS_R(0.0), COAHRS_R(0.0)};
        b.gyr[0] = COAHRS_R(0.001);
        coahrs_bias_learn_in_motion(&b, &p, z_b, nan_e, nan_e, 1, dt, 0, dt, p.bias_gain_head);
        CHECK(b.gyr[0] == COAHRS_R(0.001));
    }
    /* a large error for long: bounded by bias_max */
    {
        const coahrs_real big[3] = {COAHRS_R(0.1), COAHRS_R(0.1), COAHRS_R(0.1)};
        int i;
        coahrs_bias_reset(&b, &p);
        for (i = 0; i < 1000; ++i) {
            coahrs_bias_learn_in_motion(&b, &p, z_b, big, big, 1, dt, 1, dt, p.bias_gain_head);
        }
        CHECK(b.gyr[0] == -p.bias_max && b.gyr[1] == -p.bias_max);
        CHECK(b.gyr[2] < COAHRS_R(0.0) && b.gyr[2] >= -p.bias_max);
    }
}

/* A smooth tumble for `steps` of 10 ms, the correction's rate the one a bias error b − b̂ makes
 * through the same low-pass (rate = −LP(R (b − b̂)), computed alongside with the filter's own start
 * and coefficients, both from zero as the drift acts from the start). On every step the estimate
 * stays within ±bias_max; every 1000 steps a non-finite rate changes nothing but the variance. */
static void tumble(CoahrsBias *b, const CoahrsParams *p, const coahrs_real truth[3], int steps) {
    coahrs_real coef[5];
    coahrs_real lp_state[6] = {0, 0, 0, 0, 0, 0};
    const coahrs_real dt = COAHRS_R(0.01);
    const coahrs_real nan_rate[2] = {(coahrs_real)NAN, COAHRS_R(0.0)};
    CoahrsBias before;
    int k, i;
    void coahrs_acc_filter_coeffs(coahrs_real tau, coahrs_real dt_, coahrs_real c[5]);
    coahrs_acc_filter_coeffs(p->acc_filter_tau, dt, coef);
    for (k = 0; k < steps; ++k) {
        const double t = k * (double)dt;
        const double a[3] = {sin(0.31 * t) + 0.5 * sin(0.07 * t), cos(0.23 * t), sin(0.17 * t + 1.0)};
        const double n = sqrt(a[0] * a[0] + a[1] * a[1] + a[2] * a[2]);
        coahrs_real q[4], r[6], d[3], rate[2];
        q[0] = (coahrs_real)cos(0.4 * t);
        for (i = 0; i < 3; ++i) {
            q[i + 1] = (coahrs_real)(sin(0.4 * t) * a[i] / n);
        }
        r[0] = 1 - 2 * (q[2] * q[2] + q[3] * q[3]);
        r[1] = 2 * (q[1] * q[2] - q[0] * q[3]);
        r[2] = 2 * (q[1] * q[3] + q[0] * q[2]);
        r[3] = 2 * (q[1] * q[2] + q[0] * q[3]);
        r[4] = 1 - 2 * (q[1] * q[1] + q[3] * q[3]);
        r[5] = 2 * (q[2] * q[3] - q[0] * q[1]);
        for (i = 0; i < 3; ++i) {
            d[i] = truth[i] - b->gyr[i];
        }
        for (i = 0; i < 2; ++i) {
            const coahrs_real x = r[3 * i] * d[0] + r[3 * i + 1] * d[1] + r[3 * i + 2] * d[2];
            const coahrs_real y = coef[0] * x + lp_state[2 * i];
            lp_state[2 * i] = coef[1] * x - coef[3] * y + lp_state[2 * i + 1];
            lp_state[2 * i + 1] = coef[2] * x - coef[4] * y;
            rate[i] = -y;
        }
        coahrs_bias_filter_step(b, p, q, coef, rate, 1, dt);
        for (i = 0; i < 3; ++i) {
            CHECK(fabs((double)b->gyr[i]) <= (double)p->bias_max);
        }
        if (k % 1000 == 500) {
            memcpy(&before, b, sizeof before);
            coahrs_bias_filter_step(b, p, q, coef, nan_rate, 1, dt);
            for (i = 0; i < 3; ++i) {
                CHECK(b->gyr[i] == before.gyr[i]);
            }
        }
    }
}

/* The Kalman filter in motion (coahrs_bias_filter_step) against its own measurement model (tumble):
 * it approaches b (all three components through the turning) at its designed pace, never leaves
 * ±bias_max, takes no non-finite step, and without measurements only its variance grows, to
 * σ₀² = bias_sigma_init². */
static void test_filter_in_motion(void) {
    CoahrsParams p = coahrs_params_extended_default;
    const coahrs_real truth[3] = {COAHRS_R(0.015), COAHRS_R(-0.01), COAHRS_R(0.02)}; /* rad/s: 0.9, 0.6, 1.1 °/s */
    coahrs_real coef[5];
    const coahrs_real dt = COAHRS_R(0.01);
    CoahrsBias b, before;
    int k, i;
    void coahrs_acc_filter_coeffs(coahrs_real tau, coahrs_real dt_, coahrs_real c[5]);
    coahrs_acc_filter_coeffs(p.acc_filter_tau, dt, coef);
    coahrs_bias_reset(&b, &p);
    tumble(&b, &p, truth, 12000); /* 120 s */
    for (i = 0; i < 3; ++i) { /* at VQF's pace (a steady state of 0.1 °/s): within 15 % after 120 s */
        CHECK_LE(fabs((double)(b.gyr[i] - truth[i])), 0.15 * fabs((double)truth[i]));
        CHECK((b.gyr[i] > COAHRS_R(0.0)) == (truth[i] > COAHRS_R(0.0)));
    }
    /* no measurement: the bias stays, its variance grows up to σ₀² and no further */
    memcpy(&before, &b, sizeof b);
    for (k = 0; k < 200000; ++k) {
        const coahrs_real q[4] = {COAHRS_R(1.0), COAHRS_R(0.0), COAHRS_R(0.0), COAHRS_R(0.0)};
        const coahrs_real zero[2] = {COAHRS_R(0.0), COAHRS_R(0.0)};
        coahrs_bias_filter_step(&b, &p, q, coef, zero, 0, COAHRS_R(0.1));
    }
    for (i = 0; i < 3; ++i) {
        CHECK(b.gyr[i] == before.gyr[i]);
        CHECK(b.p[4 * i] > before.p[4 * i]);
        CHECK_LE((double)b.p[4 * i], 1.0001 * (double)p.bias_sigma_init * (double)p.bias_sigma_init + 1e-12);
    }
    /* a bias beyond the bound: the estimate stops at it */
    p.bias_max = COAHRS_R(0.01);
    coahrs_bias_reset(&b, &p);
    for (k = 0; k < 3000; ++k) {
        const coahrs_real q[4] = {COAHRS_R(0.6), COAHRS_R(0.8), COAHRS_R(0.0), COAHRS_R(0.0)};
        const coahrs_real rate[2] = {COAHRS_R(-0.05), COAHRS_R(0.05)};
        coahrs_bias_filter_step(&b, &p, q, coef, rate, 1, dt);
        for (i = 0; i < 3; ++i) {
            CHECK(fabs((double)b.gyr[i]) <= (double)p.bias_max);
        }
    }
}

/* The wide prior's filter (bias_max / 2, until the first rest): on random biases of a calibrated
 * gyro (within the default prior's σ₀ = 0.5 °/s) it is never taken over and changes nothing, bit
 * for bit against a filter without it; on a consumer gyro's (3-5 °/s) it is taken over within a
 * minute and leaves a fifth of the narrow prior's error at most (after 60 s: 0.03-0.05 °/s against
 * 0.66-0.94 °/s). A rest ends it. */
static void test_wide_prior(void) {
    const CoahrsParams p = coahrs_params_extended_default;
    uint32_t seed = 17u;
    int trial, i;
    CHECK(COAHRS_R(2.0) * p.bias_sigma_init < p.bias_max); /* the defaults run it */
    for (trial = 0; trial < 8; ++trial) {
        const int consumer = trial % 2;
        coahrs_real truth[3], norm = COAHRS_R(0.0);
        CoahrsBias with, without;
        double err_with = 0.0, err_without = 0.0;
        for (i = 0; i < 3; ++i) {
            seed = seed * 1664525u + 1013904223u;
            truth[i] = (coahrs_real)((double)(seed >> 8) / 16777216.0 - 0.5);
            norm += truth[i] * truth[i];
        }
        seed = seed * 1664525u + 1013904223u;
        norm = (coahrs_real)((consumer ? 3.0 + 2.0 * (double)(seed >> 8) / 16777216.0
                                       : 0.5 * (double)(seed >> 8) / 16777216.0) *
                             0.017453292519943295 / sqrt((double)norm));
        for (i = 0; i < 3; ++i) {
            truth[i] *= norm;
        }
        coahrs_bias_reset(&with, &p);
        coahrs_bias_reset(&without, &p);
        CHECK(with.wide == COAHRS_R(1.0));
        without.wide = COAHRS_R(0.0);
        tumble(&with, &p, truth, 6000);
        tumble(&without, &p, truth, 6000);
        for (i = 0; i < 3; ++i) {
            err_with += (double)((with.gyr[i] - truth[i]) * (with.gyr[i] - truth[i]));
            err_without += (double)((without.gyr[i] - truth[i]) * (without.gyr[i] - truth[i]));
        }
        if (consumer) {
            CHECK(with.wide == COAHRS_R(0.0));
            CHECK_LE(sqrt(err_with), 0.2 * sqrt(err_without)); /* measured 0.05-0.07 times */
        } else {
            CHECK(with.wide == COAHRS_R(1.0));
            for (i = 0; i < 3; ++i) {
                CHECK(with.gyr[i] == without.gyr[i]);
            }
            for (i = 0; i < 9; ++i) {
                CHECK(with.p[i] == without.p[i]);
            }
        }
    }
    { /* a rest ends it: the bias is measured, the prior no longer matters */
        CoahrsBias b;
        const coahrs_real rate[3] = {COAHRS_R(0.01), COAHRS_R(0.0), COAHRS_R(0.0)};
        coahrs_bias_reset(&b, &p);
        coahrs_bias_learn_at_rest(&b, &p, rate, COAHRS_R(0.1), COAHRS_R(0.01));
        CHECK(b.wide == COAHRS_R(0.0));
    }
    { /* a prior as wide as bias_max / 2: nothing to run */
        CoahrsParams wide = p;
        CoahrsBias b;
        wide.bias_sigma_init = COAHRS_R(0.5) * wide.bias_max;
        coahrs_bias_reset(&b, &wide);
        CHECK(b.wide == COAHRS_R(0.0));
    }
}

/* A rest's marks: with random periods and steps, and the bias stepped by random amounts on each
 * rest sample before its mark (as the observer averages, then marks), the end of the rest
 * restores the bias of one to two periods before it; a rest shorter than that goes back to the
 * bias after its first sample, never to the one from before it; a new rest starts the marks
 * again. */
static void test_rest_end_takes_back_the_marks(void) {
    CheckRng r = check_rng(11);
    int trial;
    for (trial = 0; trial < 200; ++trial) {
        const CoahrsParams p = coahrs_params_extended_default;
        const double period = check_rng_range(&r, 0.05, 0.5);
        const double dt = check_rng_range(&r, 0.002, 0.03);
        const long n = 1 + (long)check_rng_range(&r, 0.0, 3.0 / dt);
        double hist[400][3]; /* the bias after each rest sample's step */
        CoahrsBias b;
        long k, j;
        int i;
        check_context("trial %d (period %.3f s, dt %.4f s, %ld samples)", trial, period, dt, n);
        coahrs_bias_reset(&b, &p);
        for (i = 0; i < 3; ++i) {
            b.gyr[i] = (coahrs_real)(check_rng_range(&r, -0.02, 0.02));
        }
        for (k = 0; k < n && k < 400; ++k) {
            for (i = 0; i < 3; ++i) {
                b.gyr[i] += (coahrs_real)check_rng_range(&r, -1e-4, 1e-4);
                hist[k][i] = (double)b.gyr[i];
            }
            coahrs_bias_rest_mark(&b, k == 0, (coahrs_real)period, (coahrs_real)dt);
        }
        coahrs_bias_rest_end(&b);
        /* the restored bias is one of those after a step, between one and two periods before the
         * end (or the first sample's, for a short rest), to a step's rounding */
        {
            const long last = (n < 400 ? n : 400) - 1;
            int found = 0;
            for (j = 0; j <= last && !found; ++j) {
                const double age = (double)(last - j) * dt;
                /* marks are whole steps apart: at most period + dt */
                const int in_window = (age >= period - 1.5 * dt && age <= 2.0 * (period + dt) + 1.5 * dt) || j == 0;
                if (in_window && fabs(hist[j][0] - (double)b.gyr[0]) <= 1e-12 && fabs(hist[j][1] - (double)b.gyr[1]) <= 1e-12 &&
                    fabs(hist[j][2] - (double)b.gyr[2]) <= 1e-12) {
                    found = 1;
                    if (j == 0) {
                        CHECK_MSG((double)last * dt < 2.0 * (period + dt) + 1.5 * dt, "back to the start after %.3f s", (double)last * dt);
                    }
                }
            }
            CHECK_MSG(found, "the restored bias is none of one to two periods before the end");
        }
    }
    check_context("");
}

/* coahrs_bias_filter_restart: the low-passes start from zero as at the reset, so a filter whose
 * low-passes ran through any history and were restarted takes, from then on, bit for bit the steps
 * of a reset filter with the same bias and variances (random attitudes, rates and steps, 20 trials);
 * without the restart the history shows (the check that the property can fail). */
static void test_filter_restart(void) {
    const CoahrsParams p = coahrs_params_extended_default;
    CheckRng r = check_rng(29);
    coahrs_real coef[5];
    int trial, k, i, differs = 0;
    void coahrs_acc_filter_coeffs(coahrs_real tau, coahrs_real dt_, coahrs_real c[5]);
    for (trial = 0; trial < 20; ++trial) {
        const coahrs_real dt = (coahrs_real)check_rng_range(&r, 0.002, 0.05);
        CoahrsBias a, fresh, kept;
        coahrs_acc_filter_coeffs(p.acc_filter_tau, dt, coef);
        coahrs_bias_reset(&a, &p);
        for (k = 0; k < 300; ++k) { /* a history: turning, with corrections */
            coahrs_real q[4], rate[2];
            check_rand_quat(&r, q);
            rate[0] = (coahrs_real)check_rng_range(&r, -0.02, 0.02);
            rate[1] = (coahrs_real)check_rng_range(&r, -0.02, 0.02);
            coahrs_bias_filter_step(&a, &p, q, coef, rate, k % 3 != 0, dt);
        }
        memcpy(&kept, &a, sizeof a);
        coahrs_bias_filter_restart(&a);
        coahrs_bias_reset(&fresh, &p);
        memcpy(fresh.gyr, a.gyr, sizeof a.gyr);
        memcpy(fresh.p, a.p, sizeof a.p);
        memcpy(fresh.wide_gyr, a.wide_gyr, sizeof a.wide_gyr);
        memcpy(fresh.wide_p, a.wide_p, sizeof a.wide_p);
        fresh.wide = a.wide;
        for (k = 0; k < 200; ++k) {
            coahrs_real q[4], rate[2];
            check_rand_quat(&r, q);
            rate[0] = (coahrs_real)check_rng_range(&r, -0.02, 0.02);
            rate[1] = (coahrs_real)check_rng_range(&r, -0.02, 0.02);
            coahrs_bias_filter_step(&a, &p, q, coef, rate, 1, dt);
            coahrs_bias_filter_step(&fresh, &p, q, coef, rate, 1, dt);
            coahrs_bias_filter_step(&kept, &p, q, coef, rate, 1, dt);
        }
        for (i = 0; i < 3; ++i) {
            CHECK(a.gyr[i] == fresh.gyr[i]);
            differs = differs || kept.gyr[i] != a.gyr[i];
        }
        for (i = 0; i < 12; ++i) {
            CHECK(a.r_lp[i] == fresh.r_lp[i]);
        }
    }
    CHECK(differs);
}

int main(void) {
    test_at_rest();
    test_rest_end_takes_back_the_marks();
    test_wide_prior();
    test_in_motion();
    test_filter_in_motion();
    test_filter_restart();
    return check_report("test_bias");
}
