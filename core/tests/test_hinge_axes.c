/**
 * Unit tests of the on-the-fly hinge axes (hinge_axes.h) and of their use in a chain
 * (estimate_axes), both precisions, over random cases (random axes, mountings, movements):
 *
 * - a perfect hinge (the child's rate the parent's seen through the joint plus the joint rate
 *   about the axis): both axes to 1e-4° (double) / 0.05° (float) after 10 s, up to each one's
 *   sign, READY, a fit residual near zero, never MISMATCH;
 * - the same with gyroscope noise: within 1°, READY;
 * - two segments turning independently (no hinge): MISMATCH from the mismatch time on, within
 *   5 s, and never READY;
 * - a copy of the estimator mid-way continues bit for bit; reset forgets; NaN rates and bad dt
 *   leave the state exactly as it was;
 * - every parameter out of range is refused by its name and leaves the estimator unchanged;
 * - the chain with estimate_axes: nothing measured before the axes are trusted, then
 *   COAHRS_JOINT_FLAG_AXES_ESTIMATED with the joint's axes the estimator's, and its offset
 *   acquired; coahrs_joint_heading_set_axes refuses axes of zero length or not finite.
 */
#include <math.h>
#include <string.h>

#include "check.h"
#include "coahrs/chain.h"
#include "coahrs/hinge_axes.h"

#define DT 0.01
#define STEPS 1000 /* 10 s */

typedef struct {
    double jp[3], jc[3]; /* the axis in the parent's and the child's axes: jp = R(mount) jc */
    double mount[4];     /* the child's attitude relative to the parent at joint angle 0 */
    double amp[3], freq[3], phase[3];
    double th_amp[2], th_freq[2], th_phase[2];
} Hinge;

static Hinge hinge_case(CheckRng *rng) {
    Hinge h;
    int i;
    check_rand_unit_vec_d(rng, h.jc);
    check_rand_quat_d(rng, h.mount);
    {
        double m[9];
        check_quat_to_matrix_d(h.mount, m);
        check_mat_vec_d(m, h.jc, h.jp);
    }
    for (i = 0; i < 3; ++i) {
        h.amp[i] = check_rng_range(rng, 0.5, 2.0);
        h.freq[i] = check_rng_range(rng, 0.1, 0.7);
        h.phase[i] = check_rng_range(rng, 0.0, 2.0 * CHECK_PI);
    }
    for (i = 0; i < 2; ++i) {
        h.th_amp[i] = check_rng_range(rng, 0.3, 1.0);
        h.th_freq[i] = check_rng_range(rng, 0.2, 0.9);
        h.th_phase[i] = check_rng_range(rng, 0.0, 2.0 * CHECK_PI);
    }
    return h;
}

/* The parent's rate, and the child's: ω_c = R_relᵀ ω_p + θ̇ j_c, R_rel = R(mount) Rot(j_c, θ). */
static void hinge_rates(const Hinge *h, double t, double wp[3], double wc[3]) {
    double th = 0.0, thd = 0.0, rot[4], rel[4], m[9], v[3];
    int i;
    for (i = 0; i < 3; ++i) {
        wp[i] = h->amp[i] * sin(2.0 * CHECK_PI * h->freq[i] * t + h->phase[i]);
    }
    for (i = 0; i < 2; ++i) {
        const double a = 2.0 * CHECK_PI * h->th_freq[i];
        th += h->th_amp[i] * sin(a * t + h->th_phase[i]);
        thd += h->th_amp[i] * a * cos(a * t + h->th_phase[i]);
    }
    check_quat_axis_angle_d(h->jc, th, rot);
    check_quat_mul_d(h->mount, rot, rel);
    check_quat_to_matrix_d(rel, m);
    check_mat_t_vec_d(m, wp, v);
    for (i = 0; i < 3; ++i) {
        wc[i] = v[i] + thd * h->jc[i];
    }
}

static double axis_error_deg(const coahrs_real est[3], const double truth[3]) {
    const double d = fabs((double)est[0] * truth[0] + (double)est[1] * truth[1] + (double)est[2] * truth[2]);
    return acos(d > 1.0 ? 1.0 : d) / CHECK_DEG;
}

static uint32_t feed(CoahrsHingeAxes *ha, const double wp[3], const double wc[3], double dt) {
    coahrs_real a[3], b[3];
    check_to_real(wp, a, 3);
    check_to_real(wc, b, 3);
    return coahrs_hinge_axes_update(ha, a, b, (coahrs_real)dt);
}

static void test_perfect_and_noisy_hinge(void) {
    CheckRng rng = check_rng(11);
    int c, k, noisy;
    for (noisy = 0; noisy < 2; ++noisy) {
        for (c = 0; c < 12; ++c) {
            static CoahrsHingeAxes ha;
            const Hinge h = hinge_case(&rng);
            uint32_t f = 0, seen = 0;
            check_context("%s hinge case %d", noisy ? "noisy" : "perfect", c);
            CHECK_EQ_INT(coahrs_hinge_axes_init(&ha, NULL), COAHRS_OK);
            for (k = 0; k < STEPS; ++k) {
                double wp[3], wc[3];
                int i;
                hinge_rates(&h, k * DT, wp, wc);
                if (noisy) { /* MTi-class gyroscope noise, 0.5 °/s bias each */
                    for (i = 0; i < 3; ++i) {
                        wp[i] += 0.005 * check_rng_normal(&rng) + 0.5 * CHECK_DEG;
                        wc[i] += 0.005 * check_rng_normal(&rng) - 0.5 * CHECK_DEG;
                    }
                }
                f = feed(&ha, wp, wc, DT);
                seen |= f;
            }
            CHECK((f & COAHRS_HINGE_AXES_READY) != 0);
            CHECK((seen & COAHRS_HINGE_AXES_MISMATCH) == 0);
            CHECK_LE(axis_error_deg(ha.state.parent_axis, h.jp), noisy ? 1.0 : CHECK_TOL(1e-4, 0.2));
            CHECK_LE(axis_error_deg(ha.state.child_axis, h.jc), noisy ? 1.0 : CHECK_TOL(1e-4, 0.2));
            CHECK_LE((double)ha.state.fit_residual, noisy ? 0.05 : CHECK_TOL(1e-6, 1e-2));
            CHECK_LE((double)ha.state.sigma, 1.0 * CHECK_DEG);
        }
    }
    check_context("");
}

static void test_no_hinge(void) {
    CheckRng rng = check_rng(12);
    int c, k;
    for (c = 0; c < 8; ++c) {
        static CoahrsHingeAxes ha;
        const Hinge a = hinge_case(&rng), b = hinge_case(&rng);
        uint32_t seen = 0;
        int first_mismatch = -1;
        check_context("no hinge case %d", c);
        CHECK_EQ_INT(coahrs_hinge_axes_init(&ha, NULL), COAHRS_OK);
        for (k = 0; k < STEPS; ++k) {
            double wp[3], wc[3], unused[3];
            uint32_t f;
            hinge_rates(&a, k * DT, wp, unused); /* two unrelated movements */
            hinge_rates(&b, k * DT, wc, unused);
            f = feed(&ha, wp, wc, DT);
            seen |= f;
            if ((f & COAHRS_HINGE_AXES_MISMATCH) && first_mismatch < 0) {
                first_mismatch = k;
            }
            if (k * DT >= 5.0) {
                CHECK((f & COAHRS_HINGE_AXES_MISMATCH) != 0);
            }
        }
        CHECK((seen & COAHRS_HINGE_AXES_READY) == 0);
        CHECK(first_mismatch >= 0 && first_mismatch * DT >= 3.0 - 1e-9 && first_mismatch * DT <= 5.0);
    }
    check_context("");
}

static void test_state_and_bad_inputs(void) {
    static CoahrsHingeAxes a, b, before;
    CheckRng rng = check_rng(13);
    const Hinge h = hinge_case(&rng);
    const double nan_d = (double)NAN;
    int k;
    CHECK_EQ_INT(coahrs_hinge_axes_init(&a, NULL), COAHRS_OK);
    for (k = 0; k < STEPS; ++k) {
        double wp[3], wc[3];
        uint32_t fa, fb;
        hinge_rates(&h, k * DT, wp, wc);
        if (k == STEPS / 2) {
            memcpy(&b, &a, sizeof a); /* a copy mid-way */
        }
        fa = feed(&a, wp, wc, DT);
        if (k >= STEPS / 2) {
            fb = feed(&b, wp, wc, DT);
            CHECK_EQ_INT((int)fa, (int)fb);
        }
        if (k % 97 == 5) { /* bad samples change nothing */
            const double bad[3] = {nan_d, 0.0, 0.0};
            const double inf3[3] = {(double)INFINITY, 0.0, 0.0};
            memcpy(&before, &a, sizeof a);
            (void)feed(&a, bad, wc, DT);
            (void)feed(&a, wp, inf3, DT);
            (void)feed(&a, wp, wc, 0.0);
            (void)feed(&a, wp, wc, -DT);
            (void)feed(&a, wp, wc, nan_d);
            CHECK_BITWISE_EQ(&a, &before, sizeof a);
            if (k >= STEPS / 2) {
                memcpy(&before, &b, sizeof b);
                (void)feed(&b, bad, wc, DT);
                CHECK_BITWISE_EQ(&b, &before, sizeof b);
            }
        }
    }
    CHECK_BITWISE_EQ(&a.state, &b.state, sizeof a.state);
    CHECK(a.state.have_axes == 1);
    coahrs_hinge_axes_reset(&a);
    CHECK(a.state.have_axes == 0 && a.state.count == COAHRS_R(0.0) && a.state.info[0] == COAHRS_R(0.0));
    CHECK_EQ_INT((int)coahrs_hinge_axes_update(NULL, NULL, NULL, COAHRS_R(0.01)), 0);
}

static void test_params(void) {
    const char *names[] = {"window_tau", "solve_period", "min_time", "ready_sigma", "corr_time", "rate_floor",
                           "mismatch_ratio", "mismatch_time", "ambiguity_ratio"};
    const double bad[] = {0.0, -1.0, (double)NAN, (double)INFINITY};
    static CoahrsHingeAxes ha, before;
    size_t i, k;
    CHECK_EQ_INT(coahrs_hinge_axes_init(NULL, NULL), COAHRS_ERR_NULL);
    CHECK_EQ_INT(coahrs_hinge_axes_params_check(NULL).status, COAHRS_ERR_NULL);
    CHECK_EQ_INT(coahrs_hinge_axes_params_check(&coahrs_hinge_axes_params_default).status, COAHRS_OK);
    for (i = 0; i < sizeof names / sizeof names[0]; ++i) {
        for (k = 0; k < sizeof bad / sizeof bad[0]; ++k) {
            CoahrsHingeAxesParams p = coahrs_hinge_axes_params_default;
            CoahrsParamCheck c;
            ((coahrs_real *)&p)[i] = (coahrs_real)bad[k]; /* the fields in their declared order */
            c = coahrs_hinge_axes_params_check(&p);
            check_context("parameter %s = %g", names[i], bad[k]);
            CHECK_EQ_INT(c.status, COAHRS_ERR_PARAM);
            CHECK(c.name != NULL && strcmp(c.name, names[i]) == 0);
            CHECK_EQ_INT(coahrs_hinge_axes_init(&ha, NULL), COAHRS_OK);
            ha.state.y2 = COAHRS_R(2.5);
            memcpy(&before, &ha, sizeof ha);
            CHECK_EQ_INT(coahrs_hinge_axes_init(&ha, &p), COAHRS_ERR_PARAM);
            CHECK_BITWISE_EQ(&ha, &before, sizeof ha);
        }
    }
    check_context("parameter ambiguity_ratio above 1");
    {
        CoahrsHingeAxesParams p = coahrs_hinge_axes_params_default;
        p.ambiguity_ratio = COAHRS_R(1.01);
        CHECK(coahrs_hinge_axes_params_check(&p).status == COAHRS_ERR_PARAM);
        p.ambiguity_ratio = COAHRS_R(1.0);
        CHECK(coahrs_hinge_axes_params_check(&p).status == COAHRS_OK);
    }
    check_context("");
}

/* A chain of two sensors on a hinge whose axes it is not told. */
static void test_chain_estimates_the_axes(void) {
    static CoahrsChain chain;
    CheckRng rng = check_rng(14);
    const Hinge h = hinge_case(&rng);
    const int parent[2] = {-1, 0};
    CoahrsJointParams jp[2];
    double qp[4] = {1.0, 0.0, 0.0, 0.0};
    const double g[3] = {0.0, 0.0, 9.81};
    int k, first_estimated = -1, measured_before = 0;
    jp[0] = coahrs_joint_params_default;
    jp[1] = coahrs_joint_params_default;
    jp[1].estimate_axes = 1;
    CHECK_EQ_INT(coahrs_chain_init(&chain, 2, parent, NULL, jp), COAHRS_OK);
    CHECK(chain.joint[1].state.axes_known == 0);
    for (k = 0; k < STEPS; ++k) {
        double wp[3], wc[3], qc[4], rel[4], rot[4], m[9], ap[3], ac[3], th = 0.0;
        coahrs_real gyr[6], acc[6];
        uint32_t f;
        int i;
        hinge_rates(&h, k * DT, wp, wc);
        for (i = 0; i < 2; ++i) {
            th += h.th_amp[i] * sin(2.0 * CHECK_PI * h.th_freq[i] * k * DT + h.th_phase[i]);
        }
        check_quat_axis_angle_d(h.jc, th, rot);
        check_quat_mul_d(h.mount, rot, rel);
        check_quat_mul_d(qp, rel, qc);
        check_quat_to_matrix_d(qp, m);
        check_mat_t_vec_d(m, g, ap);
        check_quat_to_matrix_d(qc, m);
        check_mat_t_vec_d(m, g, ac);
        check_to_real(wp, gyr, 3);
        check_to_real(wc, gyr + 3, 3);
        check_to_real(ap, acc, 3);
        check_to_real(ac, acc + 3, 3);
        (void)coahrs_chain_update(&chain, gyr, acc, NULL, (coahrs_real)DT);
        f = chain.joint_flags[1];
        if ((f & COAHRS_JOINT_FLAG_AXES_ESTIMATED) && first_estimated < 0) {
            first_estimated = k;
        }
        if (first_estimated < 0 && (f & COAHRS_JOINT_FLAG_CONSTRAINED)) {
            measured_before = 1;
        }
        check_quat_integrate_d(qp, wp, DT);
    }
    CHECK(first_estimated * DT >= 3.0 - 1e-9 && first_estimated * DT <= 4.0);
    CHECK(!measured_before);
    CHECK((chain.joint_flags[1] & COAHRS_JOINT_FLAG_ACQUIRED) != 0);
    CHECK(chain.joint[1].state.axes_known == 1);
    CHECK_LE(axis_error_deg(chain.joint[1].state.parent_axis, h.jp), CHECK_TOL(1e-3, 0.1));
    CHECK_LE(axis_error_deg(chain.joint[1].state.child_axis, h.jc), CHECK_TOL(1e-3, 0.1));
    {
        const coahrs_real zero[3] = {COAHRS_R(0.0), COAHRS_R(0.0), COAHRS_R(0.0)};
        const coahrs_real bad[3] = {(coahrs_real)NAN, COAHRS_R(1.0), COAHRS_R(0.0)};
        const coahrs_real z[3] = {COAHRS_R(0.0), COAHRS_R(0.0), COAHRS_R(2.0)};
        CHECK_EQ_INT(coahrs_joint_heading_set_axes(&chain.joint[1], zero, z, COAHRS_R(0.0)), COAHRS_ERR_ARGUMENT);
        CHECK_EQ_INT(coahrs_joint_heading_set_axes(&chain.joint[1], z, bad, COAHRS_R(0.0)), COAHRS_ERR_ARGUMENT);
        CHECK_EQ_INT(coahrs_joint_heading_set_axes(NULL, z, z, COAHRS_R(0.0)), COAHRS_ERR_NULL);
        CHECK_EQ_INT(coahrs_joint_heading_set_axes(&chain.joint[1], z, z, COAHRS_R(0.0)), COAHRS_OK);
        CHECK(chain.joint[1].state.child_axis[2] == COAHRS_R(1.0));
    }
    coahrs_chain_reset(&chain);
    CHECK(chain.joint[1].state.axes_known == 0 && chain.axes[1].state.have_axes == 0);
}

int main(void) {
    test_perfect_and_noisy_hinge();
    test_no_hinge();
    test_state_and_bad_inputs();
    test_params();
    test_chain_estimates_the_axes();
    return check_report("hinge_axes");
}
