/* A hinge's axes from the two gyroscopes on the fly (hinge_axes.h); twin: python/coahrs/reference_joint.py. */
#include "coahrs/hinge_axes.h"

#include <math.h>

/* The linear solution's regularisation, relative to A's mean diagonal: enough to make the one
 * null direction (J = I) solvable, small against what a second of movement determines
 * (prototype on the simulator's knee and gait: 1e-6 let noise tilt a gait's axis by 10°, 1e-2
 * biased the solution by 3–8°, 1e-3 in between; the Gauss–Newton steps then remove its bias). */
#define HA_REG COAHRS_R(1e-3)
/* Gauss–Newton steps per solve (each solve starts from the last one's result, so a few suffice),
 * and damping tries per step. */
#define HA_GN_STEPS 3
#define HA_GN_TRIES 5
/* Power iterations for the principal eigenvector of a 3×3 matrix: the shifted ratio is ≤ 1/1.8
 * for an axis' J ≈ 0.9 j jᵀ + 0.1 I, so 40 reach the precision of double. */
#define HA_POWER_ITERATIONS 40
/* The grid of starts: each axis from each of these directions (its sign is no matter), 10 steps
 * each; minima at least HA_DISTINCT_COS apart (10°, on either axis) count as distinct. Cost: 18
 * refinements per solve, about 0.3 ms in double on a PC (bench/embedded.md has the MCU's). */
#define HA_STARTS 4
#define HA_START_STEPS 10
#define HA_DISTINCT_COS COAHRS_R(0.984807753012208)
static const coahrs_real ha_starts[HA_STARTS][3] = {
    {COAHRS_R(1.0), COAHRS_R(0.0), COAHRS_R(0.0)},
    {COAHRS_R(0.0), COAHRS_R(1.0), COAHRS_R(0.0)},
    {COAHRS_R(0.0), COAHRS_R(0.0), COAHRS_R(1.0)},
    {COAHRS_R(0.5773502691896258), COAHRS_R(0.5773502691896258), COAHRS_R(0.5773502691896258)},
};

const CoahrsHingeAxesParams coahrs_hinge_axes_params_default = {
    COAHRS_R(60.0),                 /* window_tau */
    COAHRS_R(0.5),                  /* solve_period */
    COAHRS_R(1.0),                  /* min_time */
    COAHRS_R(0.017453292519943295), /* ready_sigma 1° */
    COAHRS_R(0.1),                  /* corr_time */
    COAHRS_R(0.1),                  /* rate_floor */
    COAHRS_R(0.15),                 /* mismatch_ratio: 10× a simulated hinge's, half a ball joint's */
    COAHRS_R(3.0),                  /* mismatch_time */
    COAHRS_R(0.25),                 /* ambiguity_ratio */
};

CoahrsParamCheck coahrs_hinge_axes_params_check(const CoahrsHingeAxesParams *p) {
    if (p == NULL) {
        CoahrsParamCheck c = {COAHRS_ERR_NULL, "params", 0.0, 0.0, 0.0};
        return c;
    }
    {
        const double inf = (double)COAHRS_REAL_MAX;
        const CoahrsParamRange r[] = {
            {"window_tau", (double)p->window_tau, 0.0, inf, 1},
            {"solve_period", (double)p->solve_period, 0.0, inf, 1},
            {"min_time", (double)p->min_time, 0.0, inf, 1},
            {"ready_sigma", (double)p->ready_sigma, 0.0, inf, 1},
            {"corr_time", (double)p->corr_time, 0.0, inf, 1},
            {"rate_floor", (double)p->rate_floor, 0.0, inf, 1},
            {"mismatch_ratio", (double)p->mismatch_ratio, 0.0, inf, 1},
            {"mismatch_time", (double)p->mismatch_time, 0.0, inf, 1},
            {"ambiguity_ratio", (double)p->ambiguity_ratio, 0.0, 1.0, 1},
        };
        return coahrs_check_ranges(r, sizeof r / sizeof r[0]);
    }
}

int coahrs_hinge_axes_init(CoahrsHingeAxes *ha, const CoahrsHingeAxesParams *params) {
    const CoahrsHingeAxesParams *p = params != NULL ? params : &coahrs_hinge_axes_params_default;
    if (ha == NULL) {
        return COAHRS_ERR_NULL;
    }
    if (coahrs_hinge_axes_params_check(p).status != COAHRS_OK) {
        return COAHRS_ERR_PARAM;
    }
    ha->params = *p;
    coahrs_hinge_axes_reset(ha);
    return COAHRS_OK;
}

void coahrs_hinge_axes_reset(CoahrsHingeAxes *ha) {
    CoahrsHingeAxesState *s = &ha->state;
    int i;
    for (i = 0; i < 78; ++i) {
        s->info[i] = COAHRS_R(0.0);
    }
    for (i = 0; i < 12; ++i) {
        s->rhs[i] = COAHRS_R(0.0);
    }
    s->y2 = s->count = s->time = s->elapsed = s->motion = COAHRS_R(0.0);
    s->fit_residual = COAHRS_R(0.0);
    s->ambiguity = COAHRS_R(1.0);
    for (i = 0; i < 3; ++i) {
        s->parent_axis[i] = s->child_axis[i] = i == 2 ? COAHRS_R(1.0) : COAHRS_R(0.0);
    }
    s->sigma = COAHRS_REAL_MAX;
    s->have_axes = 0;
}

/* index of A(i, j), i ≤ j, in the packed upper triangle */
static int packed(int i, int j) {
    return i <= j ? i * (23 - i) / 2 + j : j * (23 - j) / 2 + i;
}

/* h's half for one rate: ωᵀ J ω = feat(ω) · vech(J) */
static void feat(const coahrs_real w[3], coahrs_real out[6]) {
    out[0] = w[0] * w[0];
    out[1] = w[1] * w[1];
    out[2] = w[2] * w[2];
    out[3] = COAHRS_R(2.0) * w[0] * w[1];
    out[4] = COAHRS_R(2.0) * w[0] * w[2];
    out[5] = COAHRS_R(2.0) * w[1] * w[2];
}

/* the six distinct entries of j jᵀ, and their derivative along t */
static void vech(const coahrs_real j[3], coahrs_real out[6]) {
    out[0] = j[0] * j[0];
    out[1] = j[1] * j[1];
    out[2] = j[2] * j[2];
    out[3] = j[0] * j[1];
    out[4] = j[0] * j[2];
    out[5] = j[1] * j[2];
}

static void dvech(const coahrs_real j[3], const coahrs_real t[3], coahrs_real out[6]) {
    out[0] = COAHRS_R(2.0) * j[0] * t[0];
    out[1] = COAHRS_R(2.0) * j[1] * t[1];
    out[2] = COAHRS_R(2.0) * j[2] * t[2];
    out[3] = j[0] * t[1] + j[1] * t[0];
    out[4] = j[0] * t[2] + j[2] * t[0];
    out[5] = j[1] * t[2] + j[2] * t[1];
}

static void lift(const coahrs_real jp[3], const coahrs_real jc[3], coahrs_real x[12]) {
    vech(jp, x);
    vech(jc, x + 6);
}

/* C = xᵀ A x − 2 bᵀ x + c */
static coahrs_real cost(const CoahrsHingeAxesState *s, const coahrs_real x[12]) {
    coahrs_real acc = COAHRS_R(0.0);
    int i, k;
    for (i = 0; i < 12; ++i) {
        coahrs_real ax = COAHRS_R(0.0);
        for (k = 0; k < 12; ++k) {
            ax += s->info[packed(i, k)] * x[k];
        }
        acc += x[i] * (ax - COAHRS_R(2.0) * s->rhs[i]);
    }
    return acc + s->y2;
}

/* Solve M z = r for symmetric positive definite M (n×n, row-major, overwritten by its Cholesky
 * factor); 0 when M is not positive definite. */
static int cholesky_solve(coahrs_real *m, int n, const coahrs_real *r, coahrs_real *z) {
    int i, j, k;
    for (j = 0; j < n; ++j) {
        coahrs_real d = m[j * n + j];
        for (k = 0; k < j; ++k) {
            d -= m[j * n + k] * m[j * n + k];
        }
        if (!(d > COAHRS_R(0.0))) {
            return 0;
        }
        d = COAHRS_SQRT(d);
        m[j * n + j] = d;
        for (i = j + 1; i < n; ++i) {
            coahrs_real v = m[i * n + j];
            for (k = 0; k < j; ++k) {
                v -= m[i * n + k] * m[j * n + k];
            }
            m[i * n + j] = v / d;
        }
    }
    for (i = 0; i < n; ++i) {
        coahrs_real v = r[i];
        for (k = 0; k < i; ++k) {
            v -= m[i * n + k] * z[k];
        }
        z[i] = v / m[i * n + i];
    }
    for (i = n - 1; i >= 0; --i) {
        coahrs_real v = z[i];
        for (k = i + 1; k < n; ++k) {
            v -= m[k * n + i] * z[k];
        }
        z[i] = v / m[i * n + i];
    }
    return 1;
}

static int normalise(coahrs_real v[3]) {
    const coahrs_real n = COAHRS_SQRT(v[0] * v[0] + v[1] * v[1] + v[2] * v[2]);
    if (!(n > COAHRS_R(0.0)) || !(n <= COAHRS_REAL_MAX)) {
        return 0;
    }
    v[0] /= n;
    v[1] /= n;
    v[2] /= n;
    return 1;
}

/* The principal eigenvector of the symmetric matrix of the six entries e (vech order): power
 * iteration on e + ‖e‖_F I, whose eigenvalues are all ≥ 0, from its longest column. */
static int principal_axis(const coahrs_real e[6], coahrs_real v[3]) {
    coahrs_real m[9];
    coahrs_real shift, best = COAHRS_R(-1.0);
    int i, k;
    m[0] = e[0];
    m[4] = e[1];
    m[8] = e[2];
    m[1] = m[3] = e[3];
    m[2] = m[6] = e[4];
    m[5] = m[7] = e[5];
    shift = COAHRS_SQRT(e[0] * e[0] + e[1] * e[1] + e[2] * e[2] +
                        COAHRS_R(2.0) * (e[3] * e[3] + e[4] * e[4] + e[5] * e[5]));
    m[0] += shift;
    m[4] += shift;
    m[8] += shift;
    for (k = 0; k < 3; ++k) {
        const coahrs_real n2 = m[k] * m[k] + m[3 + k] * m[3 + k] + m[6 + k] * m[6 + k];
        if (n2 > best) {
            best = n2;
            v[0] = m[k];
            v[1] = m[3 + k];
            v[2] = m[6 + k];
        }
    }
    if (!normalise(v)) {
        return 0;
    }
    for (i = 0; i < HA_POWER_ITERATIONS; ++i) {
        const coahrs_real u[3] = {m[0] * v[0] + m[1] * v[1] + m[2] * v[2], m[3] * v[0] + m[4] * v[1] + m[5] * v[2],
                                  m[6] * v[0] + m[7] * v[1] + m[8] * v[2]};
        v[0] = u[0];
        v[1] = u[1];
        v[2] = u[2];
        if (!normalise(v)) {
            return 0;
        }
    }
    return 1;
}

/* two unit vectors that, with unit j, make a right-handed orthonormal basis (the tangent plane) */
static void tangents(const coahrs_real j[3], coahrs_real t1[3], coahrs_real t2[3]) {
    const coahrs_real a[3] = {j[0] * j[0] < COAHRS_R(0.81) ? COAHRS_R(1.0) : COAHRS_R(0.0),
                              j[0] * j[0] < COAHRS_R(0.81) ? COAHRS_R(0.0) : COAHRS_R(1.0), COAHRS_R(0.0)};
    t1[0] = j[1] * a[2] - j[2] * a[1];
    t1[1] = j[2] * a[0] - j[0] * a[2];
    t1[2] = j[0] * a[1] - j[1] * a[0];
    normalise(t1);
    t2[0] = j[1] * t1[2] - j[2] * t1[1];
    t2[1] = j[2] * t1[0] - j[0] * t1[2];
    t2[2] = j[0] * t1[1] - j[1] * t1[0];
}

/* The Gauss–Newton gradient g = Jxᵀ (A x − b) and matrix H = Jxᵀ A Jx over the four tangent
 * coordinates (two per axis) at (jp, jc); t: the tangents, four rows of 3. */
static void gauss_newton(const CoahrsHingeAxesState *s, const coahrs_real jp[3], const coahrs_real jc[3],
                         coahrs_real t[4][3], coahrs_real g[4], coahrs_real h[16]) {
    coahrs_real x[12], jx[12][4], r[12], aj[12][4];
    int i, k, l;
    lift(jp, jc, x);
    tangents(jp, t[0], t[1]);
    tangents(jc, t[2], t[3]);
    for (i = 0; i < 12; ++i) {
        for (k = 0; k < 4; ++k) {
            jx[i][k] = COAHRS_R(0.0);
        }
    }
    for (k = 0; k < 4; ++k) {
        coahrs_real d[6];
        dvech(k < 2 ? jp : jc, t[k], d);
        for (i = 0; i < 6; ++i) {
            jx[(k < 2 ? 0 : 6) + i][k] = d[i];
        }
    }
    for (i = 0; i < 12; ++i) {
        coahrs_real ax = COAHRS_R(0.0);
        for (k = 0; k < 12; ++k) {
            ax += s->info[packed(i, k)] * x[k];
        }
        r[i] = ax - s->rhs[i];
        for (l = 0; l < 4; ++l) {
            coahrs_real v = COAHRS_R(0.0);
            for (k = 0; k < 12; ++k) {
                v += s->info[packed(i, k)] * jx[k][l];
            }
            aj[i][l] = v;
        }
    }
    for (k = 0; k < 4; ++k) {
        coahrs_real v = COAHRS_R(0.0);
        for (i = 0; i < 12; ++i) {
            v += jx[i][k] * r[i];
        }
        g[k] = v;
        for (l = 0; l < 4; ++l) {
            coahrs_real w = COAHRS_R(0.0);
            for (i = 0; i < 12; ++i) {
                w += jx[i][k] * aj[i][l];
            }
            h[k * 4 + l] = w;
        }
    }
}

static coahrs_real axes_cost(const CoahrsHingeAxesState *s, const coahrs_real jp[3], const coahrs_real jc[3]) {
    coahrs_real x[12];
    lift(jp, jc, x);
    return cost(s, x);
}

/* two axes pairs (parent, child: six numbers each) more than 10° apart on either axis, whatever the signs */
static int distinct(const coahrs_real a[6], const coahrs_real b[6]) {
    const coahrs_real dp = a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
    const coahrs_real dc = a[3] * b[3] + a[4] * b[4] + a[5] * b[5];
    return COAHRS_FABS(dp) < HA_DISTINCT_COS || COAHRS_FABS(dc) < HA_DISTINCT_COS;
}

static void align(coahrs_real v[3], const coahrs_real ref[3]) {
    if (v[0] * ref[0] + v[1] * ref[1] + v[2] * ref[2] < COAHRS_R(0.0)) {
        v[0] = -v[0];
        v[1] = -v[1];
        v[2] = -v[2];
    }
}

/* Levenberg–Marquardt on the two unit spheres from (jp, jc), moved in place; returns the cost there. */
static coahrs_real refine(const CoahrsHingeAxesState *s, coahrs_real jp[3], coahrs_real jc[3], int steps) {
    coahrs_real t[4][3], g[4], h[16];
    coahrs_real mu = COAHRS_R(1e-3), c_best = axes_cost(s, jp, jc);
    int i, step;
    for (step = 0; step < steps; ++step) {
        int tries;
        coahrs_real htrace;
        gauss_newton(s, jp, jc, t, g, h);
        htrace = (h[0] + h[5] + h[10] + h[15]) / COAHRS_R(4.0);
        for (tries = 0; tries < HA_GN_TRIES; ++tries) {
            coahrs_real hd[16], ng[4], d[4], np[3], nc[3], c_new;
            for (i = 0; i < 16; ++i) {
                hd[i] = h[i];
            }
            for (i = 0; i < 4; ++i) {
                hd[i * 5] += mu * htrace;
                ng[i] = -g[i];
            }
            if (!cholesky_solve(hd, 4, ng, d)) {
                mu *= COAHRS_R(10.0);
                continue;
            }
            for (i = 0; i < 3; ++i) {
                np[i] = jp[i] + d[0] * t[0][i] + d[1] * t[1][i];
                nc[i] = jc[i] + d[2] * t[2][i] + d[3] * t[3][i];
            }
            if (!normalise(np) || !normalise(nc)) {
                mu *= COAHRS_R(10.0);
                continue;
            }
            c_new = axes_cost(s, np, nc);
            if (c_new <= c_best) {
                for (i = 0; i < 3; ++i) {
                    jp[i] = np[i];
                    jc[i] = nc[i];
                }
                c_best = c_new;
                mu = mu / COAHRS_R(10.0) > COAHRS_R(1e-6) ? mu / COAHRS_R(10.0) : COAHRS_R(1e-6);
                break;
            }
            mu *= COAHRS_R(10.0);
        }
    }
    return c_best;
}

static void solve(CoahrsHingeAxes *ha) {
    CoahrsHingeAxesState *s = &ha->state;
    coahrs_real m[144], x[12], jp[3], jc[3], t[4][3], g[4], h[16];
    coahrs_real trace = COAHRS_R(0.0), c_best;
    int i, k, lifted;
    for (i = 0; i < 12; ++i) {
        trace += s->info[packed(i, i)];
    }
    if (!(trace > COAHRS_R(0.0))) {
        return;
    }
    /* (1) the linear solution's principal axes */
    for (i = 0; i < 12; ++i) {
        for (k = 0; k < 12; ++k) {
            m[i * 12 + k] = s->info[packed(i, k)];
        }
        m[i * 12 + i] += HA_REG * trace / COAHRS_R(12.0);
    }
    lifted = cholesky_solve(m, 12, s->rhs, x) && principal_axis(x, jp) && principal_axis(x + 6, jc);
    if (!lifted && !s->have_axes) {
        return;
    }
    /* (2) Levenberg–Marquardt from the last estimate, from the linear solution and from a grid of
     * starts; the lowest cost wins (the last estimate on a tie). Where a distinct minimum costs
     * nearly as little, the data cannot tell the two apart yet: `ambiguity` says so. */
    {
        coahrs_real cost_of[2 + HA_STARTS * HA_STARTS], axes_of[2 + HA_STARTS * HA_STARTS][6];
        coahrs_real other = COAHRS_REAL_MAX;
        int n = 0, best = -1, a, b;
        for (k = 0; k < 2 + HA_STARTS * HA_STARTS; ++k) {
            coahrs_real cp[3], cc[3];
            int steps = HA_GN_STEPS;
            if (k == 0) { /* the last estimate */
                if (!s->have_axes) {
                    continue;
                }
                for (i = 0; i < 3; ++i) {
                    cp[i] = s->parent_axis[i];
                    cc[i] = s->child_axis[i];
                }
            } else if (k == 1) { /* the linear solution */
                if (!lifted) {
                    continue;
                }
                for (i = 0; i < 3; ++i) {
                    cp[i] = jp[i];
                    cc[i] = jc[i];
                }
            } else { /* the grid: far from its minimum, more steps */
                a = (k - 2) / HA_STARTS;
                b = (k - 2) % HA_STARTS;
                for (i = 0; i < 3; ++i) {
                    cp[i] = ha_starts[a][i];
                    cc[i] = ha_starts[b][i];
                }
                steps = HA_START_STEPS;
            }
            cost_of[n] = refine(s, cp, cc, steps);
            for (i = 0; i < 3; ++i) {
                axes_of[n][i] = cp[i];
                axes_of[n][3 + i] = cc[i];
            }
            if (best < 0 || cost_of[n] < cost_of[best]) {
                best = n;
            }
            ++n;
        }
        for (k = 0; k < n; ++k) {
            if (distinct(axes_of[k], axes_of[best]) && cost_of[k] < other) {
                other = cost_of[k];
            }
        }
        c_best = cost_of[best];
        s->ambiguity = other == COAHRS_REAL_MAX ? COAHRS_R(0.0)
                       : (other > COAHRS_R(0.0) ? c_best / other : COAHRS_R(1.0));
        for (i = 0; i < 3; ++i) {
            jp[i] = axes_of[best][i];
            jc[i] = axes_of[best][3 + i];
        }
    }
    if (s->have_axes) {
        align(jp, s->parent_axis);
        align(jc, s->child_axis);
    }
    for (i = 0; i < 3; ++i) {
        s->parent_axis[i] = jp[i];
        s->child_axis[i] = jc[i];
    }
    s->have_axes = 1;
    /* the axes' covariance C H⁻¹ / m, m independent residuals: one per corr_time, at most one per sample */
    {
        coahrs_real hm[16], col[4], e[4], var_p = COAHRS_R(0.0), var_c = COAHRS_R(0.0);
        coahrs_real m_ind = s->time / ha->params.corr_time;
        int ok = 1;
        if (m_ind > s->count) {
            m_ind = s->count;
        }
        if (m_ind < COAHRS_R(1.0)) {
            m_ind = COAHRS_R(1.0);
        }
        gauss_newton(s, jp, jc, t, g, h);
        for (k = 0; k < 4 && ok; ++k) {
            for (i = 0; i < 16; ++i) {
                hm[i] = h[i];
            }
            for (i = 0; i < 4; ++i) {
                e[i] = i == k ? COAHRS_R(1.0) : COAHRS_R(0.0);
            }
            ok = cholesky_solve(hm, 4, e, col);
            if (ok) {
                if (k < 2) {
                    var_p += col[k];
                } else {
                    var_c += col[k];
                }
            }
        }
        c_best = c_best > COAHRS_R(0.0) ? c_best : COAHRS_R(0.0);
        s->fit_residual = s->motion > COAHRS_R(0.0) ? COAHRS_SQRT(c_best / s->motion) : COAHRS_R(0.0);
        if (ok) {
            const coahrs_real v = (var_p > var_c ? var_p : var_c) * c_best / m_ind;
            s->sigma = COAHRS_SQRT(v);
        } else {
            s->sigma = COAHRS_REAL_MAX;
        }
    }
}

uint32_t coahrs_hinge_axes_update(CoahrsHingeAxes *ha, const coahrs_real gyr_parent[3],
                                  const coahrs_real gyr_child[3], coahrs_real dt) {
    CoahrsHingeAxesState *s;
    uint32_t flags = 0;
    if (ha == NULL || gyr_parent == NULL || gyr_child == NULL) {
        return 0;
    }
    s = &ha->state;
    if (dt > COAHRS_R(0.0) && dt <= COAHRS_REAL_MAX) {
        coahrs_real h[12], fp[6], fc[6];
        coahrs_real np2 = COAHRS_R(0.0), nc2 = COAHRS_R(0.0), y, w, lam;
        int i, k, finite = 1;
        for (i = 0; i < 3; ++i) {
            finite = finite && gyr_parent[i] - gyr_parent[i] == COAHRS_R(0.0) &&
                     gyr_child[i] - gyr_child[i] == COAHRS_R(0.0);
            np2 += gyr_parent[i] * gyr_parent[i];
            nc2 += gyr_child[i] * gyr_child[i];
        }
        if (finite && np2 <= COAHRS_REAL_MAX && nc2 <= COAHRS_REAL_MAX) {
            lam = COAHRS_EXP(-dt / ha->params.window_tau);
            feat(gyr_parent, fp);
            feat(gyr_child, fc);
            for (i = 0; i < 6; ++i) {
                h[i] = fp[i];
                h[6 + i] = -fc[i];
            }
            y = np2 - nc2;
            w = COAHRS_R(1.0) / (np2 + nc2 + ha->params.rate_floor * ha->params.rate_floor);
            for (i = 0; i < 12; ++i) {
                const coahrs_real wh = w * h[i];
                for (k = i; k < 12; ++k) {
                    s->info[packed(i, k)] = lam * s->info[packed(i, k)] + wh * h[k];
                }
                s->rhs[i] = lam * s->rhs[i] + wh * y;
            }
            s->y2 = lam * s->y2 + w * y * y;
            s->motion = lam * s->motion + w * (np2 + nc2);
            s->count = lam * s->count + COAHRS_R(1.0);
            s->time = lam * s->time + dt;
            s->elapsed += dt;
            if (s->elapsed >= ha->params.solve_period && s->time >= ha->params.min_time) {
                solve(ha);
                s->elapsed = COAHRS_R(0.0);
                flags |= COAHRS_HINGE_AXES_SOLVED;
            }
        }
    }
    /* only data of mismatch_time tells a hinge from two segments that move alike for a moment */
    if (s->have_axes && s->time >= ha->params.mismatch_time) {
        if (s->fit_residual > ha->params.mismatch_ratio) {
            flags |= COAHRS_HINGE_AXES_MISMATCH;
        } else if (s->sigma <= ha->params.ready_sigma && s->ambiguity <= ha->params.ambiguity_ratio) {
            flags |= COAHRS_HINGE_AXES_READY;
        }
    }
    return flags;
}
