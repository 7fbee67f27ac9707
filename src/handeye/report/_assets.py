"""Style sheet and script of the HTML report, inlined into every report (no network fetches).

The script is plain ES2015 without libraries. It runs once on load, renders the 3D view into
the canvas `#scene3d` from the JSON in `<script id="scene-data">`, wires the error-vector gain
of the image overlays, and then sets `data-report-ready="1"` on `<body>`. Errors are caught
and written into `data-report-errors` (empty when none), so a headless browser run can check
that the page worked from its dumped DOM.

Conventions:
    Scene coordinates are the robot base frame, metres, z up. Segments are
    `[x1, y1, z1, x2, y2, z2, color_index, line_width_px]`; labels `[x, y, z, text,
    color_index, dy_px]`.
"""

from __future__ import annotations

STYLE = """
:root { --fg: #1d2430; --muted: #5b6472; --line: #d8dde4; --bg: #ffffff; --panel: #f5f7fa;
  --good: #1f7a3a; --good-bg: #e3f4e8; --check: #8a5a00; --check-bg: #fff3d6;
  --bad: #a4262c; --accent: #2b6cb0; }
* { box-sizing: border-box; }
body { margin: 0; font: 14px/1.45 system-ui, -apple-system, "Segoe UI", Roboto, sans-serif;
  color: var(--fg); background: var(--bg); }
main { max-width: 1180px; margin: 0 auto; padding: 20px 24px 60px; }
h1 { font-size: 22px; margin: 0 0 4px; }
h2 { font-size: 17px; margin: 28px 0 10px; padding-bottom: 4px; border-bottom: 1px solid var(--line); }
h3 { font-size: 14px; margin: 0 0 6px; }
.sub { color: var(--muted); margin: 0 0 14px; }
.sub code { font-size: 12px; }
.verdict { padding: 10px 14px; border-radius: 6px; font-weight: 600; margin: 10px 0 16px;
  border: 1px solid transparent; }
.verdict.good { background: var(--good-bg); color: var(--good); border-color: #b7e0c3; }
.verdict.check { background: var(--check-bg); color: var(--check); border-color: #f0d58c; }
.verdict.fail { background: #fde2e1; color: #9b1c1c; border-color: #f5b5b2; }
ul.diagnosis { margin: 0 0 16px; padding-left: 20px; }
ul.diagnosis li.fail { color: #9b1c1c; }
.cards { display: grid; grid-template-columns: repeat(auto-fit, minmax(500px, 1fr)); gap: 14px; }
#quality { grid-column: 1 / -1; }
table.pose th:first-child { width: 40%; }
.card { background: var(--panel); border: 1px solid var(--line); border-radius: 6px; padding: 12px 14px;
  min-width: 0; overflow-x: auto; }
table.pose th { white-space: normal; }
table.pose td.quat { white-space: normal; text-align: left; word-spacing: 4px; }
.card.mount { border-color: var(--accent); border-width: 2px; }
table { border-collapse: collapse; width: 100%; }
td, th { padding: 3px 8px 3px 0; text-align: left; vertical-align: top; }
th { color: var(--muted); font-weight: 500; white-space: nowrap; }
td.num, th.num { text-align: right; font-variant-numeric: tabular-nums; white-space: nowrap; }
.kv th { width: 46%; }
.big { font-size: 16px; font-weight: 600; font-variant-numeric: tabular-nums; }
.std { color: var(--muted); font-weight: 400; font-size: 13px; }
.muted { color: var(--muted); }
.grid-table { border: 1px solid var(--line); }
.grid-table th, .grid-table td { border-bottom: 1px solid var(--line); padding: 4px 8px; }
.grid-table thead th { background: var(--panel); }
tr.chosen td { background: #eaf2fb; font-weight: 600; }
tr.failed td { color: var(--bad); }
ul.warnings { margin: 6px 0; padding-left: 20px; }
ul.warnings li { margin: 2px 0; }
.feedback { white-space: pre-line; background: var(--panel); border-left: 3px solid var(--accent);
  padding: 8px 12px; margin: 8px 0; }
figure { margin: 0; }
.chart svg { width: 100%; height: auto; display: block; }
.chart .bar { fill: #3182bd; }
.chart .bar.high { fill: #e6550d; }
.chart .bar.unused { fill: #9aa3ad; }
.chart .bar.nodata { fill: #c9ced5; }
.chart .band-unused { fill: #fbe3e3; }
.chart .pnp { stroke: #1d2430; stroke-width: 2; }
.chart .axis { stroke: #8a93a0; stroke-width: 1; }
.chart .grid { stroke: #e4e8ee; stroke-width: 1; }
.chart text { font-size: 11px; fill: #5b6472; }
.chart text.x-mark { fill: #a4262c; font-size: 12px; font-weight: 700; }
.chart .frame:hover .bar { opacity: 0.75; }
.legend span { display: inline-block; margin-right: 14px; color: var(--muted); font-size: 12px; }
.swatch { display: inline-block; width: 10px; height: 10px; margin-right: 4px; vertical-align: -1px; }
.images { display: grid; grid-template-columns: repeat(auto-fit, minmax(380px, 1fr)); gap: 14px; }
.images figure.wide { grid-column: 1 / -1; }
.images svg { cursor: zoom-in; }
.images figure.wide svg { cursor: zoom-out; }
.images figure { background: var(--panel); border: 1px solid var(--line); border-radius: 6px; padding: 8px; }
.images svg { width: 100%; height: auto; display: block; background: #000; }
.images figcaption { margin-top: 6px; font-size: 13px; }
.images .det { fill: none; stroke: #22c55e; }
.images .pred { fill: none; stroke: #ff2d78; }
.images .err { stroke: #ffd400; }
.tag { display: inline-block; font-size: 11px; padding: 0 6px; border-radius: 8px; margin-right: 6px;
  background: #e4e8ee; color: var(--fg); font-weight: 600; }
.tag.worst { background: #fde2d2; color: #8a3300; }
.tag.best { background: #dff3e4; color: #1f7a3a; }
.viewer { position: relative; border: 1px solid var(--line); border-radius: 6px; background: #fbfcfd; }
#scene3d { width: 100%; height: 520px; display: block; cursor: grab; touch-action: none; }
#scene3d.dragging { cursor: grabbing; }
.viewer .hint { position: absolute; right: 10px; top: 8px; font-size: 12px; color: var(--muted); }
.viewer button { position: absolute; left: 10px; top: 8px; font-size: 12px; }
pre.raw { background: var(--panel); padding: 10px; overflow: auto; font-size: 12px; max-height: 420px; }
details { margin: 8px 0; }
summary { cursor: pointer; color: var(--accent); }
footer { margin-top: 40px; color: var(--muted); font-size: 12px; }
"""

SCRIPT = r"""
(function () {
  "use strict";
  var body = document.body;
  var errors = [];
  function fail(where, err) {
    var text = where + ": " + (err && err.message ? err.message : String(err));
    errors.push(text);
    body.setAttribute("data-report-errors", errors.join(" | "));
  }
  window.addEventListener("error", function (ev) { fail("script", ev.message || "error"); });

  function readJson(id) {
    var el = document.getElementById(id);
    return el ? JSON.parse(el.textContent) : null;
  }

  function initViewer() {
    var canvas = document.getElementById("scene3d");
    var scene = readJson("scene-data");
    if (!canvas || !scene) { return; }
    var ctx = canvas.getContext("2d");
    var segs = scene.segments, labels = scene.labels, colors = scene.colors;
    var radius = Math.max(scene.radius, 1e-3);
    var home = { yaw: -0.9, pitch: 0.5, dist: 2.5 * radius };
    var view = { yaw: home.yaw, pitch: home.pitch, dist: home.dist,
                 cx: scene.center[0], cy: scene.center[1], cz: scene.center[2] };
    var width = 1, height = 1;

    function project(x, y, z) {
      x -= view.cx; y -= view.cy; z -= view.cz;
      var cyw = Math.cos(view.yaw), syw = Math.sin(view.yaw);
      var x1 = cyw * x - syw * y, y1 = syw * x + cyw * y;
      var cp = Math.cos(view.pitch), sp = Math.sin(view.pitch);
      var depth = cp * y1 - sp * z + view.dist;
      var up = sp * y1 + cp * z;
      var f = 1.35 * Math.min(width, height);
      var s = f / Math.max(depth, 1e-9);
      return [width / 2 + x1 * s, height / 2 - up * s, depth];
    }

    function draw() {
      ctx.clearRect(0, 0, width, height);
      var near = 0.02 * radius;
      var items = [];
      for (var i = 0; i < segs.length; i++) {
        var g = segs[i];
        var a = project(g[0], g[1], g[2]), b = project(g[3], g[4], g[5]);
        if (a[2] < near || b[2] < near) { continue; }
        items.push([a[2] + b[2], a, b, g[6], g[7]]);
      }
      items.sort(function (p, q) { return q[0] - p[0]; });
      ctx.lineCap = "round";
      for (var k = 0; k < items.length; k++) {
        var it = items[k];
        ctx.strokeStyle = colors[it[3]];
        ctx.lineWidth = it[4];
        ctx.beginPath();
        ctx.moveTo(it[1][0], it[1][1]);
        ctx.lineTo(it[2][0], it[2][1]);
        ctx.stroke();
      }
      ctx.font = "12px system-ui, sans-serif";
      for (var j = 0; j < labels.length; j++) {
        var l = labels[j];
        var p = project(l[0], l[1], l[2]);
        if (p[2] < near) { continue; }
        ctx.fillStyle = colors[l[4]];
        ctx.fillText(l[3], p[0] + 5, p[1] - 5 + (l[5] || 0));
      }
      canvas.setAttribute("data-segments", String(items.length));
    }

    function resize() {
      var rect = canvas.getBoundingClientRect();
      var dpr = window.devicePixelRatio || 1;
      width = Math.max(rect.width, 1); height = Math.max(rect.height, 1);
      canvas.width = Math.round(width * dpr); canvas.height = Math.round(height * dpr);
      ctx.setTransform(dpr, 0, 0, dpr, 0, 0);
      draw();
    }

    var drag = null;
    canvas.addEventListener("pointerdown", function (ev) {
      drag = { x: ev.clientX, y: ev.clientY, pan: ev.shiftKey || ev.button === 2 };
      canvas.classList.add("dragging");
      if (canvas.setPointerCapture) { canvas.setPointerCapture(ev.pointerId); }
    });
    canvas.addEventListener("pointermove", function (ev) {
      if (!drag) { return; }
      var dx = ev.clientX - drag.x, dy = ev.clientY - drag.y;
      drag.x = ev.clientX; drag.y = ev.clientY;
      if (drag.pan) {
        var s = view.dist / (1.35 * Math.min(width, height));
        var c = Math.cos(view.yaw), sn = Math.sin(view.yaw);
        var sp = Math.sin(view.pitch), cp = Math.cos(view.pitch);
        view.cx += (-c * dx + sp * sn * dy) * s;
        view.cy += (sn * dx + sp * c * dy) * s;
        view.cz += cp * dy * s;
      } else {
        view.yaw += dx * 0.008;
        view.pitch = Math.max(-1.55, Math.min(1.55, view.pitch + dy * 0.008));
      }
      draw();
    });
    function endDrag() { drag = null; canvas.classList.remove("dragging"); }
    canvas.addEventListener("pointerup", endDrag);
    canvas.addEventListener("pointercancel", endDrag);
    canvas.addEventListener("contextmenu", function (ev) { ev.preventDefault(); });
    canvas.addEventListener("wheel", function (ev) {
      ev.preventDefault();
      var factor = Math.exp(ev.deltaY * 0.0015);
      view.dist = Math.max(0.2 * radius, Math.min(40 * radius, view.dist * factor));
      draw();
    }, { passive: false });
    var reset = document.getElementById("scene-reset");
    if (reset) {
      reset.addEventListener("click", function () {
        view.yaw = home.yaw; view.pitch = home.pitch; view.dist = home.dist;
        view.cx = scene.center[0]; view.cy = scene.center[1]; view.cz = scene.center[2];
        draw();
      });
    }
    window.addEventListener("resize", resize);
    resize();
  }

  function initOverlays() {
    var select = document.getElementById("err-gain");
    if (!select) { return; }
    var lines = document.querySelectorAll("line.err");
    function apply() {
      var gain = parseFloat(select.value) || 1;
      for (var i = 0; i < lines.length; i++) {
        var l = lines[i];
        var x = parseFloat(l.getAttribute("x1")), y = parseFloat(l.getAttribute("y1"));
        l.setAttribute("x2", String(x + gain * parseFloat(l.getAttribute("data-dx"))));
        l.setAttribute("y2", String(y + gain * parseFloat(l.getAttribute("data-dy"))));
      }
    }
    select.addEventListener("change", apply);
    apply();
    var figures = document.querySelectorAll("figure.frame-image");
    for (var k = 0; k < figures.length; k++) {
      (function (fig) {
        var svg = fig.querySelector("svg");
        if (svg) { svg.addEventListener("click", function () { fig.classList.toggle("wide"); }); }
      })(figures[k]);
    }
  }

  try { initViewer(); } catch (err) { fail("3d view", err); }
  try { initOverlays(); } catch (err) { fail("image overlays", err); }
  body.setAttribute("data-report-ready", "1");
})();
"""

__all__ = ["SCRIPT", "STYLE"]
