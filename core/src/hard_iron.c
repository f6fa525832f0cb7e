/* Online hard-iron tracking of the extended variant (hard_iron.h; docs/algorithm.md, "Online
 * hard-iron tracking"). The sphere fit ‖m‖² = 2 m·b + c is solved in its centred form,
 * b = ½ Cov(m)⁻¹ Cov(m, ‖m‖²), with m in units of the first field's norm, so that every sum stays
 * near 1 and the float build keeps its digits. The fit is adopted only when the samples lie on a
 * sphere and its residual, spread over the direction the motion explored least (the smallest
 * Cholesky pivot of Cov(m)), leaves b well determined; that direction must also be explored at
 * all (a cloud of noise about one orientation fits any sphere). */
#include "coahrs/hard_iron.h"

#include <math.h>

#include "coahrs/quaternion.h"
#include "steps.h"

/* The window's solution, in units of CoahrsHardIron.scale. */
typedef struct {
    coahrs_real b[3];      /* offset */
    coahrs_real r2;        /* squared radius */
    coahrs_real res;       /* residual variance of ‖m‖² about the sphere */
    coahrs_real y_mean;    /* mean ‖m‖² (F²) */
    coahrs_real min_pivot; /* smallest Cholesky pivot of Cov(m) (σ_min²) */
} HardIronFit;

void coahrs_hard_iron_reset(CoahrsHardIron *h) {
    int i;
    for (i = 0; i < 3; ++i) {
        h->offset[i] = COAHRS_R(0.0);
    }
    h->scale = COAHRS_R(0.0);
    h->radius = COAHRS_R(0.0);
    for (i = 0; i < 15; ++i) {
        h->sums[i] = COAHRS_R(0.0);
    }
}

/* Start the fit again from the next sample (no adopted sphere since). */
static void hard_iron_restart(CoahrsHardIron *h) {
    int i;
    for (i = 0; i < 15; ++i) {
        h->sums[i] = COAHRS_R(0.0);
    }
    h->radius = COAHRS_R(0.0);
}

/* Forget with f = exp(−dt/τ), add the sample m (scaled) with weight dt. Returns 0 when a sum
 * overflowed (a reading or step so large): the fit has started again. */
static int hard_iron_accumulate(CoahrsHardIron *h, const CoahrsParams *p, const coahrs_real m[3], coahrs_real dt) {
    coahrs_real *S = h->sums;
    const coahrs_real y = coahrs_vec_dot(m, m);
    const coahrs_real f = COAHRS_EXP(-dt / p->mag_hard_iron_tau);
    const coahrs_real w = dt;
    int i;
    for (i = 0; i < 15; ++i) {
        S[i] *= f;
    }
    S[0] += w;
    S[1] += w * m[0];
    S[2] += w * m[1];
    S[3] += w * m[2];
    S[4] += w * m[0] * m[0];
    S[5] += w * m[0] * m[1];
    S[6] += w * m[0] * m[2];
    S[7] += w * m[1] * m[1];
    S[8] += w * m[1] * m[2];
    S[9] += w * m[2] * m[2];
    S[10] += w * y * m[0];
    S[11] += w * y * m[1];
    S[12] += w * y * m[2];
    S[13] += w * y;
    S[14] += w * y * y;
    for (i = 0; i < 15; ++i) {
        if (!isfinite(S[i])) {
            hard_iron_restart(h);
            return 0;
        }
    }
    return 1;
}

/* Cov(m) · 2b = Cov(m, y) by Cholesky, forward then back substitution. Returns 0 when Cov(m) is
 * not positive definite (some direction not explored) or the radius is not real. */
static int hard_iron_solve(const coahrs_real S[15], HardIronFit *fit) {
    coahrs_real mean[3];
    coahrs_real cmy[3];
    coahrs_real *b = fit->b;
    coahrs_real l00, l10, l11, l20, l21, l22; /* Cholesky factor of Cov(m); pivots are their squares */
    coahrs_real p0, p1, p2;
    const coahrs_real inv_w = COAHRS_R(1.0) / S[0];
    int i;
    for (i = 0; i < 3; ++i) {
        mean[i] = S[1 + i] * inv_w;
    }
    fit->y_mean = S[13] * inv_w;
    for (i = 0; i < 3; ++i) {
        cmy[i] = S[10 + i] * inv_w - fit->y_mean * mean[i];
    }
    p0 = S[4] * inv_w - mean[0] * mean[0];
    if (!(p0 > COAHRS_EPS)) {
        return 0;
    }
    l00 = COAHRS_SQRT(p0);
    l10 = (S[5] * inv_w - mean[0] * mean[1]) / l00;
    l20 = (S[6] * inv_w - mean[0] * mean[2]) / l00;
    p1 = S[7] * inv_w - mean[1] * mean[1] - l10 * l10;
    if (!(p1 > COAHRS_EPS)) {
        return 0;
    }
    l11 = COAHRS_SQRT(p1);
    l21 = (S[8] * inv_w - mean[1] * mean[2] - l20 * l10) / l11;
    p2 = S[9] * inv_w - mean[2] * mean[2] - l20 * l20 - l21 * l21;
    if (!(p2 > COAHRS_EPS)) {
        return 0;
    }
    l22 = COAHRS_SQRT(p2);
    b[0] = cmy[0] / l00;
    b[1] = (cmy[1] - l10 * b[0]) / l11;
    b[2] = (cmy[2] - l20 * b[0] - l21 * b[1]) / l22;
    b[2] = b[2] / l22;
    b[1] = (b[1] - l21 * b[2]) / l11;
    b[0] = (b[0] - l10 * b[1] - l20 * b[2]) / l00;
    for (i = 0; i < 3; ++i) {
        b[i] *= COAHRS_R(0.5);
    }
    /* r² = c + ‖b‖², c = mean(y) − 2 mean(m)·b; the residual variance is Var(y) − 2 b·Cov(m, y). */
    fit->r2 = fit->y_mean - COAHRS_R(2.0) * coahrs_vec_dot(mean, b) + coahrs_vec_dot(b, b);
    fit->res = S[14] * inv_w - fit->y_mean * fit->y_mean - COAHRS_R(2.0) * coahrs_vec_dot(b, cmy);
    fit->min_pivot = p0 < p1 ? (p0 < p2 ? p0 : p2) : (p1 < p2 ? p1 : p2);
    return fit->r2 > COAHRS_R(0.0);
}

/* Whether to adopt the fit (m: this sample, scaled). Restarts the fit when the window is not one
 * sphere: the offset changed within it, and forgetting alone would leave a mixture of both
 * spheres for several τ. */
static int hard_iron_accept(CoahrsHardIron *h, const CoahrsParams *p, const HardIronFit *fit, const coahrs_real m[3]) {
    /* Scales from the mean squared field ‖m‖² (not the fitted r², which a cloud of noise about
     * one orientation makes as small as it likes). */
    const coahrs_real max_res = p->mag_hard_iron_max_residual * fit->y_mean;
    const coahrs_real max_err = p->mag_hard_iron_max_error;
    int i;
    if (!(fit->res <= max_res * max_res)) {
        hard_iron_restart(h);
        return 0;
    }
    /* An error δy in ‖m‖² moves b by about δy/(2σ) along a direction of standard deviation σ:
     * with res ≤ (2 max_err)² ‖m‖² min_pivot the likely error is at most max_err·‖m‖. */
    if (fit->min_pivot < p->mag_hard_iron_min_spread * p->mag_hard_iron_min_spread * fit->y_mean ||
        fit->res > COAHRS_R(4.0) * max_err * max_err * fit->y_mean * fit->min_pivot) {
        return 0;
    }
    if (h->radius > COAHRS_R(0.0)) {
        /* Since the last restart an offset has been adopted: this sample must lie on its sphere.
         * At the start of a change the window still passes as one sphere, pulled towards the
         * newest samples, which do not. */
        coahrs_real u[3];
        const coahrs_real r_a = h->radius / h->scale;
        for (i = 0; i < 3; ++i) {
            u[i] = m[i] - h->offset[i] / h->scale;
        }
        if (COAHRS_FABS(coahrs_vec_dot(u, u) - r_a * r_a) > COAHRS_R(3.0) * max_res) {
            return 0;
        }
    }
    return 1;
}

int coahrs_hard_iron_update(CoahrsHardIron *h, const CoahrsParams *p, const coahrs_real mag[3], coahrs_real dt) {
    coahrs_real m[3];
    HardIronFit fit;
    int new_sphere;
    int i;
    if (h->scale <= COAHRS_R(0.0)) {
        h->scale = coahrs_vec_norm(mag);
    }
    for (i = 0; i < 3; ++i) {
        m[i] = mag[i] / h->scale;
    }
    if (!hard_iron_accumulate(h, p, m, dt) || !hard_iron_solve(h->sums, &fit) || !hard_iron_accept(h, p, &fit, m)) {
        return 0;
    }
    /* A new sphere, not a drift of the old one: the caller learns the field again. */
    new_sphere = h->radius <= COAHRS_R(0.0);
    for (i = 0; i < 3; ++i) {
        h->offset[i] = fit.b[i] * h->scale;
    }
    h->radius = COAHRS_SQRT(fit.r2) * h->scale;
    return new_sphere;
}
