/* Gyroscope bias estimate of the extended variant (bias.h; docs/algorithm.md, "Gyro bias at rest",
 * "Gyro bias in motion, and the bias bound"). */
#include "coahrs/bias.h"

#include <math.h>

#include "steps.h"

/* The variance grows by (0.1 °/s)² per bias_forgetting_time (VQF's); a rest measures the bias
 * for a steady state of (0.2 °/s)² (bias.h); the estimate counts as converged within 0.2 °/s. */
#define BIAS_DRIFT COAHRS_R(0.0017453292519943296)
#define BIAS_SIGMA_REST COAHRS_R(0.003490658503988659)
#define BIAS_SIGMA_CONVERGED COAHRS_R(0.003490658503988659)

/* The wide prior's σ (bias.h): a gyro whose zero-rate offset is specified at the bound. */
static coahrs_real wide_sigma(const CoahrsParams *p) {
    return COAHRS_R(0.5) * p->bias_max;
}

void coahrs_bias_reset(CoahrsBias *bias, const CoahrsParams *p) {
    const coahrs_real s0 = p->bias_sigma_init;
    const coahrs_real sw = wide_sigma(p);
    int i;
    for (i = 0; i < 3; ++i) {
        bias->gyr[i] = COAHRS_R(0.0);
        bias->wide_gyr[i] = COAHRS_R(0.0);
    }
    bias->rested = COAHRS_R(0.0);
    for (i = 0; i < 9; ++i) {
        bias->p[i] = i % 4 == 0 ? s0 * s0 : COAHRS_R(0.0);
        bias->wide_p[i] = i % 4 == 0 ? sw * sw : COAHRS_R(0.0);
    }
    bias->wide = s0 < sw ? COAHRS_R(1.0) : COAHRS_R(0.0);
    coahrs_bias_filter_restart(bias);
    bias->rest_age = COAHRS_R(1e30);
    for (i = 0; i < 3; ++i) {
        bias->back_gyr[i] = COAHRS_R(0.0);
        bias->mark_gyr[i] = COAHRS_R(0.0);
    }
    bias->mark_age = COAHRS_R(0.0);
}

void coahrs_bias_filter_restart(CoahrsBias *bias) {
    int i;
    for (i = 0; i < 12; ++i) {
        bias->r_lp[i] = COAHRS_R(0.0);
    }
    for (i = 0; i < 4; ++i) {
        bias->rb_lp[i] = COAHRS_R(0.0);
    }
}

static coahrs_real diagonal_max(const coahrs_real v[9]) {
    return v[0] > v[4] ? (v[0] > v[8] ? v[0] : v[8]) : (v[4] > v[8] ? v[4] : v[8]);
}

coahrs_real coahrs_bias_variance_max(const CoahrsBias *bias) {
    const coahrs_real v = diagonal_max(bias->p);
    if (bias->wide != COAHRS_R(0.0)) {
        const coahrs_real vw = diagonal_max(bias->wide_p);
        return vw > v ? vw : v;
    }
    return v;
}

int coahrs_bias_converged(const CoahrsBias *bias, const CoahrsParams *p) {
    return bias->rest_age <= p->bias_forgetting_time ||
           (p->bias_sigma_motion > COAHRS_R(0.0) &&
            coahrs_bias_variance_max(bias) <= BIAS_SIGMA_CONVERGED * BIAS_SIGMA_CONVERGED);
}

/* The VQF form of a measurement variance for a steady state of sigma² under the variance's
 * growth v per step: w = σ⁴ / v + σ². */
static coahrs_real steady_variance(coahrs_real sigma, coahrs_real v) {
    const coahrs_real s2 = sigma * sigma;
    return s2 * s2 / v + s2;
}

/* One step of the second-order low-pass (transposed direct form II, coef = [b0, b1, b2, a1, a2]). */
static coahrs_real lowpass_step(const coahrs_real c[5], coahrs_real s[2], coahrs_real x) {
    const coahrs_real y = c[0] * x + s[0];
    s[0] = c[1] * x - c[3] * y + s[1];
    s[1] = c[2] * x - c[4] * y;
    return y;
}

/* One measurement of b through H (2×3): z ≈ H b with error variance w on each row; innovations
 * clipped to ±bmax, and so is b. 2×2 per call; a non-finite step changes nothing. */
static void filter_update(coahrs_real b_io[3], coahrs_real P[9], const coahrs_real h[6], const coahrs_real z[2],
                          coahrs_real w, coahrs_real bmax) {
    coahrs_real e[2], ph[6], s00, s01, s11, det, kg[6], pn[9], b[3];
    int i, j, finite = 1;
    e[0] = clamp(z[0] - (h[0] * b_io[0] + h[1] * b_io[1] + h[2] * b_io[2]), -bmax, bmax);
    e[1] = clamp(z[1] - (h[3] * b_io[0] + h[4] * b_io[1] + h[5] * b_io[2]), -bmax, bmax);
    for (i = 0; i < 3; ++i) { /* P Hᵀ, 3×2 */
        for (j = 0; j < 2; ++j) {
            ph[2 * i + j] = P[3 * i] * h[3 * j] + P[3 * i + 1] * h[3 * j + 1] + P[3 * i + 2] * h[3 * j + 2];
        }
    }
    /* S = H P Hᵀ + w I, 2×2 */
    s00 = h[0] * ph[0] + h[1] * ph[2] + h[2] * ph[4] + w;
    s01 = h[0] * ph[1] + h[1] * ph[3] + h[2] * ph[5];
    s11 = h[3] * ph[1] + h[4] * ph[3] + h[5] * ph[5] + w;
    det = s00 * s11 - s01 * s01;
    if (!(det > COAHRS_R(0.0)) || !(det <= COAHRS_REAL_MAX)) {
        return;
    }
    for (i = 0; i < 3; ++i) { /* K = P Hᵀ S⁻¹, 3×2 */
        kg[2 * i] = (ph[2 * i] * s11 - ph[2 * i + 1] * s01) / det;
        kg[2 * i + 1] = (ph[2 * i + 1] * s00 - ph[2 * i] * s01) / det;
    }
    for (i = 0; i < 3; ++i) { /* P − K (H P) = P − K (P Hᵀ)ᵀ */
        for (j = 0; j < 3; ++j) {
            pn[3 * i + j] = P[3 * i + j] - (kg[2 * i] * ph[2 * j] + kg[2 * i + 1] * ph[2 * j + 1]);
        }
    }
    for (i = 0; i < 3; ++i) {
        b[i] = clamp(b_io[i] + kg[2 * i] * e[0] + kg[2 * i + 1] * e[1], -bmax, bmax);
        finite = finite && b[i] - b[i] == COAHRS_R(0.0);
    }
    for (i = 0; i < 9; ++i) {
        finite = finite && pn[i] - pn[i] == COAHRS_R(0.0);
    }
    if (!finite) {
        return;
    }
    for (i = 0; i < 3; ++i) {
        b_io[i] = b[i];
    }
    for (i = 0; i < 9; ++i) {
        P[i] = pn[i];
    }
}

/* The variance grows by v (up to the prior's s²), measured or not. */
static void variance_grow(coahrs_real P[9], coahrs_real v, coahrs_real s) {
    int i;
    for (i = 0; i < 3; ++i) {
        if (P[4 * i] < s * s) {
            P[4 * i] += v;
        }
    }
}

void coahrs_bias_filter_step(CoahrsBias *bias, const CoahrsParams *p, const coahrs_real q[4], const coahrs_real coef[5],
                             const coahrs_real rate[2], int measure, coahrs_real dt) {
    coahrs_real r[6], h[6], rb[2], z[2];
    coahrs_real v;
    int i;
    if (!(dt > COAHRS_R(0.0)) || !(dt <= COAHRS_REAL_MAX)) {
        return;
    }
    /* the first two rows of R(q) (body → earth): the horizontal, which the inclination sees */
    r[0] = COAHRS_R(1.0) - COAHRS_R(2.0) * (q[2] * q[2] + q[3] * q[3]);
    r[1] = COAHRS_R(2.0) * (q[1] * q[2] - q[0] * q[3]);
    r[2] = COAHRS_R(2.0) * (q[1] * q[3] + q[0] * q[2]);
    r[3] = COAHRS_R(2.0) * (q[1] * q[2] + q[0] * q[3]);
    r[4] = COAHRS_R(1.0) - COAHRS_R(2.0) * (q[1] * q[1] + q[3] * q[3]);
    r[5] = COAHRS_R(2.0) * (q[2] * q[3] - q[0] * q[1]);
    rb[0] = r[0] * bias->gyr[0] + r[1] * bias->gyr[1] + r[2] * bias->gyr[2];
    rb[1] = r[3] * bias->gyr[0] + r[4] * bias->gyr[1] + r[5] * bias->gyr[2];
    for (i = 0; i < 6; ++i) {
        h[i] = lowpass_step(coef, bias->r_lp + 2 * i, r[i]);
    }
    /* z = −c + LP(R b̂) = LP(R b): b̂ the bias the observer used, whichever filter is asked */
    z[0] = -rate[0] + lowpass_step(coef, bias->rb_lp, rb[0]);
    z[1] = -rate[1] + lowpass_step(coef, bias->rb_lp + 2, rb[1]);
    v = BIAS_DRIFT * BIAS_DRIFT * dt / p->bias_forgetting_time;
    variance_grow(bias->p, v, p->bias_sigma_init);
    if (bias->wide != COAHRS_R(0.0)) {
        variance_grow(bias->wide_p, v, wide_sigma(p));
    }
    if (!measure || !(p->bias_sigma_motion > COAHRS_R(0.0))) {
        return;
    }
    {
        const coahrs_real w = steady_variance(p->bias_sigma_motion, v);
        filter_update(bias->gyr, bias->p, h, z, w, p->bias_max);
        if (bias->wide != COAHRS_R(0.0)) {
            coahrs_real d2 = COAHRS_R(0.0);
            const coahrs_real s0 = p->bias_sigma_init;
            filter_update(bias->wide_gyr, bias->wide_p, h, z, w, p->bias_max);
            for (i = 0; i < 3; ++i) {
                d2 += (bias->wide_gyr[i] - bias->gyr[i]) * (bias->wide_gyr[i] - bias->gyr[i]);
            }
            if (d2 > s0 * s0) {
                /* the bias is outside what the prior allows: the wide prior's filter was right */
                for (i = 0; i < 3; ++i) {
                    bias->gyr[i] = bias->wide_gyr[i];
                }
                for (i = 0; i < 9; ++i) {
                    bias->p[i] = bias->wide_p[i];
                }
                bias->wide = COAHRS_R(0.0);
            }
        }
    }
}

/* P ← P − P (P + w I)⁻¹ P: the rest's direct measurement of b, for the variance (bias.h). S = P + w I
 * is symmetric and positive definite; its inverse by cofactors. A non-finite result changes nothing. */
static void rest_variance_step(CoahrsBias *bias, coahrs_real w) {
    const coahrs_real *P = bias->p;
    coahrs_real s[9], c[9], det, kp[9], pn[9];
    int i, j, finite = 1;
    for (i = 0; i < 9; ++i) {
        s[i] = i % 4 == 0 ? P[i] + w : P[i];
    }
    c[0] = s[4] * s[8] - s[5] * s[7];
    c[1] = s[2] * s[7] - s[1] * s[8];
    c[2] = s[1] * s[5] - s[2] * s[4];
    c[3] = s[5] * s[6] - s[3] * s[8];
    c[4] = s[0] * s[8] - s[2] * s[6];
    c[5] = s[2] * s[3] - s[0] * s[5];
    c[6] = s[3] * s[7] - s[4] * s[6];
    c[7] = s[1] * s[6] - s[0] * s[7];
    c[8] = s[0] * s[4] - s[1] * s[3];
    det = s[0] * c[0] + s[1] * c[3] + s[2] * c[6];
    if (!(det > COAHRS_R(0.0)) || !(det <= COAHRS_REAL_MAX)) {
        return;
    }
    for (i = 0; i < 3; ++i) { /* P S⁻¹ */
        for (j = 0; j < 3; ++j) {
            kp[3 * i + j] = (P[3 * i] * c[j] + P[3 * i + 1] * c[3 + j] + P[3 * i + 2] * c[6 + j]) / det;
        }
    }
    for (i = 0; i < 3; ++i) {
        for (j = 0; j < 3; ++j) {
            pn[3 * i + j] = P[3 * i + j] - (kp[3 * i] * P[j] + kp[3 * i + 1] * P[3 + j] + kp[3 * i + 2] * P[6 + j]);
            finite = finite && pn[3 * i + j] - pn[3 * i + j] == COAHRS_R(0.0);
        }
    }
    if (finite) {
        for (i = 0; i < 9; ++i) {
            bias->p[i] = pn[i];
        }
    }
}

void coahrs_bias_rest_mark(CoahrsBias *bias, int first, coahrs_real period, coahrs_real dt) {
    int i;
    if (first) {
        for (i = 0; i < 3; ++i) {
            bias->back_gyr[i] = bias->gyr[i];
            bias->mark_gyr[i] = bias->gyr[i];
        }
        bias->mark_age = COAHRS_R(0.0);
    }
    if (dt > COAHRS_R(0.0) && dt <= COAHRS_REAL_MAX) {
        bias->mark_age += dt;
    }
    if (bias->mark_age >= period) {
        for (i = 0; i < 3; ++i) {
            bias->back_gyr[i] = bias->mark_gyr[i];
            bias->mark_gyr[i] = bias->gyr[i];
        }
        bias->mark_age = COAHRS_R(0.0);
    }
}

void coahrs_bias_rest_end(CoahrsBias *bias) {
    int i;
    for (i = 0; i < 3; ++i) {
        bias->gyr[i] = bias->back_gyr[i];
    }
}

void coahrs_bias_learn_at_rest(CoahrsBias *bias, const CoahrsParams *p, const coahrs_real rate_lp[3], coahrs_real k,
                               coahrs_real dt) {
    int i;
    for (i = 0; i < 3; ++i) {
        bias->gyr[i] = clamp(bias->gyr[i] + k * (rate_lp[i] - bias->gyr[i]), -p->bias_max, p->bias_max);
    }
    bias->rest_age = COAHRS_R(0.0);
    bias->wide = COAHRS_R(0.0); /* the bias measured: the prior no longer matters */
    if (p->bias_sigma_motion > COAHRS_R(0.0) && dt > COAHRS_R(0.0) && dt <= COAHRS_REAL_MAX) {
        rest_variance_step(bias, steady_variance(BIAS_SIGMA_REST, BIAS_DRIFT * BIAS_DRIFT * dt / p->bias_forgetting_time));
    }
}
