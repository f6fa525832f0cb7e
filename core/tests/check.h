/**
 * @file check.h
 * @brief Minimal single-header test support for the coahrs C unit tests.
 *
 * - CHECK* macros: on failure print file:line, the expression and the values involved, count the
 *   failure and carry on (so one run reports every broken property, not only the first one).
 *   Output is capped at CHECK_MAX_PRINTED messages; the counts are always complete.
 * - check_context(): a printf-style note (e.g. the random case number) printed with each failure.
 * - A small deterministic PRNG (splitmix64) with helpers for random unit vectors, unit quaternions
 *   and rotation angles, so every run of every build sees the same cases.
 * - check_report(): prints the summary and returns the process exit code.
 *
 * Every helper works in both precisions (coahrs_real is float under COAHRS_USE_FLOAT); values are
 * printed as double through explicit casts, so the header is clean under -Wdouble-promotion and
 * -Wconversion. Random numbers are generated in double and rounded once to coahrs_real.
 */
#ifndef COAHRS_TEST_CHECK_H
#define COAHRS_TEST_CHECK_H

#include <math.h>
#include <stdarg.h>
#include <stdint.h>
#include <stdio.h>
#include <string.h>

#include "coahrs/common.h"
#include "coahrs/quaternion.h"

#ifndef CHECK_MAX_PRINTED
#define CHECK_MAX_PRINTED 60
#endif

#define CHECK_PI 3.14159265358979323846
#define CHECK_DEG (CHECK_PI / 180.0)

#ifdef COAHRS_USE_FLOAT
#define CHECK_PRECISION_NAME "float"
#define CHECK_IS_FLOAT 1
#else
#define CHECK_PRECISION_NAME "double"
#define CHECK_IS_FLOAT 0
#endif

/** Pick a tolerance by precision: CHECK_TOL(double_tol, float_tol). */
#define CHECK_TOL(tol_double, tol_float) (CHECK_IS_FLOAT ? (tol_float) : (tol_double))

static long check_n_checks = 0;
static long check_n_failures = 0;
static char check_context_buf[256] = "";

/** Set a note printed with every following failure (empty string to clear). */
static inline void check_context(const char *fmt, ...) {
    va_list ap;
    va_start(ap, fmt);
    (void)vsnprintf(check_context_buf, sizeof check_context_buf, fmt, ap);
    va_end(ap);
}

/** Record one check; on failure print "file:line: FAIL expr [context]" and return 0. */
static inline int check_record(int ok, const char *file, int line, const char *expr) {
    ++check_n_checks;
    if (ok) {
        return 1;
    }
    ++check_n_failures;
    if (check_n_failures <= CHECK_MAX_PRINTED) {
        fprintf(stderr, "%s:%d: FAIL (%s): %s", file, line, CHECK_PRECISION_NAME, expr);
        if (check_context_buf[0] != '\0') {
            fprintf(stderr, "  [%s]", check_context_buf);
        }
        fputc('\n', stderr);
    } else if (check_n_failures == CHECK_MAX_PRINTED + 1) {
        fprintf(stderr, "... further failures are counted but not printed\n");
    }
    return 0;
}

/** Print extra detail for the failure just recorded (respects the output cap). */
static inline void check_detail(const char *fmt, ...) {
    va_list ap;
    if (check_n_failures > CHECK_MAX_PRINTED) {
        return;
    }
    va_start(ap, fmt);
    fputs("    ", stderr);
    (void)vfprintf(stderr, fmt, ap);
    fputc('\n', stderr);
    va_end(ap);
}

/** Boolean check. */
#define CHECK(cond) ((void)check_record((cond) ? 1 : 0, __FILE__, __LINE__, #cond))

/** Boolean check with a printf-style explanation printed on failure. */
#define CHECK_MSG(cond, ...)                                                   \
    do {                                                                       \
        if (!check_record((cond) ? 1 : 0, __FILE__, __LINE__, #cond)) {        \
            check_detail(__VA_ARGS__);                                         \
        }                                                                      \
    } while (0)

/** |a - b| <= tol (fails on NaN). a, b, tol of any real type; compared in double. */
#define CHECK_NEAR(a, b, tol)                                                                  \
    do {                                                                                       \
        const double check_a_ = (double)(a);                                                   \
        const double check_b_ = (double)(b);                                                   \
        const double check_t_ = (double)(tol);                                                 \
        if (!check_record(fabs(check_a_ - check_b_) <= check_t_, __FILE__, __LINE__,           \
                          "|" #a " - " #b "| <= " #tol)) {                                     \
            check_detail("%s = %.17g, %s = %.17g, |diff| = %.3g > tol %.3g", #a, check_a_, #b, \
                         check_b_, fabs(check_a_ - check_b_), check_t_);                       \
        }                                                                                      \
    } while (0)

/** a <= b (fails on NaN), printing both. */
#define CHECK_LE(a, b)                                                                         \
    do {                                                                                       \
        const double check_a_ = (double)(a);                                                   \
        const double check_b_ = (double)(b);                                                   \
        if (!check_record(check_a_ <= check_b_, __FILE__, __LINE__, #a " <= " #b)) {           \
            check_detail("%s = %.17g, %s = %.17g", #a, check_a_, #b, check_b_);                \
        }                                                                                      \
    } while (0)

/** Integer equality, printing both. */
#define CHECK_EQ_INT(a, b)                                                                     \
    do {                                                                                       \
        const long long check_a_ = (long long)(a);                                             \
        const long long check_b_ = (long long)(b);                                             \
        if (!check_record(check_a_ == check_b_, __FILE__, __LINE__, #a " == " #b)) {           \
            check_detail("%s = %lld (0x%llx), %s = %lld (0x%llx)", #a, check_a_,               \
                         (unsigned long long)check_a_, #b, check_b_,                           \
                         (unsigned long long)check_b_);                                        \
        }                                                                                      \
    } while (0)

/** Element-wise |a[i] - b[i]| <= tol for n-vectors (n <= 16) of any real type. */
#define CHECK_VEC_NEAR(a, b, n, tol)                                                           \
    do {                                                                                       \
        double check_av_[16];                                                                  \
        double check_bv_[16];                                                                  \
        int check_i_;                                                                          \
        const int check_n_ = (n) < 16 ? (n) : 16;                                              \
        for (check_i_ = 0; check_i_ < check_n_; ++check_i_) {                                  \
            check_av_[check_i_] = (double)(a)[check_i_];                                       \
            check_bv_[check_i_] = (double)(b)[check_i_];                                       \
        }                                                                                      \
        check_vec_near_impl(check_av_, check_bv_, check_n_, (double)(tol), __FILE__, __LINE__, \
                            #a, #b, #tol);                                                     \
    } while (0)

/** Bitwise equality of two objects of the same size (e.g. state structs, output arrays). */
#define CHECK_BITWISE_EQ(pa, pb, nbytes)                                                       \
    do {                                                                                       \
        if (!check_record(memcmp((pa), (pb), (nbytes)) == 0, __FILE__, __LINE__,               \
                          "memcmp(" #pa ", " #pb ") == 0")) {                                  \
            check_detail("first differing byte at offset %ld of %ld",                          \
                         check_first_diff((pa), (pb), (nbytes)), (long)(nbytes));              \
        }                                                                                      \
    } while (0)

static inline void check_print_vec_d(const char *name, const double *v, int n) {
    int i;
    char buf[640];
    size_t len = 0;
    buf[0] = '\0';
    for (i = 0; i < n && len + 32 < sizeof buf; ++i) {
        int w = snprintf(buf + len, sizeof buf - len, "%s%.17g", i ? ", " : "", v[i]);
        if (w < 0) {
            break;
        }
        len += (size_t)w;
    }
    check_detail("%s = [%s]", name, buf);
}

static inline void check_vec_near_impl(const double *a, const double *b, int n, double tol,
                                       const char *file, int line, const char *na, const char *nb,
                                       const char *nt) {
    char expr[256];
    double worst = 0.0;
    int ok = 1;
    int i;
    for (i = 0; i < n; ++i) {
        const double d = fabs(a[i] - b[i]);
        if (!(d <= tol)) {
            ok = 0;
        }
        if (d > worst || d != d) {
            worst = d;
        }
    }
    (void)snprintf(expr, sizeof expr, "%s ~= %s elementwise within %s", na, nb, nt);
    if (!check_record(ok, file, line, expr)) {
        check_print_vec_d(na, a, n);
        check_print_vec_d(nb, b, n);
        check_detail("worst |diff| = %.3g > tol %.3g", worst, tol);
    }
}

static inline long check_first_diff(const void *a, const void *b, size_t n) {
    const unsigned char *pa = (const unsigned char *)a;
    const unsigned char *pb = (const unsigned char *)b;
    size_t i;
    for (i = 0; i < n; ++i) {
        if (pa[i] != pb[i]) {
            return (long)i;
        }
    }
    return -1;
}

/** Print the summary; @return the exit status for main(). */
static inline int check_report(const char *test_name) {
    if (check_n_failures == 0) {
        printf("%s (%s): all %ld checks passed\n", test_name, CHECK_PRECISION_NAME, check_n_checks);
        return 0;
    }
    printf("%s (%s): %ld of %ld checks FAILED\n", test_name, CHECK_PRECISION_NAME, check_n_failures,
           check_n_checks);
    return 1;
}

/* ---------------------------------------------------------------------------------------------
 * Deterministic PRNG (splitmix64) and random geometry.
 * ------------------------------------------------------------------------------------------- */

typedef struct {
    uint64_t s;
} CheckRng;

static inline CheckRng check_rng(uint64_t seed) {
    CheckRng r;
    r.s = seed;
    return r;
}

static inline uint64_t check_rng_u64(CheckRng *r) {
    uint64_t z = (r->s += 0x9E3779B97F4A7C15ull);
    z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
    z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
    return z ^ (z >> 31);
}

/** Uniform in [0, 1). */
static inline double check_rng_uniform(CheckRng *r) {
    return (double)(check_rng_u64(r) >> 11) * (1.0 / 9007199254740992.0);
}

/** Uniform in [lo, hi). */
static inline double check_rng_range(CheckRng *r, double lo, double hi) {
    return lo + (hi - lo) * check_rng_uniform(r);
}

/** Standard normal (Box-Muller, one value per call). */
static inline double check_rng_normal(CheckRng *r) {
    double u1 = check_rng_uniform(r);
    const double u2 = check_rng_uniform(r);
    if (u1 < 1e-300) {
        u1 = 1e-300;
    }
    return sqrt(-2.0 * log(u1)) * cos(2.0 * CHECK_PI * u2);
}

/** Uniformly distributed unit 3-vector, in double. */
static inline void check_rand_unit_vec_d(CheckRng *r, double v[3]) {
    double n;
    do {
        v[0] = check_rng_normal(r);
        v[1] = check_rng_normal(r);
        v[2] = check_rng_normal(r);
        n = sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2]);
    } while (n < 1e-6);
    v[0] /= n;
    v[1] /= n;
    v[2] /= n;
}

/** Uniformly distributed (Haar) unit quaternion with w >= 0, in double. */
static inline void check_rand_quat_d(CheckRng *r, double q[4]) {
    double n;
    int i;
    do {
        for (i = 0; i < 4; ++i) {
            q[i] = check_rng_normal(r);
        }
        n = sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3]);
    } while (n < 1e-6);
    for (i = 0; i < 4; ++i) {
        q[i] /= (q[0] < 0.0 ? -n : n);
    }
}

/** Copy a double array into a coahrs_real array (one rounding in the float build). */
static inline void check_to_real(const double *src, coahrs_real *dst, int n) {
    int i;
    for (i = 0; i < n; ++i) {
        dst[i] = (coahrs_real)src[i];
    }
}

/** Random unit 3-vector as coahrs_real. */
static inline void check_rand_unit_vec(CheckRng *r, coahrs_real v[3]) {
    double d[3];
    check_rand_unit_vec_d(r, d);
    check_to_real(d, v, 3);
}

/** Random unit quaternion (w >= 0) as coahrs_real. */
static inline void check_rand_quat(CheckRng *r, coahrs_real q[4]) {
    double d[4];
    check_rand_quat_d(r, d);
    check_to_real(d, q, 4);
}

/* ---------------------------------------------------------------------------------------------
 * Double-precision reference geometry (independent of the code under test).
 * ------------------------------------------------------------------------------------------- */

/** Row-major R(q) (sensor -> earth, v_N = R v_B) of a unit quaternion, in double. R = M_N^B(q)ᵀ. */
static inline void check_quat_to_matrix_d(const double q[4], double m[9]) {
    const double w = q[0], x = q[1], y = q[2], z = q[3];
    m[0] = 1.0 - 2.0 * (y * y + z * z);
    m[1] = 2.0 * (x * y - w * z);
    m[2] = 2.0 * (x * z + w * y);
    m[3] = 2.0 * (x * y + w * z);
    m[4] = 1.0 - 2.0 * (x * x + z * z);
    m[5] = 2.0 * (y * z - w * x);
    m[6] = 2.0 * (x * z - w * y);
    m[7] = 2.0 * (y * z + w * x);
    m[8] = 1.0 - 2.0 * (x * x + y * y);
}

/** r = M v (double). */
static inline void check_mat_vec_d(const double m[9], const double v[3], double r[3]) {
    r[0] = m[0] * v[0] + m[1] * v[1] + m[2] * v[2];
    r[1] = m[3] * v[0] + m[4] * v[1] + m[5] * v[2];
    r[2] = m[6] * v[0] + m[7] * v[1] + m[8] * v[2];
}

/** r = Mᵀ v (double). */
static inline void check_mat_t_vec_d(const double m[9], const double v[3], double r[3]) {
    r[0] = m[0] * v[0] + m[3] * v[1] + m[6] * v[2];
    r[1] = m[1] * v[0] + m[4] * v[1] + m[7] * v[2];
    r[2] = m[2] * v[0] + m[5] * v[1] + m[8] * v[2];
}

/** Hamilton product in double. */
static inline void check_quat_mul_d(const double a[4], const double b[4], double r[4]) {
    const double w = a[0] * b[0] - a[1] * b[1] - a[2] * b[2] - a[3] * b[3];
    const double x = a[0] * b[1] + a[1] * b[0] + a[2] * b[3] - a[3] * b[2];
    const double y = a[0] * b[2] - a[1] * b[3] + a[2] * b[0] + a[3] * b[1];
    const double z = a[0] * b[3] + a[1] * b[2] - a[2] * b[1] + a[3] * b[0];
    r[0] = w;
    r[1] = x;
    r[2] = y;
    r[3] = z;
}

/* q ← normalise(q ⊗ exp(½ ω dt)): eq. 1 with the rate held over dt, in double (the truth). */
static inline void check_quat_integrate_d(double q[4], const double w[3], double dt) {
    double dq[4];
    double qn[4];
    const double rv[3] = {w[0] * dt, w[1] * dt, w[2] * dt};
    const double a = sqrt(rv[0] * rv[0] + rv[1] * rv[1] + rv[2] * rv[2]);
    const double s = a > 0.0 ? sin(0.5 * a) / a : 0.5;
    double nn;
    int i;
    dq[0] = cos(0.5 * a);
    dq[1] = s * rv[0];
    dq[2] = s * rv[1];
    dq[3] = s * rv[2];
    check_quat_mul_d(q, dq, qn);
    nn = sqrt(qn[0] * qn[0] + qn[1] * qn[1] + qn[2] * qn[2] + qn[3] * qn[3]);
    for (i = 0; i < 4; ++i) {
        q[i] = qn[i] / nn;
    }
}

/** Quaternion of angle (rad) about a unit axis, in double. */
static inline void check_quat_axis_angle_d(const double axis[3], double angle, double q[4]) {
    const double s = sin(0.5 * angle);
    q[0] = cos(0.5 * angle);
    q[1] = s * axis[0];
    q[2] = s * axis[1];
    q[3] = s * axis[2];
}

/**
 * Rotation angle (rad, in [0, π]) between two attitudes given as quaternions of any precision
 * (converted to double), robust for small angles: 2 atan2(|vec(a* ⊗ b)|, |w(a* ⊗ b)|).
 * Inputs need not be exactly unit.
 */
static inline double check_quat_angle_between_d(const double a[4], const double b[4]) {
    double ac[4];
    double e[4];
    double v;
    ac[0] = a[0];
    ac[1] = -a[1];
    ac[2] = -a[2];
    ac[3] = -a[3];
    check_quat_mul_d(ac, b, e);
    v = sqrt(e[1] * e[1] + e[2] * e[2] + e[3] * e[3]);
    return 2.0 * atan2(v, fabs(e[0]));
}

/** Same as check_quat_angle_between_d for coahrs_real inputs. */
static inline double check_quat_angle_between(const coahrs_real a[4], const coahrs_real b[4]) {
    double ad[4];
    double bd[4];
    int i;
    for (i = 0; i < 4; ++i) {
        ad[i] = (double)a[i];
        bd[i] = (double)b[i];
    }
    return check_quat_angle_between_d(ad, bd);
}

/** 1 when all n values are finite. */
static inline int check_all_finite(const coahrs_real *v, int n) {
    int i;
    for (i = 0; i < n; ++i) {
        if (!isfinite(v[i])) {
            return 0;
        }
    }
    return 1;
}

/** Norm of a coahrs_real quaternion, computed in double. */
static inline double check_quat_norm_d(const coahrs_real q[4]) {
    return sqrt((double)q[0] * (double)q[0] + (double)q[1] * (double)q[1] +
                (double)q[2] * (double)q[2] + (double)q[3] * (double)q[3]);
}

#endif /* COAHRS_TEST_CHECK_H */
