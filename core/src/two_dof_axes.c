/* A 2-DoF joint's axes fitted on the fly (two_dof_axes.h); twins: python/coahrs/body/two_dof_axes.py (the fit),
 * python/coahrs/reference_two_dof_axes.py (the window). */
#include "coahrs/two_dof_axes.h"

#include <math.h>

#include "coahrs/quaternion.h"

#define PI_R COAHRS_R(3.14159265358979323846)
#define DEG COAHRS_R(57.29577951308232)
/* The numeric Jacobian's step (rad): the twin's 1e-6 in double; in float a central difference is
 * best near eps^(1/3), and 1e-6 would be lost in the rounding of a unit vector. */
#ifdef COAHRS_USE_FLOAT
#define TD_H COAHRS_R(3e-3)
#else
#define TD_H COAHRS_R(1e-6)
#endif
/* Huber's constant (95 % efficiency for Gaussian residuals) and the median absolute deviation's
 * scale to a standard deviation: as the twin's least_squares.huber_weights. */
#define TD_HUBER_K COAHRS_R(1.345)
#define TD_MAD_SCALE COAHRS_R(1.4826)
/* The grid's screening: every few rows (about 400 of them), 3 iterations per start, the best 4
 * refined with 10; as the twin. */
#define TD_COARSE_ROWS 400
#define TD_SCREEN_ITERATIONS 3
#define TD_REFINE_ITERATIONS 10
#define TD_REFINED 4
#define TD_STARTS 4
#define TD_OFFSETS 4
#define TD_MIN_ROWS 10
/* Levenberg–Marquardt stops at a step below TD_TOL (rad; the screening and refinement), the final
 * (robust) fit below TD_FINAL_TOL, well below any figure it reports, so that this and the twin,
 * rounding differently, end within about that (the twin's FINAL_TOL). */
#define TD_TOL COAHRS_R(1e-10)
#define TD_FINAL_TOL COAHRS_R(1e-13)
static const coahrs_real td_starts[TD_STARTS][3] = {
    {COAHRS_R(1.0), COAHRS_R(0.0), COAHRS_R(0.0)},
    {COAHRS_R(0.0), COAHRS_R(1.0), COAHRS_R(0.0)},
    {COAHRS_R(0.0), COAHRS_R(0.0), COAHRS_R(1.0)},
    {COAHRS_R(0.5773502691896258), COAHRS_R(0.5773502691896258), COAHRS_R(0.5773502691896258)},
};

const CoahrsTwoDofAxesParams coahrs_two_dof_axes_params_default = {
    COAHRS_R(30.0),                /* window_s */
    COAHRS_R(25.0),                /* rate_hz */
    COAHRS_R(2.0),                 /* first_fit_s */
    COAHRS_R(10.0),                /* fit_period_s */
    COAHRS_R(0.04),                /* min_excitation */
    COAHRS_R(0.2617993877991494),  /* max_residual_tilt 15° */
    COAHRS_R(0.05235987755982988), /* max_axis_std 3° */
    25,                            /* iterations */
    COAHRS_R(0.08726646259971647), /* delta_sigma 5° */
};

static int window_rows(const CoahrsTwoDofAxesParams *p) {
    return (int)ceil((double)p->window_s * (double)p->rate_hz - 1e-9);
}

CoahrsParamCheck coahrs_two_dof_axes_params_check(const CoahrsTwoDofAxesParams *p) {
    if (p == NULL) {
        CoahrsParamCheck c = {COAHRS_ERR_NULL, "params", 0.0, 0.0, 0.0};
        return c;
    }
    {
        const double inf = (double)COAHRS_REAL_MAX;
        const double rate = (double)p->rate_hz;
        const CoahrsParamRange r[] = {
            {"rate_hz", rate, 0.0, inf, 1},
            /* the window must fit the ring */
            {"window_s", (double)p->window_s, 0.0, rate > 0.0 ? (double)COAHRS_TWO_DOF_MAX_ROWS / rate : inf, 1},
            {"first_fit_s", (double)p->first_fit_s, 0.0, inf, 1},
            {"fit_period_s", (double)p->fit_period_s, 0.0, inf, 1},
            {"min_excitation", (double)p->min_excitation, 0.0, inf, 1},
            {"max_residual_tilt", (double)p->max_residual_tilt, 0.0, inf, 1},
            {"max_axis_std", (double)p->max_axis_std, 0.0, inf, 1},
            {"delta_sigma", (double)p->delta_sigma, 0.0, inf, 1},
            {"iterations", (double)p->iterations, 1.0, 1000.0, 0},
        };
        return coahrs_check_ranges(r, sizeof r / sizeof r[0]);
    }
}

int coahrs_two_dof_axes_init(CoahrsTwoDofAxes *ta, const CoahrsTwoDofAxesParams *params, int sensor) {
    const CoahrsTwoDofAxesParams *p = params != NULL ? params : &coahrs_two_dof_axes_params_default;
    if (ta == NULL) {
        return COAHRS_ERR_NULL;
    }
    if (coahrs_two_dof_axes_params_check(p).status != COAHRS_OK) {
        return COAHRS_ERR_PARAM;
    }
    ta->params = *p;
    ta->sensor = sensor;
    ta->capacity = window_rows(p);
    coahrs_two_dof_axes_reset(ta);
    return COAHRS_OK;
}

/* A fit before anything is fitted: no axes, the standard deviations unknown (the largest real). */
static const CoahrsTwoDofFit td_no_fit = {{0, 0, 0}, {0, 0, 0}, 0, 0, 0, 0, 0, 0, COAHRS_REAL_MAX, COAHRS_REAL_MAX, 0, 0};

/* The rows beyond count are never read: a restart, called on every sample of a fault, leaves
 * them (the reset clears them once, so that the state's bytes are defined). */
void coahrs_two_dof_axes_restart(CoahrsTwoDofAxes *ta) {
    CoahrsTwoDofAxesState *s = &ta->state;
    s->first = 0;
    s->count = 0;
    s->since_kept = COAHRS_R(0.0);
    s->elapsed = COAHRS_R(0.0);
    s->since_fit = COAHRS_R(0.0);
    s->refused = 0;
    s->pending = 1;
}

void coahrs_two_dof_axes_reset(CoahrsTwoDofAxes *ta) {
    CoahrsTwoDofAxesState *s = &ta->state;
    int i, k;
    for (i = 0; i < COAHRS_TWO_DOF_MAX_ROWS; ++i) {
        for (k = 0; k < COAHRS_TWO_DOF_COLUMNS; ++k) {
            s->rows[i][k] = COAHRS_R(0.0);
        }
    }
    coahrs_two_dof_axes_restart(ta);
    s->have_fit = 0;
    s->fit = td_no_fit;
}

/* ---- the fit ---------------------------------------------------------------------------- */

/* The rows fitted: a ring (the window) or a plain array (first 0, capacity n). */
typedef struct {
    const coahrs_real *base;
    size_t capacity, first, n;
    size_t every; /* only every few usable rows (the grid's screening) */
    coahrs_real w_ref;
} Rows;

/* The parameters: two unit axes, δ, γ; a step moves the axes on their tangent planes
 * (step[0..1], step[2..3]), γ by step[4] and δ by step[5] (size 6; 5 without the offset). */
typedef struct {
    coahrs_real j1[3], j2[3], delta, gamma;
} Axes;

/* One row's quantities that do not depend on the parameters. */
typedef struct {
    coahrs_real r1[9], r2[9], w1e[3], w2e[3];
} Frame;

static int quat_usable(const coahrs_real *q) {
    return q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3] > COAHRS_R(1e-24);
}

static int row_usable(const coahrs_real *r) {
    int k;
    for (k = 0; k < COAHRS_TWO_DOF_COLUMNS; ++k) {
        if (!isfinite(r[k])) {
            return 0;
        }
    }
    return quat_usable(r + 6) && quat_usable(r + 10);
}

/* R(q) of the normalised q (python quat_to_matrix). */
static void matrix(const coahrs_real *q_in, coahrs_real m[9]) {
    const coahrs_real nq = COAHRS_SQRT(q_in[0] * q_in[0] + q_in[1] * q_in[1] + q_in[2] * q_in[2] + q_in[3] * q_in[3]);
    const coahrs_real q[4] = {q_in[0] / nq, q_in[1] / nq, q_in[2] / nq, q_in[3] / nq};
    coahrs_quat_to_matrix(q, m);
}

static void frame_of(const coahrs_real *row, Frame *f) {
    matrix(row + 6, f->r1);
    matrix(row + 10, f->r2);
    coahrs_mat3_mul_vec(f->r1, row, f->w1e);
    coahrs_mat3_mul_vec(f->r2, row + 3, f->w2e);
}

/* The two residuals of one row (module notes). */
static void residual(const Frame *f, const Axes *x, coahrs_real w_ref, coahrs_real e[2]) {
    const coahrs_real c = COAHRS_COS(x->delta), s = COAHRS_SIN(x->delta);
    coahrs_real a1[3], b[3], a2[3], cr[3], v[3];
    coahrs_real sn, dot;
    coahrs_mat3_mul_vec(f->r1, x->j1, a1);
    coahrs_mat3_mul_vec(f->r2, x->j2, b);
    a2[0] = c * b[0] - s * b[1];
    a2[1] = s * b[0] + c * b[1];
    a2[2] = b[2];
    cr[0] = a1[1] * a2[2] - a1[2] * a2[1];
    cr[1] = a1[2] * a2[0] - a1[0] * a2[2];
    cr[2] = a1[0] * a2[1] - a1[1] * a2[0];
    sn = COAHRS_SQRT(cr[0] * cr[0] + cr[1] * cr[1] + cr[2] * cr[2]);
    dot = a1[0] * a2[0] + a1[1] * a2[1] + a1[2] * a2[2];
    e[0] = COAHRS_ATAN2(sn, dot) - x->gamma;
    v[0] = c * f->w2e[0] - s * f->w2e[1] - f->w1e[0];
    v[1] = s * f->w2e[0] + c * f->w2e[1] - f->w1e[1];
    v[2] = f->w2e[2] - f->w1e[2];
    e[1] = (v[0] * cr[0] + v[1] * cr[1] + v[2] * cr[2]) / ((sn > COAHRS_R(1e-9) ? sn : COAHRS_R(1e-9)) * w_ref);
}

/* Two unit vectors perpendicular to the unit j and to each other (python least_squares.tangent_basis). */
static void tangent_basis(const coahrs_real j[3], coahrs_real a[3], coahrs_real b[3]) {
    const coahrs_real x = j[0], y = j[1], z = j[2];
    const coahrs_real ax = COAHRS_FABS(x), ay = COAHRS_FABS(y), az = COAHRS_FABS(z);
    coahrs_real na;
    if (ax <= ay && ax <= az) {
        a[0] = COAHRS_R(0.0), a[1] = z, a[2] = -y;
    } else if (ay <= az) {
        a[0] = -z, a[1] = COAHRS_R(0.0), a[2] = x;
    } else {
        a[0] = y, a[1] = -x, a[2] = COAHRS_R(0.0);
    }
    na = COAHRS_SQRT(a[0] * a[0] + a[1] * a[1] + a[2] * a[2]);
    a[0] /= na, a[1] /= na, a[2] /= na;
    b[0] = y * a[2] - z * a[1];
    b[1] = z * a[0] - x * a[2];
    b[2] = x * a[1] - y * a[0];
}

static void move_unit(const coahrs_real j[3], coahrs_real s0, coahrs_real s1, coahrs_real out[3]) {
    coahrs_real a[3], b[3], n;
    int k;
    tangent_basis(j, a, b);
    for (k = 0; k < 3; ++k) {
        out[k] = j[k] + a[k] * s0 + b[k] * s1;
    }
    n = COAHRS_SQRT(out[0] * out[0] + out[1] * out[1] + out[2] * out[2]);
    for (k = 0; k < 3; ++k) {
        out[k] /= n;
    }
}

static Axes update(const Axes *x, const coahrs_real *step, int size) {
    Axes y;
    move_unit(x->j1, step[0], step[1], y.j1);
    move_unit(x->j2, step[2], step[3], y.j2);
    y.gamma = x->gamma + step[4];
    y.delta = x->delta + (size == 6 ? step[5] : COAHRS_R(0.0));
    return y;
}

/* Iterate over the usable rows (every `every`-th of them). */
#define FOR_ROWS(rs, row)                                                                              \
    for (size_t i_ = 0, u_ = 0; i_ < (rs)->n; ++i_)                                                     \
        if ((row = (rs)->base + COAHRS_TWO_DOF_COLUMNS * (((rs)->first + i_) % (rs)->capacity),         \
             row_usable(row)) && (u_++ % (rs)->every) == 0)

/* Huber's weight of a residual, its threshold huber (0: weight 1). */
static coahrs_real weight(coahrs_real e, coahrs_real huber) {
    const coahrs_real a = COAHRS_FABS(e);
    if (!(huber > COAHRS_R(0.0)) || a <= huber) {
        return COAHRS_R(1.0);
    }
    return huber / (a > COAHRS_R(1e-30) ? a : COAHRS_R(1e-30));
}

/* Sort v[0..n) ascending (heap sort: no recursion, no heap memory, O(n log n) for the window's 2n residuals). */
static void sift_down(coahrs_real *v, size_t root, size_t n) {
    for (;;) {
        size_t child = 2 * root + 1;
        coahrs_real t;
        if (child >= n) {
            return;
        }
        if (child + 1 < n && v[child + 1] > v[child]) {
            ++child;
        }
        if (!(v[child] > v[root])) {
            return;
        }
        t = v[root];
        v[root] = v[child];
        v[child] = t;
        root = child;
    }
}

static void heap_sort(coahrs_real *v, size_t n) {
    size_t i;
    if (n < 2) {
        return;
    }
    for (i = n / 2; i-- > 0;) {
        sift_down(v, i, n);
    }
    for (i = n - 1; i > 0; --i) {
        const coahrs_real t = v[0];
        v[0] = v[i];
        v[i] = t;
        sift_down(v, 0, i);
    }
}

/* The median of v[0..n), n even (the mean of the two middle values, as numpy's median; v sorted). */
static coahrs_real median_even(coahrs_real *v, size_t n) {
    heap_sort(v, n);
    return COAHRS_R(0.5) * (v[n / 2 - 1] + v[n / 2]);
}

/* Huber's weights of the residuals at x, into w (two per usable row, in order): the threshold is
 * HUBER_K × 1.4826 × the median absolute deviation. Returns 0 where that is 0 (all weights 1: w
 * is not to be used). The weights stay fixed over an iteration's trial steps, so they are kept
 * rather than the residuals at x computed again for each. */
static int huber_weights(const Rows *rs, const Axes *x, coahrs_real *w) {
    const coahrs_real *row;
    size_t m = 0, i;
    coahrs_real med, scale, c;
    FOR_ROWS(rs, row) {
        Frame f;
        frame_of(row, &f);
        residual(&f, x, rs->w_ref, w + m);
        m += 2;
    }
    /* numpy's median of [e_ori..., e_rate...]: the order does not matter */
    med = median_even(w, m);
    /* the reordering above left the same values; their deviations */
    for (i = 0; i < m; ++i) {
        w[i] = COAHRS_FABS(w[i] - med);
    }
    scale = TD_MAD_SCALE * median_even(w, m);
    if (!(scale > COAHRS_R(0.0))) {
        return 0;
    }
    c = TD_HUBER_K * scale;
    m = 0;
    FOR_ROWS(rs, row) {
        Frame f;
        coahrs_real e[2];
        frame_of(row, &f);
        residual(&f, x, rs->w_ref, e);
        w[m] = weight(e[0], c);
        w[m + 1] = weight(e[1], c);
        m += 2;
    }
    return 1;
}

/* Σ w e², JᵀW J and JᵀW e at x (w: two per usable row, or NULL: all 1); and, for the final fit's
 * figures (final), the unweighted JᵀJ and the sums of squares of either residual. */
typedef struct {
    coahrs_real h[6][6], g[6], plain[6][6], cost, ori2, rate2;
    size_t m;
} Normal;

static void normal(const Rows *rs, const Axes *x, const coahrs_real *w_rows, int size, int final, Normal *nr) {
    Axes xp[12];
    const coahrs_real *row;
    int k, l;
    for (k = 0; k < size; ++k) {
        coahrs_real d[6] = {0, 0, 0, 0, 0, 0};
        d[k] = TD_H;
        xp[2 * k] = update(x, d, size);
        d[k] = -TD_H;
        xp[2 * k + 1] = update(x, d, size);
    }
    for (k = 0; k < 6; ++k) {
        nr->g[k] = COAHRS_R(0.0);
        for (l = 0; l < 6; ++l) {
            nr->h[k][l] = COAHRS_R(0.0);
            nr->plain[k][l] = COAHRS_R(0.0);
        }
    }
    nr->cost = nr->ori2 = nr->rate2 = COAHRS_R(0.0);
    nr->m = 0;
    FOR_ROWS(rs, row) {
        Frame f;
        coahrs_real e[2], w[2], jac[2][6];
        int r;
        frame_of(row, &f);
        residual(&f, x, rs->w_ref, e);
        w[0] = w_rows != NULL ? w_rows[nr->m] : COAHRS_R(1.0);
        w[1] = w_rows != NULL ? w_rows[nr->m + 1] : COAHRS_R(1.0);
        for (k = 0; k < size; ++k) {
            coahrs_real ep[2], em[2];
            residual(&f, &xp[2 * k], rs->w_ref, ep);
            residual(&f, &xp[2 * k + 1], rs->w_ref, em);
            jac[0][k] = (ep[0] - em[0]) / (COAHRS_R(2.0) * TD_H);
            jac[1][k] = (ep[1] - em[1]) / (COAHRS_R(2.0) * TD_H);
        }
        for (r = 0; r < 2; ++r) {
            nr->cost += w[r] * e[r] * e[r];
            for (k = 0; k < size; ++k) {
                nr->g[k] += jac[r][k] * w[r] * e[r];
                for (l = 0; l < size; ++l) {
                    nr->h[k][l] += jac[r][k] * w[r] * jac[r][l];
                }
            }
        }
        if (final) {
            for (r = 0; r < 2; ++r) {
                for (k = 0; k < size; ++k) {
                    for (l = 0; l < size; ++l) {
                        nr->plain[k][l] += jac[r][k] * jac[r][l];
                    }
                }
            }
            nr->ori2 += e[0] * e[0];
            nr->rate2 += e[1] * e[1];
        }
        nr->m += 2;
    }
}

/* Σ w e(x)² (w as for normal). */
static coahrs_real cost_at(const Rows *rs, const Axes *x, const coahrs_real *w_rows) {
    const coahrs_real *row;
    coahrs_real cost = COAHRS_R(0.0);
    size_t m = 0;
    FOR_ROWS(rs, row) {
        Frame f;
        coahrs_real e[2];
        frame_of(row, &f);
        residual(&f, x, rs->w_ref, e);
        if (w_rows != NULL) {
            cost += w_rows[m] * e[0] * e[0] + w_rows[m + 1] * e[1] * e[1];
        } else {
            cost += e[0] * e[0] + e[1] * e[1];
        }
        m += 2;
    }
    return cost;
}

/* Solve m z = r (n ≤ 6) by Gaussian elimination with partial pivoting (m, r destroyed). 0: singular. */
static int solve_small(coahrs_real m[6][6], coahrs_real r[6], int n, coahrs_real z[6]) {
    int i, j, k;
    for (k = 0; k < n; ++k) {
        int p = k;
        for (i = k + 1; i < n; ++i) {
            if (COAHRS_FABS(m[i][k]) > COAHRS_FABS(m[p][k])) {
                p = i;
            }
        }
        if (!(m[p][k] != COAHRS_R(0.0))) {
            return 0;
        }
        if (p != k) {
            for (j = 0; j < n; ++j) {
                const coahrs_real t = m[k][j];
                m[k][j] = m[p][j];
                m[p][j] = t;
            }
            {
                const coahrs_real t = r[k];
                r[k] = r[p];
                r[p] = t;
            }
        }
        for (i = k + 1; i < n; ++i) {
            const coahrs_real f = m[i][k] / m[k][k];
            for (j = k; j < n; ++j) {
                m[i][j] -= f * m[k][j];
            }
            r[i] -= f * r[k];
        }
    }
    for (i = n - 1; i >= 0; --i) {
        coahrs_real s = r[i];
        for (j = i + 1; j < n; ++j) {
            s -= m[i][j] * z[j];
        }
        z[i] = s / m[i][i];
    }
    return 1;
}

/* Levenberg–Marquardt from x (python least_squares.levenberg_marquardt): the minimiser and its
 * cost; robust: the last iteration's Huber weights are left in scratch where *weighted. */
static coahrs_real levenberg_marquardt(const Rows *rs, Axes *x, int size, int robust, int iterations,
                                       coahrs_real *scratch, int *weighted) {
    coahrs_real lam = COAHRS_R(1e-6);
    coahrs_real cost = COAHRS_R(0.0);
    int it, k, l;
    *weighted = 0;
    for (it = 0; it < iterations; ++it) {
        Normal nr;
        Axes x_new;
        coahrs_real cost_new, step[6], norm2;
        const coahrs_real *w;
        if (robust && it > 0) {
            *weighted = huber_weights(rs, x, scratch);
        }
        w = *weighted ? scratch : NULL;
        normal(rs, x, w, size, 0, &nr);
        cost = nr.cost;
        for (;;) {
            coahrs_real m[6][6], r[6];
            for (k = 0; k < size; ++k) {
                for (l = 0; l < size; ++l) {
                    m[k][l] = nr.h[k][l];
                }
                m[k][k] += lam * (nr.h[k][k] + COAHRS_R(1e-12));
                r[k] = -nr.g[k];
            }
            if (solve_small(m, r, size, step)) {
                x_new = update(x, step, size);
                cost_new = cost_at(rs, &x_new, w);
            } else {
                cost_new = COAHRS_REAL_MAX;
            }
            if (cost_new <= cost || lam > COAHRS_R(1e8)) {
                break;
            }
            lam *= COAHRS_R(10.0);
        }
        if (!(cost_new <= cost)) {
            if (robust && it == 0) {
                /* the unweighted start is its own minimum: on to the weights, damping afresh */
                lam = COAHRS_R(1e-6);
                continue;
            }
            break;
        }
        *x = x_new;
        cost = cost_new;
        lam = lam / COAHRS_R(10.0) > COAHRS_R(1e-9) ? lam / COAHRS_R(10.0) : COAHRS_R(1e-9);
        norm2 = COAHRS_R(0.0);
        for (k = 0; k < size; ++k) {
            norm2 += step[k] * step[k];
        }
        /* robust: not before the weights have been applied once (as the twin: from a start at the
         * unweighted minimum the first step is tiny, and a rounding of it would decide) */
        if (COAHRS_SQRT(norm2) < (robust ? TD_FINAL_TOL : TD_TOL) && !(robust && it == 0)) {
            break;
        }
    }
    return cost;
}

/* The smallest eigenvalue of the symmetric n×n a (cyclic Jacobi rotations; a destroyed). */
static coahrs_real min_eigenvalue(coahrs_real a[6][6], int n) {
    int sweep, p, q, k;
    coahrs_real lo;
    for (sweep = 0; sweep < 50; ++sweep) {
        coahrs_real off = COAHRS_R(0.0), diag = COAHRS_R(0.0);
        for (p = 0; p < n; ++p) {
            diag += a[p][p] * a[p][p];
            for (q = p + 1; q < n; ++q) {
                off += a[p][q] * a[p][q];
            }
        }
        if (!(off > COAHRS_EPS * COAHRS_EPS * diag)) {
            break;
        }
        for (p = 0; p < n; ++p) {
            for (q = p + 1; q < n; ++q) {
                coahrs_real theta, t, c, s;
                if (a[p][q] == COAHRS_R(0.0)) {
                    continue;
                }
                theta = (a[q][q] - a[p][p]) / (COAHRS_R(2.0) * a[p][q]);
                t = COAHRS_COPYSIGN(COAHRS_R(1.0), theta) / (COAHRS_FABS(theta) + COAHRS_SQRT(theta * theta + 1));
                c = COAHRS_R(1.0) / COAHRS_SQRT(t * t + 1);
                s = t * c;
                for (k = 0; k < n; ++k) {
                    const coahrs_real akp = a[k][p], akq = a[k][q];
                    a[k][p] = c * akp - s * akq;
                    a[k][q] = s * akp + c * akq;
                }
                for (k = 0; k < n; ++k) {
                    const coahrs_real apk = a[p][k], aqk = a[q][k];
                    a[p][k] = c * apk - s * aqk;
                    a[q][k] = s * apk + c * aqk;
                }
            }
        }
    }
    lo = a[0][0];
    for (p = 1; p < n; ++p) {
        if (a[p][p] < lo) {
            lo = a[p][p];
        }
    }
    return lo;
}

/* Each axis' standard deviation (rad) from σ² (JᵀWJ)⁻¹: √ of the trace of its 2×2 block. */
static void axes_std(const Normal *nr, int size, coahrs_real sigma2, coahrs_real *std1, coahrs_real *std2) {
    coahrs_real diag[4];
    int c, k, l;
    for (c = 0; c < 4; ++c) {
        coahrs_real m[6][6], r[6], z[6];
        for (k = 0; k < size; ++k) {
            for (l = 0; l < size; ++l) {
                m[k][l] = nr->h[k][l];
            }
            r[k] = k == c ? COAHRS_R(1.0) : COAHRS_R(0.0);
        }
        if (!solve_small(m, r, size, z)) {
            *std1 = *std2 = COAHRS_REAL_MAX;
            return;
        }
        diag[c] = sigma2 * z[c];
    }
    *std1 = COAHRS_SQRT(diag[0] + diag[1] > COAHRS_R(0.0) ? diag[0] + diag[1] : COAHRS_R(0.0));
    *std2 = COAHRS_SQRT(diag[2] + diag[3] > COAHRS_R(0.0) ? diag[2] + diag[3] : COAHRS_R(0.0));
}

/* 1 where the axis is to be turned round: against the hint, or (no hint) its largest component negative. */
static int flip(const coahrs_real j[3], const coahrs_real *hint) {
    if (hint != NULL) {
        return j[0] * hint[0] + j[1] * hint[1] + j[2] * hint[2] < COAHRS_R(0.0);
    }
    {
        int k = 0;
        if (COAHRS_FABS(j[1]) > COAHRS_FABS(j[k])) {
            k = 1;
        }
        if (COAHRS_FABS(j[2]) > COAHRS_FABS(j[k])) {
            k = 2;
        }
        return j[k] < COAHRS_R(0.0);
    }
}

static void fit_rows(const CoahrsTwoDofAxesParams *p, Rows *rs, int heading_offset, const CoahrsTwoDofFit *start,
                     coahrs_real *scratch, CoahrsTwoDofFit *out) {
    const int size = heading_offset ? 6 : 5;
    const coahrs_real *row;
    coahrs_real sq = COAHRS_R(0.0), lam_min, sigma2;
    size_t n = 0;
    int weighted;
    Axes x;
    Normal nr;
    int k;
    *out = td_no_fit;
    rs->every = 1;
    FOR_ROWS(rs, row) {
        Frame f;
        frame_of(row, &f);
        sq += f.w1e[0] * f.w1e[0] + f.w1e[1] * f.w1e[1] + f.w1e[2] * f.w1e[2] + f.w2e[0] * f.w2e[0] +
              f.w2e[1] * f.w2e[1] + f.w2e[2] * f.w2e[2];
        ++n;
    }
    out->samples_used = (int)n;
    if (n < TD_MIN_ROWS) {
        out->problems = COAHRS_TWO_DOF_TOO_FEW;
        return;
    }
    rs->w_ref = COAHRS_SQRT(sq / (coahrs_real)n);
    if (!(rs->w_ref > COAHRS_R(0.0))) {
        out->problems = COAHRS_TWO_DOF_NO_MOTION;
        return;
    }
    if (start == NULL) {
        /* screen the grid on every few rows, refine the best few there */
        Axes cand[TD_STARTS * TD_STARTS * TD_OFFSETS];
        coahrs_real cost[TD_STARTS * TD_STARTS * TD_OFFSETS];
        int taken[TD_STARTS * TD_STARTS * TD_OFFSETS] = {0};
        const int offsets = heading_offset ? TD_OFFSETS : 1;
        int a, b, d, c = 0, best = -1, r;
        coahrs_real best_cost = COAHRS_R(0.0);
        rs->every = n / TD_COARSE_ROWS > 1 ? n / TD_COARSE_ROWS : 1;
        for (a = 0; a < TD_STARTS; ++a) {
            for (b = 0; b < TD_STARTS; ++b) {
                for (d = 0; d < offsets; ++d) {
                    for (k = 0; k < 3; ++k) {
                        cand[c].j1[k] = td_starts[a][k];
                        cand[c].j2[k] = td_starts[b][k];
                    }
                    cand[c].delta = (coahrs_real)d * (COAHRS_R(0.5) * PI_R);
                    cand[c].gamma = COAHRS_R(0.5) * PI_R;
                    cost[c] = levenberg_marquardt(rs, &cand[c], size, 0, TD_SCREEN_ITERATIONS, scratch, &weighted);
                    ++c;
                }
            }
        }
        /* the TD_REFINED cheapest (ties: the earlier, as a stable sort), each refined */
        for (r = 0; r < TD_REFINED && r < c; ++r) {
            int i, pick = -1;
            coahrs_real refined;
            for (i = 0; i < c; ++i) {
                if (!taken[i] && (pick < 0 || cost[i] < cost[pick])) {
                    pick = i;
                }
            }
            taken[pick] = 1;
            refined = levenberg_marquardt(rs, &cand[pick], size, 0, TD_REFINE_ITERATIONS, scratch, &weighted);
            if (best < 0 || refined < best_cost) {
                best = pick;
                best_cost = refined;
            }
        }
        x = cand[best < 0 ? 0 : best];
        rs->every = 1;
    } else {
        for (k = 0; k < 3; ++k) {
            x.j1[k] = start->parent_axis[k];
            x.j2[k] = start->child_axis[k];
        }
        x.delta = heading_offset ? start->heading_offset : COAHRS_R(0.0);
        x.gamma = start->axes_angle;
    }
    (void)levenberg_marquardt(rs, &x, size, 1, p->iterations, scratch, &weighted);
    normal(rs, &x, weighted ? scratch : NULL, size, 1, &nr);
    sigma2 = nr.cost / (coahrs_real)(nr.m > (size_t)size + 1 ? nr.m - (size_t)size : 1);
    axes_std(&nr, size, sigma2, &out->axis_std_parent, &out->axis_std_child);
    lam_min = min_eigenvalue(nr.plain, size);
    if (!(lam_min > COAHRS_R(0.0))) {
        lam_min = COAHRS_R(0.0);
    }
    {
        const int f1 = flip(x.j1, start != NULL ? start->parent_axis : NULL);
        const int f2 = flip(x.j2, start != NULL ? start->child_axis : NULL);
        for (k = 0; k < 3; ++k) {
            out->parent_axis[k] = f1 ? -x.j1[k] : x.j1[k];
            out->child_axis[k] = f2 ? -x.j2[k] : x.j2[k];
        }
        out->axes_angle = f1 != f2 ? PI_R - x.gamma : x.gamma;
    }
    out->heading_offset = heading_offset ? COAHRS_ATAN2(COAHRS_SIN(x.delta), COAHRS_COS(x.delta)) : COAHRS_R(0.0);
    out->orientation_residual_rms = COAHRS_SQRT(nr.ori2 / (coahrs_real)n);
    out->rate_residual_rms = COAHRS_SQRT(nr.rate2 / (coahrs_real)n) * rs->w_ref;
    out->excitation = COAHRS_SQRT(lam_min / (coahrs_real)n);
    out->residual_axis_tilt = out->excitation > COAHRS_R(0.0) ? out->orientation_residual_rms / out->excitation
                                                              : COAHRS_REAL_MAX;
    if (out->excitation < p->min_excitation) {
        out->problems |= COAHRS_TWO_DOF_EXCITATION;
    } else if (out->residual_axis_tilt > p->max_residual_tilt) {
        out->problems |= COAHRS_TWO_DOF_LOOSE;
    }
    if ((out->axis_std_parent > out->axis_std_child ? out->axis_std_parent : out->axis_std_child) > p->max_axis_std) {
        out->problems |= COAHRS_TWO_DOF_UNCERTAIN;
    }
    /* NaN passes every comparison above: an overflow must not become an accepted fit */
    {
        const coahrs_real all[] = {out->parent_axis[0], out->parent_axis[1], out->parent_axis[2], out->child_axis[0],
                                   out->child_axis[1], out->child_axis[2], out->axes_angle, out->heading_offset,
                                   out->excitation, out->orientation_residual_rms, out->rate_residual_rms,
                                   out->axis_std_parent, out->axis_std_child};
        size_t i;
        for (i = 0; i < sizeof all / sizeof all[0]; ++i) {
            if (!isfinite(all[i]) && all[i] != COAHRS_REAL_MAX) {
                out->problems |= COAHRS_TWO_DOF_NOT_FINITE;
            }
        }
    }
}

int coahrs_two_dof_axes_fit(const CoahrsTwoDofAxesParams *params, const coahrs_real *rows, size_t n,
                            int heading_offset, const CoahrsTwoDofFit *start, coahrs_real *scratch,
                            CoahrsTwoDofFit *out) {
    Rows rs;
    const CoahrsTwoDofAxesParams *p = params != NULL ? params : &coahrs_two_dof_axes_params_default;
    if ((rows == NULL && n > 0) || scratch == NULL || out == NULL) {
        return COAHRS_ERR_NULL;
    }
    if (coahrs_two_dof_axes_params_check(p).status != COAHRS_OK) {
        return COAHRS_ERR_PARAM;
    }
    rs.base = rows;
    rs.capacity = n > 0 ? n : 1;
    rs.first = 0;
    rs.n = n;
    rs.every = 1;
    rs.w_ref = COAHRS_R(0.0);
    fit_rows(p, &rs, heading_offset, start, scratch, out);
    return COAHRS_OK;
}

/* ---- the window and its schedule -------------------------------------------------------- */

uint32_t coahrs_two_dof_axes_update(CoahrsTwoDofAxes *ta, const coahrs_real gyr_parent[3],
                                    const coahrs_real gyr_child[3], const coahrs_real quat_parent[4],
                                    const coahrs_real quat_child[4], coahrs_real dt) {
    CoahrsTwoDofAxesState *s = &ta->state;
    const coahrs_real step = dt > COAHRS_R(0.0) && isfinite(dt) ? dt : COAHRS_R(0.0);
    uint32_t flags = 0;
    coahrs_real period;
    s->since_kept += step;
    s->since_fit += step;
    s->elapsed += step;
    if (s->since_kept >= COAHRS_R(1.0) / ta->params.rate_hz) {
        coahrs_real row[COAHRS_TWO_DOF_COLUMNS];
        int k, finite = 1;
        s->since_kept = COAHRS_R(0.0);
        for (k = 0; k < 3; ++k) {
            row[k] = gyr_parent[k];
            row[3 + k] = gyr_child[k];
        }
        for (k = 0; k < 4; ++k) {
            row[6 + k] = quat_parent[k];
            row[10 + k] = quat_child[k];
        }
        for (k = 0; k < COAHRS_TWO_DOF_COLUMNS; ++k) {
            finite = finite && isfinite(row[k]);
        }
        if (finite) {
            const int cap = ta->capacity;
            if (s->count == cap) {
                s->first = (s->first + 1) % cap;
                --s->count;
            }
            for (k = 0; k < COAHRS_TWO_DOF_COLUMNS; ++k) {
                s->rows[(s->first + s->count) % cap][k] = row[k];
            }
            ++s->count;
            flags |= COAHRS_TWO_DOF_KEPT;
        }
    }
    /* until a fit is accepted, at first_fit_s, then at twice the data each time (up to the
     * window), so a movement that never determines the axes costs a search per window */
    if (!s->pending) {
        period = ta->params.fit_period_s;
    } else {
        int r;
        period = ta->params.first_fit_s;
        for (r = 1; r < s->refused && period < ta->params.window_s; ++r) {
            period *= COAHRS_R(2.0);
        }
        if (period > ta->params.window_s) {
            period = ta->params.window_s;
        }
    }
    if (s->since_fit >= period && s->elapsed >= ta->params.first_fit_s) {
        flags |= COAHRS_TWO_DOF_DUE;
    }
    return flags;
}

uint32_t coahrs_two_dof_axes_solve(CoahrsTwoDofAxes *ta, int heading_offset, CoahrsTwoDofFit *out) {
    CoahrsTwoDofAxesState *s = &ta->state;
    CoahrsTwoDofFit fit;
    Rows rs;
    const int first = s->pending;
    s->since_fit = COAHRS_R(0.0);
    rs.base = &s->rows[0][0];
    rs.capacity = (size_t)ta->capacity;
    rs.first = (size_t)s->first;
    rs.n = (size_t)s->count;
    rs.every = 1;
    rs.w_ref = COAHRS_R(0.0);
    fit_rows(&ta->params, &rs, heading_offset, s->have_fit ? &s->fit : NULL, ta->scratch, &fit);
    if (out != NULL) {
        *out = fit;
    }
    if (fit.problems != 0) {
        s->refused += first;
        return 0;
    }
    s->fit = fit;
    s->have_fit = 1;
    s->pending = 0;
    return COAHRS_TWO_DOF_ACCEPTED | (first ? COAHRS_TWO_DOF_FIRST : 0u);
}
