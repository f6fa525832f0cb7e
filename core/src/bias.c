/* Gyroscope bias estimate of the extended variant (bias.h; docs/algorithm.md, "Gyro bias at rest",
 * "Gyro bias in motion, and the bias bound"). */
#include "coahrs/bias.h"

#include <math.h>

#include "steps.h"

void coahrs_bias_reset(CoahrsBias *bias) {
    bias->gyr[0] = COAHRS_R(0.0);
    bias->gyr[1] = COAHRS_R(0.0);
    bias->gyr[2] = COAHRS_R(0.0);
    bias->rested = COAHRS_R(0.0);
}

void coahrs_bias_learn_at_rest(CoahrsBias *bias, const CoahrsParams *p, const coahrs_real rate_lp[3], coahrs_real k) {
    int i;
    for (i = 0; i < 3; ++i) {
        bias->gyr[i] = clamp(bias->gyr[i] + k * (rate_lp[i] - bias->gyr[i]), -p->bias_max, p->bias_max);
    }
}
