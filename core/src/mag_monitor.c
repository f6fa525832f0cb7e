/* Magnetic field reference and disturbance monitor of the extended variant (mag_monitor.h;
 * docs/algorithm.md, "Learned field, disturbance detection, new fields"). */
#include "coahrs/mag_monitor.h"

#include <math.h>

#include "steps.h"

void coahrs_mag_monitor_reset(CoahrsMagMonitor *m, coahrs_real dip0) {
    m->norm_ref = COAHRS_R(0.0);
    m->dip_ref = dip0;
    m->cand_norm = COAHRS_R(0.0);
    m->cand_dip = COAHRS_R(0.0);
    m->cand_time = COAHRS_R(0.0);
    m->ok_time = COAHRS_R(1e30); /* no disturbance seen yet */
    m->warm_field[0] = m->warm_field[1] = m->warm_field[2] = COAHRS_R(0.0);
}

int coahrs_mag_monitor_warm(CoahrsMagMonitor *m, int dip_from_data, const coahrs_real f_i[3], const coahrs_real h_i[3]) {
    coahrs_real f[3];
    coahrs_real h[3];
    int i;
    if (m->warm_field[0] == COAHRS_R(0.0) && m->warm_field[1] == COAHRS_R(0.0) && m->warm_field[2] == COAHRS_R(0.0)) {
        return 0;
    }
    for (i = 0; i < 3; ++i) {
        m->warm_field[i] += h_i[i];
    }
    if (dip_from_data && coahrs_vec_normalize(f_i, f) && coahrs_vec_normalize(m->warm_field, h)) {
        m->dip_ref = COAHRS_ASIN(clamp(-coahrs_vec_dot(f, h), COAHRS_R(-1.0), COAHRS_R(1.0)));
    }
    return 1;
}

void coahrs_mag_monitor_start(CoahrsMagMonitor *m, int dip_from_data, const coahrs_real f_b[3], const coahrs_real h_b[3],
                              coahrs_real mag_norm) {
    /* After a gap (the field already learned) it is kept: the gap did not change it. */
    const int relearn = m->norm_ref <= COAHRS_R(0.0);
    if (dip_from_data && relearn) {
        m->dip_ref = COAHRS_ASIN(clamp(-coahrs_vec_dot(f_b, h_b), COAHRS_R(-1.0), COAHRS_R(1.0)));
    }
    if (relearn) {
        m->norm_ref = mag_norm;
    }
}

/* A disturbed sample: a field that departs from the reference but agrees with itself for long
 * enough (its own running mean within the tolerances for mag_new_field_time) is the new local
 * field (the sensor moved), not a passing disturbance. Returns 1 when it is adopted now. */
int coahrs_mag_monitor_candidate_(CoahrsMagMonitor *m, const CoahrsParams *p, coahrs_real mag_norm, coahrs_real dip,
                                  coahrs_real dt_mag, coahrs_real k) {
    const int consistent = m->cand_time > COAHRS_R(0.0) &&
                           COAHRS_FABS(mag_norm / m->cand_norm - COAHRS_R(1.0)) <= p->mag_norm_tol &&
                           COAHRS_FABS(dip - m->cand_dip) <= p->mag_dip_tol;
    if (!consistent) {
        m->cand_norm = mag_norm;
        m->cand_dip = dip;
        m->cand_time = dt_mag;
    } else {
        m->cand_norm += k * (mag_norm - m->cand_norm);
        m->cand_dip += k * (dip - m->cand_dip);
        m->cand_time += dt_mag;
    }
    if (m->cand_time >= p->mag_new_field_time) {
        m->norm_ref = m->cand_norm;
        if (p->mag_inclination_from_data) {
            m->dip_ref = m->cand_dip;
        }
        m->cand_time = COAHRS_R(0.0);
        m->ok_time = COAHRS_R(1e30);
        return 1;
    }
    return 0;
}
