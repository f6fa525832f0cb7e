/* The observer's per-sample steps that both variants run (core/src/paper.c, core/src/extended.c),
 * and the small helpers every unit of the core shares. Private to the core (not installed).
 *
 * They are inline, in this header, because both variants' loops must inline them: a call into
 * another translation unit, with its pointer arguments spilled, costs more than most of these
 * bodies (bench/README.md, "What made it fast"). */
#ifndef COAHRS_SRC_STEPS_H
#define COAHRS_SRC_STEPS_H

#include <math.h>

#include "coahrs/observer.h"
#include "coahrs/quaternion.h"

#define COAHRS_PI 3.14159265358979323846

/* Both variants' per-sample helpers are inlined into them (GCC would not inline a function with
 * two callers this large by itself: the call and its pointer arguments cost more than its body),
 * except where the build optimises for size (-Os: a firmware keeps one copy). */
#if (defined(__GNUC__) || defined(__clang__)) && !defined(__OPTIMIZE_SIZE__)
#define COAHRS_FORCE_INLINE static inline __attribute__((always_inline))
#else
#define COAHRS_FORCE_INLINE static inline
#endif

/* The other way round: a step of the extended variant that calls out of the core's inline code
 * (libm's asin and exp, another unit) is kept out of coahrs_update_extended. Inlined there, the
 * registers its calls clobber constrain the allocation of the whole per-sample path: at the same
 * instruction count the extended variant took 5-6 % longer (bench/README.md, "The core by
 * concept"). Where the build optimises for size (-Os) the compiler decides. */
#if (defined(__GNUC__) || defined(__clang__)) && !defined(__OPTIMIZE_SIZE__)
#define COAHRS_NOINLINE __attribute__((noinline))
#else
#define COAHRS_NOINLINE
#endif

static inline int all_finite3(const coahrs_real v[3]) {
    return isfinite(v[0]) && isfinite(v[1]) && isfinite(v[2]);
}

static inline coahrs_real clamp(coahrs_real x, coahrs_real lo, coahrs_real hi) {
    return x < lo ? lo : (x > hi ? hi : x);
}

/* How much longer than its previous interval a sensor's interval may stand for: time-stamp jitter
 * and one missed sample (×2) are within it; the accelerometer filter keeps its state within the
 * same factor (acc_filter.c). */
#define COAHRS_INTERVAL_GROWTH COAHRS_R(2.5)

/* The time since a sensor's previous sample, elapsed + dt, held finite: only a recording with no
 * gap limit (max_dt 0) and huge steps gets there, and an infinite interval would make k·dt of a
 * zero gain (0·Inf) and the rest of that sensor's coefficients NaN. */
static inline coahrs_real sensor_elapsed(coahrs_real elapsed, coahrs_real dt) {
    const coahrs_real t = elapsed + dt;
    return t <= COAHRS_REAL_MAX ? t : COAHRS_REAL_MAX;
}

/* The interval a sensor's sample stands for (its gains k·Δt, filters and timers): the elapsed time
 * t, but after missed rows (elapsed > 0) at most COAHRS_INTERVAL_GROWTH times the sensor's previous
 * interval prev (0: none yet), and never less than this row's dt. A slower sensor's samples stand
 * for their whole interval; the first sample after an outage stands for about one interval, not
 * for the outage: one sample under linear acceleration, weighted as the hundreds that were missed,
 * tilted the estimate by 9 degrees (explore run, issue 12; test_faults.py). */
static inline coahrs_real sensor_interval(coahrs_real elapsed, coahrs_real t, coahrs_real dt, coahrs_real prev) {
    if (elapsed > COAHRS_R(0.0) && prev > COAHRS_R(0.0)) {
        coahrs_real cap = COAHRS_INTERVAL_GROWTH * prev;
        if (cap < dt) {
            cap = dt;
        }
        if (t > cap) {
            t = cap;
        }
    }
    return t;
}

/* One row for one sensor (have: a usable sample on it): its interval, and its state (elapsed,
 * interval: CoahrsState's acc_* or mag_*) for the next row. */
static inline coahrs_real sensor_step(coahrs_real *elapsed, coahrs_real *interval, int have, coahrs_real dt) {
    const coahrs_real t = sensor_elapsed(*elapsed, dt);
    const coahrs_real w = sensor_interval(*elapsed, t, dt, *interval);
    if (have) {
        *elapsed = COAHRS_R(0.0);
        *interval = w;
    } else {
        *elapsed = t;
    }
    return w;
}

/* Eq. 13 with the inequality signs restored: element-wise clip to [−1, 1]. */
static inline coahrs_real saturation(coahrs_real x) {
    return clamp(x, COAHRS_R(-1.0), COAHRS_R(1.0));
}

/* Apply a mounting rotation unless it is the identity (bitwise the same result as skipping it). */
static inline void mount(const coahrs_real m[9], int identity, const coahrs_real v[3], coahrs_real r[3]) {
    if (identity) {
        r[0] = v[0];
        r[1] = v[1];
        r[2] = v[2];
    } else {
        coahrs_mat3_mul_vec(m, v, r);
    }
}

/* Eq. 1 integrated over one sample with the rate held constant: dq = exp(½ ω dt), to be applied
 * as q ⊗ dq. Returns 0 (dq unusable) for a non-finite rate, or a finite but astronomically large
 * ω·dt that overflows the rotation angle. */
COAHRS_FORCE_INLINE int rotation_increment(const coahrs_real omega[3], coahrs_real dt, coahrs_real dq[4]) {
    coahrs_real rv[3];
    rv[0] = omega[0] * dt;
    rv[1] = omega[1] * dt;
    rv[2] = omega[2] * dt;
    /* One test for both: a NaN or infinite rate, or an angle that overflows, makes |ω dt|² non-finite;
     * for any finite angle exp(½ ω dt) is finite (sin and cos of a finite argument are). */
    if (!isfinite(coahrs_vec_dot(rv, rv))) {
        return 0;
    }
    coahrs_quat_from_rotvec(rv, dq);
    return 1;
}

/* The LMA iterations' corrections composed into one error quaternion: q_e ← q_e ⊗ [1, x] (body
 * axes, the corrections are right factors of q) or [1, x] ⊗ q_e (earth axes, left factors),
 * normalised; the first iteration's is [1, x] itself. */
static inline void compose_correction(coahrs_real q_e[4], const coahrs_real x[3], int first, int left) {
    const coahrs_real c[4] = {COAHRS_R(1.0), x[0], x[1], x[2]};
    int i;
    if (first) {
        for (i = 0; i < 4; ++i) {
            q_e[i] = c[i];
        }
    } else if (left) {
        coahrs_quat_mul(c, q_e, q_e);
    } else {
        coahrs_quat_mul(q_e, c, q_e);
    }
    (void)coahrs_quat_normalize(q_e);
}

/* R(q)ᵀ ẑ, the earth's vertical axis in body axes: R(q)'s third row. acc_ref is ±ẑ in both frames,
 * so this is the gravity reference in body axes at a third of a rotation's cost. */
static inline void earth_z_in_body(const coahrs_real q[4], coahrs_real r[3]) {
    r[0] = COAHRS_R(2.0) * (q[1] * q[3] - q[0] * q[2]);
    r[1] = COAHRS_R(2.0) * (q[2] * q[3] + q[0] * q[1]);
    r[2] = q[0] * q[0] - q[1] * q[1] - q[2] * q[2] + q[3] * q[3];
}

/* k·dt of the switching and linear corrections of axis i for a correction interval dt, capped at 1
 * (the whole error in one sample): the cap matters for the first sample after a long outage of a
 * sensor, or, with the extended variant's large inclination gain, at a low rate. Remembered for the
 * last dt of each axis. */
static inline void correction_gains(CoahrsCoeffs *c, const CoahrsParams *p, int i, coahrs_real dt, coahrs_real *k_sat,
                             coahrs_real *k_lin) {
    if (dt != c->gain_dt[i]) {
        c->gain_dt[i] = dt;
        c->k_sat_dt[i] = clamp(p->k_sat[i] * dt, COAHRS_R(0.0), COAHRS_R(1.0));
        c->k_lin_dt[i] = clamp(p->k_lin[i] * dt, COAHRS_R(0.0), COAHRS_R(1.0));
        /* The extended variant's boundary layer is at least one sample's switching step. */
        c->inv_rho_dt[i] = COAHRS_R(1.0) / (c->k_sat_dt[i] > p->boundary_layer ? c->k_sat_dt[i] : p->boundary_layer);
    }
    *k_sat = c->k_sat_dt[i];
    *k_lin = c->k_lin_dt[i];
}

/* The unit field direction h_b and the field's norm; 0 (and norm 0) when there is none, or when it
 * is parallel to the specific force f_b (given when known): then it says nothing about heading. */
COAHRS_FORCE_INLINE int mag_direction(const coahrs_real mag[3], const coahrs_real *f_b, coahrs_real h_b[3], coahrs_real *norm) {
    *norm = COAHRS_R(0.0);
    if (!coahrs_vec_normalize_n(mag, h_b, norm)) {
        return 0;
    }
    if (f_b != NULL) {
        coahrs_real x[3];
        coahrs_vec_cross(f_b, h_b, x);
        if (coahrs_vec_dot(x, x) < COAHRS_PARALLEL_TOL * COAHRS_PARALLEL_TOL) {
            *norm = COAHRS_R(0.0);
            return 0;
        }
    }
    return 1;
}

/* Both variants start alike: the mounted sensor vectors, the unit directions of acc and mag, their
 * norms, and which of them are usable (a magnetometer parallel to the accelerometer gives no
 * heading). Returns the NO_ACC / NO_MAG flags; mag and h_b are written only when mag_s is given,
 * a norm only when its sensor is usable (0 otherwise). */
COAHRS_FORCE_INLINE uint32_t read_sensors(const CoahrsObserver *obs, const coahrs_real gyr_s[3], const coahrs_real acc_s[3],
                                          const coahrs_real *mag_s, coahrs_real gyr[3], coahrs_real acc[3],
                                          coahrs_real mag[3], coahrs_real f_b[3], coahrs_real h_b[3], int *have_acc,
                                          int *have_mag, coahrs_real *acc_norm, coahrs_real *mag_norm) {
    const CoahrsParams *p = &obs->params;
    const CoahrsCoeffs *c = &obs->coeffs;
    uint32_t flags = 0;
    if (p->gyr_range > COAHRS_R(0.0) &&
        (COAHRS_FABS(gyr_s[0]) >= p->gyr_range || COAHRS_FABS(gyr_s[1]) >= p->gyr_range ||
         COAHRS_FABS(gyr_s[2]) >= p->gyr_range)) {
        flags |= COAHRS_FLAG_GYR_SATURATED;
    }
    mount(p->mount_gyr, c->mount_identity[0], gyr_s, gyr);
    mount(p->mount_acc, c->mount_identity[1], acc_s, acc);
    *acc_norm = COAHRS_R(0.0);
    *mag_norm = COAHRS_R(0.0);
    *have_acc = coahrs_vec_normalize_n(acc, f_b, acc_norm);
    *have_mag = 0;
    if (mag_s != NULL) {
        mount(p->mount_mag, c->mount_identity[2], mag_s, mag);
        *have_mag = mag_direction(mag, *have_acc ? f_b : NULL, h_b, mag_norm);
    }
    if (!*have_mag) {
        flags |= COAHRS_FLAG_NO_MAG;
    }
    if (!*have_acc) {
        flags |= COAHRS_FLAG_NO_ACC;
    }
    return flags;
}

/* Earth-frame heading error (half-angle sine about the vertical) that turns the horizontal part
 * of the field m_e (earth axes) onto the reference's north; 0 when the field is vertical. */
static inline coahrs_real heading_error(const CoahrsObserver *obs, const coahrs_real m_e[3]) {
    coahrs_real hx;
    coahrs_real hy;
    coahrs_real r;
    /* North is +x in NED, +y in ENU; the vertical axis is z in both (down in NED, up in ENU). */
    if (obs->params.frame == COAHRS_FRAME_ENU) {
        hx = m_e[1];  /* along north */
        hy = -m_e[0]; /* along west: ENU's +z rotation takes north towards west */
    } else {
        hx = m_e[0];  /* along north */
        hy = m_e[1];  /* along east: NED's +z rotation takes north towards east */
    }
    /* Relative test: the magnetometer may be in any unit (tesla in a float build included). */
    if (hx * hx + hy * hy <= COAHRS_EPS * coahrs_vec_dot(m_e, m_e)) {
        return COAHRS_R(0.0);
    }
    /* Rotating the field's horizontal direction onto north needs −ψ about +z, ψ = atan2(hy, hx) its
     * heading: the result is −sin(ψ/2), here by the half-angle formulas (no library call), each
     * where it does not cancel: hy / √(2r(r + hx)) for hx ≥ 0, sign(hy) √((r − hx)/(2r)) else. */
    r = COAHRS_SQRT(hx * hx + hy * hy);
    if (hx >= COAHRS_R(0.0)) {
        return -hy / COAHRS_SQRT(COAHRS_R(2.0) * r * (r + hx));
    }
    return -COAHRS_COPYSIGN(COAHRS_SQRT((r - hx) / (COAHRS_R(2.0) * r)), hy);
}

/* 1 − exp(−dt/τ): the discrete gain of a first-order low-pass filter, exact for any dt. */
static inline coahrs_real lowpass_gain(coahrs_real dt, coahrs_real tau) {
    return COAHRS_R(1.0) - COAHRS_EXP(-dt / tau);
}

/* The same for the time constant `which` (COAHRS_LOWPASS_*), remembered for the last dt it was
 * asked for: at a steady rate the exponential is computed once, not on every sample. */
static inline coahrs_real lowpass_gain_memo(CoahrsCoeffs *c, int which, coahrs_real dt) {
    if (dt != c->lowpass_dt[which]) {
        c->lowpass_dt[which] = dt;
        c->lowpass_gain[which] = lowpass_gain(dt, c->lowpass_tau[which]);
    }
    return c->lowpass_gain[which];
}


/* Eq. 16 and the specific-force "up" vector, for the chosen earth frame (core/src/earth.c). */
void coahrs_reference_vectors_(CoahrsFrame frame, coahrs_real inclination, coahrs_real acc_ref[3],
                               coahrs_real mag_ref[3]);

/* Sets the heading from the field (core/src/earth.c): q ← r ⊗ q, r about the earth vertical. */
void coahrs_set_heading_(const CoahrsObserver *obs, const coahrs_real mag[3], coahrs_real q[4]);

/* One sample of each variant (core/src/paper.c, core/src/extended.c), called by
 * coahrs_observer_update and the batch loop (core/src/observer.c). */
uint32_t coahrs_update_paper(CoahrsObserver *obs, const coahrs_real gyr_s[3], const coahrs_real acc_s[3],
                             const coahrs_real *mag_s, coahrs_real dt);
uint32_t coahrs_update_extended(CoahrsObserver *obs, const coahrs_real gyr_s[3], const coahrs_real acc_s[3],
                                const coahrs_real *mag_s, coahrs_real dt);

#endif /* COAHRS_SRC_STEPS_H */
