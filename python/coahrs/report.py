"""A self-contained HTML report of an orientation estimate.

:func:`write_report` writes ONE ``.html`` file that opens offline in any browser: no network, no
CDN, no external scripts, styles or fonts.  It holds

- a title and a summary (samples, duration, rate, earth frame, reference coverage);
- the error table of an evaluation (``coahrs.evaluation.evaluate(...)`` or its ``as_dict()``),
  when given;
- a 3-D view replaying the estimated orientation (and the reference's, when given) as a rotating
  box with coloured body axes, drawn on a ``<canvas>`` by a small hand-written perspective
  projection in inline JavaScript, with a time slider, play/pause, playback speed, the current
  time and the roll/pitch/yaw of the current frame; the orientations are subsampled to at most
  ``max_frames`` frames and embedded as JSON (``<script type="application/json" id="coahrs-data">``);
- the figures of :mod:`coahrs.plotting` (quaternions, Euler angles, raw sensors), embedded as
  base64 PNG (``figures=False`` leaves them out).

For tests and automation the canvas ``#coahrs-canvas`` carries ``data-frame`` (frame index),
``data-time``, ``data-quat`` and ``data-ref-quat`` (JSON ``[w, x, y, z]`` or ``null``), updated on
every redraw, and the page exposes ``window.coahrsView`` with ``setFrame(i)``, ``frame()``,
``nFrames``, ``play()``, ``pause()``, ``isPlaying()`` and ``data``.
"""

from __future__ import annotations

import base64
import html
import io
import math
from pathlib import Path

import numpy as np

from .files import atomic_write, json_safe
from .metrics import euler_deg
from .frames import check_frame
from .quaternion import normalized_rows, quat_rows, valid_rows
from .report_view import (FRAME_AXES, PAGE_CSS, VIEW_JS, frame_indices, page_start, rounded_rows, script_json, view_data,
                          view_stage)

__all__ = ["write_report", "render_report", "format_value", "evaluation_rows"]


# --------------------------------------------------------------------------------------------
# evaluation table
# --------------------------------------------------------------------------------------------

_EVAL_LABELS = {
    "n_samples": ("samples evaluated", ""),
    "total_rmse_deg": ("total RMSE", "°"),
    "heading_rmse_deg": ("heading RMSE", "°"),
    "inclination_rmse_deg": ("inclination RMSE", "°"),
    "euler_rmse_deg": ("{key} RMSE", "°"),
    "quat_component_rms": ("RMS", ""),
    "quat_component_max_abs": ("max |·|", ""),
    "convergence_time_s": ("convergence time", "s"),
    "convergence_threshold_deg": ("convergence threshold", "°"),
}

_UNIT_SUFFIXES = (("_deg", "°"), ("_rad", "rad"), ("_s", "s"), ("_hz", "Hz"), ("_pct", "%"))


def format_value(value) -> str:
    """How the report writes one number: ``None`` → ``—``, NaN → ``n/a``, integers as they are,
    other numbers with 4 significant digits (``4.761``, ``2.580``, ``0.01235``, ``123.5``), whole
    numbers from 10⁴ on."""
    if value is None:
        return "—"
    if isinstance(value, (bool, np.bool_)):
        return "yes" if value else "no"
    if isinstance(value, (int, np.integer)):
        return str(int(value))
    if isinstance(value, (float, np.floating)):
        v = float(value)
        if math.isnan(v):
            return "n/a"
        if math.isinf(v):
            return "∞" if v > 0 else "−∞"
        if abs(v) >= 1e4:
            return f"{v:.0f}"
        text = f"{v:#.4g}"                      # keep trailing zeros: 2.580, not 2.58
        return text[:-1] if text.endswith(".") else text
    return str(value)


def _label_unit(key):
    if key in _EVAL_LABELS:
        return _EVAL_LABELS[key]
    for suffix, unit in _UNIT_SUFFIXES:
        if key.endswith(suffix):
            return key[: -len(suffix)].replace("_", " "), unit
    return key.replace("_", " "), ""


def _as_eval_dict(evaluation):
    if evaluation is None:
        return None
    if hasattr(evaluation, "as_dict"):
        evaluation = evaluation.as_dict()
    if not isinstance(evaluation, dict):
        raise TypeError(f"evaluation must be a dict, an object with as_dict() or None, "
                        f"got {type(evaluation).__name__}")
    return evaluation


def evaluation_rows(evaluation):
    """Split an evaluation dict into ``(scalars, vectors)`` for the report's tables.

    ``scalars``: ``[(label, value, unit)]`` — scalar entries, and dict entries expanded one row
    per key (``euler_rmse_deg`` → ``roll RMSE``, ...).  ``vectors``: ``[(label, [values])]`` —
    list entries (``quat_component_rms`` → ``RMS`` with the w, x, y, z components).
    """
    d = _as_eval_dict(evaluation) or {}
    scalars, vectors = [], []
    for key, value in d.items():
        label, unit = _label_unit(str(key))
        if isinstance(value, dict):
            for sub, v in value.items():
                sub_label = label.format(key=sub) if "{key}" in label else f"{label}: {sub}"
                scalars.append((sub_label, v, unit))
        elif isinstance(value, (list, tuple, np.ndarray)):
            vectors.append((label.replace("{key} ", ""), list(np.ravel(np.asarray(value, dtype=object)))))
        elif key == "convergence_time_s" and value is None:
            scalars.append((label, "never", ""))             # evaluate(): the error never settles
        else:
            scalars.append((label.replace("{key} ", ""), value, unit))
    return scalars, vectors


def _evaluation_html(evaluation):
    scalars, vectors = evaluation_rows(evaluation)
    parts = ['<table class="metrics" id="coahrs-evaluation-table">',
             "<thead><tr><th>metric</th><th>value</th><th>unit</th></tr></thead><tbody>"]
    for label, value, unit in scalars:
        parts.append(f"<tr><td>{html.escape(label)}</td><td class=\"num\">{html.escape(format_value(value))}"
                     f"</td><td>{html.escape(unit)}</td></tr>")
    parts.append("</tbody></table>")
    if vectors:
        width = max(len(v) for _, v in vectors)
        names = list("wxyz") if width == 4 else [str(i) for i in range(width)]
        head = "".join(f"<th>{c}</th>" for c in names)
        parts.append('<table class="metrics" id="coahrs-quat-table"><caption>quaternion component '
                     'errors <i>q̂ − q<sub>ref</sub></i> (sign of <i>q̂</i> matched)</caption>'
                     f"<thead><tr><th></th>{head}</tr></thead><tbody>")
        for label, values in vectors:
            cells = "".join(f'<td class="num">{html.escape(format_value(v))}</td>' for v in values)
            cells += "<td></td>" * (width - len(values))
            parts.append(f"<tr><th>{html.escape(label)}</th>{cells}</tr>")
        parts.append("</tbody></table>")
    return "\n".join(parts)


# --------------------------------------------------------------------------------------------
# data preparation
# --------------------------------------------------------------------------------------------


def _reference_in_frame(rec, frame, n):
    from .frames import change_frame

    ref = np.asarray(rec.reference, dtype=float)
    if ref.shape != (n, 4):
        raise ValueError(f"rec.reference must be shaped ({n}, 4), got shape {ref.shape}")
    src = getattr(rec, "reference_frame", frame) or frame
    if str(src).upper() == frame:
        return ref
    return change_frame(ref, src, frame, keep_invalid=True)


def _figure_png(fig, dpi=100) -> str:
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=dpi)
    return base64.b64encode(buf.getvalue()).decode("ascii")


# --------------------------------------------------------------------------------------------
# the page
# --------------------------------------------------------------------------------------------

# The 3-D view.  Plain ES5, no library: a box (the sensor) with body axes x, y, z (red, green,
# blue), rotated by R(q) into the earth frame, mapped to a display frame with z up, and projected
# with a pinhole camera that orbits the origin (drag) and always looks at it.
_JS_HEAD = r"""
(function () {
  "use strict";
  var D = JSON.parse(document.getElementById("coahrs-data").textContent);
  var n = D.q.length;
  var hasRef = !!D.ref;
  var CSS_W = 600, CSS_H = 450;
"""

_JS_BODY = r"""
  // default camera: 24° above the ground, 50° clockwise (seen from above) from the sensor's +x
  // axis at the first frame with an estimate, so that the view starts on its front (red) face
  var CAM0 = { az: -125 * Math.PI / 180, el: 24 * Math.PI / 180, dist: 8.5 };
  for (var i0 = 0; i0 < n; i0++) {
    if (D.q[i0]) {
      var x0 = mv(D.earth_to_display, mv(rot(D.q[i0]), [1, 0, 0]));
      if (Math.abs(x0[0]) + Math.abs(x0[1]) > 1e-3) CAM0.az = Math.atan2(x0[1], x0[0]) - 50 * Math.PI / 180;
      break;
    }
  }
  var cam = { az: CAM0.az, el: CAM0.el, dist: CAM0.dist };
  var HX = 1.3, HY = 0.75, HZ = 0.28, AX = 2.1, GROUND = -1.7;
  var AXIS_COLORS = ["#d62728", "#2ca02c", "#1f77b4"];
  var EST_RGB = [31, 119, 180];

  function bodyToDisplay(q) {
    var R = rot(q), M = D.earth_to_display;
    return function (v) { return mv(M, mv(R, v)); };
  }


  var CORNERS = [];
  (function () {
    for (var i = 0; i < 8; i++) {
      CORNERS.push([(i & 1 ? 1 : -1) * HX, (i & 2 ? 1 : -1) * HY, (i & 4 ? 1 : -1) * HZ]);
    }
  })();
  var EDGES = [[0, 1], [2, 3], [4, 5], [6, 7], [0, 2], [1, 3], [4, 6], [5, 7], [0, 4], [1, 5], [2, 6], [3, 7]];
  // faces: corner indices (counter-clockwise seen from outside) and outward normal (body frame)
  var FACES = [
    { c: [1, 3, 7, 5], n: [1, 0, 0], tint: [230, 120, 110] },   // +x: the "front" of the sensor
    { c: [0, 4, 6, 2], n: [-1, 0, 0] },
    { c: [2, 6, 7, 3], n: [0, 1, 0] },
    { c: [0, 1, 5, 4], n: [0, -1, 0] },
    { c: [4, 5, 7, 6], n: [0, 0, 1], tint: [120, 170, 215] },   // +z
    { c: [0, 2, 3, 1], n: [0, 0, -1] }
  ];


  function drawSolid(C, q) {
    var T = bodyToDisplay(q);
    var P = CORNERS.map(T);
    var light = unit([0.35, -0.25, 1.0]);
    for (var i = 0; i < FACES.length; i++) {
      var F = FACES[i];
      var nD = T(F.n);
      var ctr = [0, 0, 0];
      for (var k = 0; k < 4; k++) {
        ctr[0] += P[F.c[k]][0] / 4; ctr[1] += P[F.c[k]][1] / 4; ctr[2] += P[F.c[k]][2] / 4;
      }
      if (dot(nD, sub(C.eye, ctr)) <= 0) continue;           // back face: hidden (the box is convex)
      var shade = 0.55 + 0.45 * Math.max(0, dot(nD, light));
      var base = F.tint || [150, 190, 225];
      ctx.beginPath();
      for (k = 0; k < 4; k++) {
        var p = proj(C, P[F.c[k]]);
        if (k === 0) ctx.moveTo(p.x, p.y); else ctx.lineTo(p.x, p.y);
      }
      ctx.closePath();
      ctx.fillStyle = "rgba(" + Math.round(base[0] * shade) + "," + Math.round(base[1] * shade) + "," +
                      Math.round(base[2] * shade) + ",0.62)";
      ctx.fill();
    }
    for (i = 0; i < EDGES.length; i++) {
      line(C, P[EDGES[i][0]], P[EDGES[i][1]], "rgb(" + EST_RGB.join(",") + ")", 1.6);
    }
  }
  function drawWire(C, q) {
    var T = bodyToDisplay(q);
    var P = CORNERS.map(T);
    for (var i = 0; i < EDGES.length; i++) {
      line(C, P[EDGES[i][0]], P[EDGES[i][1]], "#ff7f0e", 2.4, [7, 4]);
    }
  }
  function drawAxes(C, q, width, labels, dash) {
    var T = bodyToDisplay(q);
    var names = ["x", "y", "z"];
    for (var i = 0; i < 3; i++) {
      var e = [0, 0, 0]; e[i] = AX;
      arrow(C, [0, 0, 0], T(e), AXIS_COLORS[i], width, labels ? names[i] : "", dash);
    }
  }
  function legend(refHere) {
    ctx.font = "13px system-ui, 'DejaVu Sans', sans-serif";
    ctx.textAlign = "left"; ctx.textBaseline = "middle";
    ctx.fillStyle = "rgba(31,119,180,0.7)"; ctx.fillRect(12, 12, 16, 11);
    ctx.fillStyle = "#1b1f24"; ctx.fillText("estimate", 34, 18);
    if (hasRef) {
      ctx.setLineDash([5, 3]); ctx.strokeStyle = "#ff7f0e"; ctx.lineWidth = 2;
      ctx.strokeRect(12, 32, 16, 11); ctx.setLineDash([]);
      ctx.fillStyle = "#1b1f24";
      ctx.fillText(refHere ? "reference" : "reference: no data at this time", 34, 38);
    }
    ctx.fillStyle = "#5b6570";
    ctx.fillText("body axes x, y, z: red, green, blue; earth frame " + D.frame, 12, CSS_H - 14);
  }

  function fmtAngle(v) { return (v === null || v === undefined) ? "—" : v.toFixed(1) + "°"; }
  function wrap(d) { d = ((d + 180) % 360 + 360) % 360 - 180; return d; }

  function draw() {
    var q = D.q[cur];
    var r = hasRef ? D.ref[cur] : null;
    ctx.setTransform(dpr, 0, 0, dpr, 0, 0);
    ctx.clearRect(0, 0, CSS_W, CSS_H);
    ctx.fillStyle = "#ffffff"; ctx.fillRect(0, 0, CSS_W, CSS_H);
    var C = camera();
    drawGround(C, GROUND);
    drawTriad(C);
    if (q) drawSolid(C, q);
    if (r) drawWire(C, r);
    if (r) drawAxes(C, r, 1.6, false, [6, 4]);
    if (q) drawAxes(C, q, 3.2, true);
    legend(!!r);
    canvas.setAttribute("data-frame", String(cur));
    canvas.setAttribute("data-time", String(D.t[cur]));
    canvas.setAttribute("data-quat", JSON.stringify(q));
    canvas.setAttribute("data-ref-quat", JSON.stringify(r));
  }

  function readout() {
    timeEl.textContent = fmtTime(cur) + "  (frame " + (cur + 1) + " of " + n + ", sample " + D.index[cur] + ")";
    var e = D.euler[cur], re = hasRef ? D.ref_euler[cur] : null;
    for (var k = 0; k < 3; k++) {
      document.getElementById("coahrs-est-" + k).textContent = fmtAngle(e ? e[k] : null);
      if (hasRef) {
        document.getElementById("coahrs-ref-" + k).textContent = fmtAngle(re ? re[k] : null);
        document.getElementById("coahrs-err-" + k).textContent = fmtAngle(e && re ? wrap(e[k] - re[k]) : null);
      }
    }
  }


  exposeView({});
  setFrame(0);
})();
"""

_JS = _JS_HEAD + VIEW_JS + _JS_BODY


def render_report(*, quat, frame, t_s=None, rate_hz=None, reference=None, rec=None, evaluation=None,
                  title=None, max_frames=2000, figures=True) -> str:
    """The HTML text of :func:`write_report` (same arguments, nothing written)."""
    from .plotting import plot_euler, plot_quaternions, plot_sensors

    frame = check_frame(frame, "frame")
    q = quat_rows("quat", quat)
    n = q.shape[0]
    idx = frame_indices(n, max_frames)
    if rec is not None and len(rec) != n:
        raise ValueError(f"rec has {len(rec)} samples but quat has {n}")

    # time base
    rate_src = "given"
    if rate_hz is None and rec is not None:
        rate_hz = float(rec.rate_hz)
        rate_src = "recording"
    if rate_hz is not None:
        rate_hz = float(rate_hz)
        if not (math.isfinite(rate_hz) and rate_hz > 0):
            raise ValueError(f"rate_hz must be a finite number > 0, got {rate_hz!r}")
    if t_s is not None:
        t = np.asarray(t_s, dtype=float)
        if t.shape != (n,) or not np.all(np.isfinite(t)):
            raise ValueError(f"t_s must be {n} finite times (s), got shape {t.shape}")
        duration = float(t[-1] - t[0]) if n > 1 else 0.0
        if rate_hz is None and n > 1:
            dt = np.median(np.diff(t))
            if dt > 0:
                rate_hz, rate_src = 1.0 / float(dt), "from t_s (median)"
    elif rate_hz is not None:
        t = np.arange(n, dtype=float) / rate_hz
        duration = n / rate_hz
    else:
        t = None
        duration = None

    # reference
    ref_note = ""
    if reference is None and rec is not None and getattr(rec, "reference", None) is not None:
        reference = _reference_in_frame(rec, frame, n)
        ref_note = " (from the recording" + (
            f", converted from {str(rec.reference_frame).upper()})" if str(rec.reference_frame).upper() != frame
            else ")")
    ref = None if reference is None else quat_rows("reference", reference, n)
    ev = _as_eval_dict(evaluation)

    # figures
    fig_html = []
    if figures:
        specs = [("Quaternion components (cf. the paper's Fig. 9)",
                  "Estimate (blue) and reference (orange, sign matched to the estimate) per component; "
                  "(b) the component errors with the sign of the estimate matched to the reference. "
                  "Gaps: no reference.", lambda: plot_quaternions(t, q, ref)),
                 ("Euler angles (cf. the paper's Figs. 10–11)",
                  "Roll, pitch, yaw (ZYX) in degrees; (b) estimate minus reference wrapped to ±180°.",
                  lambda: plot_euler(t, q, ref, frame=frame))]
        if rec is not None:
            specs.append(("Raw sensors", "Gyroscope (rad/s), accelerometer (m/s²) and magnetometer as recorded.",
                          lambda: plot_sensors(rec)))
        for i, (head, caption, make) in enumerate(specs):
            fig = make()
            png = _figure_png(fig)
            fig.clear()
            fig_html.append(f'<figure id="coahrs-figure-{i}"><img alt="{html.escape(head)}" '
                            f'src="data:image/png;base64,{png}"><figcaption>{html.escape(caption)}'
                            f"</figcaption></figure>")
    else:
        fig_html.append('<p class="sub">Figures were left out of this report.</p>')

    # 3-D view data
    qs = q[idx]
    data = {
        **view_data(frame, t, idx, n),
        "q": rounded_rows(normalized_rows(qs), 6),
        "euler": rounded_rows(euler_deg(qs), 3),
        "ref": None,
        "ref_euler": None,
    }
    if ref is not None:
        rs = ref[idx]
        data["ref"] = rounded_rows(normalized_rows(rs), 6)
        data["ref_euler"] = rounded_rows(euler_deg(rs), 3)

    # summary
    name = getattr(rec, "name", "") if rec is not None else ""
    title = title or (f"coahrs report: {name}" if name else "coahrs orientation report")
    summary = [("samples", str(n)),
               ("duration", "—" if duration is None else f"{duration:.3f} s"),
               ("rate", "—" if rate_hz is None else f"{rate_hz:.6g} Hz ({rate_src})"),
               ("earth frame", f"{frame} ({FRAME_AXES[frame]})"),
               ("quaternions", "[w, x, y, z], Hamilton, sensor → earth; Euler angles ZYX in degrees")]
    if rec is not None:
        summary.insert(0, ("recording", name or "—"))
        summary.append(("magnetometer", "yes" if rec.mag is not None else "no (6D)"))
    if ref is None:
        summary.append(("reference", "none"))
    else:
        valid = int(np.count_nonzero(valid_rows(ref)))
        summary.append(("reference", f"{valid} of {n} samples valid ({100.0 * valid / n:.1f} %){ref_note}"))
    summary.append(("3-D view", f"{len(idx)} of {n} samples"))
    summary_html = "".join(f"<tr><th>{html.escape(k)}</th><td>{html.escape(v)}</td></tr>" for k, v in summary)

    if ev is None:
        eval_html = '<p class="sub">No evaluation was given.</p>'
    else:
        eval_html = f'<div class="tables">{_evaluation_html(ev)}</div>'

    angle_rows = ['<tr><th><span class="key est"></span>estimate</th>'
                  + "".join(f'<td class="num" id="coahrs-est-{k}">—</td>' for k in range(3)) + "</tr>"]
    if ref is not None:
        angle_rows.append('<tr><th><span class="key ref"></span>reference</th>'
                          + "".join(f'<td class="num" id="coahrs-ref-{k}">—</td>' for k in range(3)) + "</tr>")
        angle_rows.append('<tr><th><span class="key err"></span>error</th>'
                          + "".join(f'<td class="num" id="coahrs-err-{k}">—</td>' for k in range(3)) + "</tr>")

    ref_hint = (" The reference is the dashed orange wireframe with dashed axes." if ref is not None else "")
    page = page_start(title, PAGE_CSS, "Attitude and heading from the complementary observer of Fourati et al. "
                                       "(2014)") + f"""<table class="summary" id="coahrs-summary">{summary_html}</table>

<h2>Errors</h2>
{eval_html}

<h2>3-D view</h2>
<div class="view">
  {view_stage(len(idx), {"frame": 0, "time": "", "quat": "", "ref-quat": ""}, "3-D view of the orientation")}
  <div class="readout">
    <div class="time" id="coahrs-time">—</div>
    <table class="angles" id="coahrs-angles">
      <thead><tr><th></th><th>roll</th><th>pitch</th><th>yaw</th></tr></thead>
      <tbody>{"".join(angle_rows)}</tbody>
    </table>
    <p class="hint">The box is the sensor, its red face is +x; body axes x, y, z are red, green, blue, and the
    grey triad in the corner shows the earth axes ({html.escape(FRAME_AXES[frame])}), drawn with up pointing
    up.{ref_hint} Drag to turn the camera, double-click to reset it; the slider (or its arrow keys)
    picks the time.</p>
  </div>
</div>

<h2>Figures</h2>
{"".join(fig_html)}
</main>
<script type="application/json" id="coahrs-data">{script_json(data)}</script>
<script type="application/json" id="coahrs-evaluation">{script_json(json_safe(ev))}</script>
<script>{_JS}</script>
</body>
</html>
"""
    return page


def write_report(path, *, quat, frame, t_s=None, rate_hz=None, reference=None, rec=None, evaluation=None,
                 title=None, max_frames=2000, figures=True) -> Path:
    """Write a self-contained HTML report of an orientation estimate (atomically) and return its path.

    Parameters
    ----------
    path : str or Path
        Destination ``.html`` file (replaced in one rename: a reader never sees half a file).
    quat : array_like, shape (N, 4)
        Estimate ``[w, x, y, z]``, sensor → ``frame``.
    frame : {"NED", "ENU", "NWU"}
        Earth frame of ``quat`` (and ``reference``).
    t_s : array_like, shape (N,), optional
        Time of each sample (s).  Default: ``arange(N) / rate``; without any rate, the sample index.
    rate_hz : float, optional
        Sampling rate (Hz); default ``rec.rate_hz``, else the median step of ``t_s``.
    reference : array_like, shape (N, 4), optional
        Reference in ``frame``; NaN rows where it is missing.  Default: ``rec.reference`` when
        ``rec`` has one, converted from ``rec.reference_frame`` to ``frame``.
    rec : coahrs.io.Recording, optional
        The recording: adds the raw-sensor figure, its name, rate and reference.
    evaluation : dict or object with ``as_dict()``, optional
        Errors as returned by ``coahrs.evaluation.evaluate(...)``; scalar entries, dicts of
        scalars (one row per key) and lists (the w, x, y, z quaternion table) are rendered.
    title : str, optional
        Page title; default from the recording's name.
    max_frames : int
        Most orientation frames embedded for the 3-D view (evenly subsampled, first and last kept).
    figures : bool
        False leaves the figures out (a smaller file, written in a fraction of the time).
    """
    text = render_report(quat=quat, frame=frame, t_s=t_s, rate_hz=rate_hz, reference=reference, rec=rec,
                         evaluation=evaluation, title=title, max_frames=max_frames, figures=figures)
    data = text.encode("utf-8")
    return atomic_write(Path(path), lambda fh: fh.write(data))
