// The ACN live map in the browser: no library, no build. The server (acn_mw/map/server.py)
// sends a snapshot, then deltas (acn_mw/map/state.py says what they hold); this script keeps
// the model, redraws the SVG on the next animation frame after a change, and counts what it
// received and drew (window.acnMap.counters: read by the tests and benchmarks/bench_map.py).
"use strict";

const SVG = "http://www.w3.org/2000/svg";
const FLASH_MS = 1500;
const CAPTURES_SHOWN = 40;

const model = {
  config: { network: "?", track_s: 30, view_depth_m: 7.9, observation_s: 1, capture_store: false },
  cameras: new Map(), targets: new Map(), captures: [], stats: {}, now: 0, seq: 0,
};
const counters = { wsMessages: 0, wsBytes: 0, snapshots: 0, frames: 0, dataFrames: 0, renderMs: 0, wireMessages: 0,
                   connected: false,
                   rates: { wsMessages: 0, wireMessages: 0, frames: 0 } };
window.acnMap = { model, counters };

const layers = {};
for (const id of ["grid", "ranges", "wedges", "tracks", "links", "targets", "cameras", "flashes"]) {
  layers[id] = document.getElementById(id);
}
const svg = document.getElementById("map");
const drawn = { cameras: new Map(), targets: new Map() };
const flashes = [];
let dirty = true, capturesDirty = true, all = true;
let bounds = null, unit = 1;
const fresh = [];  // new track points, for the bounds: the map only grows

// --- the websocket ------------------------------------------------------------------------

function connect() {
  const scheme = location.protocol === "https:" ? "wss" : "ws";
  const ws = new WebSocket(`${scheme}://${location.host}/ws`);
  ws.onopen = () => setConnection(true);
  ws.onmessage = (event) => {
    counters.wsMessages += 1;
    counters.wsBytes += event.data.length;
    apply(JSON.parse(event.data));
  };
  ws.onclose = () => {
    setConnection(false);
    setTimeout(connect, 1000);
  };
}

function setConnection(up) {
  counters.connected = up;
  const box = document.getElementById("connection");
  box.className = up ? "up" : "down";
  document.getElementById("connection-text").textContent =
    `network ${model.config.network} · ${up ? "live" : "disconnected, retrying…"}`;
}

function apply(msg) {
  if (msg.type === "snapshot") {
    counters.snapshots += 1;
    model.config = msg.config;
    model.cameras.clear();
    model.targets.clear();
    model.captures = [];
    for (const layer of Object.values(layers)) layer.replaceChildren();
    drawn.cameras.clear();
    drawn.targets.clear();
    bounds = null;
    fresh.length = 0;
    document.getElementById("legend-depth").textContent = model.config.view_depth_m;
    document.getElementById("legend-track").textContent = model.config.track_s;
    setConnection(true);
    last.wire = msg.stats.messages;
    all = true;
  }
  model.now = msg.now;
  model.seq = msg.seq;
  for (const cam of msg.cameras) {
    model.cameras.set(cam.id, cam);
    cam.dirty = true;
  }
  for (const t of msg.targets) {
    let known = model.targets.get(t.id);
    if (!known) {
      known = { id: t.id, points: [] };
      model.targets.set(t.id, known);
    }
    known.status = t.status;
    known.camera = t.camera;
    known.speed = Math.hypot(t.vx, t.vy);
    for (const p of t.points) {
      known.points.push(p);
      fresh.push([p[1], p[2]]);
    }
    known.dirty = true;
  }
  for (const id of msg.departed || []) model.targets.delete(id);
  const horizon = model.now - model.config.track_s;
  for (const t of model.targets.values()) {
    let drop = 0;
    while (drop < t.points.length - 1 && t.points[drop][0] < horizon) drop += 1;
    if (drop) {
      t.points.splice(0, drop);
      t.dirty = true;
    }
  }
  for (const c of msg.captures) {
    const at = model.captures.findIndex((k) => k.n === c.n);
    if (at >= 0) {
      model.captures[at] = c;
    } else {
      model.captures.push(c);
      if (msg.type === "update") {
        c.fresh = true;
        flashes.push({ capture: c, start: performance.now() });
      }
    }
  }
  model.captures.sort((a, b) => a.n - b.n);
  if (model.captures.length > CAPTURES_SHOWN) model.captures.splice(0, model.captures.length - CAPTURES_SHOWN);
  if (msg.captures.length) capturesDirty = true;
  const wire = msg.stats.messages;
  counters.wireMessages = wire;
  model.stats = msg.stats;
  dirty = true;
}

// --- drawing ------------------------------------------------------------------------------

function el(name, attrs, parent) {
  const node = document.createElementNS(SVG, name);
  for (const [k, v] of Object.entries(attrs)) node.setAttribute(k, v);
  if (parent) parent.appendChild(node);
  return node;
}

// Only what changed reaches the DOM: each setAttribute costs Chromium a style invalidation.
function set(node, attrs) {
  const last = node.lastAttrs || (node.lastAttrs = {});
  for (const [k, v] of Object.entries(attrs)) {
    const text = String(v);
    if (last[k] !== text) {
      last[k] = text;
      node.setAttribute(k, text);
    }
  }
}

function setText(node, text) {
  if (node.textContent !== text) node.textContent = text;
}

const f = (v) => (Math.round(v * 100) / 100).toString();

function grow(box, x, y, pad) {
  box.x0 = Math.min(box.x0, x - pad); box.x1 = Math.max(box.x1, x + pad);
  box.y0 = Math.min(box.y0, y - pad); box.y1 = Math.max(box.y1, y + pad);
}

function updateBounds() {
  const box = bounds ? { ...bounds } : { x0: Infinity, x1: -Infinity, y0: Infinity, y1: -Infinity };
  for (const c of model.cameras.values()) {
    if (!c.pose) continue;
    grow(box, c.cx, c.cy, c.radius);
    grow(box, c.x, c.y, 1);
  }
  for (const [x, y] of fresh) grow(box, x, y, 1);  // the track points that came since the last frame
  fresh.length = 0;
  if (!Number.isFinite(box.x0)) return false;
  if (bounds && box.x0 === bounds.x0 && box.x1 === bounds.x1 && box.y0 === bounds.y0 && box.y1 === bounds.y1) {
    return false;
  }
  bounds = box;
  const w = box.x1 - box.x0, h = box.y1 - box.y0;
  const margin = 0.04 * Math.max(w, h);
  // y grows upwards on the ground plane, downwards on the screen: draw at (x, −y).
  set(svg, { viewBox: `${f(box.x0 - margin)} ${f(-box.y1 - margin)} ${f(w + 2 * margin)} ${f(h + 2 * margin)}` });
  unit = Math.max(w, h) / 100;
  drawGrid(box, margin);
  return true;
}

function niceStep(span) {
  const raw = span / 8, mag = 10 ** Math.floor(Math.log10(raw));
  for (const m of [1, 2, 5, 10]) if (m * mag >= raw) return m * mag;
  return 10 * mag;
}

function drawGrid(box, margin) {
  const g = layers.grid;
  g.replaceChildren();
  const step = niceStep(Math.max(box.x1 - box.x0, box.y1 - box.y0));
  const fs = 1.5 * unit;
  for (let x = Math.ceil(box.x0 / step) * step; x <= box.x1; x += step) {
    el("line", { x1: f(x), x2: f(x), y1: f(-box.y1 - margin), y2: f(-box.y0 + margin), class: "gridline" }, g);
    el("text", { x: f(x + 0.3 * unit), y: f(-box.y0 + margin - 0.4 * unit), "font-size": f(fs), class: "gridlabel" }, g)
      .textContent = `${x} m`;
  }
  for (let y = Math.ceil(box.y0 / step) * step; y <= box.y1; y += step) {
    el("line", { x1: f(box.x0 - margin), x2: f(box.x1 + margin), y1: f(-y), y2: f(-y), class: "gridline" }, g);
    if (y !== 0) {
      el("text", { x: f(box.x0 - margin + 0.3 * unit), y: f(-y - 0.4 * unit), "font-size": f(fs), class: "gridlabel" }, g)
        .textContent = `${y} m`;
    }
  }
}

function camState(c) {
  return c.alive ? c.state : "silent";
}

function wedgePoints(c, depth) {
  const h = (c.heading * Math.PI) / 180, half = Math.tan(((c.span / 2) * Math.PI) / 180) * depth;
  const ax = c.x + depth * Math.cos(h), ay = c.y + depth * Math.sin(h);
  const px = -Math.sin(h) * half, py = Math.cos(h) * half;
  return `${f(c.x)},${f(-c.y)} ${f(ax + px)},${f(-(ay + py))} ${f(ax - px)},${f(-(ay - py))}`;
}

function drawCamera(c) {
  let d = drawn.cameras.get(c.id);
  if (!d) {
    d = {
      range: el("circle", { class: "range" }, layers.ranges),
      com: el("path", { class: "com" }, layers.ranges),
      tether: el("line", { class: "tether" }, layers.ranges),
      wedge: el("polygon", {}, layers.wedges),
      link: el("line", { class: "link" }, layers.links),
      group: el("g", { class: "camera", "data-id": c.id }, layers.cameras),
    };
    d.body = el("circle", {}, d.group);
    d.label = el("text", { class: "camlabel" }, d.group);
    d.title = el("title", {}, d.group);
    drawn.cameras.set(c.id, d);
  }
  const state = camState(c);
  const shown = c.pose ? "visible" : "hidden";
  for (const node of [d.range, d.com, d.tether, d.wedge, d.group]) set(node, { visibility: shown });
  set(d.range, { cx: f(c.cx), cy: f(-c.cy), r: f(c.radius) });
  const s = 0.9 * unit;
  set(d.com, { d: `M${f(c.cx - s)} ${f(-c.cy)}H${f(c.cx + s)}M${f(c.cx)} ${f(-c.cy - s)}V${f(-c.cy + s)}` });
  set(d.tether, { x1: f(c.cx), y1: f(-c.cy), x2: f(c.x), y2: f(-c.y) });
  set(d.wedge, { points: wedgePoints(c, model.config.view_depth_m), class: `wedge ${state}` });
  set(d.group, { "data-state": state, "data-x": c.x, "data-y": c.y });
  set(d.body, { cx: f(c.x), cy: f(-c.y), r: f(1.25 * unit), class: `cam ${state}` });
  set(d.label, { x: f(c.x), y: f(-c.y), "font-size": f(1.35 * unit) });
  setText(d.label, String(c.id));
  setText(d.title, `camera ${c.id}: ${state}` + (c.target !== null ? ` → target ${c.target}` : "") +
    `\nat (${c.x.toFixed(1)}, ${c.y.toFixed(1)}) m, heading ${c.heading.toFixed(0)}°` +
    `\ncenter (${c.cx.toFixed(1)}, ${c.cy.toFixed(1)}) m, actuation radius ${c.radius.toFixed(1)} m`);
}

function drawLink(c) {
  const d = drawn.cameras.get(c.id);
  const t = c.state === "MOVING" && c.target !== null ? model.targets.get(c.target) : null;
  if (!t || !c.pose || !c.alive || !t.points.length) {
    set(d.link, { visibility: "hidden" });
    return;
  }
  const [, x, y] = t.points[t.points.length - 1];
  set(d.link, { visibility: "visible", x1: f(c.x), y1: f(-c.y), x2: f(x), y2: f(-y) });
}

function drawTarget(t) {
  let d = drawn.targets.get(t.id);
  if (!d) {
    d = { track: el("polyline", {}, layers.tracks), dot: el("circle", { "data-id": t.id }, layers.targets) };
    d.title = el("title", {}, d.dot);
    drawn.targets.set(t.id, d);
  }
  const [, x, y] = t.points[t.points.length - 1];
  set(d.track, { points: t.points.map(([, px, py]) => `${f(px)},${f(-py)}`).join(" "), class: `trk ${t.status}` });
  set(d.dot, { cx: f(x), cy: f(-y), r: f(0.6 * unit), class: `target tgt ${t.status}`, "data-x": x, "data-y": y,
               "data-status": t.status });
  setText(d.title, `target ${t.id}: ${t.status}` + (t.camera !== null ? ` (camera ${t.camera})` : "") +
    ` at (${x.toFixed(1)}, ${y.toFixed(1)}) m` + (t.speed ? `, ${t.speed.toFixed(1)} m/s` : ""));
}

function drawFlashes(now) {
  layers.flashes.replaceChildren();
  for (let i = flashes.length - 1; i >= 0; i -= 1) {
    const age = (now - flashes[i].start) / FLASH_MS;
    if (age >= 1) {
      flashes.splice(i, 1);
      continue;
    }
    const c = flashes[i].capture, t = model.targets.get(c.target);
    const [x, y] = t && t.points.length ? t.points[t.points.length - 1].slice(1) : [c.x, c.y];
    el("circle", { cx: f(x), cy: f(-y), r: f((1 + 3 * age) * unit), class: "flash", opacity: f(1 - age) },
       layers.flashes);
    el("line", { x1: f(c.x), y1: f(-c.y), x2: f(x), y2: f(-y), class: "flash", opacity: f(1 - age) }, layers.flashes);
  }
}

function render(now) {
  if (updateBounds()) all = true;
  for (const c of model.cameras.values()) {
    if (c.dirty || all) drawCamera(c);
    c.dirty = false;
  }
  for (const [id, d] of drawn.targets) {
    if (!model.targets.has(id)) {
      d.track.remove();
      d.dot.remove();
      drawn.targets.delete(id);
    }
  }
  for (const t of model.targets.values()) {
    if ((t.dirty || all) && t.points.length) drawTarget(t);
    t.dirty = false;
  }
  for (const c of model.cameras.values()) drawLink(c);
  drawFlashes(now);
  all = false;
  document.getElementById("banner").hidden = model.cameras.size > 0;
  drawCounts();
  if (capturesDirty) drawCaptures();
}

function drawCounts() {
  const cams = [...model.cameras.values()].filter((c) => c.pose);
  const alive = cams.filter((c) => c.alive).length, moving = cams.filter((c) => c.state === "MOVING").length;
  document.getElementById("n-cameras").textContent = cams.length;
  document.getElementById("n-cameras-detail").textContent = `${alive} alive, ${moving} moving`;
  const ts = [...model.targets.values()];
  document.getElementById("n-targets").textContent = ts.length;
  document.getElementById("n-targets-detail").textContent =
    `${ts.filter((t) => t.status === "scheduled").length} scheduled, ${ts.filter((t) => t.status === "observed").length} captured`;
  document.getElementById("n-captures").textContent = model.stats.captures ?? 0;
  document.getElementById("n-captures-detail").textContent =
    `${model.stats.confirmed ?? 0} confirmed, ${model.stats.failed ?? 0} failed`;
}

function clock(ms) {
  const s = Math.floor(ms / 1000), pad = (v) => String(v).padStart(2, "0");
  return `${pad(Math.floor(s / 3600))}:${pad(Math.floor(s / 60) % 60)}:${pad(s % 60)}`;
}

function drawCaptures() {
  capturesDirty = false;
  const list = document.getElementById("captures");
  list.replaceChildren();
  document.getElementById("no-captures").hidden = model.captures.length > 0;
  for (const c of [...model.captures].reverse()) {
    const item = document.createElement("li");
    item.className = "capture" + (c.fresh ? " fresh" : "");
    c.fresh = false;
    item.dataset.camera = c.camera;
    item.dataset.target = c.target;
    if (c.thumbnail) {
      const img = document.createElement("img");
      img.src = c.thumbnail;
      img.alt = `close-up of target ${c.target} by camera ${c.camera}`;
      item.appendChild(img);
    } else if (model.config.capture_store) {
      const none = document.createElement("div");
      none.className = "noimg";
      none.textContent = "no close-up stored";
      item.appendChild(none);
    }
    const text = document.createElement("div");
    const what = document.createElement("div");
    what.className = "what";
    what.textContent = `camera ${c.camera} → target ${c.target} `;
    const badge = document.createElement("span");
    badge.className = `badge ${c.outcome ?? ""}`;
    badge.textContent = c.outcome === "confirmed" ? "confirmed" : c.outcome === "released" ? "failed" : "…";
    what.appendChild(badge);
    const when = document.createElement("div");
    when.className = "when";
    const q = c.quality ?? c.expected_quality;
    when.textContent = `${clock(c.ms)} · Q ${q.toFixed(2)}` + (c.score !== null ? ` · score ${c.score.toFixed(2)}` : "");
    text.append(what, when);
    item.appendChild(text);
    list.appendChild(item);
  }
}

// --- the loop -----------------------------------------------------------------------------

function frame(now) {
  requestAnimationFrame(frame);
  if (!dirty && !flashes.length) return;
  if (dirty) counters.dataFrames += 1;  // the others only animate capture flashes
  dirty = false;
  const start = performance.now();
  render(now);
  counters.renderMs += performance.now() - start;
  counters.frames += 1;
}

let last = { t: performance.now(), ws: 0, wire: 0, frames: 0 };
setInterval(() => {
  const t = performance.now(), dt = (t - last.t) / 1000;
  counters.rates = {
    wsMessages: (counters.wsMessages - last.ws) / dt,
    wireMessages: (counters.wireMessages - last.wire) / dt,
    frames: (counters.frames - last.frames) / dt,
  };
  last = { t, ws: counters.wsMessages, wire: counters.wireMessages, frames: counters.frames };
  const errors = Object.values(model.stats.errors || {}).reduce((a, b) => a + b, 0);
  document.getElementById("rates").textContent =
    `${counters.rates.wsMessages.toFixed(1)} updates/s · ${counters.rates.wireMessages.toFixed(0)} wire msg/s · ` +
    `${counters.rates.frames.toFixed(1)} frames/s · ${errors} decode errors`;
}, 1000);

requestAnimationFrame(frame);
connect();
