// plumetrack dashboard: draws what the websocket sends (see plumetrack_ros/dashboard.py).
"use strict";

const ACTIONS = {0: "none", 1: "up", 2: "hard left", 3: "left", 4: "right", 5: "hard right", 6: "down", 255: "continuous (PID)"};
const LEVELS = {0: "ok", 1: "warn", 2: "error", 3: "stale"};
const PLOT_WINDOW_S = 60;
// No state message for this long: the dashboard itself is gone, so everything is stale.
const LINK_STALE_S = 2.0;

const $ = (id) => document.getElementById(id);
const fmt = (v, d = 1, unit = "") => (v === null || v === undefined || Number.isNaN(v)) ? "—" : `${Number(v).toFixed(d)}${unit}`;

// The URL's ?token= (the page also has it as a cookie); kept before the address bar drops it.
const QUERY = location.search;
let ws = null, nextId = 1, lastStateAt = 0, state = null;
let samples = [], trajectory = [], plumeMap = null;

function connect() {
  const url = `ws://${location.host}/ws${QUERY}`;
  ws = new WebSocket(url);
  ws.binaryType = "arraybuffer";
  ws.onopen = () => setConn("live", "ok");
  ws.onclose = () => { setConn("disconnected: retrying", "bad"); setTimeout(connect, 1000); };
  ws.onmessage = (ev) => {
    if (typeof ev.data !== "string") { drawFrame(ev.data); return; }
    const m = JSON.parse(ev.data);
    if (m.op === "history") { samples = m.samples; trajectory = m.trajectory; }
    else if (m.op === "state") onState(m);
    else if (m.op === "reply") logReply(m);
    else if (m.op === "plume_map") onPlumeMap(m);
  };
}

function setConn(text, cls) { const c = $("conn"); c.textContent = text; c.className = `badge ${cls}`; }

function send(cmd) {
  if (!ws || ws.readyState !== WebSocket.OPEN) { logReply({ok: false, name: cmd.name, message: "not connected"}); return; }
  ws.send(JSON.stringify({op: "command", id: nextId++, ...cmd}));
}

// The simulator's plume map: one pixel per cell, orange as dense as the smoke (100 = the
// observer's threshold), transparent where clear; drawn under the trajectory.
function onPlumeMap(m) {
  const cells = Uint8Array.from(atob(m.data), (c) => c.charCodeAt(0));
  const off = new OffscreenCanvas(m.width, m.height), octx = off.getContext("2d");
  const img = octx.createImageData(m.width, m.height);
  for (let i = 0; i < cells.length; i++) {
    const v = cells[i] - 1;
    img.data[4 * i] = 234; img.data[4 * i + 1] = 88; img.data[4 * i + 2] = 12;
    img.data[4 * i + 3] = v <= 0 ? 0 : Math.round(40 + 180 * v / 100);
  }
  octx.putImageData(img, 0, 0);
  plumeMap = {...m, image: off, at: performance.now()};
}

function logReply(m) {
  const li = document.createElement("li");
  li.className = m.ok ? "ok" : "bad";
  li.textContent = `${new Date().toLocaleTimeString()} ${m.name}${m.service ? " (" + m.service + ")" : ""}: ${m.ok ? "ok" : "refused"}${m.message ? " — " + m.message : ""}`;
  $("replies").prepend(li);
}

function onState(m) {
  state = m;
  lastStateAt = performance.now();
  if (m.sample) { samples.push(m.sample); if (samples.length > 600) samples.shift(); }
  if (m.point) { trajectory.push(m.point); if (trajectory.length > 3000) trajectory.shift(); }
  const s = m.summary;
  $("ns").textContent = `namespace ${m.ns}`;
  $("clock").textContent = new Date(m.t * 1000).toLocaleTimeString();
  $("scenario").textContent = m.truth ? `simulation, scenario ${m.truth.scenario}` : "";
  // mission
  const mi = s.mission;
  $("phase").textContent = mi ? mi.phase : `no ${m.topics.SUPERVISOR_STATE ? m.topics.SUPERVISOR_STATE.name : "supervisor/state"}`;
  $("reason").textContent = mi ? mi.reason : "";
  $("time-in-phase").textContent = mi ? fmt(mi.time_in_phase_s, 1, " s") : "—";
  $("mission-controller").textContent = mi && mi.controller ? mi.controller : "—";
  $("smoke").textContent = mi ? (mi.smoke_visible ? "visible" : "not visible") : "—";
  const tr = $("transitions");
  tr.replaceChildren(...s.transitions.slice().reverse().map((t) => li(`${new Date(t.t * 1000).toLocaleTimeString()} ${t.phase} — ${t.reason}`)));
  // vehicle
  const l = s.link;
  $("link").innerHTML = l ? (l.connected ? '<span class="ok">connected</span>' : '<span class="bad">DISCONNECTED</span>') : "—";
  $("mode").textContent = l ? l.mode : "—";
  $("armed").textContent = l ? (l.armed ? "armed" : "disarmed") : "—";
  const b = s.battery;
  $("battery").textContent = b ? `${fmt(b.percentage, 0, " %")}, ${fmt(b.voltage_v, 1, " V")}` : "—";
  $("altitude").textContent = fmt(m.altitude_m, 1, " m above home");
  $("position").textContent = s.position_m ? s.position_m.map((v) => fmt(v, 1)).join(", ") + " m (ENU)" : "—";
  $("velocity").textContent = s.velocity_mps ? s.velocity_mps.map((v) => fmt(v, 2)).join(", ") + " m/s (ENU)" : "—";
  // controller
  const c = s.controller, a = m.action;
  $("ctl-name").textContent = c ? c.name : "—";
  $("ctl-action").textContent = a ? (ACTIONS[a.action] || a.action) : "—";
  $("ctl-command").textContent = c ? `fwd ${fmt(c.command_mps[0], 2)}, left ${fmt(c.command_mps[1], 2)}, up ${fmt(c.command_mps[2], 2)} m/s` : "—";
  $("ctl-errors").textContent = a ? `eh ${fmt(a.eh, 3)}, ev ${fmt(a.ev, 3)}` : "—";
  $("ctl-inference").textContent = a ? fmt(a.inference_ms, 1, " ms") : "—";
  $("ctl-reason").textContent = a && a.switch_reason ? a.switch_reason : "—";
  const probs = $("ctl-probs");
  probs.replaceChildren(...(a && a.probabilities && a.probabilities.length ? a.probabilities : []).map((p, i) => {
    const tr = document.createElement("tr"), th = document.createElement("th"), td = document.createElement("td");
    const bar = document.createElement("span");
    th.textContent = ACTIONS[i];
    bar.className = "bar" + (i === a.action ? " chosen" : "");
    bar.style.width = `${Math.round(100 * Math.max(0, Math.min(1, p || 0)))}%`;
    td.append(bar, ` ${fmt(p, 2)}`);
    tr.append(th, td);
    return tr;
  }));
  document.querySelectorAll("button.select").forEach((btn) => {
    btn.classList.toggle("active", !!(mi && mi.controller && mi.controller.startsWith(btn.dataset.controller)));
  });
  $("btn-hold").title = `switch the autopilot to ${m.hold_mode}`;
  $("btn-hold").textContent = `Hold (${m.hold_mode})`;
  $("frame-error").textContent = m.frame_error || "";
  $("map-error").textContent = m.map_error || "";
  const mt = m.metrics;
  $("metrics").textContent = mt ? `t_R ${fmt(mt.t_r_pct, 1, " %")}, mean d_m ${fmt(mt.mean_dm_pct, 1, " %")}, max d_m ${fmt(mt.max_dm_pct, 1, " %")} of L_ref ${fmt(mt.l_ref_m, 1, " m")}` : "—";
  // tables
  $("topics").tBodies[0].replaceChildren(...Object.entries(m.topics).map(([id, t]) => {
    const row = tr_(t.name, t.rate_hz === null ? "—" : `${t.rate_hz.toFixed(1)} Hz`, t.age_s === null ? "never" : `${t.age_s.toFixed(1)} s`,
                    t.age_s === null ? "no data" : (t.stale ? "stale" : ""));
    row.classList.toggle("stale", t.stale);
    row.dataset.topicId = id;
    return row;
  }));
  $("diagnostics").tBodies[0].replaceChildren(...m.diagnostics.map((d) => {
    const row = tr_(d.name, LEVELS[d.level] || d.level, d.message, `${d.age_s.toFixed(1)} s`);
    row.cells[1].className = `lvl-${d.level}`;
    row.classList.toggle("stale", d.stale);
    return row;
  }));
  $("alarms").replaceChildren(...s.alarms.slice().reverse().map((x) => {
    const e = li(`${new Date(x.t * 1000).toLocaleTimeString()} ${x.level}: ${x.text}`);
    e.className = x.level === "ok" ? "ok" : "bad";
    return e;
  }));
  markStale();
  drawPlots();
  drawMap();
}

function li(text) { const e = document.createElement("li"); e.textContent = text; return e; }
function tr_(...cells) {
  const row = document.createElement("tr");
  for (const c of cells) { const td = document.createElement("td"); td.textContent = c; row.appendChild(td); }
  return row;
}

// Greys out what has gone quiet, with a badge saying since when.
function markStale() {
  const gone = performance.now() - lastStateAt > LINK_STALE_S * 1000;
  document.querySelectorAll("[data-topic]").forEach((el) => {
    const t = state && state.topics[el.dataset.topic];
    el.classList.toggle("stale", gone || !t || t.stale);
  });
  document.querySelectorAll("[data-badge-for]").forEach((el) => {
    const t = state && state.topics[el.dataset.badgeFor];
    el.className = "badge stale-badge";
    el.textContent = gone ? "dashboard offline" : !t || t.age_s === null ? "no data" : t.stale ? `stale ${t.age_s.toFixed(1)} s` : "";
  });
}
setInterval(() => { if (performance.now() - lastStateAt > LINK_STALE_S * 1000) { setConn("no data from the dashboard", "bad"); markStale(); } }, 500);

// Frame: header (see View.frame in dashboard.py), RGB rows, then the mask.
function drawFrame(buf) {
  const dv = new DataView(buf);
  const magic = String.fromCharCode(...new Uint8Array(buf, 0, 4));
  if (magic !== "PTF1") return;
  const w = dv.getUint16(4, true), h = dv.getUint16(6, true), srcW = dv.getUint16(8, true), srcH = dv.getUint16(10, true);
  const hasMask = dv.getUint8(12) & 1;
  const rgb = new Uint8Array(buf, 24, w * h * 3);
  const mask = hasMask ? new Uint8Array(buf, 24 + w * h * 3, w * h) : null;
  const off = new OffscreenCanvas(w, h), octx = off.getContext("2d");
  const img = octx.createImageData(w, h);
  for (let i = 0, j = 0; i < w * h; i++, j += 3) {
    let r = rgb[j], g = rgb[j + 1], b = rgb[j + 2];
    if (mask && mask[i]) { r = (r + 255) >> 1; g = (g + 40) >> 1; b = (b + 40) >> 1; }
    img.data[4 * i] = r; img.data[4 * i + 1] = g; img.data[4 * i + 2] = b; img.data[4 * i + 3] = 255;
  }
  octx.putImageData(img, 0, 0);
  const cv = $("camera"), ctx = cv.getContext("2d");
  ctx.imageSmoothingEnabled = false;
  ctx.drawImage(off, 0, 0, cv.width, cv.height);
  const sx = cv.width / srcW, sy = cv.height / srcH;
  if (state) {
    ctx.lineWidth = 2; ctx.strokeStyle = "#facc15"; ctx.fillStyle = "#facc15"; ctx.font = "13px sans-serif";
    for (const d of state.detections) {
      if (d.cx === null) continue;
      ctx.strokeRect((d.cx - d.w / 2) * sx, (d.cy - d.h / 2) * sy, d.w * sx, d.h * sy);
      if (d.score !== null) ctx.fillText(`smoke ${d.score.toFixed(2)}`, (d.cx - d.w / 2) * sx + 2, (d.cy - d.h / 2) * sy - 4);
    }
    const sg = state.segment;
    if (sg && sg.valid && sg.centroid_x !== null) {
      const x = sg.centroid_x * cv.width, y = sg.centroid_y * cv.height;
      ctx.fillStyle = "#22d3ee"; ctx.beginPath(); ctx.arc(x, y, 6, 0, 2 * Math.PI); ctx.fill();
      ctx.strokeStyle = "#22d3ee"; ctx.beginPath(); ctx.moveTo(cv.width / 2, cv.height / 2); ctx.lineTo(x, y); ctx.stroke();
    }
    ctx.strokeStyle = "#ffffff88"; ctx.lineWidth = 1; ctx.beginPath();
    ctx.moveTo(cv.width / 2 - 10, cv.height / 2); ctx.lineTo(cv.width / 2 + 10, cv.height / 2);
    ctx.moveTo(cv.width / 2, cv.height / 2 - 10); ctx.lineTo(cv.width / 2, cv.height / 2 + 10); ctx.stroke();
  }
  cv.dataset.frames = String(Number(cv.dataset.frames) + 1);
  $("frame-info").textContent = `${srcW}x${srcH}, shown ${w}x${h}${hasMask ? ", with mask" : ""}`;
}

// A time plot: the last PLOT_WINDOW_S seconds, axes in seconds and the series' unit, a legend.
function plot(canvas, title, unit, series, opts = {}) {
  const ctx = canvas.getContext("2d"), W = canvas.width, H = canvas.height;
  const L = 48, R = 8, T = 36, B = 26;
  ctx.clearRect(0, 0, W, H);
  const now = samples.length ? samples[samples.length - 1].t : Date.now() / 1000;
  const inWin = samples.filter((s) => s.t >= now - PLOT_WINDOW_S);
  let lo = opts.min, hi = opts.max;
  if (lo === undefined || hi === undefined) {
    const vals = [];
    for (const s of inWin) for (const se of series) { const v = se.get(s); if (v !== null && v !== undefined) vals.push(v); }
    lo = vals.length ? Math.min(...vals) : -1; hi = vals.length ? Math.max(...vals) : 1;
    if (hi - lo < 1e-6) { lo -= 0.5; hi += 0.5; }
    const pad = (hi - lo) * 0.1; lo -= pad; hi += pad;
  }
  const X = (t) => L + (W - L - R) * (1 - (now - t) / PLOT_WINDOW_S);
  const Y = (v) => T + (H - T - B) * (1 - (v - lo) / (hi - lo));
  if (opts.bands) {
    ctx.fillStyle = "#bbf7d088";
    for (let i = 0; i + 1 < inWin.length; i++) if (opts.bands(inWin[i])) ctx.fillRect(X(inWin[i].t), T, X(inWin[i + 1].t) - X(inWin[i].t) + 0.5, H - T - B);
  }
  ctx.strokeStyle = "#9ca3af"; ctx.fillStyle = "#374151"; ctx.lineWidth = 1; ctx.font = "11px sans-serif";
  ctx.strokeRect(L, T, W - L - R, H - T - B);
  for (let k = 0; k <= 4; k++) {
    const v = lo + (hi - lo) * k / 4, y = Y(v);
    ctx.fillText(v.toFixed(Math.abs(hi - lo) < 2 ? 2 : 1), 4, y + 4);
    ctx.beginPath(); ctx.moveTo(L, y); ctx.lineTo(L + 4, y); ctx.stroke();
  }
  for (let s = 0; s <= PLOT_WINDOW_S; s += 10) {
    const x = X(now - PLOT_WINDOW_S + s);
    ctx.fillText(`${s - PLOT_WINDOW_S}`, x - 8, H - B + 13);
  }
  ctx.fillText("time, s", W - R - 40, H - 2);
  ctx.font = "bold 12px sans-serif"; ctx.fillText(`${title} (${unit})`, L, 13);
  ctx.font = "11px sans-serif";
  let lx = L;
  for (const se of series) {
    ctx.strokeStyle = se.color; ctx.setLineDash(se.dash || []); ctx.lineWidth = 2;
    ctx.beginPath(); ctx.moveTo(lx, 24); ctx.lineTo(lx + 18, 24); ctx.stroke(); ctx.setLineDash([]);
    ctx.fillStyle = "#374151"; ctx.fillText(se.label, lx + 21, 28);
    lx += ctx.measureText(se.label).width + 32;
  }
  if (opts.bandLabel) { ctx.fillStyle = "#bbf7d0"; ctx.fillRect(lx, 19, 18, 10); ctx.fillStyle = "#374151"; ctx.fillText(opts.bandLabel, lx + 21, 28); }
  for (const se of series) {
    ctx.strokeStyle = se.color; ctx.setLineDash(se.dash || []); ctx.lineWidth = 1.5; ctx.beginPath();
    let pen = false;
    for (const s of inWin) {
      const v = se.get(s);
      if (v === null || v === undefined) { pen = false; continue; }
      const y = Math.max(T, Math.min(H - B, Y(v)));
      if (pen) ctx.lineTo(X(s.t), y); else ctx.moveTo(X(s.t), y);
      pen = true;
    }
    ctx.stroke(); ctx.setLineDash([]);
  }
  if (!inWin.some((s) => series.some((se) => se.get(s) !== null && se.get(s) !== undefined))) {
    ctx.fillStyle = "#9ca3af"; ctx.fillText("no data in the last minute", L + 10, T + 20);
  }
}

function drawPlots() {
  plot($("plot-error"), "Image error of the smoke centroid", "fraction of the frame", [
    {label: "eh (right +)", color: "#2563eb", get: (s) => s.eh},
    {label: "ev (up +)", color: "#db2777", get: (s) => s.ev},
  ], {min: -0.5, max: 0.5});
  plot($("plot-track"), "Cross-track error: distance to the plume mean line", "m", [
    {label: "d_m", color: "#7c3aed", get: (s) => s.dm},
  ], {bands: (s) => s.inside === 1, bandLabel: "inside plume"});
  const c = ["#dc2626", "#16a34a", "#2563eb"], axes = ["east", "north", "up"];
  const series = [];
  for (let k = 0; k < 3; k++) {
    series.push({label: `${axes[k]}`, color: c[k], get: (s) => s.meas ? s.meas[k] : null});
    series.push({label: `${axes[k]} cmd`, color: c[k], dash: [4, 3], get: (s) => s.cmd ? s.cmd[k] : null});
  }
  plot($("plot-vel"), "Velocity: measured (solid) vs commanded (dashed)", "m/s, ENU", series);
}

// Top-down map: trajectory in the map frame (ENU, m), green inside the plume, red outside (as the
// simulator's observer sees it), grey where nobody knows; the source and the wind where known.
function drawMap() {
  const cv = $("map"), ctx = cv.getContext("2d"), W = cv.width, H = cv.height, M = 44;
  ctx.clearRect(0, 0, W, H);
  const pts = trajectory.slice();
  const tr = state && state.truth;
  const xs = pts.map((p) => p.x), ys = pts.map((p) => p.y);
  if (tr) { xs.push(tr.source[0], tr.position[0]); ys.push(tr.source[1], tr.position[1]); }
  if (state && state.summary.position_m) { xs.push(state.summary.position_m[0]); ys.push(state.summary.position_m[1]); }
  ctx.font = "bold 12px sans-serif"; ctx.fillStyle = "#374151";
  ctx.fillText("Top-down map (map frame, ENU)", M, 14);
  if (!xs.length) { ctx.font = "11px sans-serif"; ctx.fillText("no position yet", M, 40); return; }
  let x0 = Math.min(...xs), x1 = Math.max(...xs), y0 = Math.min(...ys), y1 = Math.max(...ys);
  const span = Math.max(x1 - x0, y1 - y0, 10) * 1.15, cx = (x0 + x1) / 2, cy = (y0 + y1) / 2;
  const sc = Math.min(W - 2 * M, H - 2 * M) / span;
  const X = (x) => W / 2 + (x - cx) * sc, Y = (y) => H / 2 + 8 - (y - cy) * sc;
  // grid with metre ticks
  const step = [1, 2, 5, 10, 20, 50, 100, 200].find((s) => span / s <= 8) || 500;
  ctx.font = "11px sans-serif"; ctx.lineWidth = 1;
  for (let g = Math.ceil((cx - span / 2) / step) * step; g <= cx + span / 2; g += step) {
    ctx.strokeStyle = "#e5e7eb"; ctx.beginPath(); ctx.moveTo(X(g), M); ctx.lineTo(X(g), H - M + 8); ctx.stroke();
    ctx.fillStyle = "#6b7280"; ctx.fillText(`${g}`, X(g) - 8, H - M + 20);
  }
  for (let g = Math.ceil((cy - span / 2) / step) * step; g <= cy + span / 2; g += step) {
    ctx.strokeStyle = "#e5e7eb"; ctx.beginPath(); ctx.moveTo(M - 6, Y(g)); ctx.lineTo(W - M, Y(g)); ctx.stroke();
    ctx.fillStyle = "#6b7280"; ctx.fillText(`${g}`, 14, Y(g) + 4);
  }
  ctx.fillText("east, m", W - M - 30, H - 4);
  ctx.save(); ctx.translate(12, H / 2 + 20); ctx.rotate(-Math.PI / 2); ctx.fillText("north, m", 0, 0); ctx.restore();
  // the plume (simulation)
  if (plumeMap) {
    ctx.save();
    ctx.beginPath(); ctx.rect(M - 6, M, W - 2 * M + 6, H - 2 * M + 8); ctx.clip();
    ctx.translate(X(plumeMap.origin[0]), Y(plumeMap.origin[1]));
    ctx.scale(sc, -sc); ctx.rotate(plumeMap.yaw); ctx.scale(plumeMap.resolution, plumeMap.resolution);
    ctx.imageSmoothingEnabled = false;
    ctx.drawImage(plumeMap.image, 0, 0);
    ctx.restore();
  }
  // trajectory
  ctx.lineWidth = 2;
  for (let i = 1; i < pts.length; i++) {
    const p = pts[i];
    ctx.strokeStyle = p.inside === true ? "#16a34a" : p.inside === false ? "#dc2626" : "#6b7280";
    ctx.beginPath(); ctx.moveTo(X(pts[i - 1].x), Y(pts[i - 1].y)); ctx.lineTo(X(p.x), Y(p.y)); ctx.stroke();
  }
  if (tr) {
    ctx.fillStyle = "#f97316"; ctx.beginPath(); ctx.arc(X(tr.source[0]), Y(tr.source[1]), 7, 0, 2 * Math.PI); ctx.fill();
    ctx.fillStyle = "#374151"; ctx.fillText("source", X(tr.source[0]) + 9, Y(tr.source[1]) + 4);
    const wl = Math.hypot(tr.wind[0], tr.wind[1]);
    if (wl > 0.05) {
      const ax = X(tr.source[0]), ay = Y(tr.source[1]), L = 40;
      const ex = ax + L * tr.wind[0] / wl, ey = ay - L * tr.wind[1] / wl;
      ctx.strokeStyle = "#0ea5e9"; ctx.beginPath(); ctx.moveTo(ax, ay); ctx.lineTo(ex, ey); ctx.stroke();
      ctx.fillStyle = "#0ea5e9"; ctx.fillText(`wind ${wl.toFixed(1)} m/s`, ex + 4, ey);
    }
  }
  const pos = state && state.summary.position_m;
  if (pos) {
    ctx.fillStyle = "#1d4ed8"; ctx.beginPath(); ctx.arc(X(pos[0]), Y(pos[1]), 5, 0, 2 * Math.PI); ctx.fill();
  }
  // legend
  const items = [["#16a34a", "inside plume"], ["#dc2626", "outside"], ["#6b7280", "unknown"], ["#1d4ed8", "drone"]];
  if (tr) items.push(["#f97316", "source"]);
  if (plumeMap) items.push(["#ea580c88", "smoke (observer)"]);
  let lx = M;
  ctx.font = "11px sans-serif";
  for (const [col, text] of items) {
    ctx.fillStyle = col; ctx.fillRect(lx, 20, 12, 8); ctx.fillStyle = "#374151"; ctx.fillText(text, lx + 15, 28);
    lx += ctx.measureText(text).width + 30;
  }
}

function wire() {
  $("btn-start").onclick = () => send({name: "start"});
  $("btn-hold").onclick = () => send({name: "hold"});
  $("btn-abort").onclick = () => { $("confirm").hidden = false; };
  $("btn-abort-cancel").onclick = () => { $("confirm").hidden = true; };
  $("btn-abort-confirm").onclick = () => { $("confirm").hidden = true; send({name: "abort", confirm: true}); };
  document.querySelectorAll("button.select").forEach((b) => { b.onclick = () => send({name: "select", controller: b.dataset.controller}); });
  // The token came in the URL; the page's cookie now carries it: keep it out of the address bar.
  if (location.search.includes("token=")) history.replaceState(null, "", location.pathname);
}

wire();
connect();
