/**
 * Unit tests of the heading offset through a joint (joint_heading.h) and of the chain of sensors
 * (chain.h), both precisions, over random cases (random axes, attitudes and offsets):
 *
 * - hinge: a child built to satisfy R_p j_p = R_z(δ0) R_c j_c at every sample, the parent turning
 *   at random: δ comes out as δ0, acquired, no mismatch, a small residual; with the child axis
 *   given with the wrong sign and the axis tilted 20..70° from horizontal, the sign is turned
 *   exactly once, early (and never with the right sign);
 * - 2-DoF joint with axes at 90°: nothing measured until the windowed cost's global minimum is
 *   trusted (a jump, after acquire_min_time), then δ = δ0;
 * - ball joint: without a target nothing is measured (δ stays 0, σ at its prior); a target (a
 *   ramp) is followed; once it is gone δ is only predicted and its σ grows on every sample;
 * - a copy of the estimator (or of its state alone) mid-way continues bit for bit; reset forgets;
 * - non-finite attitudes, dt or target: nothing measured, nothing non-finite;
 * - every parameter out of range is refused, by its name, and leaves the estimator unchanged;
 * - the chain: its arguments checked; the batch call is n single calls bit for bit; each output
 *   is its observer's attitude turned by its joint's δ; a NaN row of one sensor leaves every
 *   output finite.
 */
#include <math.h>

#include "check.h"
#include "coahrs/chain.h"
#include "coahrs/joint_heading.h"

#define DT 0.01

/* ---------------------------------------------------------------------------------------------
 * Geometry in double (the truth)
 * ------------------------------------------------------------------------------------------- */

static double wrap_d(double x) {
    return x - 2.0 * CHECK_PI * floor((x + CHECK_PI) / (2.0 * CHECK_PI));
}

static void rot_z_d(double angle, double q[4]) {
    const double z[3] = {0.0, 0.0, 1.0};
    check_quat_axis_angle_d(z, angle, q);
}

/* The shortest rotation taking unit u onto unit v. */
static void quat_between_d(const double u[3], const double v[3], double q[4]) {
    const double d = u[0] * v[0] + u[1] * v[1] + u[2] * v[2];
    double n;
    int i;
    if (d < -1.0 + 1e-12) { /* opposite: half a turn about any axis perpendicular to u */
        const double e[3] = {fabs(u[0]) < 0.9 ? 1.0 : 0.0, fabs(u[0]) < 0.9 ? 0.0 : 1.0, 0.0};
        double p[3] = {u[1] * e[2] - u[2] * e[1], u[2] * e[0] - u[0] * e[2], u[0] * e[1] - u[1] * e[0]};
        n = sqrt(p[0] * p[0] + p[1] * p[1] + p[2] * p[2]);
        q[0] = 0.0;
        for (i = 0; i < 3; ++i) {
            q[i + 1] = p[i] / n;
        }
        return;
    }
    q[0] = 1.0 + d;
    q[1] = u[1] * v[2] - u[2] * v[1];
    q[2] = u[2] * v[0] - u[0] * v[2];
    q[3] = u[0] * v[1] - u[1] * v[0];
    n = sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3]);
    for (i = 0; i < 4; ++i) {
        q[i] /= n;
    }
}

static void quat_mul3_d(const double a[4], const double b[4], const double c[4], double r[4]) {
    double ab[4];
    check_quat_mul_d(a, b, ab);
    check_quat_mul_d(ab, c, r);
}

static void rotate_d(const double q[4], const double v[3], double r[3]) {
    double m[9];
    check_quat_to_matrix_d(q, m);
    check_mat_vec_d(m, v, r);
}

/* A unit vector perpendicular to unit u, at a random angle about it. */
static void rand_perpendicular_d(CheckRng *rng, const double u[3], double p[3]) {
    double v[3], n, d;
    int i;
    do {
        check_rand_unit_vec_d(rng, v);
        d = u[0] * v[0] + u[1] * v[1] + u[2] * v[2];
        for (i = 0; i < 3; ++i) {
            p[i] = v[i] - d * u[i];
        }
        n = sqrt(p[0] * p[0] + p[1] * p[1] + p[2] * p[2]);
    } while (n < 0.1);
    for (i = 0; i < 3; ++i) {
        p[i] /= n;
    }
}

static void to_real4(const double q[4], coahrs_real r[4]) {
    check_to_real(q, r, 4);
}

/* ---------------------------------------------------------------------------------------------
 * Parent motion: a smooth random walk of the angular rate (about 1 rad/s), integrated; or, for a
 * hinge whose axis must keep its tilt, R_z(ψ_t) ⊗ q0 ⊗ R(j_p, φ_t) (the axis' elevation fixed by
 * q0, its azimuth turning with ψ_t).
 * ------------------------------------------------------------------------------------------- */

typedef struct {
    CheckRng rng;
    double q[4];
    double w[3];
} Walk;

static Walk walk_start(CheckRng *rng) {
    Walk s;
    int i;
    s.rng = check_rng(check_rng_u64(rng));
    check_rand_quat_d(&s.rng, s.q);
    for (i = 0; i < 3; ++i) {
        s.w[i] = check_rng_normal(&s.rng);
    }
    return s;
}

static void walk_step(Walk *s) {
    int i;
    for (i = 0; i < 3; ++i) {
        s->w[i] = 0.99 * s->w[i] + 0.14 * check_rng_normal(&s->rng);
    }
    check_quat_integrate_d(s->q, s->w, DT);
}

/* The tilted-axis parent: q0 chosen so that R(q0) j_p is `elevation` above the horizontal. */
static void tilted_q0(CheckRng *rng, const double jp[3], double elevation, double q0[4]) {
    const double az = check_rng_range(rng, -CHECK_PI, CHECK_PI);
    const double target[3] = {cos(elevation) * cos(az), cos(elevation) * sin(az), sin(elevation)};
    double align[4], spin[4];
    check_quat_axis_angle_d(jp, check_rng_range(rng, -CHECK_PI, CHECK_PI), spin);
    quat_between_d(jp, target, align);
    check_quat_mul_d(align, spin, q0);
}

static void tilted_parent(const double q0[4], const double jp[3], double t, double phase, double q[4]) {
    double rz[4], spin[4];
    rot_z_d(0.7 * t + 0.8 * sin(0.9 * t + phase), rz);
    check_quat_axis_angle_d(jp, 1.2 * sin(1.3 * t + 2.0 * phase), spin);
    quat_mul3_d(rz, q0, spin, q);
}

/* ---------------------------------------------------------------------------------------------
 * Hinge
 * ------------------------------------------------------------------------------------------- */

typedef struct {
    double delta0;
    double jp[3], jc[3];
    double align[4]; /* takes j_c onto j_p */
    double phase;
} Hinge;

static Hinge hinge_case(CheckRng *rng) {
    Hinge h;
    h.delta0 = check_rng_range(rng, -CHECK_PI, CHECK_PI);
    check_rand_unit_vec_d(rng, h.jp);
    check_rand_unit_vec_d(rng, h.jc);
    quat_between_d(h.jc, h.jp, h.align);
    h.phase = check_rng_range(rng, 0.0, 2.0 * CHECK_PI);
    return h;
}

/* q_c = R_z(−δ0) ⊗ q_p ⊗ q_align ⊗ R(j_c, θ_t): R_p j_p = R_z(δ0) R_c j_c with hinge angle θ_t. */
static void hinge_child(const Hinge *h, const double qp[4], double t, double qc[4]) {
    double rz[4], bend[4], a[4];
    rot_z_d(-h->delta0, rz);
    check_quat_axis_angle_d(h->jc, 1.0 * sin(2.0 * t + h->phase) + 0.3 * sin(5.1 * t), bend);
    quat_mul3_d(rz, qp, h->align, a);
    check_quat_mul_d(a, bend, qc);
}

static CoahrsJointParams hinge_params(const Hinge *h, double child_sign) {
    CoahrsJointParams p = coahrs_joint_params_default;
    int i;
    p.type = COAHRS_JOINT_HINGE;
    for (i = 0; i < 3; ++i) {
        p.parent_axis[i] = (coahrs_real)h->jp[i];
        p.child_axis[i] = (coahrs_real)(child_sign * h->jc[i]);
    }
    return p;
}

typedef struct {
    uint32_t any;   /* OR of every sample's flags */
    uint32_t last;  /* the last sample's flags */
    long flips;     /* samples with COAHRS_JOINT_FLAG_SIGN_FLIPPED */
    long jumps;     /* samples with COAHRS_JOINT_FLAG_JUMPED */
    long mismatch;  /* samples with COAHRS_JOINT_FLAG_MISMATCH */
} Seen;

static void seen_add(Seen *s, uint32_t f) {
    s->any |= f;
    s->last = f;
    s->flips += (f & COAHRS_JOINT_FLAG_SIGN_FLIPPED) != 0u;
    s->jumps += (f & COAHRS_JOINT_FLAG_JUMPED) != 0u;
    s->mismatch += (f & COAHRS_JOINT_FLAG_MISMATCH) != 0u;
}

static uint32_t update_d(CoahrsJointHeading *jh, const double qp[4], const double qc[4]) {
    coahrs_real p[4], c[4];
    to_real4(qp, p);
    to_real4(qc, c);
    return coahrs_joint_heading_update(jh, p, c, (coahrs_real)DT, NULL);
}

/* The parent turning at random, the child on the hinge: right from the start. */
static void test_hinge_random_motion(void) {
    CheckRng rng = check_rng(0x4a01);
    double worst = 0.0, worst_res = 0.0;
    int n;
    for (n = 0; n < 60; ++n) {
        const Hinge h = hinge_case(&rng);
        const CoahrsJointParams p = hinge_params(&h, 1.0);
        Walk walk = walk_start(&rng);
        CoahrsJointHeading jh;
        CoahrsJointDiagnostics d;
        Seen seen = {0, 0, 0, 0, 0};
        long k;
        check_context("hinge case %d (delta0 %.3f)", n, h.delta0);
        CHECK_EQ_INT(coahrs_joint_heading_init(&jh, &p), COAHRS_OK);
        for (k = 0; k < 400; ++k) {
            double qc[4];
            walk_step(&walk);
            hinge_child(&h, walk.q, (double)k * DT, qc);
            seen_add(&seen, update_d(&jh, walk.q, qc));
        }
        d = coahrs_joint_heading_diagnostics(&jh);
        CHECK_LE(fabs(wrap_d((double)d.delta - h.delta0)), 1e-3);
        CHECK(seen.last & COAHRS_JOINT_FLAG_ACQUIRED);
        CHECK(seen.last & COAHRS_JOINT_FLAG_CONSTRAINED);
        CHECK_EQ_INT(seen.mismatch, 0);
        CHECK_EQ_INT(seen.flips, 0);
        CHECK_LE(d.residual, CHECK_TOL(1e-5, 2e-3));
        /* far below its prior (π), of the order of constraint_sigma (its errors held for 1 s) */
        CHECK(d.delta_sigma > COAHRS_R(0.0) && d.delta_sigma < COAHRS_R(0.1));
        if (fabs(wrap_d((double)d.delta - h.delta0)) > worst) {
            worst = fabs(wrap_d((double)d.delta - h.delta0));
        }
        if ((double)d.residual > worst_res) {
            worst_res = (double)d.residual;
        }
    }
    check_context("");
    printf("  hinge, random motion: worst |delta - delta0| %.3g rad, worst residual %.3g rad\n", worst, worst_res);
}


/* The axis kept 20..70° from the horizontal (up or down), its azimuth turning. With the child
 * axis' sign right: never turned. With it wrong: turned exactly once, within the first second, and
 * then δ must be δ0 as with the right sign (the flip turns δ by half a turn). */
static void test_hinge_tilted(void) {
    CheckRng rng = check_rng(0x4a02);
    int n;
    for (n = 0; n < 40; ++n) {
        const Hinge h = hinge_case(&rng);
        const double child_sign = n < 20 ? 1.0 : -1.0;
        const CoahrsJointParams p = hinge_params(&h, child_sign);
        const double elevation = check_rng_range(&rng, 20.0, 70.0) * CHECK_DEG * (n % 2 ? 1.0 : -1.0);
        double q0[4];
        CoahrsJointHeading jh;
        CoahrsJointDiagnostics d;
        Seen seen = {0, 0, 0, 0, 0};
        long k, first_flip = -1, mismatch_late = 0;
        tilted_q0(&rng, h.jp, elevation, q0);
        check_context("tilted hinge case %d (child sign %+.0f, elevation %.1f deg, delta0 %.3f)", n, child_sign,
                      elevation / CHECK_DEG, h.delta0);
        CHECK_EQ_INT(coahrs_joint_heading_init(&jh, &p), COAHRS_OK);
        for (k = 0; k < 500; ++k) {
            double qp[4], qc[4];
            uint32_t f;
            tilted_parent(q0, h.jp, (double)k * DT, h.phase, qp);
            hinge_child(&h, qp, (double)k * DT, qc);
            f = update_d(&jh, qp, qc);
            if ((f & COAHRS_JOINT_FLAG_SIGN_FLIPPED) && first_flip < 0) {
                first_flip = k;
            }
            mismatch_late += k >= 100 && (f & COAHRS_JOINT_FLAG_MISMATCH);
            seen_add(&seen, f);
        }
        d = coahrs_joint_heading_diagnostics(&jh);
        CHECK_EQ_INT(seen.flips, child_sign < 0.0 ? 1 : 0);
        CHECK_EQ_INT(jh.state.child_sign == COAHRS_R(-1.0), child_sign < 0.0);
        CHECK(seen.last & COAHRS_JOINT_FLAG_ACQUIRED);
        if (child_sign < 0.0) {
            CHECK(first_flip >= 0 && first_flip < 100);
            CHECK_EQ_INT(mismatch_late, 0);
        } else {
            CHECK_EQ_INT(seen.mismatch, 0);
            CHECK_LE(d.residual, CHECK_TOL(1e-5, 2e-3));
        }
        CHECK_LE(fabs(wrap_d((double)d.delta - h.delta0)), 1e-3);
    }
    check_context("");
}

/* ---------------------------------------------------------------------------------------------
 * 2-DoF joint, axes at 90°
 * ------------------------------------------------------------------------------------------- */

typedef struct {
    double delta0;
    double j1[3], j2[3]; /* first axis in the parent's axes, second in the child's */
    double fix[4];       /* takes j2 onto a direction perpendicular to j1 */
    double phase;
} TwoDof;

static TwoDof two_dof_case(CheckRng *rng) {
    TwoDof c;
    double perp[3];
    c.delta0 = check_rng_range(rng, -CHECK_PI, CHECK_PI);
    check_rand_unit_vec_d(rng, c.j1);
    check_rand_unit_vec_d(rng, c.j2);
    rand_perpendicular_d(rng, c.j1, perp);
    quat_between_d(c.j2, perp, c.fix);
    c.phase = check_rng_range(rng, 0.0, 2.0 * CHECK_PI);
    return c;
}

/* q_c = R_z(−δ0) ⊗ q_p ⊗ R(j1, α_t) ⊗ q_fix ⊗ R(j2, β_t): (R_p j1) · R_z(δ0) (R_c j2) = j1 · R_fix j2 = 0. */
static void two_dof_child(const TwoDof *c, const double qp[4], double t, double qc[4]) {
    double rz[4], a[4], b[4], x[4], y[4];
    rot_z_d(-c->delta0, rz);
    check_quat_axis_angle_d(c->j1, 0.9 * sin(1.1 * t + c->phase), a);
    check_quat_axis_angle_d(c->j2, 0.7 * sin(1.7 * t + 2.0 * c->phase), b);
    quat_mul3_d(rz, qp, a, x);
    quat_mul3_d(x, c->fix, b, y);
    memcpy(qc, y, sizeof y);
}

static CoahrsJointParams two_dof_params(const TwoDof *c) {
    CoahrsJointParams p = coahrs_joint_params_default;
    int i;
    p.type = COAHRS_JOINT_2DOF;
    p.axis_angle = (coahrs_real)(0.5 * CHECK_PI);
    for (i = 0; i < 3; ++i) {
        p.parent_axis[i] = (coahrs_real)c->j1[i];
        p.child_axis[i] = (coahrs_real)c->j2[i];
    }
    return p;
}

/* The constraint's axes checked on the truth, so that a failure below is the estimator's. */
static double two_dof_truth_defect(const TwoDof *c, const double qp[4], const double qc[4]) {
    double a[3], b[3], rz[4], qcp[4];
    rot_z_d(c->delta0, rz);
    check_quat_mul_d(rz, qc, qcp);
    rotate_d(qp, c->j1, a);
    rotate_d(qcp, c->j2, b);
    return fabs(a[0] * b[0] + a[1] * b[1] + a[2] * b[2]);
}

static void test_two_dof(void) {
    CheckRng rng = check_rng(0x4a03);
    double worst = 0.0;
    int n;
    for (n = 0; n < 30; ++n) {
        const TwoDof c = two_dof_case(&rng);
        const CoahrsJointParams p = two_dof_params(&c);
        Walk walk = walk_start(&rng);
        CoahrsJointHeading jh;
        CoahrsJointDiagnostics d;
        Seen seen = {0, 0, 0, 0, 0};
        double defect = 0.0;
        long k, first_jump = -1, mismatch_late = 0;
        check_context("2-DoF case %d (delta0 %.3f)", n, c.delta0);
        CHECK_EQ_INT(coahrs_joint_heading_init(&jh, &p), COAHRS_OK);
        for (k = 0; k < 2000; ++k) {
            double qc[4];
            uint32_t f;
            walk_step(&walk);
            two_dof_child(&c, walk.q, (double)k * DT, qc);
            if (two_dof_truth_defect(&c, walk.q, qc) > defect) {
                defect = two_dof_truth_defect(&c, walk.q, qc);
            }
            f = update_d(&jh, walk.q, qc);
            if ((f & COAHRS_JOINT_FLAG_JUMPED) && first_jump < 0) {
                first_jump = k;
            }
            /* nothing is measured before the window's global minimum is trusted */
            if (first_jump < 0) {
                CHECK(!(f & (COAHRS_JOINT_FLAG_ACQUIRED | COAHRS_JOINT_FLAG_CONSTRAINED)));
            }
            /* the residual low-passed since before the jump (with δ = 0) decays within a few residual_tau */
            mismatch_late += first_jump >= 0 && k >= first_jump + 300 && (f & COAHRS_JOINT_FLAG_MISMATCH);
            seen_add(&seen, f);
        }
        d = coahrs_joint_heading_diagnostics(&jh);
        CHECK_LE(defect, 1e-12);
        CHECK_EQ_INT(mismatch_late, 0);
        CHECK(seen.jumps >= 1);
        /* not before acquire_min_time of data */
        CHECK(first_jump >= 199);
        CHECK_LE(fabs(wrap_d((double)d.delta - c.delta0)), 1e-2);
        CHECK(seen.last & COAHRS_JOINT_FLAG_ACQUIRED);
        CHECK(seen.last & COAHRS_JOINT_FLAG_CONSTRAINED);
        CHECK(!(seen.last & COAHRS_JOINT_FLAG_MISMATCH));
        CHECK_LE(d.residual, 1e-2);
        if (fabs(wrap_d((double)d.delta - c.delta0)) > worst) {
            worst = fabs(wrap_d((double)d.delta - c.delta0));
        }
    }
    check_context("");
    printf("  2-DoF: worst |delta - delta0| after 20 s %.3g rad\n", worst);
}

/* A 2-DoF joint with estimate_axes: nothing measured until the caller sets the axes; from then on
 * as a joint given those axes from the start would (the same δ to 1e-2), the angle γ set with them
 * in use (a wrong γ shows in the residual), bad angles refused with nothing changed. */
static void test_two_dof_axes_set_by_caller(void) {
    CheckRng rng = check_rng(0x4a05);
    int n;
    for (n = 0; n < 10; ++n) {
        const TwoDof c = two_dof_case(&rng);
        CoahrsJointParams p = two_dof_params(&c);
        const coahrs_real bad_angles[4] = {COAHRS_R(-0.1), COAHRS_R(3.2), (coahrs_real)NAN, (coahrs_real)INFINITY};
        coahrs_real j1[3], j2[3];
        int wrong, i, b;
        for (i = 0; i < 3; ++i) {
            j1[i] = (coahrs_real)c.j1[i];
            j2[i] = (coahrs_real)c.j2[i];
        }
        p.estimate_axes = 1;
        p.parent_axis[0] = COAHRS_R(1.0); /* ignored: not the joint's */
        p.parent_axis[1] = COAHRS_R(0.0);
        p.parent_axis[2] = COAHRS_R(0.0);
        for (wrong = 0; wrong < 2; ++wrong) {
            CoahrsJointHeading jh, before;
            Walk walk = walk_start(&rng);
            Seen seen = {0, 0, 0, 0, 0};
            long k;
            check_context("2-DoF axes set by the caller, case %d, %s angle", n, wrong ? "wrong" : "true");
            memset(&jh, 0, sizeof jh); /* the padding too: the state is compared with memcmp below */
            CHECK_EQ_INT(coahrs_joint_heading_init(&jh, &p), COAHRS_OK);
            for (k = 0; k < 3000; ++k) {
                double qc[4];
                uint32_t f;
                walk_step(&walk);
                two_dof_child(&c, walk.q, (double)k * DT, qc);
                if (k == 500) {
                    for (b = 0; b < 4; ++b) {
                        memcpy(&before, &jh, sizeof jh);
                        CHECK_EQ_INT(coahrs_joint_heading_set_axes(&jh, j1, j2, bad_angles[b]), COAHRS_ERR_ARGUMENT);
                        CHECK(memcmp(&before.state, &jh.state, sizeof jh.state) == 0);
                    }
                    CHECK_EQ_INT(coahrs_joint_heading_set_axes(&jh, j1, j2,
                                                                (coahrs_real)(0.5 * CHECK_PI + (wrong ? 0.2 : 0.0))),
                                 COAHRS_OK);
                    if (!wrong) {
                        /* δ from outside (a fit's heading offset): acquired at once; bad values refused */
                        const coahrs_real bad[4][2] = {{(coahrs_real)NAN, COAHRS_R(0.1)}, {COAHRS_R(0.0), COAHRS_R(0.0)},
                                                       {COAHRS_R(0.0), COAHRS_R(-1.0)}, {COAHRS_R(0.0), (coahrs_real)INFINITY}};
                        for (b = 0; b < 4; ++b) {
                            memcpy(&before, &jh, sizeof jh);
                            CHECK_EQ_INT(coahrs_joint_heading_set_delta(&jh, bad[b][0], bad[b][1]), COAHRS_ERR_ARGUMENT);
                            CHECK(memcmp(&before.state, &jh.state, sizeof jh.state) == 0);
                        }
                        CHECK_EQ_INT(coahrs_joint_heading_set_delta(NULL, COAHRS_R(0.0), COAHRS_R(0.1)), COAHRS_ERR_NULL);
                        CHECK_EQ_INT(coahrs_joint_heading_set_delta(&jh, (coahrs_real)(c.delta0 + 0.05), COAHRS_R(0.1)),
                                     COAHRS_OK);
                    }
                }
                f = update_d(&jh, walk.q, qc);
                if (k == 500 && !wrong) {
                    CHECK(f & COAHRS_JOINT_FLAG_ACQUIRED);
                    CHECK_LE(fabs(wrap_d((double)jh.state.delta - c.delta0)), 0.06);
                }
                if (k < 500) {
                    CHECK(!(f & (COAHRS_JOINT_FLAG_ACQUIRED | COAHRS_JOINT_FLAG_CONSTRAINED | COAHRS_JOINT_FLAG_AXES_ESTIMATED)));
                } else {
                    CHECK(f & COAHRS_JOINT_FLAG_AXES_ESTIMATED);
                }
                seen_add(&seen, f);
            }
            if (!wrong) {
                const CoahrsJointDiagnostics d = coahrs_joint_heading_diagnostics(&jh);
                CHECK_LE(fabs(wrap_d((double)d.delta - c.delta0)), 1e-2);
                CHECK(!(seen.last & COAHRS_JOINT_FLAG_MISMATCH));
                CHECK_LE(d.residual, 1e-2);
            } else {
                /* γ 0.2 rad off: no δ meets it, and the residual says so (measured 0.09-0.22 rad at the
                 * end; flagged on some samples of every case, not always on the last: a jump restarts
                 * the settling time) */
                CHECK((double)jh.state.residual > 0.05);
                CHECK(seen.mismatch > 0);
            }
        }
    }
    check_context("");
}

/* ---------------------------------------------------------------------------------------------
 * Ball joint
 * ------------------------------------------------------------------------------------------- */

static void test_ball(void) {
    CheckRng rng = check_rng(0x4a04);
    int n;
    for (n = 0; n < 10; ++n) {
        CoahrsJointParams p = coahrs_joint_params_default;
        const double target0 = check_rng_range(&rng, -CHECK_PI, CHECK_PI);
        const double ramp = check_rng_range(&rng, -1.0, 1.0) * CHECK_DEG; /* rad/s */
        Walk parent = walk_start(&rng), child = walk_start(&rng);
        CoahrsJointHeading jh;
        CoahrsJointDiagnostics d;
        coahrs_real sigma_before, rate_held, delta_held;
        long k, grew = 0, not_mag = 0, constrained = 0, changed = 0;
        double err;
        p.type = COAHRS_JOINT_BALL;
        check_context("ball case %d (target %.3f, ramp %.3g rad/s)", n, target0, ramp);
        CHECK_EQ_INT(coahrs_joint_heading_init(&jh, &p), COAHRS_OK);
        /* no target: nothing measures δ, which stays 0; its σ stays at the prior π */
        for (k = 0; k < 500; ++k) {
            uint32_t f;
            walk_step(&parent);
            walk_step(&child);
            f = update_d(&jh, parent.q, child.q);
            d = coahrs_joint_heading_diagnostics(&jh);
            changed += d.delta != COAHRS_R(0.0) || d.rate != COAHRS_R(0.0);
            CHECK_EQ_INT(f, 0);
        }
        CHECK_EQ_INT(changed, 0);
        CHECK_NEAR(d.delta_sigma, CHECK_PI, 1e-6);
        /* a target (a ramp, as a parent's drifting heading): δ starts there and follows it */
        for (k = 0; k < 4000; ++k) {
            const coahrs_real target = (coahrs_real)wrap_d(target0 + ramp * (double)k * DT);
            coahrs_real qp[4], qc[4];
            uint32_t f;
            walk_step(&parent);
            walk_step(&child);
            to_real4(parent.q, qp);
            to_real4(child.q, qc);
            f = coahrs_joint_heading_update(&jh, qp, qc, (coahrs_real)DT, &target);
            not_mag += f != (uint32_t)COAHRS_JOINT_FLAG_MAG_USED;
            if (k == 0) {
                CHECK_NEAR(wrap_d((double)jh.state.delta - (double)target), 0.0, 1e-6);
            }
        }
        CHECK_EQ_INT(not_mag, 0);
        d = coahrs_joint_heading_diagnostics(&jh);
        err = wrap_d((double)d.delta - (target0 + ramp * 3999.0 * DT));
        CHECK_LE(fabs(err), 1e-2);
        CHECK_LE(fabs((double)d.rate - ramp), 0.2 * CHECK_DEG);
        CHECK(d.delta_sigma < COAHRS_R(0.1));
        /* the target gone: δ runs on at its rate, only predicted, and its σ grows on every sample */
        rate_held = d.rate;
        delta_held = d.delta;
        sigma_before = d.delta_sigma;
        for (k = 0; k < 2000; ++k) {
            uint32_t f;
            walk_step(&parent);
            walk_step(&child);
            f = update_d(&jh, parent.q, child.q);
            constrained += f != 0u;
            d = coahrs_joint_heading_diagnostics(&jh);
            grew += d.delta_sigma > sigma_before;
            sigma_before = d.delta_sigma;
        }
        CHECK_EQ_INT(constrained, 0);
        CHECK_EQ_INT(grew, 2000);
        CHECK(d.rate == rate_held);
        CHECK_NEAR(wrap_d((double)d.delta - (double)delta_held - (double)rate_held * 2000.0 * DT), 0.0,
                   CHECK_TOL(1e-9, 1e-3)); /* float: 2000 roundings of δ + δ̇ dt */
    }
    check_context("");
}

/* ---------------------------------------------------------------------------------------------
 * State: a copy continues exactly; reset forgets
 * ------------------------------------------------------------------------------------------- */

/* A hinge (random motion) or a 2-DoF joint, `n` samples from sample `k0` of the case's motion. */
typedef struct {
    int two_dof;
    Hinge hinge;
    TwoDof tdof;
    Walk walk;
} Motion;

static void motion_sample(Motion *m, long k, coahrs_real qp[4], coahrs_real qc[4]) {
    double c[4];
    walk_step(&m->walk);
    if (m->two_dof) {
        two_dof_child(&m->tdof, m->walk.q, (double)k * DT, c);
    } else {
        hinge_child(&m->hinge, m->walk.q, (double)k * DT, c);
    }
    to_real4(m->walk.q, qp);
    to_real4(c, qc);
}

static void test_state_copy_and_reset(void) {
    CheckRng rng = check_rng(0x4a05);
    int n;
    for (n = 0; n < 8; ++n) {
        Motion m, m_copy;
        CoahrsJointParams p;
        static CoahrsJointHeading a, b, fresh, restored;
        const coahrs_real identity[4] = {COAHRS_R(1.0), COAHRS_R(0.0), COAHRS_R(0.0), COAHRS_R(0.0)};
        long k, flags_differ = 0;
        m.two_dof = n % 2;
        m.hinge = hinge_case(&rng);
        m.tdof = two_dof_case(&rng);
        m.walk = walk_start(&rng);
        /* cases 4..7 with a target on every other sample too */
        p = m.two_dof ? two_dof_params(&m.tdof) : hinge_params(&m.hinge, 1.0);
        check_context("state case %d (%s)", n, m.two_dof ? "2-DoF" : "hinge");
        memset(&a, 0, sizeof a);
        memset(&b, 0, sizeof b);
        memset(&fresh, 0, sizeof fresh);
        memset(&restored, 0, sizeof restored);
        CHECK_EQ_INT(coahrs_joint_heading_init(&a, &p), COAHRS_OK);
        CHECK_EQ_INT(coahrs_joint_heading_init(&fresh, &p), COAHRS_OK);
        CHECK_EQ_INT(coahrs_joint_heading_init(&restored, &p), COAHRS_OK);
        for (k = 0; k < 700; ++k) {
            coahrs_real qp[4], qc[4];
            const coahrs_real target = COAHRS_R(0.3);
            motion_sample(&m, k, qp, qc);
            (void)coahrs_joint_heading_update(&a, qp, qc, (coahrs_real)DT, n >= 4 && k % 2 ? &target : NULL);
        }
        memcpy(&b, &a, sizeof a);
        restored.state = a.state; /* saving and restoring the state alone resumes exactly too */
        m_copy = m;
        for (k = 700; k < 1500; ++k) {
            coahrs_real qp[4], qc[4];
            const coahrs_real target = COAHRS_R(0.3);
            const coahrs_real *t = n >= 4 && k % 2 ? &target : NULL;
            uint32_t fa, fb, fr;
            motion_sample(&m, k, qp, qc);
            fa = coahrs_joint_heading_update(&a, qp, qc, (coahrs_real)DT, t);
            fb = coahrs_joint_heading_update(&b, qp, qc, (coahrs_real)DT, t);
            fr = coahrs_joint_heading_update(&restored, qp, qc, (coahrs_real)DT, t);
            flags_differ += fa != fb || fa != fr;
        }
        CHECK_EQ_INT(flags_differ, 0);
        CHECK_BITWISE_EQ(&a, &b, sizeof a);
        CHECK_BITWISE_EQ(&a.state, &restored.state, sizeof a.state);
        CHECK(a.state.acquired == 1);
        /* reset: the state of a new estimator, and from there the same results as a new one */
        coahrs_joint_heading_reset(&a);
        CHECK_BITWISE_EQ(&a.state, &fresh.state, sizeof a.state);
        CHECK_BITWISE_EQ(&a.params, &fresh.params, sizeof a.params);
        CHECK_EQ_INT(coahrs_joint_heading_update(&a, identity, identity, COAHRS_R(0.0), NULL), 0);
        coahrs_joint_heading_reset(&a);
        m = m_copy;
        for (k = 700; k < 1200; ++k) {
            coahrs_real qp[4], qc[4];
            uint32_t fa, ff;
            motion_sample(&m, k, qp, qc);
            fa = coahrs_joint_heading_update(&a, qp, qc, (coahrs_real)DT, NULL);
            ff = coahrs_joint_heading_update(&fresh, qp, qc, (coahrs_real)DT, NULL);
            flags_differ += fa != ff;
        }
        CHECK_EQ_INT(flags_differ, 0);
        CHECK_BITWISE_EQ(&a.state, &fresh.state, sizeof a.state);
    }
    check_context("");
}

/* Non-finite inputs: nothing measured, nothing non-finite; a NaN target is no target. */
static void test_bad_inputs(void) {
    CheckRng rng = check_rng(0x4a08);
    const Hinge h = hinge_case(&rng);
    const CoahrsJointParams p = hinge_params(&h, 1.0);
    const coahrs_real nan_ = (coahrs_real)NAN, inf_ = (coahrs_real)INFINITY;
    Walk walk = walk_start(&rng);
    static CoahrsJointHeading jh, other;
    coahrs_real qp[4], qc[4], bad[4];
    double c[4];
    long k;
    int i;
    memset(&jh, 0, sizeof jh);
    CHECK_EQ_INT(coahrs_joint_heading_init(&jh, &p), COAHRS_OK);
    for (k = 0; k < 300; ++k) {
        walk_step(&walk);
        hinge_child(&h, walk.q, (double)k * DT, c);
        to_real4(walk.q, qp);
        to_real4(c, qc);
        (void)coahrs_joint_heading_update(&jh, qp, qc, (coahrs_real)DT, NULL);
    }
    for (i = 0; i < 4; ++i) {
        const coahrs_real dts[3] = {nan_, COAHRS_R(0.0), -inf_};
        uint32_t f;
        memcpy(bad, qp, sizeof bad);
        bad[i] = i % 2 ? nan_ : inf_;
        check_context("bad input %d", i);
        /* a bad attitude: predicted only (as a sample with nothing to measure) */
        memcpy(&other, &jh, sizeof jh);
        f = coahrs_joint_heading_update(&other, bad, qc, (coahrs_real)DT, NULL);
        CHECK_EQ_INT(f, COAHRS_JOINT_FLAG_ACQUIRED);
        CHECK(check_all_finite(&other.state.delta, 1) && check_all_finite(&other.state.p00, 1));
        memcpy(&other, &jh, sizeof jh);
        f = coahrs_joint_heading_update(&other, qp, bad, (coahrs_real)DT, NULL);
        CHECK_EQ_INT(f, COAHRS_JOINT_FLAG_ACQUIRED);
        CHECK(check_all_finite(&other.state.delta, 1) && check_all_finite(&other.state.residual, 1));
        /* no usable dt: nothing changes at all */
        if (i < 3) {
            memcpy(&other, &jh, sizeof jh);
            f = coahrs_joint_heading_update(&other, qp, qc, dts[i], NULL);
            CHECK_EQ_INT(f, COAHRS_JOINT_FLAG_ACQUIRED);
            CHECK_BITWISE_EQ(&other, &jh, sizeof jh);
        }
    }
    check_context("");
    /* a NaN target is no target */
    {
        static CoahrsJointHeading with_nan;
        memcpy(&with_nan, &jh, sizeof jh);
        memcpy(&other, &jh, sizeof jh);
        CHECK_EQ_INT(coahrs_joint_heading_update(&with_nan, qp, qc, (coahrs_real)DT, &nan_),
                     coahrs_joint_heading_update(&other, qp, qc, (coahrs_real)DT, NULL));
        CHECK_BITWISE_EQ(&with_nan, &other, sizeof jh);
    }
    CHECK_EQ_INT(coahrs_joint_heading_update(NULL, qp, qc, (coahrs_real)DT, NULL), 0);
    CHECK_EQ_INT(coahrs_joint_heading_update(&jh, NULL, qc, (coahrs_real)DT, NULL), 0);
}

/* ---------------------------------------------------------------------------------------------
 * Parameters
 * ------------------------------------------------------------------------------------------- */

typedef struct {
    const char *name;
    coahrs_real *(*field)(CoahrsJointParams *p);
    double lo, hi; /* allowed range */
    int open_lo;   /* lo itself refused */
} Field;

#define INF 1e300
/* Every real parameter once: name, allowed range [lo, hi], lo itself refused. */
#define JOINT_REAL_FIELDS(X)                   \
    X(axis_angle, 0.0, CHECK_PI, 0)            \
    X(constraint_sigma, 0.0, INF, 1)           \
    X(constraint_corr_time, 0.0, INF, 1)       \
    X(heading_noise, 0.0, INF, 0)              \
    X(rate_noise, 0.0, INF, 0)                 \
    X(rate_max, 0.0, INF, 0)                   \
    X(initial_rate_sigma, 0.0, INF, 0)         \
    X(acquire_tau, 0.0, INF, 1)                \
    X(acquire_min_time, 0.0, INF, 1)           \
    X(acquire_period, 0.0, INF, 1)             \
    X(acquire_ratio, 0.0, 1.0, 1)              \
    X(acquire_min_step, 0.0, CHECK_PI, 0)      \
    X(mag_sigma, 0.0, INF, 1)                  \
    X(mag_corr_time, 0.0, INF, 1)              \
    X(residual_tau, 0.0, INF, 1)               \
    X(residual_limit, 0.0, INF, 1)             \
    X(min_weight, 0.0, 0.999, 0)               \
    X(axes_window_tau, 0.0, INF, 1)            \
    X(axes_ready_sigma, 0.0, INF, 1)

#define FIELD_ACCESSOR(f, lo, hi, open_lo) \
    static coahrs_real *field_##f(CoahrsJointParams *p) { return &p->f; }
JOINT_REAL_FIELDS(FIELD_ACCESSOR)
#define FIELD_ENTRY(f, lo, hi, open_lo) {#f, field_##f, lo, hi, open_lo},
static const Field k_fields[] = {JOINT_REAL_FIELDS(FIELD_ENTRY)};

/* One refused parameter set: the check names `name`; init refuses it and leaves jh unchanged. */
static void expect_refused(const CoahrsJointParams *p, const char *name) {
    static CoahrsJointHeading jh, before;
    const CoahrsParamCheck c = coahrs_joint_params_check(p);
    CHECK_EQ_INT(c.status, COAHRS_ERR_PARAM);
    CHECK_MSG(c.name != NULL && strcmp(c.name, name) == 0, "named %s, expected %s", c.name ? c.name : "(null)",
              name);
    memset(&jh, 0, sizeof jh);
    CHECK_EQ_INT(coahrs_joint_heading_init(&jh, NULL), COAHRS_OK);
    jh.state.delta = COAHRS_R(1.25); /* a state of its own, which a refused init must keep */
    memcpy(&before, &jh, sizeof jh);
    CHECK_EQ_INT(coahrs_joint_heading_init(&jh, p), COAHRS_ERR_PARAM);
    CHECK_BITWISE_EQ(&jh, &before, sizeof jh);
}

static void expect_accepted(const CoahrsJointParams *p) {
    CoahrsJointHeading jh;
    CHECK_EQ_INT(coahrs_joint_params_check(p).status, COAHRS_OK);
    CHECK_EQ_INT(coahrs_joint_heading_init(&jh, p), COAHRS_OK);
}

static void test_params_check(void) {
    const coahrs_real nan_ = (coahrs_real)NAN;
    size_t i;
    int k, t;
    CoahrsJointParams p;
    CoahrsJointHeading jh;
    expect_accepted(&coahrs_joint_params_default);
    CHECK_EQ_INT(coahrs_joint_heading_init(&jh, NULL), COAHRS_OK);
    CHECK_BITWISE_EQ(&jh.params, &coahrs_joint_params_default, sizeof jh.params);
    CHECK_EQ_INT(coahrs_joint_heading_init(NULL, NULL), COAHRS_ERR_NULL);
    for (i = 0; i < sizeof k_fields / sizeof k_fields[0]; ++i) {
        const Field *f = &k_fields[i];
        const double nan_d = (double)NAN, inf_d = (double)INFINITY;
        const double bad[] = {nan_d, -1.0, -1e-6, f->open_lo ? 0.0 : -inf_d, f->hi < INF ? f->hi + 1e-3 : nan_d,
                              inf_d};
        check_context("parameter %s", f->name);
        for (k = 0; k < (int)(sizeof bad / sizeof bad[0]); ++k) {
            p = coahrs_joint_params_default;
            *f->field(&p) = (coahrs_real)bad[k];
            expect_refused(&p, f->name);
        }
        /* the ends of the range that are allowed */
        p = coahrs_joint_params_default;
        if (!f->open_lo) {
            *f->field(&p) = (coahrs_real)f->lo;
            expect_accepted(&p);
        }
        if (f->hi < INF) { /* (float)π > π: the float just below */
            *f->field(&p) = (coahrs_real)CHECK_TOL(f->hi, f->hi * (1.0 - 1e-7));
            expect_accepted(&p);
        }
    }
    for (k = 0; k < 2; ++k) {
        const char *name = k == 0 ? "parent_axis" : "child_axis";
        const coahrs_real bad[][3] = {{COAHRS_R(0.0), COAHRS_R(0.0), COAHRS_R(0.0)},
                                      {COAHRS_R(1.0), nan_, COAHRS_R(0.0)},
                                      {(coahrs_real)INFINITY, COAHRS_R(0.0), COAHRS_R(0.0)},
                                      {COAHRS_R(1e30), COAHRS_R(1e30), COAHRS_R(1e30)}};
        check_context("parameter %s", name);
        for (t = 0; t < (int)(sizeof bad / sizeof bad[0]); ++t) {
            p = coahrs_joint_params_default;
            memcpy(k == 0 ? p.parent_axis : p.child_axis, bad[t], sizeof bad[t]);
            if (CHECK_IS_FLOAT || t < 3) { /* |1e30 (1, 1, 1)|² overflows in float only */
                expect_refused(&p, name);
            } else {
                expect_accepted(&p);
            }
        }
        /* any length > 0 will do */
        p = coahrs_joint_params_default;
        (k == 0 ? p.parent_axis : p.child_axis)[0] = COAHRS_R(1e-3);
        (k == 0 ? p.parent_axis : p.child_axis)[2] = COAHRS_R(0.0);
        expect_accepted(&p);
    }
    check_context("parameter type");
    for (t = -1; t <= 4; ++t) {
        p = coahrs_joint_params_default;
        p.type = (CoahrsJointType)t;
        if (t >= 0 && t <= 2) {
            expect_accepted(&p);
        } else {
            expect_refused(&p, "type");
        }
    }
    check_context("parameter estimate_axes");
    for (t = -1; t <= 2; ++t) {
        for (k = 0; k < 3; ++k) {
            p = coahrs_joint_params_default;
            p.type = (CoahrsJointType)k;
            p.estimate_axes = t;
            if (t == 0 || (t == 1 && k != (int)COAHRS_JOINT_BALL)) { /* a hinge's or a 2-DoF joint's */
                expect_accepted(&p);
            } else {
                expect_refused(&p, "estimate_axes");
            }
        }
    }
    check_context("");
    /* unit axes and cos γ derived from the parameters */
    p = coahrs_joint_params_default;
    p.parent_axis[0] = COAHRS_R(3.0);
    p.parent_axis[1] = COAHRS_R(0.0);
    p.parent_axis[2] = COAHRS_R(4.0);
    p.axis_angle = COAHRS_R(1.0);
    CHECK_EQ_INT(coahrs_joint_heading_init(&jh, &p), COAHRS_OK);
    CHECK_NEAR(jh.coeffs.parent_axis[0], 0.6, 1e-6);
    CHECK_NEAR(jh.coeffs.parent_axis[2], 0.8, 1e-6);
    CHECK_NEAR(jh.coeffs.cos_angle, cos(1.0), 1e-6);
}

/* ---------------------------------------------------------------------------------------------
 * Chain
 * ------------------------------------------------------------------------------------------- */

#define CH_N 4     /* sensors: 0 the root, 1 on a hinge to 0, 2 on a 2-DoF joint to 1, 3 on a ball joint to 0 */
#define CH_STEPS 1500
static const int k_parent[CH_N] = {-1, 0, 1, 0};

typedef struct {
    coahrs_real gyr[CH_STEPS * CH_N * 3];
    coahrs_real acc[CH_STEPS * CH_N * 3];
    coahrs_real mag[CH_STEPS * CH_N * 3];
    coahrs_real dt[CH_STEPS];
} ChainData;

typedef struct {
    coahrs_real quat[CH_STEPS * CH_N * 4];
    coahrs_real delta[CH_STEPS * CH_N];
    coahrs_real residual[CH_STEPS * CH_N];
    uint32_t joint_flags[CH_STEPS * CH_N];
    uint32_t sensor_flags[CH_STEPS * CH_N];
} ChainOut;

static ChainData g_data;
static ChainOut g_out_batch, g_out_single;
static CoahrsChain g_chain_a, g_chain_b;

/* Body rate taking q0 to q1 over dt: 2 log(q0* ⊗ q1) / dt. */
static void body_rate_d(const double q0[4], const double q1[4], double dt, double w[3]) {
    const double c[4] = {q0[0], -q0[1], -q0[2], -q0[3]};
    double d[4], n, angle;
    int i;
    check_quat_mul_d(c, q1, d);
    if (d[0] < 0.0) {
        for (i = 0; i < 4; ++i) {
            d[i] = -d[i];
        }
    }
    n = sqrt(d[1] * d[1] + d[2] * d[2] + d[3] * d[3]);
    angle = 2.0 * atan2(n, d[0]);
    for (i = 0; i < 3; ++i) {
        w[i] = n > 0.0 ? angle * d[i + 1] / n / dt : 0.0;
    }
}

/* NED readings of the four sensors of a moving chain (with the joints' constraints), dt jittered. */
static void make_chain_data(ChainData *cd, uint64_t seed) {
    CheckRng rng = check_rng(seed);
    const double acc_ref[3] = {0.0, 0.0, -9.81};
    const double mag_ref[3] = {0.5 * cos(1.0), 0.0, 0.5 * sin(1.0)};
    const Hinge h = hinge_case(&rng);
    const TwoDof c = two_dof_case(&rng);
    Walk root = walk_start(&rng), ball = walk_start(&rng);
    double prev[CH_N][4], cur[CH_N][4], t = 0.0;
    long k;
    int s, i;
    for (k = -1; k < CH_STEPS; ++k) {
        const double dt = 0.01 * (1.0 + 0.1 * check_rng_range(&rng, -1.0, 1.0));
        walk_step(&root);
        walk_step(&ball);
        t += dt;
        memcpy(cur[0], root.q, sizeof cur[0]);
        hinge_child(&h, cur[0], t, cur[1]);
        two_dof_child(&c, cur[1], t, cur[2]);
        memcpy(cur[3], ball.q, sizeof cur[3]);
        if (k >= 0) {
            cd->dt[k] = (coahrs_real)dt;
            for (s = 0; s < CH_N; ++s) {
                double w[3], m[9], a[3], f[3];
                const size_t row = 3 * ((size_t)k * CH_N + (size_t)s);
                body_rate_d(prev[s], cur[s], dt, w);
                check_quat_to_matrix_d(cur[s], m);
                check_mat_t_vec_d(m, acc_ref, a);
                check_mat_t_vec_d(m, mag_ref, f);
                for (i = 0; i < 3; ++i) {
                    cd->gyr[row + (size_t)i] = (coahrs_real)(w[i] + 0.002 * check_rng_normal(&rng));
                    cd->acc[row + (size_t)i] = (coahrs_real)(a[i] + 0.05 * check_rng_normal(&rng));
                    cd->mag[row + (size_t)i] = (coahrs_real)(f[i] + 0.002 * check_rng_normal(&rng));
                }
            }
        }
        memcpy(prev, cur, sizeof prev);
    }
}

static void chain_joint_params(CoahrsJointParams jp[CH_N], uint64_t seed) {
    CheckRng rng = check_rng(seed);
    const Hinge h = hinge_case(&rng);
    const TwoDof c = two_dof_case(&rng);
    jp[0] = coahrs_joint_params_default; /* the root's: ignored */
    jp[1] = hinge_params(&h, 1.0);
    jp[2] = two_dof_params(&c);
    jp[3] = coahrs_joint_params_default;
    jp[3].type = COAHRS_JOINT_BALL;
}

static int chain_init_clean(CoahrsChain *chain, const CoahrsJointParams *jp) {
    memset(chain, 0, sizeof *chain);
    return coahrs_chain_init(chain, CH_N, k_parent, NULL, jp);
}

static void test_chain_init(void) {
    static CoahrsChain chain;
    CoahrsJointParams jp[COAHRS_CHAIN_MAX_SENSORS];
    CoahrsParams sp = coahrs_params_extended_default;
    int parent[COAHRS_CHAIN_MAX_SENSORS + 1];
    int i, n;
    for (i = 0; i <= COAHRS_CHAIN_MAX_SENSORS; ++i) {
        parent[i] = i - 1; /* a chain in a line */
    }
    for (i = 0; i < COAHRS_CHAIN_MAX_SENSORS; ++i) {
        jp[i] = coahrs_joint_params_default;
    }
    CHECK_EQ_INT(coahrs_chain_init(NULL, 1, parent, NULL, NULL), COAHRS_ERR_NULL);
    CHECK_EQ_INT(coahrs_chain_init(&chain, 1, NULL, NULL, NULL), COAHRS_ERR_NULL);
    CHECK_EQ_INT(coahrs_chain_init(&chain, 0, parent, NULL, NULL), COAHRS_ERR_ARGUMENT);
    CHECK_EQ_INT(coahrs_chain_init(&chain, -1, parent, NULL, NULL), COAHRS_ERR_ARGUMENT);
    CHECK_EQ_INT(coahrs_chain_init(&chain, COAHRS_CHAIN_MAX_SENSORS + 1, parent, NULL, NULL), COAHRS_ERR_ARGUMENT);
    for (n = 1; n <= COAHRS_CHAIN_MAX_SENSORS; ++n) {
        check_context("chain of %d", n);
        CHECK_EQ_INT(coahrs_chain_init(&chain, n, parent, NULL, jp), COAHRS_OK);
        CHECK_EQ_INT(chain.n_sensors, n);
        /* every parent index ≥ its own index, or below −1, is refused */
        for (i = 0; i < n; ++i) {
            const int keep = parent[i];
            const int bad[3] = {i, i + 1, -2};
            int b;
            for (b = 0; b < 3; ++b) {
                parent[i] = bad[b];
                CHECK_EQ_INT(coahrs_chain_init(&chain, n, parent, NULL, jp), COAHRS_ERR_ARGUMENT);
            }
            parent[i] = keep;
        }
    }
    check_context("");
    /* more roots are fine; NULL joint parameters: every joint a ball joint */
    {
        const int forest[4] = {-1, -1, 0, 1};
        CHECK_EQ_INT(coahrs_chain_init(&chain, 4, forest, NULL, NULL), COAHRS_OK);
        for (i = 0; i < 4; ++i) {
            CHECK(forest[i] < 0 || chain.joint[i].params.type == COAHRS_JOINT_BALL);
        }
    }
    /* a bad joint parameter set: refused for a joint, ignored for a root */
    jp[2].residual_tau = COAHRS_R(-1.0);
    CHECK_EQ_INT(coahrs_chain_init(&chain, 4, parent, NULL, jp), COAHRS_ERR_PARAM);
    jp[2] = coahrs_joint_params_default;
    jp[0].residual_tau = COAHRS_R(-1.0);
    CHECK_EQ_INT(coahrs_chain_init(&chain, 4, parent, NULL, jp), COAHRS_OK);
    /* coahrs_chain_set_joint_axes: a hinge's or a 2-DoF joint's axes (and γ) from the next step;
     * refused for a root, a ball joint, a sensor out of range, a bad angle, with nothing changed */
    {
        CoahrsJointParams cp[CH_N];
        const coahrs_real x[3] = {COAHRS_R(2.0), COAHRS_R(0.0), COAHRS_R(0.0)};
        const coahrs_real y[3] = {COAHRS_R(0.0), COAHRS_R(1.0), COAHRS_R(0.0)};
        static CoahrsChain before;
        int s;
        chain_joint_params(cp, 0x4a77);
        cp[2].estimate_axes = 1;
        CHECK_EQ_INT(chain_init_clean(&chain, cp), COAHRS_OK);
        CHECK_EQ_INT(chain.joint[2].state.axes_known, 0);
        before = chain;
        for (s = -1; s <= CH_N; ++s) {
            if (s == 1 || s == 2) {
                continue;
            }
            CHECK_EQ_INT(coahrs_chain_set_joint_axes(&chain, s, x, y, COAHRS_R(1.0)), COAHRS_ERR_ARGUMENT);
        }
        CHECK_EQ_INT(coahrs_chain_set_joint_axes(&chain, 2, x, y, COAHRS_R(-1.0)), COAHRS_ERR_ARGUMENT);
        CHECK_EQ_INT(coahrs_chain_set_joint_axes(NULL, 2, x, y, COAHRS_R(1.0)), COAHRS_ERR_NULL);
        CHECK(memcmp(&before, &chain, sizeof chain) == 0);
        CHECK_EQ_INT(coahrs_chain_set_joint_axes(&chain, 2, x, y, COAHRS_R(1.0)), COAHRS_OK);
        CHECK_EQ_INT(chain.joint[2].state.axes_known, 1);
        CHECK_NEAR(chain.joint[2].state.parent_axis[0], 1.0, 1e-6);
        CHECK_NEAR(chain.joint[2].state.cos_angle, cos(1.0), 1e-6);
        CHECK_EQ_INT(coahrs_chain_set_joint_axes(&chain, 1, y, y, COAHRS_R(-1.0)), COAHRS_OK); /* a hinge: no γ */
        CHECK_NEAR(chain.joint[1].state.child_axis[1], 1.0, 1e-6);
        /* coahrs_chain_set_joint_delta: the same joints, the same refusals */
        before = chain;
        for (s = -1; s <= CH_N; ++s) {
            if (s == 1 || s == 2) {
                continue;
            }
            CHECK_EQ_INT(coahrs_chain_set_joint_delta(&chain, s, COAHRS_R(0.5), COAHRS_R(0.1)), COAHRS_ERR_ARGUMENT);
        }
        CHECK_EQ_INT(coahrs_chain_set_joint_delta(&chain, 2, COAHRS_R(0.5), COAHRS_R(0.0)), COAHRS_ERR_ARGUMENT);
        CHECK_EQ_INT(coahrs_chain_set_joint_delta(NULL, 2, COAHRS_R(0.5), COAHRS_R(0.1)), COAHRS_ERR_NULL);
        CHECK(memcmp(&before, &chain, sizeof chain) == 0);
        CHECK_EQ_INT(coahrs_chain_set_joint_delta(&chain, 2, COAHRS_R(0.5), COAHRS_R(0.1)), COAHRS_OK);
        CHECK_NEAR(chain.joint[2].state.delta, 0.5, 1e-6);
        CHECK_EQ_INT(chain.joint[2].state.acquired, 1);
    }
    /* a bad sensor parameter set */
    sp.k_sat[0] = (coahrs_real)NAN;
    CHECK_EQ_INT(coahrs_params_check(&sp).status, COAHRS_ERR_PARAM);
    CHECK_EQ_INT(coahrs_chain_init(&chain, 4, parent, &sp, jp), COAHRS_ERR_PARAM);
}

static void record(const CoahrsChain *chain, size_t t, ChainOut *o) {
    int i, k;
    for (i = 0; i < chain->n_sensors; ++i) {
        const size_t j = t * (size_t)chain->n_sensors + (size_t)i;
        for (k = 0; k < 4; ++k) {
            o->quat[4 * j + (size_t)k] = chain->quat[i][k];
        }
        o->delta[j] = chain->parent[i] < 0 ? COAHRS_R(0.0) : chain->joint[i].state.delta;
        o->residual[j] = chain->parent[i] < 0 ? COAHRS_R(0.0) : chain->joint[i].state.residual;
        o->joint_flags[j] = chain->joint_flags[i];
        o->sensor_flags[j] = chain->sensor_flags[i];
    }
}

static void test_chain_batch_equals_update(void) {
    CoahrsJointParams jp[CH_N];
    int variant;
    make_chain_data(&g_data, 0x4a06);
    chain_joint_params(jp, 0x4a07);
    for (variant = 0; variant < 3; ++variant) { /* 9D with dt[], 6D with dt[], 9D with dt_fixed */
        const coahrs_real *mag = variant == 1 ? NULL : g_data.mag;
        const coahrs_real *dt = variant == 2 ? NULL : g_data.dt;
        const coahrs_real dt_fixed = COAHRS_R(0.01);
        uint32_t or_differs = 0, acquired = 0;
        size_t t;
        int i, k;
        check_context("chain batch variant %d", variant);
        CHECK_EQ_INT(chain_init_clean(&g_chain_a, jp), COAHRS_OK);
        CHECK_EQ_INT(chain_init_clean(&g_chain_b, jp), COAHRS_OK);
        memset(&g_out_batch, 0, sizeof g_out_batch);
        memset(&g_out_single, 0, sizeof g_out_single);
        CHECK_EQ_INT(coahrs_chain_update_batch(&g_chain_a, g_data.gyr, g_data.acc, mag, dt, dt_fixed, CH_STEPS,
                                               g_out_batch.quat, g_out_batch.delta, g_out_batch.joint_flags,
                                               g_out_batch.sensor_flags, g_out_batch.residual, NULL),
                     COAHRS_OK);
        for (t = 0; t < CH_STEPS; ++t) {
            uint32_t all, expect = 0;
            all = coahrs_chain_update(&g_chain_b, g_data.gyr + 3 * CH_N * t, g_data.acc + 3 * CH_N * t,
                                      mag != NULL ? mag + 3 * CH_N * t : NULL, dt != NULL ? dt[t] : dt_fixed);
            record(&g_chain_b, t, &g_out_single);
            for (i = 0; i < CH_N; ++i) {
                expect |= g_chain_b.joint_flags[i];
            }
            or_differs |= all ^ expect;
            acquired |= all & COAHRS_JOINT_FLAG_ACQUIRED;
        }
        CHECK_EQ_INT(or_differs, 0);
        CHECK(acquired != 0u);
        CHECK_BITWISE_EQ(&g_out_batch, &g_out_single, sizeof g_out_batch);
        CHECK_BITWISE_EQ(&g_chain_a, &g_chain_b, sizeof g_chain_a);
        /* each sensor's output is its observer's attitude turned by its joint's offset */
        for (i = 0; i < CH_N; ++i) {
            coahrs_real q[4], expect[4];
            coahrs_observer_get_quat(&g_chain_b.sensor[i], q);
            if (k_parent[i] < 0) {
                memcpy(expect, q, sizeof q);
            } else {
                coahrs_joint_heading_apply(&g_chain_b.joint[i], q, expect);
            }
            for (k = 0; k < 4; ++k) {
                CHECK(g_chain_b.quat[i][k] == expect[k]);
            }
        }
        /* no outputs asked for: the same state */
        CHECK_EQ_INT(chain_init_clean(&g_chain_a, jp), COAHRS_OK);
        CHECK_EQ_INT(coahrs_chain_update_batch(&g_chain_a, g_data.gyr, g_data.acc, mag, dt, dt_fixed, CH_STEPS, NULL,
                                               NULL, NULL, NULL, NULL, NULL),
                     COAHRS_OK);
        CHECK_BITWISE_EQ(&g_chain_a, &g_chain_b, sizeof g_chain_a);
        /* n = 0 changes nothing (and needs no data); no chain or data: refused */
        CHECK_EQ_INT(coahrs_chain_update_batch(&g_chain_a, NULL, NULL, NULL, NULL, dt_fixed, 0, NULL, NULL, NULL, NULL,
                                               NULL, NULL),
                     COAHRS_OK);
        CHECK_BITWISE_EQ(&g_chain_a, &g_chain_b, sizeof g_chain_a);
        CHECK_EQ_INT(coahrs_chain_update_batch(NULL, g_data.gyr, g_data.acc, mag, dt, dt_fixed, 1, NULL, NULL, NULL,
                                               NULL, NULL, NULL),
                     COAHRS_ERR_NULL);
        CHECK_EQ_INT(coahrs_chain_update_batch(&g_chain_a, NULL, g_data.acc, mag, dt, dt_fixed, 1, NULL, NULL, NULL,
                                               NULL, NULL, NULL),
                     COAHRS_ERR_NULL);
        /* reset: the states of a new chain (the observers' coefficients keep their dt-cached gains) */
        coahrs_chain_reset(&g_chain_a);
        CHECK_EQ_INT(chain_init_clean(&g_chain_b, jp), COAHRS_OK);
        for (i = 0; i < CH_N; ++i) {
            CHECK_BITWISE_EQ(&g_chain_a.sensor[i].state, &g_chain_b.sensor[i].state, sizeof g_chain_a.sensor[i].state);
            CHECK_BITWISE_EQ(&g_chain_a.joint[i], &g_chain_b.joint[i], sizeof g_chain_a.joint[i]);
        }
        CHECK_BITWISE_EQ(g_chain_a.quat, g_chain_b.quat, sizeof g_chain_a.quat);
        CHECK_BITWISE_EQ(g_chain_a.joint_flags, g_chain_b.joint_flags, sizeof g_chain_a.joint_flags);
        CHECK_BITWISE_EQ(g_chain_a.sensor_flags, g_chain_b.sensor_flags, sizeof g_chain_a.sensor_flags);
    }
    check_context("");
}

/* A row of NaN in one sensor's gyr, acc or mag (or all three) on some steps: nothing non-finite. */
static void test_chain_nan_row(void) {
    CoahrsJointParams jp[CH_N];
    int sensor, what;
    chain_joint_params(jp, 0x4a07);
    for (sensor = 0; sensor < CH_N; ++sensor) {
        for (what = 0; what < 4; ++what) {
            size_t t, bad = 0;
            int i;
            make_chain_data(&g_data, 0x4a06);
            for (t = 300; t < CH_STEPS; t += 211) { /* a few single steps, and a run of 50 */
                size_t u;
                for (u = t; u < (t == 722 ? t + 50 : t + 1) && u < CH_STEPS; ++u) {
                    const size_t row = 3 * (u * CH_N + (size_t)sensor);
                    for (i = 0; i < 3; ++i) {
                        if (what == 0 || what == 3) {
                            g_data.gyr[row + (size_t)i] = (coahrs_real)NAN;
                        }
                        if (what == 1 || what == 3) {
                            g_data.acc[row + (size_t)i] = (coahrs_real)NAN;
                        }
                        if (what == 2 || what == 3) {
                            g_data.mag[row + (size_t)i] = (coahrs_real)NAN;
                        }
                    }
                }
            }
            check_context("NaN rows at sensor %d in %s", sensor,
                          what == 0 ? "gyr" : (what == 1 ? "acc" : (what == 2 ? "mag" : "gyr, acc, mag")));
            CHECK_EQ_INT(chain_init_clean(&g_chain_a, jp), COAHRS_OK);
            CHECK_EQ_INT(coahrs_chain_update_batch(&g_chain_a, g_data.gyr, g_data.acc, g_data.mag, g_data.dt, 0,
                                                   CH_STEPS, g_out_batch.quat, g_out_batch.delta,
                                                   g_out_batch.joint_flags, g_out_batch.sensor_flags,
                                                   g_out_batch.residual, NULL),
                         COAHRS_OK);
            for (t = 0; t < CH_STEPS * CH_N; ++t) {
                bad += !check_all_finite(g_out_batch.quat + 4 * t, 4) || !check_all_finite(g_out_batch.delta + t, 1)
                       || !check_all_finite(g_out_batch.residual + t, 1)
                       || fabs(check_quat_norm_d(g_out_batch.quat + 4 * t) - 1.0) > 1e-4;
            }
            CHECK_EQ_INT(bad, 0);
        }
    }
    check_context("");
}

int main(void) {
    test_hinge_random_motion();
    test_hinge_tilted();
    test_two_dof();
    test_two_dof_axes_set_by_caller();
    test_ball();
    test_state_copy_and_reset();
    test_bad_inputs();
    test_params_check();
    test_chain_init();
    test_chain_batch_equals_update();
    test_chain_nan_row();
    return check_report("test_joint_heading");
}
