/* svgchart.js: small line and scatter charts drawn as SVG (no library, no network).
 *
 *   SvgChart.draw(container, {
 *     series: [{name, x: [...], y: [...], dash: false, markers: false, line: true}],
 *     xLabel, yLabel, logX: false, logY: false, width: 640, height: 280,
 *   })
 *
 * Every text goes in through textContent, so names and labels from the API are
 * never parsed as markup. Each drawn series is a <path class="series">.
 */
(function (global) {
  "use strict";
  const NS = "http://www.w3.org/2000/svg";
  const PALETTE = ["#1f6fb2", "#d1495b", "#2a9d8f", "#e9a03b", "#6a4c93", "#4d908e", "#8d6a9f", "#577590"];

  function el(name, attrs, parent) {
    const node = document.createElementNS(NS, name);
    for (const [k, v] of Object.entries(attrs || {})) node.setAttribute(k, String(v));
    if (parent) parent.appendChild(node);
    return node;
  }

  function text(parent, x, y, content, attrs) {
    const t = el("text", Object.assign({ x, y }, attrs || {}), parent);
    t.textContent = content;
    return t;
  }

  function finite(v) {
    return typeof v === "number" && Number.isFinite(v);
  }

  // "Nice" linear ticks (1, 2, 5 x 10^k steps).
  function linearTicks(lo, hi, count) {
    if (!(hi > lo)) {
      const d = Math.abs(lo) > 0 ? Math.abs(lo) * 0.1 : 1;
      lo -= d; hi += d;
    }
    const raw = (hi - lo) / Math.max(count, 1);
    const mag = Math.pow(10, Math.floor(Math.log10(raw)));
    const norm = raw / mag;
    const step = (norm >= 5 ? 10 : norm >= 2 ? 5 : norm >= 1 ? 2 : 1) * mag;
    const start = Math.floor(lo / step) * step;
    const end = Math.ceil(hi / step) * step;
    const ticks = [];
    for (let v = start; v <= end + step * 1e-9; v += step) ticks.push(Math.abs(v) < step * 1e-9 ? 0 : v);
    return { lo: start, hi: end, ticks };
  }

  function logTicks(lo, hi) {
    let a = Math.floor(Math.log10(lo));
    let b = Math.ceil(Math.log10(hi));
    if (a === b) { a -= 1; b += 1; }
    const ticks = [];
    for (let k = a; k <= b; k++) {
      for (const m of b - a <= 2 ? [1, 2, 5] : [1]) {
        const v = m * Math.pow(10, k);
        if (v >= Math.pow(10, a) && v <= Math.pow(10, b)) ticks.push(v);
      }
    }
    return { lo: Math.pow(10, a), hi: Math.pow(10, b), ticks };
  }

  function fmt(v) {
    if (v === 0) return "0";
    const a = Math.abs(v);
    if (a >= 1e4 || a < 1e-3) return v.toExponential(0);
    return String(Number(v.toPrecision(3)));
  }

  function axis(values, log, count) {
    const vals = values.filter((v) => finite(v) && (!log || v > 0));
    if (!vals.length) return null;
    let lo = Math.min(...vals);
    let hi = Math.max(...vals);
    return log ? logTicks(lo, hi) : linearTicks(lo, hi, count);
  }

  function draw(container, opts) {
    while (container.firstChild) container.removeChild(container.firstChild);
    const W = opts.width || 640;
    const H = opts.height || 280;
    const m = { l: 62, r: 16, t: 26, b: 44 };  // the legend sits in the top margin, off the data
    const series = (opts.series || []).filter((s) => s && s.x && s.y && s.x.length);
    const xs = [].concat(...series.map((s) => s.x));
    const ys = [].concat(...series.map((s) => s.y));
    const ax = axis(xs, opts.logX, 6);
    const ay = axis(ys, opts.logY, 5);
    if (!ax || !ay) {
      const p = document.createElement("p");
      p.className = "chart-empty";
      p.textContent = opts.empty || "nothing to plot yet";
      container.appendChild(p);
      return null;
    }
    const svg = el("svg", { viewBox: `0 0 ${W} ${H}`, class: "chart", role: "img" }, container);
    const title = el("title", {}, svg);
    title.textContent = opts.title || `${opts.yLabel || "y"} against ${opts.xLabel || "x"}`;
    const pw = W - m.l - m.r;
    const ph = H - m.t - m.b;
    const tx = opts.logX ? (v) => Math.log10(v) : (v) => v;
    const ty = opts.logY ? (v) => Math.log10(v) : (v) => v;
    const sx = (v) => m.l + ((tx(v) - tx(ax.lo)) / (tx(ax.hi) - tx(ax.lo))) * pw;
    const sy = (v) => m.t + ph - ((ty(v) - ty(ay.lo)) / (ty(ay.hi) - ty(ay.lo))) * ph;

    const grid = el("g", { class: "grid" }, svg);
    const labels = el("g", { class: "tick-labels" }, svg);
    for (const v of ax.ticks) {
      const x = sx(v);
      el("line", { x1: x, x2: x, y1: m.t, y2: m.t + ph }, grid);
      text(labels, x, m.t + ph + 16, fmt(v), { "text-anchor": "middle" });
    }
    for (const v of ay.ticks) {
      const y = sy(v);
      el("line", { x1: m.l, x2: m.l + pw, y1: y, y2: y }, grid);
      text(labels, m.l - 6, y + 4, fmt(v), { "text-anchor": "end" });
    }
    el("rect", { x: m.l, y: m.t, width: pw, height: ph, class: "frame" }, svg);
    text(svg, m.l + pw / 2, H - 6, opts.xLabel || "", { class: "axis-label", "text-anchor": "middle" });
    text(svg, 14, m.t + ph / 2, opts.yLabel || "", {
      class: "axis-label", "text-anchor": "middle", transform: `rotate(-90 14 ${m.t + ph / 2})`,
    });

    const plot = el("g", { class: "plot" }, svg);
    const legend = el("g", { class: "legend" }, svg);
    series.forEach((s, i) => {
      const color = s.color || PALETTE[i % PALETTE.length];
      let d = "";
      let pen = false;
      const pts = [];
      for (let k = 0; k < s.x.length; k++) {
        const x = s.x[k];
        const y = s.y[k];
        const ok = finite(x) && finite(y) && (!opts.logX || x > 0) && (!opts.logY || y > 0);
        if (!ok) { pen = false; continue; }
        const px = sx(x).toFixed(2);
        const py = sy(y).toFixed(2);
        d += `${pen ? "L" : "M"}${px} ${py}`;
        pen = true;
        pts.push([px, py]);
      }
      if (!d) return;
      const path = el("path", {
        d, class: "series", fill: "none", stroke: color, "stroke-width": s.width || 1.8,
        "stroke-linejoin": "round", "stroke-linecap": "round",
      }, plot);
      path.dataset.series = s.name || `series ${i + 1}`;
      if (s.dash) path.setAttribute("stroke-dasharray", "6 4");
      if (s.line === false) path.setAttribute("stroke-opacity", "0");
      if (s.markers) {
        for (const [px, py] of pts) el("circle", { cx: px, cy: py, r: 3.5, fill: color, class: "marker" }, plot);
      }
      const ly = 12;
      const lx = m.l + i * 150;
      el("line", { x1: lx, x2: lx + 22, y1: ly, y2: ly, stroke: color, "stroke-width": 2,
        "stroke-dasharray": s.dash ? "6 4" : "none" }, legend);
      text(legend, lx + 28, ly + 4, s.name || `series ${i + 1}`);
    });
    return svg;
  }

  global.SvgChart = { draw, linearTicks, logTicks };
})(window);
