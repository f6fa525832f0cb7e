"""A hinge's axes on the fly from two gyroscopes, in plain Python: the readable twin of
``core/src/hinge_axes.c`` (same names, same order of operations; the tests hold the core to it).

Seel, Schauer, Raisch (2012): the hinge passes on every rotation but the one about itself, so the
two segments' angular rates perpendicular to the axis are equally large,
``‖ω_p × j_p‖ = ‖ω_c × j_c‖``. Squared, the constraint is linear in the axes' outer products
``J = j jᵀ``: ``ω_pᵀ J_p ω_p − ω_cᵀ J_c ω_c = ‖ω_p‖² − ‖ω_c‖²``, one equation ``h · x = y`` per
sample in the 12 distinct entries ``x`` of ``(J_p, J_c)``. The least-squares cost of every sample
so far is then the quadratic form ``xᵀ A x − 2 bᵀ x + c`` of ``A = Σ w h hᵀ``, ``b = Σ w h y``,
``c = Σ w y²`` (exponentially forgotten): the estimator keeps those 91 numbers, never the samples.
The weight ``w = 1 / (‖ω_p‖² + ‖ω_c‖² + rate_floor²)`` makes the squared residual Seel's own,
``(a² − b²)² / (a² + b²) ≈ 2 (a − b)²``.

Each ``solve_period``: the linear solution ``(A + ε I) x = b`` gives the axes as the principal
eigenvectors of its ``J_p``, ``J_c`` (A's one null direction, ``J = I`` for both, leaves them
alone); then Levenberg–Marquardt steps on the cost over the two unit axes, from that and from the
last estimate, the lower cost kept. The axes are trusted once their standard deviation (the cost
over ``m`` independent residuals, one per ``corr_time``, times the inverse Gauss–Newton matrix)
is below ``ready_sigma``.

Use :class:`coahrs._core.HingeAxes` (or a chain's ``estimate_axes``) for real work.
"""

from __future__ import annotations

import math
import sys

__all__ = ["HINGE_AXES_DEFAULTS", "ReferenceHingeAxes", "SOLVED", "READY", "MISMATCH"]

SOLVED = 1 << 0    #: the axes were solved for on this sample
READY = 1 << 1     #: the axes are trusted (mismatch_time of data, sigma ≤ ready_sigma, fit_residual ≤ mismatch_ratio)
MISMATCH = 1 << 2  #: fit_residual > mismatch_ratio with mismatch_time of data: not a hinge

#: Parameters (C field names, SI units) and why.
HINGE_AXES_DEFAULTS = {
    # The cost forgets over a minute: a sensor that slipped on its segment is re-learned within
    # about that, and a minute of ordinary movement determines the axes to a tenth of a degree.
    "window_tau": 60.0,
    # Solving costs about 20 µs in double on a PC; twice a second follows any change the window allows.
    "solve_period": 0.5,
    # The first solve once a second of data is in (the simulator's knee: sub-degree within 1-3 s).
    "min_time": 1.0,
    # Axes within 1° shift the heading offset by less than that (bench/joint_accuracy.py).
    "ready_sigma": math.radians(1.0),
    # Residuals of consecutive samples are not independent: movement errors hold for about a tenth
    # of a second (with it, sigma at 3-10 s is 1-2 times the simulator's actual axis error).
    "corr_time": 0.1,
    # Below 0.1 rad/s (6 °/s) a sample weighs like rest, where only noise is measured.
    "rate_floor": 0.1,
    # fit_residual, the share of the rates Seel's constraint leaves unexplained, is 0.005-0.015
    # for the simulator's hinges and 0.3-0.5 for a ball or 2-DoF joint moved freely (0.04-0.05 for
    # an ankle in gait, moving nearly as a hinge): above 0.15 the joint is said not to be a hinge.
    # Either verdict, and trusting the axes, waits for 3 s of data: in 1 s two slow, unrelated
    # movements fitted a hinge in 13 of 200 random cases (sigma 0.5-0.8°), in 3 s none.
    "mismatch_ratio": 0.15,
    "mismatch_time": 3.0,
    # A slow movement of a few seconds can leave a second, distinct pair of axes that fits as well
    # as the true one, or better (the random hinges of tests/test_hinge_axes.py: 61° off after 5 s,
    # its local standard deviation 0.4°): the axes are trusted only where every distinct minimum
    # from a grid of starts costs at least four times theirs (in 60 random hinges at 3 and 5 s,
    # that left 2 of 55 trusted estimates more than 2° off, none more than 3°).
    "ambiguity_ratio": 0.25,
}

_REG = 1e-3
_GN_STEPS = 3
_GN_TRIES = 5
_POWER_ITERATIONS = 40
_STARTS = ((1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0),
           (0.5773502691896258, 0.5773502691896258, 0.5773502691896258))
_START_STEPS = 10
_DISTINCT_COS = 0.984807753012208  # cos 10°
_REAL_MAX = sys.float_info.max


def _packed(i, j):
    """Index of ``A[i, j]`` in the packed upper triangle (row by row)."""
    return i * (23 - i) // 2 + j if i <= j else j * (23 - j) // 2 + i


def _feat(w):
    return [w[0] * w[0], w[1] * w[1], w[2] * w[2], 2.0 * w[0] * w[1], 2.0 * w[0] * w[2], 2.0 * w[1] * w[2]]


def _vech(j):
    return [j[0] * j[0], j[1] * j[1], j[2] * j[2], j[0] * j[1], j[0] * j[2], j[1] * j[2]]


def _dvech(j, t):
    return [2.0 * j[0] * t[0], 2.0 * j[1] * t[1], 2.0 * j[2] * t[2], j[0] * t[1] + j[1] * t[0],
            j[0] * t[2] + j[2] * t[0], j[1] * t[2] + j[2] * t[1]]


def _cholesky_solve(m, n, r):
    """``M z = r`` for symmetric positive definite ``M`` (a flat row-major list, overwritten by its
    Cholesky factor); None when ``M`` is not positive definite."""
    for j in range(n):
        d = m[j * n + j]
        for k in range(j):
            d -= m[j * n + k] * m[j * n + k]
        if not d > 0.0:
            return None
        d = math.sqrt(d)
        m[j * n + j] = d
        for i in range(j + 1, n):
            v = m[i * n + j]
            for k in range(j):
                v -= m[i * n + k] * m[j * n + k]
            m[i * n + j] = v / d
    z = [0.0] * n
    for i in range(n):
        v = r[i]
        for k in range(i):
            v -= m[i * n + k] * z[k]
        z[i] = v / m[i * n + i]
    for i in range(n - 1, -1, -1):
        v = z[i]
        for k in range(i + 1, n):
            v -= m[k * n + i] * z[k]
        z[i] = v / m[i * n + i]
    return z


def _normalise(v):
    n = math.sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2])
    if not (n > 0.0 and n <= _REAL_MAX):
        return None
    return [v[0] / n, v[1] / n, v[2] / n]


def _principal_axis(e):
    """The principal eigenvector of the symmetric matrix of six entries ``e`` (vech order): power
    iteration on ``e + ‖e‖_F I`` (all eigenvalues ≥ 0) from its longest column."""
    m = [e[0], e[3], e[4], e[3], e[1], e[5], e[4], e[5], e[2]]
    shift = math.sqrt(e[0] * e[0] + e[1] * e[1] + e[2] * e[2] + 2.0 * (e[3] * e[3] + e[4] * e[4] + e[5] * e[5]))
    m[0] += shift
    m[4] += shift
    m[8] += shift
    best, v = -1.0, None
    for k in range(3):
        n2 = m[k] * m[k] + m[3 + k] * m[3 + k] + m[6 + k] * m[6 + k]
        if n2 > best:
            best, v = n2, [m[k], m[3 + k], m[6 + k]]
    v = _normalise(v)
    for _ in range(_POWER_ITERATIONS):
        if v is None:
            return None
        v = _normalise([m[0] * v[0] + m[1] * v[1] + m[2] * v[2], m[3] * v[0] + m[4] * v[1] + m[5] * v[2],
                        m[6] * v[0] + m[7] * v[1] + m[8] * v[2]])
    return v


def _tangents(j):
    a = (1.0, 0.0, 0.0) if j[0] * j[0] < 0.81 else (0.0, 1.0, 0.0)
    t1 = _normalise([j[1] * a[2] - j[2] * a[1], j[2] * a[0] - j[0] * a[2], j[0] * a[1] - j[1] * a[0]])
    t2 = [j[1] * t1[2] - j[2] * t1[1], j[2] * t1[0] - j[0] * t1[2], j[0] * t1[1] - j[1] * t1[0]]
    return t1, t2


def _distinct(a, b):
    """Two axes pairs ``(parent, child)`` more than 10° apart on either axis, whatever the signs."""
    dp = a[0][0] * b[0][0] + a[0][1] * b[0][1] + a[0][2] * b[0][2]
    dc = a[1][0] * b[1][0] + a[1][1] * b[1][1] + a[1][2] * b[1][2]
    return abs(dp) < _DISTINCT_COS or abs(dc) < _DISTINCT_COS


def _align(v, ref):
    return [-v[0], -v[1], -v[2]] if v[0] * ref[0] + v[1] * ref[1] + v[2] * ref[2] < 0.0 else v


class ReferenceHingeAxes:
    """The estimator of ``hinge_axes.c``: :meth:`update` once per sample of both gyroscopes;
    :attr:`parent_axis`, :attr:`child_axis` (unit) and :attr:`sigma` (rad) after it."""

    def __init__(self, params=None):
        self.p = dict(HINGE_AXES_DEFAULTS)
        self.p.update(params or {})
        self.reset()

    def reset(self):
        self.info = [0.0] * 78
        self.rhs = [0.0] * 12
        self.y2 = self.count = self.time = self.elapsed = self.motion = 0.0
        self.fit_residual = 0.0
        self.ambiguity = 1.0
        self.parent_axis = [0.0, 0.0, 1.0]
        self.child_axis = [0.0, 0.0, 1.0]
        self.sigma = _REAL_MAX
        self.have_axes = 0

    def _cost(self, jp, jc):
        x = _vech(jp) + _vech(jc)
        acc = 0.0
        for i in range(12):
            ax = 0.0
            for k in range(12):
                ax += self.info[_packed(i, k)] * x[k]
            acc += x[i] * (ax - 2.0 * self.rhs[i])
        return acc + self.y2

    def _gauss_newton(self, jp, jc):
        """``(t, g, H)``: the four tangents, ``g = Jxᵀ (A x − b)`` and ``H = Jxᵀ A Jx``."""
        x = _vech(jp) + _vech(jc)
        t = list(_tangents(jp)) + list(_tangents(jc))
        jx = [[0.0] * 4 for _ in range(12)]
        for k in range(4):
            d = _dvech(jp if k < 2 else jc, t[k])
            for i in range(6):
                jx[(0 if k < 2 else 6) + i][k] = d[i]
        r = [0.0] * 12
        aj = [[0.0] * 4 for _ in range(12)]
        for i in range(12):
            ax = 0.0
            for k in range(12):
                ax += self.info[_packed(i, k)] * x[k]
            r[i] = ax - self.rhs[i]
            for l in range(4):
                v = 0.0
                for k in range(12):
                    v += self.info[_packed(i, k)] * jx[k][l]
                aj[i][l] = v
        g = [0.0] * 4
        h = [0.0] * 16
        for k in range(4):
            v = 0.0
            for i in range(12):
                v += jx[i][k] * r[i]
            g[k] = v
            for l in range(4):
                w = 0.0
                for i in range(12):
                    w += jx[i][k] * aj[i][l]
                h[k * 4 + l] = w
        return t, g, h

    def _refine(self, jp, jc, steps):
        """Levenberg–Marquardt on the two unit spheres from ``(jp, jc)``: ``(jp, jc, cost)``."""
        mu = 1e-3
        c_best = self._cost(jp, jc)
        for _ in range(steps):
            t, g, h = self._gauss_newton(jp, jc)
            htrace = (h[0] + h[5] + h[10] + h[15]) / 4.0
            for _ in range(_GN_TRIES):
                hd = list(h)
                ng = [0.0] * 4
                for i in range(4):
                    hd[i * 5] += mu * htrace
                    ng[i] = -g[i]
                d = _cholesky_solve(hd, 4, ng)
                if d is None:
                    mu *= 10.0
                    continue
                np_ = _normalise([jp[i] + d[0] * t[0][i] + d[1] * t[1][i] for i in range(3)])
                nc = _normalise([jc[i] + d[2] * t[2][i] + d[3] * t[3][i] for i in range(3)])
                if np_ is None or nc is None:
                    mu *= 10.0
                    continue
                c_new = self._cost(np_, nc)
                if c_new <= c_best:
                    jp, jc, c_best = np_, nc, c_new
                    mu = mu / 10.0 if mu / 10.0 > 1e-6 else 1e-6
                    break
                mu *= 10.0
        return jp, jc, c_best

    def _solve(self):
        trace = 0.0
        for i in range(12):
            trace += self.info[_packed(i, i)]
        if not trace > 0.0:
            return
        # (1) the linear solution's principal axes
        m = [0.0] * 144
        for i in range(12):
            for k in range(12):
                m[i * 12 + k] = self.info[_packed(i, k)]
            m[i * 12 + i] += _REG * trace / 12.0
        x = _cholesky_solve(m, 12, self.rhs)
        jp = jc = None
        if x is not None:
            jp, jc = _principal_axis(x[:6]), _principal_axis(x[6:])
        lifted = jp is not None and jc is not None
        if not lifted and not self.have_axes:
            return
        # (2) Levenberg–Marquardt from the last estimate, from the linear solution and from a grid
        # of starts; the lowest cost wins (the last estimate on a tie). Where a distinct minimum
        # costs nearly as little, the data cannot tell the two apart yet: `ambiguity` says so.
        starts = []
        if self.have_axes:
            starts.append((list(self.parent_axis), list(self.child_axis), _GN_STEPS))
        if lifted:
            starts.append((jp, jc, _GN_STEPS))
        starts += [(list(a), list(b), _START_STEPS) for a in _STARTS for b in _STARTS]
        found = [self._refine(a, b, steps) for a, b, steps in starts]
        best = 0
        for k in range(1, len(found)):
            if found[k][2] < found[best][2]:
                best = k
        jp, jc, c_best = found[best]
        other = _REAL_MAX
        for f in found:
            if _distinct((f[0], f[1]), (jp, jc)) and f[2] < other:
                other = f[2]
        self.ambiguity = 0.0 if other == _REAL_MAX else (c_best / other if other > 0.0 else 1.0)
        if self.have_axes:
            jp, jc = _align(jp, self.parent_axis), _align(jc, self.child_axis)
        self.parent_axis, self.child_axis = list(jp), list(jc)
        self.have_axes = 1
        # the axes' covariance C H⁻¹ / m, m independent residuals: one per corr_time, at most one per sample
        m_ind = self.time / self.p["corr_time"]
        if m_ind > self.count:
            m_ind = self.count
        if m_ind < 1.0:
            m_ind = 1.0
        _, _, h = self._gauss_newton(jp, jc)
        var_p = var_c = 0.0
        ok = True
        for k in range(4):
            col = _cholesky_solve(list(h), 4, [1.0 if i == k else 0.0 for i in range(4)])
            if col is None:
                ok = False
                break
            if k < 2:
                var_p += col[k]
            else:
                var_c += col[k]
        c_best = c_best if c_best > 0.0 else 0.0
        self.fit_residual = math.sqrt(c_best / self.motion) if self.motion > 0.0 else 0.0
        self.sigma = math.sqrt((var_p if var_p > var_c else var_c) * c_best / m_ind) if ok else _REAL_MAX

    def update(self, gyr_parent, gyr_child, dt):
        """One sample of both gyroscopes (rad/s, each in its sensor's axes); returns SOLVED, READY, MISMATCH bits."""
        flags = 0
        if dt > 0.0 and dt <= _REAL_MAX:
            finite = all(math.isfinite(v) for v in gyr_parent) and all(math.isfinite(v) for v in gyr_child)
            np2 = nc2 = 0.0
            for i in range(3):
                np2 += gyr_parent[i] * gyr_parent[i]
                nc2 += gyr_child[i] * gyr_child[i]
            if finite and np2 <= _REAL_MAX and nc2 <= _REAL_MAX:
                lam = math.exp(-dt / self.p["window_tau"])
                fc = _feat(gyr_child)
                h = _feat(gyr_parent) + [-v for v in fc]
                y = np2 - nc2
                w = 1.0 / (np2 + nc2 + self.p["rate_floor"] * self.p["rate_floor"])
                for i in range(12):
                    wh = w * h[i]
                    for k in range(i, 12):
                        idx = _packed(i, k)
                        self.info[idx] = lam * self.info[idx] + wh * h[k]
                    self.rhs[i] = lam * self.rhs[i] + wh * y
                self.y2 = lam * self.y2 + w * y * y
                self.motion = lam * self.motion + w * (np2 + nc2)
                self.count = lam * self.count + 1.0
                self.time = lam * self.time + dt
                self.elapsed += dt
                if self.elapsed >= self.p["solve_period"] and self.time >= self.p["min_time"]:
                    self._solve()
                    self.elapsed = 0.0
                    flags |= SOLVED
        # only data of mismatch_time tells a hinge from two segments that move alike for a moment
        if self.have_axes and self.time >= self.p["mismatch_time"]:
            if self.fit_residual > self.p["mismatch_ratio"]:
                flags |= MISMATCH
            elif self.sigma <= self.p["ready_sigma"] and self.ambiguity <= self.p["ambiguity_ratio"]:
                flags |= READY
        return flags
