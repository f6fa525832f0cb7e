/* The Levenberg-Marquardt step of Section II-C and the closed-form initial attitude.
 * The readable twin of this file is python/coahrs/reference.py (lma_step, attitude_from_vectors). */
#include "coahrs/lma.h"

#include "coahrs/quaternion.h"

void coahrs_lma_step(const coahrs_real q[4], const coahrs_real acc[3], const coahrs_real *mag,
                     const coahrs_real acc_ref[3], const coahrs_real mag_ref[3],
                     const CoahrsLmaSettings *settings, coahrs_real q_m[4]) {
    coahrs_real f_b[3];
    coahrs_real h_b[3];
    coahrs_real f_ref[3];
    coahrs_real h_ref[3] = {0};
    coahrs_real x[3];
    coahrs_real q_in[4];
    coahrs_real qc[4];
    CoahrsLmaGain gain;
    const int have_mag = mag != NULL && coahrs_vec_normalize(mag, h_b);
    int i;

    for (i = 0; i < 4; ++i) {
        q_in[i] = q[i];
        q_m[i] = q[i];
    }
    if (!coahrs_vec_normalize(acc, f_b)) {
        return;
    }
    /* Step 2 turns the measurements into earth axes (f^N = R(q) f_b). Rotating the references into
     * body axes instead is the same step: JᵀJ + λI turns like a tensor (R Aᵀ Rᵀ) and Jᵀz like a
     * vector, so the body-axes correction is Rᵀ q_er and the left product of step 7 becomes the
     * right product q ⊗ [1, Rᵀ q_er]. In body axes the gain depends on the measurements only. */
    coahrs_lma_gain(f_b, have_mag ? h_b : NULL, settings, &gain);
    coahrs_quat_conj(q_in, qc);
    coahrs_quat_rotate(qc, acc_ref, f_ref);
    if (have_mag) {
        coahrs_quat_rotate(qc, mag_ref, h_ref);
    }
    coahrs_lma_error(&gain, f_b, have_mag ? h_b : NULL, f_ref, h_ref, x);
    if (!(isfinite(x[0]) && isfinite(x[1]) && isfinite(x[2]))) {
        /* Not expected after the floor on λ; a measurement that cannot be solved corrects nothing. */
        return;
    }
    {
        const coahrs_real e[4] = {COAHRS_R(1.0), x[0], x[1], x[2]};
        coahrs_quat_mul(q_in, e, q_m); /* step 7, q_m = [1, q_er] ⊗ q written in body axes */
    }
    (void)coahrs_quat_normalize(q_m);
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
