/* C driver of the core for profilers (valgrind --tool=callgrind, perf) and timings: calls of
 * coahrs_observer_update_batch_bias over a recording, no Python.
 *
 *   cc -std=c99 -O3 -DNDEBUG -fno-math-errno -Icore/include bench/profile_driver.c CORE_SOURCES -lm -o driver
 *   valgrind --tool=callgrind --toggle-collect=coahrs_observer_update_batch_bias \
 *       ./driver DATA.bin RATE_HZ VARIANT(0 paper, 1 extended) MAG(0 6D, 1 9D) [REPEATS]
 *
 * (CORE_SOURCES: every .c file of core/src.) DATA.bin: N x 9 float64 values, row-major: gyr (rad/s), acc, mag. The instructions of the batch
 * call divided by N are the instructions per sample (bench/README.md, "The core by concept").
 * With REPEATS > 1 the recording is run that many times (a fresh observer each) and the fastest
 * run's ns/sample is printed (wall clock: other work on the machine slows a run down). */
#define _POSIX_C_SOURCE 199309L
#include <stdio.h>
#include <stdlib.h>
#include <time.h>

#include "coahrs/observer.h"

int main(int argc, char **argv) {
    FILE *f;
    long bytes;
    size_t n;
    size_t k;
    int i;
    double *x;
    coahrs_real *gyr;
    coahrs_real *acc;
    coahrs_real *mag;
    coahrs_real *quat;
    coahrs_real *bias;
    uint32_t *flags;
    CoahrsParams p;
    CoahrsObserver obs;
    long repeats;
    long r;
    double best = -1.0;
    if (argc < 5) {
        fprintf(stderr, "usage: %s DATA.bin RATE_HZ VARIANT MAG [REPEATS]\n", argv[0]);
        return 2;
    }
    f = fopen(argv[1], "rb");
    if (f == NULL) {
        perror(argv[1]);
        return 2;
    }
    fseek(f, 0, SEEK_END);
    bytes = ftell(f);
    fseek(f, 0, SEEK_SET);
    n = (size_t)bytes / (9 * sizeof(double));
    x = malloc(n * 9 * sizeof(double));
    gyr = malloc(n * 3 * sizeof(coahrs_real));
    acc = malloc(n * 3 * sizeof(coahrs_real));
    mag = malloc(n * 3 * sizeof(coahrs_real));
    quat = malloc(n * 4 * sizeof(coahrs_real));
    bias = malloc(n * 3 * sizeof(coahrs_real));
    flags = malloc(n * sizeof(uint32_t));
    if (!x || !gyr || !acc || !mag || !quat || !bias || !flags || fread(x, sizeof(double), n * 9, f) != n * 9) {
        fprintf(stderr, "%s: cannot read\n", argv[1]);
        return 2;
    }
    fclose(f);
    for (k = 0; k < n; ++k) {
        for (i = 0; i < 3; ++i) {
            gyr[3 * k + (size_t)i] = (coahrs_real)x[9 * k + (size_t)i];
            acc[3 * k + (size_t)i] = (coahrs_real)x[9 * k + 3 + (size_t)i];
            mag[3 * k + (size_t)i] = (coahrs_real)x[9 * k + 6 + (size_t)i];
        }
    }
    p = atoi(argv[3]) ? coahrs_params_extended_default : coahrs_params_default;
    repeats = argc > 5 ? atol(argv[5]) : 1;
    for (r = 0; r < (repeats > 0 ? repeats : 1); ++r) {
        struct timespec t0;
        struct timespec t1;
        double ns;
        if (coahrs_observer_init(&obs, &p) != COAHRS_OK) {
            fprintf(stderr, "coahrs_observer_init failed\n");
            return 2;
        }
        clock_gettime(CLOCK_MONOTONIC, &t0);
        coahrs_observer_update_batch_bias(&obs, gyr, acc, atoi(argv[4]) ? mag : NULL, NULL,
                                          (coahrs_real)(1.0 / atof(argv[2])), n, quat, flags, bias);
        clock_gettime(CLOCK_MONOTONIC, &t1);
        ns = ((double)(t1.tv_sec - t0.tv_sec) * 1e9 + (double)(t1.tv_nsec - t0.tv_nsec)) / (double)n;
        if (best < 0.0 || ns < best) {
            best = ns;
        }
    }
    printf("samples %lu quat_last %.17g %.17g %.17g %.17g", (unsigned long)n, (double)obs.state.quat[0],
           (double)obs.state.quat[1], (double)obs.state.quat[2], (double)obs.state.quat[3]);
    if (repeats > 1) {
        printf(" best_ns_per_sample %.2f", best);
    }
    printf("\n");
    free(x);
    free(gyr);
    free(acc);
    free(mag);
    free(quat);
    free(bias);
    free(flags);
    return 0;
}
