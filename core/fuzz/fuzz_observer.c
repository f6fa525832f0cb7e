/**
 * @file fuzz_observer.c
 * @brief libFuzzer harness for the observer's parameter check, reset, update and batch entry points.
 *
 * The fuzz input is read as (all multi-byte fields little-endian; past the end every byte is 0):
 *
 *   cfg     1 byte   bit 0: extended variant; bit 1: ENU; bits 2-4: initial quaternion (below);
 *                    bit 5: a parameter change (set_params) at the split point
 *   edits   1 byte   count (low 4 bits) of parameter edits to the variant's defaults, then each:
 *                    selector (low 7 bits: field, modulo the table below; bit 7: raw value, i.e.
 *                    any bit pattern, out of range, NaN, Inf included; else 2 bytes mapped into the
 *                    field's valid range, or for a mounting matrix 4 × int16 of a quaternion) and
 *                    the value bytes; selectors past the table set one byte anywhere in the
 *                    parameters (2 bytes offset, 1 byte value)
 *   quat0   per cfg bits 2-4: 0, 1: none (initialise from data); 2: 4 raw reals; 3: zero;
 *                    4: NaN at a position; 5: ±Inf at a position; 6: 4 × int16 / 2^14 (may be zero);
 *                    7: 4 × int16 scaled by 2^e, e a signed byte (underflows/overflows the norm)
 *   edits2  when cfg bit 5: 1 byte count and edits as above, applied to the first parameters
 *   split   1 byte   where the state is saved (and the parameters change): at split/255 of the samples
 *   plan    8 bytes  seed of the batch plan (chunk lengths, dt array or dt_fixed, NULL outputs)
 *   samples until the input ends (at most FZ_MAX_SAMPLES after repeats), each:
 *            header 1 byte: bit 0/1/2: gyr/acc/mag raw (3 reals) instead of 3 × int16 scaled by
 *                   2^-12 rad/s, 2^-10 and 2^-9; bit 3: mag NULL; bit 4: dt raw (1 real) instead
 *                   of 1 byte × 2^-10 s (0 included); bits 5-7: repeat count 1,1,2,4,16,64,128,256
 *            then gyr, acc, mag (absent when NULL), dt.
 * A "real" is sizeof(coahrs_real) raw bytes: 8 in the double build, 4 in the float build, so every
 * NaN, infinity, huge, denormal and negative value appears. Quantised fields are the same in both
 * builds, so one seed corpus serves both.
 *
 * Properties, checked with abort() (libFuzzer then saves the input as crash-*):
 *  - coahrs_params_check agrees with coahrs_observer_init / set_params; a rejected parameter
 *    set names its field and leaves the observer bitwise unchanged;
 *  - coahrs_observer_reset returns COAHRS_ERR_ARGUMENT for a zero or non-finite quaternion,
 *    leaving the state untouched, and otherwise starts from the normalised quaternion;
 *  - after every sample: the quaternion is finite with |‖q‖ − 1| ≤ 1e-12 (double; 1e-5 float);
 *    until the observer is first initialised it is the reset value [1, 0, 0, 0]; the flags
 *    contain only defined bits (no extended-only bit in the paper variant), agree with
 *    last_flags and the diagnostics, and INITIALISED/UNINITIALISED/BAD_DT/GAP/GYR_SATURATED tell
 *    the truth (a bad dt leaves the attitude unchanged; INITIALISED on an initialised extended
 *    observer only where it levelled itself after a gyroscope outage); the bias is finite and within bias_max
 *    (zero in a run that never used the extended variant); the diagnostics are finite; no member
 *    of the state is NaN (a NaN never goes away);
 *  - coahrs_observer_update_batch / _batch_bias (per chunk: with or without a dt array, mag NULL
 *    or not, some outputs NULL) give bit for bit the per-sample results and end in the same state;
 *  - get_state at the split point, set_state into a fresh observer with the same parameters:
 *    the rest of the run is bit for bit the same;
 *  - the batch functions reject NULL arguments without touching the observer.
 *
 * Build: cmake -S core -B build/fuzz -DCMAKE_C_COMPILER=clang -DCOAHRS_FUZZ=ON (see
 * core/fuzz/README.md). With -DCOAHRS_FUZZ_STANDALONE this file has its own main() that runs each
 * file named on the command line once (any C99 compiler; used to replay the corpus and the
 * regressions under gcc's sanitizers).
 */
#include <math.h>
#include <stddef.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "coahrs/observer.h"

#ifdef COAHRS_USE_FLOAT
#define FZ_NORM_TOL 1e-5
#define FZ_PRECISION "float"
#else
#define FZ_NORM_TOL 1e-12
#define FZ_PRECISION "double"
#endif

/* extended.c's RELEVEL_MIN_ANGLE (10°): the outage's missed tilt beyond which it levels itself */
#define FZ_RELEVEL_MIN_ANGLE 0.17453292519943295
#define FZ_MAX_SAMPLES 1024
/* Upper bound of samples × LMA iterations per observer run (keeps one input below ~10 ms). */
#define FZ_MAX_WORK 8192

#define FZ_DEFINED_FLAGS                                                                            \
    ((uint32_t)(COAHRS_FLAG_INITIALISED | COAHRS_FLAG_NO_ACC | COAHRS_FLAG_NO_MAG | COAHRS_FLAG_BAD_GYR | \
                COAHRS_FLAG_BAD_DT | COAHRS_FLAG_SATURATED | COAHRS_FLAG_UNINITIALISED | COAHRS_FLAG_REST |   \
                COAHRS_FLAG_ACC_DISTURBED | COAHRS_FLAG_MAG_DISTURBED | COAHRS_FLAG_MAG_NEW_FIELD |            \
                COAHRS_FLAG_GYR_SATURATED | COAHRS_FLAG_GAP | COAHRS_FLAG_HEADING_SET |                       \
                COAHRS_FLAG_BIAS_CONVERGED))
#define FZ_EXTENDED_ONLY_FLAGS                                                                      \
    ((uint32_t)(COAHRS_FLAG_REST | COAHRS_FLAG_ACC_DISTURBED | COAHRS_FLAG_MAG_DISTURBED |             \
                COAHRS_FLAG_MAG_NEW_FIELD | COAHRS_FLAG_BIAS_CONVERGED))

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size);

/* ---------------------------------------------------------------------------------------------
 * Failure reporting.
 * ------------------------------------------------------------------------------------------- */

/* The observer and sample under check, printed with a failure (NULL: none). */
static const CoahrsObserver *fz_context_obs;
static uint32_t fz_context_flags;
static coahrs_real fz_context_dt;
static const coahrs_real *fz_context_in[3];  /* gyr, acc, mag (NULL) of the sample */
static CoahrsState fz_context_before;        /* the state before the sample */

static void fz_print_vec(const char *name, const coahrs_real *v, int n) {
    int i;
    fprintf(stderr, " %s", name);
    if (v == NULL) {
        fprintf(stderr, " NULL");
        return;
    }
    for (i = 0; i < n; ++i) {
        fprintf(stderr, "%s%.9g", i ? ", " : " [", (double)v[i]);
    }
    fprintf(stderr, "]");
}

static void fz_fail(const char *file, int line, const char *what, long sample) {
    fprintf(stderr, "%s:%d: fuzz property violated (%s build): %s (sample %ld)\n", file, line, FZ_PRECISION,
            what, sample);
    if (fz_context_obs != NULL) {
        const CoahrsState *s = &fz_context_obs->state;
        fprintf(stderr,
                "  %s variant, flags 0x%lx, dt %.17g, initialised %d\n  q [%.17g, %.17g, %.17g, %.17g]\n"
                "  bias [%.17g, %.17g, %.17g], last_error [%.17g, %.17g, %.17g]\n",
                fz_context_obs->params.variant == COAHRS_VARIANT_EXTENDED ? "extended" : "paper",
                (unsigned long)fz_context_flags, (double)fz_context_dt, s->initialised, (double)s->quat[0],
                (double)s->quat[1], (double)s->quat[2], (double)s->quat[3], (double)s->bias.gyr[0],
                (double)s->bias.gyr[1], (double)s->bias.gyr[2], (double)s->last_error[0], (double)s->last_error[1],
                (double)s->last_error[2]);
        fprintf(stderr, "  sample:");
        fz_print_vec("gyr", fz_context_in[0], 3);
        fz_print_vec("acc", fz_context_in[1], 3);
        fz_print_vec("mag", fz_context_in[2], 3);
        fprintf(stderr, "\n  before: initialised %d,", fz_context_before.initialised);
        fz_print_vec("q", fz_context_before.quat, 4);
        fz_print_vec("bias", fz_context_before.bias.gyr, 3);
        fprintf(stderr, "\n");
    }
    abort();
}

#define FZ_REQUIRE(cond, sample)                                                                   \
    do {                                                                                           \
        if (!(cond)) {                                                                             \
            fz_fail(__FILE__, __LINE__, #cond, (long)(sample));                                    \
        }                                                                                          \
    } while (0)

/* ---------------------------------------------------------------------------------------------
 * Input reader: bytes past the end read as zero.
 * ------------------------------------------------------------------------------------------- */

typedef struct {
    const uint8_t *p;
    size_t n;
    size_t pos;
} FzReader;

static int fz_at_end(const FzReader *r) {
    return r->pos >= r->n;
}

static uint8_t fz_u8(FzReader *r) {
    uint8_t b = 0;
    if (r->pos < r->n) {
        b = r->p[r->pos];
    }
    ++r->pos;
    return b;
}

static uint16_t fz_u16(FzReader *r) {
    const uint16_t lo = fz_u8(r);
    const uint16_t hi = fz_u8(r);
    return (uint16_t)(lo | (uint16_t)(hi << 8));
}

static int16_t fz_i16(FzReader *r) {
    const uint16_t u = fz_u16(r);
    int16_t v;
    memcpy(&v, &u, sizeof v);
    return v;
}

static uint64_t fz_u64(FzReader *r) {
    uint64_t v = 0;
    int i;
    for (i = 0; i < 8; ++i) {
        v |= (uint64_t)fz_u8(r) << (8 * i);
    }
    return v;
}

static int32_t fz_i32(FzReader *r) {
    uint32_t u = 0;
    int32_t v;
    int i;
    for (i = 0; i < 4; ++i) {
        u |= (uint32_t)fz_u8(r) << (8 * i);
    }
    memcpy(&v, &u, sizeof v);
    return v;
}

/* Any bit pattern of a coahrs_real (host byte order). */
static coahrs_real fz_raw(FzReader *r) {
    uint8_t b[sizeof(coahrs_real)];
    coahrs_real v;
    size_t i;
    for (i = 0; i < sizeof b; ++i) {
        b[i] = fz_u8(r);
    }
    memcpy(&v, b, sizeof v);
    return v;
}

/* ---------------------------------------------------------------------------------------------
 * Parameters: a table of every field with its valid range (as in coahrs_params_check).
 * ------------------------------------------------------------------------------------------- */

typedef enum { FZ_REAL, FZ_INT, FZ_BOOL, FZ_ENUM, FZ_MOUNT } FzKind;

typedef struct {
    size_t offset;
    FzKind kind;
    double lo;
    double hi;
} FzField;

#define FZ_PI 3.14159265358979323846
#define FZ_R(field, lo, hi) {offsetof(CoahrsParams, field), FZ_REAL, (lo), (hi)}

static const FzField fz_fields[] = {
    {offsetof(CoahrsParams, frame), FZ_ENUM, 0.0, 1.0},
    FZ_R(k_sat[0], 0.0, 1000.0),
    FZ_R(k_sat[1], 0.0, 1000.0),
    FZ_R(k_sat[2], 0.0, 1000.0),
    FZ_R(k_lin[0], 0.0, 1000.0),
    FZ_R(k_lin[1], 0.0, 1000.0),
    FZ_R(k_lin[2], 0.0, 1000.0),
    FZ_R(boundary_layer, 1e-6, 1.0),
    FZ_R(lma_lambda, 1e-9, 1e6),
    FZ_R(lma_alpha, 1e-6, 1.0),
    {offsetof(CoahrsParams, lma_iterations), FZ_INT, 1.0, 8.0}, /* valid up to 100; mapped to 1..8 */
    FZ_R(mag_weight, 0.0, 100.0),
    FZ_R(mag_inclination, -FZ_PI / 2.0, FZ_PI / 2.0),
    {offsetof(CoahrsParams, mag_inclination_from_data), FZ_BOOL, 0.0, 1.0},
    {offsetof(CoahrsParams, mount_gyr), FZ_MOUNT, 0.0, 0.0},
    {offsetof(CoahrsParams, mount_acc), FZ_MOUNT, 0.0, 0.0},
    {offsetof(CoahrsParams, mount_mag), FZ_MOUNT, 0.0, 0.0},
    {offsetof(CoahrsParams, variant), FZ_ENUM, 0.0, 1.0},
    FZ_R(acc_filter_tau, 0.0, 1e4),
    {offsetof(CoahrsParams, acc_rejection), FZ_BOOL, 0.0, 1.0},
    FZ_R(acc_rejection_norm, 1e-6, 100.0),
    FZ_R(acc_rejection_gyr, 1e-6, 1e4),
    {offsetof(CoahrsParams, bias_at_rest), FZ_BOOL, 0.0, 1.0},
    FZ_R(rest_gyr_th, 0.0, 100.0),
    FZ_R(rest_acc_th, 0.0, 100.0),
    FZ_R(rest_min_time, 0.0, 1e4),
    FZ_R(rest_filter_tau, 1e-6, 1e4),
    FZ_R(bias_rest_tau, 1e-6, 1e5),
    {offsetof(CoahrsParams, bias_in_motion), FZ_BOOL, 0.0, 1.0},
    FZ_R(bias_gain, 0.0, 1e3),
    FZ_R(bias_max, 1e-9, 100.0),
    {offsetof(CoahrsParams, mag_rejection), FZ_BOOL, 0.0, 1.0},
    FZ_R(mag_norm_tol, 1e-6, 100.0),
    FZ_R(mag_dip_tol, 1e-6, FZ_PI),
    FZ_R(mag_ref_tau, 1e-6, 1e6),
    FZ_R(mag_disturbed_gain, 0.0, 1.0),
    FZ_R(mag_recover_time, 0.0, 1e6),
    FZ_R(mag_new_field_time, 0.0, 1e6),
    {offsetof(CoahrsParams, mag_hard_iron_tracking), FZ_BOOL, 0.0, 1.0},
    FZ_R(mag_hard_iron_tau, 1e-6, 1e7),
    FZ_R(mag_hard_iron_min_spread, 0.0, 1.0),
    FZ_R(mag_hard_iron_max_error, 1e-9, 1.0),
    FZ_R(mag_hard_iron_max_residual, 1e-9, 100.0),
    FZ_R(gyr_range, 0.0, 1e6),
    FZ_R(max_dt, 0.0, 1e9),
    FZ_R(bias_gain_head, 0.0, 1e3),
    FZ_R(warmup_k_lin_head, 0.0, 1e3),
    FZ_R(warmup_bias_gain_head, 0.0, 1e3),
    FZ_R(bias_acc_tol, 0.0, 1e3),
    FZ_R(init_time, 0.0, 1e4),
    FZ_R(bias_sigma_motion, 0.0, 1e3),
    FZ_R(bias_forgetting_time, 1e-3, 1e9),
    FZ_R(bias_sigma_init, 1e-9, 100.0),
    FZ_R(acc_filter_tau_clean, 0.0, 1e4),
    FZ_R(acc_clean_tol, 1e-6, 100.0),
    /* Append new fields here (not in struct order): a field's index is its selector, and the
     * committed corpus and regression inputs select fields by index. */
};
#define FZ_N_FIELDS (sizeof fz_fields / sizeof fz_fields[0])

/* u in [0, 65535] onto [lo, hi]: logarithmically when the range spans decades (0 is hit by u = 0
 * when lo is 0), linearly otherwise; both ends reachable. */
static double fz_map(uint16_t u, double lo, double hi) {
    const double t = (double)u / 65535.0;
    if (lo >= 0.0 && hi > 100.0 * (lo > 0.0 ? lo : 1e-300)) {
        const double a = lo > 0.0 ? lo : hi * 1e-7;
        double v;
        if (lo == 0.0 && u == 0) {
            return 0.0;
        }
        v = a * pow(hi / a, t);
        return v < lo ? lo : (v > hi ? hi : v);
    }
    return lo + (hi - lo) * t;
}

static void fz_store_int(CoahrsParams *p, size_t offset, int v) {
    memcpy((unsigned char *)p + offset, &v, sizeof v);
}

/* A proper rotation from a quaternion of four int16 (the identity when they are all zero). */
static void fz_mount_from_quat(FzReader *r, coahrs_real m[9]) {
    double q[4];
    double n = 0.0;
    double w, x, y, z;
    int i;
    for (i = 0; i < 4; ++i) {
        q[i] = (double)fz_i16(r);
        n += q[i] * q[i];
    }
    if (n == 0.0) {
        q[0] = 1.0;
        n = 1.0;
    }
    n = sqrt(n);
    w = q[0] / n;
    x = q[1] / n;
    y = q[2] / n;
    z = q[3] / n;
    m[0] = (coahrs_real)(1.0 - 2.0 * (y * y + z * z));
    m[1] = (coahrs_real)(2.0 * (x * y - w * z));
    m[2] = (coahrs_real)(2.0 * (x * z + w * y));
    m[3] = (coahrs_real)(2.0 * (x * y + w * z));
    m[4] = (coahrs_real)(1.0 - 2.0 * (x * x + z * z));
    m[5] = (coahrs_real)(2.0 * (y * z - w * x));
    m[6] = (coahrs_real)(2.0 * (x * z - w * y));
    m[7] = (coahrs_real)(2.0 * (y * z + w * x));
    m[8] = (coahrs_real)(1.0 - 2.0 * (x * x + y * y));
}

/* Apply up to 15 edits read from the input. */
static void fz_edit_params(FzReader *r, CoahrsParams *p) {
    const int count = fz_u8(r) & 15;
    int e;
    for (e = 0; e < count && !fz_at_end(r); ++e) {
        const uint8_t sel = fz_u8(r);
        const size_t index = (size_t)(sel & 0x7f);
        const int raw = (sel & 0x80) != 0;
        const FzField *f;
        unsigned char *dst;
        if (index >= FZ_N_FIELDS) {
            /* Beyond the table: set one byte anywhere in the parameters. That reaches fields added
             * to CoahrsParams after the table was written, and any bit pattern of an int field. */
            const size_t at = (size_t)fz_u16(r) % sizeof *p;
            ((unsigned char *)p)[at] = fz_u8(r);
            continue;
        }
        f = &fz_fields[index];
        dst = (unsigned char *)p + f->offset;
        switch (f->kind) {
        case FZ_REAL: {
            const coahrs_real v = raw ? fz_raw(r) : (coahrs_real)fz_map(fz_u16(r), f->lo, f->hi);
            memcpy(dst, &v, sizeof v);
            break;
        }
        case FZ_INT:
            fz_store_int(p, f->offset, raw ? (int)fz_i32(r) : 1 + (int)(fz_u16(r) % 8u));
            break;
        case FZ_BOOL:
            fz_store_int(p, f->offset, raw ? (int)fz_i32(r) : (int)(fz_u16(r) & 1u));
            break;
        case FZ_ENUM: {
            /* Enumerations are int-sized here (checked in LLVMFuzzerTestOneInput). */
            const int v = raw ? (int)fz_i32(r) : (int)(fz_u16(r) & 1u);
            memcpy(dst, &v, sizeof v);
            break;
        }
        case FZ_MOUNT: {
            coahrs_real m[9];
            int i;
            if (raw) {
                for (i = 0; i < 9; ++i) {
                    m[i] = fz_raw(r);
                }
            } else {
                fz_mount_from_quat(r, m);
            }
            memcpy(dst, m, sizeof m);
            break;
        }
        }
    }
}

/* ---------------------------------------------------------------------------------------------
 * Samples.
 * ------------------------------------------------------------------------------------------- */

typedef struct {
    size_t n;
    coahrs_real *gyr;   /* n × 3 */
    coahrs_real *acc;   /* n × 3 */
    coahrs_real *mag;   /* n × 3 (unused rows where has_mag is 0) */
    coahrs_real *dt;    /* n */
    uint8_t *has_mag;   /* n */
} FzSamples;

static void fz_vec3(FzReader *r, int raw, double scale, coahrs_real v[3]) {
    int i;
    for (i = 0; i < 3; ++i) {
        v[i] = raw ? fz_raw(r) : (coahrs_real)((double)fz_i16(r) * scale);
    }
}

static const int fz_repeats[8] = {1, 1, 2, 4, 16, 64, 128, 256};

static int fz_read_samples(FzReader *r, size_t max_n, FzSamples *s) {
    size_t cap = 0;
    memset(s, 0, sizeof *s);
    while (!fz_at_end(r) && s->n < max_n) {
        const uint8_t h = fz_u8(r);
        coahrs_real g[3];
        coahrs_real a[3];
        coahrs_real m[3] = {0, 0, 0};
        coahrs_real dt;
        const int mag_null = (h & 8) != 0;
        int rep = fz_repeats[h >> 5];
        fz_vec3(r, h & 1, 1.0 / 4096.0, g);
        fz_vec3(r, h & 2, 1.0 / 1024.0, a);
        if (!mag_null) {
            fz_vec3(r, h & 4, 1.0 / 512.0, m);
        }
        dt = (h & 16) ? fz_raw(r) : (coahrs_real)((double)fz_u8(r) / 1024.0);
        for (; rep > 0 && s->n < max_n; --rep) {
            const size_t k = s->n;
            if (k == cap) {
                cap = cap ? 2 * cap : 64;
                s->gyr = (coahrs_real *)realloc(s->gyr, 3 * cap * sizeof(coahrs_real));
                s->acc = (coahrs_real *)realloc(s->acc, 3 * cap * sizeof(coahrs_real));
                s->mag = (coahrs_real *)realloc(s->mag, 3 * cap * sizeof(coahrs_real));
                s->dt = (coahrs_real *)realloc(s->dt, cap * sizeof(coahrs_real));
                s->has_mag = (uint8_t *)realloc(s->has_mag, cap);
                if (!s->gyr || !s->acc || !s->mag || !s->dt || !s->has_mag) {
                    return 0;
                }
            }
            memcpy(s->gyr + 3 * k, g, sizeof g);
            memcpy(s->acc + 3 * k, a, sizeof a);
            memcpy(s->mag + 3 * k, m, sizeof m);
            s->dt[k] = dt;
            s->has_mag[k] = (uint8_t)!mag_null;
            s->n = k + 1;
        }
    }
    return 1;
}

static void fz_free_samples(FzSamples *s) {
    free(s->gyr);
    free(s->acc);
    free(s->mag);
    free(s->dt);
    free(s->has_mag);
    memset(s, 0, sizeof *s);
}

/* ---------------------------------------------------------------------------------------------
 * Helpers.
 * ------------------------------------------------------------------------------------------- */

static uint64_t fz_splitmix(uint64_t *x) {
    uint64_t z = (*x += 0x9E3779B97F4A7C15ull);
    z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
    z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
    return z ^ (z >> 31);
}

static int fz_finite(const coahrs_real *v, int n) {
    int i;
    for (i = 0; i < n; ++i) {
        if (!isfinite(v[i])) {
            return 0;
        }
    }
    return 1;
}

static double fz_norm4(const coahrs_real q[4]) {
    return sqrt((double)q[0] * (double)q[0] + (double)q[1] * (double)q[1] + (double)q[2] * (double)q[2] +
                (double)q[3] * (double)q[3]);
}

/* Bitwise equality of two states. Every CoahrsState compared here starts zeroed (padding included)
 * and is then written member by member or copied whole, so its padding stays zero. */
static int fz_state_equal(const CoahrsState *a, const CoahrsState *b) {
    return memcmp(a, b, sizeof *a) == 0;
}

/* set_params keeps the state (it may only bring caches of the parameters in it up to date): the
 * attitude, bias and initialisation are untouched, and setting the same parameters again changes
 * nothing at all. */
static void fz_check_set_params_keeps_state(const CoahrsState *before, CoahrsObserver *obs, const CoahrsParams *p) {
    CoahrsState once;
    FZ_REQUIRE(memcmp(before->quat, obs->state.quat, sizeof before->quat) == 0, -1);
    FZ_REQUIRE(memcmp(before->bias.gyr, obs->state.bias.gyr, sizeof before->bias.gyr) == 0, -1);
    FZ_REQUIRE(before->initialised == obs->state.initialised, -1);
    memset(&once, 0, sizeof once);
    once = obs->state;
    FZ_REQUIRE(coahrs_observer_set_params(obs, p) == COAHRS_OK, -1);
    FZ_REQUIRE(fz_state_equal(&once, &obs->state), -1);
}

/* Check a parameter set: coahrs_params_check must agree with init and set_params. Returns 1 when
 * valid. `probe` is an initialised observer that a rejected set must leave bitwise unchanged. */
static int fz_check_params(const CoahrsParams *p, CoahrsObserver *probe) {
    const CoahrsParamCheck c = coahrs_params_check(p);
    CoahrsObserver before;
    CoahrsObserver fresh;
    int rc;
    FZ_REQUIRE(c.status == COAHRS_OK || c.status == COAHRS_ERR_PARAM, -1);
    memcpy(&before, probe, sizeof before);
    rc = coahrs_observer_set_params(probe, p);
    FZ_REQUIRE(rc == c.status, -1);
    memset(&fresh, 0, sizeof fresh);
    FZ_REQUIRE(coahrs_observer_init(&fresh, p) == c.status, -1);
    if (c.status != COAHRS_OK) {
        FZ_REQUIRE(c.name != NULL, -1);
        FZ_REQUIRE(!(c.value >= c.min && c.value <= c.max), -1);
        FZ_REQUIRE(memcmp(&before, probe, sizeof before) == 0, -1);
        return 0;
    }
    FZ_REQUIRE(c.name == NULL, -1);
    fz_check_set_params_keeps_state(&before.state, probe, p);
    return 1;
}

/* The initial quaternion, per cfg bits 2-4. Returns 0 for none (reset with NULL). */
static int fz_read_quat0(FzReader *r, int mode, coahrs_real q[4]) {
    int i;
    switch (mode) {
    case 2:
        for (i = 0; i < 4; ++i) {
            q[i] = fz_raw(r);
        }
        return 1;
    case 3:
        q[0] = q[1] = q[2] = q[3] = (coahrs_real)0;
        return 1;
    case 4:
    case 5: {
        const int at = fz_u8(r) & 3;
        for (i = 0; i < 4; ++i) {
            q[i] = (coahrs_real)((double)fz_i16(r) / 16384.0);
        }
        q[at] = mode == 4 ? (coahrs_real)NAN : (fz_u8(r) & 1 ? (coahrs_real)-INFINITY : (coahrs_real)INFINITY);
        return 1;
    }
    case 6:
    case 7: {
        const int e = mode == 7 ? (int)(int8_t)fz_u8(r) : -14;
        for (i = 0; i < 4; ++i) {
            q[i] = (coahrs_real)ldexp((double)fz_i16(r), e);
        }
        return 1;
    }
    default:
        return 0;
    }
}

/* Reset with quat0 (or NULL) and check the outcome. Returns the status. */
static int fz_reset(CoahrsObserver *obs, const coahrs_real *q0) {
    CoahrsObserver before;
    int rc;
    memcpy(&before, obs, sizeof before);
    rc = coahrs_observer_reset(obs, q0);
    FZ_REQUIRE(rc == COAHRS_OK || rc == COAHRS_ERR_ARGUMENT, -1);
    if (q0 == NULL) {
        const coahrs_real id[4] = {1, 0, 0, 0};
        FZ_REQUIRE(rc == COAHRS_OK, -1);
        FZ_REQUIRE(obs->state.initialised == 0, -1);
        FZ_REQUIRE(memcmp(obs->state.quat, id, sizeof id) == 0, -1);
        return rc;
    }
    if (!fz_finite(q0, 4) || (q0[0] == 0 && q0[1] == 0 && q0[2] == 0 && q0[3] == 0)) {
        FZ_REQUIRE(rc == COAHRS_ERR_ARGUMENT, -1);
    }
    if (rc != COAHRS_OK) {
        FZ_REQUIRE(memcmp(&before, obs, sizeof before) == 0, -1);
        return rc;
    }
    FZ_REQUIRE(obs->state.initialised == 1, -1);
    FZ_REQUIRE(fz_finite(obs->state.quat, 4), -1);
    FZ_REQUIRE(fabs(fz_norm4(obs->state.quat) - 1.0) <= FZ_NORM_TOL, -1);
    {
        /* The normalised input (in double; huge or tiny inputs are scaled first). */
        double m = 0.0;
        double n = 0.0;
        int i;
        for (i = 0; i < 4; ++i) {
            m = fabs((double)q0[i]) > m ? fabs((double)q0[i]) : m;
        }
        for (i = 0; i < 4; ++i) {
            n += ((double)q0[i] / m) * ((double)q0[i] / m);
        }
        n = sqrt(n) * m;
        for (i = 0; i < 4; ++i) {
            FZ_REQUIRE(fabs((double)obs->state.quat[i] - (double)q0[i] / n) <= 4.0 * FZ_NORM_TOL, -1);
        }
    }
    return rc;
}

/* No NaN anywhere in the state: a NaN there never goes away (every later comparison with it is
 * false), so one absurd sample would disable a part of the observer until the next reset. Infinite
 * values are allowed (e.g. times that add up huge dt). Members added to CoahrsState after this
 * list was written are not checked. */
static void fz_no_nan(const coahrs_real *v, size_t n, const char *name, long k) {
    size_t i;
    for (i = 0; i < n; ++i) {
        if (isnan(v[i])) {
            char what[128];
            (void)snprintf(what, sizeof what, "no NaN in the state: %s[%lu] is NaN", name, (unsigned long)i);
            fz_fail(__FILE__, __LINE__, what, k);
        }
    }
}

#define FZ_NO_NAN(member, k)                                                                          \
    fz_no_nan((const coahrs_real *)(const void *)&s->member, sizeof s->member / sizeof(coahrs_real), #member, (k))

static void fz_check_state_no_nan(const CoahrsState *s, long k) {
    FZ_NO_NAN(quat, k);
    FZ_NO_NAN(mag_ref, k);
    FZ_NO_NAN(acc_elapsed, k);
    FZ_NO_NAN(mag_elapsed, k);
    FZ_NO_NAN(acc_interval, k);
    FZ_NO_NAN(mag_interval, k);
    FZ_NO_NAN(last_error, k);
    FZ_NO_NAN(bias.gyr, k);
    FZ_NO_NAN(bias.back_gyr, k);
    FZ_NO_NAN(bias.mark_gyr, k);
    FZ_NO_NAN(bias.mark_age, k);
    FZ_NO_NAN(acc_filter.quat_gyr, k);
    FZ_NO_NAN(acc_filter.z, k);
    FZ_NO_NAN(acc_filter.dt, k);
    FZ_NO_NAN(acc_filter.coef, k);
    FZ_NO_NAN(acc_filter.warm_time, k);
    FZ_NO_NAN(acc_filter.warm_n, k);
    FZ_NO_NAN(acc_filter.warm_mean, k);
    FZ_NO_NAN(rest.gyr_lp, k);
    FZ_NO_NAN(rest.acc_lp, k);
    FZ_NO_NAN(rest.dev, k);
    FZ_NO_NAN(rest.weight, k);
    FZ_NO_NAN(rest.time, k);
    FZ_NO_NAN(rest.acc_norm_ref, k);
    FZ_NO_NAN(mag_monitor.norm_ref, k);
    FZ_NO_NAN(mag_monitor.dip_ref, k);
    FZ_NO_NAN(mag_monitor.cand_norm, k);
    FZ_NO_NAN(mag_monitor.cand_dip, k);
    FZ_NO_NAN(mag_monitor.cand_time, k);
    FZ_NO_NAN(mag_monitor.ok_time, k);
    FZ_NO_NAN(mag_monitor.warm_field, k);
    FZ_NO_NAN(hard_iron.offset, k);
    FZ_NO_NAN(hard_iron.scale, k);
    FZ_NO_NAN(hard_iron.radius, k);
    FZ_NO_NAN(hard_iron.sums, k);
}

/* The derived coefficients the observer remembers per dt: as finite a concern as the state, since a
 * NaN gain stays until dt changes. */
static void fz_check_coeffs_no_nan(const CoahrsCoeffs *s, long k) {
    FZ_NO_NAN(lowpass_dt, k);
    FZ_NO_NAN(lowpass_gain, k);
    FZ_NO_NAN(gain_dt, k);
    FZ_NO_NAN(k_sat_dt, k);
    FZ_NO_NAN(k_lin_dt, k);
    FZ_NO_NAN(inv_rho_dt, k);
}

/* Per-sample record of the reference run. */
typedef struct {
    coahrs_real *quat;  /* n × 4 */
    coahrs_real *bias;  /* n × 3 */
    uint32_t *flags;    /* n */
} FzRecord;

/* Properties after one sample (k) of the per-sample run. */
static void fz_check_sample(const CoahrsObserver *obs, const CoahrsState *before, const coahrs_real gyr_s[3],
                            const coahrs_real acc_s[3], const coahrs_real *mag_s, uint32_t f, coahrs_real dt,
                            int ever_initialised, double bias_max_seen, int ever_extended, long k) {
    const CoahrsState *s = &obs->state;
    const int extended = obs->params.variant == COAHRS_VARIANT_EXTENDED;
    const CoahrsDiagnostics d = coahrs_observer_diagnostics(obs);
    coahrs_real q[4];
    coahrs_real b[3];
    int i;
    coahrs_observer_get_quat(obs, q);
    coahrs_observer_get_bias(obs, b);
    fz_context_obs = obs;
    fz_context_flags = f;
    fz_context_dt = dt;
    fz_context_in[0] = gyr_s;
    fz_context_in[1] = acc_s;
    fz_context_in[2] = mag_s;
    fz_context_before = *before;
    FZ_REQUIRE(memcmp(q, s->quat, sizeof q) == 0, k);
    FZ_REQUIRE(memcmp(b, s->bias.gyr, sizeof b) == 0, k);

    /* Attitude: finite and unit. */
    FZ_REQUIRE(fz_finite(q, 4), k);
    FZ_REQUIRE(fabs(fz_norm4(q) - 1.0) <= FZ_NORM_TOL, k);

    /* Flags. */
    FZ_REQUIRE((f & ~FZ_DEFINED_FLAGS) == 0, k);
    if (!extended) {
        FZ_REQUIRE((f & FZ_EXTENDED_ONLY_FLAGS) == 0, k);
    }
    FZ_REQUIRE(f == s->last_flags, k);
    FZ_REQUIRE(f == d.flags, k);
    /* converged: said only where the bias's state says so (a rest not long ago, or a small variance) */
    if (f & COAHRS_FLAG_BIAS_CONVERGED) {
        FZ_REQUIRE(coahrs_bias_converged(&s->bias, &obs->params), k);
    }
    FZ_REQUIRE(s->initialised == 0 || s->initialised == 1, k);
    FZ_REQUIRE(s->heading_pending == 0 || s->heading_pending == 1, k);
    if (f & COAHRS_FLAG_HEADING_SET) {
        /* Only from a heading that was not known, by a usable field, and it is known afterwards. */
        FZ_REQUIRE(before->heading_pending && !s->heading_pending, k);
        FZ_REQUIRE((f & COAHRS_FLAG_NO_MAG) == 0, k);
        /* not on an initialisation (which sets the heading itself), but on a levelling after a
         * gyroscope outage (extended, relevel_step: the inclination only) it may */
        FZ_REQUIRE((f & COAHRS_FLAG_INITIALISED) == 0 ||
                       (extended && before->initialised && (double)before->outage_tilt > FZ_RELEVEL_MIN_ANGLE),
                   k);
        if (extended) {
            /* there a saturated sample leaves the heading unknown; paper mode sets it regardless */
            FZ_REQUIRE((f & COAHRS_FLAG_GYR_SATURATED) == 0, k);
        }
    }
    {
        /* A finite dt above max_dt after initialisation is a gap: the observer starts again. */
        const coahrs_real max_dt = obs->params.max_dt;
        const int gap = before->initialised && max_dt > 0 && isfinite(dt) && dt > max_dt;
        const int was_initialised = before->initialised && !gap;
        FZ_REQUIRE(((f & COAHRS_FLAG_GAP) != 0) == gap, k);
        if (!s->initialised) {
            FZ_REQUIRE(!was_initialised, k);
            FZ_REQUIRE((f & COAHRS_FLAG_UNINITIALISED) != 0, k);
            FZ_REQUIRE((f & COAHRS_FLAG_INITIALISED) == 0, k);
            if (!ever_initialised) {
                /* Never initialised (the run starts from reset(NULL)): still the reset value. */
                const coahrs_real id[4] = {1, 0, 0, 0};
                FZ_REQUIRE(memcmp(q, id, sizeof id) == 0, k);
            }
        } else {
            FZ_REQUIRE((f & COAHRS_FLAG_UNINITIALISED) == 0, k);
            if (!was_initialised) {
                FZ_REQUIRE((f & COAHRS_FLAG_INITIALISED) != 0, k);
            } else if (f & COAHRS_FLAG_INITIALISED) {
                /* the extended variant levelled itself (relevel_step): only after a gyroscope
                 * outage or saturation that missed over 10° of tilt, on a sample with a usable,
                 * unsaturated gyroscope and an accelerometer, and the outage is then forgotten */
                FZ_REQUIRE(extended && (double)before->outage_tilt > FZ_RELEVEL_MIN_ANGLE, k);
                FZ_REQUIRE((f & (COAHRS_FLAG_BAD_GYR | COAHRS_FLAG_GYR_SATURATED | COAHRS_FLAG_NO_ACC)) == 0, k);
                FZ_REQUIRE(s->outage_tilt == 0, k);
            }
        }
        if (was_initialised) {
            const int bad_dt = !(isfinite(dt) && dt > 0);
            FZ_REQUIRE(((f & COAHRS_FLAG_BAD_DT) != 0) == bad_dt, k);
            if (bad_dt) {
                /* No time step: no prediction, no correction. */
                FZ_REQUIRE(memcmp(q, before->quat, sizeof q) == 0, k);
            }
        } else {
            FZ_REQUIRE((f & COAHRS_FLAG_BAD_DT) == 0, k);
        }
    }
    {
        /* A raw gyro axis at or beyond gyr_range (when set). */
        const coahrs_real range = obs->params.gyr_range;
        const int sat = range > 0 && (fabs((double)gyr_s[0]) >= (double)range ||
                                      fabs((double)gyr_s[1]) >= (double)range ||
                                      fabs((double)gyr_s[2]) >= (double)range);
        FZ_REQUIRE(((f & COAHRS_FLAG_GYR_SATURATED) != 0) == sat, k);
    }

    /* Bias: finite, within the bound; zero in a run that never used the extended variant. */
    for (i = 0; i < 3; ++i) {
        FZ_REQUIRE(isfinite(b[i]), k);
        FZ_REQUIRE(fabs((double)b[i]) <= bias_max_seen, k);
        if (!ever_extended) {
            FZ_REQUIRE(b[i] == 0, k);
        }
    }

    fz_check_state_no_nan(s, k);
    fz_check_coeffs_no_nan(&obs->coeffs, k);

    /* Diagnostics. */
    FZ_REQUIRE(isfinite(d.error_angle), k);
    FZ_REQUIRE(d.error_angle >= 0 && (double)d.error_angle <= FZ_PI + 1e-6, k);
    FZ_REQUIRE(fz_finite(d.error, 3), k);
}

/* Does the run's next sample work fit in the budget? Limit n so that n × iterations ≤ FZ_MAX_WORK. */
static size_t fz_max_samples(const CoahrsParams *p1, const CoahrsParams *p2) {
    int it = p1->lma_iterations;
    size_t n;
    if (p2 != NULL && p2->lma_iterations > it) {
        it = p2->lma_iterations;
    }
    if (it < 1) {
        it = 1;
    }
    n = (size_t)FZ_MAX_WORK / (size_t)it;
    return n < FZ_MAX_SAMPLES ? n : FZ_MAX_SAMPLES;
}

/* Run samples [k0, k1) through the batch functions in chunks chosen by the plan; compare with the
 * reference record bit for bit where outputs are requested. */
static void fz_run_batch(CoahrsObserver *obs, const FzSamples *s, size_t k0, size_t k1, uint64_t *plan,
                         const FzRecord *ref) {
    size_t k = k0;
    while (k < k1) {
        const uint64_t u = fz_splitmix(plan);
        size_t len = 1 + (size_t)(u % 64u);
        const int use_bias = (u >> 8) & 1;
        const int want_dt_fixed = (u >> 9) & 1;
        const int null_quat = ((u >> 10) & 7) == 0;
        const int null_flags = ((u >> 13) & 7) == 0;
        const int null_bias = ((u >> 16) & 7) == 0;
        const int huge_len = ((u >> 19) & 7) == 0;
        int dt_fixed_ok = 1;
        size_t i;
        coahrs_real *gyr;
        coahrs_real *acc;
        coahrs_real *mag = NULL;
        coahrs_real *dt = NULL;
        coahrs_real *quat_out = NULL;
        uint32_t *flags_out = NULL;
        coahrs_real *bias_out = NULL;
        int rc;
        if (huge_len) {
            len = k1 - k;
        }
        if (len > k1 - k) {
            len = k1 - k;
        }
        /* A chunk has mag for all its samples or for none. */
        for (i = 1; i < len; ++i) {
            if (s->has_mag[k + i] != s->has_mag[k]) {
                len = i;
                break;
            }
        }
        for (i = 1; i < len; ++i) {
            if (memcmp(&s->dt[k + i], &s->dt[k], sizeof s->dt[k]) != 0) {
                dt_fixed_ok = 0;
                break;
            }
        }
        /* Exactly sized copies, so that the sanitizer sees any read or write past the chunk. */
        gyr = (coahrs_real *)malloc(3 * len * sizeof(coahrs_real));
        acc = (coahrs_real *)malloc(3 * len * sizeof(coahrs_real));
        if (gyr == NULL || acc == NULL) {
            abort();
        }
        memcpy(gyr, s->gyr + 3 * k, 3 * len * sizeof(coahrs_real));
        memcpy(acc, s->acc + 3 * k, 3 * len * sizeof(coahrs_real));
        if (s->has_mag[k]) {
            mag = (coahrs_real *)malloc(3 * len * sizeof(coahrs_real));
            if (mag == NULL) {
                abort();
            }
            memcpy(mag, s->mag + 3 * k, 3 * len * sizeof(coahrs_real));
        }
        if (!(want_dt_fixed && dt_fixed_ok)) {
            dt = (coahrs_real *)malloc(len * sizeof(coahrs_real));
            if (dt == NULL) {
                abort();
            }
            memcpy(dt, s->dt + k, len * sizeof(coahrs_real));
        }
        if (!null_quat) {
            quat_out = (coahrs_real *)malloc(4 * len * sizeof(coahrs_real));
        }
        if (!null_flags) {
            flags_out = (uint32_t *)malloc(len * sizeof(uint32_t));
        }
        if (use_bias && !null_bias) {
            bias_out = (coahrs_real *)malloc(3 * len * sizeof(coahrs_real));
        }
        if (use_bias) {
            rc = coahrs_observer_update_batch_bias(obs, gyr, acc, mag, dt, dt == NULL ? s->dt[k] : (coahrs_real)-1,
                                                   len, quat_out, flags_out, bias_out);
        } else {
            rc = coahrs_observer_update_batch(obs, gyr, acc, mag, dt, dt == NULL ? s->dt[k] : (coahrs_real)-1, len,
                                              quat_out, flags_out);
        }
        FZ_REQUIRE(rc == COAHRS_OK, k);
        for (i = 0; i < len; ++i) {
            const size_t j = k + i;
            if (quat_out != NULL) {
                FZ_REQUIRE(memcmp(quat_out + 4 * i, ref->quat + 4 * j, 4 * sizeof(coahrs_real)) == 0, j);
            }
            if (flags_out != NULL) {
                FZ_REQUIRE(flags_out[i] == ref->flags[j], j);
            }
            if (bias_out != NULL) {
                FZ_REQUIRE(memcmp(bias_out + 3 * i, ref->bias + 3 * j, 3 * sizeof(coahrs_real)) == 0, j);
            }
        }
        free(gyr);
        free(acc);
        free(mag);
        free(dt);
        free(quat_out);
        free(flags_out);
        free(bias_out);
        k += len;
    }
}

/* The batch functions reject NULL arguments and leave the observer untouched; n = 0 does nothing. */
static void fz_check_batch_null(CoahrsObserver *obs, const FzSamples *s) {
    CoahrsObserver before;
    const coahrs_real v[3] = {0, 0, 1};
    coahrs_real q[4];
    memcpy(&before, obs, sizeof before);
    FZ_REQUIRE(coahrs_observer_update_batch(NULL, v, v, NULL, NULL, (coahrs_real)0.01, 1, NULL, NULL) ==
                   COAHRS_ERR_NULL, -1);
    FZ_REQUIRE(coahrs_observer_update_batch_bias(obs, NULL, v, NULL, NULL, (coahrs_real)0.01, 1, q, NULL, NULL) ==
                   COAHRS_ERR_NULL, -1);
    FZ_REQUIRE(coahrs_observer_update_batch(obs, v, NULL, v, NULL, (coahrs_real)0.01, 1, q, NULL) == COAHRS_ERR_NULL,
               -1);
    FZ_REQUIRE(coahrs_observer_update_batch(obs, NULL, NULL, NULL, NULL, (coahrs_real)0.01, 0, NULL, NULL) ==
                   COAHRS_OK, -1);
    FZ_REQUIRE(coahrs_observer_update_batch_bias(obs, s->gyr, s->acc, s->mag, s->dt, (coahrs_real)0.01, 0, NULL,
                                                 NULL, NULL) == COAHRS_OK, -1);
    FZ_REQUIRE(coahrs_observer_reset(NULL, NULL) == COAHRS_ERR_NULL, -1);
    FZ_REQUIRE(memcmp(&before, obs, sizeof before) == 0, -1);
}

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size) {
    FzReader r;
    uint8_t cfg;
    CoahrsParams p1;
    CoahrsParams p2;
    int p1_ok;
    int p2_ok = 0;
    int have_change;
    int have_q0;
    coahrs_real q0[4] = {1, 0, 0, 0};
    uint8_t split_byte;
    uint64_t plan0;
    uint64_t plan;
    FzSamples s;
    FzRecord ref;
    CoahrsObserver a;      /* per-sample reference run */
    CoahrsObserver b;      /* batch run */
    CoahrsObserver c;      /* fresh observer resumed from the saved state */
    CoahrsObserver probe;  /* target of rejected set_params calls */
    CoahrsState saved;
    CoahrsState before;
    size_t split;
    size_t k;
    double bias_max_seen;
    int ever_extended;
    int ever_initialised;

    if (sizeof(CoahrsFrame) != sizeof(int) || sizeof(CoahrsVariant) != sizeof(int)) {
        abort(); /* fz_edit_params stores enumerations as int */
    }
    fz_context_obs = NULL;
    r.p = data;
    r.n = size;
    r.pos = 0;
    cfg = fz_u8(&r);
    p1 = (cfg & 1) ? coahrs_params_extended_default : coahrs_params_default;
    p1.frame = (cfg & 2) ? COAHRS_FRAME_ENU : COAHRS_FRAME_NED;
    fz_edit_params(&r, &p1);
    memset(&probe, 0, sizeof probe);
    FZ_REQUIRE(coahrs_observer_init(&probe, NULL) == COAHRS_OK, -1);
    FZ_REQUIRE(coahrs_params_check(NULL).status == COAHRS_ERR_NULL, -1);
    FZ_REQUIRE(coahrs_observer_init(NULL, &p1) == COAHRS_ERR_NULL, -1);
    p1_ok = fz_check_params(&p1, &probe);
    if (!p1_ok) {
        /* Rejected: go on with the variant's defaults, so the samples are still exercised. */
        p1 = (cfg & 1) ? coahrs_params_extended_default : coahrs_params_default;
        p1.frame = (cfg & 2) ? COAHRS_FRAME_ENU : COAHRS_FRAME_NED;
    }
    have_q0 = fz_read_quat0(&r, (cfg >> 2) & 7, q0);
    have_change = (cfg & 32) != 0;
    if (have_change) {
        p2 = p1;
        fz_edit_params(&r, &p2);
        p2_ok = fz_check_params(&p2, &probe);
    }
    split_byte = fz_u8(&r);
    plan0 = fz_u64(&r);
    if (!fz_read_samples(&r, fz_max_samples(&p1, p2_ok ? &p2 : NULL), &s)) {
        fz_free_samples(&s);
        return 0;
    }
    split = (size_t)split_byte * s.n / 255u;

    ref.quat = (coahrs_real *)malloc((4 * s.n + 4) * sizeof(coahrs_real));
    ref.bias = (coahrs_real *)malloc((3 * s.n + 3) * sizeof(coahrs_real));
    ref.flags = (uint32_t *)malloc((s.n + 1) * sizeof(uint32_t));
    if (ref.quat == NULL || ref.bias == NULL || ref.flags == NULL) {
        abort();
    }

    /* ---- A: the per-sample reference run. ---- */
    memset(&a, 0, sizeof a);
    FZ_REQUIRE(coahrs_observer_init(&a, &p1) == COAHRS_OK, -1);
    if (have_q0 && fz_reset(&a, q0) != COAHRS_OK) {
        have_q0 = 0; /* rejected: the observer keeps its reset(NULL) state from init */
    }
    if (!have_q0) {
        (void)fz_reset(&a, NULL);
    }
    fz_check_batch_null(&a, &s);
    ever_initialised = have_q0;
    bias_max_seen = (double)p1.bias_max;
    ever_extended = p1.variant == COAHRS_VARIANT_EXTENDED;
    memset(&saved, 0, sizeof saved);
    for (k = 0; k <= s.n; ++k) {
        uint32_t f;
        if (k == split) {
            coahrs_observer_get_state(&a, &saved);
            FZ_REQUIRE(fz_state_equal(&saved, &a.state), k);
            if (p2_ok) {
                FZ_REQUIRE(coahrs_observer_set_params(&a, &p2) == COAHRS_OK, k);
                fz_check_set_params_keeps_state(&saved, &a, &p2);
                bias_max_seen = fmax(bias_max_seen, (double)p2.bias_max);
                ever_extended |= p2.variant == COAHRS_VARIANT_EXTENDED;
            }
        }
        if (k == s.n) {
            break;
        }
        before = a.state;
        f = coahrs_observer_update(&a, s.gyr + 3 * k, s.acc + 3 * k, s.has_mag[k] ? s.mag + 3 * k : NULL, s.dt[k]);
        fz_check_sample(&a, &before, s.gyr + 3 * k, s.acc + 3 * k, s.has_mag[k] ? s.mag + 3 * k : NULL, f, s.dt[k],
                        ever_initialised, bias_max_seen, ever_extended, (long)k);
        ever_initialised |= a.state.initialised;
        memcpy(ref.quat + 4 * k, a.state.quat, 4 * sizeof(coahrs_real));
        memcpy(ref.bias + 3 * k, a.state.bias.gyr, 3 * sizeof(coahrs_real));
        ref.flags[k] = f;
    }

    /* ---- B: the same samples through the batch functions, chunk by chunk. ---- */
    memset(&b, 0, sizeof b);
    FZ_REQUIRE(coahrs_observer_init(&b, &p1) == COAHRS_OK, -1);
    if (have_q0) {
        FZ_REQUIRE(coahrs_observer_reset(&b, q0) == COAHRS_OK, -1);
    }
    plan = plan0;
    fz_run_batch(&b, &s, 0, split, &plan, &ref);
    if (p2_ok) {
        FZ_REQUIRE(coahrs_observer_set_params(&b, &p2) == COAHRS_OK, (long)split);
    }
    fz_run_batch(&b, &s, split, s.n, &plan, &ref);
    FZ_REQUIRE(fz_state_equal(&a.state, &b.state), (long)s.n);

    /* ---- C: a fresh observer with the parameters in force at the split, resumed from the state
     * saved there (and given the new parameters, as A was), runs the rest: bit for bit the same. ---- */
    memset(&c, 0xA5, sizeof c); /* garbage in parameters and coefficients: init must overwrite them */
    memset(&c.state, 0, sizeof c.state);
    FZ_REQUIRE(coahrs_observer_init(&c, &p1) == COAHRS_OK, -1);
    coahrs_observer_set_state(&c, &saved);
    FZ_REQUIRE(fz_state_equal(&c.state, &saved), -1);
    if (p2_ok) {
        FZ_REQUIRE(coahrs_observer_set_params(&c, &p2) == COAHRS_OK, -1);
    }
    fz_context_obs = NULL;
    for (k = split; k < s.n; ++k) {
        const uint32_t f =
            coahrs_observer_update(&c, s.gyr + 3 * k, s.acc + 3 * k, s.has_mag[k] ? s.mag + 3 * k : NULL, s.dt[k]);
        FZ_REQUIRE(f == ref.flags[k], k);
        FZ_REQUIRE(memcmp(c.state.quat, ref.quat + 4 * k, 4 * sizeof(coahrs_real)) == 0, k);
        FZ_REQUIRE(memcmp(c.state.bias.gyr, ref.bias + 3 * k, 3 * sizeof(coahrs_real)) == 0, k);
    }
    FZ_REQUIRE(fz_state_equal(&a.state, &c.state), (long)s.n);

    free(ref.quat);
    free(ref.bias);
    free(ref.flags);
    fz_free_samples(&s);
    return 0;
}

#ifdef COAHRS_FUZZ_STANDALONE
/* Replay driver: run each file named on the command line once through the harness. */
int main(int argc, char **argv) {
    int i;
    for (i = 1; i < argc; ++i) {
        FILE *fp = fopen(argv[i], "rb");
        uint8_t *buf = NULL;
        size_t n = 0;
        size_t cap = 0;
        if (fp == NULL) {
            fprintf(stderr, "cannot open %s\n", argv[i]);
            return 2;
        }
        for (;;) {
            size_t got;
            if (n == cap) {
                uint8_t *nb;
                cap = cap ? 2 * cap : 4096;
                nb = (uint8_t *)realloc(buf, cap);
                if (nb == NULL) {
                    free(buf);
                    fclose(fp);
                    return 2;
                }
                buf = nb;
            }
            got = fread(buf + n, 1, cap - n, fp);
            n += got;
            if (got == 0) {
                break;
            }
        }
        fclose(fp);
        fprintf(stderr, "running %s\n", argv[i]);
        (void)LLVMFuzzerTestOneInput(buf, n);
        free(buf);
        printf("ok %s (%lu bytes)\n", argv[i], (unsigned long)n);
    }
    printf("%d inputs replayed (%s build)\n", argc - 1, FZ_PRECISION);
    return 0;
}
#endif
