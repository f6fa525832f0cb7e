"""The pieces that the HTML reports share: their style, their data embedding and the 3-D canvas view.

:mod:`coahrs.report` (one sensor) and :mod:`coahrs.report_chain` (a chain of body segments) are
pages of the same kind: one self-contained ``.html`` file, the data as JSON in
``<script type="application/json" id="coahrs-data">``, drawn on ``<canvas id="coahrs-canvas">``
by plain ES5 written here (no library, no network), with a time slider ``#coahrs-slider``, a play
button ``#coahrs-play``, a speed menu ``#coahrs-speed`` and the time ``#coahrs-time``.

:data:`VIEW_JS` is the view's machinery, pasted into each page's script (one function scope):
vector algebra (``rot(q)``, ``mv``, ``dot``, ``cross``, ``unit``), a pinhole camera that orbits the
origin (``camera()``, ``proj``), ``line`` and ``arrow`` on the canvas, the ground grid and the
earth-axes triad, the player (``setFrame``, ``play``, ``pause``, its clock made non-decreasing), the
mouse (drag turns the camera, double-click resets it, space plays) and ``exposeView(extra)`` for
``window.coahrsView``.  The page's script defines, before it, ``D`` (the data: ``t``,
``units_per_s``, ``time_unit``, ``frame``, ``earth_to_display``), ``n`` (frames) and ``CSS_W``,
``CSS_H`` (canvas size in CSS pixels); and, before the first ``setFrame``, ``cam`` and ``CAM0``
(``{az, el, dist}``), ``draw()`` and ``readout()``.
"""

from __future__ import annotations

import html
import json

import numpy as np

__all__ = ["PAGE_CSS", "VIEW_JS", "FRAME_AXES", "script_json", "rounded_rows", "earth_to_display",
           "frame_indices", "view_data", "page_start", "view_stage"]

#: The axes of each earth frame, in words.
FRAME_AXES = {
    "NED": "x north, y east, z down",
    "ENU": "x east, y north, z up",
    "NWU": "x north, y west, z up",
}


def script_json(obj) -> str:
    """JSON that is safe inside ``<script>``: no ``</script>`` or ``<!--`` can appear (a value JSON
    has no type for, as its text)."""
    text = json.dumps(obj, separators=(",", ":"), allow_nan=False, ensure_ascii=True, default=str)
    return text.replace("<", "\\u003c").replace(">", "\\u003e").replace("&", "\\u0026")


def rounded_rows(arr, decimals):
    """Rows as lists of floats rounded to ``decimals``, a row with any non-finite value as None."""
    out = []
    ok = np.all(np.isfinite(arr), axis=1)
    vals = np.round(arr, decimals)
    for i in range(arr.shape[0]):
        out.append([float(v) for v in vals[i]] if ok[i] else None)
    return out


def earth_to_display(frame):
    """Coordinate map from ``frame`` to the view's (east, north, up) frame, as nested lists."""
    from .frames import frame_matrix

    return [[float(v) + 0.0 for v in row] for row in frame_matrix(frame, "ENU")]


def frame_indices(n, max_frames):
    """The samples a page embeds of ``n``: at most ``max_frames``, evenly spaced, first and last
    kept (``ValueError`` for a ``max_frames`` that is not an integer >= 1)."""
    try:
        max_frames = int(max_frames)
    except (TypeError, ValueError):
        raise ValueError(f"max_frames must be an integer >= 1, got {max_frames!r}") from None
    if max_frames < 1:
        raise ValueError(f"max_frames must be an integer >= 1, got {max_frames!r}")
    m = min(n, max_frames)
    return np.unique(np.round(np.linspace(0, n - 1, m)).astype(np.int64))


def view_data(frame, t, idx, n):
    """The data keys that :data:`VIEW_JS` reads, for the frames ``idx`` of ``n`` samples at times
    ``t`` (s, all ``n`` of them; None: the sample index, played at ``n / 20`` samples a second)."""
    t_view = t[idx] if t is not None else idx.astype(float)
    return {
        "frame": frame,
        "earth_to_display": earth_to_display(frame),
        "time_unit": "s" if t is not None else "sample",
        "units_per_s": 1.0 if t is not None else max(1.0, n / 20.0),
        "n_samples": n,
        "index": [int(i) for i in idx],
        "t": [round(float(v), 6) for v in t_view],
    }


def page_start(title, css, lead) -> str:
    """A page's HTML from ``<!DOCTYPE html>`` to its heading ``title`` and the paragraph ``lead``
    (plain text, escaped here) under it; ``css`` is the page's style sheet."""
    from . import __version__

    version = html.escape(__version__)
    return f"""<!DOCTYPE html>
<html lang="en">
<head>
<meta charset="utf-8">
<meta name="viewport" content="width=device-width, initial-scale=1">
<meta name="generator" content="coahrs {version}">
<title>{html.escape(title)}</title>
<link rel="icon" href="data:,">
<style>{css}</style>
</head>
<body>
<main>
<h1>{html.escape(title)}</h1>
<p class="sub">{html.escape(lead)}, written by coahrs {version}.</p>
"""


def view_stage(n_frames, attributes, label) -> str:
    """The 3-D view's canvas and its controls (play, the time slider over ``n_frames`` frames,
    speed); ``attributes`` are the canvas' ``data-`` attributes (names without ``data-``, start
    values) that the page's script keeps up to date, ``label`` its accessible name."""
    attrs = "".join(f' data-{html.escape(k)}="{html.escape(str(v))}"' for k, v in attributes.items())
    return f"""<div class="stage">
    <canvas id="coahrs-canvas" tabindex="0" width="600" height="450"{attrs}
            aria-label="{html.escape(label)}"></canvas>
    <div class="controls">
      <button id="coahrs-play" type="button" aria-pressed="false">&#9654; Play</button>
      <input id="coahrs-slider" type="range" min="0" max="{int(n_frames) - 1}" step="1" value="0"
             aria-label="time">
      <label>speed <select id="coahrs-speed">
        <option value="0.1">0.1×</option><option value="0.25">0.25×</option><option value="0.5">0.5×</option>
        <option value="1" selected>1×</option><option value="2">2×</option><option value="4">4×</option>
      </select></label>
    </div>
  </div>"""


PAGE_CSS = """
:root { --est: #1f77b4; --ref: #ff7f0e; --err: #d62728; --fg: #1b1f24; --muted: #5b6570;
        --line: #d6dbe0; --bg: #ffffff; --panel: #f5f7f9; }
* { box-sizing: border-box; }
body { margin: 0; padding: 24px 32px 48px; color: var(--fg); background: var(--bg);
       font: 15px/1.45 system-ui, -apple-system, "Segoe UI", Roboto, "DejaVu Sans", "Liberation Sans",
             Arial, sans-serif; }
main { max-width: 1180px; margin: 0 auto; }
h1 { font-size: 1.6em; margin: 0 0 0.3em; }
h2 { font-size: 1.2em; margin: 1.6em 0 0.5em; padding-bottom: 0.2em; border-bottom: 1px solid var(--line); }
p.sub { color: var(--muted); margin: 0 0 1em; }
table { border-collapse: collapse; margin: 0.3em 1.5em 0.8em 0; font-variant-numeric: tabular-nums; }
th, td { padding: 3px 12px; border-bottom: 1px solid var(--line); text-align: left; }
thead th { background: var(--panel); font-weight: 600; }
td.num { text-align: right; font-family: ui-monospace, "DejaVu Sans Mono", "Liberation Mono", monospace; }
caption { caption-side: top; text-align: left; color: var(--muted); padding-bottom: 3px; }
.tables { display: flex; flex-wrap: wrap; align-items: flex-start; }
.view { display: flex; flex-wrap: wrap; gap: 20px; align-items: flex-start; }
.stage { background: var(--panel); border: 1px solid var(--line); border-radius: 6px; padding: 8px; }
#coahrs-canvas { display: block; width: 600px; height: 450px; background: #fff; border-radius: 4px;
                 cursor: grab; touch-action: none; }
.controls { display: flex; align-items: center; gap: 10px; margin-top: 8px; }
.controls input[type=range] { flex: 1; }
.controls button { min-width: 84px; padding: 4px 10px; font: inherit; }
.readout { flex: 1 1 300px; min-width: 300px; max-width: 540px; }
.readout .time { font-size: 1.15em; font-weight: 600; margin-bottom: 6px;
                 font-family: ui-monospace, "DejaVu Sans Mono", monospace; }
.key { display: inline-block; width: 14px; height: 10px; margin-right: 6px; vertical-align: middle; }
.key.est { background: var(--est); } .key.ref { border: 2px solid var(--ref); } .key.err { background: var(--err); }
.hint { color: var(--muted); font-size: 0.9em; }
figure { margin: 0.5em 0 1.5em; }
figure img { max-width: 100%; height: auto; border: 1px solid var(--line); }
figcaption { color: var(--muted); font-size: 0.92em; margin-top: 4px; }
"""


VIEW_JS = r"""
  var canvas = document.getElementById("coahrs-canvas");
  var ctx = canvas.getContext("2d");
  var slider = document.getElementById("coahrs-slider");
  var playBtn = document.getElementById("coahrs-play");
  var speedSel = document.getElementById("coahrs-speed");
  var timeEl = document.getElementById("coahrs-time");
  var dpr = Math.max(1, Math.min(3, window.devicePixelRatio || 1));
  canvas.width = Math.round(CSS_W * dpr);
  canvas.height = Math.round(CSS_H * dpr);
  var cur = 0, playing = false, playT = 0, lastTs = null;
  // playback clock: the times made non-decreasing, so a timestamp glitch cannot stall the player
  var PT = [];
  (function () {
    var m = -Infinity;
    for (var k = 0; k < n; k++) { var v = Number(D.t[k]); if (isFinite(v) && v > m) m = v; PT.push(m); }
  })();

  function rot(q) {
    var w = q[0], x = q[1], y = q[2], z = q[3];
    var s = Math.sqrt(w * w + x * x + y * y + z * z) || 1;
    w /= s; x /= s; y /= s; z /= s;
    return [[1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)]];
  }
  function mv(M, v) {
    return [M[0][0] * v[0] + M[0][1] * v[1] + M[0][2] * v[2],
            M[1][0] * v[0] + M[1][1] * v[1] + M[1][2] * v[2],
            M[2][0] * v[0] + M[2][1] * v[1] + M[2][2] * v[2]];
  }
  function sub(a, b) { return [a[0] - b[0], a[1] - b[1], a[2] - b[2]]; }
  function dot(a, b) { return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]; }
  function cross(a, b) { return [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]; }
  function unit(a) { var l = Math.sqrt(dot(a, a)) || 1; return [a[0] / l, a[1] / l, a[2] / l]; }

  function camera() {
    var ce = Math.cos(cam.el);
    var eye = [cam.dist * ce * Math.cos(cam.az), cam.dist * ce * Math.sin(cam.az), cam.dist * Math.sin(cam.el)];
    var f = unit([-eye[0], -eye[1], -eye[2]]);
    var r = unit(cross(f, [0, 0, 1]));
    var u = cross(r, f);
    var focal = 0.5 * Math.min(CSS_W, CSS_H) / Math.tan(19 * Math.PI / 180);
    return { eye: eye, f: f, r: r, u: u, focal: focal };
  }
  function proj(C, p) {
    var d = sub(p, C.eye);
    var z = Math.max(dot(d, C.f), 0.05);
    return { x: CSS_W / 2 + C.focal * dot(d, C.r) / z, y: CSS_H / 2 - C.focal * dot(d, C.u) / z, z: z };
  }
  // body (sensor) coordinates -> display coordinates (east, north, up)
  function line(C, a, b, color, width, dash) {
    var pa = proj(C, a), pb = proj(C, b);
    ctx.beginPath();
    ctx.setLineDash(dash || []);
    ctx.strokeStyle = color; ctx.lineWidth = width;
    ctx.moveTo(pa.x, pa.y); ctx.lineTo(pb.x, pb.y); ctx.stroke();
    ctx.setLineDash([]);
  }
  function arrow(C, a, b, color, width, label, dash) {
    line(C, a, b, color, width, dash);
    var pa = proj(C, a), pb = proj(C, b);
    var dx = pb.x - pa.x, dy = pb.y - pa.y, l = Math.sqrt(dx * dx + dy * dy);
    if (l > 1e-6) {
      var ux = dx / l, uy = dy / l, h = Math.min(12, 0.35 * l) * (width > 2 ? 1 : 0.8);
      ctx.beginPath(); ctx.fillStyle = color;
      ctx.moveTo(pb.x, pb.y);
      ctx.lineTo(pb.x - h * ux - 0.5 * h * uy, pb.y - h * uy + 0.5 * h * ux);
      ctx.lineTo(pb.x - h * ux + 0.5 * h * uy, pb.y - h * uy - 0.5 * h * ux);
      ctx.closePath(); ctx.fill();
      if (label) {
        ctx.font = "bold 14px system-ui, 'DejaVu Sans', sans-serif";
        ctx.textAlign = "center"; ctx.textBaseline = "middle";
        ctx.fillText(label, pb.x + 13 * ux, pb.y + 13 * uy);
      }
    }
  }


  function drawGround(C, z) {
    var g = 3;
    for (var k = -g; k <= g; k++) {
      line(C, [k, -g, z], [k, g, z], "#e1e5ea", 1);
      line(C, [-g, k, z], [g, k, z], "#e1e5ea", 1);
    }
  }

  // earth-frame triad in the lower-right corner: the camera's rotation, no perspective
  function drawTriad(C) {
    var cx = CSS_W - 62, cy = CSS_H - 62, L = 38, M = D.earth_to_display;
    ctx.beginPath(); ctx.fillStyle = "rgba(245,247,249,0.9)"; ctx.strokeStyle = "#d6dbe0"; ctx.lineWidth = 1;
    ctx.arc(cx, cy, 52, 0, 2 * Math.PI); ctx.fill(); ctx.stroke();
    ctx.font = "bold 13px system-ui, 'DejaVu Sans', sans-serif";
    ctx.textAlign = "center"; ctx.textBaseline = "middle";
    for (var i = 0; i < 3; i++) {
      var e = [M[0][i], M[1][i], M[2][i]];
      var ex = cx + L * dot(e, C.r), ey = cy - L * dot(e, C.u);
      ctx.beginPath(); ctx.strokeStyle = "#59626d"; ctx.lineWidth = 2;
      ctx.moveTo(cx, cy); ctx.lineTo(ex, ey); ctx.stroke();
      var dx = ex - cx, dy = ey - cy, l = Math.sqrt(dx * dx + dy * dy) || 1;
      ctx.fillStyle = "#2d333a";
      ctx.fillText(D.frame.charAt(i), ex + 9 * dx / l, ey + 9 * dy / l);
    }
    ctx.font = "11px system-ui, 'DejaVu Sans', sans-serif"; ctx.fillStyle = "#5b6570";
    ctx.fillText("earth " + D.frame, cx, cy - 63);
  }


  function fmtTime(i) {
    var t = D.t[i];
    return D.time_unit === "s" ? "t = " + t.toFixed(3) + " s" : "sample " + t;
  }


  function setFrame(i, fromPlayer) {
    i = Math.round(Number(i));
    if (!isFinite(i)) i = 0;
    cur = Math.max(0, Math.min(n - 1, i));
    if (String(slider.value) !== String(cur)) slider.value = String(cur);
    if (!fromPlayer) playT = PT[cur];
    readout();
    draw();
    return cur;
  }

  function tick(ts) {
    if (!playing) return;
    if (lastTs === null) lastTs = ts;
    var dt = Math.min(0.25, Math.max(0, (ts - lastTs) / 1000));
    lastTs = ts;
    playT += dt * Number(speedSel.value || 1) * D.units_per_s;
    var i = cur;
    while (i + 1 < n && PT[i + 1] <= playT) i++;
    if (i !== cur) setFrame(i, true);
    if (cur >= n - 1) { pause(); return; }
    window.requestAnimationFrame(tick);
  }
  function play() {
    if (playing || n < 2) return;
    if (cur >= n - 1) setFrame(0);
    playing = true; lastTs = null; playT = PT[cur];
    playBtn.textContent = "\u275A\u275A Pause";
    playBtn.setAttribute("aria-pressed", "true");
    window.requestAnimationFrame(tick);
  }
  function pause() {
    playing = false;
    playBtn.textContent = "\u25B6 Play";
    playBtn.setAttribute("aria-pressed", "false");
  }

  slider.addEventListener("input", function () { setFrame(slider.value); });
  slider.addEventListener("change", function () { setFrame(slider.value); });
  playBtn.addEventListener("click", function () { if (playing) pause(); else play(); });

  var drag = null;
  canvas.addEventListener("pointerdown", function (ev) {
    drag = { x: ev.clientX, y: ev.clientY, az: cam.az, el: cam.el };
    if (canvas.setPointerCapture) { try { canvas.setPointerCapture(ev.pointerId); } catch (e) { /* ignore */ } }
  });
  canvas.addEventListener("pointermove", function (ev) {
    if (!drag) return;
    cam.az = drag.az - (ev.clientX - drag.x) * 0.01;
    cam.el = Math.max(-1.45, Math.min(1.45, drag.el + (ev.clientY - drag.y) * 0.01));
    draw();
  });
  function endDrag() { drag = null; }
  canvas.addEventListener("pointerup", endDrag);
  canvas.addEventListener("pointercancel", endDrag);
  canvas.addEventListener("dblclick", function () { cam.az = CAM0.az; cam.el = CAM0.el; draw(); });
  canvas.addEventListener("keydown", function (ev) {
    if (ev.key === " ") { ev.preventDefault(); if (playing) pause(); else play(); }
  });


  // the page's test hook: window.coahrsView, these members and the page's own
  function exposeView(extra) {
    var api = {
      setFrame: function (i) { return setFrame(i); },
      frame: function () { return cur; },
      nFrames: n,
      play: play,
      pause: pause,
      isPlaying: function () { return playing; },
      redraw: draw,
      data: D
    };
    for (var key in extra) if (Object.prototype.hasOwnProperty.call(extra, key)) api[key] = extra[key];
    window.coahrsView = api;
  }
"""
