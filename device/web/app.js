// The rig's phone page: live status over server-sent events (polling if they are unavailable), one start/stop
// button that needs the pairing token, and a top view of the growing map drawn from decimated cells.
"use strict";

const $ = (id) => document.getElementById(id);
const TOKEN_KEY = "hisc-pairing-token";
const view = { status: null, cells: new Map(), cellM: 0.25, trajectory: [], scan: [], pose: null, mapVersion: 0,
               lastUpdate: 0, pending: false };

function fmtBytes(n) {
  if (n == null || n < 0) return "–";
  const u = ["B", "kB", "MB", "GB", "TB"]; let i = 0;
  while (n >= 1000 && i < u.length - 1) { n /= 1000; i++; }
  return `${n.toFixed(n < 10 && i ? 1 : 0)} ${u[i]}`;
}
function fmtDuration(s) {
  if (s == null || !isFinite(s) || s < 0) return "–";
  s = Math.floor(s);
  const h = Math.floor(s / 3600), m = Math.floor((s % 3600) / 60), r = s % 60;
  return (h ? `${h}:${String(m).padStart(2, "0")}` : `${m}`) + `:${String(r).padStart(2, "0")}`;
}
function fmtRemaining(s) {
  if (s == null || !isFinite(s) || s < 0) return "–";
  const h = Math.floor(s / 3600), m = Math.floor((s % 3600) / 60);
  return h ? `${h} h ${String(m).padStart(2, "0")} min` : `${m} min`;
}
function text(el, value) { if (el.textContent !== value) el.textContent = value; }

function syncTable(status) {
  const seen = {};
  for (const e of status.sync_events || []) {
    const kind = (e.kind === 1 || e.kind === "end") ? "end" : "start";
    (seen[e.stream] = seen[e.stream] || {})[kind] = e;
  }
  const performers = (status.streams || []).filter((s) => s.name.startsWith("mocap/") && s.name !== "mocap/other");
  const rows = ["lidar", ...performers.map((s) => s.name.slice(6))];
  const cell = (e) => e ? `<td class="seen">seen ✓</td>` : `<td class="unseen">–</td>`;
  return rows.map((r) => `<tr><td>${r === "lidar" ? "LiDAR" : r}</td>${cell((seen[r] || {}).start)}${cell((seen[r] || {}).end)}</tr>`).join("");
}

function streamTable(status) {
  // The catch-all for unknown avatars only matters once something arrives on it.
  return (status.streams || []).filter((s) => s.name !== "mocap/other" || s.count > 0).map((s) => {
    const name = s.name.replace("ouster_", "Ouster ").replace("mocap/", "suit: ");
    const cls = s.alive ? "alive" : "dead";
    return `<tr><td class="${cls}">${s.alive ? "●" : "✕"} ${name}</td><td class="num">${(s.rate_hz || 0).toFixed(0)}/s</td>` +
           `<td class="num">${s.gaps || 0}</td><td class="num">${s.drops || 0}</td></tr>`;
  }).join("");
}

function odometryText(o) {
  if (o == null) return "not running";
  if (typeof o === "string") return o;
  const parts = [o.state || "?"];
  if (o.processing_ms != null) parts.push(`${Number(o.processing_ms).toFixed(0)} ms/scan`);
  if (o.skipped_scans) parts.push(`${o.skipped_scans} skipped`);
  return parts.join(", ");
}

function showStatus(status) {
  view.status = status; view.lastUpdate = Date.now();
  const state = $("state"), toggle = $("toggle");
  text(state, status.recording ? "● RECORDING" : "READY");
  state.className = "state " + (status.recording ? "recording" : "idle");
  text($("elapsed"), status.recording ? fmtDuration(status.elapsed_s) : "--:--");
  if (!view.pending) {
    toggle.disabled = false;
    text(toggle, status.recording ? "STOP" : "START");
    toggle.classList.toggle("stop", !!status.recording);
  }
  text($("free"), fmtBytes(status.free_bytes));
  text($("remaining"), fmtRemaining(status.remaining_s));
  text($("logsize"), fmtBytes(status.log_bytes));
  text($("session"), status.session ? `session ${status.session}` : (status.stop_reason ? `stopped: ${status.stop_reason}` : ""));
  const streams = streamTable(status); if ($("stream-rows").innerHTML !== streams) $("stream-rows").innerHTML = streams;
  const sync = syncTable(status); if ($("sync-rows").innerHTML !== sync) $("sync-rows").innerHTML = sync;
  text($("odom"), odometryText(status.odometry));
  if (status.message && !view.pending) text($("notice"), status.message);
}

function applyMap(m) {
  if (!m) return;
  if (m.reset || (m.version != null && m.version < view.mapVersion)) { view.cells.clear(); view.trajectory = []; }
  view.cellM = m.cell_m || view.cellM;
  const c = m.cells || [];
  for (let i = 0; i + 1 < c.length; i += 2) view.cells.set(`${c[i]},${c[i + 1]}`, [c[i], c[i + 1]]);
  if (m.trajectory) view.trajectory = m.trajectory_append ? view.trajectory.concat(m.trajectory) : m.trajectory;
  if (m.scan) view.scan = m.scan;
  if (m.pose) view.pose = m.pose;
  if (m.version != null) view.mapVersion = m.version;
  drawMap();
}

function drawMap() {
  const canvas = $("map"), ctx = canvas.getContext("2d");
  const size = Math.round(canvas.clientWidth * (window.devicePixelRatio || 1)) || 600;
  if (canvas.width !== size) { canvas.width = size; canvas.height = size; }
  ctx.fillStyle = "#000"; ctx.fillRect(0, 0, size, size);
  const xs = [], ys = [];
  for (const [ix, iy] of view.cells.values()) { xs.push(ix * view.cellM); ys.push(iy * view.cellM); }
  for (let i = 0; i + 1 < view.trajectory.length; i += 2) { xs.push(view.trajectory[i]); ys.push(view.trajectory[i + 1]); }
  if (!xs.length) { text($("map-info"), "(waiting for odometry)"); return; }
  const minX = Math.min(...xs), maxX = Math.max(...xs), minY = Math.min(...ys), maxY = Math.max(...ys);
  const span = Math.max(maxX - minX, maxY - minY, 10) * 1.1, cx = (minX + maxX) / 2, cy = (minY + maxY) / 2;
  const k = size / span, px = (x) => (x - cx) * k + size / 2, py = (y) => size / 2 - (y - cy) * k;
  const cell = Math.max(1, view.cellM * k);
  ctx.fillStyle = "#9aa7b4";
  for (const [ix, iy] of view.cells.values()) ctx.fillRect(px(ix * view.cellM), py(iy * view.cellM), cell, cell);
  ctx.fillStyle = "#00e5ff";
  for (let i = 0; i + 1 < view.scan.length; i += 2) ctx.fillRect(px(view.scan[i]) - 1, py(view.scan[i + 1]) - 1, 2, 2);
  ctx.strokeStyle = "#ffd400"; ctx.lineWidth = Math.max(2, size / 200); ctx.beginPath();
  for (let i = 0; i + 1 < view.trajectory.length; i += 2) {
    const f = i ? ctx.lineTo.bind(ctx) : ctx.moveTo.bind(ctx); f(px(view.trajectory[i]), py(view.trajectory[i + 1]));
  }
  ctx.stroke();
  if (view.pose) {
    const [x, y, yaw] = view.pose, r = Math.max(8, size / 40);
    ctx.fillStyle = "#ff4d4d"; ctx.beginPath();
    ctx.moveTo(px(x) + r * Math.cos(yaw), py(y) - r * Math.sin(yaw));
    ctx.lineTo(px(x) + r * Math.cos(yaw + 2.5), py(y) - r * Math.sin(yaw + 2.5));
    ctx.lineTo(px(x) + r * Math.cos(yaw - 2.5), py(y) - r * Math.sin(yaw - 2.5));
    ctx.fill();
  }
  text($("map-info"), `${(span / 1.1).toFixed(0)} m across`);
}

async function toggleRecording() {
  const status = view.status; if (!status) return;
  const action = status.recording ? "stop" : "start";
  const token = localStorage.getItem(TOKEN_KEY) || "";
  view.pending = true; $("toggle").disabled = true; text($("notice"), action === "start" ? "starting…" : "stopping…");
  try {
    const res = await fetch(`api/${action}`, { method: "POST", headers: { "X-Hisc-Token": token } });
    const body = await res.json().catch(() => ({}));
    if (res.ok) { text($("notice"), ""); showStatus(body.recording != null ? body : status); }
    else text($("notice"), res.status === 403 ? `refused: ${body.error || "pairing token needed"}` : `failed: ${body.error || res.status}`);
  } catch (e) {
    text($("notice"), `no answer from the rig: ${e.message}`);
  } finally {
    view.pending = false; if (view.status) showStatus(view.status);
  }
}

function showTokenState() {
  text($("token-state"), localStorage.getItem(TOKEN_KEY) ? "token saved: this phone can start and stop" : "read-only until a token is saved");
}

function offline() {
  if (Date.now() - view.lastUpdate > 2000) {
    const s = $("state"); text(s, "NO CONNECTION"); s.className = "state offline"; $("toggle").disabled = true;
  }
}

function poll() {
  const tick = async () => {
    try { showStatus(await (await fetch("api/status", { cache: "no-store" })).json()); } catch (e) { offline(); }
  };
  const mapTick = async () => {
    try { const r = await fetch(`api/map?since=${view.mapVersion}`, { cache: "no-store" }); if (r.ok) applyMap(await r.json()); } catch (e) { /* map is optional */ }
  };
  setInterval(tick, 200); setInterval(mapTick, 1000); tick(); mapTick();
}

function connect() {
  if (!window.EventSource) return poll();
  const source = new EventSource("api/events");
  let gotAny = false;
  source.addEventListener("status", (e) => { gotAny = true; showStatus(JSON.parse(e.data)); });
  source.addEventListener("map", (e) => { gotAny = true; applyMap(JSON.parse(e.data)); });
  source.onerror = () => { if (!gotAny) { source.close(); poll(); } else offline(); };
}

$("toggle").addEventListener("click", toggleRecording);
$("token-form").addEventListener("submit", (e) => {
  e.preventDefault();
  const value = $("token").value.trim();
  if (value) localStorage.setItem(TOKEN_KEY, value); else localStorage.removeItem(TOKEN_KEY);
  $("token").value = ""; showTokenState();
});
window.addEventListener("resize", drawMap);
setInterval(offline, 1000);
showTokenState();
connect();
