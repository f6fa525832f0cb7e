/* The extended variant, one sample (docs/algorithm.md, "Extended variant"). The CO structure is
 * kept: gyro prediction, an LMA measurement and the switching + linear corrections of eqs. 9-11
 * and 13. What changes: the rate is bias-corrected; the LMA sees the accelerometer low-passed in an
 * almost inertial frame; the error is taken in the earth frame so that the magnetometer's part (a
 * yaw angle from the horizontal field) corrects heading only; disturbed samples are left out.
 * coahrs_update_extended is the sequence of steps of docs/algorithm.md, each a call; each
 * extension is a unit of its own (rest.c, bias.c, acc_filter.c, mag_monitor.c, hard_iron.c). */
#include <math.h>

#include "coahrs/lma.h"
#include "coahrs/quaternion.h"
#include "steps.h"

/* One sample's sensors and what the steps found out about them. */
typedef struct {
    coahrs_real gyr[3];   /* mounted rate (rad/s) */
    coahrs_real acc[3];   /* mounted specific force */
    coahrs_real mag[3];   /* mounted field, hard-iron offset removed */
    coahrs_real f_b[3];   /* unit specific force, body axes */
    coahrs_real h_b[3];   /* unit field, body axes */
    coahrs_real omega[3]; /* bias-corrected rate (rad/s) */
    coahrs_real acc_norm;
    coahrs_real mag_norm;
    coahrs_real dt_acc;   /* time since the previous accelerometer sample: the inclination's interval */
    coahrs_real dt_mag;   /* the same for the magnetometer: the heading's */
    int have_gyr;
    int have_acc;
    int have_mag;
} ExtSample;

/* How the heading may be corrected on this sample (step 6). */
typedef struct {
    int use;           /* e₃ is corrected */
    int trusted;       /* at full gain: the field agrees with the reference */
    coahrs_real scale; /* fraction of the heading gains */
} ExtHeading;

/* R(q)ᵀ v: earth axes to body axes. */
static void rotate_inverse(const coahrs_real q[4], const coahrs_real v[3], coahrs_real r[3]) {
    coahrs_real qc[4];
    coahrs_quat_conj(q, qc);
    coahrs_quat_rotate(qc, v, r);
}

/* The levelling's window (relevel_step) starts afresh: nothing averaged. */
static void relevel_window_clear(CoahrsState *s) {
    s->relevel_time = COAHRS_R(0.0);
    s->relevel_sum[0] = s->relevel_sum[1] = s->relevel_sum[2] = COAHRS_R(0.0);
}

/* Step 1: mounting, then (mag_hard_iron_tracking) the hard-iron fit updated and its adopted offset
 * subtracted from the field, whose direction and usability are then those of the corrected one. */
static uint32_t read_extended(CoahrsObserver *obs, const coahrs_real gyr_s[3], const coahrs_real acc_s[3],
                              const coahrs_real *mag_s, coahrs_real dt, ExtSample *x) {
    CoahrsState *s = &obs->state;
    uint32_t flags = read_sensors(obs, gyr_s, acc_s, mag_s, x->gyr, x->acc, x->mag, x->f_b, x->h_b, &x->have_acc,
                                  &x->have_mag, &x->acc_norm, &x->mag_norm);
    int i;
    for (i = 0; i < 3; ++i) {
        x->omega[i] = COAHRS_R(0.0);
    }
    if (obs->params.mag_hard_iron_tracking && mag_s != NULL && all_finite3(x->mag)) {
        if (isfinite(dt) && dt > COAHRS_R(0.0) && coahrs_vec_norm(x->mag) > COAHRS_R(0.0) &&
            coahrs_hard_iron_update(&s->hard_iron, &obs->params, x->mag, dt)) {
            coahrs_mag_monitor_forget(&s->mag_monitor); /* a new sphere: learn the corrected field */
        }
        for (i = 0; i < 3; ++i) {
            x->mag[i] -= s->hard_iron.offset[i];
        }
        x->have_mag = mag_direction(x->mag, x->have_acc ? x->f_b : NULL, x->h_b, &x->mag_norm);
        flags = x->have_mag ? (flags & ~(uint32_t)COAHRS_FLAG_NO_MAG) : (flags | COAHRS_FLAG_NO_MAG);
    }
    x->have_gyr = all_finite3(x->gyr);
    return flags;
}

/* The accelerometer filter started steady at attitude q and specific force acc (an initialisation,
 * a levelling), and with it the bias filter's low-passes that model it (coahrs_bias_filter_restart). */
static void start_acc_filter(CoahrsObserver *obs, const coahrs_real q[4], const coahrs_real acc[3], coahrs_real dt) {
    coahrs_acc_filter_start(&obs->state.acc_filter, obs->params.acc_filter_tau, q, acc, dt);
    coahrs_bias_filter_restart(&obs->state.bias);
}

/* The same after a levelling's window: steady at the specific force g_ref·up_n (up_n a unit vector,
 * earth axes) seen from q, not at one sample's, and with no warm-up, as after a gap. */
static void restart_acc_filter(CoahrsObserver *obs, const coahrs_real q[4], const coahrs_real up_n[3], coahrs_real dt) {
    CoahrsState *s = &obs->state;
    coahrs_real g_n[3], g_b[3];
    int i;
    for (i = 0; i < 3; ++i) {
        g_n[i] = up_n[i] * s->rest.acc_norm_ref;
    }
    rotate_inverse(q, g_n, g_b);
    start_acc_filter(obs, q, g_b, dt);
    s->acc_filter.warm_time = COAHRS_R(1e30);
}

/* 1 over the warm-up of an explicit start: the first acc_filter_tau of fields used, its
 * accelerometer filter without one (acc_warm_time = 1e30). */
static int explicit_start_warming(const CoahrsObserver *obs) {
    return obs->state.start_time < obs->params.acc_filter_tau && obs->state.acc_filter.warm_time >= COAHRS_R(1e30);
}

/* Step 2, initialisation (first usable accelerometer sample, or after a gap): the TRIAD attitude
 * with the learned (or fixed) field, and every filter started at this sample. */
static void init_extended(CoahrsObserver *obs, const ExtSample *x, coahrs_real dt) {
    const CoahrsCoeffs *c = &obs->coeffs;
    CoahrsState *s = &obs->state;
    const int relearn = s->mag_monitor.norm_ref <= COAHRS_R(0.0);
    /* ‖g‖ is learned at the first initialisation and kept: known here, this is one after a gap. */
    const int again = s->rest.acc_norm_ref > COAHRS_R(0.0);
    if (x->have_mag) {
        coahrs_real up[3];
        coahrs_real mag_dir[3];
        coahrs_mag_monitor_start(&s->mag_monitor, obs->params.mag_inclination_from_data, x->f_b, x->h_b, x->mag_norm);
        coahrs_reference_vectors_(obs->params.frame, s->mag_monitor.dip_ref, up, mag_dir);
        (void)coahrs_attitude_from_vectors(x->f_b, x->h_b, c->acc_ref, mag_dir, s->quat);
    } else {
        (void)coahrs_attitude_from_vectors(x->f_b, NULL, c->acc_ref, c->mag_ref_fixed, s->quat);
    }
    s->heading_pending = !x->have_mag; /* gravity alone: the heading is arbitrary */
    s->outage_tilt = COAHRS_R(0.0);
    relevel_window_clear(s);
    start_acc_filter(obs, s->quat, x->acc, dt);
    if (again) {
        /* No warm-up after a gap: the bias and the field are learned, and in motion the running
         * mean of a few samples' specific force tilted the estimate more than the one-sample start
         * (explore run: 4.4° over the start's error against 0.7°; test_faults' gap property). */
        s->acc_filter.warm_time = COAHRS_R(1e30);
    }
    /* A field learned here (not one kept over a gap) warms up with the accelerometer filter: its
     * dip from the means, not from this one sample (coahrs_mag_monitor_warm). */
    s->mag_monitor.warm_field[0] = s->mag_monitor.warm_field[1] = s->mag_monitor.warm_field[2] = COAHRS_R(0.0);
    if (x->have_mag && relearn && obs->params.acc_filter_tau > COAHRS_R(0.0)) {
        coahrs_quat_rotate(s->quat, x->h_b, s->mag_monitor.warm_field);
    }
    coahrs_rest_start(&s->rest, x->acc_norm);
    s->start_time = s->acc_filter.warm_time; /* this sample's step, or none after a gap */
    s->initialised = 1;
}

/* Step 3: prediction (eq. 1) with the bias-corrected rate, for the estimate and the filter's
 * gyro-integrated frame. Returns 0 when there is no usable rotation. */
static int predict_extended(CoahrsState *s, ExtSample *x, coahrs_real dt, coahrs_real q[4]) {
    coahrs_real dq[4];
    int i;
    if (!x->have_gyr) {
        return 0;
    }
    for (i = 0; i < 3; ++i) {
        x->omega[i] = x->gyr[i] - s->bias.gyr[i];
    }
    if (!rotation_increment(x->omega, dt, dq)) {
        return 0;
    }
    coahrs_quat_mul(q, dq, q);
    coahrs_acc_filter_predict(&s->acc_filter, dq);
    return 1;
}

/* After a gyroscope outage (no usable rate: the attitude is held) or saturation (clipped rates
 * integrated), the attitude is off by what the gyroscope missed, and the extended variant's gains,
 * set for accuracy, take tens of seconds to bring it back while the bias filter learns the slow
 * correction as a bias (simulated elbow, a 0.5-s outage: 25° off, still 1.5° off 40 s later). Where
 * the tilt missed (the horizontal earth-frame part of the last usable rate, times the outage; or
 * integrated from clipped rates) exceeds RELEVEL_MIN_ANGLE, the mean specific force of the next
 * RELEVEL_WINDOW seconds, turned into the earth frame with the estimate, says how far it tilted:
 * over RELEVEL_TILT the estimate is turned towards up by that tilt, but by no more than
 * RELEVEL_CAP times the tilt missed (beyond, the mean's tilt is the linear accelerations'), and the
 * accelerometer filter, whose gyro frame was held too, starts again there, steady at gravity.
 * Chosen on tests/test_faults.py's random short outages (1-20 samples of human, robot and random
 * motion, 150 cases, the same as without levelling: inclination excess over the clean run 5 s
 * after, 90th percentile 0.99° either way, worst 4.4° against 3.8°, 45 s after 0.99° against
 * 1.11°) and on the elbow's 0.5-s outage (0.3-0.8° from a second after, against 25°): a start from
 * one sample instead (a gap's) made the short outages worse (1.82° at the 90th percentile; one
 * sample in linear acceleration can start 47° off), a window of 0.25 s or a levelling over 5° too
 * (1.55°), an uncapped levelling took 12° of linear acceleration for tilt (worst 8.3°), a cap of
 * one times the tilt missed left the elbow 15° off (the last rate understates an oscillation's). */
#define RELEVEL_MIN_ANGLE COAHRS_R(0.17453292519943295)  /* 10° */
#define RELEVEL_WINDOW COAHRS_R(0.5)                     /* s */
#define RELEVEL_CAP COAHRS_R(2.0)
#define RELEVEL_TILT_COS COAHRS_R(0.984807753012208)     /* cos 10° */

/* The part of the rate ω (body axes) that tilts the body: its horizontal component in the earth frame. */
static coahrs_real tilt_rate(const coahrs_real q[4], const coahrs_real omega[3]) {
    coahrs_real w_n[3];
    coahrs_quat_rotate(q, omega, w_n);
    return COAHRS_SQRT(w_n[0] * w_n[0] + w_n[1] * w_n[1]);
}

/* Returns 1 where it levelled q (COAHRS_FLAG_INITIALISED: the inclination set from the accelerometer). */
static int relevel_step(CoahrsObserver *obs, const ExtSample *x, coahrs_real dt, coahrs_real q[4]) {
    CoahrsState *s = &obs->state;
    const coahrs_real *up = obs->coeffs.acc_ref;
    coahrs_real m[3];
    int i, levelled = 0;
    if (x->have_acc) {
        coahrs_real f_n[3];
        coahrs_quat_rotate(q, x->f_b, f_n);
        for (i = 0; i < 3; ++i) {
            s->relevel_sum[i] += f_n[i] * x->dt_acc;
        }
    }
    s->relevel_time += dt;
    if (s->relevel_time < RELEVEL_WINDOW || !x->have_acc) {
        return 0; /* the window ends on a sample with an accelerometer (the filter starts from it) */
    }
    if (!coahrs_vec_normalize(s->relevel_sum, m)) {
        /* no mean: nothing to level from */
    } else if (coahrs_vec_dot(m, up) >= RELEVEL_TILT_COS) {
        /* Within 10° of up: q is not levelled, but the accelerometer filter, whose gyro frame missed
         * the outage's rotation as well, starts again at the window's mean specific force: its
         * memory of the samples before the outage, in a frame turned by what the outage missed,
         * tilted its output for seconds, and the bias filter took the corrections that followed
         * for a bias (the simulator's human recording, 0.5 s without gyro: 9.6° of inclination error
         * decaying over 5 s, the bias 0.12 -> 1.0 °/s off). */
        restart_acc_filter(obs, q, m, dt);
    } else {
        /* towards up about m × up (an earth-frame left factor, as the corrections), by the tilt the
         * mean shows but no more than the outage can have caused: beyond it, the mean's tilt is the
         * linear accelerations' */
        coahrs_real axis[3], qc[4], qn[4], angle;
        const coahrs_real c = coahrs_vec_dot(m, up);
        angle = COAHRS_ACOS(c < COAHRS_R(-1.0) ? COAHRS_R(-1.0) : c);
        if (angle > RELEVEL_CAP * s->outage_tilt) {
            angle = RELEVEL_CAP * s->outage_tilt;
        }
        coahrs_vec_cross(m, up, axis);
        if (!coahrs_vec_normalize(axis, axis)) { /* upside down: about a horizontal axis (up is ±z) */
            axis[0] = COAHRS_R(1.0);
            axis[1] = COAHRS_R(0.0);
            axis[2] = COAHRS_R(0.0);
        }
        qc[0] = COAHRS_COS(COAHRS_R(0.5) * angle);
        for (i = 0; i < 3; ++i) {
            qc[1 + i] = COAHRS_SIN(COAHRS_R(0.5) * angle) * axis[i];
        }
        coahrs_quat_mul(qc, q, qn);
        if (coahrs_quat_normalize(qn)) {
            for (i = 0; i < 4; ++i) {
                q[i] = qn[i];
            }
            /* steady at gravity seen from the levelled attitude: this one sample's specific force
             * would carry its linear acceleration into the filter's memory */
            restart_acc_filter(obs, q, up, dt);
            levelled = 1;
        }
    }
    s->outage_tilt = COAHRS_R(0.0);
    relevel_window_clear(s);
    return levelled;
}

/* Step 4: rest detection; at rest the gyro bias and ‖g‖ are averaged. Returns 1 at rest. */
COAHRS_NOINLINE static int rest_step(CoahrsObserver *obs, const ExtSample *x, coahrs_real dt, uint32_t flags) {
    const CoahrsParams *p = &obs->params;
    CoahrsCoeffs *cm = &obs->coeffs; /* it remembers the gains per dt (lowpass_gain_memo) */
    CoahrsState *s = &obs->state;
    coahrs_real k_g = COAHRS_R(0.0);
    coahrs_real k_a = COAHRS_R(0.0);
    coahrs_real k;
    coahrs_real margin = COAHRS_R(0.0);
    if (x->have_gyr) {
        k_g = lowpass_gain_memo(cm, COAHRS_LOWPASS_REST_FILTER, dt);
        /* dt_acc is dt whenever the accelerometer kept pace: one gain then serves both. */
        k_a = x->dt_acc == dt ? k_g : lowpass_gain(x->dt_acc, p->rest_filter_tau);
    }
    if (p->bias_sigma_motion > COAHRS_R(0.0) && p->bias_in_motion && s->bias.rested == COAHRS_R(0.0)) {
        /* Until the first rest, how far the bias may be off: two of the filter's standard
         * deviations, at most bias_max (without the filter in motion its variance only grows: no
         * margin then). After it the bias is known: a margin there only let slow motion pass for
         * rest (a robot simulation's motion flagged 0.0545 → 0.0655). The limit: before the first
         * rest, a steady turn about the vertical below rest_gyr_th + margin with a quiet
         * accelerometer counts as rest (docs/algorithm.md) */
        margin = COAHRS_R(2.0) * COAHRS_SQRT(coahrs_bias_variance_max(&s->bias));
        margin = margin < p->bias_max ? margin : p->bias_max;
    }
    if (!coahrs_rest_update(&s->rest, p, x->have_gyr ? x->gyr : NULL, x->have_acc ? x->acc : NULL, k_g, k_a, dt,
                            s->bias.gyr, margin)) {
        if (s->bias.rest_age == COAHRS_R(0.0)) {
            /* the rest ended: its last samples were the movement's slow start (bias.h) */
            coahrs_bias_rest_end(&s->bias);
        }
        if (s->bias.rest_age < COAHRS_R(1e30) && dt > COAHRS_R(0.0) && dt <= COAHRS_REAL_MAX) {
            s->bias.rest_age += dt;
        }
        return 0;
    }
    k = lowpass_gain_memo(cm, COAHRS_LOWPASS_BIAS_REST, dt);
    if (x->have_acc) {
        /* At rest the specific force is g: a better estimate of its norm than the first sample's. */
        coahrs_rest_learn_gravity(&s->rest, x->acc_norm, x->dt_acc == dt ? k : lowpass_gain(x->dt_acc, p->bias_rest_tau));
    }
    if (p->bias_at_rest && !(flags & COAHRS_FLAG_GYR_SATURATED)) {
        /* The bias: the running mean of the low-passed rate from the rest's start, until
         * bias_rest_tau's average weighs more (a rest of 3 s after motion left a third of a 4 °/s
         * bias with the average alone). Not the plain mean of the quiet stretch: its first samples
         * are often a movement's slow end (the simulator's robot, pauses of 0.5-2 s after moves
         * with smooth ends: the bias 0.275 °/s off in the median against 0.147; 3 s into a rest
         * 0.049 °/s against 0.057, the noise's floor 0.052; bench/bias_motion.py) */
        /* at most 1: the timer completes rest_min_time to half a step (rest.h), so on the rest's
         * first sample rest.time − rest_min_time + dt may be as little as dt / 2 */
        const coahrs_real k_run = dt / (s->rest.time - p->rest_min_time + dt);
        const coahrs_real k_mean = k_run > COAHRS_R(1.0) ? COAHRS_R(1.0) : k_run;
        const int first = s->bias.rest_age != COAHRS_R(0.0); /* the rest's first sample */
        coahrs_bias_learn_at_rest(&s->bias, p, s->rest.gyr_lp, k_mean > k ? k_mean : k, dt);
        coahrs_bias_rest_mark(&s->bias, first, COAHRS_R(0.5) * p->rest_filter_tau, dt);
    }
    return 1;
}

/* Step 5: the inclination error e₁, e₂ (earth axes) by the LMA on gravity alone, from the
 * filtered accelerometer; 0 when there is none (no sample, rejected, or no direction). */
static int inclination_error(CoahrsObserver *obs, const ExtSample *x, const coahrs_real q[4], coahrs_real e[3],
                             uint32_t *flags) {
    const CoahrsParams *p = &obs->params;
    const CoahrsCoeffs *c = &obs->coeffs;
    CoahrsState *s = &obs->state;
    coahrs_real f_n0[3] = {COAHRS_R(0.0), COAHRS_R(0.0), COAHRS_R(0.0)}; /* unit specific force, earth axes */
    coahrs_real q_e[4] = {COAHRS_R(1.0), COAHRS_R(0.0), COAHRS_R(0.0), COAHRS_R(0.0)};
    CoahrsLmaGain gain;
    int incl_ok = x->have_acc;
    int it;
    int i;
    if (x->have_acc && p->acc_rejection) {
        const coahrs_real rel = x->acc_norm / s->rest.acc_norm_ref - COAHRS_R(1.0);
        if (COAHRS_FABS(rel) > p->acc_rejection_norm ||
            (x->have_gyr && coahrs_vec_norm(x->omega) > p->acc_rejection_gyr)) {
            incl_ok = 0;
            *flags |= COAHRS_FLAG_ACC_DISTURBED;
        }
    }
    if (x->have_acc && p->acc_filter_tau > COAHRS_R(0.0)) {
        /* Not over the warm-up of an explicit start, where the bias is not learned either (bias_step):
         * the filter that the bias filter models starts from acc_filter_tau, as after a start from
         * data (adapting there, one trajectory in 100 wrong starts in motion left 5° again for 9 s,
         * the two prior filters 0.49 °/s apart instead of the 0.5 that switches; bench/convergence.py) */
        const coahrs_real tau_clean = explicit_start_warming(obs) ? COAHRS_R(0.0) : p->acc_filter_tau_clean;
        if (!coahrs_acc_filter_update(&s->acc_filter, p->acc_filter_tau, tau_clean, p->acc_clean_tol, s->rest.acc_norm_ref,
                                      q, x->acc, x->dt_acc, f_n0)) {
            incl_ok = 0;
        }
    } else if (x->have_acc) {
        coahrs_quat_rotate(q, x->f_b, f_n0);
    }
    if (!incl_ok) {
        return 0;
    }
    /* The LMA in earth axes (coahrs_lma_error): each iteration's correction is a left factor of q,
     * so their product is the earth-frame error q_m ⊗ q̄ itself. */
    coahrs_lma_gain(f_n0, NULL, &c->lma, &gain);
    for (it = 0; it < p->lma_iterations; ++it) {
        coahrs_real f_n[3];
        coahrs_real dx[3];
        if (it == 0) {
            f_n[0] = f_n0[0];
            f_n[1] = f_n0[1];
            f_n[2] = f_n0[2];
        } else {
            coahrs_quat_rotate(q_e, f_n0, f_n);
        }
        coahrs_lma_error(&gain, f_n, NULL, c->acc_ref, NULL, dx);
        compose_correction(q_e, dx, it == 0, 1);
    }
    /* Its vertical part (second order for a pure tilt) is dropped: only the magnetometer speaks
     * about heading. */
    if (q_e[0] < COAHRS_R(0.0)) {
        for (i = 0; i < 4; ++i) {
            q_e[i] = -q_e[i];
        }
    }
    e[0] = q_e[1];
    e[1] = q_e[2];
    return 1;
}

/* Step 6: the heading error e₃ from the field through the predicted attitude, after the
 * disturbance monitor (mag_monitor.c) says whether and how strongly to correct it. */
COAHRS_NOINLINE static ExtHeading heading_step(CoahrsObserver *obs, const ExtSample *x, const coahrs_real q[4],
                                               coahrs_real e[3], uint32_t *flags) {
    ExtHeading h = {0, 0, COAHRS_R(1.0)};
    coahrs_real m_e[3];
    coahrs_real k;
    int warm = 0;
    if (!x->have_mag) {
        return h;
    }
    if (coahrs_acc_filter_warming(&obs->state.acc_filter, obs->params.acc_filter_tau)) {
        coahrs_real h_i[3];
        coahrs_quat_rotate(obs->state.acc_filter.quat_gyr, x->h_b, h_i);
        warm = coahrs_mag_monitor_warm(&obs->state.mag_monitor, obs->params.mag_inclination_from_data,
                                       obs->state.acc_filter.warm_mean, h_i);
    }
    /* Nor is the field tested over the first acc_filter_tau of its use after an explicit start: the
     * inclination is still converging, and the dip through it would look like a disturbance (a
     * start 147° off: flagged for 1.7 s, the heading's warm-up lost), as after a start from data */
    warm = warm || obs->state.start_time < obs->params.acc_filter_tau;
    if (obs->state.mag_monitor.norm_ref <= COAHRS_R(0.0) && x->have_acc) {
        /* The first field after a start without one (an explicit attitude, or gravity alone): its
         * dip from the two measured vectors, as a start from data takes it, not through an attitude
         * that may still be far off (an explicit start 147° off: its field then looked disturbed
         * for the whole minute, and the heading was never corrected) */
        coahrs_mag_monitor_start(&obs->state.mag_monitor, obs->params.mag_inclination_from_data, x->f_b, x->h_b,
                                 x->mag_norm);
    }
    coahrs_quat_rotate(q, x->mag, m_e);
    k = lowpass_gain_memo(&obs->coeffs, COAHRS_LOWPASS_MAG_REF, x->dt_mag);
    h.use = coahrs_mag_monitor_update(&obs->state.mag_monitor, &obs->params, x->mag_norm,
                                      coahrs_mag_dip(obs->coeffs.acc_ref, m_e, x->mag_norm), x->dt_mag, k, flags,
                                      &h.trusted, &h.scale, warm);
    if (h.use && explicit_start_warming(obs) && e[0] * e[0] + e[1] * e[1] > COAHRS_R(0.007596123493895969)) {
        /* An explicit start whose inclination is still more than 10° off (a half-angle component of
         * sin 5°): the heading measured through it is wrong too, and the running mean would keep it
         * (a start 123° off: 5.4° after 3 s); those so far are forgotten, and the first field used
         * once the inclination is right replaces the heading */
        h.use = 0;
        h.trusted = 0;
        obs->state.start_time = COAHRS_R(0.0);
    }
    if (h.use) {
        e[2] = heading_error(obs, m_e);
        if (obs->state.start_time < COAHRS_R(1e30)) {
            obs->state.start_time += x->dt_mag; /* the fields used since the start */
        }
    }
    return h;
}

/* Step 7: eqs. 9-11 and 13 on the earth-frame error, applied from the left:
 * q ← normalise(δ_K2 ⊗ δ_K1 ⊗ q). Returns the SATURATED flag. */
static uint32_t correct_extended(CoahrsObserver *obs, const ExtSample *x, const coahrs_real e[3],
                                 coahrs_real head_scale, coahrs_real q[4]) {
    const CoahrsParams *p = &obs->params;
    CoahrsCoeffs *cm = &obs->coeffs; /* it remembers the gains per dt (correction_gains) */
    uint32_t flags = 0;
    coahrs_real d1[4];
    coahrs_real d2[4];
    coahrs_real k1[3];
    coahrs_real rho[3];
    coahrs_real inv_rho[3];
    coahrs_real e_incl; /* norm of the inclination error */
    coahrs_real k_head_extra = COAHRS_R(0.0); /* per-sample heading gain above k_lin's (warm-up) */
    int i;
    d1[0] = COAHRS_R(1.0);
    d2[0] = COAHRS_R(1.0);
    for (i = 0; i < 3; ++i) {
        /* k·dt is capped at 1 (the whole error in one sample): with the large inclination gain
         * the tuning chose, a low sampling rate would otherwise overshoot. */
        coahrs_real k_lin;
        correction_gains(cm, p, i, i < 2 ? x->dt_acc : x->dt_mag, &k1[i], &k_lin);
        if (i == 2) {
            /* After an initialisation (from data, or an explicit attitude: a start, whose heading
             * may be anything) the heading gain is at least 1/t (t since then, the first sample's
             * step included): the heading is the running mean of the field's headings since the
             * start, not one sample's nor the start's, until the gain the tuning chose takes over
             * (after 1/k_lin, 39 s with the default). And until the first rest it is at least
             * warmup_k_lin_head: an unlearned gyro bias drifts the heading faster than k_lin_head
             * (39 s) brings it back. */
            /* (no field used yet since an explicit start: no warm-up gain either) */
            coahrs_real k_head = obs->state.start_time > COAHRS_R(0.0) ? x->dt_mag / obs->state.start_time
                                                                      : COAHRS_R(0.0);
            if (obs->state.bias.rested == COAHRS_R(0.0) && p->warmup_k_lin_head * x->dt_mag > k_head) {
                k_head = p->warmup_k_lin_head * x->dt_mag;
            }
            if (k_head > k_lin) {
                k_head_extra = (k_head < COAHRS_R(1.0) ? k_head : COAHRS_R(1.0)) - k_lin;
            }
        }
        d2[i + 1] = k_lin * e[i];
        /* The boundary layer is at least one sample's switching step: inside it the correction
         * k1·e/ρ must not exceed e, or the sliding mode chatters at the sampling rate. */
        rho[i] = k1[i] > p->boundary_layer ? k1[i] : p->boundary_layer;
        inv_rho[i] = cm->inv_rho_dt[i];
    }
    /* Eq. 13 on the inclination error as one horizontal vector (its norm clipped, not each
     * axis): a heading change turns that vector about the vertical, and the correction turns
     * with it, so the magnetometer, which moves only the heading, cannot move the tilt. */
    e_incl = COAHRS_SQRT(e[0] * e[0] + e[1] * e[1]);
    if (e_incl > p->boundary_layer || COAHRS_FABS(e[2]) > p->boundary_layer) {
        flags |= COAHRS_FLAG_SATURATED;
    }
    {
        const coahrs_real scale = e_incl > rho[0] ? k1[0] / e_incl : k1[0] * inv_rho[0];
        d1[1] = scale * e[0];
        d1[2] = scale * e[1];
    }
    d1[3] = k1[2] * saturation(e[2] * inv_rho[2]);
    d1[3] *= head_scale;
    d2[3] *= head_scale;
    /* Forced normalisation once, after both products (a scale factor commutes with them). */
    coahrs_quat_mul(d2, d1, d1);
    coahrs_quat_mul(d1, q, q);
    (void)coahrs_quat_normalize(q);
    if (k_head_extra > COAHRS_R(0.0)) {
        /* The heading gain above k_lin's as a rotation of its own about the vertical: inside δ_K2
         * its product with the inclination's part would tilt the estimate (second order, but the
         * warm-up's gain is up to a thousand times k_lin's), and the field must never tilt it. */
        d2[1] = COAHRS_R(0.0);
        d2[2] = COAHRS_R(0.0);
        d2[3] = k_head_extra * e[2] * head_scale;
        coahrs_quat_mul(d2, q, q);
        (void)coahrs_quat_normalize(q);
    }
    return flags;
}

/* Step 8: integral action on the observer's error (bias.h), with a usable gyro sample, on the
 * errors that were measured on this sample. Not on a saturated gyro sample, and not while the
 * heading waits for a known field after a saturation: the error then holds what the clipped rate
 * missed, not a bias. */
static void bias_step(CoahrsObserver *obs, const ExtSample *x, const coahrs_real q[4], const coahrs_real e[3],
                      int incl_ok, int head_trusted, uint32_t flags) {
    CoahrsState *s = &obs->state;
    const int after_saturation = s->heading_pending && s->mag_monitor.norm_ref > COAHRS_R(0.0);
    /* Not over the warm-up of an explicit start (the first acc_filter_tau of fields used; its
     * accelerometer has none, acc_warm_time = 1e30): the errors of its convergence are its own, not
     * a bias (a start 64° off learned −0.35 °/s against a bias of +0.95 and drifted 5° off before
     * the rest's average put it right; a start from data is close from its first sample) */
    if (explicit_start_warming(obs)) {
        return;
    }
    /* Not the inclination part on a sample whose specific force departs from g by more than
     * bias_acc_tol: a linear or lever-arm acceleration tilts the measured vertical, and what the
     * filter lets through of it would be learned as a bias. */
    if (incl_ok && COAHRS_FABS(x->acc_norm / s->rest.acc_norm_ref - COAHRS_R(1.0)) > obs->params.bias_acc_tol) {
        incl_ok = 0;
    }
    /* Nor while the body turns faster than bias_gyr_max: a lever arm's accelerations grow with ω²
     * (0.3 m at 6 rad/s: 1.1 g), and where their sum with gravity happens to have g's norm the
     * test above passes them (swinging pendulums learned a bias from them: 4.45° of inclination
     * error against 2.71° with the test; docs/algorithm.md). */
    if (incl_ok && x->have_gyr && coahrs_vec_norm(x->omega) > obs->params.bias_gyr_max) {
        incl_ok = 0;
    }
    /* Nor from an inclination error over 5° (a half-angle component of sin 2.5°): a bias moves the
     * estimate by b·dt between two corrections, a thousandth of that at 100 Hz and 5 °/s; an error
     * that large is a wrong attitude (a start far off, the first samples after a fault), and
     * learned as a bias it would wind the integral up towards bias_max. */
    if (incl_ok && e[0] * e[0] + e[1] * e[1] > COAHRS_R(0.001902650954127234)) {
        incl_ok = 0;
    }
    /* Nor the heading part from a heading error over 20°, for the same reason (an explicit start
     * 147° off learned 0.8 °/s from it, and lost its heading by 5° before the first rest). Not 5°
     * as the inclination's: until the first rest the heading gain warmup_k_lin_head (0.3 /s)
     * leaves a vertical bias of b at b / 0.3 s, up to 16.7° at bias_max, and a gate below that
     * kept such a bias from ever being learned (2.4 of 2.7 °/s left after a minute) */
    if (head_trusted && e[2] * e[2] > COAHRS_R(0.030153689607045803)) {
        head_trusted = 0;
    }
    if (x->have_gyr && (incl_ok || head_trusted) && !(flags & COAHRS_FLAG_GYR_SATURATED) && !after_saturation) {
        coahrs_real z_b[3];
        if (obs->params.bias_sigma_motion > COAHRS_R(0.0) && obs->params.acc_filter_tau > COAHRS_R(0.0)) {
            /* the inclination part is the Kalman filter's (bias_filter_step; it models the accelerometer
             * filter, so without one it is this integral's); the heading's stays here */
            incl_ok = 0;
            if (!head_trusted) {
                return;
            }
        }
        earth_z_in_body(q, z_b);
        /* Until the first rest the bias is learned from the heading with at least
         * warmup_bias_gain_head: the vertical bias is seen only there (the inclination sees it only
         * as far as the body turns it away from the vertical). */
        const coahrs_real gain_head = s->bias.rested == COAHRS_R(0.0) && obs->params.warmup_bias_gain_head >
                                                                              obs->params.bias_gain_head
                                          ? obs->params.warmup_bias_gain_head
                                          : obs->params.bias_gain_head;
        coahrs_bias_learn_in_motion(&s->bias, &obs->params, z_b, e, s->last_error, incl_ok, x->dt_acc, head_trusted,
                                    x->dt_mag, gain_head);
    }
}

/* Step 8 with the Kalman filter (bias_sigma_motion > 0; bias.h): on every accelerometer sample, its
 * low-passes run and its variance grows; it measures where the inclination's part of bias_step
 * would learn (the same tests but the norm's), outside the accelerometer filter's own warm-up (its
 * output is a running mean then, not the low-pass the filter models). The correction's rate: the rotation from
 * the predicted attitude q_pred to the corrected q, in the earth frame. */
static void bias_filter_step(CoahrsObserver *obs, const ExtSample *x, const coahrs_real q_pred[4], const coahrs_real q[4],
                             const coahrs_real e[3], int incl_ok, int head_trusted, int at_rest, uint32_t flags) {
    CoahrsState *s = &obs->state;
    const CoahrsParams *p = &obs->params;
    coahrs_real qc[4], d[4], rate[2];
    int measure = incl_ok && p->bias_in_motion && !at_rest && x->have_gyr && !(flags & COAHRS_FLAG_GYR_SATURATED) &&
                  !(s->heading_pending && s->mag_monitor.norm_ref > COAHRS_R(0.0)) &&
                  !coahrs_acc_filter_warming(&s->acc_filter, p->acc_filter_tau) && !explicit_start_warming(obs);
    /* (no bias_acc_tol test: the filter models the low-pass that the accelerations go through, and a
     * norm test blocked the lever-arm swings where the bias matters most: pendulum inclination 2.36°
     * with it, 1.60° without; BROAD 1.81° and 1.80°) */
    /* Nor while a levelling is due (relevel_step's window after an outage or a saturation): the
     * accelerometer filter's frame missed the outage's rotation, and the corrections that follow
     * show that, not a bias */
    measure = measure && !(s->outage_tilt > RELEVEL_MIN_ANGLE);
    measure = measure && !(coahrs_vec_norm(x->omega) > p->bias_gyr_max);
    measure = measure && !(e[0] * e[0] + e[1] * e[1] > COAHRS_R(0.001902650954127234));
    if (head_trusted && coahrs_acc_filter_warming(&s->acc_filter, p->acc_filter_tau)) {
        /* the warm-up's running mean is not the low-pass the filter models: its low-passes start
         * with the low-pass (coahrs_bias_filter_restart); without a field they run on (bias.h) */
        coahrs_bias_filter_restart(&s->bias);
    }
    qc[0] = q_pred[0];
    qc[1] = -q_pred[1];
    qc[2] = -q_pred[2];
    qc[3] = -q_pred[3];
    coahrs_quat_mul(q, qc, d);
    if (d[0] < COAHRS_R(0.0)) {
        d[1] = -d[1];
        d[2] = -d[2];
    }
    rate[0] = COAHRS_R(2.0) * d[1] / x->dt_acc;
    rate[1] = COAHRS_R(2.0) * d[2] / x->dt_acc;
    coahrs_bias_filter_step(&s->bias, p, q, s->acc_filter.coef, rate, measure, x->dt_acc);
}

/* The last step: the heading after a gyro saturation or a start from gravity alone, then q into
 * the state. */
COAHRS_NOINLINE static void finish_extended(CoahrsObserver *obs, const ExtSample *x, int head_trusted,
                                            coahrs_real q[4], uint32_t *flags) {
    CoahrsState *s = &obs->state;
    int i;
    if (*flags & COAHRS_FLAG_GYR_SATURATED) {
        /* A clipped rate turned the prediction by less than the body turned: the heading, which
         * only the (slow) magnetometer correction brings back, is not known any more. */
        s->heading_pending = 1;
    } else if (s->heading_pending && head_trusted && coahrs_quat_normalize(q)) {
        /* The first trusted field after a start from gravity alone or a saturation: set the
         * heading from it instead of correcting it at the heading gain's pace. */
        coahrs_set_heading_(obs, x->mag, q);
        s->heading_pending = 0;
        *flags |= COAHRS_FLAG_HEADING_SET;
    }
    if (coahrs_quat_normalize(q)) {
        for (i = 0; i < 4; ++i) {
            s->quat[i] = q[i];
        }
    }
}

uint32_t coahrs_update_extended(CoahrsObserver *obs, const coahrs_real gyr_s[3], const coahrs_real acc_s[3],
                                const coahrs_real *mag_s, coahrs_real dt) {
    const CoahrsParams *p = &obs->params;
    CoahrsState *s = &obs->state;
    ExtSample x;
    ExtHeading head;
    uint32_t flags;
    coahrs_real q[4];
    coahrs_real q_pred[4];
    coahrs_real e[3] = {COAHRS_R(0.0), COAHRS_R(0.0), COAHRS_R(0.0)}; /* earth-frame error */
    int incl_ok;
    int at_rest;
    int i;

    flags = read_extended(obs, gyr_s, acc_s, mag_s, dt, &x); /* 1. mounting, hard iron */
    if (!s->initialised) {                                   /* 2. initialisation */
        if (!x.have_acc) {
            flags |= COAHRS_FLAG_UNINITIALISED;
        } else {
            init_extended(obs, &x, dt);
            flags |= COAHRS_FLAG_INITIALISED;
        }
        s->last_flags = flags;
        return flags;
    }
    if (!(isfinite(dt) && dt > COAHRS_R(0.0))) {
        flags |= COAHRS_FLAG_BAD_DT;
        s->last_flags = flags;
        return flags;
    }
    coahrs_acc_filter_tick(&s->acc_filter, dt); /* the warm-up's clock */
    if (x.have_acc && s->rest.acc_norm_ref <= COAHRS_R(0.0)) {
        /* initialised from an explicit quaternion: the rest detector's filters start afresh and
         * g_ref is this sample's, as at a start from data */
        coahrs_rest_start(&s->rest, x.acc_norm);
    }
    /* Sensors slower than the gyroscope (or missing samples) give NaN rows in between: each
     * correction, filter and timer of a sensor then steps over the time since its previous sample
     * (capped after an outage: sensor_interval). */
    x.dt_acc = sensor_step(&s->acc_elapsed, &s->acc_interval, x.have_acc, dt);
    x.dt_mag = sensor_step(&s->mag_elapsed, &s->mag_interval, x.have_mag, dt);
    for (i = 0; i < 4; ++i) {
        q[i] = s->quat[i];
    }

    x.have_gyr = predict_extended(s, &x, dt, q); /* 3. prediction */
    if (x.have_gyr) {
        s->last_tilt_rate = tilt_rate(q, x.omega);
    }
    if (!x.have_gyr || (flags & COAHRS_FLAG_GYR_SATURATED)) {
        /* the rotation this sample missed (or clipped), and the levelling's window after it */
        s->outage_tilt += s->last_tilt_rate * dt;
        relevel_window_clear(s);
    } else if (s->outage_tilt > RELEVEL_MIN_ANGLE && relevel_step(obs, &x, dt, q)) {
        flags |= COAHRS_FLAG_INITIALISED;
    }
    for (i = 0; i < 4; ++i) {
        q_pred[i] = q[i];
    }
    if (!x.have_gyr) {
        flags |= COAHRS_FLAG_BAD_GYR;
    }
    at_rest = rest_step(obs, &x, dt, flags);     /* 4. rest detection, bias and ‖g‖ at rest */
    if (at_rest) {
        flags |= COAHRS_FLAG_REST;
        s->bias.rested = COAHRS_R(1.0); /* the bias is learned: the warm-up gains end */
    }
    incl_ok = inclination_error(obs, &x, q, e, &flags); /* 5. inclination error */
    head = heading_step(obs, &x, q, e, &flags);         /* 6. heading error */
    if (incl_ok || head.use) {
        flags |= correct_extended(obs, &x, e, head.scale, q); /* 7. correction */
        rotate_inverse(q, e, s->last_error);                   /* the error in body axes */
        if (p->bias_in_motion && !at_rest) {                   /* 8. bias in motion */
            bias_step(obs, &x, q, e, incl_ok, head.trusted, flags);
        }
    }
    if (p->bias_sigma_motion > COAHRS_R(0.0) && x.have_acc && p->acc_filter_tau > COAHRS_R(0.0) && s->acc_filter.dt > COAHRS_R(0.0)) {
        bias_filter_step(obs, &x, q_pred, q, e, incl_ok, head.trusted, at_rest, flags); /* 8. the bias's Kalman filter */
    }
    if (coahrs_bias_converged(&s->bias, p)) {
        flags |= COAHRS_FLAG_BIAS_CONVERGED;
    }
    finish_extended(obs, &x, head.trusted, q, &flags);
    s->last_flags = flags;
    return flags;
}
