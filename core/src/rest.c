/* Rest detector of the extended variant (rest.h; docs/algorithm.md, "Gyro bias at rest"). */
#include "coahrs/rest.h"

#include <math.h>

#include "coahrs/quaternion.h"
#include "steps.h"

void coahrs_rest_reset(CoahrsRest *rest) {
    int i;
    for (i = 0; i < 3; ++i) {
        rest->gyr_lp[i] = COAHRS_R(0.0);
        rest->acc_lp[i] = COAHRS_R(0.0);
    }
    rest->dev[0] = COAHRS_R(0.0);
    rest->dev[1] = COAHRS_R(0.0);
    rest->weight[0] = COAHRS_R(0.0);
    rest->weight[1] = COAHRS_R(0.0);
    rest->time = COAHRS_R(0.0);
    rest->acc_norm_ref = COAHRS_R(0.0);
}

void coahrs_rest_start(CoahrsRest *rest, coahrs_real acc_norm) {
    rest->weight[0] = COAHRS_R(0.0);
    rest->weight[1] = COAHRS_R(0.0);
    coahrs_rest_gravity_if_unknown(rest, acc_norm);
}
