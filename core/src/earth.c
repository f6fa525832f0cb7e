/* The earth frame: its reference directions (eq. 16) and setting the heading from a field in it.
 * Both variants use them outside the per-sample path (initialisation, learning θ, the first
 * field after a start from gravity alone), so they are not inline. */
#include <math.h>

#include "steps.h"

/* Eq. 16 and the specific-force "up" vector, for the chosen earth frame. */
void coahrs_reference_vectors_(CoahrsFrame frame, coahrs_real inclination, coahrs_real acc_ref[3],
                               coahrs_real mag_ref[3]) {
    const coahrs_real c = COAHRS_COS(inclination);
    const coahrs_real s = COAHRS_SIN(inclination);
    if (frame == COAHRS_FRAME_ENU) {
        acc_ref[0] = COAHRS_R(0.0);
        acc_ref[1] = COAHRS_R(0.0);
        acc_ref[2] = COAHRS_R(1.0);
        mag_ref[0] = COAHRS_R(0.0);
        mag_ref[1] = c;
        mag_ref[2] = -s;
    } else {
        acc_ref[0] = COAHRS_R(0.0);
        acc_ref[1] = COAHRS_R(0.0);
        acc_ref[2] = COAHRS_R(-1.0);
        mag_ref[0] = c;
        mag_ref[1] = COAHRS_R(0.0);
        mag_ref[2] = s;
    }
}

/* Sets the heading from the field: q ← r ⊗ q with r the whole rotation about the earth vertical
 * that turns the horizontal part of the field through q, R(q) mag, onto north (mag in body axes,
 * any norm). Leaves the tilt as it is. For an attitude whose heading is not known (see
 * CoahrsState.heading_pending). */
void coahrs_set_heading_(const CoahrsObserver *obs, const coahrs_real mag[3], coahrs_real q[4]) {
    coahrs_real m_e[3];
    coahrs_real e;
    coahrs_quat_rotate(q, mag, m_e);
    e = heading_error(obs, m_e);
    {
        /* [cos(ψ/2), 0, 0, −sin(ψ/2)]: ψ ∈ (−π, π], so the cosine is the non-negative root. */
        const coahrs_real r[4] = {COAHRS_SQRT(COAHRS_R(1.0) - e * e), COAHRS_R(0.0), COAHRS_R(0.0), e};
        coahrs_quat_mul(r, q, q);
        (void)coahrs_quat_normalize(q);
    }
}
