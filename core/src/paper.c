/* The paper's observer, one sample (docs/algorithm.md, "Per-sample steps"): the gyro prediction of
 * eq. 1, the LMA measurement of Section II-C in body axes, the error q_e of eq. 12 and the
 * switching and linear corrections of eqs. 9-11 and 13, applied on the right: q ← q ⊗ δ_K1 ⊗ δ_K2
 * (eq. 7 written on the side where q_e lives). */
#include <math.h>

#include "coahrs/lma.h"
#include "coahrs/quaternion.h"
#include "steps.h"

/* Learn θ: the field's angle below the horizontal plane, sin θ = −f̂·ĥ (frame independent). */
static void learn_inclination(CoahrsObserver *obs, const coahrs_real f_b[3], const coahrs_real h_b[3]) {
    CoahrsState *s = &obs->state;
    coahrs_real sn = -coahrs_vec_dot(f_b, h_b);
    coahrs_real unused[3];
    if (sn > COAHRS_R(1.0)) {
        sn = COAHRS_R(1.0);
    } else if (sn < COAHRS_R(-1.0)) {
        sn = COAHRS_R(-1.0);
    }
    coahrs_reference_vectors_(obs->params.frame, COAHRS_ASIN(sn), unused, s->mag_ref);
    s->mag_ref_set = 1;
}

/* Eq. 12's q_e = q̄ ⊗ q_m, shortest rotation, by the LMA (Section II-C) in body axes
 * (coahrs_lma_error): its gain depends on f_b and h_b only (h_b NULL: gravity alone), and each
 * iteration's correction is a right factor of q, so their product is q_e itself, and q_m need not
 * be formed. */
static void body_error(const CoahrsObserver *obs, const coahrs_real q[4], const coahrs_real f_b[3],
                       const coahrs_real *h_b, coahrs_real q_e[4]) {
    const CoahrsParams *p = &obs->params;
    const CoahrsCoeffs *c = &obs->coeffs;
    const CoahrsState *s = &obs->state;
    coahrs_real q_m[4];
    coahrs_real qc[4];
    CoahrsLmaGain gain;
    int it;
    int i;
    coahrs_lma_gain(f_b, h_b, &c->lma, &gain);
    for (it = 0; it < p->lma_iterations; ++it) {
        coahrs_real f_ref[3];
        coahrs_real h_ref[3] = {COAHRS_R(0.0), COAHRS_R(0.0), COAHRS_R(0.0)};
        coahrs_real x[3];
        const coahrs_real *q_it = it == 0 ? q : q_m;
        earth_z_in_body(q_it, f_ref);
        f_ref[0] *= c->acc_ref[2];
        f_ref[1] *= c->acc_ref[2];
        f_ref[2] *= c->acc_ref[2];
        if (h_b != NULL) {
            coahrs_quat_conj(q_it, qc);
            coahrs_quat_rotate(qc, s->mag_ref, h_ref);
        }
        /* Finite: unit vectors, a finite gain (λ has a floor); the final normalisation would
         * still keep a non-finite q out of the state. */
        coahrs_lma_error(&gain, f_b, h_b, f_ref, h_ref, x);
        compose_correction(q_e, x, it == 0, 0);
        if (it + 1 < p->lma_iterations) {
            coahrs_quat_mul(q, q_e, q_m);
        }
    }
    /* Eq. 12: q_e lives in body axes; q and −q are one attitude, take the shorter. */
    if (q_e[0] < COAHRS_R(0.0)) {
        for (i = 0; i < 4; ++i) {
            q_e[i] = -q_e[i];
        }
    }
}

/* Eqs. 9-11: χ1 = [1, k_sat dt sat(q_e/ρ)], χ2 = [1, k_lin dt q_e], into d1, d2. Their forced
 * normalisation is left to the end: a scale factor commutes with the products. Returns the
 * SATURATED flag. */
/* The initialisation phase's gain at its start (1/s): a fifth of the error per sample at 100 Hz.
 * Through the paper's one damped LMA step, which measures only part of a large error, it brought
 * eight starts 60–179° off within 1° by 3 s, at rest and in motion (10/s: within 13°; a floor of
 * 1/t, the running mean of the measured attitudes, within 64°). */
#define COAHRS_INIT_GAIN COAHRS_R(20.0)

static uint32_t corrections(CoahrsObserver *obs, const coahrs_real q_e[4], const coahrs_real f_b[3], int have_mag,
                            coahrs_real dt_acc, coahrs_real dt_mag, coahrs_real k_floor, coahrs_real d1[4],
                            coahrs_real d2[4]) {
    const CoahrsParams *p = &obs->params;
    CoahrsCoeffs *cm = &obs->coeffs; /* its gains k·dt are remembered per dt (correction_gains) */
    uint32_t flags = 0;
    coahrs_real sv[3]; /* sat(q_e/ρ), eq. 13 */
    coahrs_real lv[3]; /* q_e */
    int i;
    for (i = 0; i < 3; ++i) {
        lv[i] = q_e[i + 1];
        sv[i] = saturation(lv[i] * cm->inv_boundary_layer);
        if (COAHRS_FABS(lv[i]) > p->boundary_layer) {
            flags |= COAHRS_FLAG_SATURATED;
        }
    }
    if (have_mag && dt_mag > dt_acc) {
        /* A magnetometer slower than the accelerometer: only its samples see the heading,
         * the part of the corrections about f_b (gravity cannot). That part stands for the
         * whole time since the previous field sample, as the rest stands for dt_acc: it is
         * scaled by dt_mag/dt_acc (capped so that the linear correction steps at most the
         * whole error, like k·dt). */
        const coahrs_real k_max = coahrs_max_abs_(p->k_lin, 3); /* gains are ≥ 0 */
        coahrs_real r = dt_mag / dt_acc;
        if (k_max * dt_acc * r > COAHRS_R(1.0)) {
            r = k_max * dt_acc < COAHRS_R(1.0) ? COAHRS_R(1.0) / (k_max * dt_acc) : COAHRS_R(1.0);
        }
        {
            const coahrs_real hs = (r - COAHRS_R(1.0)) * coahrs_vec_dot(sv, f_b);
            const coahrs_real hl = (r - COAHRS_R(1.0)) * coahrs_vec_dot(lv, f_b);
            for (i = 0; i < 3; ++i) {
                sv[i] += hs * f_b[i];
                lv[i] += hl * f_b[i];
            }
        }
    }
    d1[0] = COAHRS_R(1.0);
    d2[0] = COAHRS_R(1.0);
    for (i = 0; i < 3; ++i) {
        coahrs_real k_sat;
        coahrs_real k_lin;
        correction_gains(cm, p, i, dt_acc, &k_sat, &k_lin);
        if (k_lin < k_floor) { /* the initialisation phase (init_time) */
            k_lin = k_floor;
        }
        d1[i + 1] = k_sat * sv[i];
        d2[i + 1] = k_lin * lv[i];
    }
    return flags;
}

uint32_t coahrs_update_paper(CoahrsObserver *obs, const coahrs_real gyr_s[3], const coahrs_real acc_s[3],
                             const coahrs_real *mag_s, coahrs_real dt) {
    const CoahrsCoeffs *c = &obs->coeffs;
    CoahrsState *s = &obs->state;
    uint32_t flags;
    coahrs_real gyr[3];
    coahrs_real acc[3];
    coahrs_real mag[3];
    coahrs_real f_b[3];
    coahrs_real h_b[3];
    coahrs_real q[4];
    coahrs_real dt_acc;
    coahrs_real dt_mag;
    coahrs_real acc_norm;
    coahrs_real mag_norm;
    int have_acc;
    int have_mag;
    int i;

    flags = read_sensors(obs, gyr_s, acc_s, mag_s, gyr, acc, mag, f_b, h_b, &have_acc, &have_mag, &acc_norm,
                         &mag_norm);
    if (have_acc && have_mag && !s->mag_ref_set) {
        learn_inclination(obs, f_b, h_b);
    }
    if (have_mag && !s->mag_ref_set) {
        have_mag = 0;
        flags |= COAHRS_FLAG_NO_MAG;
    }

    if (!s->initialised) {
        if (!have_acc) {
            flags |= COAHRS_FLAG_UNINITIALISED;
        } else {
            (void)coahrs_attitude_from_vectors(f_b, have_mag ? h_b : NULL, c->acc_ref, s->mag_ref, s->quat);
            s->start_time = isfinite(dt) && dt > COAHRS_R(0.0) ? dt : COAHRS_R(0.01); /* one measured attitude */
            s->initialised = 1;
            s->heading_pending = !have_mag; /* gravity alone: the heading is arbitrary */
            flags |= COAHRS_FLAG_INITIALISED;
        }
        s->last_flags = flags;
        return flags;
    }

    if (!(isfinite(dt) && dt > COAHRS_R(0.0))) {
        /* Without a time step neither the integration nor the per-sample gains k·dt exist. */
        flags |= COAHRS_FLAG_BAD_DT;
        s->last_flags = flags;
        return flags;
    }
    /* A correction stands for the time since the previous accelerometer sample (one with a slower
     * accelerometer, or after missing samples; capped after an outage: sensor_interval), so its
     * gains use that interval. */
    dt_acc = sensor_step(&s->acc_elapsed, &s->acc_interval, have_acc, dt);
    dt_mag = sensor_step(&s->mag_elapsed, &s->mag_interval, have_mag, dt);

    /* Prediction, eq. 1. */
    for (i = 0; i < 4; ++i) {
        q[i] = s->quat[i];
    }
    {
        coahrs_real dq[4];
        if (rotation_increment(gyr, dt, dq)) {
            coahrs_quat_mul(q, dq, q);
        } else {
            flags |= COAHRS_FLAG_BAD_GYR;
        }
    }

    if (have_acc) {
        coahrs_real q_e[4] = {COAHRS_R(1.0), COAHRS_R(0.0), COAHRS_R(0.0), COAHRS_R(0.0)};
        coahrs_real d1[4];
        coahrs_real d2[4];
        body_error(obs, q, f_b, have_mag ? h_b : NULL, q_e);
        for (i = 0; i < 3; ++i) {
            s->last_error[i] = q_e[i + 1];
        }
        coahrs_real k_floor = COAHRS_R(0.0);
        if (obs->params.init_time > COAHRS_R(0.0) && s->start_time < obs->params.init_time) {
            /* The initialisation phase, as Fusion's ramp: the linear gains at least
             * COAHRS_INIT_GAIN, falling linearly to nothing at init_time */
            s->start_time += dt_acc;
            k_floor = dt_acc * COAHRS_INIT_GAIN * (COAHRS_R(1.0) - s->start_time / obs->params.init_time);
        }
        flags |= corrections(obs, q_e, f_b, have_mag, dt_acc, dt_mag, k_floor, d1, d2);
        /* Eq. 7, applied on the right where q_e lives: q ← q ⊗ δ_K1 ⊗ δ_K2. */
        coahrs_quat_mul(d1, d2, d1);
        coahrs_quat_mul(q, d1, q);
    }
    if (s->heading_pending && have_mag && have_acc && coahrs_quat_normalize(q)) {
        /* The first magnetometer sample after a start from gravity alone: the correction would
         * take the arbitrary heading to the field's at the heading gain's pace; set it instead. */
        coahrs_set_heading_(obs, h_b, q);
        s->heading_pending = 0;
        flags |= COAHRS_FLAG_HEADING_SET;
    }
    if (coahrs_quat_normalize(q)) {
        for (i = 0; i < 4; ++i) {
            s->quat[i] = q[i];
        }
    }
    s->last_flags = flags;
    return flags;
}
