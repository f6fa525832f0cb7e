"""Figures of an estimate, its reference, the raw sensors and the linearised filters.

Every function returns a :class:`matplotlib.figure.Figure` built directly (no ``pyplot``, no
display, no global figure registry), so it works on a headless machine and in any thread; save it
with :func:`save_figure` (PNG or SVG) or show it in a notebook, where a ``Figure`` displays itself.

- :func:`plot_quaternions` — the paper's Fig. 9: (a) the four components of the estimate and the
  reference, (b) the component errors ``q̂ − q_ref`` with the sign of ``q̂`` matched to the
  reference sample by sample (``q`` and ``−q`` are one attitude);
- :func:`plot_euler` — Figs. 10–11: (a) roll, pitch, yaw (ZYX, degrees) of both, (b) their
  differences wrapped to ±180°;
- :func:`plot_sensors` — the raw gyroscope, accelerometer and magnetometer of a recording;
- :func:`plot_joint_angles` — a body model's joint angles over time, one axis per joint;
- :func:`plot_bode` / :func:`bode_data` — the linearised complementary filters of eqs. 18–21,
  ``F1 = K/(s + K)`` on the LMA output and ``F2 = s/(s + K)`` on the integrated gyroscope, per
  axis of the loop (heading, two tilt axes), with the crossover ``f_c = K/2π``.

Colours are the same in every figure and in the HTML report: the estimate is blue, the reference
orange, errors red; sensor and body axes x, y, z are red, green, blue.  NaN reference samples
(optical markers lost) are drawn as gaps.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from .files import atomic_write
from .frames import check_frame
from .metrics import euler_deg, euler_errors_deg, quat_component_errors
from .quaternion import normalized_rows, quat_rows

__all__ = [
    "ESTIMATE_COLOR",
    "REFERENCE_COLOR",
    "ERROR_COLOR",
    "AXIS_COLORS",
    "plot_quaternions",
    "plot_euler",
    "plot_sensors",
    "plot_joint_angles",
    "plot_bode",
    "bode_data",
    "save_figure",
]

#: Colour of the estimate in every figure (and the report's 3-D view).
ESTIMATE_COLOR = "#1f77b4"
#: Colour of the reference.
REFERENCE_COLOR = "#ff7f0e"
#: Colour of error curves.
ERROR_COLOR = "#d62728"
#: Colours of the x, y, z axes (sensor data, body axes of the 3-D view).
AXIS_COLORS = ("#d62728", "#2ca02c", "#1f77b4")
# Colours of the loop's eigen-axes in the Bode plot.
_LOOP_AXIS_COLORS = ("#9467bd", "#2ca02c", "#8c564b")
_LOOP_AXIS_NAMES = ("heading", "tilt_1", "tilt_2")

_COMPONENTS = ("w", "x", "y", "z")
_ANGLES = ("roll", "pitch", "yaw")


# --------------------------------------------------------------------------------------------
# helpers
# --------------------------------------------------------------------------------------------


def _figure(figsize):
    from matplotlib.figure import Figure

    try:
        return Figure(figsize=figsize, layout="constrained")
    except TypeError:  # matplotlib < 3.5
        return Figure(figsize=figsize, constrained_layout=True)


def _time_axis(t_s, n):
    """``(t, xlabel)``: the given times (s) or, when None, the sample index."""
    if t_s is None:
        return np.arange(n, dtype=float), "sample"
    t = np.asarray(t_s, dtype=float)
    if t.ndim != 1 or t.shape[0] != n:
        raise ValueError(f"t_s must be shaped ({n},), got shape {t.shape}")
    return t, "time (s)"


def _legend_above(ax):
    """Legend in one row above the axes' top right corner, clear of the data."""
    ax.legend(loc="lower right", bbox_to_anchor=(1.0, 1.0), ncol=2, fontsize="small", frameon=False,
              borderaxespad=0.1, handlelength=1.5)


def _break_wraps(t, y, limit=180.0):
    """Insert NaN where an angle jumps by more than ``limit`` (a ±180° wrap), so no vertical line
    is drawn across the axis."""
    y = np.asarray(y, dtype=float)
    d = np.abs(np.diff(y))
    jumps = np.nonzero(np.nan_to_num(d) > limit)[0] + 1
    if jumps.size == 0:
        return t, y
    return np.insert(t, jumps, np.nan), np.insert(y, jumps, np.nan)


# --------------------------------------------------------------------------------------------
# Fig. 9: quaternion components and their errors
# --------------------------------------------------------------------------------------------


def plot_quaternions(t_s, quat, reference=None, *, title=None):
    """The quaternion components of the estimate against the reference, like the paper's Fig. 9.

    Parameters
    ----------
    t_s : array_like, shape (N,), or None
        Time (s) of each sample; None plots against the sample index.
    quat : array_like, shape (N, 4)
        Estimate ``[w, x, y, z]``.
    reference : array_like, shape (N, 4), optional
        Reference in the same earth frame; NaN rows are drawn as gaps.
    title : str, optional
        Figure title.

    Returns
    -------
    matplotlib.figure.Figure
        Without reference: 4 axes (one per component).  With reference: 4 rows × 2 columns,
        (a) estimate and reference per component — the reference drawn with its sign matched to
        the estimate so that the curves overlay — and (b) the error ``s·q̂ − q_ref``.  Lines carry
        ``gid`` ``"estimate-<c>"``, ``"reference-<c>"``, ``"error-<c>"`` for ``c`` in ``w x y z``.
    """
    q = normalized_rows(quat_rows("quat", quat))
    n = q.shape[0]
    t, xlabel = _time_axis(t_s, n)
    ref = None if reference is None else normalized_rows(quat_rows("reference", reference, n))

    ncols = 1 if ref is None else 2
    fig = _figure((6.5 * ncols if ncols == 2 else 9.0, 7.0))
    axes = fig.subplots(4, ncols, sharex=True, squeeze=False)
    if ref is not None:
        dot = np.sum(q * ref, axis=1)
        ref_matched = np.where((dot < 0.0)[:, None], -ref, ref)
        err = quat_component_errors(q, ref)
    for i, c in enumerate(_COMPONENTS):
        ax = axes[i, 0]
        if ref is not None:
            ax.plot(t, ref_matched[:, i], color=REFERENCE_COLOR, lw=2.0, alpha=0.8,
                    label="reference", gid=f"reference-{c}")
        ax.plot(t, q[:, i], color=ESTIMATE_COLOR, lw=1.0, label="estimate", gid=f"estimate-{c}")
        ax.set_ylabel(f"$q_{c}$")
        ax.set_ylim(-1.05, 1.05)
        ax.grid(True, alpha=0.3)
        if ref is not None:
            axe = axes[i, 1]
            axe.plot(t, err[:, i], color=ERROR_COLOR, lw=0.8, label="error", gid=f"error-{c}")
            axe.axhline(0.0, color="0.5", lw=0.6)
            axe.set_ylabel(f"$\\Delta q_{c}$")
            axe.grid(True, alpha=0.3)
    for ax in axes[-1]:
        ax.set_xlabel(xlabel)
    if ref is None:
        axes[0, 0].set_title("quaternion components of the estimate", loc="left")
    else:
        axes[0, 0].set_title("(a) components: estimate and reference", loc="left")
        axes[0, 1].set_title("(b) error $\\hat q - q_{ref}$ (sign of $\\hat q$ matched)", loc="left")
    _legend_above(axes[0, 0])
    fig.suptitle(title or "Quaternion [w, x, y, z], sensor → earth")
    return fig


# --------------------------------------------------------------------------------------------
# Figs. 10–11: Euler angles and their errors
# --------------------------------------------------------------------------------------------


def plot_euler(t_s, quat, reference=None, *, frame="NED", title=None):
    """Roll, pitch and yaw (ZYX, degrees) of the estimate and the reference, like Figs. 10–11.

    Parameters
    ----------
    t_s : array_like, shape (N,), or None
        Time (s) of each sample; None plots against the sample index.
    quat : array_like, shape (N, 4)
        Estimate ``[w, x, y, z]``, sensor → ``frame``.
    reference : array_like, shape (N, 4), optional
        Reference in the same frame; NaN rows are drawn as gaps.
    frame : {"NED", "ENU", "NWU"}
        Earth frame of both, for the labels (the angles are those of :func:`coahrs.euler_from_quat`).
    title : str, optional
        Figure title.

    Returns
    -------
    matplotlib.figure.Figure
        3 axes without reference; 3 rows × 2 columns with it: (a) angles, (b) estimate minus
        reference wrapped to ±180°.  Lines carry ``gid`` ``"estimate-<a>"``, ``"reference-<a>"``,
        ``"error-<a>"`` for ``a`` in ``roll pitch yaw``; angle curves are broken (NaN inserted) at
        ±180° wraps, error curves hold exactly one value per sample.
    """

    frame = check_frame(frame, "frame")
    q = quat_rows("quat", quat)
    n = q.shape[0]
    t, xlabel = _time_axis(t_s, n)
    eul = euler_deg(q)
    ref = None if reference is None else quat_rows("reference", reference, n)
    ncols = 1 if ref is None else 2
    fig = _figure((6.5 * ncols if ncols == 2 else 9.0, 6.0))
    axes = fig.subplots(3, ncols, sharex=True, squeeze=False)
    if ref is not None:
        eul_ref = euler_deg(ref)
        err = euler_errors_deg(q, ref)
    yaw_desc = {"NED": "clockwise from north", "ENU": "counter-clockwise from east",
                "NWU": "counter-clockwise from north"}[frame]
    for i, a in enumerate(_ANGLES):
        ax = axes[i, 0]
        lim = 90.0 if a == "pitch" else 180.0
        if ref is not None:
            ax.plot(*_break_wraps(t, eul_ref[:, i]), color=REFERENCE_COLOR, lw=2.0, alpha=0.8,
                    label="reference", gid=f"reference-{a}")
        ax.plot(*_break_wraps(t, eul[:, i]), color=ESTIMATE_COLOR, lw=1.0, label="estimate",
                gid=f"estimate-{a}")
        ax.set_ylabel(f"{a} (°)")
        ax.set_ylim(-lim * 1.05, lim * 1.05)
        ax.set_yticks(np.arange(-lim, lim + 1, 45.0 if a == "pitch" else 90.0))
        ax.grid(True, alpha=0.3)
        if ref is not None:
            axe = axes[i, 1]
            axe.plot(t, err[:, i], color=ERROR_COLOR, lw=0.8, label="error", gid=f"error-{a}")
            axe.axhline(0.0, color="0.5", lw=0.6)
            axe.set_ylabel(f"Δ{a} (°)")
            axe.grid(True, alpha=0.3)
    for ax in axes[-1]:
        ax.set_xlabel(xlabel)
    if ref is None:
        axes[0, 0].set_title("Euler angles of the estimate", loc="left")
    else:
        axes[0, 0].set_title("(a) Euler angles: estimate and reference", loc="left")
        axes[0, 1].set_title("(b) error: estimate − reference, wrapped to ±180°", loc="left")
    _legend_above(axes[0, 0])
    fig.suptitle(title or f"Roll, pitch, yaw (ZYX) in {frame}; yaw {yaw_desc}")
    return fig


# --------------------------------------------------------------------------------------------
# raw sensors
# --------------------------------------------------------------------------------------------


def plot_sensors(rec, *, title=None):
    """Raw gyroscope (rad/s), accelerometer (m/s²) and magnetometer (unit as given) over time.

    Parameters
    ----------
    rec : coahrs.io.Recording
        The recording; ``rec.mag`` may be None (two axes then).  The magnetometer unit is taken
        from ``rec.extra["mag_unit"]`` when present.

    Returns
    -------
    matplotlib.figure.Figure
        One axis per sensor, three lines each (gid ``"<sensor>-<x|y|z>"``).
    """
    gyr = np.asarray(rec.gyr, dtype=float)
    n = gyr.shape[0]
    t = np.arange(n, dtype=float) / float(rec.rate_hz)
    mag_unit = (getattr(rec, "extra", None) or {}).get("mag_unit", "unit as recorded")
    sensors = [("gyr", gyr, "angular rate (rad/s)", "gyroscope"),
               ("acc", np.asarray(rec.acc, dtype=float), "specific force (m/s²)", "accelerometer")]
    if rec.mag is not None:
        sensors.append(("mag", np.asarray(rec.mag, dtype=float), f"field ({mag_unit})", "magnetometer"))
    fig = _figure((11.0, 2.2 * len(sensors) + 0.6))
    axes = fig.subplots(len(sensors), 1, sharex=True, squeeze=False)[:, 0]
    for ax, (key, data, ylabel, name) in zip(axes, sensors):
        if data.shape != (n, 3):
            raise ValueError(f"rec.{key} must be shaped ({n}, 3), got shape {data.shape}")
        for j, axis in enumerate("xyz"):
            ax.plot(t, data[:, j], color=AXIS_COLORS[j], lw=0.7, label=axis, gid=f"{key}-{axis}")
        ax.set_ylabel(ylabel)
        ax.set_title(name, loc="left", fontsize="medium")
        ax.grid(True, alpha=0.3)
        ax.legend(loc="upper right", fontsize="small", ncol=3)
    axes[-1].set_xlabel("time (s)")
    name = getattr(rec, "name", "") or "recording"
    fig.suptitle(title or f"Raw sensors: {name} ({n} samples at {float(rec.rate_hz):.6g} Hz)")
    return fig


def plot_joint_angles(t_s, angles_by_joint, *, title=None):
    """Joint angles (degrees) over time, one axis per joint, one line per angle.

    Parameters
    ----------
    t_s : array_like (N,) or None
        Time (s); None: the sample index.
    angles_by_joint : dict of str → dict of str → array_like (N,)
        Joint name → angle name → its angles (deg), e.g. from
        :attr:`coahrs.body.JointsResult.angles_deg` and ``angle_names``; an ``(N, dof)`` array
        instead of the inner dict names its angles by their column.
    title : str, optional

    Returns
    -------
    matplotlib.figure.Figure
        One axis per joint (lines with gid ``"<joint>-<angle>"``).
    """
    if not hasattr(angles_by_joint, "items") or not angles_by_joint:
        raise ValueError(f"angles_by_joint must be a non-empty dict of joint → {{angle: (N,) degrees}}, "
                         f"got {type(angles_by_joint).__name__}")
    joints = {}
    n = None
    for joint, angles in angles_by_joint.items():
        if not hasattr(angles, "items"):
            arr = np.asarray(angles, dtype=float)
            arr = arr[:, None] if arr.ndim == 1 else arr
            if arr.ndim != 2:
                raise ValueError(f"angles_by_joint[{joint!r}] must be shaped (N, dof), got shape {arr.shape}")
            angles = {f"angle {k + 1}": arr[:, k] for k in range(arr.shape[1])}
        lines = {}
        for name, a in angles.items():
            a = np.asarray(a, dtype=float)
            if a.ndim != 1 or (n is not None and a.shape[0] != n):
                raise ValueError(f"angles_by_joint[{joint!r}][{name!r}] must be shaped ({n if n is not None else 'N'},), "
                                 f"got shape {a.shape}")
            n = a.shape[0]
            lines[name] = a
        joints[joint] = lines
    t, xlabel = _time_axis(t_s, n)
    fig = _figure((11.0, 2.2 * len(joints) + 0.6))
    axes = fig.subplots(len(joints), 1, sharex=True, squeeze=False)[:, 0]
    for ax, (joint, lines) in zip(axes, joints.items()):
        for k, (name, a) in enumerate(lines.items()):
            tt, yy = _break_wraps(t, a)
            ax.plot(tt, yy, color=AXIS_COLORS[k % 3], lw=0.8, label=name.replace("_", " "), gid=f"{joint}-{name}")
        ax.set_ylabel("angle (deg)")
        ax.set_title(joint, loc="left", fontsize="medium")
        ax.grid(True, alpha=0.3)
        _legend_above(ax)
    axes[-1].set_xlabel(xlabel)
    fig.suptitle(title or "Joint angles")
    return fig


# --------------------------------------------------------------------------------------------
# eqs. 18–21: the linearised complementary filters
# --------------------------------------------------------------------------------------------


def bode_data(*, frequency_hz=None, n_points=400, inclination_deg=None, with_mag=True, **params):
    """Frequency responses of the linearised filters of eqs. 18–21 for the given parameters.

    Per axis of the loop (``heading``, ``tilt_1``, ``tilt_2``: the eigen-axes of
    :func:`coahrs.loop_gains`) the small-error observer is ``F1 = K/(s + K)`` on the LMA output and
    ``F2 = s/(s + K)`` on the integrated gyroscope, ``F1 + F2 = 1``, crossover ``f_c = K/2π``.
    ``K`` is ``LoopGains.k_linear_rad_s`` (``k_lin·G``: the linear gain outside the thin boundary
    layer, the one that acts on any error larger than it); the faster loop inside the layer,
    ``LoopGains.k_rad_s = (k_sat/ρ + k_lin)·G``, is given as ``*_inside_layer``.

    Parameters
    ----------
    frequency_hz : array_like, optional
        Frequencies (Hz, > 0) to evaluate; default ``n_points`` log-spaced from a hundredth of the
        lowest crossover to a hundred times the highest (inside-layer ones included).
    n_points : int
        Size of the default grid.
    inclination_deg : float, optional
        Magnetic inclination for :func:`coahrs.loop_gains`; default ``mag_inclination_deg`` when
        given, else ``loop_gains``' default (60°).
    with_mag : bool
        False for 6D operation (the heading axis then has ``K = 0``: no correction).
    **params
        Algorithm parameters (``k_sat``, ``k_lin``, ``boundary_layer``, ``lma_lambda``,
        ``lma_alpha``, ``mag_weight``, ...); defaults for those not given.

    Returns
    -------
    dict
        ``frequency_hz`` (M,), ``inclination_deg``, ``with_mag``, ``params`` (the ones used) and
        ``axes``: ``{name: {"axis_ned", "lma_gain", "k_rad_s", "crossover_hz",
        "k_inside_layer_rad_s", "crossover_inside_layer_hz", "f1", "f2" (complex, (M,)),
        "f1_mag", "f2_mag", "f1_db", "f2_db", "f1_phase_deg", "f2_phase_deg"}}``.
    """
    from .analysis import loop_gains
    from .observer import default_params

    if inclination_deg is None:
        inc = params.get("mag_inclination_deg")
        kw = {} if inc is None else {"inclination_deg": float(inc)}
    else:
        kw = {"inclination_deg": float(inclination_deg)}
    gains = loop_gains(with_mag=with_mag, **kw, **params)
    used = default_params("paper")        # the Bode plot is of the paper observer's loop
    used.update(params)
    if "inclination_deg" in kw:
        inc_used = kw["inclination_deg"]
    else:
        import inspect

        inc_used = inspect.signature(loop_gains).parameters["inclination_deg"].default

    k_lin = np.asarray(gains.k_linear_rad_s, dtype=float)
    k_in = np.asarray(gains.k_rad_s, dtype=float)
    if frequency_hz is None:
        pos = np.concatenate([k_lin[k_lin > 0], k_in[k_in > 0]]) / (2.0 * math.pi)
        if pos.size == 0:
            lo, hi = 1e-3, 10.0
        else:
            lo, hi = pos.min() / 100.0, pos.max() * 100.0
        n_points = int(n_points)
        if n_points < 2:
            raise ValueError(f"n_points must be >= 2, got {n_points}")
        f = np.logspace(math.log10(lo), math.log10(hi), n_points)
    else:
        f = np.atleast_1d(np.asarray(frequency_hz, dtype=float))
        if f.ndim != 1 or f.size == 0 or not np.all(np.isfinite(f)) or np.any(f <= 0):
            raise ValueError("frequency_hz must be a non-empty 1-D array of finite frequencies > 0 Hz")
    s = 2j * math.pi * f
    axes = {}
    for i, name in enumerate(_LOOP_AXIS_NAMES):
        K = float(k_lin[i])
        f1 = K / (s + K)
        f2 = s / (s + K)
        with np.errstate(divide="ignore"):
            f1_db = 20.0 * np.log10(np.abs(f1))
            f2_db = 20.0 * np.log10(np.abs(f2))
        axes[name] = {
            "axis_ned": np.asarray(gains.axes[i], dtype=float),
            "lma_gain": float(gains.lma_gain[i]),
            "k_rad_s": K,
            "crossover_hz": K / (2.0 * math.pi),
            "k_inside_layer_rad_s": float(k_in[i]),
            "crossover_inside_layer_hz": float(k_in[i]) / (2.0 * math.pi),
            "f1": f1,
            "f2": f2,
            "f1_mag": np.abs(f1),
            "f2_mag": np.abs(f2),
            "f1_db": f1_db,
            "f2_db": f2_db,
            "f1_phase_deg": np.degrees(np.angle(f1)),
            "f2_phase_deg": np.degrees(np.angle(f2)),
        }
    return {"frequency_hz": f, "inclination_deg": float(inc_used), "with_mag": bool(with_mag),
            "params": used, "axes": axes}


def _fmt_gain(v):
    v = np.ravel(v)
    return f"{v[0]:g}" if np.all(v == v[0]) else "(" + ", ".join(f"{x:g}" for x in v) + ")"


def plot_bode(*, title=None, **params):
    """Bode diagram of the linearised complementary filters (eqs. 18–21).

    Magnitude (dB) and phase (°) of ``F1 = K/(s + K)`` (low-pass on the LMA output, solid) and
    ``F2 = s/(s + K)`` (high-pass on the gyroscope, dashed) for the heading and the two tilt axes,
    ``K = LoopGains.k_linear_rad_s``; the crossover ``f_c = K/2π`` is a dotted vertical line
    (``gid`` ``"crossover-<axis>"``) and written in the legend; the crossover inside the boundary
    layer (``k_rad_s``) is marked by a triangle (``gid`` ``"crossover-inside-<axis>"``).

    Parameters
    ----------
    **params
        As :func:`bode_data` (algorithm parameters, ``inclination_deg``, ``with_mag``,
        ``frequency_hz``, ``n_points``).
    """
    from matplotlib.lines import Line2D

    data = bode_data(**params)
    f = data["frequency_hz"]
    p = data["params"]
    fig = _figure((9.0, 7.5))
    ax_mag, ax_ph, ax_leg = fig.subplots(3, 1, gridspec_kw={"height_ratios": [3.0, 2.2, 1.0]})
    ax_ph.sharex(ax_mag)
    handles = []
    # the two tilt axes often nearly coincide: the first is drawn wide and light beneath the second
    widths, alphas = (1.6, 3.5, 1.4), (1.0, 0.5, 1.0)
    for (name, d), color, lw, alpha in zip(data["axes"].items(), _LOOP_AXIS_COLORS, widths, alphas):
        label = name.replace("_", " ")
        fc, fc_in = d["crossover_hz"], d["crossover_inside_layer_hz"]
        if d["k_rad_s"] > 0:
            ax_mag.semilogx(f, d["f1_db"], color=color, lw=lw, alpha=alpha, gid=f"f1-{name}")
            ax_ph.semilogx(f, d["f1_phase_deg"], color=color, lw=lw, alpha=alpha, gid=f"f1-phase-{name}")
        ax_mag.semilogx(f, d["f2_db"], color=color, lw=lw, alpha=alpha, ls="--", gid=f"f2-{name}")
        ax_ph.semilogx(f, d["f2_phase_deg"], color=color, lw=lw, alpha=alpha, ls="--",
                       gid=f"f2-phase-{name}")
        if fc > 0:
            for ax in (ax_mag, ax_ph):
                ax.axvline(fc, color=color, lw=1.0, ls=":", gid=f"crossover-{name}")
            ax_mag.plot([fc], [-3.0103], "o", color=color, ms=5)
            text = (f"{label}: $f_c$ = {fc:.4g} Hz (K = {d['k_rad_s']:.4g} rad/s); "
                    f"inside layer {fc_in:.4g} Hz")
        else:
            text = f"{label}: K = 0, no correction ($F_2$ = 1)"
        if fc_in > 0:
            ax_mag.plot([fc_in], [1.5], "v", color=color, ms=7, gid=f"crossover-inside-{name}")
        handles.append(Line2D([], [], color=color, lw=2.5, alpha=alpha, label=text))
    handles += [
        Line2D([], [], color="0.3", lw=1.5, label="$F_1 = K/(s+K)$: LMA, low-pass"),
        Line2D([], [], color="0.3", lw=1.5, ls="--", label="$F_2 = s/(s+K)$: gyro, high-pass"),
        Line2D([], [], color="0.3", ls="none", marker="v",
               label="$f_c$ inside boundary layer, $(k_{sat}/\\rho + k_{lin})G/2\\pi$"),
    ]
    ax_mag.tick_params(labelbottom=False)
    ax_mag.set_ylabel("magnitude (dB)")
    ax_mag.set_ylim(-60.0, 5.0)
    ax_mag.grid(True, which="both", alpha=0.3)
    ax_leg.axis("off")
    ax_leg.legend(handles=handles, loc="center", ncol=1, fontsize="small", frameon=False)
    ax_ph.set_ylabel("phase (°)")
    ax_ph.set_ylim(-95.0, 95.0)
    ax_ph.set_yticks([-90, -45, 0, 45, 90])
    ax_ph.grid(True, which="both", alpha=0.3)
    ax_ph.set_xlabel("frequency (Hz)")
    ax_ph.set_xlim(f[0], f[-1])
    w = p["mag_weight"] if data["with_mag"] else 0.0
    fig.suptitle(title or (
        "Linearised complementary filters (eqs. 18–21)\n"
        f"$k_{{sat}}$ = {_fmt_gain(p['k_sat'])}, $k_{{lin}}$ = {_fmt_gain(p['k_lin'])} 1/s, "
        f"ρ = {float(p['boundary_layer']):g}, λ = {float(p['lma_lambda']):g}, "
        f"α = {float(p['lma_alpha']):g}, w = {float(w):g}, θ = {data['inclination_deg']:g}°"),
        fontsize="medium")
    return fig


# --------------------------------------------------------------------------------------------
# saving
# --------------------------------------------------------------------------------------------


def save_figure(fig, path, *, dpi=None):
    """Write ``fig`` to ``path`` as PNG or SVG (chosen by the suffix), atomically.

    The figure is rendered to a temporary file in the destination folder, which then replaces
    ``path`` in one rename: a reader never sees a half-written file.

    Raises
    ------
    ValueError
        If the suffix is neither ``.png`` nor ``.svg`` (case-insensitive).
    """
    path = Path(path)
    fmt = path.suffix.lower().lstrip(".")
    if fmt not in ("png", "svg"):
        raise ValueError(f"save_figure writes .png or .svg files, got {path.name!r}")
    atomic_write(path, lambda fh: fig.savefig(fh, format=fmt, dpi=dpi if dpi is not None else "figure"))
    return path
