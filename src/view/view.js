// stencil view: draws the frames the server streams on /ws (docs/view.md). No libraries.
"use strict";
const token = document.querySelector('meta[name="stencil-token"]').content;
const $ = (id) => document.getElementById(id);
const state = { frame: null, history: [], lastSample: 0, frames: 0, view: null };

function viridis(s) {
  // A few stops of matplotlib's viridis, linearly interpolated; s in [0, 1].
  const c = [[68, 1, 84], [59, 82, 139], [33, 145, 140], [94, 201, 98], [253, 231, 37]];
  s = Math.max(0, Math.min(1, s)) * (c.length - 1);
  const i = Math.min(Math.floor(s), c.length - 2), f = s - i;
  const m = (k) => Math.round(c[i][k] + f * (c[i + 1][k] - c[i][k]));
  return `rgb(${m(0)},${m(1)},${m(2)})`;
}
function diverging(s) {
  s = Math.max(-1, Math.min(1, s));
  const v = Math.round(255 * (1 - Math.abs(s)));
  return s > 0 ? `rgb(255,${v},${v})` : `rgb(${v},${v},255)`;
}
const fmt = (v, d = 3) => (v === null || v === undefined || !isFinite(v)) ? "–" : Number(v).toPrecision(d);

function connect() {
  const ws = new WebSocket(`ws://${location.host}/ws`);
  ws.onopen = () => { $("conn").textContent = "live"; $("conn").className = "good"; };
  ws.onclose = () => { $("conn").textContent = "disconnected (retrying)"; $("conn").className = "bad"; setTimeout(connect, 1000); };
  ws.onmessage = (ev) => {
    const m = JSON.parse(ev.data);
    if (m.type === "history") { state.history = m.points; return; }
    if (m.type !== "frame") return;
    state.frame = m; state.frames += 1;
    if (m.sample && m.sample.id > state.lastSample && m.sample.point) {
      state.lastSample = m.sample.id; state.history.push(m.sample.point);
      if (state.history.length > 1200) state.history.shift();
    }
    draw();
  };
}

function header(f) {
  const fresh = f.slots.filter((s) => !s.stale && s.pos).length;
  $("model").textContent = `model: ${f.model || "–"}`;
  $("switch").textContent = f.last_switch ? `last switch: → ${f.last_switch.model} at t = ${f.last_switch.t.toFixed(1)} s (seq ${f.last_switch.seq})` : "last switch: none seen";
  $("heard").textContent = `${fresh} of ${f.bots} drones fresh`;
  $("signed").textContent = f.signed ? "signed mesh" : "UNSIGNED mesh";
  document.body.dataset.drones = String(fresh);
  document.body.dataset.frames = String(state.frames);
  document.body.dataset.model = f.model || "";
}

// World (north, east) → canvas: east right, north up, equal aspect, smoothed bounds.
function viewOf(f, w, h) {
  const pts = f.slots.filter((s) => s.pos).map((s) => s.pos);
  if (!pts.length) return state.view;
  let n0 = Infinity, n1 = -Infinity, e0 = Infinity, e1 = -Infinity;
  for (const p of pts) { n0 = Math.min(n0, p[0]); n1 = Math.max(n1, p[0]); e0 = Math.min(e0, p[1]); e1 = Math.max(e1, p[1]); }
  const span = Math.max(n1 - n0, e1 - e0, 4) * 1.4;
  const target = { cn: (n0 + n1) / 2, ce: (e0 + e1) / 2, span };
  const v = state.view;
  if (!v || Math.abs(v.span - span) > 0.3 * span) { state.view = target; }
  else { const a = 0.1; state.view = { cn: v.cn + a * (target.cn - v.cn), ce: v.ce + a * (target.ce - v.ce), span: v.span + a * (span - v.span) }; }
  return state.view;
}

function drawSwarm(f) {
  const cv = $("swarm"), g = cv.getContext("2d");
  const W = cv.width, H = cv.height, plotW = W - 175;
  g.clearRect(0, 0, W, H);
  const v = viewOf(f, plotW, H);
  if (!v) { g.fillText("waiting for positions…", 20, 20); return; }
  const scale = Math.min(plotW, H - 30) / v.span;
  const X = (p) => plotW / 2 + (p[1] - v.ce) * scale, Y = (p) => (H - 30) / 2 + 10 - (p[0] - v.cn) * scale;
  // The wind's vorticity from the simulator's ground truth.
  const wd = f.wind;
  if (wd && wd.vorticity) {
    const m = wd.max_abs > 0 ? wd.max_abs : 1;
    for (let r = 0; r < wd.rows; r++) for (let c = 0; c < wd.cols; c++) {
      const p = [wd.north0 + r * wd.step, wd.east0 + c * wd.step];
      g.fillStyle = diverging(wd.vorticity[r * wd.cols + c] / m);
      g.fillRect(X(p), Y([p[0] + wd.step, p[1]]), wd.step * scale + 1, wd.step * scale + 1);
    }
  }
  // Axes in metres.
  g.strokeStyle = "#90a4ae"; g.fillStyle = "#455a64"; g.font = "11px sans-serif"; g.lineWidth = 1;
  const step = niceStep(v.span / 6);
  for (let e = Math.ceil((v.ce - v.span) / step) * step; e <= v.ce + v.span; e += step) {
    const x = X([0, e]); if (x < 0 || x > plotW) continue;
    g.beginPath(); g.moveTo(x, H - 22); g.lineTo(x, H - 18); g.stroke(); g.fillText(e.toFixed(0), x - 6, H - 6);
  }
  for (let n = Math.ceil((v.cn - v.span) / step) * step; n <= v.cn + v.span; n += step) {
    const y = Y([n, 0]); if (y < 10 || y > H - 25) continue;
    g.beginPath(); g.moveTo(0, y); g.lineTo(5, y); g.stroke(); g.fillText(n.toFixed(0), 7, y + 4);
  }
  g.fillText("east, m →", plotW - 70, H - 6); g.fillText("↑ north, m", 4, 12);
  // The affine fit of the pattern (dashed outline through the slots' affine images).
  const aff = f.slots.map((s) => s.affine).filter((p) => p);
  if (aff.length > 2) {
    g.setLineDash([6, 4]); g.strokeStyle = "#6a1b9a"; g.lineWidth = 2; g.beginPath();
    aff.forEach((p, i) => (i ? g.lineTo(X(p), Y(p)) : g.moveTo(X(p), Y(p)))); g.closePath(); g.stroke(); g.setLineDash([]);
  }
  // Colour scale of the drones.
  const by = $("colour-by").value;
  const val = (s) => (by === "chi" ? s.chi : s.force_abs);
  const vals = f.slots.map(val).filter((x) => x !== null && x !== undefined && isFinite(x));
  const vmax = vals.length ? Math.max(...vals, 1e-9) : 1;
  g.fillStyle = "#fff"; g.fillRect(plotW, 0, W - plotW, H);
  if (wd && wd.vorticity) { const m = wd.max_abs > 0 ? wd.max_abs : 1; colourBar(g, W - 150, 20, 16, H - 90, (s) => diverging(2 * s - 1), -m, m, "vorticity Γ, s⁻¹ (red > 0: clockwise)", `wind at sim t = ${wd.t.toFixed(1)} s`); }
  colourBar(g, W - 60, 20, 16, H - 90, viridis, 0, vmax, by === "chi" ? "drones: χᵢ, m²" : "drones: |F|/m, m s⁻²", null);
  for (const s of f.slots) {
    if (!s.pos) continue;
    const x = X(s.pos), y = Y(s.pos);
    if (s.reference) {
      const rx = X(s.reference), ry = Y(s.reference);
      g.strokeStyle = "rgba(0,0,0,0.5)"; g.lineWidth = 1;
      g.beginPath(); g.moveTo(x, y); g.lineTo(rx, ry); g.stroke();
      g.beginPath(); g.arc(rx, ry, 4, 0, 2 * Math.PI); g.stroke();
    }
    if (s.force) {
      const k = 4 * scale;  // 1 m s⁻² is drawn 4 m long
      g.strokeStyle = "#d84315"; g.lineWidth = 1.5;
      g.beginPath(); g.moveTo(x, y); g.lineTo(x + s.force[1] * k, y - s.force[0] * k); g.stroke();
    }
    const q = val(s);
    g.fillStyle = s.stale ? "#9e9e9e" : (q === null || q === undefined ? "#3f51b5" : viridis(q / vmax));
    g.strokeStyle = s.holding ? "#d50000" : "#000"; g.lineWidth = s.holding ? 2.5 : 1;
    g.beginPath(); g.arc(x, y, 7, 0, 2 * Math.PI); g.fill(); g.stroke();
    g.fillStyle = "#000"; g.font = "11px sans-serif";
    g.fillText(String(s.slot) + (s.stale ? " stale" : ""), x + 9, y - 6);
  }
  g.fillStyle = "#333"; g.fillText("red arrows: non-affine force (1 m s⁻² ≙ 4 m); red ring: holding", 8, H - 34);
}

function niceStep(x) { const p = Math.pow(10, Math.floor(Math.log10(x))); const m = x / p; return (m < 2 ? 1 : m < 5 ? 2 : 5) * p; }

function colourBar(g, x, y, w, h, cmap, lo, hi, label, note) {
  for (let k = 0; k < h; k++) { g.fillStyle = cmap(1 - k / h); g.fillRect(x, y + k, w, 1); }
  g.strokeStyle = "#000"; g.lineWidth = 1; g.strokeRect(x, y, w, h);
  g.fillStyle = "#000"; g.font = "10px sans-serif";
  for (let k = 0; k <= 4; k++) { const v = hi - (k / 4) * (hi - lo); g.fillText(fmt(v, 2), x + w + 2, y + (k / 4) * h + 3); }
  g.save(); g.translate(x - 3, y + h / 2); g.rotate(-Math.PI / 2); g.textAlign = "center"; g.fillText(label, 0, 0); g.restore();
  if (note) { g.font = "10px sans-serif"; g.fillText(note, x - 20, y + h + 16); }
}

function logPlot(cv, series, opts) {
  const g = cv.getContext("2d"), W = cv.width, H = cv.height, L = 58, B = 34, T = 8, R = 10;
  g.clearRect(0, 0, W, H);
  const all = series.flatMap((s) => s.pts).filter((p) => p[1] > 0 && isFinite(p[1]) && (!opts.logx || p[0] > 0));
  g.strokeStyle = "#000"; g.strokeRect(L, T, W - L - R, H - T - B);
  g.fillStyle = "#000"; g.font = "11px sans-serif";
  g.fillText(opts.xlabel, W / 2 - 40, H - 4);
  g.save(); g.translate(12, H / 2); g.rotate(-Math.PI / 2); g.textAlign = "center"; g.fillText(opts.ylabel, 0, 0); g.restore();
  if (!all.length) { g.fillText("no samples yet", L + 10, T + 20); return; }
  let x0 = Math.min(...all.map((p) => p[0])), x1 = Math.max(...all.map((p) => p[0]));
  if (opts.xmin !== undefined) x0 = Math.min(x0, opts.xmin);
  let y0 = Math.log10(Math.min(...all.map((p) => p[1]))), y1 = Math.log10(Math.max(...all.map((p) => p[1])));
  y0 = Math.floor(y0 - 0.1); y1 = Math.ceil(y1 + 0.1); if (y1 <= y0) y1 = y0 + 1;
  const lx = (x) => (opts.logx ? Math.log10(x) : x);
  let a = lx(x0), b = lx(x1); if (b <= a) b = a + 1;
  const X = (x) => L + ((lx(x) - a) / (b - a)) * (W - L - R), Y = (y) => T + (1 - (Math.log10(y) - y0) / (y1 - y0)) * (H - T - B);
  for (let e = y0; e <= y1; e++) { const y = Y(Math.pow(10, e)); g.fillText(`1e${e}`, 18, y + 4); g.strokeStyle = "#eceff1"; g.beginPath(); g.moveTo(L, y); g.lineTo(W - R, y); g.stroke(); }
  for (let k = 0; k <= 4; k++) { const xv = opts.logx ? Math.pow(10, a + (k / 4) * (b - a)) : a + (k / 4) * (b - a); g.fillText(fmt(xv, 3), X(xv) - 10, H - B + 14); }
  for (const s of series) {
    g.strokeStyle = s.colour; g.fillStyle = s.colour; g.lineWidth = 2; g.setLineDash(s.dash || []);
    const pts = s.pts.filter((p) => p[1] > 0 && isFinite(p[1]));
    if (s.dots) { for (const p of pts) { g.beginPath(); g.arc(X(p[0]), Y(p[1]), 3.5, 0, 2 * Math.PI); g.fill(); } }
    else { g.beginPath(); pts.forEach((p, i) => (i ? g.lineTo(X(p[0]), Y(p[1])) : g.moveTo(X(p[0]), Y(p[1])))); g.stroke(); }
    g.setLineDash([]);
  }
  if (opts.vline !== undefined && opts.vline !== null) {
    g.strokeStyle = "#000"; g.lineWidth = 2; g.setLineDash([5, 3]); g.beginPath(); g.moveTo(X(opts.vline), T); g.lineTo(X(opts.vline), H - B); g.stroke(); g.setLineDash([]);
  }
  let ky = T + 14;
  for (const s of series.concat(opts.vlineLabel ? [{ label: opts.vlineLabel, colour: "#000" }] : [])) {
    g.fillStyle = s.colour; g.fillRect(L + 8, ky - 8, 14, 3); g.fillStyle = "#000"; g.fillText(s.label, L + 26, ky - 4); ky += 14;
  }
}

function drawX() {
  const h = state.history, f = state.frame;
  const pick = (k) => h.filter((p) => p[k] !== null && p[0] !== null).map((p) => [p[0], p[k]]);
  logPlot($("xt"), [
    { label: "X Model A (floppy), ground", colour: "#1f77b4", pts: pick(1) },
    { label: "X Model B (rigid), ground", colour: "#ff7f0e", pts: pick(2) },
    { label: "X as the daemons report", colour: "#757575", dash: [3, 3], pts: pick(3) },
  ], { xlabel: "t since the view started, s", ylabel: "X, m²", vline: f.last_switch ? f.last_switch.t : null, vlineLabel: f.last_switch ? `switch → ${f.last_switch.model}` : null });
}

function drawSF(f) {
  const est = (e) => (e && e.bins ? e.bins.map((b) => [b.r, b.s]) : []);
  const series = [
    { label: "S_F floppy", colour: "#1f77b4", dots: true, pts: est(f.sf.floppy) },
    { label: "S_F rigid (the probe)", colour: "#ff7f0e", dots: true, pts: est(f.sf.rigid) },
  ];
  const r = f.sf.rigid;
  if (r && r.bins && r.bins.length > 1 && r.prefactor) {
    const rs = r.bins.map((b) => b.r), c = r.bins.reduce((a, b) => a + Math.log(b.s) - (2 / 3) * Math.log(b.r), 0) / r.bins.length;
    series.push({ label: "∝ r^(2/3)", colour: "#2e7d32", dash: [4, 3], pts: rs.map((x) => [x, Math.exp(c) * Math.pow(x, 2 / 3)]) });
  }
  logPlot($("sf"), series, { xlabel: "pair distance r, m (log)", ylabel: "S_F, m² s⁻⁴", logx: true });
  const t = (e, n) => (e && e.slope !== null && e.slope !== undefined) ? `${n}: slope ${e.slope.toFixed(2)} over ${e.samples} samples` : `${n}: –`;
  $("sf-text").textContent = `${t(f.sf.rigid, "rigid")}; ${t(f.sf.floppy, "floppy")} (paper, Model B at the optimal |h_X|: 2/3)`;
}

function drawTable(f) {
  const rows = f.slots.map((s) => `<tr class="${s.stale ? "stale" : ""}"><td>${s.slot}</td><td>${s.sysid}</td><td>${s.phase || "–"}${s.holding ? "*" : ""}</td><td>${fmt(s.force_abs)}</td><td>${fmt(s.chi)}</td><td>${s.age_s === null ? "–" : s.age_s.toFixed(2)}</td></tr>`);
  document.querySelector("#drones tbody").innerHTML = rows.join("");
}

function draw() {
  const f = state.frame; if (!f) return;
  header(f); drawSwarm(f); drawX(); drawSF(f); drawTable(f);
}

for (const b of document.querySelectorAll("#controls button")) {
  b.addEventListener("click", async () => {
    const cmd = b.dataset.cmd;
    $("cmd-result").textContent = `sending ${cmd}…`;
    try {
      const r = await fetch("/api/command", { method: "POST", headers: { "content-type": "application/json", "x-stencil-token": token }, body: JSON.stringify({ command: cmd }) });
      const j = await r.json().catch(() => null);
      $("cmd-result").textContent = j ? `${cmd}: ${j.ok ? "confirmed by every drone" : "NOT confirmed by every drone"}` : `${cmd}: HTTP ${r.status}`;
      document.body.dataset.lastCommand = `${cmd}:${j && j.ok}`;
    } catch (e) { $("cmd-result").textContent = `${cmd}: ${e}`; }
  });
}
$("colour-by").addEventListener("change", draw);
connect();
