/**
 * Unit tests of the gyro bias estimate (bias.h) on its own, both precisions: the average at rest
 * converges to the low-passed rate and stays within ±bias_max; the integral action in motion
 * steps against the error with the gains of docs/algorithm.md (2·bias_gain·Δt on the inclination,
 * 2·bias_gain_head·Δt on the heading, only while the field is trusted), not after an outage, and
 * never stores a non-finite bias.
 */
#include <math.h>

#include "check.h"
#include "coahrs/bias.h"

static void test_at_rest(void) {
    const CoahrsParams p = coahrs_params_extended_default;
    const coahrs_real rate[3] = {COAHRS_R(0.01), COAHRS_R(-0.02), COAHRS_R(0.005)}; /* rad/s, < bias_max */
    const coahrs_real fast[3] = {COAHRS_R(1.0), COAHRS_R(-1.0), COAHRS_R(0.0)};     /* beyond ±bias_max */
    const coahrs_real k = COAHRS_R(0.01);
    CoahrsBias b;
    int i;
    coahrs_bias_reset(&b);
    CHECK(b.gyr[0] == COAHRS_R(0.0) && b.gyr[1] == COAHRS_R(0.0) && b.gyr[2] == COAHRS_R(0.0));
    coahrs_bias_learn_at_rest(&b, &p, rate, k);
    CHECK_NEAR(b.gyr[0], 0.01 * 0.01, 1e-9); /* first step: k·rate */
    for (i = 1; i < 3000; ++i) {
        coahrs_bias_learn_at_rest(&b, &p, rate, k);
    }
    /* (1 − k)^3000 ≈ 8e-14 */
    for (i = 0; i < 3; ++i) {
        CHECK_NEAR(b.gyr[i], rate[i], CHECK_TOL(1e-12, 1e-7));
    }
    for (i = 0; i < 3000; ++i) {
        coahrs_bias_learn_at_rest(&b, &p, fast, k);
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
    coahrs_bias_reset(&b);
    coahrs_bias_learn_in_motion(&b, &p, z_b, e, e, 1, dt, 1, dt, p.bias_gain_head);
    CHECK_NEAR(b.gyr[0], -2.0 * (double)p.bias_gain * 0.01 * 1e-4, CHECK_TOL(1e-15, 1e-9));
    CHECK_NEAR(b.gyr[1], 2.0 * (double)p.bias_gain * 0.01 * 2e-4, CHECK_TOL(1e-15, 1e-9));
    CHECK_NEAR(b.gyr[2], -2.0 * (double)p.bias_gain_head * 0.01 * 3e-4, CHECK_TOL(1e-15, 1e-11));
    /* a field not trusted: the vertical part does not move (the inclination cannot see it here) */
    coahrs_bias_reset(&b);
    coahrs_bias_learn_in_motion(&b, &p, z_b, e, e, 1, dt, 0, dt, p.bias_gain_head);
    CHECK(b.gyr[0] < COAHRS_R(0.0) && b.gyr[1] > COAHRS_R(0.0));
    CHECK_NEAR(b.gyr[2], 0.0, CHECK_TOL(1e-18, 1e-12));
    /* after an outage (an interval over 0.2 s) no step at all */
    coahrs_bias_reset(&b);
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
        coahrs_bias_reset(&b);
        for (i = 0; i < 1000; ++i) {
            coahrs_bias_learn_in_motion(&b, &p, z_b, big, big, 1, dt, 1, dt, p.bias_gain_head);
        }
        CHECK(b.gyr[0] == -p.bias_max && b.gyr[1] == -p.bias_max);
        CHECK(b.gyr[2] < COAHRS_R(0.0) && b.gyr[2] >= -p.bias_max);
    }
}

int main(void) {
    test_at_rest();
    test_in_motion();
    return check_report("test_bias");
}
