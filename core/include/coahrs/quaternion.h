/**
 * @file quaternion.h
 * @brief Inline quaternion and 3-vector helpers: Hamilton product, scalar first [w,x,y,z].
 *
 * A quaternion q rotates sensor coordinates into earth coordinates: v_N = q ⊗ [0, v_B] ⊗ q*.
 * Everything here is header-only and side-effect free so that firmware can inline it.
 */
#ifndef COAHRS_QUATERNION_H
#define COAHRS_QUATERNION_H

#include <math.h>

#include "coahrs/common.h"

#ifdef __cplusplus
extern "C" {
#endif

/* Below this norm the squares summed by the norms below are subnormal (they lose digits or vanish):
 * coahrs_quat_normalize and coahrs_vec_normalize then scale by the largest component first, so
 * that what they return is unit. Above it nothing changes. */
#ifdef COAHRS_USE_FLOAT
#define COAHRS_NORM_TINY COAHRS_R(1e-15)
#else
#define COAHRS_NORM_TINY 1e-140
#endif

static inline coahrs_real coahrs_max_abs_(const coahrs_real *v, int n) {
    coahrs_real m = COAHRS_R(0.0);
    int i;
    for (i = 0; i < n; ++i) {
        const coahrs_real a = COAHRS_FABS(v[i]);
        m = a > m ? a : m;
    }
    return m;
}

/** Hamilton product r = a ⊗ b (paper eq. 3). r may alias a or b. */
static inline void coahrs_quat_mul(const coahrs_real a[4], const coahrs_real b[4], coahrs_real r[4]) {
    const coahrs_real w = a[0] * b[0] - a[1] * b[1] - a[2] * b[2] - a[3] * b[3];
    const coahrs_real x = a[0] * b[1] + a[1] * b[0] + a[2] * b[3] - a[3] * b[2];
    const coahrs_real y = a[0] * b[2] - a[1] * b[3] + a[2] * b[0] + a[3] * b[1];
    const coahrs_real z = a[0] * b[3] + a[1] * b[2] - a[2] * b[1] + a[3] * b[0];
    r[0] = w;
    r[1] = x;
    r[2] = y;
    r[3] = z;
}

/** Conjugate r = q* (the paper's q̄), the inverse of a unit quaternion. r may alias q. */
static inline void coahrs_quat_conj(const coahrs_real q[4], coahrs_real r[4]) {
    r[0] = q[0];
    r[1] = -q[1];
    r[2] = -q[2];
    r[3] = -q[3];
}

/** Euclidean norm of a quaternion. */
static inline coahrs_real coahrs_quat_norm(const coahrs_real q[4]) {
    return COAHRS_SQRT(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3]);
}

/* Within this distance of 1, |q|² is brought to 1 by the series 1/√(1 + δ) ≈ 1 − δ/2 + 3δ²/8, whose
 * error 5δ³/16 is below half an ulp: what a square root and a division would give, without them
 * (a product of unit quaternions, or one small correction, stays this close). */
#ifdef COAHRS_USE_FLOAT
#define COAHRS_NEAR_UNIT COAHRS_R(1e-3)
#else
#define COAHRS_NEAR_UNIT 4e-6
#endif

/** Forced normalisation (ref. [30]) in place. @return 0 when the norm is zero or not finite (q unchanged). */
static inline int coahrs_quat_normalize(coahrs_real q[4]) {
    const coahrs_real d = q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3] - COAHRS_R(1.0);
    coahrs_real n;
    coahrs_real k;
    if (COAHRS_FABS(d) < COAHRS_NEAR_UNIT) {
        k = COAHRS_R(1.0) + d * (COAHRS_R(-0.5) + COAHRS_R(0.375) * d);
        q[0] *= k;
        q[1] *= k;
        q[2] *= k;
        q[3] *= k;
        return 1;
    }
    n = coahrs_quat_norm(q);
    if (!(n > COAHRS_R(0.0)) || !isfinite(n)) {
        return 0;
    }
    if (n < COAHRS_NORM_TINY) {
        const coahrs_real m = coahrs_max_abs_(q, 4); /* > 0: n > 0 */
        q[0] /= m;
        q[1] /= m;
        q[2] /= m;
        q[3] /= m;
        n = coahrs_quat_norm(q); /* in [1, 2] */
    }
    k = COAHRS_R(1.0) / n;
    q[0] *= k;
    q[1] *= k;
    q[2] *= k;
    q[3] *= k;
    return 1;
}

/** Cross product r = a × b. r may alias a or b. */
static inline void coahrs_vec_cross(const coahrs_real a[3], const coahrs_real b[3], coahrs_real r[3]) {
    const coahrs_real x = a[1] * b[2] - a[2] * b[1];
    const coahrs_real y = a[2] * b[0] - a[0] * b[2];
    const coahrs_real z = a[0] * b[1] - a[1] * b[0];
    r[0] = x;
    r[1] = y;
    r[2] = z;
}

/** Dot product a · b. */
static inline coahrs_real coahrs_vec_dot(const coahrs_real a[3], const coahrs_real b[3]) {
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
}

/** Euclidean norm of a 3-vector. */
static inline coahrs_real coahrs_vec_norm(const coahrs_real v[3]) {
    return COAHRS_SQRT(coahrs_vec_dot(v, v));
}

/** r = v / |v| and n = |v|. @return 0 when |v| is zero or not finite (r, n unchanged). r may alias v. */
static inline int coahrs_vec_normalize_n(const coahrs_real v[3], coahrs_real r[3], coahrs_real *norm) {
    coahrs_real n = coahrs_vec_norm(v);
    coahrs_real k;
    if (!(n > COAHRS_R(0.0)) || !isfinite(n)) {
        return 0;
    }
    *norm = n;
    if (n < COAHRS_NORM_TINY) {
        const coahrs_real m = coahrs_max_abs_(v, 3); /* > 0: n > 0 */
        r[0] = v[0] / m;
        r[1] = v[1] / m;
        r[2] = v[2] / m;
        n = coahrs_vec_norm(r); /* in [1, √3] */
        r[0] /= n;
        r[1] /= n;
        r[2] /= n;
        return 1;
    }
    k = COAHRS_R(1.0) / n;
    r[0] = v[0] * k;
    r[1] = v[1] * k;
    r[2] = v[2] * k;
    return 1;
}

/** r = v / |v|. @return 0 when |v| is zero or not finite (r unchanged). r may alias v. */
static inline int coahrs_vec_normalize(const coahrs_real v[3], coahrs_real r[3]) {
    coahrs_real n;
    return coahrs_vec_normalize_n(v, r, &n);
}

/** r = M v for a row-major 3×3 matrix M. r must not alias v. */
static inline void coahrs_mat3_mul_vec(const coahrs_real m[9], const coahrs_real v[3], coahrs_real r[3]) {
    r[0] = m[0] * v[0] + m[1] * v[1] + m[2] * v[2];
    r[1] = m[3] * v[0] + m[4] * v[1] + m[5] * v[2];
    r[2] = m[6] * v[0] + m[7] * v[1] + m[8] * v[2];
}

/**
 * Rotate v by q: r = q ⊗ [0, v] ⊗ q* = R(q) v, in the Rodrigues form t = 2 u × v,
 * r = v + w t + u × t (two cross products instead of two quaternion products). r may alias v.
 */
static inline void coahrs_quat_rotate(const coahrs_real q[4], const coahrs_real v[3], coahrs_real r[3]) {
    const coahrs_real *u = q + 1;
    coahrs_real t[3];
    coahrs_real ut[3];
    coahrs_vec_cross(u, v, t);
    t[0] *= COAHRS_R(2.0);
    t[1] *= COAHRS_R(2.0);
    t[2] *= COAHRS_R(2.0);
    coahrs_vec_cross(u, t, ut);
    r[0] = v[0] + q[0] * t[0] + ut[0];
    r[1] = v[1] + q[0] * t[1] + ut[1];
    r[2] = v[2] + q[0] * t[2] + ut[2];
}

/**
 * Quaternion of the rotation vector rv (axis × angle, rad): exp(½ rv). This is the exact
 * integral of eq. 1 over one sample when the body rate is held constant (rv = ω dt).
 */
static inline void coahrs_quat_from_rotvec(const coahrs_real rv[3], coahrs_real q[4]) {
    const coahrs_real a2 = coahrs_vec_dot(rv, rv);
    coahrs_real c;
    coahrs_real k;
    if (a2 < COAHRS_R(0.04)) {
        /* Below 0.2 rad (an ordinary sample: 57 rad/s at 285 Hz), cos(a/2) and sin(a/2)/a by their
         * series in h² = a²/4: the first omitted terms, h¹⁰/10! and h¹⁰/11!, are below 3e-17, and
         * neither a square root nor a library call is needed. */
        const coahrs_real h2 = COAHRS_R(0.25) * a2;
        c = COAHRS_R(1.0) +
            h2 * (COAHRS_R(-0.5) +
                  h2 * (COAHRS_R(1.0) / COAHRS_R(24.0) +
                        h2 * (COAHRS_R(-1.0) / COAHRS_R(720.0) + h2 * (COAHRS_R(1.0) / COAHRS_R(40320.0)))));
        k = COAHRS_R(0.5) *
            (COAHRS_R(1.0) +
             h2 * (COAHRS_R(-1.0) / COAHRS_R(6.0) +
                   h2 * (COAHRS_R(1.0) / COAHRS_R(120.0) +
                         h2 * (COAHRS_R(-1.0) / COAHRS_R(5040.0) + h2 * (COAHRS_R(1.0) / COAHRS_R(362880.0))))));
    } else {
        const coahrs_real angle = COAHRS_SQRT(a2);
        c = COAHRS_COS(COAHRS_R(0.5) * angle);
        k = COAHRS_SIN(COAHRS_R(0.5) * angle) / angle;
    }
    q[0] = c;
    q[1] = k * rv[0];
    q[2] = k * rv[1];
    q[3] = k * rv[2];
}

/** Row-major rotation matrix R(q) (sensor → earth) of a unit quaternion q. */
static inline void coahrs_quat_to_matrix(const coahrs_real q[4], coahrs_real m[9]) {
    const coahrs_real w = q[0], x = q[1], y = q[2], z = q[3];
    m[0] = COAHRS_R(1.0) - COAHRS_R(2.0) * (y * y + z * z);
    m[1] = COAHRS_R(2.0) * (x * y - w * z);
    m[2] = COAHRS_R(2.0) * (x * z + w * y);
    m[3] = COAHRS_R(2.0) * (x * y + w * z);
    m[4] = COAHRS_R(1.0) - COAHRS_R(2.0) * (x * x + z * z);
    m[5] = COAHRS_R(2.0) * (y * z - w * x);
    m[6] = COAHRS_R(2.0) * (x * z - w * y);
    m[7] = COAHRS_R(2.0) * (y * z + w * x);
    m[8] = COAHRS_R(1.0) - COAHRS_R(2.0) * (x * x + y * y);
}

/** Unit quaternion (w ≥ 0) of a row-major rotation matrix (Shepperd's method: largest pivot). */
static inline void coahrs_quat_from_matrix(const coahrs_real m[9], coahrs_real q[4]) {
    const coahrs_real tr = m[0] + m[4] + m[8];
    if (tr >= m[0] && tr >= m[4] && tr >= m[8]) {
        const coahrs_real r = COAHRS_SQRT(COAHRS_R(1.0) + tr);
        q[0] = COAHRS_R(0.5) * r;
        q[1] = (m[7] - m[5]) / (COAHRS_R(2.0) * r);
        q[2] = (m[2] - m[6]) / (COAHRS_R(2.0) * r);
        q[3] = (m[3] - m[1]) / (COAHRS_R(2.0) * r);
    } else if (m[0] >= m[4] && m[0] >= m[8]) {
        const coahrs_real r = COAHRS_SQRT(COAHRS_R(1.0) + COAHRS_R(2.0) * m[0] - tr);
        q[0] = (m[7] - m[5]) / (COAHRS_R(2.0) * r);
        q[1] = COAHRS_R(0.5) * r;
        q[2] = (m[1] + m[3]) / (COAHRS_R(2.0) * r);
        q[3] = (m[2] + m[6]) / (COAHRS_R(2.0) * r);
    } else if (m[4] >= m[8]) {
        const coahrs_real r = COAHRS_SQRT(COAHRS_R(1.0) + COAHRS_R(2.0) * m[4] - tr);
        q[0] = (m[2] - m[6]) / (COAHRS_R(2.0) * r);
        q[1] = (m[1] + m[3]) / (COAHRS_R(2.0) * r);
        q[2] = COAHRS_R(0.5) * r;
        q[3] = (m[5] + m[7]) / (COAHRS_R(2.0) * r);
    } else {
        const coahrs_real r = COAHRS_SQRT(COAHRS_R(1.0) + COAHRS_R(2.0) * m[8] - tr);
        q[0] = (m[3] - m[1]) / (COAHRS_R(2.0) * r);
        q[1] = (m[2] + m[6]) / (COAHRS_R(2.0) * r);
        q[2] = (m[5] + m[7]) / (COAHRS_R(2.0) * r);
        q[3] = COAHRS_R(0.5) * r;
    }
    if (q[0] < COAHRS_R(0.0)) {
        q[0] = -q[0];
        q[1] = -q[1];
        q[2] = -q[2];
        q[3] = -q[3];
    }
    (void)coahrs_quat_normalize(q);
}

#ifdef __cplusplus
}
#endif

#endif /* COAHRS_QUATERNION_H */
