"""A self-contained HTML report of a chain of body segments: a 3-D view, joint-angle charts, ranges
of motion.

:func:`write_chain_report` writes ONE ``.html`` file that opens offline in any browser (no network,
no external scripts, styles or fonts), the same kind of page as :mod:`coahrs.report`'s:

- a summary (model, samples, duration, earth frame, segment lengths);
- a 3-D view of the chain: each segment a bone from its joint along its −Y axis (ISB: Y superior,
  so a segment hangs from its origin along −Y, and a child's joint is at ``(0, −length, 0)`` of its
  parent, as :func:`coahrs.body.simulate_chain` builds them) with a small triad of its axes
  x, y, z (red, green, blue) halfway down, the root's joint at the origin; the reference segments,
  when given, drawn ghosted (dashed); rotatable with the mouse, a time slider and play moving all
  segments together;
- one chart per joint of its angles over time, with a cursor at the slider's time (a click on a
  chart moves the slider there) and the angles at that time;
- the ranges of motion: each angle's minimum, maximum and range over all samples
  (:func:`range_of_motion_rows`).

Large recordings are downsampled for the page as :mod:`coahrs.report` does: at most ``max_frames``
samples, evenly spaced, first and last kept, drive the view and the charts (a peak between two of
them is drawn cut off); the ranges of motion are of every sample.  The embedded numbers are rounded:
quaternions to 6 decimals, angles to 3 decimals (degrees), times to 6 decimals.

For tests and automation the canvas ``#coahrs-canvas`` carries ``data-frame``, ``data-time``,
``data-ends`` and ``data-ref-ends`` (JSON: segment → its end point ``[x, y, z]`` in the earth frame,
metres from the root's joint, or null where it is not drawn), updated on every redraw; each chart's
cursor ``#coahrs-cursor-K`` its ``x1``; and ``window.coahrsView`` has ``setFrame(i)``, ``frame()``,
``nFrames``, ``play()``, ``pause()``, ``isPlaying()``, ``data`` and ``chainAt(i)`` (the origins and
ends of frame ``i``).
"""

from __future__ import annotations

import html
import math
from pathlib import Path

import numpy as np

from .body.joints import ranges_of_motion
from .body.model import BodyModel
from .files import atomic_write
from .frames import check_frame
from .quaternion import normalized_rows, quat_rotate, quat_rows, valid_rows
from .report import format_value
from .report_view import (FRAME_AXES, PAGE_CSS, VIEW_JS, earth_to_display, frame_indices, page_start, rounded_rows,
                          script_json, view_data, view_stage)

__all__ = ["render_chain_report", "write_chain_report", "range_of_motion_rows", "segment_positions",
           "segment_lengths", "DEFAULT_LENGTH_M"]

#: Length of a segment the caller gives none for (m): :func:`coahrs.body.simulate_chain`'s default.
DEFAULT_LENGTH_M = 0.4

_SEGMENT_COLORS = ["#1f77b4", "#9467bd", "#8c564b", "#17becf", "#bcbd22", "#7f7f7f", "#e377c2", "#2ca02c"]
_ANGLE_COLORS = ["#d62728", "#2ca02c", "#1f77b4"]


# --------------------------------------------------------------------------------------------
# the chain's data
# --------------------------------------------------------------------------------------------


def _check_model(model):
    if not isinstance(model, BodyModel):
        raise ValueError(f"model must be a coahrs.body.BodyModel, got model={type(model).__name__}")


def segment_lengths(model, lengths_m=None):
    """Each segment's length (m): ``lengths_m[name]`` where ``lengths_m`` is a dict that names the
    segment, ``lengths_m`` where it is a number, else the model's ``Segment.length_m``, else
    :data:`DEFAULT_LENGTH_M`."""
    _check_model(model)
    names = [s.name for s in model.segments]
    given = lengths_m if isinstance(lengths_m, dict) else {}
    unknown = sorted(set(given) - set(names))
    if unknown:
        raise ValueError(f"lengths_m names {', '.join(map(repr, unknown))}, not segments of the model "
                         f"({', '.join(names)})")
    out = {}
    for seg in model.segments:
        if seg.name in given:
            value = given[seg.name]
        elif lengths_m is not None and not isinstance(lengths_m, dict):
            value = lengths_m
        else:
            value = seg.length_m if seg.length_m is not None else DEFAULT_LENGTH_M
        try:
            v = float(value)
        except (TypeError, ValueError):
            v = float("nan")
        if not (math.isfinite(v) and v > 0):
            raise ValueError(f"lengths_m for {seg.name!r} must be a finite length > 0 (m), got {value!r}")
        out[seg.name] = v
    return out


def _segment_quats(model, quats, what, n):
    """``{segment: (N, 4) float}`` for every segment of ``model``, or a ValueError naming ``what``."""
    if not isinstance(quats, dict):
        raise ValueError(f"{what} must be a dict of segment name → (N, 4) quaternions, got {type(quats).__name__}")
    names = [s.name for s in model.segments]
    unknown = sorted(set(quats) - set(names))
    missing = [s for s in names if s not in quats]
    if unknown:
        raise ValueError(f"{what} names {', '.join(map(repr, unknown))}, not segments of the model ({', '.join(names)})")
    if missing:
        raise ValueError(f"{what} has no quaternions for segment{'s' if len(missing) > 1 else ''} "
                         f"{', '.join(map(repr, missing))}: give one (N, 4) array per segment of the model")
    out = {}
    for name in names:
        q = quat_rows(f"{what}[{name!r}]", quats[name])
        if n is not None and q.shape[0] != n:
            raise ValueError(f"{what}[{name!r}] has {q.shape[0]} rows but there are {n} samples")
        n = q.shape[0]
        out[name] = q
    return out


def segment_positions(model, segment_quats, lengths_m=None):
    """Each segment's origin (its joint) and end, in the earth frame, m, the root's origin at zero.

    A segment hangs from its origin along its −Y axis: ``end = origin + R(q) (0, −length, 0)``,
    and a child's origin is its parent's end.  Where a segment's quaternion (or an ancestor's) is
    missing (NaN), its points are NaN.

    Parameters
    ----------
    model : coahrs.body.BodyModel
    segment_quats : dict of str → array_like (N, 4)
        Segment → earth ``[w, x, y, z]`` of every segment.
    lengths_m : float or dict, optional
        As for :func:`segment_lengths`.

    Returns
    -------
    dict of str → (origin (N, 3), end (N, 3))
    """
    _check_model(model)
    quats = _segment_quats(model, segment_quats, "segment_quats", None)
    length = segment_lengths(model, lengths_m)
    out = {}
    for name in model.order():
        q = normalized_rows(quats[name])
        joint = model.parent_joint(name)
        origin = np.zeros((q.shape[0], 3)) if joint is None else out[joint.parent][1]
        bone = np.broadcast_to((0.0, -length[name], 0.0), origin.shape)
        end = origin + quat_rotate(np.nan_to_num(q), bone)
        end[~valid_rows(q)] = np.nan
        origin = np.where(np.isnan(end), np.nan, origin)
        out[name] = (origin, end)
    return out


def _joint_angles(model, joint_angles, n):
    """``[(joint, angle names, (N, dof) float)]`` in model order, or a ValueError naming the entry."""
    if joint_angles is None:
        return []
    if not isinstance(joint_angles, dict):
        raise ValueError(f"joint_angles must be a dict of joint name → (N, dof) degrees or (names, array), "
                         f"got {type(joint_angles).__name__}")
    known = [j.name for j in model.joints]
    unknown = sorted(set(joint_angles) - set(known))
    if unknown:
        raise ValueError(f"joint_angles names {', '.join(map(repr, unknown))}, not joints of the model "
                         f"({', '.join(known) or 'none'})")
    out = []
    for j in model.joints:
        if j.name not in joint_angles:
            continue
        value = joint_angles[j.name]
        if isinstance(value, tuple) and len(value) == 2 and not np.isscalar(value[0]):
            names, values = tuple(str(a) for a in value[0]), value[1]
        else:
            names, values = tuple(j.angle_convention().angle_names), value
        arr = np.asarray(values, dtype=float)
        if arr.ndim == 1:
            arr = arr[:, None]
        if arr.ndim != 2 or arr.shape != (n, len(names)):
            raise ValueError(f"joint_angles[{j.name!r}] must be shaped ({n}, {len(names)}) (samples; angles: "
                             f"{', '.join(names)}), got shape {np.shape(values)}")
        out.append((j.name, names, arr))
    return out


def range_of_motion_rows(joint_angles):
    """Each angle's range of motion over the samples where it is finite.

    Parameters
    ----------
    joint_angles : list of (joint, angle names, (N, dof) array)
        Or a dict of joint → (names, array).

    Returns
    -------
    list of dict
        One per angle: ``joint``, ``angle``, ``min_deg``, ``max_deg``, ``range_deg`` (NaN where the
        angle is never finite).
    """
    items = ([(j, *v) for j, v in joint_angles.items()] if isinstance(joint_angles, dict)
             else list(joint_angles))
    rom = ranges_of_motion({j: v for j, _, v in items}, {j: tuple(n) for j, n, _ in items})
    return [{"joint": j, "angle": a, **figures} for j, angles in rom.items() for a, figures in angles.items()]


# --------------------------------------------------------------------------------------------
# charts
# --------------------------------------------------------------------------------------------

_CHART_W, _CHART_H = 560, 180
_PLOT = (52, 10, 548, 150)          # left, top, right, bottom of the plot area, px


def _ticks(lo, hi, most=6):
    """Round numbers from ``lo`` to ``hi``, at most ``most`` (steps of 1, 2 or 5 times a power of ten)."""
    span = hi - lo
    step = 10.0 ** math.floor(math.log10(span / most)) if span > 0 else 1.0
    for factor in (1, 2, 5, 10, 20, 50):
        if span / (step * factor) <= most:
            step *= factor
            break
    first = math.ceil(lo / step - 1e-9) * step
    return [round(first + k * step, 10) for k in range(int((hi - first) / step + 1e-9) + 1)]


def _chart_svg(k, joint, names, values, t, time_unit):
    """One joint's angles over time as inline SVG, with the cursor ``#coahrs-cursor-K``."""
    x0, y0, x1, y1 = _PLOT
    t0, t1 = float(t[0]), float(t[-1])
    if t1 <= t0:
        t1 = t0 + 1.0
    finite = values[np.isfinite(values)]
    lo, hi = (float(finite.min()), float(finite.max())) if finite.size else (-1.0, 1.0)
    pad = max(0.05 * (hi - lo), 1.0)
    lo, hi = lo - pad, hi + pad
    sx = lambda v: x0 + (v - t0) / (t1 - t0) * (x1 - x0)  # noqa: E731
    sy = lambda v: y1 - (v - lo) / (hi - lo) * (y1 - y0)  # noqa: E731
    parts = [f'<svg class="chart" id="coahrs-chart-{k}" data-joint="{html.escape(joint)}" data-t0="{t0!r}" '
             f'data-t1="{t1!r}" data-x0="{x0}" data-x1="{x1}" viewBox="0 0 {_CHART_W} {_CHART_H}" '
             f'width="{_CHART_W}" height="{_CHART_H}" role="img" aria-label="{html.escape(joint)} angles">',
             f'<rect x="{x0}" y="{y0}" width="{x1 - x0}" height="{y1 - y0}" class="plot"/>']
    for v in _ticks(lo, hi):
        y = sy(v)
        parts.append(f'<line x1="{x0}" x2="{x1}" y1="{y:.1f}" y2="{y:.1f}" class="grid"/>'
                     f'<text x="{x0 - 5}" y="{y + 4:.1f}" class="ytick">{v:.10g}</text>')
    for v in _ticks(t0, t1):
        x = sx(v)
        parts.append(f'<line x1="{x:.1f}" x2="{x:.1f}" y1="{y1}" y2="{y1 + 4}" class="axis"/>'
                     f'<text x="{x:.1f}" y="{y1 + 16}" class="xtick">{v:.10g}</text>')
    unit = "t (s)" if time_unit == "s" else "sample"
    parts.append(f'<text x="{x1}" y="{_CHART_H - 2}" class="xlabel">{unit}</text>'
                 f'<text x="12" y="{y0 + 2}" class="ylabel" transform="rotate(-90 12 {y0 + 2})">°</text>')
    for a in range(len(names)):
        ok = np.isfinite(values[:, a])
        runs = np.split(np.arange(len(t)), np.flatnonzero(np.diff(ok.astype(np.int8))) + 1)
        for run in runs:
            if run.size and ok[run[0]]:
                pts = " ".join(f"{sx(t[i]):.1f},{sy(values[i, a]):.1f}" for i in run)
                parts.append(f'<polyline points="{pts}" fill="none" stroke="{_ANGLE_COLORS[a % 3]}" '
                             f'stroke-width="1.5"/>')
    parts.append(f'<line id="coahrs-cursor-{k}" class="cursor" x1="{x0}" x2="{x0}" y1="{y0}" y2="{y1}"/></svg>')
    return "".join(parts)


def _charts_html(angles, t, time_unit):
    if not angles:
        return '<p class="sub">No joint angles were given.</p>'
    out = []
    for k, (joint, names, values) in enumerate(angles):
        legend = "".join(f'<tr><th><span class="key" style="background:{_ANGLE_COLORS[a % 3]}"></span>'
                         f'{html.escape(name)}</th><td class="num" id="coahrs-angle-{k}-{a}">—</td></tr>'
                         for a, name in enumerate(names))
        out.append(f'<div class="joint"><h3>{html.escape(joint)}</h3><div class="view">'
                   f'{_chart_svg(k, joint, names, values, t, time_unit)}'
                   f'<table class="angles" id="coahrs-angles-{k}">{legend}</table></div></div>')
    return "\n".join(out)


def _rom_html(rows):
    if not rows:
        return '<p class="sub">No joint angles were given.</p>'
    body = "".join(f"<tr><td>{html.escape(r['joint'])}</td><td>{html.escape(r['angle'])}</td>"
                   + "".join(f'<td class="num">{html.escape(format_value(r[key]))}</td>'
                             for key in ("min_deg", "max_deg", "range_deg")) + "</tr>" for r in rows)
    return ('<table class="metrics" id="coahrs-rom-table"><thead><tr><th>joint</th><th>angle</th>'
            "<th>min (°)</th><th>max (°)</th><th>range (°)</th></tr></thead><tbody>" + body + "</tbody></table>")


# --------------------------------------------------------------------------------------------
# the page
# --------------------------------------------------------------------------------------------

_CHAIN_CSS = """
.joint h3 { font-size: 1.02em; margin: 1em 0 0.2em; }
svg.chart { background: #fff; border: 1px solid var(--line); border-radius: 4px; cursor: crosshair; }
svg.chart .plot { fill: none; stroke: var(--line); }
svg.chart .grid { stroke: #eef0f2; }
svg.chart .axis { stroke: var(--muted); }
svg.chart text { font: 11px system-ui, "DejaVu Sans", sans-serif; fill: var(--muted); }
svg.chart .ytick { text-anchor: end; }
svg.chart .xtick { text-anchor: middle; }
svg.chart .xlabel { text-anchor: end; }
svg.chart .cursor { stroke: var(--fg); stroke-width: 1.2; stroke-dasharray: 4 3; }
"""

# The chain.  VIEW_JS (coahrs.report_view) gives the camera, the player and the mouse; this draws
# the segments as bones, parents first, each hanging from its parent's end along its own -Y.
_JS_HEAD = r"""
(function () {
  "use strict";
  var D = JSON.parse(document.getElementById("coahrs-data").textContent);
  var n = D.t.length;
  var CSS_W = 600, CSS_H = 450;
"""

_JS_BODY = r"""
  var AXIS_COLORS = ["#d62728", "#2ca02c", "#1f77b4"];
  // default camera: from the root's right side (its +Z) at the first frame, 20° towards its front,
  // so that flexion (about Z) is seen face on
  var CAM0 = { az: -125 * Math.PI / 180, el: 15 * Math.PI / 180, dist: 9.5 };
  var rootQ = D.q[D.order[0]];
  for (var i0 = 0; i0 < n; i0++) {
    if (rootQ[i0]) {
      var z0 = mv(D.earth_to_display, mv(rot(rootQ[i0]), [0, 0, 1]));
      var x0 = mv(D.earth_to_display, mv(rot(rootQ[i0]), [1, 0, 0]));
      var side = [z0[0] + 0.36 * x0[0], z0[1] + 0.36 * x0[1]];
      if (Math.abs(side[0]) + Math.abs(side[1]) > 1e-3) CAM0.az = Math.atan2(side[1], side[0]);
      break;
    }
  }
  var cam = { az: CAM0.az, el: CAM0.el, dist: CAM0.dist };

  function add(a, b) { return [a[0] + b[0], a[1] + b[1], a[2] + b[2]]; }
  function scaled(a, s) { return [a[0] * s, a[1] * s, a[2] * s]; }
  // earth frame (m, from the root's joint) -> display
  function toDisplay(p) { return scaled(mv(D.earth_to_display, sub(p, D.center)), D.scale); }

  // every segment's origin and end (earth frame, m) at frame i of the quaternions Q; null where
  // its quaternion or an ancestor's is missing
  function chainAt(Q, i) {
    var origin = {}, end = {}, R = {};
    for (var k = 0; k < D.order.length; k++) {
      var s = D.order[k], p = D.parent[s], q = Q[s][i];
      var o = p === null ? [0, 0, 0] : end[p];
      if (!q || !o) { origin[s] = null; end[s] = null; R[s] = null; continue; }
      R[s] = rot(q);
      origin[s] = o;
      end[s] = add(o, mv(R[s], [0, -D.length[s], 0]));
    }
    return { origin: origin, end: end, R: R };
  }
  function rounded(points) {
    var out = {};
    for (var s in points) {
      var p = points[s];
      out[s] = p ? [Math.round(p[0] * 1e6) / 1e6, Math.round(p[1] * 1e6) / 1e6, Math.round(p[2] * 1e6) / 1e6] : null;
    }
    return out;
  }

  function bone(C, s, P, color, width, dash) {
    var a = proj(C, toDisplay(P.origin[s])), b = proj(C, toDisplay(P.end[s]));
    ctx.beginPath(); ctx.setLineDash(dash || []); ctx.lineCap = "round";
    ctx.strokeStyle = color; ctx.lineWidth = width;
    ctx.moveTo(a.x, a.y); ctx.lineTo(b.x, b.y); ctx.stroke();
    ctx.setLineDash([]); ctx.lineCap = "butt";
  }
  function dotAt(C, p, r, color) {
    var a = proj(C, toDisplay(p));
    ctx.beginPath(); ctx.fillStyle = color; ctx.arc(a.x, a.y, r, 0, 2 * Math.PI); ctx.fill();
  }
  function segmentAxes(C, s, P) {
    var mid = scaled(add(P.origin[s], P.end[s]), 0.5), L = 0.3 * D.length[s];
    for (var k = 0; k < 3; k++) {
      var e = [0, 0, 0]; e[k] = L;
      arrow(C, toDisplay(mid), toDisplay(add(mid, mv(P.R[s], e))), AXIS_COLORS[k], 2, "");
    }
  }
  function legend() {
    ctx.font = "13px system-ui, 'DejaVu Sans', sans-serif";
    ctx.textAlign = "left"; ctx.textBaseline = "middle";
    for (var k = 0; k < D.order.length; k++) {
      var s = D.order[k];
      ctx.fillStyle = D.color[s]; ctx.fillRect(12, 12 + 18 * k, 16, 6);
      ctx.fillStyle = "#1b1f24"; ctx.fillText(s, 34, 15 + 18 * k);
    }
    if (D.ref) {
      var y = 15 + 18 * D.order.length;
      ctx.setLineDash([5, 3]); ctx.strokeStyle = "#ff7f0e"; ctx.lineWidth = 2;
      ctx.beginPath(); ctx.moveTo(12, y); ctx.lineTo(28, y); ctx.stroke(); ctx.setLineDash([]);
      ctx.fillStyle = "#1b1f24"; ctx.fillText("reference", 34, y);
    }
    ctx.fillStyle = "#5b6570";
    ctx.fillText("segment axes x, y, z: red, green, blue; earth frame " + D.frame, 12, CSS_H - 14);
  }

  function draw() {
    ctx.setTransform(dpr, 0, 0, dpr, 0, 0);
    ctx.clearRect(0, 0, CSS_W, CSS_H);
    ctx.fillStyle = "#ffffff"; ctx.fillRect(0, 0, CSS_W, CSS_H);
    var C = camera();
    drawGround(C, D.ground);
    drawTriad(C);
    var P = chainAt(D.q, cur), F = D.ref ? chainAt(D.ref, cur) : null;
    var k, s;
    if (F) {
      for (k = 0; k < D.order.length; k++) {
        s = D.order[k];
        if (F.end[s]) bone(C, s, F, "rgba(255,127,14,0.75)", 3, [7, 5]);
      }
    }
    for (k = 0; k < D.order.length; k++) {
      s = D.order[k];
      if (!P.end[s]) continue;
      bone(C, s, P, D.color[s], 8);
      dotAt(C, P.origin[s], 5.5, "#1b1f24");
      dotAt(C, P.end[s], 3.5, "#1b1f24");
    }
    for (k = 0; k < D.order.length; k++) if (P.end[D.order[k]]) segmentAxes(C, D.order[k], P);
    legend();
    canvas.setAttribute("data-frame", String(cur));
    canvas.setAttribute("data-time", String(D.t[cur]));
    canvas.setAttribute("data-ends", JSON.stringify(rounded(P.end)));
    canvas.setAttribute("data-ref-ends", F ? JSON.stringify(rounded(F.end)) : "null");
  }

  function readout() {
    timeEl.textContent = fmtTime(cur) + "  (frame " + (cur + 1) + " of " + n + ", sample " + D.index[cur] + ")";
    for (var k = 0; k < D.angles.length; k++) {
      var J = D.angles[k], row = J.values[cur];
      for (var a = 0; a < J.names.length; a++) {
        document.getElementById("coahrs-angle-" + k + "-" + a).textContent =
          row && row[a] !== null ? row[a].toFixed(1) + "°" : "—";
      }
      var svg = document.getElementById("coahrs-chart-" + k), c = document.getElementById("coahrs-cursor-" + k);
      var t0 = Number(svg.getAttribute("data-t0")), t1 = Number(svg.getAttribute("data-t1"));
      var xa = Number(svg.getAttribute("data-x0")), xb = Number(svg.getAttribute("data-x1"));
      var x = xa + (Number(D.t[cur]) - t0) / (t1 - t0) * (xb - xa);
      c.setAttribute("x1", x.toFixed(2)); c.setAttribute("x2", x.toFixed(2));
    }
  }

  // a click on a chart: the frame nearest the time under the pointer
  function chartClick(ev) {
    var svg = ev.currentTarget, box = svg.getBoundingClientRect();
    var t0 = Number(svg.getAttribute("data-t0")), t1 = Number(svg.getAttribute("data-t1"));
    var xa = Number(svg.getAttribute("data-x0")), xb = Number(svg.getAttribute("data-x1"));
    var x = (ev.clientX - box.left) * svg.viewBox.baseVal.width / box.width;
    var t = t0 + (x - xa) / (xb - xa) * (t1 - t0), best = 0;
    for (var i = 1; i < n; i++) if (Math.abs(PT[i] - t) < Math.abs(PT[best] - t)) best = i;
    setFrame(best);
  }
  for (var kc = 0; kc < D.angles.length; kc++) {
    document.getElementById("coahrs-chart-" + kc).addEventListener("click", chartClick);
  }

  exposeView({ chainAt: function (i) { var P = chainAt(D.q, i); return { origin: P.origin, end: P.end }; } });
  setFrame(0);
})();
"""

_JS = _JS_HEAD + VIEW_JS + _JS_BODY


def _view_geometry(positions, frame):
    """Where the camera looks (earth frame, m), the scale to display units and the ground's height."""
    pts = np.concatenate([np.concatenate(p) for p in positions.values()])
    pts = pts[np.all(np.isfinite(pts), axis=1)]
    if pts.size == 0:
        pts = np.zeros((1, 3))
    center = 0.5 * (pts.min(axis=0) + pts.max(axis=0))
    radius = max(float(np.max(np.linalg.norm(pts - center, axis=1))), 1e-3)
    scale = 2.6 / radius
    m = np.asarray(earth_to_display(frame))
    ground = float(np.min((pts - center) @ m.T[:, 2])) * scale - 0.15
    return [float(v) for v in center], scale, ground


def render_chain_report(model, t_s, segment_quats, joint_angles=None, *, frame="ENU", lengths_m=None,
                        reference=None, title=None, max_frames=2000) -> str:
    """The HTML text of :func:`write_chain_report` (same arguments, nothing written)."""
    _check_model(model)
    frame = check_frame(frame, "frame")
    quats = _segment_quats(model, segment_quats, "segment_quats", None)
    n = next(iter(quats.values())).shape[0]
    ref = None if reference is None else _segment_quats(model, reference, "reference", n)
    if t_s is None:
        t = None
    else:
        t = np.asarray(t_s, dtype=float)
        if t.shape != (n,) or not np.all(np.isfinite(t)):
            raise ValueError(f"t_s must be {n} finite times (s), got shape {t.shape}")
    length = segment_lengths(model, lengths_m)
    angles = _joint_angles(model, joint_angles, n)
    idx = frame_indices(n, max_frames)

    t_view = t[idx] if t is not None else idx.astype(float)
    sub_quats = {s: q[idx] for s, q in quats.items()}
    positions = segment_positions(model, sub_quats, length)
    if ref is not None:
        sub_ref = {s: q[idx] for s, q in ref.items()}
        positions.update({f"ref:{s}": p for s, p in segment_positions(model, sub_ref, length).items()})
    center, scale, ground = _view_geometry(positions, frame)
    order = list(model.order())
    parents = {s: (None if model.parent_joint(s) is None else model.parent_joint(s).parent) for s in order}
    data = {
        **view_data(frame, t, idx, n),
        "order": order,
        "parent": parents,
        "length": length,
        "color": {s: _SEGMENT_COLORS[k % len(_SEGMENT_COLORS)] for k, s in enumerate(order)},
        "center": center,
        "scale": scale,
        "ground": ground,
        "q": {s: rounded_rows(normalized_rows(q), 6) for s, q in sub_quats.items()},
        "ref": None if ref is None else {s: rounded_rows(normalized_rows(q), 6) for s, q in sub_ref.items()},
        "angles": [{"joint": j, "names": list(names), "values": _rounded_cells(values[idx], 3)}
                   for j, names, values in angles],
    }
    rom = range_of_motion_rows(angles)
    data["rom"] = [{k: (v if isinstance(v, str) or math.isfinite(v) else None) for k, v in r.items()} for r in rom]

    duration = None if t is None or n < 2 else float(t[-1] - t[0])
    title = title or (f"coahrs chain report: {model.name}" if model.name else "coahrs chain report")
    summary = [("model", model.name or "—"),
               ("segments", ", ".join(f"{s} ({length[s]:.3g} m)" for s in order)),
               ("joints", ", ".join(f"{j.name} ({j.type}, {j.convention})" for j in model.joints) or "none"),
               ("samples", str(n)),
               ("duration", "—" if duration is None else f"{duration:.3f} s"),
               ("earth frame", f"{frame} ({FRAME_AXES[frame]})"),
               ("quaternions", "[w, x, y, z], Hamilton, segment → earth; angles in degrees"),
               ("reference", "none" if ref is None else "given (dashed orange)"),
               ("3-D view and charts", f"{len(idx)} of {n} samples")]
    summary_html = "".join(f"<tr><th>{html.escape(k)}</th><td>{html.escape(v)}</td></tr>" for k, v in summary)
    charts = _charts_html([(j, names, values[idx]) for j, names, values in angles], t_view, data["time_unit"])
    ref_hint = " The reference segments are the dashed orange lines." if ref is not None else ""
    return page_start(title, PAGE_CSS + _CHAIN_CSS, "Body segments and joint angles") + f"""<table class="summary" id="coahrs-summary">{summary_html}</table>

<h2>3-D view</h2>
<div class="view">
  {view_stage(len(idx), {"frame": 0, "time": "", "ends": "", "ref-ends": ""}, "3-D view of the segments")}
  <div class="readout">
    <div class="time" id="coahrs-time">—</div>
    <p class="hint">Each segment is a bone from its joint (the black dot) along its −Y axis, its axes x, y, z
    (red, green, blue) halfway down; the root's joint is fixed, and the grey triad in the corner shows the earth
    axes ({html.escape(FRAME_AXES[frame])}), drawn with up pointing up.{ref_hint} Drag to turn the camera,
    double-click to reset it; the slider (or its arrow keys), play, or a click on a chart picks the time.</p>
  </div>
</div>

<h2>Joint angles</h2>
{charts}

<h2>Ranges of motion</h2>
<p class="sub">Over all {n} samples (not only those drawn).</p>
{_rom_html(rom)}
</main>
<script type="application/json" id="coahrs-data">{script_json(data)}</script>
<script>{_JS}</script>
</body>
</html>
"""


def _rounded_cells(arr, decimals):
    """Rows as lists rounded to ``decimals``, each non-finite value as None (one angle may be
    missing where the others are not)."""
    vals = np.round(arr, decimals)
    ok = np.isfinite(arr)
    return [[float(v) if good else None for v, good in zip(row, oks)] for row, oks in zip(vals, ok)]


def write_chain_report(path, model, t_s, segment_quats, joint_angles=None, *, frame="ENU", lengths_m=None,
                       reference=None, title=None, max_frames=2000) -> Path:
    """Write a self-contained HTML report of a chain of body segments (atomically); return its path.

    Parameters
    ----------
    path : str or Path
        Destination ``.html`` file (replaced in one rename: a reader never sees half a file).
    model : coahrs.body.BodyModel
        The segments, their tree and joints.
    t_s : array_like, shape (N,), or None
        Time of each sample (s); None: the sample index.
    segment_quats : dict of str → array_like (N, 4)
        Every segment's orientation, segment → ``frame``, ``[w, x, y, z]``; NaN rows where missing
        (the segment and its descendants are not drawn there).  From a simulation:
        ``{s: rec.segments[s].quat for s in rec.segments}``.
    joint_angles : dict, optional
        Joint name → ``(N, dof)`` degrees in the joint's convention (named by
        ``joint.angle_convention().angle_names``) or ``(names, (N, k) degrees)``; a chart and
        rows of the range-of-motion table each.  From a simulation: ``rec.joint_angles_deg``.
    frame : {"ENU", "NED", "NWU"}
        Earth frame of the quaternions.
    lengths_m : float or dict, optional
        Segment lengths (m), one for all or per segment; default the model's
        (``Segment.length_m``), else :data:`DEFAULT_LENGTH_M`.
    reference : dict of str → array_like (N, 4), optional
        The true orientation of every segment, drawn ghosted (dashed).
    title : str, optional
        Page title; default from the model's name.
    max_frames : int
        Most samples embedded for the 3-D view and the charts (evenly subsampled, first and last
        kept); the ranges of motion are of all samples.

    Returns
    -------
    Path
    """
    text = render_chain_report(model, t_s, segment_quats, joint_angles, frame=frame, lengths_m=lengths_m,
                               reference=reference, title=title, max_frames=max_frames)
    data = text.encode("utf-8")
    return atomic_write(Path(path), lambda fh: fh.write(data))
