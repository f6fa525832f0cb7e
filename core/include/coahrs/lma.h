/**
 * @file lma.h
 * @brief The Levenberg-Marquardt step of Section II-C: accelerometer and magnetometer to the
 *        measured attitude q_m ("the system's output").
 */
#ifndef COAHRS_LMA_H
#define COAHRS_LMA_H

#include "coahrs/common.h"
#include "coahrs/quaternion.h"

#ifdef __cplusplus
extern "C" {
#endif

/** Settings of one LMA step. */
typedef struct {
    coahrs_real lambda;     /**< damping λ of step 5 (dimensionless, > 0; paper: 1e-2 … 1e-1). */
    coahrs_real alpha;      /**< step fraction α of step 6 (dimensionless, (0, 1]; paper: 0 … 1). */
    coahrs_real mag_weight; /**< weight of the magnetometer residual relative to the accelerometer's (≥ 0). */
} CoahrsLmaSettings;

/**
 * The per-sample pieces (coahrs_lma_gain, coahrs_lma_error) are inline, like quaternion.h, so that
 * the observer's loop inlines them.
 *
 * The gain α (JᵀJ + λI)⁻¹ of steps 5-6 for unit measured directions f (and h), in the axes they
 * are expressed in. It depends on the measurements only, never on the attitude: computed once per
 * sample, it serves every iteration, and keeps the solve off the path from one attitude to the next.
 */
typedef struct {
    coahrs_real s;      /**< α/c, c = 4 + 4w² + λ (gravity only: α/(4 + λ)). */
    coahrs_real p[3];   /**< the rank-2 part along f and h, [p_ff, p_fh, p_hh] (0 with gravity only). */
    coahrs_real w2;     /**< squared magnetometer weight w² (0 with gravity only). */
    int full;           /**< 1: with magnetometer; 0: gravity only (a scalar gain). */
} CoahrsLmaGain;

/**
 * @brief Steps 4-5 of Section II-C in closed form: the gain of the LMA correction.
 *
 * With J = −2 [w [h]×; [f]×] and unit f, h: JᵀJ + λI = c I − U Uᵀ with U = [2f, 2w h] and
 * c = 4 + 4w² + λ, inverted in closed form (Woodbury: a 2×2 inverse). With gravity only (h NULL) the
 * correction 2 f × f_ref is perpendicular to f, where JᵀJ + λI is (4 + λ) I: a scalar gain.
 *
 * @param f        unit specific-force direction (any axes; the closed form takes |f| = 1).
 * @param h        unit field direction in the same axes, not parallel to f, or NULL for gravity only.
 * @param settings λ, α and the magnetometer weight w.
 * @param gain     output.
 */
static inline void coahrs_lma_gain(const coahrs_real f[3], const coahrs_real *h, const CoahrsLmaSettings *settings,
                                   CoahrsLmaGain *gain) {
    const coahrs_real lambda = settings->lambda;
    if (h == NULL || settings->mag_weight == COAHRS_R(0.0)) {
        /* Gravity alone (or a magnetometer without weight): J_f = −2[f]× and J_fᵀ z_f = 2 f × g is perpendicular to f, where
         * J_fᵀJ_f + λI = 4(I − f fᵀ) + λI is (4 + λ) I. The solve is a division, and the rotation
         * about f, which gravity cannot see, is exactly zero (no 1/λ along f). */
        gain->full = 0;
        gain->s = settings->alpha / (COAHRS_R(4.0) + lambda);
        gain->p[0] = COAHRS_R(0.0);
        gain->p[1] = COAHRS_R(0.0);
        gain->p[2] = COAHRS_R(0.0);
        gain->w2 = COAHRS_R(0.0);
        return;
    }
    {
        /* With unit f and h, A = JᵀJ + λI = c I − U Uᵀ, U = [2f, 2w h], c = 4 + 4w² + λ: a rank-2
         * update of a multiple of I, so (Woodbury) A⁻¹ = (I + U M⁻¹ Uᵀ)/c with the 2×2
         * M = c I − UᵀU = [[4w² + λ, −4w d], [−4w d, 4 + λ]], d = f·h. Then
         * α A⁻¹ b = s b + f (p₀ f·b + p₁ h·b) + h (p₁ f·b + p₂ h·b). */
        const coahrs_real w2 = settings->mag_weight * settings->mag_weight;
        /* JᵀJ is singular along f when the magnetometer has no weight, so there A's smallest
         * eigenvalue is λ itself. A λ below the round-off of JᵀJ's entries (4 (1 + w²) ε) leaves
         * A numerically singular. Such a λ is raised to 256 times that round-off: never in the
         * double build (it stays below λ's lower bound 1e-9 for any valid mag_weight ≤ 100), to
         * about 3e-5 in the float build. */
        const coahrs_real lambda_min = COAHRS_R(256.0) * COAHRS_EPS * (COAHRS_R(1.0) + w2);
        const coahrs_real l = lambda > lambda_min ? lambda : lambda_min;
        const coahrs_real c = COAHRS_R(4.0) + COAHRS_R(4.0) * w2 + l;
        const coahrs_real d = coahrs_vec_dot(f, h);
        const coahrs_real m00 = COAHRS_R(4.0) * w2 + l;
        const coahrs_real m11 = COAHRS_R(4.0) + l;
        /* det M ≥ λ (4 + λ) > 0: |d| < 1 for directions that are not parallel */
        const coahrs_real det = m00 * m11 - COAHRS_R(16.0) * w2 * d * d;
        const coahrs_real k = COAHRS_R(4.0) * settings->alpha / (c * det);
        gain->full = 1;
        gain->s = settings->alpha / c;
        gain->p[0] = k * m11;
        gain->p[1] = k * COAHRS_R(4.0) * w2 * d;
        gain->p[2] = k * w2 * m00;
        gain->w2 = w2;
    }
}


/**
 * @brief Steps 3 and 6 of Section II-C: the correction q_er = α (JᵀJ + λI)⁻¹ Jᵀ z.
 *
 * All vectors in one set of axes: with f, h in earth axes (f = R(q) f_b) and the earth references,
 * q_er is the earth-frame correction of the paper, applied as [1, q_er] ⊗ q; with f, h in body axes
 * and the references rotated into body axes (R(q)ᵀ acc_ref), it is the same rotation in body axes,
 * applied as q ⊗ [1, q_er] (and then the gain must be the body-axes one).
 *
 * @param gain   from coahrs_lma_gain for these f, h.
 * @param f      unit specific-force direction.
 * @param h      unit field direction, or NULL (then h_ref is not read).
 * @param f_ref  the direction f should have ("up"), in the same axes.
 * @param h_ref  the direction h should have, in the same axes.
 * @param x      output: q_er (the vector part of the unnormalised correction [1, q_er]).
 */
static inline void coahrs_lma_error(const CoahrsLmaGain *gain, const coahrs_real f[3], const coahrs_real *h,
                                    const coahrs_real f_ref[3], const coahrs_real h_ref[3], coahrs_real x[3]) {
    /* Steps 3-5 in closed form: with J_f = −2[f]× and z_f = f_ref − f, J_fᵀ z_f = 2 f × f_ref; the
     * magnetometer rows add the same with h, weighted by w². */
    coahrs_real b[3];
    coahrs_vec_cross(f, f_ref, b);
    if (!gain->full || h == NULL) {
        /* (JᵀJ + λI)⁻¹ on 2 f × f_ref, perpendicular to f: a scalar. */
        const coahrs_real k = COAHRS_R(2.0) * gain->s;
        x[0] = k * b[0];
        x[1] = k * b[1];
        x[2] = k * b[2];
        return;
    }
    {
        coahrs_real bh[3];
        coahrs_real fb;
        coahrs_real hb;
        coahrs_real kf;
        coahrs_real kh;
        int i;
        coahrs_vec_cross(h, h_ref, bh);
        /* Step 6, q_er = α (JᵀJ + λI)⁻¹ Jᵀ z, in the gain's form. f·Jᵀz and h·Jᵀz without the terms
         * that vanish (f·(f × f_ref) = 0): computed, their round-off would be amplified by 1/λ
         * along the direction the residual cannot see. */
        fb = COAHRS_R(2.0) * gain->w2 * coahrs_vec_dot(f, bh);
        hb = COAHRS_R(2.0) * coahrs_vec_dot(h, b);
        for (i = 0; i < 3; ++i) {
            b[i] = COAHRS_R(2.0) * (b[i] + gain->w2 * bh[i]);
        }
        kf = gain->p[0] * fb + gain->p[1] * hb;
        kh = gain->p[1] * fb + gain->p[2] * hb;
        for (i = 0; i < 3; ++i) {
            x[i] = gain->s * b[i] + kf * f[i] + kh * h[i];
        }
    }
}


/**
 * @brief One Levenberg-Marquardt iteration (Section II-C, steps 1-7), linearised at q.
 *
 * Both measured vectors are normalised first, so the residuals are dimensionless. With
 * f^N = R(q) f̂ and h^N = R(q) ĥ (step 2), the residual z = [w (m − h^N); g − f^N] (step 3) and the
 * Jacobian J = −2 [w [h^N]×; [f^N]×] (step 4) are earth-frame quantities, so the correction
 * q_er = α (JᵀJ + λI)⁻¹ Jᵀ z (steps 5-6) is an earth-frame rotation and is applied from the left:
 * q_m = normalise([1, q_er]) ⊗ q (step 7, see docs/algorithm.md for why not q ⊗ [1, q_er]).
 *
 * @param q        current attitude estimate [w,x,y,z], sensor to earth (unit).
 * @param acc      accelerometer sample (specific force, any unit; must be non-zero and finite).
 * @param mag      magnetometer sample (any unit) or NULL to use gravity only.
 * @param acc_ref  unit earth-frame direction the accelerometer reads at rest ("up").
 * @param mag_ref  unit earth-frame magnetic field direction (ignored when mag is NULL).
 * @param settings λ, α and the magnetometer weight.
 * @param q_m      output: the measured attitude [w,x,y,z] (unit). May alias q.
 */
void coahrs_lma_step(const coahrs_real q[4], const coahrs_real acc[3], const coahrs_real *mag,
                     const coahrs_real acc_ref[3], const coahrs_real mag_ref[3],
                     const CoahrsLmaSettings *settings, coahrs_real q_m[4]);

/**
 * @brief Closed-form attitude from one accelerometer (and magnetometer) sample (TRIAD, gravity exact).
 *
 * With a magnetometer: the attitude that maps the measured specific-force direction exactly onto
 * acc_ref and the measured field onto the vertical plane containing mag_ref. Without (mag NULL):
 * the shortest rotation mapping the measured specific-force direction onto acc_ref.
 *
 * @return COAHRS_OK, or COAHRS_ERR_ARGUMENT when acc is zero/non-finite or mag is parallel to acc.
 */
int coahrs_attitude_from_vectors(const coahrs_real acc[3], const coahrs_real *mag,
                                 const coahrs_real acc_ref[3], const coahrs_real mag_ref[3],
                                 coahrs_real q[4]);

#ifdef __cplusplus
}
#endif

#endif /* COAHRS_LMA_H */
