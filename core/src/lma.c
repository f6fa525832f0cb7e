/* The Levenberg-Marquardt step of Section II-C and the closed-form initial attitude.
 * The readable twin of this file is python/coahrs/reference.py (lma_step, attitude_from_vectors). */
#include "coahrs/lma.h"

#include "coahrs/quaternion.h"

/* Solve A x = b for a symmetric positive definite 3×3 A (row-major) by the adjugate: A is
 * JᵀJ + λI with λ > 0, so it is never singular and a closed form beats a factorisation here. */
static void solve_sym3(const coahrs_real a[9], const coahrs_real b[3], coahrs_real x[3]) {
    const coahrs_real c00 = a[4] * a[8] - a[5] * a[7];
    const coahrs_real c01 = a[5] * a[6] - a[3] * a[8];
    const coahrs_real c02 = a[3] * a[7] - a[4] * a[6];
    const coahrs_real c11 = a[0] * a[8] - a[2] * a[6];
    const coahrs_real c12 = a[2] * a[3] - a[0] * a[5];
    const coahrs_real c22 = a[0] * a[4] - a[1] * a[3];
    const coahrs_real det = a[0] * c00 + a[1] * c01 + a[2] * c02;
    x[0] = (c00 * b[0] + c01 * b[1] + c02 * b[2]) / det;
    x[1] = (c01 * b[0] + c11 * b[1] + c12 * b[2]) / det;
    x[2] = (c02 * b[0] + c12 * b[1] + c22 * b[2]) / det;
}

/* Add s·([v×]ᵀ[v×]) = s·(|v|² I − v vᵀ) to the row-major 3×3 matrix a. */
static void add_skew_gram(coahrs_real a[9], const coahrs_real v[3], coahrs_real s) {
    const coahrs_real vv = coahrs_vec_dot(v, v);
    int i;
    int j;
    for (i = 0; i < 3; ++i) {
        for (j = 0; j < 3; ++j) {
            a[3 * i + j] += s * ((i == j ? vv : COAHRS_R(0.0)) - v[i] * v[j]);
        }
    }
}

void coahrs_lma_step(const coahrs_real q[4], const coahrs_real acc[3], const coahrs_real *mag,
                     const coahrs_real acc_ref[3], const coahrs_real mag_ref[3],
                     const CoahrsLmaSettings *settings, coahrs_real q_m[4]) {
    coahrs_real f_b[3];
    coahrs_real f_n[3];
    coahrs_real a[9] = {0};
    coahrs_real b[3];
    coahrs_real e[4];
    coahrs_real q_in[4];
    const coahrs_real lambda = settings->lambda;

    q_in[0] = q[0];
    q_in[1] = q[1];
    q_in[2] = q[2];
    q_in[3] = q[3];
    if (!coahrs_vec_normalize(acc, f_b)) {
        q_m[0] = q_in[0];
        q_m[1] = q_in[1];
        q_m[2] = q_in[2];
        q_m[3] = q_in[3];
        return;
    }
    coahrs_quat_rotate(q_in, f_b, f_n); /* step 2 */

    /* Steps 3-5 in closed form. With J_f = −2[f^N]× and z_f = g − f^N:
     * J_fᵀJ_f = 4(|f|²I − f fᵀ) and J_fᵀ z_f = 2 f^N × g; the magnetometer rows add the same
     * terms weighted by w². */
    add_skew_gram(a, f_n, COAHRS_R(4.0));
    coahrs_vec_cross(f_n, acc_ref, b);
    b[0] *= COAHRS_R(2.0);
    b[1] *= COAHRS_R(2.0);
    b[2] *= COAHRS_R(2.0);
    if (mag != NULL) {
        coahrs_real h_b[3];
        if (coahrs_vec_normalize(mag, h_b)) {
            const coahrs_real w2 = settings->mag_weight * settings->mag_weight;
            coahrs_real h_n[3];
            coahrs_real hm[3];
            coahrs_quat_rotate(q_in, h_b, h_n);
            add_skew_gram(a, h_n, COAHRS_R(4.0) * w2);
            coahrs_vec_cross(h_n, mag_ref, hm);
            b[0] += COAHRS_R(2.0) * w2 * hm[0];
            b[1] += COAHRS_R(2.0) * w2 * hm[1];
            b[2] += COAHRS_R(2.0) * w2 * hm[2];
        }
    }
    /* JᵀJ is singular along f^N when the magnetometer is absent (gravity says nothing about the
     * rotation about it), so there A's smallest eigenvalue is λ itself. A λ below the round-off of
     * JᵀJ's entries (4 (1 + w²) ε) leaves the solve numerically singular: the adjugate's
     * determinant comes out of the noise with any sign (NaN or a garbage step). Such a λ is raised
     * to 64 times that round-off: never in the double build (it stays below λ's lower bound 1e-9
     * for any valid mag_weight ≤ 100), to about 3e-5 (gravity only) in the float build. */
    {
        const coahrs_real w2 = mag != NULL ? settings->mag_weight * settings->mag_weight : COAHRS_R(0.0);
        const coahrs_real lambda_min = COAHRS_R(256.0) * COAHRS_EPS * (COAHRS_R(1.0) + w2);
        const coahrs_real l = lambda > lambda_min ? lambda : lambda_min;
        a[0] += l;
        a[4] += l;
        a[8] += l;
    }

    solve_sym3(a, b, e + 1); /* step 6: q_er = α O* z */
    if (!(isfinite(e[1]) && isfinite(e[2]) && isfinite(e[3]))) {
        /* Not expected after the floor above; a measurement that cannot be solved corrects nothing. */
        q_m[0] = q_in[0];
        q_m[1] = q_in[1];
        q_m[2] = q_in[2];
        q_m[3] = q_in[3];
        return;
    }
    e[0] = COAHRS_R(1.0);
    e[1] *= settings->alpha;
    e[2] *= settings->alpha;
    e[3] *= settings->alpha;
    (void)coahrs_quat_normalize(e);
    coahrs_quat_mul(e, q_in, q_m); /* step 7: earth-frame correction, left product */
    (void)coahrs_quat_normalize(q_m); /* keeps repeated iterations on the unit sphere */
}

int coahrs_attitude_from_vectors(const coahrs_real acc[3], const coahrs_real *mag,
                                 const coahrs_real acc_ref[3], const coahrs_real mag_ref[3],
                                 coahrs_real q[4]) {
    coahrs_real f_b[3];
    if (!coahrs_vec_normalize(acc, f_b)) {
        return COAHRS_ERR_ARGUMENT;
    }
    if (mag == NULL) {
        /* Shortest arc f_b → acc_ref; opposite vectors need an explicit perpendicular axis. */
        const coahrs_real d = coahrs_vec_dot(f_b, acc_ref);
        if (COAHRS_R(1.0) + d < COAHRS_PARALLEL_TOL) {
            coahrs_real axis[3];
            const coahrs_real ex[3] = {COAHRS_R(1.0), COAHRS_R(0.0), COAHRS_R(0.0)};
            const coahrs_real ey[3] = {COAHRS_R(0.0), COAHRS_R(1.0), COAHRS_R(0.0)};
            coahrs_vec_cross(f_b, ex, axis);
            if (coahrs_vec_norm(axis) < COAHRS_R(1e-6)) {
                coahrs_vec_cross(f_b, ey, axis);
            }
            (void)coahrs_vec_normalize(axis, axis);
            q[0] = COAHRS_R(0.0);
            q[1] = axis[0];
            q[2] = axis[1];
            q[3] = axis[2];
            return COAHRS_OK;
        }
        {
            coahrs_real c[3];
            coahrs_vec_cross(f_b, acc_ref, c);
            q[0] = COAHRS_R(1.0) + d;
            q[1] = c[0];
            q[2] = c[1];
            q[3] = c[2];
            (void)coahrs_quat_normalize(q);
        }
        return COAHRS_OK;
    }
    {
        coahrs_real h_b[3];
        coahrs_real b2[3];
        coahrs_real b3[3];
        coahrs_real r2[3];
        coahrs_real r3[3];
        coahrs_real m[9];
        int i;
        int j;
        if (!coahrs_vec_normalize(mag, h_b)) {
            return COAHRS_ERR_ARGUMENT;
        }
        coahrs_vec_cross(f_b, h_b, b2);
        if (coahrs_vec_norm(b2) < COAHRS_PARALLEL_TOL || !coahrs_vec_normalize(b2, b2)) {
            return COAHRS_ERR_ARGUMENT;
        }
        coahrs_vec_cross(f_b, b2, b3);
        coahrs_vec_cross(acc_ref, mag_ref, r2);
        if (!coahrs_vec_normalize(r2, r2)) {
            return COAHRS_ERR_ARGUMENT;
        }
        coahrs_vec_cross(acc_ref, r2, r3);
        /* R = [r1 r2 r3][b1 b2 b3]ᵀ maps the body triad onto the earth triad. */
        for (i = 0; i < 3; ++i) {
            for (j = 0; j < 3; ++j) {
                m[3 * i + j] = acc_ref[i] * f_b[j] + r2[i] * b2[j] + r3[i] * b3[j];
            }
        }
        coahrs_quat_from_matrix(m, q);
    }
    return COAHRS_OK;
}
