/* Scalar floating-point costs of this machine, for the floor printed by bench/speed.py.
 *
 *   cc -std=c99 -O2 -fno-tree-vectorize -fno-tree-slp-vectorize bench/flop_peak.c -lm -o flop_peak
 *   ./flop_peak [float]
 *
 * Prints one line "NAME THROUGHPUT_NS LATENCY_NS" per operation, in double (or float) precision:
 * add/mul (mean of the two), div, sqrt (the hardware instructions), and the libm calls the core
 * makes (exp, tan, atan2, sin, cos, asin) on arguments like the observer's (small angles, unit
 * ratios). Throughput: many independent chains (the best the core's units can do); latency: one
 * dependent chain (what a strictly sequential recursion, such as a filter's state update, waits).
 * Scalar on purpose: the observer's arithmetic is scalar (3- and 4-vectors, a recursion over time).
 */
#define _POSIX_C_SOURCE 199309L
#include <math.h>
#include <stdio.h>
#include <string.h>
#include <time.h>

#ifdef PEAK_FLOAT
typedef float real;
#define SQRT sqrtf
#define EXP expf
#define TAN tanf
#define ATAN2 atan2f
#define SIN sinf
#define COS cosf
#define ASIN asinf
#else
typedef double real;
#define SQRT sqrt
#define EXP exp
#define TAN tan
#define ATAN2 atan2
#define SIN sin
#define COS cos
#define ASIN asin
#endif

#define CHAINS 12
#define ARGS 1024

static double now(void) {
    struct timespec t;
    clock_gettime(CLOCK_MONOTONIC, &t);
    return (double)t.tv_sec + 1e-9 * (double)t.tv_nsec;
}

static volatile real sink;

/* Best of 5 runs of n iterations, in ns per iteration. */
#define TIME_IT(ns_out, n, body)                                     \
    do {                                                             \
        double best_ = 1e30;                                         \
        int rep_;                                                    \
        for (rep_ = 0; rep_ < 5; ++rep_) {                           \
            const double t0_ = now();                                \
            long i_;                                                 \
            for (i_ = 0; i_ < (n); ++i_) {                           \
                body;                                                \
            }                                                        \
            const double t_ = (now() - t0_) / (double)(n) * 1e9;     \
            if (t_ < best_) {                                        \
                best_ = t_;                                          \
            }                                                        \
        }                                                            \
        (ns_out) = best_;                                            \
    } while (0)

int main(void) {
    const long n = 4000000;
    real x[CHAINS];
    real args_small[ARGS];
    real args_unit[ARGS];
    real args_y[ARGS];
    volatile real vm = (real)0.9999999, va = (real)1e-7, vd = (real)1.0000001, vc = (real)0.5;
    const real m = vm, a = va, d = vd, c = vc;
    double t_add_thr, t_mul_thr, t_div_thr, t_sqrt_thr, t_add_lat, t_mul_lat, t_div_lat, t_sqrt_lat;
    double t_call;
    int k;
    for (k = 0; k < ARGS; ++k) {
        args_small[k] = (real)(1e-4 + 1e-3 * (double)(k % 97) / 97.0); /* 0.5·|ω|·dt, π·fc·dt, dt/τ */
        args_unit[k] = (real)(-0.99 + 1.98 * (double)((k * 37) % ARGS) / ARGS); /* sine of a dip angle */
        args_y[k] = (real)(-1.0 + 2.0 * (double)((k * 53) % ARGS) / ARGS);
    }

#define RESET_CHAINS()                                    \
    for (k = 0; k < CHAINS; ++k) {                        \
        x[k] = (real)(1.0 + 0.01 * k);                    \
    }
#define SINK_CHAINS()                                     \
    for (k = 0; k < CHAINS; ++k) {                        \
        sink = x[k];                                      \
    }
#define ALL_CHAINS(op)                                                                              \
    x[0] = op(x[0]); x[1] = op(x[1]); x[2] = op(x[2]); x[3] = op(x[3]); x[4] = op(x[4]);             \
    x[5] = op(x[5]); x[6] = op(x[6]); x[7] = op(x[7]); x[8] = op(x[8]); x[9] = op(x[9]);             \
    x[10] = op(x[10]); x[11] = op(x[11])
#define OP_ADD(v) ((v) + a)
#define OP_MUL(v) ((v) * m)
#define OP_DIV(v) ((v) / d)
#define OP_SQRT(v) SQRT(v)

    RESET_CHAINS();
    TIME_IT(t_add_thr, n, ALL_CHAINS(OP_ADD));
    SINK_CHAINS();
    RESET_CHAINS();
    TIME_IT(t_mul_thr, n, ALL_CHAINS(OP_MUL));
    SINK_CHAINS();
    RESET_CHAINS();
    TIME_IT(t_div_thr, n, ALL_CHAINS(OP_DIV));
    SINK_CHAINS();
    RESET_CHAINS();
    TIME_IT(t_sqrt_thr, n, ALL_CHAINS(OP_SQRT));
    SINK_CHAINS();
    t_add_thr /= CHAINS;
    t_mul_thr /= CHAINS;
    t_div_thr /= CHAINS;
    t_sqrt_thr /= CHAINS;

    RESET_CHAINS();
    TIME_IT(t_add_lat, n, x[0] = OP_ADD(x[0]));
    TIME_IT(t_mul_lat, n, x[0] = OP_MUL(x[0]));
    TIME_IT(t_div_lat, n, x[0] = OP_DIV(x[0]));
    TIME_IT(t_sqrt_lat, n, x[0] = OP_SQRT(x[0]));
    SINK_CHAINS();
    printf("addmul %.4f %.4f\n", 0.5 * (t_add_thr + t_mul_thr), 0.5 * (t_add_lat + t_mul_lat));
    printf("div %.4f %.4f\n", t_div_thr, t_div_lat);
    printf("sqrt %.4f %.4f\n", t_sqrt_thr, t_sqrt_lat);

    /* libm: independent calls over an argument table (throughput), and chained through the
     * result (latency: the next argument depends on this result, as in the observer). */
    {
        real s = 0;
        const long nc = 1000000;
#define CALL_THR(name, expr)                                         \
        TIME_IT(t_call, nc, s += (expr));                            \
        sink = s;                                                    \
        printf("%s %.4f", name, t_call);
#define CALL_LAT(expr)                                               \
        s = 0;                                                       \
        TIME_IT(t_call, nc, s = (expr));                             \
        sink = s;                                                    \
        printf(" %.4f\n", t_call);
        CALL_THR("exp", EXP(-args_small[i_ & (ARGS - 1)]));
        CALL_LAT(EXP(-args_small[i_ & (ARGS - 1)] - s * (real)1e-30));
        CALL_THR("tan", TAN(args_small[i_ & (ARGS - 1)]));
        CALL_LAT(TAN(args_small[i_ & (ARGS - 1)] + s * (real)1e-30));
        CALL_THR("atan2", ATAN2(args_y[i_ & (ARGS - 1)], c));
        CALL_LAT(ATAN2(args_y[i_ & (ARGS - 1)] + s * (real)1e-30, c));
        CALL_THR("sin", SIN(args_small[i_ & (ARGS - 1)]));
        CALL_LAT(SIN(args_small[i_ & (ARGS - 1)] + s * (real)1e-30));
        CALL_THR("cos", COS(args_small[i_ & (ARGS - 1)]));
        CALL_LAT(COS(args_small[i_ & (ARGS - 1)] + s * (real)1e-30));
        CALL_THR("asin", ASIN(args_unit[i_ & (ARGS - 1)]));
        CALL_LAT(ASIN(args_unit[i_ & (ARGS - 1)] + s * (real)1e-30));
    }
    return 0;
}
