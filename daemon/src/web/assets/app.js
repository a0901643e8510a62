// The frametree live view: reads the server's push stream (/api/events, server-sent events)
// and draws the plan view, the tree, the lookup box and the links table. Read-only: it only
// ever sends GET requests. No build step, no dependencies.
"use strict";

const $ = (id) => document.getElementById(id);
const SVG = "http://www.w3.org/2000/svg";
const TRAIL_POINTS = 800;
const COLORS = ["#1f77b4", "#ff7f0e", "#9467bd", "#8c564b", "#e377c2", "#17becf", "#bcbd22", "#2ca02c"];

const state = {
  fixed: "", target: "", source: "",   // what the page asks for ("" = the server's default)
  source_: null,                       // the EventSource
  last: null,                          // the last view received
  frames: [],                          // frame names in the select boxes
  trails: new Map(),                   // frame -> [[x, y], ...] in the fixed frame
  trailFixed: null,
  cam: null,                           // {cx, cy, scale}: world centre and pixels per metre
  follow: true,                        // keep every frame in view, until the user pans or zooms
  received: [],                        // arrival times, for the rate shown
};

// ---- the stream --------------------------------------------------------------------------

function readHash() {
  const h = new URLSearchParams(location.hash.slice(1));
  state.fixed = h.get("fixed") || "";
  state.target = h.get("target") || "";
  state.source = h.get("source") || "";
}

function writeHash() {
  const h = new URLSearchParams();
  for (const k of ["fixed", "target", "source"]) if (state[k]) h.set(k, state[k]);
  history.replaceState(null, "", "#" + h.toString());
}

function connect() {
  if (state.source_) state.source_.close();
  const q = new URLSearchParams();
  if (state.fixed) q.set("fixed", state.fixed);
  if (state.target && state.source) { q.set("target", state.target); q.set("source", state.source); }
  const es = new EventSource("/api/events?" + q.toString());
  state.source_ = es;
  es.onmessage = (e) => {
    state.received.push(performance.now());
    render(JSON.parse(e.data));
  };
  es.onerror = () => {
    setStatus("connecting", "web server unreachable", "The web view's server does not answer; reconnecting…");
    // The browser retries by itself unless it gave up; then try again ourselves.
    if (es.readyState === EventSource.CLOSED) setTimeout(() => { if (state.source_ === es) connect(); }, 1000);
  };
}

function setStatus(kind, text, banner) {
  const s = $("status");
  s.className = "status " + kind;
  s.textContent = text;
  const b = $("banner");
  if (banner) { b.hidden = false; b.innerHTML = banner; } else { b.hidden = true; }
  document.body.classList.toggle("stale", kind !== "live");
}

setInterval(() => {
  const now = performance.now();
  state.received = state.received.filter((t) => now - t < 1000);
  $("rate").textContent = state.received.length + " msg/s";
}, 250);

// ---- rendering ---------------------------------------------------------------------------

const esc = (s) => String(s).replace(/[&<>"']/g, (c) => ({ "&": "&amp;", "<": "&lt;", ">": "&gt;", '"': "&quot;", "'": "&#39;" }[c]));
const fmt = (v, d = 3) => (v === null || v === undefined ? "–" : (Math.abs(v) < 0.5 * 10 ** -d ? 0 : v).toFixed(d));

function render(v) {
  state.last = v;
  $("root").textContent = "service " + v.service;
  document.title = "frametree · " + v.service;
  if (v.daemon.up) {
    setStatus("live", "live", null);
  } else {
    setStatus("down", "daemon unavailable",
      "<b>Daemon unavailable.</b> " + esc(v.daemon.reason || "") + " — showing the last state; this page recovers by itself when the daemon is back.");
    return;
  }
  updateFrameLists(v);
  if (v.tree_svg !== undefined) {
    $("tree").innerHTML = v.tree_svg.replace(/^<\?xml[^>]*>\s*/, "");
  }
  renderLinks(v.links);
  renderLookup(v.lookup);
  renderPlan(v);
}

function depthOf(frames, name) {
  let d = 0, f = frames.find((r) => r.frame === name);
  while (f && f.parent && d <= frames.length) { d++; f = frames.find((r) => r.frame === f.parent); }
  return d;
}

function fillSelect(sel, names, value, extra) {
  sel.innerHTML = "";
  if (extra) sel.add(new Option(extra, ""));
  for (const n of names) sel.add(new Option(n, n));
  sel.value = value;
}

function updateFrameLists(v) {
  const names = v.frames.map((f) => f.frame);
  const changed = names.join("\n") !== state.frames.join("\n");
  if (!changed && $("fixed").options.length) return;
  state.frames = names;
  fillSelect($("fixed"), names, state.fixed, v.fixed && !state.fixed ? v.fixed + " (root)" : "root");
  // The lookup box starts with the deepest frame in the root: the usual question.
  if (!state.target || !state.source) {
    const deepest = [...v.frames].sort((a, b) => depthOf(v.frames, b.frame) - depthOf(v.frames, a.frame))[0];
    if (v.fixed && deepest && deepest.frame !== v.fixed) {
      state.target = v.fixed;
      state.source = deepest.frame;
      writeHash();
      connect();
    }
  }
  fillSelect($("target"), names, state.target);
  fillSelect($("source"), names, state.source);
}

function renderLinks(links) {
  const body = $("links").tBodies[0];
  if (!links.length) { body.innerHTML = '<tr><td colspan="8" class="empty">the frame tree is empty</td></tr>'; return; }
  const ms = (x) => (x === null ? "–" : x.toFixed(1) + " ms");
  body.innerHTML = links.map((l) => `<tr data-link="${esc(l.parent)}->${esc(l.child)}">
    <td>${esc(l.parent)} → <b>${esc(l.child)}</b></td>
    <td><span class="kind ${l.kind}">${l.kind}</span></td>
    <td class="num">${l.rate_hz === null ? "–" : l.rate_hz.toFixed(1) + " Hz"}</td>
    <td class="num">${ms(l.delay_avg_ms)}</td><td class="num">${ms(l.delay_max_ms)}</td>
    <td class="mono">${l.publisher ? esc(l.publisher) : "–"}</td>
    <td class="num${l.lost ? " bad" : ""}">${l.lost ?? "–"}</td>
    <td class="num${l.refused ? " bad" : ""}">${l.refused ?? "–"}</td></tr>`).join("");
}

function renderLookup(l) {
  const note = $("lookup-note");
  const rows = $("matrix").tBodies[0];
  if (!l || !l.pose) {
    for (const id of ["lx", "ly", "lt"]) $(id).textContent = "–";
    $("ltd").textContent = "";
    rows.innerHTML = "";
    note.className = "note" + (l && l.error ? " err" : "");
    note.textContent = l && l.error ? l.error : "pick a target and a source";
    return;
  }
  $("lx").textContent = fmt(l.pose.x);
  $("ly").textContent = fmt(l.pose.y);
  $("lt").textContent = fmt(l.pose.theta);
  $("ltd").textContent = fmt((l.pose.theta * 180) / Math.PI, 1) + "°";
  rows.innerHTML = l.matrix.map((r) => "<tr>" + r.map((c) => `<td>${fmt(c, 4)}</td>`).join("") + "</tr>").join("");
  note.className = "note";
  note.textContent = l.stamp_ns === 0 ? "static all the way"
    : `stamp ${(l.stamp_ns / 1e9).toFixed(3)} s · ${((state.last.now_ns - l.stamp_ns) / 1e6).toFixed(1)} ms old`;
}

// ---- the plan view -----------------------------------------------------------------------

function niceStep(span) {
  const decade = 10 ** Math.floor(Math.log10(span / 10));
  for (const k of [1, 2, 5, 10]) if (span / (k * decade) <= 12) return k * decade;
  return 10 * decade;
}

function bounds(poses) {
  let x0 = Infinity, y0 = Infinity, x1 = -Infinity, y1 = -Infinity;
  const pts = poses.map((p) => [p.pose.x, p.pose.y]);
  for (const t of state.trails.values()) pts.push(...t);
  for (const [x, y] of pts) { x0 = Math.min(x0, x); y0 = Math.min(y0, y); x1 = Math.max(x1, x); y1 = Math.max(y1, y); }
  if (!isFinite(x0)) { x0 = y0 = -1; x1 = y1 = 1; }
  return { x0, y0, x1, y1 };
}

function fit(poses) {
  const svg = $("plan");
  const w = svg.clientWidth || 800, h = svg.clientHeight || 560;
  const { x0, y0, x1, y1 } = bounds(poses);
  const scale = Math.min((w * 0.8) / Math.max(x1 - x0, 1), (h * 0.8) / Math.max(y1 - y0, 1));
  state.cam = { cx: (x0 + x1) / 2, cy: (y0 + y1) / 2, scale };
}

// While following, refit only when something leaves the inner part of the view, so the
// picture stays still while the robot drives inside it.
function follow(poses) {
  const svg = $("plan");
  const w = svg.clientWidth || 800, h = svg.clientHeight || 560;
  const { x0, y0, x1, y1 } = bounds(poses);
  const { cx, cy, scale } = state.cam;
  const hw = (w * 0.45) / scale, hh = (h * 0.45) / scale;
  if (x0 < cx - hw || x1 > cx + hw || y0 < cy - hh || y1 > cy + hh) fit(poses);
}

function el(tag, attrs, text) {
  const e = document.createElementNS(SVG, tag);
  for (const k in attrs) e.setAttribute(k, attrs[k]);
  if (text !== undefined) e.textContent = text;
  return e;
}

function updateTrails(v) {
  if (state.trailFixed !== v.fixed) { state.trails.clear(); state.trailFixed = v.fixed; state.cam = null; }
  for (const p of v.poses) {
    let t = state.trails.get(p.frame);
    if (!t) { t = []; state.trails.set(p.frame, t); }
    const last = t[t.length - 1];
    if (!last || Math.hypot(last[0] - p.pose.x, last[1] - p.pose.y) > 0.002) {
      t.push([p.pose.x, p.pose.y]);
      if (t.length > TRAIL_POINTS) t.shift();
    }
  }
}

function renderPlan(v) {
  updateTrails(v);
  drawPlan();
  const note = $("poses-note");
  note.className = "note" + (v.poses_error ? " err" : "");
  note.textContent = v.poses_error || (v.fixed ? `${v.poses.length} frames in ${v.fixed}` : "");
}

function drawPlan() {
  const v = state.last;
  const svg = $("plan");
  if (!v) return;
  if (!state.cam) fit(v.poses);
  else if (state.follow) follow(v.poses);
  const w = svg.clientWidth || 800, h = svg.clientHeight || 560;
  const { cx, cy, scale } = state.cam;
  const px = (x) => w / 2 + (x - cx) * scale;
  const py = (y) => h / 2 - (y - cy) * scale;
  svg.setAttribute("viewBox", `0 0 ${w} ${h}`);
  const out = [];

  // The grid, with metre ticks along the bottom and left edges.
  const span = w / scale, step = niceStep(span), major = step * 5;
  const decimals = Math.max(0, -Math.floor(Math.log10(step) + 1e-9));
  const xs = Math.floor((cx - w / 2 / scale) / step) * step, ys = Math.floor((cy - h / 2 / scale) / step) * step;
  const g = el("g", {});
  // Whole steps from the origin, so that 0 m is always a line; labels clear of the corner.
  const label = (v) => (Math.abs(v) < step / 2 ? 0 : v).toFixed(decimals) + " m";
  for (let i = Math.ceil(xs / step); i * step <= cx + w / 2 / scale; i++) {
    const x = i * step, isMajor = Math.abs(x / major - Math.round(x / major)) < 1e-6;
    g.append(el("line", { class: "grid" + (isMajor ? " major" : ""), x1: px(x), y1: 0, x2: px(x), y2: h }));
    if (px(x) > 56) g.append(el("text", { class: "tick", x: px(x) + 3, y: h - 6 }, label(x)));
  }
  for (let i = Math.ceil(ys / step); i * step <= cy + h / 2 / scale; i++) {
    const y = i * step, isMajor = Math.abs(y / major - Math.round(y / major)) < 1e-6;
    g.append(el("line", { class: "grid" + (isMajor ? " major" : ""), x1: 0, y1: py(y), x2: w, y2: py(y) }));
    if (py(y) < h - 22 && py(y) > 14) g.append(el("text", { class: "tick", x: 4, y: py(y) - 3 }, label(y)));
  }
  out.push(g);

  // Trails of the frames that moved.
  const show = $("trails").checked;
  let ci = 0;
  const color = new Map();
  for (const p of v.poses) {
    const t = state.trails.get(p.frame) || [];
    if (t.length > 1) color.set(p.frame, COLORS[ci++ % COLORS.length]);
    if (show && t.length > 1) {
      out.push(el("polyline", { class: "trail", stroke: color.get(p.frame), points: t.map(([x, y]) => `${px(x).toFixed(1)},${py(y).toFixed(1)}`).join(" ") }));
    }
  }

  // Parent -> child edges between origins.
  const at = new Map(v.poses.map((p) => [p.frame, p.pose]));
  for (const f of v.frames) {
    const a = at.get(f.parent), b = at.get(f.frame);
    if (a && b) out.push(el("line", { class: "edge", x1: px(a.x), y1: py(a.y), x2: px(b.x), y2: py(b.y) }));
  }

  // Every frame: its axes (x red, y green; 40 px whatever the zoom), origin and label.
  const L = 40;
  // Labels placed so far, as boxes (estimated from the label font: 12.5 px, bold); a label
  // that would overlap one moves down a line until it is clear, however close the frames.
  const placed = [];
  const labelBox = (x, y, anchor, text) => {
    const w = 7.5 * text.length, x0 = anchor === "start" ? x : anchor === "end" ? x - w : x - w / 2;
    return { x0: x0 - 2, y0: y - 12, x1: x0 + w + 2, y1: y + 3 };
  };
  const overlaps = (a, b) => a.x0 < b.x1 && b.x0 < a.x1 && a.y0 < b.y1 && b.y0 < a.y1;
  for (const p of v.poses) {
    const { x, y, theta } = p.pose;
    const c = Math.cos(theta), s = Math.sin(theta);
    const gx = px(x), gy = py(y);
    const f = el("g", { class: "frame" + (p.frame === v.fixed ? " fixed" : ""), "data-frame": p.frame, "data-x": x, "data-y": y, "data-theta": theta });
    f.append(el("line", { class: "ax x", x1: gx, y1: gy, x2: gx + L * c, y2: gy - L * s }));
    f.append(el("line", { class: "ax y", x1: gx, y1: gy, x2: gx - L * s, y2: gy - L * c }));
    f.append(el("circle", { class: "origin", cx: gx, cy: gy, r: 3.5 }));
    // The label goes opposite the axes (screen x = (c, -s), y = (-s, -c)), below any label
    // already there.
    const ox = (s - c) / Math.SQRT2, oy = (s + c) / Math.SQRT2;
    const anchor = ox > 0.3 ? "start" : ox < -0.3 ? "end" : "middle";
    const lx = gx + 10 * ox;
    let ly = gy + 10 * oy + (oy > 0 ? 10 : 0);
    let box = labelBox(lx, ly, anchor, p.frame);
    while (placed.some((q) => overlaps(q, box))) {
      ly += 15;
      box = labelBox(lx, ly, anchor, p.frame);
    }
    placed.push(box);
    const label = el("text", { class: "label", x: lx, y: ly, "text-anchor": anchor }, p.frame);
    if (color.has(p.frame)) label.setAttribute("style", `fill:${color.get(p.frame)}`);
    f.append(label);
    out.push(f);
  }

  // A scale bar.
  const bar = step * scale;
  const sb = el("g", {});
  sb.append(el("line", { x1: w - 20 - bar, y1: 18, x2: w - 20, y2: 18, stroke: "#5d677a", "stroke-width": 2 }));
  sb.append(el("text", { class: "scale", x: w - 20 - bar / 2, y: 34, "text-anchor": "middle" }, `${step.toFixed(decimals)} m`));
  sb.append(el("text", { class: "scale", x: w - 20, y: h - 22, "text-anchor": "end" }, `fixed frame: ${v.fixed || "–"}`));
  out.push(sb);
  svg.replaceChildren(...out);
}

// ---- interaction -------------------------------------------------------------------------

function setupPlan() {
  const svg = $("plan");
  let drag = null;
  svg.addEventListener("pointerdown", (e) => { if (state.cam) { state.follow = false; drag = { x: e.clientX, y: e.clientY }; svg.setPointerCapture(e.pointerId); svg.classList.add("dragging"); } });
  svg.addEventListener("pointermove", (e) => {
    if (!drag) return;
    state.cam.cx -= (e.clientX - drag.x) / state.cam.scale;
    state.cam.cy += (e.clientY - drag.y) / state.cam.scale;
    drag = { x: e.clientX, y: e.clientY };
    drawPlan();
  });
  const end = () => { drag = null; svg.classList.remove("dragging"); };
  svg.addEventListener("pointerup", end);
  svg.addEventListener("pointercancel", end);
  svg.addEventListener("wheel", (e) => {
    if (!state.cam) return;
    e.preventDefault();
    state.follow = false;
    const r = svg.getBoundingClientRect();
    const mx = e.clientX - r.left - r.width / 2, my = e.clientY - r.top - r.height / 2;
    const k = Math.exp(-e.deltaY * 0.0015);
    // Zoom about the cursor: the world point under it stays put.
    const wx = state.cam.cx + mx / state.cam.scale, wy = state.cam.cy - my / state.cam.scale;
    state.cam.scale = Math.min(1e5, Math.max(1e-3, state.cam.scale * k));
    state.cam.cx = wx - mx / state.cam.scale;
    state.cam.cy = wy + my / state.cam.scale;
    drawPlan();
  }, { passive: false });
  const refit = () => { state.follow = true; if (state.last) { fit(state.last.poses); drawPlan(); } };
  svg.addEventListener("dblclick", refit);
  $("fit").addEventListener("click", refit);
  $("trails").addEventListener("change", drawPlan);
  window.addEventListener("resize", drawPlan);
}

function setupPickers() {
  $("fixed").addEventListener("change", (e) => { state.fixed = e.target.value; writeHash(); connect(); });
  $("target").addEventListener("change", (e) => { state.target = e.target.value; writeHash(); connect(); });
  $("source").addEventListener("change", (e) => { state.source = e.target.value; writeHash(); connect(); });
}

readHash();
setupPlan();
setupPickers();
connect();
