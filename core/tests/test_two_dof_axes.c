/**
 * Unit tests of the 2-DoF joint's axes fitted on the fly (two_dof_axes.h) and of their use in a
 * chain (coahrs_chain_update_fitting), both precisions, over random cases (random axes, mounting,
 * movements and heading offset between the two own attitudes):
 *
 * - a perfect 2-DoF joint, both angles moving independently: the grid's fit finds both axes, γ
 *   and δ to 0.01° (double) / 0.5° (float), problems 0; a fit from that result keeps it;
 * - one angle held (the second axis never turned): COAHRS_TWO_DOF_EXCITATION; the gyroscopes at
 *   zero: NO_MOTION; 5 rows: TOO_FEW; rates near the largest finite value (their sums overflow): NOT_FINITE;
 * - the window's schedule: due at first_fit_s, accepted and FIRST, then due every fit_period_s;
 *   rows beyond the window drop the oldest; a row not finite is not kept; a copy continues bit for
 *   bit;
 * - every parameter out of range refused by its name, and a window larger than the ring;
 * - a 6D chain with the joint's axes open: nothing measured before the first fit, then
 *   COAHRS_JOINT_FLAG_AXES_ESTIMATED and the relative attitude within 2° of the truth.
 */
#include <math.h>
#include <string.h>

#include "check.h"
#include "coahrs/chain.h"
#include "coahrs/two_dof_axes.h"

#define RATE 25.0
#define SUB 8 /* integration sub-steps per row */

typedef struct {
    double j1[3], j2[3]; /* the first axis in the parent's axes, the second in the child's */
    double mount[4];     /* between the two rotations: R_rel = Rot(j1, α) M Rot(j2, β) */
    double delta;        /* the child's own heading is its true one turned by −delta */
    double amp[3], freq[3], phase[3];
    double a_amp, a_freq, b_amp, b_freq;
} Joint2;

typedef struct {
    double qp[4], t;
} Motion;

static Joint2 joint_case(CheckRng *rng) {
    Joint2 j;
    int i;
    check_rand_unit_vec_d(rng, j.j1);
    check_rand_unit_vec_d(rng, j.j2);
    check_rand_quat_d(rng, j.mount);
    j.delta = check_rng_range(rng, -CHECK_PI, CHECK_PI);
    for (i = 0; i < 3; ++i) {
        j.amp[i] = check_rng_range(rng, 0.3, 1.0);
        j.freq[i] = check_rng_range(rng, 0.1, 0.5);
        j.phase[i] = check_rng_range(rng, 0.0, 2.0 * CHECK_PI);
    }
    j.a_amp = check_rng_range(rng, 0.6, 1.0);
    j.a_freq = check_rng_range(rng, 0.2, 0.35);
    j.b_amp = check_rng_range(rng, 0.4, 0.8);
    j.b_freq = check_rng_range(rng, 0.45, 0.7);
    return j;
}

static void parent_rate(const Joint2 *j, double t, double w[3]) {
    int i;
    for (i = 0; i < 3; ++i) {
        w[i] = j->amp[i] * sin(2.0 * CHECK_PI * j->freq[i] * t + j->phase[i]);
    }
}

/* One row at the motion's time: both rates and own attitudes (hold_beta: β stays 0). */
static void joint_row(const Joint2 *j, const Motion *m, int hold_beta, double row[COAHRS_TWO_DOF_COLUMNS]) {
    const double t = m->t;
    const double al = j->a_amp * sin(2.0 * CHECK_PI * j->a_freq * t);
    const double ald = j->a_amp * 2.0 * CHECK_PI * j->a_freq * cos(2.0 * CHECK_PI * j->a_freq * t);
    const double be = hold_beta ? 0.0 : j->b_amp * sin(2.0 * CHECK_PI * j->b_freq * t + 1.0);
    const double bed = hold_beta ? 0.0 : j->b_amp * 2.0 * CHECK_PI * j->b_freq * cos(2.0 * CHECK_PI * j->b_freq * t + 1.0);
    double ra[4], rb[4], tmp[4], rel[4], qc[4], rz[4], qown[4], m9[9], wp[3], v[3], wc[3];
    const double zaxis[3] = {0.0, 0.0, 1.0};
    int k;
    check_quat_axis_angle_d(j->j1, al, ra);
    check_quat_axis_angle_d(j->j2, be, rb);
    check_quat_mul_d(ra, j->mount, tmp);
    check_quat_mul_d(tmp, rb, rel);
    check_quat_mul_d(m->qp, rel, qc);
    check_quat_axis_angle_d(zaxis, -j->delta, rz);
    check_quat_mul_d(rz, qc, qown);
    /* ω_c = R_relᵀ (ω_p + α̇ j1) + β̇ j2 */
    parent_rate(j, t, wp);
    for (k = 0; k < 3; ++k) {
        v[k] = wp[k] + ald * j->j1[k];
    }
    check_quat_to_matrix_d(rel, m9);
    check_mat_t_vec_d(m9, v, wc);
    for (k = 0; k < 3; ++k) {
        row[k] = wp[k];
        row[3 + k] = wc[k] + bed * j->j2[k];
    }
    for (k = 0; k < 4; ++k) {
        row[6 + k] = m->qp[k];
        row[10 + k] = qown[k];
    }
}

static void advance(const Joint2 *j, Motion *m, double dt) {
    int s;
    for (s = 0; s < SUB; ++s) {
        double w[3];
        parent_rate(j, m->t + (s + 0.5) * dt / SUB, w);
        check_quat_integrate_d(m->qp, w, dt / SUB);
    }
    m->t += dt;
}

static Motion motion_start(CheckRng *rng) {
    Motion m;
    check_rand_quat_d(rng, m.qp);
    m.t = 0.0;
    return m;
}

static void rows_of(const Joint2 *j, CheckRng *rng, int n, int hold_beta, coahrs_real *rows) {
    Motion m = motion_start(rng);
    int i, k;
    for (i = 0; i < n; ++i) {
        double row[COAHRS_TWO_DOF_COLUMNS];
        joint_row(j, &m, hold_beta, row);
        for (k = 0; k < COAHRS_TWO_DOF_COLUMNS; ++k) {
            rows[COAHRS_TWO_DOF_COLUMNS * i + k] = (coahrs_real)row[k];
        }
        advance(j, &m, 1.0 / RATE);
    }
}

static double axis_error_deg(const coahrs_real a[3], const double b[3]) {
    const double d = fabs((double)a[0] * b[0] + (double)a[1] * b[1] + (double)a[2] * b[2]);
    return acos(d < 1.0 ? d : 1.0) / CHECK_DEG;
}

static double wrap(double a) {
    return atan2(sin(a), cos(a));
}

static coahrs_real rows_buf[COAHRS_TWO_DOF_MAX_ROWS * COAHRS_TWO_DOF_COLUMNS];
static coahrs_real scratch[2 * COAHRS_TWO_DOF_MAX_ROWS];

static void test_fit_finds_the_axes(void) {
    CheckRng rng = check_rng(41);
    const double tol = CHECK_TOL(0.01, 0.5);
    int c;
    for (c = 0; c < 3; ++c) {
        const Joint2 j = joint_case(&rng);
        const int n = 300; /* 12 s */
        CoahrsTwoDofFit fit, again;
        double gamma_true, mj2[3], m9[9];
        check_context("case %d", c);
        rows_of(&j, &rng, n, 0, rows_buf);
        CHECK_EQ_INT(coahrs_two_dof_axes_fit(NULL, rows_buf, (size_t)n, 1, NULL, scratch, &fit), COAHRS_OK);
        CHECK_EQ_INT((int)fit.problems, 0);
        CHECK_LE(axis_error_deg(fit.parent_axis, j.j1), tol);
        CHECK_LE(axis_error_deg(fit.child_axis, j.j2), tol);
        /* γ and δ, whichever signs the axes got */
        check_quat_to_matrix_d(j.mount, m9);
        check_mat_vec_d(m9, j.j2, mj2);
        gamma_true = acos(j.j1[0] * mj2[0] + j.j1[1] * mj2[1] + j.j1[2] * mj2[2]);
        {
            const double s1 = (double)fit.parent_axis[0] * j.j1[0] + (double)fit.parent_axis[1] * j.j1[1] +
                              (double)fit.parent_axis[2] * j.j1[2];
            const double s2 = (double)fit.child_axis[0] * j.j2[0] + (double)fit.child_axis[1] * j.j2[1] +
                              (double)fit.child_axis[2] * j.j2[2];
            const double g = (s1 < 0) != (s2 < 0) ? CHECK_PI - gamma_true : gamma_true;
            CHECK_NEAR((double)fit.axes_angle, g, tol * CHECK_DEG);
        }
        CHECK_LE(fabs(wrap((double)fit.heading_offset - j.delta)) / CHECK_DEG, tol);
        CHECK_EQ_INT(fit.samples_used, n);
        CHECK(fit.excitation > (coahrs_real)0.04);
        /* from its own result: the same minimum */
        CHECK_EQ_INT(coahrs_two_dof_axes_fit(NULL, rows_buf, (size_t)n, 1, &fit, scratch, &again), COAHRS_OK);
        CHECK_EQ_INT((int)again.problems, 0);
        CHECK_LE(axis_error_deg(again.parent_axis, j.j1), tol);
        CHECK_LE(axis_error_deg(again.child_axis, j.j2), tol);
        CHECK(again.parent_axis[0] * fit.parent_axis[0] + again.parent_axis[1] * fit.parent_axis[1] +
                  again.parent_axis[2] * fit.parent_axis[2] > 0); /* the signs kept from the start */
    }
}

static void test_fit_says_what_the_movement_left_open(void) {
    CheckRng rng = check_rng(7);
    const Joint2 j = joint_case(&rng);
    CoahrsTwoDofFit fit;
    int i, k;
    check_context("what is left open");
    rows_of(&j, &rng, 500, 1, rows_buf); /* β held: the second axis never turned */
    CHECK_EQ_INT(coahrs_two_dof_axes_fit(NULL, rows_buf, 500, 1, NULL, scratch, &fit), COAHRS_OK);
    CHECK(fit.problems != 0);
    rows_of(&j, &rng, 100, 0, rows_buf);
    for (i = 0; i < 100; ++i) {
        for (k = 0; k < 6; ++k) {
            rows_buf[COAHRS_TWO_DOF_COLUMNS * i + k] = (coahrs_real)0.0;
        }
    }
    CHECK_EQ_INT(coahrs_two_dof_axes_fit(NULL, rows_buf, 100, 1, NULL, scratch, &fit), COAHRS_OK);
    CHECK_EQ_INT((int)fit.problems, COAHRS_TWO_DOF_NO_MOTION);
    CHECK_EQ_INT(coahrs_two_dof_axes_fit(NULL, rows_buf, 5, 1, NULL, scratch, &fit), COAHRS_OK);
    CHECK_EQ_INT((int)fit.problems, COAHRS_TWO_DOF_TOO_FEW);
    CHECK_EQ_INT(coahrs_two_dof_axes_fit(NULL, NULL, 5, 1, NULL, scratch, &fit), COAHRS_ERR_NULL);
    for (i = 0; i < 100; ++i) {
        const double big = CHECK_TOL(1e308, 3e38); /* finite, near the largest: sums of them overflow */
        rows_buf[COAHRS_TWO_DOF_COLUMNS * i] = (coahrs_real)(i % 2 ? big : -big);
        rows_buf[COAHRS_TWO_DOF_COLUMNS * i + 4] = (coahrs_real)big;
    }
    CHECK_EQ_INT(coahrs_two_dof_axes_fit(NULL, rows_buf, 100, 1, NULL, scratch, &fit), COAHRS_OK);
    CHECK(fit.problems & COAHRS_TWO_DOF_NOT_FINITE);
    /* rows not finite or with a zero quaternion are left out */
    rows_of(&j, &rng, 500, 0, rows_buf);
    rows_buf[COAHRS_TWO_DOF_COLUMNS * 3 + 1] = (coahrs_real)NAN;
    for (k = 0; k < 4; ++k) {
        rows_buf[COAHRS_TWO_DOF_COLUMNS * 9 + 10 + k] = (coahrs_real)0.0;
    }
    CHECK_EQ_INT(coahrs_two_dof_axes_fit(NULL, rows_buf, 500, 1, NULL, scratch, &fit), COAHRS_OK);
    CHECK_EQ_INT(fit.samples_used, 498);
    CHECK_EQ_INT((int)fit.problems, 0);
    CHECK(isfinite((double)fit.parent_axis[0]));
}

static CoahrsTwoDofAxes obj, copy;

static void test_the_window_and_its_schedule(void) {
    CheckRng rng = check_rng(3);
    const Joint2 j = joint_case(&rng);
    Motion m = motion_start(&rng);
    const double dt = 0.01;
    int step, accepted_at = -1, last_due = -1, copied = 0;
    check_context("the window");
    CHECK_EQ_INT(coahrs_two_dof_axes_init(&obj, NULL, 1), COAHRS_OK);
    for (step = 0; step < 3600; ++step) { /* 36 s at 100 Hz */
        double row[COAHRS_TWO_DOF_COLUMNS];
        coahrs_real r[COAHRS_TWO_DOF_COLUMNS];
        uint32_t f;
        int k;
        advance(&j, &m, dt);
        joint_row(&j, &m, 0, row);
        for (k = 0; k < COAHRS_TWO_DOF_COLUMNS; ++k) {
            r[k] = (coahrs_real)row[k];
        }
        if (step == 1234) {
            r[2] = (coahrs_real)NAN;
        }
        f = coahrs_two_dof_axes_update(&obj, r, r + 3, r + 6, r + 10, (coahrs_real)dt);
        if (step == 1234) {
            CHECK(!(f & COAHRS_TWO_DOF_KEPT));
        }
        if (f & COAHRS_TWO_DOF_DUE) {
            const uint32_t s = coahrs_two_dof_axes_solve(&obj, 1, NULL);
            if (accepted_at < 0) {
                /* at 2 s of data, then (refused) at 4 s, 8 s ... until accepted, FIRST */
                CHECK(last_due < 0 ? step >= 195 && step <= 200 : step - last_due >= 195 && step - last_due <= 200 * (step / 200));
                if (s & COAHRS_TWO_DOF_ACCEPTED) {
                    CHECK(s & COAHRS_TWO_DOF_FIRST);
                    accepted_at = step;
                }
            } else {
                /* then every 10 s (dt summed in floating point: one step either way) */
                CHECK_EQ_INT((int)s, COAHRS_TWO_DOF_ACCEPTED);
                CHECK_MSG(step - last_due >= 999 && step - last_due <= 1001, "%d steps after the last", step - last_due);
            }
            last_due = step;
        }
        if (step == 2000) {
            copy = obj;
            copied = 1;
        }
        if (copied && step > 2000) {
            (void)coahrs_two_dof_axes_update(&copy, r, r + 3, r + 6, r + 10, (coahrs_real)dt);
            if (f & COAHRS_TWO_DOF_DUE) {
                (void)coahrs_two_dof_axes_solve(&copy, 1, NULL);
            }
        }
    }
    CHECK(accepted_at >= 195 && accepted_at <= 800);
    CHECK(last_due > accepted_at);
    CHECK_EQ_INT(obj.state.count, 750); /* the window full */
    CHECK_LE(axis_error_deg(obj.state.fit.parent_axis, j.j1), CHECK_TOL(0.01, 0.5));
    CHECK_LE(axis_error_deg(obj.state.fit.child_axis, j.j2), CHECK_TOL(0.01, 0.5));
    CHECK_BITWISE_EQ(&copy.state, &obj.state, sizeof obj.state);
    coahrs_two_dof_axes_reset(&obj);
    CHECK_EQ_INT(obj.state.count, 0);
    CHECK_EQ_INT(obj.state.have_fit, 0);
    CHECK_EQ_INT((int)coahrs_two_dof_axes_update(&obj, copy.state.rows[0], copy.state.rows[0] + 3,
                                                 copy.state.rows[0] + 6, copy.state.rows[0] + 10, (coahrs_real)1.0),
                 COAHRS_TWO_DOF_KEPT);
}

static void test_parameters_are_checked(void) {
    const char *names[] = {"window_s", "rate_hz", "first_fit_s", "fit_period_s", "min_excitation",
                           "max_residual_tilt", "max_axis_std", "delta_sigma"};
    coahrs_real *fields[8];
    CoahrsTwoDofAxesParams p = coahrs_two_dof_axes_params_default;
    int i;
    fields[0] = &p.window_s, fields[1] = &p.rate_hz, fields[2] = &p.first_fit_s, fields[3] = &p.fit_period_s;
    fields[4] = &p.min_excitation, fields[5] = &p.max_residual_tilt, fields[6] = &p.max_axis_std;
    fields[7] = &p.delta_sigma;
    CHECK_EQ_INT(coahrs_two_dof_axes_params_check(&p).status, COAHRS_OK);
    for (i = 0; i < 8; ++i) {
        const coahrs_real keep = *fields[i];
        CoahrsParamCheck c;
        *fields[i] = (coahrs_real)0.0;
        c = coahrs_two_dof_axes_params_check(&p);
        CHECK_EQ_INT(c.status, COAHRS_ERR_PARAM);
        CHECK(c.name != NULL && strcmp(c.name, names[i]) == 0);
        *fields[i] = (coahrs_real)NAN;
        CHECK_EQ_INT(coahrs_two_dof_axes_params_check(&p).status, COAHRS_ERR_PARAM);
        *fields[i] = keep;
    }
    p.window_s = (coahrs_real)(COAHRS_TWO_DOF_MAX_ROWS / 25.0 + 1.0); /* more rows than the ring holds */
    CHECK(strcmp(coahrs_two_dof_axes_params_check(&p).name, "window_s") == 0);
    CHECK_EQ_INT(coahrs_two_dof_axes_init(&obj, &p, 1), COAHRS_ERR_PARAM);
    p = coahrs_two_dof_axes_params_default;
    p.iterations = 0;
    CHECK(strcmp(coahrs_two_dof_axes_params_check(&p).name, "iterations") == 0);
    CHECK_EQ_INT(coahrs_two_dof_axes_init(NULL, NULL, 1), COAHRS_ERR_NULL);
}

static CoahrsChain chain;
static CoahrsTwoDofAxes chain_fit;

static void test_a_chain_fits_its_2dof_axes(void) {
    CheckRng rng = check_rng(11);
    const Joint2 j = joint_case(&rng);
    Motion m = motion_start(&rng);
    const int parent[2] = {-1, 0};
    CoahrsJointParams jp[2];
    const double dt = 0.01;
    int step, first_estimated = -1;
    double err_end = 0.0;
    jp[0] = coahrs_joint_params_default;
    jp[1] = coahrs_joint_params_default;
    jp[1].type = COAHRS_JOINT_2DOF;
    jp[1].estimate_axes = 1;
    CHECK_EQ_INT(coahrs_chain_init(&chain, 2, parent, NULL, jp), COAHRS_OK);
    CHECK_EQ_INT(coahrs_two_dof_axes_init(&chain_fit, NULL, 1), COAHRS_OK);
    check_context("the chain");
    for (step = 0; step < 1400; ++step) { /* 14 s */
        double row[COAHRS_TWO_DOF_COLUMNS], m9[9];
        coahrs_real gyr[6], acc[6];
        const double g[3] = {0.0, 0.0, -9.81}; /* NED: the specific force at rest points up */
        int s, k;
        advance(&j, &m, dt);
        joint_row(&j, &m, 0, row);
        for (s = 0; s < 2; ++s) {
            double a[3];
            check_quat_to_matrix_d(row + 6 + 4 * s, m9);
            check_mat_t_vec_d(m9, g, a);
            for (k = 0; k < 3; ++k) {
                gyr[3 * s + k] = (coahrs_real)row[3 * s + k];
                acc[3 * s + k] = (coahrs_real)a[k];
            }
        }
        (void)coahrs_chain_update_fitting(&chain, &chain_fit, 1, gyr, acc, NULL, (coahrs_real)dt);
        if (first_estimated < 0 && (chain.joint_flags[1] & COAHRS_JOINT_FLAG_AXES_ESTIMATED)) {
            first_estimated = step;
        }
        if (first_estimated < 0) {
            CHECK(!(chain.joint_flags[1] & COAHRS_JOINT_FLAG_CONSTRAINED));
        }
        if (step >= 1000) {
            /* the relative attitude in the chain's heading against the truth's */
            double qp[4], qc[4], rel[4], truth[4], pinv[4], tinv[4];
            for (k = 0; k < 4; ++k) {
                qp[k] = (double)chain.quat[0][k];
                qc[k] = (double)chain.quat[1][k];
            }
            pinv[0] = qp[0], pinv[1] = -qp[1], pinv[2] = -qp[2], pinv[3] = -qp[3];
            check_quat_mul_d(pinv, qc, rel);
            tinv[0] = m.qp[0], tinv[1] = -m.qp[1], tinv[2] = -m.qp[2], tinv[3] = -m.qp[3];
            {
                /* the true child attitude (without the own-heading offset) */
                double zq[4], qtrue[4];
                const double zaxis[3] = {0.0, 0.0, 1.0};
                check_quat_axis_angle_d(zaxis, j.delta, zq);
                check_quat_mul_d(zq, row + 10, qtrue);
                check_quat_mul_d(tinv, qtrue, truth);
            }
            {
                const double e = check_quat_angle_between_d(rel, truth) / CHECK_DEG;
                err_end = e > err_end ? e : err_end;
            }
        }
    }
    CHECK_MSG(first_estimated >= 190 && first_estimated <= 800, "axes first estimated at step %d", first_estimated);
    CHECK(chain_fit.state.have_fit);
    CHECK_LE(err_end, 2.0);
}

int main(void) {
    test_fit_finds_the_axes();
    test_fit_says_what_the_movement_left_open();
    test_the_window_and_its_schedule();
    test_parameters_are_checked();
    test_a_chain_fits_its_2dof_axes();
    return check_report("two_dof_axes");
}
