/* The wavetank dashboard: runs and studies with live progress, gauges against theory, convergence.
 *
 * Rules: every string from the API reaches the page through textContent (or an
 * attribute), never innerHTML; everything is fetched from this service only.
 */
(function () {
  "use strict";
  const $ = (id) => document.getElementById(id);
  const ACTIVE = new Set(["queued", "running"]);
  const PAGE = 15;
  const state = { runsOffset: 0, selected: null, cases: [], seriesFor: null, timer: null };

  // ------------------------------------------------------------------ helpers
  function node(tag, content, cls) {
    const n = document.createElement(tag);
    if (content !== undefined && content !== null) n.textContent = String(content);
    if (cls) n.className = cls;
    return n;
  }

  function clear(n) {
    while (n.firstChild) n.removeChild(n.firstChild);
  }

  function num(v, digits) {
    if (v === null || v === undefined || (typeof v === "number" && !Number.isFinite(v))) return "–";
    if (typeof v !== "number") return String(v);
    if (v !== 0 && (Math.abs(v) < 1e-3 || Math.abs(v) >= 1e6)) return v.toExponential(digits || 2);
    return String(Number(v.toPrecision(digits || 4)));
  }

  function pct(v) {
    return v === null || v === undefined || !Number.isFinite(v) ? "–" : `${(100 * v).toPrecision(3)} %`;
  }

  function when(iso) {
    if (!iso) return "–";
    const d = new Date(iso);
    return Number.isNaN(d.getTime()) ? "–" : d.toLocaleString();
  }

  // Short form for tables: the time today, else the date.
  function whenShort(iso) {
    if (!iso) return "–";
    const d = new Date(iso);
    if (Number.isNaN(d.getTime())) return "–";
    return d.toDateString() === new Date().toDateString() ? d.toLocaleTimeString() : d.toLocaleDateString();
  }

  function token() {
    return $("token").value.trim();
  }

  async function api(path, init) {
    const opts = Object.assign({ headers: {} }, init || {});
    if (opts.body !== undefined) opts.headers["Content-Type"] = "application/json";
    if (opts.method && opts.method !== "GET" && token()) opts.headers.Authorization = `Bearer ${token()}`;
    const res = await fetch(path, opts);
    let data = null;
    try { data = await res.json(); } catch (e) { data = null; }
    if (!res.ok) {
      const err = new Error(describeError(res.status, data));
      err.status = res.status;
      throw err;
    }
    return data;
  }

  function describeError(status, data) {
    if (status === 401) return "the service needs a token: paste it in the Token field";
    const detail = data && data.detail;
    if (Array.isArray(detail)) {
      return detail.map((d) => {
        const loc = (d.loc || []).filter((p) => p !== "body").join(".");
        return loc ? `${loc}: ${d.msg}` : d.msg;
      }).join("; ");
    }
    if (typeof detail === "string") return detail;
    return `request failed (HTTP ${status})`;
  }

  function say(id, msg, ok) {
    const p = $(id);
    p.textContent = msg;
    p.className = `message ${ok ? "ok" : "error"}`;
  }

  // "key = value" lines; the value is JSON when it parses (numbers, true, null, [..]), else a string.
  function parseOverrides(text) {
    const out = {};
    text.split(/\r?\n/).forEach((raw, i) => {
      const line = raw.trim();
      if (!line || line.startsWith("#")) return;
      const m = line.match(/^([A-Za-z_][\w.]*)\s*[=:]\s*(.*)$/);
      if (!m) throw new Error(`overrides line ${i + 1}: expected dotted.key = value`);
      let value = m[2].trim();
      try { value = JSON.parse(value); } catch (e) { /* a bare string such as stokes2 */ }
      out[m[1]] = value;
    });
    return out;
  }

  function badge(el, status) {
    el.textContent = status;
    el.className = `badge ${status}`;
  }

  function bar(value) {
    const p = document.createElement("progress");
    p.max = 1;
    p.value = Math.max(0, Math.min(1, value || 0));
    return p;
  }

  // ------------------------------------------------------------------ health and cases
  async function refreshHealth() {
    try {
      const h = await api("/api/health");
      $("health-dot").className = `dot ${h.workers > 0 ? "up" : "wait"}`;
      $("health-text").textContent = `v${h.version} · ${h.workers} worker${h.workers === 1 ? "" : "s"}`
        + (h.dask && h.dask !== "ready" ? ` · ${h.dask}` : "");
    } catch (e) {
      $("health-dot").className = "dot down";
      $("health-text").textContent = "service unreachable";
    }
  }

  async function loadCases() {
    const data = await api("/api/cases?limit=100");
    state.cases = data.items;
    for (const id of ["case", "study-case"]) {
      const sel = $(id);
      clear(sel);
      for (const c of data.items) {
        const o = node("option", c.name);
        o.value = c.name;
        sel.appendChild(o);
      }
    }
    const preferred = data.items.find((c) => c.name === "paper-stokes") ? "paper-stokes" : (data.items[0] || {}).name;
    if (preferred) { $("case").value = preferred; $("study-case").value = preferred; }
    describeCase();
  }

  function describeCase() {
    const c = state.cases.find((x) => x.name === $("case").value);
    $("case-description").textContent = c
      ? `${c.description} (about ${c.particles_est.toLocaleString()} particles at dx0 = ${c.dx} m, ${c.duration} s)`
      : "";
  }

  // ------------------------------------------------------------------ lists
  async function refreshRuns() {
    const data = await api(`/api/runs?limit=${PAGE}&offset=${state.runsOffset}`);
    const body = $("runs-body");
    clear(body);
    for (const r of data.items) {
      const tr = document.createElement("tr");
      tr.dataset.id = r.id;
      tr.tabIndex = 0;
      if (state.selected && state.selected.id === r.id) tr.className = "selected";
      tr.appendChild(node("td", r.case));
      const st = node("td");
      const b = node("span");
      badge(b, r.status);
      st.appendChild(b);
      tr.appendChild(st);
      const pr = node("td");
      pr.appendChild(bar(r.progress));
      tr.appendChild(pr);
      tr.appendChild(node("td", num(r.dx)));
      tr.appendChild(node("td", whenShort(r.created_at)));
      tr.addEventListener("click", () => select("run", r.id));
      tr.addEventListener("keydown", (ev) => { if (ev.key === "Enter") select("run", r.id); });
      body.appendChild(tr);
    }
    $("runs-empty").classList.toggle("hidden", data.total > 0);
    const last = Math.min(state.runsOffset + PAGE, data.total);
    $("runs-page").textContent = data.total ? `${state.runsOffset + 1}–${last} of ${data.total}` : "";
    $("runs-prev").disabled = state.runsOffset === 0;
    $("runs-next").disabled = last >= data.total;
  }

  async function refreshStudies() {
    const data = await api("/api/studies?limit=10");
    const body = $("studies-body");
    clear(body);
    for (const s of data.items) {
      const tr = document.createElement("tr");
      tr.tabIndex = 0;
      if (state.selected && state.selected.id === s.id) tr.className = "selected";
      tr.appendChild(node("td", s.name));
      tr.appendChild(node("td", s.kind));
      const st = node("td");
      const b = node("span");
      badge(b, s.status);
      st.appendChild(b);
      tr.appendChild(st);
      tr.appendChild(node("td", `${s.counts.completed + s.counts.diverged}/${s.n_runs}`));
      const pr = node("td");
      pr.appendChild(bar(s.progress));
      tr.appendChild(pr);
      tr.addEventListener("click", () => select("study", s.id));
      tr.addEventListener("keydown", (ev) => { if (ev.key === "Enter") select("study", s.id); });
      body.appendChild(tr);
    }
    $("studies-empty").classList.toggle("hidden", data.total > 0);
  }

  // ------------------------------------------------------------------ detail: run
  function select(kind, id) {
    state.selected = { kind, id };
    state.seriesFor = null;
    $("detail-empty").classList.add("hidden");
    $("run-detail").classList.toggle("hidden", kind !== "run");
    $("study-detail").classList.toggle("hidden", kind !== "study");
    refreshDetail();
  }

  const RUN_METRICS = [
    ["mae_a", "MAE_a (amplitude)", pct], ["mae_p", "MAE_p (phase)", pct],
    ["reflection_coefficient", "reflection coefficient", num], ["wave_height_m", "wave height (m)", num],
    ["wave_height_ref_m", "theory wave height (m)", num], ["water_level_drift_m", "water level drift (m)", num],
    ["mass_change_rel", "relative mass change", num], ["particles", "particles", num], ["steps", "time steps", num],
    ["dt_mean", "mean dt (s)", num], ["c0", "c0 (m/s)", num], ["wall_time_s", "wall time (s)", num],
    ["particle_steps_per_s", "particle-steps per second", num], ["reason_code", "guard reason code", String],
  ];

  async function showRun(id) {
    const r = await api(`/api/runs/${encodeURIComponent(id)}`);
    const art = $("run-detail");
    art.dataset.status = r.status;
    art.dataset.id = r.id;
    $("run-title").textContent = r.case;
    badge($("run-status"), r.status);
    $("run-progress").value = r.progress;
    $("run-meta").textContent = `run ${r.id} · ${num(r.sim_time, 3)} of ${num(r.duration)} s simulated · `
      + `about ${num(r.particles_est)} fluid particles estimated · submitted ${when(r.created_at)}`
      + (r.attempts > 1 ? ` · ${r.attempts} attempts` : "");
    $("run-reason").textContent = r.reason || "";
    $("run-cancel").classList.toggle("hidden", !ACTIVE.has(r.status));
    const done = r.status === "completed" || r.status === "diverged";
    $("run-downloads").classList.toggle("hidden", !done);
    $("run-gauges").href = `/api/runs/${r.id}/gauges.nc`;
    $("run-summary").href = `/api/runs/${r.id}/summary.json`;
    const tbody = $("run-metrics").tBodies[0];
    clear(tbody);
    const s = r.summary || {};
    for (const [key, label, f] of RUN_METRICS) {
      if (!(key in s)) continue;
      const tr = document.createElement("tr");
      tr.appendChild(node("th", label));
      tr.appendChild(node("td", s[key] === null ? "–" : f(s[key])));
      tbody.appendChild(tr);
    }
    if (s.mae_a_reason) {
      const tr = document.createElement("tr");
      tr.appendChild(node("th", "no MAE because"));
      tr.appendChild(node("td", s.mae_a_reason));
      tbody.appendChild(tr);
    }
    if (done && state.seriesFor !== r.id) {
      state.seriesFor = r.id;
      await drawSeries(r.id);
    } else if (!done) {
      const charts = $("run-charts");
      clear(charts);
      charts.appendChild(node("p", ACTIVE.has(r.status) ? "the gauges appear when the run finishes" : "no gauges", "empty"));
    }
  }

  async function drawSeries(id) {
    const data = await api(`/api/runs/${encodeURIComponent(id)}/series.json`);
    const charts = $("run-charts");
    clear(charts);
    for (const g of data.gauges) {
      const fig = node("figure");
      fig.appendChild(node("figcaption", `gauge ${g.name} at x = ${num(g.x)} m`));
      const box = node("div");
      fig.appendChild(box);
      charts.appendChild(fig);
      const series = [{ name: "SPH η", x: data.time, y: g.eta }];
      if (g.eta_ref.some((v) => v !== null && v !== 0)) series.push({ name: "theory", x: data.time, y: g.eta_ref, dash: true });
      SvgChart.draw(box, { series, xLabel: "t (s)", yLabel: "η (m)", height: 240 });
    }
    if (!data.gauges.length) charts.appendChild(node("p", "this case has no gauges", "empty"));
  }

  // ------------------------------------------------------------------ detail: study
  function labelText(label) {
    return Object.entries(label || {}).map(([k, v]) => `${k} = ${v}`).join(", ") || "–";
  }

  async function showStudy(id) {
    const s = await api(`/api/studies/${encodeURIComponent(id)}`);
    const art = $("study-detail");
    art.dataset.status = s.status;
    art.dataset.id = s.id;
    $("study-title").textContent = s.name;
    badge($("study-status"), s.status);
    $("study-progress").value = s.progress;
    $("study-meta").textContent = `${s.kind} study ${s.id} · ${s.n_runs} runs · submitted ${when(s.created_at)}`
      + (s.order !== null && s.order !== undefined ? ` · observed order p = ${num(s.order, 3)}` : "")
      + (s.gci !== null && s.gci !== undefined ? ` · GCI fine = ${pct(s.gci)}` : "")
      + (s.reason ? ` · ${s.reason}` : "");
    $("study-cancel").classList.toggle("hidden", !ACTIVE.has(s.status));
    $("study-report").classList.toggle("hidden", !s.links.report);
    $("study-report").href = s.links.report || "#";
    $("study-nc").classList.toggle("hidden", !s.links.campaign_nc);
    $("study-nc").href = s.links.campaign_nc || "#";

    const rows = s.metrics || [];
    const tbody = $("study-runs").tBodies[0];
    clear(tbody);
    for (const m of rows) {
      const tr = document.createElement("tr");
      tr.appendChild(node("td", labelText(m.label)));
      const st = node("td");
      const b = node("span");
      badge(b, m.status);
      st.appendChild(b);
      tr.appendChild(st);
      tr.appendChild(node("td", pct(m.mae_a)));
      tr.appendChild(node("td", pct(m.mae_p)));
      tr.appendChild(node("td", num(m.wall_time_s)));
      tr.appendChild(node("td", num(m.particles)));
      tr.appendChild(node("td", m.outcome || "–"));
      tbody.appendChild(tr);
    }
    const good = rows.filter((m) => m.status === "completed");
    const hasMae = good.some((m) => Number.isFinite(m.mae_a) || Number.isFinite(m.mae_p));
    const maeCaption = $("study-mae-chart").previousElementSibling;
    if (hasMae || !good.length) {
      maeCaption.textContent = "MAE against dx0";
      SvgChart.draw($("study-mae-chart"), {
        series: [
          { name: "MAE_a", x: good.map((m) => m.dx), y: good.map((m) => m.mae_a), markers: true },
          { name: "MAE_p", x: good.map((m) => m.dx), y: good.map((m) => m.mae_p), markers: true, dash: true },
        ],
        xLabel: "dx0 (m)", yLabel: "MAE (fraction)", logX: true, logY: true, width: 420, height: 260,
        empty: "no finished run yet",
      });
    } else {  // no wave, no MAE (still water): the water level drift is what converges
      maeCaption.textContent = "|water level drift| against dx0 (no wave: no MAE)";
      SvgChart.draw($("study-mae-chart"), {
        series: [{ name: "|drift|", x: good.map((m) => m.dx),
          y: good.map((m) => (Number.isFinite(m.water_level_drift_m) ? Math.abs(m.water_level_drift_m) : null)),
          markers: true }],
        xLabel: "dx0 (m)", yLabel: "|drift| (m)", logX: true, logY: true, width: 420, height: 260,
      });
    }
    const bySpeed = good.slice().sort((a, b) => a.wall_time_s - b.wall_time_s);
    SvgChart.draw($("study-speed-chart"), {
      series: [{ name: "max(MAE_a, MAE_p)", x: bySpeed.map((m) => m.wall_time_s),
        y: bySpeed.map((m) => (m.mae_a === null && m.mae_p === null ? null : Math.max(m.mae_a || 0, m.mae_p || 0))),
        markers: true }],
      xLabel: "wall time (s)", yLabel: "MAE (fraction)", logX: true, logY: true, width: 420, height: 260,
      empty: "no MAE to trade against speed (no wave)",
    });

    const gtb = $("study-gci").tBodies[0];
    clear(gtb);
    const conv = s.convergence || {};
    const entries = [];
    for (const [k, v] of Object.entries(conv)) {
      if (k === "error_fit") continue;
      if (k === "wave_height_per_gauge") {
        for (const [g, gv] of Object.entries(v.gauges || {})) entries.push([`wave height at ${g}`, gv]);
      } else entries.push([k, v]);
    }
    for (const [name, v] of entries) {
      const tr = document.createElement("tr");
      tr.appendChild(node("td", name));
      tr.appendChild(node("td", num(v.order, 3)));
      tr.appendChild(node("td", num(v.f_extrapolated)));
      tr.appendChild(node("td", pct(v.gci_fine)));
      tr.appendChild(node("td", pct(v.gci_coarse)));
      tr.appendChild(node("td", v.note || ""));
      gtb.appendChild(tr);
    }
    if (!entries.length) {
      const tr = document.createElement("tr");
      const td = node("td", "needs three resolutions with results");
      td.colSpan = 6;
      tr.appendChild(td);
      gtb.appendChild(tr);
    }
    const figs = $("study-figures");
    if (figs.dataset.for !== `${s.id}:${(s.figures || []).join(",")}`) {
      figs.dataset.for = `${s.id}:${(s.figures || []).join(",")}`;
      clear(figs);
      for (const name of s.figures || []) {
        const fig = node("figure");
        fig.appendChild(node("figcaption", name.replace(/_/g, " ")));
        const img = document.createElement("img");
        img.alt = name;
        img.src = `/api/studies/${encodeURIComponent(s.id)}/figures/${encodeURIComponent(name)}.svg`;
        fig.appendChild(img);
        figs.appendChild(fig);
      }
    }
  }

  async function refreshDetail() {
    if (!state.selected) return;
    try {
      if (state.selected.kind === "run") await showRun(state.selected.id);
      else await showStudy(state.selected.id);
    } catch (e) {
      if (e.status === 404) state.selected = null;
    }
  }

  // ------------------------------------------------------------------ forms
  async function submitRun(ev) {
    ev.preventDefault();
    let overrides;
    try { overrides = parseOverrides($("overrides").value); } catch (e) { say("run-message", e.message, false); return; }
    $("submit-run").disabled = true;
    try {
      const r = await api("/api/runs", { method: "POST", body: JSON.stringify({ case: $("case").value, set: overrides }) });
      say("run-message", `queued run ${r.id}` + (r.warnings && r.warnings.length ? ` · warning: ${r.warnings.join("; ")}` : ""), true);
      state.runsOffset = 0;
      select("run", r.id);
      await refreshRuns();
    } catch (e) {
      say("run-message", e.message, false);
    } finally {
      $("submit-run").disabled = false;
    }
  }

  async function submitStudy(ev) {
    ev.preventDefault();
    let overrides;
    try { overrides = parseOverrides($("study-overrides").value); } catch (e) { say("study-message", e.message, false); return; }
    const dx = $("study-dx").value.split(/[,\s]+/).filter(Boolean).map(Number);
    if (!dx.length || dx.some((v) => !Number.isFinite(v) || v <= 0)) {
      say("study-message", "dx0: give positive numbers in metres, e.g. 0.04, 0.02, 0.01", false);
      return;
    }
    $("submit-study").disabled = true;
    try {
      const s = await api("/api/studies", {
        method: "POST", body: JSON.stringify({ case: $("study-case").value, dx, set: overrides }),
      });
      say("study-message", `queued study ${s.id} (${s.runs.length} runs)`, true);
      select("study", s.id);
      await refreshStudies();
    } catch (e) {
      say("study-message", e.message, false);
    } finally {
      $("submit-study").disabled = false;
    }
  }

  async function cancelSelected() {
    if (!state.selected) return;
    const path = state.selected.kind === "run" ? "runs" : "studies";
    try {
      await api(`/api/${path}/${encodeURIComponent(state.selected.id)}`, { method: "DELETE" });
    } catch (e) {
      say(state.selected.kind === "run" ? "run-message" : "study-message", e.message, false);
    }
    await tick();
  }

  // ------------------------------------------------------------------ loop
  async function tick() {
    await Promise.allSettled([refreshHealth(), refreshRuns(), refreshStudies(), refreshDetail()]);
  }

  function init() {
    const saved = sessionStorage.getItem("wavetank-token");
    if (saved) $("token").value = saved;
    $("token").addEventListener("change", () => sessionStorage.setItem("wavetank-token", token()));
    $("case").addEventListener("change", describeCase);
    $("run-form").addEventListener("submit", submitRun);
    $("study-form").addEventListener("submit", submitStudy);
    $("run-cancel").addEventListener("click", cancelSelected);
    $("study-cancel").addEventListener("click", cancelSelected);
    $("runs-prev").addEventListener("click", () => { state.runsOffset = Math.max(0, state.runsOffset - PAGE); refreshRuns(); });
    $("runs-next").addEventListener("click", () => { state.runsOffset += PAGE; refreshRuns(); });
    loadCases().catch((e) => say("run-message", `cannot load the cases: ${e.message}`, false));
    tick();
    state.timer = setInterval(tick, 1500);
  }

  document.addEventListener("DOMContentLoaded", init);
})();
