/**
 * Unit tests of the magnetic field reference and disturbance monitor (mag_monitor.h) on its own,
 * both precisions: the first field sets the reference; a steady field is trusted; a change of norm
 * or of dip beyond its tolerance is flagged disturbed (heading at mag_disturbed_gain, or not at
 * all with gain 0); after a disturbance the field is trusted again only after mag_recover_time; a
 * lasting, self-consistent new field becomes the reference after mag_new_field_time (and not
 * before); a new hard-iron offset makes it learn the field again; the dip of a field.
 */
#include <math.h>

#include "check.h"
#include "coahrs/mag_monitor.h"

#define DT 0.01

typedef struct {
    int use;
    int trusted;
    coahrs_real scale;
    uint32_t flags;
} Verdict;

static Verdict step(CoahrsMagMonitor *m, const CoahrsParams *p, double norm, double dip) {
    const coahrs_real k = COAHRS_R(1.0) - COAHRS_EXP(-(coahrs_real)DT / p->mag_ref_tau);
    Verdict v;
    v.flags = 0;
    v.use = coahrs_mag_monitor_update(m, p, (coahrs_real)norm, (coahrs_real)dip, (coahrs_real)DT, k, &v.flags,
                                      &v.trusted, &v.scale, 0);
    return v;
}

/* n samples of one field; returns how many were trusted. */
static long steps(CoahrsMagMonitor *m, const CoahrsParams *p, long n, double norm, double dip, Verdict *last) {
    long trusted = 0;
    long i;
    for (i = 0; i < n; ++i) {
        *last = step(m, p, norm, dip);
        trusted += last->trusted;
    }
    return trusted;
}

static void test_reference_and_disturbance(void) {
    CoahrsParams p = coahrs_params_extended_default;
    const double dip = 60.0 * CHECK_DEG;
    CoahrsMagMonitor m;
    Verdict v;
    coahrs_mag_monitor_reset(&m, p.mag_inclination);
    CHECK(m.norm_ref == COAHRS_R(0.0));
    /* first field: the reference; steady: trusted, full gain, no flag */
    v = step(&m, &p, 0.5, dip);
    CHECK_NEAR(m.norm_ref, 0.5, 1e-7);
    CHECK_NEAR(m.dip_ref, dip, 1e-6);
    CHECK(v.use && v.trusted && v.scale == COAHRS_R(1.0) && v.flags == 0u);
    CHECK_EQ_INT(steps(&m, &p, 100, 0.5, dip, &v), 100);
    /* norm +50 % (tolerance 25 %): disturbed, heading at the disturbed gain, not trusted */
    v = step(&m, &p, 0.75, dip);
    CHECK(v.flags == (uint32_t)COAHRS_FLAG_MAG_DISTURBED);
    CHECK(v.use && !v.trusted && v.scale == p.mag_disturbed_gain);
    /* a dip 30° off (tolerance 24.5°) */
    (void)steps(&m, &p, 1000, 0.5, dip, &v);
    v = step(&m, &p, 0.5, dip - 30.0 * CHECK_DEG);
    CHECK(v.flags & COAHRS_FLAG_MAG_DISTURBED);
    /* with a disturbed gain of 0 the heading is not corrected at all */
    p.mag_disturbed_gain = COAHRS_R(0.0);
    v = step(&m, &p, 0.75, dip);
    CHECK(!v.use && !v.trusted);
    /* back to the reference: still disturbed for mag_recover_time, then trusted */
    {
        const long n_rec = (long)ceil((double)p.mag_recover_time / DT);
        long first = -1;
        long i;
        for (i = 0; i < 2 * n_rec; ++i) {
            v = step(&m, &p, 0.5, dip);
            if (v.trusted && first < 0) {
                first = i;
            }
            if (!v.trusted) {
                CHECK(v.flags & COAHRS_FLAG_MAG_DISTURBED);
            }
        }
        CHECK_MSG(first >= n_rec - 2 && first <= n_rec + 1, "trusted again at sample %ld, expected about %ld", first,
                  n_rec);
    }
    /* without rejection nothing is ever disturbed */
    p.mag_rejection = 0;
    v = step(&m, &p, 5.0, -dip);
    CHECK(v.trusted && v.flags == 0u);
}

static void test_new_field(void) {
    const CoahrsParams p = coahrs_params_extended_default;
    const double dip = 60.0 * CHECK_DEG;
    const long n_new = (long)ceil((double)p.mag_new_field_time / DT);
    CoahrsMagMonitor m;
    Verdict v;
    long i;
    long adopted = -1;
    coahrs_mag_monitor_reset(&m, p.mag_inclination);
    (void)steps(&m, &p, 500, 0.5, dip, &v);
    /* the sensor moved: a field of 0.8, dip 40°, steady */
    for (i = 0; i < n_new + 10; ++i) {
        v = step(&m, &p, 0.8, 40.0 * CHECK_DEG);
        if (v.flags & COAHRS_FLAG_MAG_NEW_FIELD) {
            CHECK(adopted < 0); /* once */
            adopted = i;
            CHECK(v.use && v.trusted);
        } else if (adopted < 0) {
            CHECK(v.flags & COAHRS_FLAG_MAG_DISTURBED);
        }
    }
    CHECK_MSG(adopted >= n_new - 2 && adopted <= n_new + 1, "new field at sample %ld, expected about %ld", adopted,
              n_new);
    CHECK_NEAR(m.norm_ref, 0.8, 1e-5);
    CHECK_NEAR(m.dip_ref, 40.0 * CHECK_DEG, 1e-5);
    CHECK(v.trusted && v.flags == 0u);
    /* a disturbance that does not agree with itself never becomes the reference */
    coahrs_mag_monitor_reset(&m, p.mag_inclination);
    (void)steps(&m, &p, 500, 0.5, dip, &v);
    for (i = 0; i < 3 * n_new; ++i) {
        v = step(&m, &p, (i % 2) ? 0.8 : 1.5, dip);
        CHECK(!(v.flags & COAHRS_FLAG_MAG_NEW_FIELD));
    }
    CHECK_NEAR(m.norm_ref, 0.5, 1e-5);
}

static void test_forget_start_and_dip(void) {
    const CoahrsParams p = coahrs_params_extended_default;
    CoahrsMagMonitor m;
    Verdict v;
    coahrs_mag_monitor_reset(&m, p.mag_inclination);
    (void)steps(&m, &p, 10, 0.5, 1.0, &v);
    coahrs_mag_monitor_forget(&m);
    v = step(&m, &p, 2.0, 0.5); /* learned again: no disturbance */
    CHECK(v.trusted && v.flags == 0u);
    CHECK_NEAR(m.norm_ref, 2.0, 1e-6);
    /* initialisation: from the sample, unless a field is known */
    {
        const coahrs_real f_b[3] = {COAHRS_R(0.0), COAHRS_R(0.0), COAHRS_R(-1.0)};
        const coahrs_real h_b[3] = {COAHRS_R(0.5), COAHRS_R(0.0), COAHRS_R(0.8660254037844386)};
        coahrs_mag_monitor_reset(&m, COAHRS_R(0.0));
        coahrs_mag_monitor_start(&m, 1, f_b, h_b, COAHRS_R(0.4));
        CHECK_NEAR(m.dip_ref, 60.0 * CHECK_DEG, 1e-6);
        CHECK_NEAR(m.norm_ref, 0.4, 1e-7);
        coahrs_mag_monitor_start(&m, 1, f_b, f_b, COAHRS_R(0.9)); /* after a gap: kept */
        CHECK_NEAR(m.norm_ref, 0.4, 1e-7);
        CHECK_NEAR(m.dip_ref, 60.0 * CHECK_DEG, 1e-6);
    }
    /* dip of a field 0.5·[cos 60°, 0, sin 60°] in NED (up = −ẑ) */
    {
        const coahrs_real up[3] = {COAHRS_R(0.0), COAHRS_R(0.0), COAHRS_R(-1.0)};
        const coahrs_real m_e[3] = {COAHRS_R(0.25), COAHRS_R(0.0), COAHRS_R(0.4330127018922193)};
        CHECK_NEAR(coahrs_mag_dip(up, m_e, COAHRS_R(0.5)), 60.0 * CHECK_DEG, CHECK_TOL(1e-12, 1e-5));
        CHECK_NEAR(coahrs_mag_dip(up, m_e, COAHRS_R(0.1)), 90.0 * CHECK_DEG, 1e-6); /* clipped */
    }
}

int main(void) {
    test_reference_and_disturbance();
    test_new_field();
    test_forget_start_and_dip();
    return check_report("test_mag_monitor");
}
