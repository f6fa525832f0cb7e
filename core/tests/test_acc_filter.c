/**
 * Unit tests of the accelerometer filter (acc_filter.h) on its own, both precisions: the
 * Butterworth coefficients have DC gain 1 and are finite for any step; a steady input comes out
 * exactly; the step response is the continuous second-order Butterworth one (corner √2/(2πτ));
 * gravity seen by a rotating body comes out without lag (the filter runs in the gyro-integrated
 * frame); a step of 2τ or more is not filtered; a new τ recomputes the coefficients; the time
 * constant that follows the data falls to tau_clean on a clean input and is tau again where the
 * input departs from the filtered gravity (in direction alone too), and is off where it should be.
 */
#include <math.h>
#include <string.h>

#include "check.h"
#include "coahrs/acc_filter.h"

static void test_coefficients(void) {
    const double taus[] = {0.05, 0.5, 3.159, 100.0};
    const double dts[] = {0.001, 0.01, 0.1, 1.0, 1e30};
    size_t i;
    size_t j;
    for (i = 0; i < sizeof taus / sizeof taus[0]; ++i) {
        for (j = 0; j < sizeof dts / sizeof dts[0]; ++j) {
            coahrs_real c[5];
            double b;
            double a;
            coahrs_acc_filter_coeffs((coahrs_real)taus[i], (coahrs_real)dts[j], c);
            CHECK(check_all_finite(c, 5));
            b = (double)c[0] + (double)c[1] + (double)c[2];
            a = 1.0 + (double)c[3] + (double)c[4];
            /* DC gain 1: b0 + b1 + b2 = 1 + a1 + a2 (both ≈ cc² for a short step: compared
             * absolutely, to rounding) */
            CHECK_NEAR(b, a, 8.0 * (double)COAHRS_EPS);
            CHECK(c[1] == COAHRS_R(2.0) * c[0] && c[2] == c[0]);
            /* stable: both poles inside the unit circle (|a2| < 1, |a1| < 1 + a2; for a step
             * very short against τ the poles are within rounding of 1) */
            CHECK(fabs((double)c[4]) <= 1.0 && fabs((double)c[3]) <= 1.0 + (double)c[4] + 4.0 * (double)COAHRS_EPS);
            if (dts[j] >= 0.01 * taus[i]) {
                CHECK(fabs((double)c[4]) < 1.0 && fabs((double)c[3]) < 1.0 + (double)c[4]);
            }
        }
    }
}

/* Runs n samples of a fixed body-axes input through a filter in the identity frame. */
static void run_fixed(CoahrsAccFilter *f, coahrs_real tau, const coahrs_real x[3], coahrs_real dt, long n,
                      coahrs_real out[3]) {
    const coahrs_real q[4] = {COAHRS_R(1.0), COAHRS_R(0.0), COAHRS_R(0.0), COAHRS_R(0.0)};
    long k;
    for (k = 0; k < n; ++k) {
        coahrs_real u[3];
        (void)coahrs_acc_filter_update(f, tau, COAHRS_R(0.0), COAHRS_R(0.03), COAHRS_R(0.0), q, x, dt, u);
        out[0] = f->z[6];
        out[1] = f->z[7];
        out[2] = f->z[8];
    }
}

static void test_steady_and_step(void) {
    const coahrs_real id[4] = {COAHRS_R(1.0), COAHRS_R(0.0), COAHRS_R(0.0), COAHRS_R(0.0)};
    const coahrs_real tau = COAHRS_R(1.0);
    const coahrs_real dt = COAHRS_R(0.01);
    const coahrs_real x0[3] = {COAHRS_R(0.3), COAHRS_R(-0.2), COAHRS_R(-9.8)};
    const coahrs_real x1[3] = {COAHRS_R(1.3), COAHRS_R(-0.2), COAHRS_R(-9.8)};
    CoahrsAccFilter f;
    coahrs_real y[3];
    long k;
    double worst = 0.0;
    double peak = 0.0;
    coahrs_acc_filter_reset(&f, id);
    coahrs_acc_filter_start(&f, tau, id, x0, dt);
    CHECK(f.dt == dt);
    f.warm_time = COAHRS_R(1e30); /* the Butterworth itself, after the warm-up (test_warm_up) */
    /* steady: the output is the input, exactly (the form carries deviations only) */
    run_fixed(&f, tau, x0, dt, 500, y);
    CHECK(memcmp(y, x0, sizeof y) == 0);
    /* a unit step on x: y(t) = 1 − e^{−t/τ} (cos t/τ + sin t/τ) for ω_c = √2/τ, ζ = 1/√2 */
    for (k = 1; k <= 800; ++k) {
        const double t = (double)k * 0.01;
        const double ref = 1.0 - exp(-t) * (cos(t) + sin(t));
        run_fixed(&f, tau, x1, dt, 1, y);
        if (fabs((double)y[0] - 0.3 - ref) > worst) {
            worst = fabs((double)y[0] - 0.3 - ref);
        }
        if ((double)y[0] - 1.3 > peak) {
            peak = (double)y[0] - 1.3;
        }
    }
    check_detail("step response: worst |y − y_ref| %.3g, overshoot %.3g", worst, peak);
    CHECK_LE(worst, 0.005);                  /* bilinear transform at dt = τ/100 */
    CHECK(peak > 0.03 && peak < 0.05);       /* Butterworth: 4.3 % */
    CHECK_NEAR(y[1], -0.2, CHECK_TOL(1e-12, 1e-6)); /* the other axes did not move */
}

/* The warm-up: for the first τ after the start the output is the running mean of the samples
 * (the start's included) and the filter is held steady at it; then the Butterworth goes on from
 * that mean. A start from an explicit attitude (reset only) has no warm-up. */
static void test_warm_up(void) {
    const coahrs_real id[4] = {COAHRS_R(1.0), COAHRS_R(0.0), COAHRS_R(0.0), COAHRS_R(0.0)};
    const coahrs_real tau = COAHRS_R(0.505); /* 50 samples of 0.01 s, the start's included */
    const coahrs_real dt = COAHRS_R(0.01);
    const coahrs_real x0[3] = {COAHRS_R(3.0), COAHRS_R(0.0), COAHRS_R(-9.8)};
    const coahrs_real x1[3] = {COAHRS_R(-1.0), COAHRS_R(0.0), COAHRS_R(-9.8)};
    CoahrsAccFilter f;
    coahrs_real f_n[3];
    double worst = 0.0;
    long k;
    coahrs_acc_filter_reset(&f, id);
    CHECK(!coahrs_acc_filter_warming(&f, tau));
    coahrs_acc_filter_start(&f, tau, id, x0, dt);
    CHECK(f.warm_time == dt && f.warm_n == COAHRS_R(1.0));
    for (k = 1; k < 50; ++k) {
        /* the mean of x0 and k samples of x1: x = (3 − k)/(k + 1) */
        const double mean_x = (3.0 - (double)k) / ((double)k + 1.0);
        const double norm = sqrt(mean_x * mean_x + 9.8 * 9.8);
        coahrs_acc_filter_tick(&f, dt);
        CHECK(coahrs_acc_filter_warming(&f, tau));
        CHECK(coahrs_acc_filter_update(&f, tau, COAHRS_R(0.0), COAHRS_R(0.03), COAHRS_R(0.0), id, x1, dt, f_n));
        worst = fabs((double)f_n[0] - mean_x / norm) > worst ? fabs((double)f_n[0] - mean_x / norm) : worst;
    }
    check_detail("warm-up: worst |f − running mean| %.3g", worst);
    CHECK_LE(worst, CHECK_TOL(1e-14, 1e-6));
    /* after τ: the filter runs on from the mean, steady there, towards x1 */
    coahrs_acc_filter_tick(&f, dt);
    CHECK(!coahrs_acc_filter_warming(&f, tau));
    CHECK(coahrs_acc_filter_update(&f, tau, COAHRS_R(0.0), COAHRS_R(0.03), COAHRS_R(0.0), id, x1, dt, f_n));
    /* between the mean's direction (x = −0.92: −0.0935) and x1's (−0.1015) */
    CHECK(f_n[0] < COAHRS_R(-0.0934) && f_n[0] > COAHRS_R(-0.1016));
}

static void test_rotating_body_no_lag(void) {
    /* gravity fixed in the earth (NED: the specific force at rest points up, −ẑ), the body turning
     * at 1 rad/s about a tilted axis; the frame predicted with the gyro's increments */
    const coahrs_real tau = COAHRS_R(3.159);
    const coahrs_real dt = COAHRS_R(0.01);
    const coahrs_real up[3] = {COAHRS_R(0.0), COAHRS_R(0.0), COAHRS_R(-9.81)};
    coahrs_real q[4] = {COAHRS_R(0.9), COAHRS_R(0.1), COAHRS_R(-0.3), COAHRS_R(0.2)};
    const coahrs_real w[3] = {COAHRS_R(0.6), COAHRS_R(0.0), COAHRS_R(0.8)};
    CoahrsAccFilter f;
    double worst = 0.0;
    long k;
    (void)coahrs_quat_normalize(q);
    {
        coahrs_real qc[4];
        coahrs_real acc[3];
        coahrs_quat_conj(q, qc);
        coahrs_quat_rotate(qc, up, acc);
        coahrs_acc_filter_reset(&f, q);
        coahrs_acc_filter_start(&f, tau, q, acc, dt);
    }
    f.warm_time = COAHRS_R(1e30); /* the filter after its warm-up (test_warm_up) */
    for (k = 0; k < 2000; ++k) {
        coahrs_real rv[3];
        coahrs_real dq[4];
        coahrs_real qc[4];
        coahrs_real acc[3];
        coahrs_real f_n[3];
        int i;
        for (i = 0; i < 3; ++i) {
            rv[i] = w[i] * dt;
        }
        coahrs_quat_from_rotvec(rv, dq);
        coahrs_quat_mul(q, dq, q);
        (void)coahrs_quat_normalize(q);
        coahrs_acc_filter_predict(&f, dq);
        coahrs_quat_conj(q, qc);
        coahrs_quat_rotate(qc, up, acc); /* what the accelerometer reads */
        CHECK(coahrs_acc_filter_update(&f, tau, COAHRS_R(0.0), COAHRS_R(0.03), COAHRS_R(0.0), q, acc, dt, f_n));
        for (i = 0; i < 3; ++i) {
            const double d = fabs((double)f_n[i] - (i == 2 ? -1.0 : 0.0));
            worst = d > worst ? d : worst;
        }
    }
    check_detail("rotating body: worst direction error %.3g", worst);
    CHECK_LE(worst, CHECK_TOL(1e-9, 1e-4));
}

static void test_long_step_and_retune(void) {
    const coahrs_real id[4] = {COAHRS_R(1.0), COAHRS_R(0.0), COAHRS_R(0.0), COAHRS_R(0.0)};
    const coahrs_real x0[3] = {COAHRS_R(0.0), COAHRS_R(0.0), COAHRS_R(-9.8)};
    const coahrs_real x1[3] = {COAHRS_R(0.0), COAHRS_R(9.8), COAHRS_R(0.0)};
    CoahrsAccFilter f;
    coahrs_real f_n[3];
    coahrs_real c[5];
    coahrs_acc_filter_reset(&f, id);
    coahrs_acc_filter_start(&f, COAHRS_R(0.1), id, x0, COAHRS_R(0.01));
    f.warm_time = COAHRS_R(1e30); /* after the warm-up (test_warm_up) */
    /* a step of 2τ or more: not filtered, the output is this sample */
    CHECK(coahrs_acc_filter_update(&f, COAHRS_R(0.1), COAHRS_R(0.0), COAHRS_R(0.03), COAHRS_R(0.0), id, x1, COAHRS_R(0.25), f_n));
    CHECK_NEAR(f_n[1], 1.0, CHECK_TOL(1e-15, 1e-7));
    CHECK(check_all_finite(f.coef, 5));
    /* a new τ: the coefficients of the step in use, for that τ */
    coahrs_acc_filter_retune(&f, COAHRS_R(2.0));
    coahrs_acc_filter_coeffs(COAHRS_R(2.0), f.dt, c);
    CHECK(memcmp(c, f.coef, sizeof c) == 0);
    /* never seeded (no step yet): retune leaves the zero coefficients */
    coahrs_acc_filter_reset(&f, id);
    coahrs_acc_filter_retune(&f, COAHRS_R(2.0));
    CHECK(f.coef[0] == COAHRS_R(0.0) && f.dt == COAHRS_R(0.0));
}

/* Runs n samples of x through the filter with its time constant following the data, as the
 * extended variant does (identity frame: the filter's frame is body axes). */
static void run_adapt(CoahrsAccFilter *f, coahrs_real tau, coahrs_real tau_clean, const coahrs_real x[3], coahrs_real dt,
                      long n) {
    const coahrs_real q[4] = {COAHRS_R(1.0), COAHRS_R(0.0), COAHRS_R(0.0), COAHRS_R(0.0)};
    long k;
    for (k = 0; k < n; ++k) {
        coahrs_real u[3];
        coahrs_acc_filter_tick(f, dt);
        (void)coahrs_acc_filter_update(f, tau, tau_clean, COAHRS_R(0.03), COAHRS_R(9.81), q, x, dt, u);
    }
}

static void test_adapt(void) {
    const coahrs_real id[4] = {COAHRS_R(1.0), COAHRS_R(0.0), COAHRS_R(0.0), COAHRS_R(0.0)};
    const coahrs_real tau = COAHRS_R(3.0);
    const coahrs_real tau_clean = COAHRS_R(0.5);
    const coahrs_real dt = COAHRS_R(0.01);
    const coahrs_real g[3] = {COAHRS_R(0.0), COAHRS_R(0.0), COAHRS_R(9.81)};
    /* 1 m/s² across gravity: the norm changes by 0.5 %, the direction by 5.8° */
    const coahrs_real tilted[3] = {COAHRS_R(1.0), COAHRS_R(0.0), COAHRS_R(9.759)};
    const coahrs_real nan3[3] = {(coahrs_real)NAN, COAHRS_R(0.0), COAHRS_R(9.81)};
    coahrs_real c[5];
    coahrs_real dev2;
    CoahrsAccFilter f;
    coahrs_acc_filter_reset(&f, id);
    coahrs_acc_filter_start(&f, tau, id, g, dt);
    CHECK(f.tau_now == tau && f.dev2 < COAHRS_R(0.0));
    /* over the warm-up (τ from the start): nothing measured, τ kept */
    run_adapt(&f, tau, tau_clean, g, dt, 250);
    CHECK(f.tau_now == tau && f.dev2 < COAHRS_R(0.0));
    /* gravity alone: the departure falls from the tolerance (√D halves every 1.4 s), τ to tau_clean,
     * the coefficients its own */
    run_adapt(&f, tau, tau_clean, g, dt, 500);
    CHECK(f.tau_now < COAHRS_R(0.5) * (tau + tau_clean) && f.tau_now > tau_clean * COAHRS_R(1.02));
    run_adapt(&f, tau, tau_clean, g, dt, 2500);
    CHECK(f.dev2 >= COAHRS_R(0.0) && f.dev2 < COAHRS_R(1e-12));
    CHECK(f.tau_now < tau_clean * COAHRS_R(1.02) && f.tau_now >= tau_clean);
    coahrs_acc_filter_coeffs(f.tau_now, dt, c);
    CHECK(memcmp(c, f.coef, sizeof c) == 0);
    /* an acceleration across g: τ back at tau exactly within about a second */
    run_adapt(&f, tau, tau_clean, tilted, dt, 150);
    CHECK(f.tau_now == tau);
    coahrs_acc_filter_coeffs(tau, dt, c);
    CHECK(memcmp(c, f.coef, sizeof c) == 0);
    /* a non-finite sample changes nothing */
    dev2 = f.dev2;
    coahrs_acc_filter_adapt(&f, tau, tau_clean, COAHRS_R(0.03), nan3, COAHRS_R(9.81), dt);
    CHECK(f.dev2 == dev2 && f.tau_now == tau);
    /* off: tau_clean 0 or not below tau, g not known, no step */
    coahrs_acc_filter_start(&f, tau, id, g, dt);
    run_adapt(&f, tau, COAHRS_R(0.0), g, dt, 1500);
    CHECK(f.tau_now == tau && f.dev2 < COAHRS_R(0.0));
    run_adapt(&f, tau, tau, g, dt, 100);
    CHECK(f.tau_now == tau && f.dev2 < COAHRS_R(0.0));
    coahrs_acc_filter_adapt(&f, tau, tau_clean, COAHRS_R(0.03), g, COAHRS_R(0.0), dt);
    coahrs_acc_filter_adapt(&f, tau, tau_clean, COAHRS_R(0.03), g, COAHRS_R(9.81), COAHRS_R(0.0));
    CHECK(f.tau_now == tau && f.dev2 < COAHRS_R(0.0));
    /* a retune starts from the new τ */
    run_adapt(&f, tau, tau_clean, g, dt, 500);
    CHECK(f.tau_now < tau);
    coahrs_acc_filter_retune(&f, COAHRS_R(2.0));
    CHECK(f.tau_now == COAHRS_R(2.0));
}

int main(void) {
    test_coefficients();
    test_steady_and_step();
    test_warm_up();
    test_rotating_body_no_lag();
    test_long_step_and_retune();
    test_adapt();
    return check_report("test_acc_filter");
}
