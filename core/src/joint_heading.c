/* The heading offset through a joint (joint_heading.h); twin: python/coahrs/reference_joint.py. */
#include "coahrs/joint_heading.h"

#include <math.h>

#include "coahrs/quaternion.h"

#define JH_PI COAHRS_R(3.141592653589793)
#define JH_TWO_PI COAHRS_R(6.283185307179586)
#define JH_DEG (JH_PI / COAHRS_R(180.0))
/* The 2-DoF cost is searched every 360/JH_GRID degrees, then refined by Newton steps. */
#define JH_GRID 72
/* A hinge's sign evidence counts once the window holds a tilt worth it: a mean a_z² of 0.003 over a
 * tenth of it, as an axis 10° from horizontal for that long (0.1 sin² 10° ≈ 0.003). */
#define JH_SIGN_MIN_TILT2 COAHRS_R(0.003)

const CoahrsJointParams coahrs_joint_params_default = {
    COAHRS_JOINT_HINGE,
    {COAHRS_R(0.0), COAHRS_R(0.0), COAHRS_R(1.0)},
    {COAHRS_R(0.0), COAHRS_R(0.0), COAHRS_R(1.0)},
    COAHRS_R(1.5707963267948966),
    COAHRS_R(0.03490658503988659),    /* constraint_sigma 2° */
    COAHRS_R(1.0),                    /* constraint_corr_time */
    COAHRS_R(0.017453292519943295),   /* heading_noise 1°/√s */
    COAHRS_R(0.00017453292519943296), /* rate_noise 0.01°/s/√s */
    COAHRS_R(0.17453292519943295),    /* rate_max 10°/s */
    COAHRS_R(0.017453292519943295),   /* initial_rate_sigma 1°/s */
    COAHRS_R(10.0),                   /* acquire_tau */
    COAHRS_R(2.0),                    /* acquire_min_time */
    COAHRS_R(0.5),                    /* acquire_period */
    COAHRS_R(0.25),                   /* acquire_ratio */
    COAHRS_R(0.2617993877991494),     /* acquire_min_step 15° */
    COAHRS_R(0.17453292519943295),    /* mag_sigma 10° */
    COAHRS_R(1.0),                    /* mag_corr_time */
    COAHRS_R(1.0),                    /* residual_tau */
    COAHRS_R(0.06981317007977318),    /* residual_limit 4° */
    COAHRS_R(1e-3),                   /* min_weight */
    0,                                /* estimate_axes */
    COAHRS_R(60.0),                   /* axes_window_tau */
    COAHRS_R(0.017453292519943295),   /* axes_ready_sigma 1° */
};

static CoahrsParamCheck check_fail(const char *name, double min, double max, double value) {
    CoahrsParamCheck c;
    c.status = COAHRS_ERR_PARAM;
    c.name = name;
    c.min = min;
    c.max = max;
    c.value = value;
    return c;
}

static CoahrsParamCheck check_ranges(const CoahrsJointParams *p);

CoahrsParamCheck coahrs_joint_params_check(const CoahrsJointParams *p) {
    if (p == NULL) {
        CoahrsParamCheck c = check_fail("params", 0.0, 0.0, 0.0);
        c.status = COAHRS_ERR_NULL;
        return c;
    }
    return check_ranges(p);
}

static CoahrsParamCheck check_ranges(const CoahrsJointParams *p) {
    const double inf = (double)COAHRS_REAL_MAX;
    const double pi = (double)JH_PI; /* π in the build's precision: (float)π is allowed as π */
    const CoahrsParamRange r[] = {
        {"axis_angle", (double)p->axis_angle, 0.0, pi, 0},
        {"constraint_sigma", (double)p->constraint_sigma, 0.0, inf, 1},
        {"constraint_corr_time", (double)p->constraint_corr_time, 0.0, inf, 1},
        {"heading_noise", (double)p->heading_noise, 0.0, inf, 0},
        {"rate_noise", (double)p->rate_noise, 0.0, inf, 0},
        {"rate_max", (double)p->rate_max, 0.0, inf, 0},
        {"initial_rate_sigma", (double)p->initial_rate_sigma, 0.0, inf, 0},
        {"acquire_tau", (double)p->acquire_tau, 0.0, inf, 1},
        {"acquire_min_time", (double)p->acquire_min_time, 0.0, inf, 1},
        {"acquire_period", (double)p->acquire_period, 0.0, inf, 1},
        {"acquire_ratio", (double)p->acquire_ratio, 0.0, 1.0, 1},
        {"acquire_min_step", (double)p->acquire_min_step, 0.0, pi, 0},
        {"mag_sigma", (double)p->mag_sigma, 0.0, inf, 1},
        {"mag_corr_time", (double)p->mag_corr_time, 0.0, inf, 1},
        {"residual_tau", (double)p->residual_tau, 0.0, inf, 1},
        {"residual_limit", (double)p->residual_limit, 0.0, inf, 1},
        {"min_weight", (double)p->min_weight, 0.0, 0.999999, 0},
        {"axes_window_tau", (double)p->axes_window_tau, 0.0, inf, 1},
        {"axes_ready_sigma", (double)p->axes_ready_sigma, 0.0, inf, 1},
    };
    int k, type;
    if (p == NULL) {
        return check_fail("params", 0.0, 0.0, 0.0);
    }
    /* through an int: with short enums (arm-none-eabi) the enum is unsigned, type < 0 always false */
    type = (int)p->type;
    if (type < (int)COAHRS_JOINT_HINGE || type > (int)COAHRS_JOINT_BALL) {
        return check_fail("type", 0.0, 2.0, (double)type);
    }
    /* a ball joint has no axes to estimate */
    if (p->estimate_axes != 0 && (p->estimate_axes != 1 || type == (int)COAHRS_JOINT_BALL)) {
        return check_fail("estimate_axes", 0.0, type == (int)COAHRS_JOINT_BALL ? 0.0 : 1.0, (double)p->estimate_axes);
    }
    for (k = 0; k < 2; ++k) {
        const coahrs_real *a = k == 0 ? p->parent_axis : p->child_axis;
        coahrs_real n2 = a[0] * a[0] + a[1] * a[1] + a[2] * a[2];
        if (!(n2 > COAHRS_R(0.0)) || !(n2 <= COAHRS_REAL_MAX)) {
            return check_fail(k == 0 ? "parent_axis" : "child_axis", 0.0, inf, (double)n2);
        }
    }
    return coahrs_check_ranges(r, sizeof r / sizeof r[0]);
}

static coahrs_real wrap(coahrs_real x) {
    return x - JH_TWO_PI * COAHRS_FLOOR((x + JH_PI) / JH_TWO_PI);
}

int coahrs_joint_heading_init(CoahrsJointHeading *jh, const CoahrsJointParams *params) {
    const CoahrsJointParams *p = params != NULL ? params : &coahrs_joint_params_default;
    int k, i;
    if (jh == NULL) {
        return COAHRS_ERR_NULL;
    }
    if (coahrs_joint_params_check(p).status != COAHRS_OK) {
        return COAHRS_ERR_PARAM;
    }
    jh->params = *p;
    for (k = 0; k < 2; ++k) {
        const coahrs_real *a = k == 0 ? p->parent_axis : p->child_axis;
        coahrs_real *u = k == 0 ? jh->coeffs.parent_axis : jh->coeffs.child_axis;
        coahrs_real n = COAHRS_SQRT(a[0] * a[0] + a[1] * a[1] + a[2] * a[2]);
        for (i = 0; i < 3; ++i) {
            u[i] = a[i] / n;
        }
    }
    jh->coeffs.cos_angle = COAHRS_COS(p->axis_angle);
    jh->coeffs.angle = COAHRS_ACOS(jh->coeffs.cos_angle);
    coahrs_joint_heading_reset(jh);
    return COAHRS_OK;
}

void coahrs_joint_heading_restart(CoahrsJointHeading *jh) {
    CoahrsJointState *s = &jh->state;
    int i;
    s->delta = COAHRS_R(0.0);
    s->rate = COAHRS_R(0.0);
    s->p00 = JH_PI * JH_PI;
    s->p01 = COAHRS_R(0.0);
    s->p11 = jh->params.initial_rate_sigma * jh->params.initial_rate_sigma;
    for (i = 0; i < 6; ++i) {
        s->cost[i] = COAHRS_R(0.0);
    }
    s->cost_weight = COAHRS_R(0.0);
    s->acquire_elapsed = COAHRS_R(0.0);
    s->residual = COAHRS_R(0.0);
    s->settled_time = COAHRS_R(0.0);
    s->initialised = 0;
    s->acquired = 0;
}

void coahrs_joint_heading_reset(CoahrsJointHeading *jh) {
    CoahrsJointState *s = &jh->state;
    int i;
    coahrs_joint_heading_restart(jh);
    s->sign_evidence = COAHRS_R(0.0);
    s->sign_weight = COAHRS_R(0.0);
    s->child_sign = COAHRS_R(1.0);
    for (i = 0; i < 3; ++i) {
        s->parent_axis[i] = jh->coeffs.parent_axis[i];
        s->child_axis[i] = jh->coeffs.child_axis[i];
    }
    s->cos_angle = jh->coeffs.cos_angle;
    s->angle = jh->coeffs.angle;
    s->axes_known = jh->params.estimate_axes ? 0 : 1;
}

int coahrs_joint_heading_set_axes(CoahrsJointHeading *jh, const coahrs_real parent_axis[3],
                                  const coahrs_real child_axis[3], coahrs_real axis_angle) {
    coahrs_real u[2][3];
    int k, i;
    if (jh == NULL || parent_axis == NULL || child_axis == NULL) {
        return COAHRS_ERR_NULL;
    }
    if (jh->params.type == COAHRS_JOINT_2DOF && !(axis_angle >= COAHRS_R(0.0) && axis_angle <= JH_PI)) {
        return COAHRS_ERR_ARGUMENT;
    }
    for (k = 0; k < 2; ++k) {
        const coahrs_real *a = k == 0 ? parent_axis : child_axis;
        const coahrs_real n2 = a[0] * a[0] + a[1] * a[1] + a[2] * a[2];
        coahrs_real n;
        if (!(n2 > COAHRS_R(0.0)) || !(n2 <= COAHRS_REAL_MAX)) {
            return COAHRS_ERR_ARGUMENT;
        }
        n = COAHRS_SQRT(n2);
        for (i = 0; i < 3; ++i) {
            u[k][i] = a[i] / n;
        }
    }
    for (i = 0; i < 3; ++i) {
        jh->state.parent_axis[i] = u[0][i];
        jh->state.child_axis[i] = u[1][i];
    }
    if (jh->params.type == COAHRS_JOINT_2DOF) {
        jh->state.cos_angle = COAHRS_COS(axis_angle);
        jh->state.angle = COAHRS_ACOS(jh->state.cos_angle);
    }
    jh->state.axes_known = 1;
    return COAHRS_OK;
}

/* δ known now (the 2-DoF window's minimum, or a caller's estimate): δ̇ restarts at 0 with its prior;
 * the residual low-passed before belonged to another δ, and the settling starts again. */
static void acquire_at(CoahrsJointHeading *jh, coahrs_real delta, coahrs_real variance) {
    CoahrsJointState *s = &jh->state;
    s->delta = delta;
    s->rate = COAHRS_R(0.0);
    s->p00 = variance;
    s->p01 = COAHRS_R(0.0);
    s->p11 = jh->params.initial_rate_sigma * jh->params.initial_rate_sigma;
    s->residual = COAHRS_R(0.0);
    s->settled_time = COAHRS_R(0.0);
    s->initialised = 1;
    s->acquired = 1;
}

int coahrs_joint_heading_set_delta(CoahrsJointHeading *jh, coahrs_real delta, coahrs_real sigma) {
    if (jh == NULL) {
        return COAHRS_ERR_NULL;
    }
    if (!(delta - delta == COAHRS_R(0.0)) || !(sigma > COAHRS_R(0.0) && sigma <= COAHRS_REAL_MAX)) {
        return COAHRS_ERR_ARGUMENT;
    }
    acquire_at(jh, wrap(delta), sigma * sigma);
    return COAHRS_OK;
}

/* Kalman prediction of (δ, δ̇): F = [[1, dt], [0, 1]], Q = diag(heading_noise², rate_noise²) dt. */
static void predict(CoahrsJointHeading *jh, coahrs_real dt) {
    CoahrsJointState *s = &jh->state;
    const CoahrsJointParams *p = &jh->params;
    coahrs_real p00, p01, p11;
    s->delta = wrap(s->delta + s->rate * dt);
    p00 = s->p00 + dt * (COAHRS_R(2.0) * s->p01 + dt * s->p11) + p->heading_noise * p->heading_noise * dt;
    p01 = s->p01 + dt * s->p11;
    p11 = s->p11 + p->rate_noise * p->rate_noise * dt;
    s->p00 = p00;
    s->p01 = p01;
    s->p11 = p11;
}

/* One scalar measurement: innovation z − h(x), ∂h/∂δ = h, ∂h/∂δ̇ = 0. */
static void measure(CoahrsJointHeading *jh, coahrs_real innovation, coahrs_real h, coahrs_real variance) {
    CoahrsJointState *s = &jh->state;
    const coahrs_real rmax = jh->params.rate_max;
    const coahrs_real sv = h * h * s->p00 + variance;
    const coahrs_real k0 = s->p00 * h / sv;
    const coahrs_real k1 = s->p01 * h / sv;
    coahrs_real rate, p00, p01, p11;
    s->delta = wrap(s->delta + k0 * innovation);
    rate = s->rate + k1 * innovation;
    s->rate = rate > rmax ? rmax : (rate < -rmax ? -rmax : rate);
    p00 = (COAHRS_R(1.0) - k0 * h) * s->p00;
    p01 = (COAHRS_R(1.0) - k0 * h) * s->p01;
    p11 = s->p11 - k1 * h * s->p01;
    s->p00 = p00;
    s->p01 = p01;
    s->p11 = p11;
}

static coahrs_real cost_at(const coahrs_real m[6], coahrs_real d) {
    const coahrs_real c = COAHRS_COS(d), sn = COAHRS_SIN(d);
    return m[0] * c * c + COAHRS_R(2.0) * m[1] * c * sn + COAHRS_R(2.0) * m[2] * c + m[3] * sn * sn
           + COAHRS_R(2.0) * m[4] * sn + m[5];
}

/* The windowed cost's global minimum *best at δ* (returned), and the best other local minimum
 * 30° or more away in *other (where there is none, the largest cost). */
static coahrs_real global_minimum(const coahrs_real m[6], coahrs_real *best_cost, coahrs_real *other) {
    coahrs_real costs[JH_GRID];
    coahrs_real d;
    int k, best = 0, it;
    for (k = 0; k < JH_GRID; ++k) {
        costs[k] = cost_at(m, JH_TWO_PI * (coahrs_real)k / (coahrs_real)JH_GRID);
    }
    for (k = 1; k < JH_GRID; ++k) {
        if (costs[k] < costs[best]) {
            best = k;
        }
    }
    *other = COAHRS_R(-1.0);
    for (k = 0; k < JH_GRID; ++k) {
        if (costs[k] <= costs[(k + JH_GRID - 1) % JH_GRID] && costs[k] <= costs[(k + 1) % JH_GRID]) {
            int sep = ((k - best + JH_GRID / 2) % JH_GRID + JH_GRID) % JH_GRID - JH_GRID / 2;
            if ((sep < 0 ? -sep : sep) >= JH_GRID / 12 && (*other < COAHRS_R(0.0) || costs[k] < *other)) {
                *other = costs[k];
            }
        }
    }
    if (*other < COAHRS_R(0.0)) { /* one minimum only: it must stand out against the largest cost */
        for (k = 0; k < JH_GRID; ++k) {
            if (costs[k] > *other) {
                *other = costs[k];
            }
        }
    }
    d = JH_TWO_PI * (coahrs_real)best / (coahrs_real)JH_GRID;
    for (it = 0; it < 3; ++it) { /* Newton on the cost's derivative */
        const coahrs_real c = COAHRS_COS(d), sn = COAHRS_SIN(d);
        const coahrs_real g1 = COAHRS_R(2.0) * ((m[3] - m[0]) * c * sn + m[1] * (c * c - sn * sn) - m[2] * sn
                                                + m[4] * c);
        const coahrs_real g2 = COAHRS_R(2.0) * ((m[3] - m[0]) * (c * c - sn * sn) - COAHRS_R(4.0) * m[1] * c * sn
                                                - m[2] * c - m[4] * sn);
        if (g2 <= COAHRS_R(0.0)) {
            break;
        }
        d = d - g1 / g2;
    }
    *best_cost = cost_at(m, d);
    return wrap(d);
}

static uint32_t hinge(CoahrsJointHeading *jh, const coahrs_real a[3], coahrs_real b0[3], coahrs_real dt,
                      coahrs_real corr) {
    CoahrsJointState *s = &jh->state;
    const CoahrsJointParams *p = &jh->params;
    const coahrs_real lam = COAHRS_EXP(-dt / p->acquire_tau);
    uint32_t flags = 0;
    coahrs_real c, sn, bx, by, w, e;
    s->sign_evidence = lam * s->sign_evidence + a[2] * b0[2];
    s->sign_weight = lam * s->sign_weight + COAHRS_R(0.5) * (a[2] * a[2] + b0[2] * b0[2]);
    /* a tilted axis whose two ends tilt oppositely: the child axis has the other sign */
    if (s->sign_weight > COAHRS_R(0.0) && s->sign_evidence < COAHRS_R(-0.5) * s->sign_weight
        && s->sign_weight * dt > JH_SIGN_MIN_TILT2 * p->acquire_tau) {
        s->child_sign = -s->child_sign;
        s->sign_evidence = -s->sign_evidence;
        b0[0] = -b0[0];
        b0[1] = -b0[1];
        b0[2] = -b0[2];
        if (s->initialised) {
            s->delta = wrap(s->delta + JH_PI); /* the axis' other end: the offset turns by half a turn */
        }
        s->residual = COAHRS_R(0.0); /* what was low-passed before belonged to the other sign */
        s->settled_time = COAHRS_R(0.0);
        flags |= COAHRS_JOINT_FLAG_SIGN_FLIPPED;
    }
    c = COAHRS_COS(s->delta);
    sn = COAHRS_SIN(s->delta);
    bx = c * b0[0] - sn * b0[1];
    by = sn * b0[0] + c * b0[1];
    w = COAHRS_SQRT((a[0] * a[0] + a[1] * a[1]) * (bx * bx + by * by));
    if (w < p->min_weight) {
        return flags;
    }
    e = COAHRS_ATAN2(bx * a[1] - by * a[0], bx * a[0] + by * a[1]);
    if (s->initialised && !s->acquired && (e > JH_PI / COAHRS_R(2.0) || e < -JH_PI / COAHRS_R(2.0))) {
        /* δ came from the fields, the axes' relative sign not yet from the constraint (axes
         * estimated on the fly have none): the sign that agrees with the fields is taken, rather
         * than turning δ by half a turn against them */
        s->child_sign = -s->child_sign;
        s->sign_evidence = -s->sign_evidence;
        b0[0] = -b0[0];
        b0[1] = -b0[1];
        b0[2] = -b0[2];
        e = wrap(e + JH_PI);
        flags |= COAHRS_JOINT_FLAG_SIGN_FLIPPED;
    }
    if (!s->initialised) {
        s->delta = wrap(s->delta + e);
        s->p00 = corr * dt / p->constraint_corr_time / (w * w);
        s->initialised = 1;
        s->acquired = 1;
        return flags | COAHRS_JOINT_FLAG_CONSTRAINED;
    }
    measure(jh, e, COAHRS_R(1.0), corr / (w * w));
    s->acquired = 1;
    return flags | COAHRS_JOINT_FLAG_CONSTRAINED;
}

static uint32_t two_dof(CoahrsJointHeading *jh, const coahrs_real a[3], const coahrs_real b0[3], coahrs_real dt,
                        coahrs_real corr) {
    CoahrsJointState *s = &jh->state;
    const CoahrsJointParams *p = &jh->params;
    /* u = (α, β, g): a · R_z(δ) b0 − cos γ = α cos δ + β sin δ + g, in absolute δ (the window's cost
     * needs no re-basing as δ moves) */
    const coahrs_real al = a[0] * b0[0] + a[1] * b0[1];
    const coahrs_real be = a[1] * b0[0] - a[0] * b0[1];
    const coahrs_real g = a[2] * b0[2] - s->cos_angle;
    const coahrs_real lam = COAHRS_EXP(-dt / p->acquire_tau);
    coahrs_real *m = s->cost;
    uint32_t flags = 0;
    coahrs_real c, sn, e, h;
    m[0] = lam * m[0] + al * al;
    m[1] = lam * m[1] + al * be;
    m[2] = lam * m[2] + al * g;
    m[3] = lam * m[3] + be * be;
    m[4] = lam * m[4] + be * g;
    m[5] = lam * m[5] + g * g;
    s->cost_weight = lam * s->cost_weight + COAHRS_R(1.0);
    s->acquire_elapsed += dt;
    if (s->acquire_elapsed >= p->acquire_period && s->cost_weight * dt >= p->acquire_min_time) {
        coahrs_real best, other, d;
        s->acquire_elapsed = COAHRS_R(0.0);
        d = global_minimum(m, &best, &other);
        if (other > COAHRS_R(0.0) && best < p->acquire_ratio * other) {
            if (!s->acquired || COAHRS_FABS(wrap(d - s->delta)) > p->acquire_min_step) {
                acquire_at(jh, d, p->constraint_sigma * p->constraint_sigma);
                flags |= COAHRS_JOINT_FLAG_JUMPED;
            }
            s->acquired = 1;
            s->initialised = 1;
        }
    }
    if (!s->initialised) {
        return flags;
    }
    c = COAHRS_COS(s->delta);
    sn = COAHRS_SIN(s->delta);
    e = al * c + be * sn + g;
    h = be * c - al * sn; /* ∂e/∂δ */
    measure(jh, -e, h, corr);
    return flags | COAHRS_JOINT_FLAG_CONSTRAINED;
}

static int finite4(const coahrs_real q[4]) {
    int i;
    for (i = 0; i < 4; ++i) {
        if (!(q[i] - q[i] == COAHRS_R(0.0))) {
            return 0;
        }
    }
    return 1;
}

uint32_t coahrs_joint_heading_update(CoahrsJointHeading *jh, const coahrs_real q_parent[4],
                                     const coahrs_real q_child[4], coahrs_real dt, const coahrs_real *delta_target) {
    CoahrsJointState *s;
    const CoahrsJointParams *p;
    uint32_t flags = 0;
    coahrs_real a[3], b0[3], corr;
    if (jh == NULL || q_parent == NULL || q_child == NULL) {
        return 0;
    }
    s = &jh->state;
    p = &jh->params;
    if (!(dt > COAHRS_R(0.0) && dt <= COAHRS_REAL_MAX)) {
        dt = COAHRS_R(0.0);
    }
    if (s->initialised && dt > COAHRS_R(0.0)) {
        predict(jh, dt);
    }
    if (delta_target != NULL && !(*delta_target - *delta_target == COAHRS_R(0.0))) {
        delta_target = NULL;
    }
    if (finite4(q_parent) && finite4(q_child) && dt > COAHRS_R(0.0)) {
        coahrs_quat_rotate(q_parent, s->parent_axis, a);
        coahrs_quat_rotate(q_child, s->child_axis, b0);
        b0[0] *= s->child_sign;
        b0[1] *= s->child_sign;
        b0[2] *= s->child_sign;
        corr = p->constraint_sigma * p->constraint_sigma * p->constraint_corr_time / dt;
        if (!s->axes_known) {
            /* no axes yet: nothing measured, as for a ball joint */
        } else if (p->type == COAHRS_JOINT_HINGE) {
            flags |= hinge(jh, a, b0, dt, corr);
        } else if (p->type == COAHRS_JOINT_2DOF) {
            flags |= two_dof(jh, a, b0, dt, corr);
        }
        if (delta_target != NULL && s->initialised) {
            /* the fields are used only where they agree with δ within two of their and δ's standard
             * deviations: a field that disagrees with the constraint (a disturbance taken as the new
             * reference, a field that differs from sensor to sensor) does not pull against it */
            const coahrs_real nu = wrap(*delta_target - s->delta);
            if (nu * nu <= COAHRS_R(4.0) * (p->mag_sigma * p->mag_sigma + s->p00)) {
                measure(jh, nu, COAHRS_R(1.0), p->mag_sigma * p->mag_sigma * p->mag_corr_time / dt);
                flags |= COAHRS_JOINT_FLAG_MAG_USED;
            }
        }
        if (delta_target != NULL && !s->initialised) {
            s->delta = wrap(*delta_target);
            s->p00 = p->mag_sigma * p->mag_sigma;
            s->initialised = 1;
            flags |= COAHRS_JOINT_FLAG_MAG_USED;
        }
        if (p->type != COAHRS_JOINT_BALL && s->axes_known) {
            const coahrs_real c = COAHRS_COS(s->delta), sn = COAHRS_SIN(s->delta);
            const coahrs_real b[3] = {c * b0[0] - sn * b0[1], sn * b0[0] + c * b0[1], b0[2]};
            coahrs_real dot = a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
            coahrs_real r;
            (void)b;
            dot = dot > COAHRS_R(1.0) ? COAHRS_R(1.0) : (dot < COAHRS_R(-1.0) ? COAHRS_R(-1.0) : dot);
            if (p->type == COAHRS_JOINT_2DOF) {
                r = COAHRS_FABS(COAHRS_ACOS(dot) - s->angle);
            } else {
                /* a hinge: what no δ can fix, the two ends' elevations apart (so the fields' pull on δ,
                 * which turns the horizontal parts, does not show here) */
                const coahrs_real az = a[2] > COAHRS_R(1.0) ? COAHRS_R(1.0) : (a[2] < COAHRS_R(-1.0) ? COAHRS_R(-1.0) : a[2]);
                const coahrs_real bz = b0[2] > COAHRS_R(1.0) ? COAHRS_R(1.0) : (b0[2] < COAHRS_R(-1.0) ? COAHRS_R(-1.0) : b0[2]);
                r = COAHRS_FABS(COAHRS_ASIN(az) - COAHRS_ASIN(bz));
            }
            s->residual += (COAHRS_R(1.0) - COAHRS_EXP(-dt / p->residual_tau)) * (r - s->residual);
        }
        if (s->acquired) {
            s->settled_time += dt;
        }
    }
    if (s->acquired) {
        flags |= COAHRS_JOINT_FLAG_ACQUIRED;
    }
    if (p->estimate_axes && s->axes_known) {
        flags |= COAHRS_JOINT_FLAG_AXES_ESTIMATED;
    }
    /* the residual has settled: the sensors' own estimates converge over their first seconds too */
    if (s->acquired && s->settled_time >= COAHRS_R(3.0) * p->residual_tau && s->residual > p->residual_limit) {
        flags |= COAHRS_JOINT_FLAG_MISMATCH;
    }
    return flags;
}

void coahrs_joint_heading_apply(const CoahrsJointHeading *jh, const coahrs_real q_child[4], coahrs_real out[4]) {
    const coahrs_real half = COAHRS_R(0.5) * jh->state.delta;
    const coahrs_real rz[4] = {COAHRS_COS(half), COAHRS_R(0.0), COAHRS_R(0.0), COAHRS_SIN(half)};
    coahrs_real q[4];
    q[0] = q_child[0];
    q[1] = q_child[1];
    q[2] = q_child[2];
    q[3] = q_child[3];
    coahrs_quat_mul(rz, q, out);
}

CoahrsJointDiagnostics coahrs_joint_heading_diagnostics(const CoahrsJointHeading *jh) {
    CoahrsJointDiagnostics d;
    d.delta = jh->state.delta;
    d.delta_sigma = COAHRS_SQRT(jh->state.p00 > COAHRS_R(0.0) ? jh->state.p00 : COAHRS_R(0.0));
    d.rate = jh->state.rate;
    d.residual = jh->state.residual;
    return d;
}
