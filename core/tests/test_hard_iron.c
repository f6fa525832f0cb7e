/**
 * Unit tests of the online hard-iron fit (hard_iron.h) on its own, both precisions: samples of a
 * field turned through many orientations plus a fixed offset recover that offset (adopted once,
 * as a new sphere); a change of offset restarts the fit and the new one is adopted; samples about
 * one orientation only never give an offset; a sample whose sums overflow restarts the fit and
 * leaves nothing non-finite.
 */
#include <math.h>

#include "check.h"
#include "coahrs/hard_iron.h"

#define DT 0.01
#define FIELD 0.5

/* The field [F cos 60°, 0, F sin 60°] seen by a body at a random-walking attitude, plus b and a
 * little noise. The walk is slow (about 60°/s), so that consecutive samples are like a real
 * recording's. */
typedef struct {
    CheckRng rng;
    double q[4];
    double w[3];
} Walk;

static void walk_sample(Walk *s, const double b[3], double sigma, coahrs_real m[3]) {
    const double h[3] = {FIELD * 0.5, 0.0, FIELD * 0.8660254037844386};
    double dq[4];
    double r[9];
    double angle;
    int i;
    for (i = 0; i < 3; ++i) {
        s->w[i] = 0.98 * s->w[i] + 0.2 * check_rng_normal(&s->rng);
    }
    angle = sqrt(s->w[0] * s->w[0] + s->w[1] * s->w[1] + s->w[2] * s->w[2]) * DT;
    dq[0] = cos(0.5 * angle);
    for (i = 0; i < 3; ++i) {
        dq[i + 1] = angle > 0.0 ? sin(0.5 * angle) * s->w[i] * DT / angle : 0.0;
    }
    {
        const double *a = s->q;
        double p[4];
        double n;
        p[0] = a[0] * dq[0] - a[1] * dq[1] - a[2] * dq[2] - a[3] * dq[3];
        p[1] = a[0] * dq[1] + a[1] * dq[0] + a[2] * dq[3] - a[3] * dq[2];
        p[2] = a[0] * dq[2] - a[1] * dq[3] + a[2] * dq[0] + a[3] * dq[1];
        p[3] = a[0] * dq[3] + a[1] * dq[2] - a[2] * dq[1] + a[3] * dq[0];
        n = sqrt(p[0] * p[0] + p[1] * p[1] + p[2] * p[2] + p[3] * p[3]);
        for (i = 0; i < 4; ++i) {
            s->q[i] = p[i] / n;
        }
    }
    check_quat_to_matrix_d(s->q, r);
    /* body axes: R(q)ᵀ h */
    for (i = 0; i < 3; ++i) {
        const double v = r[i] * h[0] + r[3 + i] * h[1] + r[6 + i] * h[2];
        m[i] = (coahrs_real)(v + b[i] + sigma * check_rng_normal(&s->rng));
    }
}

static Walk walk_start(uint64_t seed) {
    Walk s;
    s.rng = check_rng(seed);
    s.q[0] = 1.0;
    s.q[1] = s.q[2] = s.q[3] = 0.0;
    s.w[0] = 1.0;
    s.w[1] = -0.5;
    s.w[2] = 0.3;
    return s;
}

/* n samples; returns how many times a new sphere was adopted, *first the index of the first. */
static int feed(CoahrsHardIron *h, const CoahrsParams *p, Walk *s, long n, const double b[3], double sigma,
                long *first) {
    int adopted = 0;
    long i;
    *first = -1;
    for (i = 0; i < n; ++i) {
        coahrs_real m[3];
        walk_sample(s, b, sigma, m);
        if (coahrs_hard_iron_update(h, p, m, (coahrs_real)DT)) {
            adopted += 1;
            if (*first < 0) {
                *first = i;
            }
        }
    }
    return adopted;
}

static double offset_error(const CoahrsHardIron *h, const double b[3]) {
    double e = 0.0;
    int i;
    for (i = 0; i < 3; ++i) {
        e += ((double)h->offset[i] - b[i]) * ((double)h->offset[i] - b[i]);
    }
    return sqrt(e);
}

static void test_recovers_offset(void) {
    const CoahrsParams p = coahrs_params_extended_default;
    const double b[3] = {0.2, -0.1, 0.3};
    const double b2[3] = {-0.25, 0.15, 0.05};
    Walk s = walk_start(11);
    CoahrsHardIron h;
    long first;
    coahrs_hard_iron_reset(&h);
    CHECK_EQ_INT(feed(&h, &p, &s, 6000, b, 0.001, &first), 1); /* 60 s; one new sphere */
    check_detail("offset adopted at sample %ld, error %.3g", first, offset_error(&h, b));
    CHECK(first > 0);
    CHECK_LE(offset_error(&h, b), 0.01 * FIELD);
    CHECK_NEAR(h.radius, FIELD, 0.01 * FIELD);
    /* the offset changes: the fit restarts and adopts the new one, as a new sphere */
    CHECK(feed(&h, &p, &s, 6000, b2, 0.001, &first) >= 1);
    check_detail("new offset adopted at sample %ld, error %.3g", first, offset_error(&h, b2));
    CHECK_LE(offset_error(&h, b2), 0.01 * FIELD);
}

static void test_one_orientation_gives_nothing(void) {
    const CoahrsParams p = coahrs_params_extended_default;
    const coahrs_real m0[3] = {COAHRS_R(0.45), COAHRS_R(-0.1), COAHRS_R(0.7)};
    CheckRng r = check_rng(5);
    CoahrsHardIron h;
    long i;
    coahrs_hard_iron_reset(&h);
    for (i = 0; i < 6000; ++i) {
        coahrs_real m[3];
        int k;
        for (k = 0; k < 3; ++k) {
            m[k] = m0[k] + (coahrs_real)(0.002 * check_rng_normal(&r));
        }
        CHECK(coahrs_hard_iron_update(&h, &p, m, (coahrs_real)DT) == 0);
    }
    CHECK(h.offset[0] == COAHRS_R(0.0) && h.offset[1] == COAHRS_R(0.0) && h.offset[2] == COAHRS_R(0.0));
    CHECK(h.radius == COAHRS_R(0.0));
}

static void test_overflow_restarts(void) {
    const CoahrsParams p = coahrs_params_extended_default;
    const double b[3] = {0.2, -0.1, 0.3};
#ifdef COAHRS_USE_FLOAT
    const coahrs_real huge[3] = {COAHRS_R(2e33), COAHRS_R(0.0), COAHRS_R(0.0)};
#else
    const coahrs_real huge[3] = {COAHRS_R(1e300), COAHRS_R(0.0), COAHRS_R(0.0)};
#endif
    Walk s = walk_start(12);
    CoahrsHardIron h;
    long first;
    int i;
    coahrs_hard_iron_reset(&h);
    CHECK_EQ_INT(feed(&h, &p, &s, 6000, b, 0.001, &first), 1);
    CHECK(coahrs_hard_iron_update(&h, &p, huge, (coahrs_real)DT) == 0);
    CHECK(check_all_finite(h.sums, 15) && check_all_finite(h.offset, 3));
    for (i = 0; i < 15; ++i) {
        CHECK(h.sums[i] == COAHRS_R(0.0));
    }
    CHECK(h.radius == COAHRS_R(0.0));
    /* the adopted offset is kept until a new fit replaces it, and the fit starts again */
    CHECK_LE(offset_error(&h, b), 0.01 * FIELD);
    CHECK_EQ_INT(feed(&h, &p, &s, 6000, b, 0.001, &first), 1);
    CHECK_LE(offset_error(&h, b), 0.01 * FIELD);
}

int main(void) {
    test_recovers_offset();
    test_one_orientation_gives_nothing();
    test_overflow_restarts();
    return check_report("test_hard_iron");
}
