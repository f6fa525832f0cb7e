/*
 * The coahrs update loop as firmware runs it: one static observer, initialised once, updated with
 * every IMU sample; the attitude and the per-sample flags are read after each update.
 *
 * Builds unchanged for a Cortex-M4F (float build, no heap, no stdio; see README.md and the
 * Makefile) and for the host, where -DCOAHRS_EXAMPLE_PRINT prints the result. The sensor driver is
 * a stub that simulates a board lying still at a known attitude, with a gyro bias and a little
 * noise, so the example checks itself: main() returns 0 when, after RUN_SECONDS, the attitude is
 * within ATT_TOL_DEG of the truth and the learned gyro bias within BIAS_TOL_DPS of the true one.
 *
 * Units (those of coahrs_observer_update): gyroscope rad/s; accelerometer m/s² (any unit: only the
 * direction is used, and the norm by the rest / disturbance tests of the extended variant, in
 * relative terms); magnetometer any unit (here gauss); dt seconds. Earth frame NED.
 */
#include <stdint.h>

#include "coahrs/observer.h"
#include "coahrs/quaternion.h"

#ifdef COAHRS_EXAMPLE_PRINT
#include <stdio.h>
#endif

#define SAMPLE_RATE_HZ 100u /* IMU output data rate (gyro and accelerometer) */
#define MAG_DIVIDER 2u      /* magnetometer at 50 Hz: a new sample every 2nd IMU sample */
#ifndef RUN_SECONDS
#define RUN_SECONDS 60u /* -DRUN_SECONDS=... to change */
#endif
#define ATT_TOL_DEG COAHRS_R(0.25)
#define BIAS_TOL_DPS COAHRS_R(0.02)

#define DEG COAHRS_R(0.017453292519943295) /* rad per degree */

/* ---------------------------------------------------------------------------------------------
 * Sensor driver stub. A real driver reads the chips (SPI/I²C, DMA) and scales the raw counts to
 * the units above; this one synthesises what a board lying still at TRUE_ROLL/PITCH/YAW reads.
 * ------------------------------------------------------------------------------------------- */

typedef struct {
    coahrs_real gyr[3]; /* rad/s, sensor axes */
    coahrs_real acc[3]; /* m/s², specific force (reads +g upwards at rest) */
    coahrs_real mag[3]; /* gauss */
    int mag_new;        /* 1 when mag holds a new magnetometer sample */
    coahrs_real dt;     /* s since the previous sample (from a hardware timer in real firmware) */
} ImuSample;

#define TRUE_ROLL (COAHRS_R(10.0) * DEG)
#define TRUE_PITCH (COAHRS_R(-20.0) * DEG)
#define TRUE_YAW (COAHRS_R(135.0) * DEG)
#define GRAVITY COAHRS_R(9.81)     /* m/s² */
#define FIELD_NORM COAHRS_R(0.48)  /* gauss */
#define FIELD_DIP (COAHRS_R(60.0) * DEG)

static const coahrs_real k_true_bias[3] = {COAHRS_R(0.3) * DEG, COAHRS_R(-0.2) * DEG, COAHRS_R(0.4) * DEG}; /* rad/s */

typedef struct {
    coahrs_real q[4];       /* true attitude [w,x,y,z], sensor to NED */
    coahrs_real f_body[3];  /* specific force at rest in sensor axes (m/s²) */
    coahrs_real m_body[3];  /* field in sensor axes (gauss) */
    uint32_t rng;           /* xorshift32 state of the simulated noise */
} SensorStub;

static SensorStub g_stub;

/* Uniform pseudo-noise in [-a, a] (deterministic: xorshift32). */
static coahrs_real noise(coahrs_real a) {
    uint32_t x = g_stub.rng;
    x ^= x << 13;
    x ^= x >> 17;
    x ^= x << 5;
    g_stub.rng = x;
    return a * (COAHRS_R(2.0) * (coahrs_real)(x >> 8) / COAHRS_R(16777216.0) - COAHRS_R(1.0));
}

static void sensor_init(void) {
    /* True attitude from ZYX Euler angles: q = q_z(yaw) ⊗ q_y(pitch) ⊗ q_x(roll). */
    const coahrs_real qz[4] = {COAHRS_COS(TRUE_YAW / 2), 0, 0, COAHRS_SIN(TRUE_YAW / 2)};
    const coahrs_real qy[4] = {COAHRS_COS(TRUE_PITCH / 2), 0, COAHRS_SIN(TRUE_PITCH / 2), 0};
    const coahrs_real qx[4] = {COAHRS_COS(TRUE_ROLL / 2), COAHRS_SIN(TRUE_ROLL / 2), 0, 0};
    const coahrs_real f_ned[3] = {0, 0, -GRAVITY}; /* specific force at rest: "up" in NED */
    const coahrs_real m_ned[3] = {FIELD_NORM * COAHRS_COS(FIELD_DIP), 0, FIELD_NORM * COAHRS_SIN(FIELD_DIP)};
    coahrs_real q_inv[4];
    coahrs_quat_mul(qz, qy, g_stub.q);
    coahrs_quat_mul(g_stub.q, qx, g_stub.q);
    coahrs_quat_conj(g_stub.q, q_inv); /* NED to sensor axes */
    coahrs_quat_rotate(q_inv, f_ned, g_stub.f_body);
    coahrs_quat_rotate(q_inv, m_ned, g_stub.m_body);
    g_stub.rng = 0x12345678u;
}

/* Blocks until the next IMU sample in real firmware (data-ready interrupt); here it computes it. */
static void sensor_read(uint32_t k, ImuSample *s) {
    int i;
    for (i = 0; i < 3; ++i) {
        s->gyr[i] = k_true_bias[i] + noise(COAHRS_R(0.1) * DEG);
        s->acc[i] = g_stub.f_body[i] + noise(COAHRS_R(0.02));
        s->mag[i] = g_stub.m_body[i] + noise(COAHRS_R(0.002));
    }
    s->mag_new = (k % MAG_DIVIDER) == 0u;
    s->dt = COAHRS_R(1.0) / (coahrs_real)SAMPLE_RATE_HZ;
}

/* ---------------------------------------------------------------------------------------------
 * The AHRS task.
 * ------------------------------------------------------------------------------------------- */

/* The whole filter: parameters, derived coefficients and state. Static (in .bss), never on the
 * heap; sizeof(CoahrsObserver) is listed in bench/embedded.md. */
static CoahrsObserver g_ahrs;

/* What the rest of the firmware reads (e.g. the control loop or the telemetry task). */
typedef struct {
    coahrs_real quat[4];   /* attitude [w,x,y,z], sensor to NED (unit quaternion) */
    coahrs_real bias[3];   /* estimated gyro bias (rad/s) */
    coahrs_real error_rad; /* angle between the prediction and the measured attitude (rad) */
    uint32_t flags;        /* COAHRS_FLAG_* of the last sample */
    uint32_t rest_samples; /* samples flagged COAHRS_FLAG_REST so far */
} AhrsOutput;

static AhrsOutput g_out;

static int ahrs_setup(void) {
    /* The extended variant (gyro bias, disturbance rejection) with its defaults; change fields of
     * a copy here (e.g. params.mount_gyr for the board's axes) before init if needed. */
    CoahrsParams params = coahrs_params_extended_default;
    params.frame = COAHRS_FRAME_NED;
    /* Returns COAHRS_ERR_PARAM for parameters out of range; NULL would select the paper defaults. */
    return coahrs_observer_init(&g_ahrs, &params);
}

/* One sample: call this from the IMU data-ready interrupt's task, at SAMPLE_RATE_HZ. */
static void ahrs_step(const ImuSample *s) {
    CoahrsDiagnostics diag;
    /* mag NULL when the magnetometer has no new sample: the heading is then carried by the gyro. */
    const uint32_t flags = coahrs_observer_update(&g_ahrs, s->gyr, s->acc, s->mag_new ? s->mag : NULL, s->dt);
    coahrs_observer_get_quat(&g_ahrs, g_out.quat);
    coahrs_observer_get_bias(&g_ahrs, g_out.bias);
    diag = coahrs_observer_diagnostics(&g_ahrs);
    g_out.error_rad = diag.error_angle;
    g_out.flags = flags;
    if (flags & COAHRS_FLAG_REST) {
        ++g_out.rest_samples;
    }
    /* Other flags a firmware may act on: COAHRS_FLAG_UNINITIALISED (no attitude yet: do not use
     * g_out.quat), COAHRS_FLAG_NO_ACC / COAHRS_FLAG_BAD_GYR / COAHRS_FLAG_BAD_DT (sensor fault),
     * COAHRS_FLAG_ACC_DISTURBED / COAHRS_FLAG_MAG_DISTURBED (corrections suspended). */
}

/* Angle (rad) between the estimate and the true attitude: 2 asin ‖vec(q_true* ⊗ q)‖. */
static coahrs_real attitude_error(const coahrs_real q[4]) {
    coahrs_real q_inv[4];
    coahrs_real d[4];
    coahrs_real s;
    coahrs_quat_conj(g_stub.q, q_inv);
    coahrs_quat_mul(q_inv, q, d);
    s = coahrs_vec_norm(d + 1);
    return COAHRS_R(2.0) * COAHRS_ASIN(s < COAHRS_R(1.0) ? s : COAHRS_R(1.0));
}

int main(void) {
    ImuSample s;
    uint32_t k;
    coahrs_real err_deg;
    coahrs_real bias_err_dps = COAHRS_R(0.0);
    int i;
    int ok;

    sensor_init();
    if (ahrs_setup() != COAHRS_OK) {
        return 2;
    }
    for (k = 0; k < RUN_SECONDS * SAMPLE_RATE_HZ; ++k) { /* firmware: for (;;) */
        sensor_read(k, &s);
        ahrs_step(&s);
    }

    err_deg = attitude_error(g_out.quat) / DEG;
    for (i = 0; i < 3; ++i) {
        const coahrs_real e = COAHRS_FABS(g_out.bias[i] - k_true_bias[i]) / DEG;
        bias_err_dps = e > bias_err_dps ? e : bias_err_dps;
    }
    ok = !(g_out.flags & COAHRS_FLAG_UNINITIALISED) && err_deg <= ATT_TOL_DEG && bias_err_dps <= BIAS_TOL_DPS;
#ifdef COAHRS_EXAMPLE_PRINT
    printf("precision %s\n", sizeof(coahrs_real) == sizeof(float) ? "float" : "double");
    printf("samples %lu\n", (unsigned long)k);
    printf("quat %.7f %.7f %.7f %.7f\n", (double)g_out.quat[0], (double)g_out.quat[1], (double)g_out.quat[2],
           (double)g_out.quat[3]);
    printf("quat_norm %.9f\n", (double)coahrs_quat_norm(g_out.quat));
    printf("true_quat %.7f %.7f %.7f %.7f\n", (double)g_stub.q[0], (double)g_stub.q[1], (double)g_stub.q[2],
           (double)g_stub.q[3]);
    printf("attitude_error_deg %.4f\n", (double)err_deg);
    printf("bias_dps %.4f %.4f %.4f\n", (double)(g_out.bias[0] / DEG), (double)(g_out.bias[1] / DEG),
           (double)(g_out.bias[2] / DEG));
    printf("bias_error_dps %.4f\n", (double)bias_err_dps);
    printf("last_flags 0x%04lx\n", (unsigned long)g_out.flags);
    printf("rest_samples %lu\n", (unsigned long)g_out.rest_samples);
    printf("%s\n", ok ? "OK" : "FAILED");
#endif
    return ok ? 0 : 1;
}
