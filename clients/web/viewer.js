/* viewer.js -- the reactd web viewer: pick a model and an example (or drop a
 * motion file: JSON, CSV, an hh dataset .txt or an SBU skeleton_pos.txt),
 * POST /v1/react with classes and attention, and watch actor and reactor as
 * 3D stick figures; or stream the actor frame by frame over the /v1/stream
 * WebSocket ("Live").  An ES module on the JavaScript client
 * (reactd-client.js, the package of clients/js, served at
 * /web/reactd-client.js); no build step, nothing loaded from outside the
 * daemon.
 *
 * window.viewerState is a read-only view of what is shown, for tests. */
import { Client, Stream, ReactdError, StreamClosedError, parseMotion as parseMotionText } from "./reactd-client.js";

const ACTOR = "#1f77b4", REACTOR = "#d62728";
const $ = (id) => document.getElementById(id);

const state = {
  ready: false,          // models and examples listed
  models: [],            // GET /v1/models
  examples: [],          // GET /v1/examples
  model: null,           // name of the chosen model
  example: null,         // url of the chosen example, or null for a file
  request: null,         // the /v1/react body in use
  actor: [],             // [T][J][3]
  reaction: [],          // [T][J][3] (grows in live mode)
  frames: 0,             // frames of the actor
  currentFrame: 0,
  playing: false,
  speed: 1,
  attention: null,       // [T][T] (live: row t has t+1 weights)
  labels: null,
  probabilities: null,
  predicted: null,
  realism: null,
  mode: "idle",          // idle | offline | live
  reactCount: 0,         // /v1/react answers shown
  liveFramesSent: 0,
  liveFramesReceived: 0,
  liveStatus: "off",     // off | connecting | streaming | done | unavailable | error
  liveError: null,
  lastError: null,
  camera: { yaw: -0.5, pitch: 0.32, zoom: 1 },
};
window.viewerState = state;

/* ---- HTTP: the client, with the API key typed into the page ------------------- */

function client() {
  return new Client({ url: location.origin, apiKey: $("apikey").value.trim() || null });
}

async function api(path, body) {
  try {
    return await client().request(body === undefined ? "GET" : "POST", path, body);
  } catch (e) {
    if (e instanceof ReactdError && e.status === 401) e.message += " (set the API key below)";
    throw e;
  }
}

function message(text, kind) {
  const m = $("message");
  m.textContent = text || "";
  m.className = kind || "info";
  if (kind === "error") state.lastError = text;
}

/* ---- models and examples -------------------------------------------------- */

function currentModel() {
  return state.models.find((m) => m.name === state.model) || null;
}

function fillModels() {
  const sel = $("model");
  sel.innerHTML = "";
  for (const m of state.models) {
    const o = document.createElement("option");
    o.value = m.name;
    o.textContent = m.name + (m.default ? " (default)" : "");
    sel.appendChild(o);
  }
  sel.value = state.model;
}

function fillExamples() {
  const m = currentModel();
  const sel = $("example");
  sel.innerHTML = "";
  const fits = state.examples.filter((e) => e.models.indexOf(state.model) >= 0);
  for (const e of fits) {
    const o = document.createElement("option");
    o.value = e.url;
    o.textContent = e.class + " · " + e.frames + " frames";
    sel.appendChild(o);
  }
  if (!fits.length) {
    const o = document.createElement("option");
    o.value = "";
    o.textContent = "(no examples for this skeleton)";
    sel.appendChild(o);
  }
  if (m) {
    $("model-info").textContent = m.skeleton.name + " · " + m.joints + " joints · " + m.attention +
      " attention · " + m.start + " start · " + m.fps + " fps";
  }
}

async function loadExample(url) {
  if (!url) return;
  const body = await api(url + "?model=" + encodeURIComponent(state.model));
  state.example = url;
  setInput(body, body.example.class + " (synthetic, seed " + body.example.seed + ")");
}

function setInput(body, what) {
  stopLive();
  state.request = body;
  state.actor = body.actor;
  state.frames = body.actor.length;
  state.reaction = [];
  state.attention = null;
  state.probabilities = state.labels = state.predicted = state.realism = null;
  state.mode = "idle";
  state.currentFrame = 0;
  $("scrub").max = Math.max(0, state.frames - 1);
  $("input-info").textContent = what + ": " + state.frames + " frames";
  fitCamera();
  drawClasses();
  drawAttention();
  draw();
}

/* ---- files: JSON, CSV, the datasets' own lines (reactd-client.js reads them) ---- */

function parseMotion(text, name) {
  const m = currentModel();
  return parseMotionText(text, { name, joints: m ? m.joints : undefined });
}

async function loadFile(file) {
  try {
    const body = parseMotion(await file.text(), file.name);
    body.model = state.model;
    state.example = null;
    setInput(body, file.name);
    message("loaded " + file.name, "info");
  } catch (e) {
    message(e.message, "error");
  }
}

function requestBody(want) {
  const m = currentModel();
  const b = { model: state.model, actor: state.request.actor, return: want };
  if (m && m.start === "seeded") {
    if (!state.request.reactor_start)
      throw new Error(state.model + " is a seeded model: it needs \"reactor_start\" (drop a JSON request that has one, or pick an example)");
    b.reactor_start = state.request.reactor_start;
  }
  return b;
}

/* ---- offline reaction ------------------------------------------------------ */

async function react() {
  if (!state.request) return;
  stopLive();
  message("reacting…", "info");
  try {
    const r = await api("/v1/react", requestBody(["classes", "attention"]));
    state.mode = "offline";
    state.reaction = r.reaction;
    state.attention = r.attention || null;
    setClasses(r.classes, r.realism);
    state.reactCount++;
    state.currentFrame = 0;
    message("reaction: " + r.frames + " frames · predicted " + (r.classes ? r.classes.predicted : "?"), "info");
    fitCamera();
    drawAttention();
    draw();
    play(true);
  } catch (e) {
    message(e.message, "error");
  }
}

function setClasses(c, realism) {
  state.labels = c ? c.labels : null;
  state.probabilities = c ? c.probabilities : null;
  state.predicted = c ? c.predicted : null;
  state.realism = realism === undefined ? null : realism;
  drawClasses();
}

/* ---- live mode: a Stream of the client on /v1/stream -------------------------- */

let session = null;   // the Stream in use
let liveToken = null; // the live() run in force; stopLive() replaces it
let liveTimer = null, liveWake = null;

function stopLive() {
  liveToken = null;
  if (liveTimer) clearTimeout(liveTimer);
  liveTimer = null;
  if (liveWake) { const w = liveWake; liveWake = null; w(); }
  if (session) { const s = session; session = null; s.close(1000); }
  $("live").classList.remove("active");
  if (state.liveStatus === "streaming" || state.liveStatus === "connecting") state.liveStatus = "off";
}

function pace(ms) {
  return new Promise((resolve) => {
    liveWake = resolve;
    liveTimer = setTimeout(() => { liveTimer = liveWake = null; resolve(); }, ms);
  });
}

async function live() {
  if (!state.request) return;
  if (liveToken) { stopLive(); message("live mode stopped", "info"); return; }
  stopLive();
  pause();
  let start;
  try {
    const b = requestBody([]);
    start = { model: state.model, want: ["attention"], reactorStart: b.reactor_start };
  } catch (e) { message(e.message, "error"); return; }
  const token = {};
  liveToken = token;
  state.liveStatus = "connecting";
  state.liveError = null;
  state.mode = "live";
  state.reaction = [];
  state.attention = [];
  state.liveFramesSent = state.liveFramesReceived = 0;
  setClasses(null);
  drawAttention();
  $("live").classList.add("active");
  const fps = (currentModel() && currentModel().fps) || 30;
  let s;
  try {
    s = await Stream.connect(client());
  } catch (e) {
    if (liveToken !== token) return;
    liveToken = null;
    $("live").classList.remove("active");
    if (e instanceof ReactdError && e.status === 404) {
      state.liveStatus = "unavailable";
      state.mode = "idle";
      draw();
      drawAttention();
      drawClasses();
      message("Live mode needs the WebSocket endpoint /v1/stream, which this reactd does not serve.", "error");
      return;
    }
    state.liveStatus = "error";
    message("live: " + e.message, "error");
    return;
  }
  if (liveToken !== token) { s.close(); return; }
  session = s;
  try {
    const ready = await s.start(start);
    if (liveToken !== token) return;
    state.liveStatus = "streaming";
    message("live: session " + ready.session + " · " + ready.fps + " fps", "info");
    for (let t = 0; t < state.frames; t++) {
      state.liveFramesSent++;
      const m = await s.step(state.actor[t]);
      if (liveToken !== token) return;
      state.reaction[m.t] = m.pose;
      if (m.attention) state.attention[m.t] = m.attention;
      state.liveFramesReceived++;
      state.currentFrame = m.t;
      draw();
      drawAttention();
      // pace the actor at the model's fps (times the speed), as a camera would
      await pace(1000 / (fps * state.speed));
      if (liveToken !== token) return;
    }
    const sum = await s.end();
    if (liveToken !== token) return;
    state.liveStatus = "done";
    setClasses(sum.classes, sum.realism);
    message("live: " + sum.frames + " frames streamed · predicted " + (sum.classes ? sum.classes.predicted : "?"), "info");
  } catch (e) {
    if (liveToken !== token) return;
    state.liveStatus = "error";
    state.liveError = e.message;
    message(e instanceof StreamClosedError ? "live: the connection to /v1/stream closed (" + e.code + ")"
      : "live: " + e.message, "error");
  } finally {
    if (liveToken === token) {
      liveToken = null;
      session = null;
      $("live").classList.remove("active");
    }
  }
}

/* ---- playback ------------------------------------------------------------- */

let lastTick = 0, acc = 0;

function play(on) {
  state.playing = on === undefined ? !state.playing : on;
  $("play").textContent = state.playing ? "❚❚" : "▶";
  lastTick = performance.now();
}
function pause() { play(false); }

function tick(now) {
  if (state.playing && state.mode !== "live" && state.frames > 1) {
    const fps = (currentModel() && currentModel().fps) || 30;
    acc += (now - lastTick) / 1000 * fps * state.speed;
    const step = Math.floor(acc);
    if (step > 0) {
      acc -= step;
      setFrame((state.currentFrame + step) % state.frames);
    }
  }
  lastTick = now;
  requestAnimationFrame(tick);
}

function setFrame(t) {
  state.currentFrame = Math.max(0, Math.min(state.frames - 1, t | 0));
  draw();
  drawAttention();
}

/* ---- 3D view: canvas 2D with a perspective projection ---------------------- */

let center = [0, 1, 0], radius = 1.5, floorY = 0;

function fitCamera() {
  const lo = [Infinity, Infinity, Infinity], hi = [-Infinity, -Infinity, -Infinity];
  for (const seq of [state.actor, state.reaction])
    for (const pose of seq || [])
      for (const p of pose || [])
        for (let k = 0; k < 3; k++) { lo[k] = Math.min(lo[k], p[k]); hi[k] = Math.max(hi[k], p[k]); }
  if (!isFinite(lo[0])) return;
  center = [(lo[0] + hi[0]) / 2, (lo[1] + hi[1]) / 2, (lo[2] + hi[2]) / 2];
  radius = Math.max(0.5, Math.hypot(hi[0] - lo[0], hi[1] - lo[1], hi[2] - lo[2]) / 2);
  floorY = lo[1];
}

function projector(w, h) {
  const c = state.camera;
  const cy = Math.cos(c.yaw), sy = Math.sin(c.yaw), cp = Math.cos(c.pitch), sp = Math.sin(c.pitch);
  const dist = radius * 3.2 / c.zoom, f = Math.min(w, h) * 1.25;
  return (p) => {
    const x = p[0] - center[0], y = p[1] - center[1], z = p[2] - center[2];
    const x1 = cy * x + sy * z, z1 = -sy * x + cy * z;        // yaw about y
    const y2 = cp * y - sp * z1, z2 = sp * y + cp * z1;       // pitch about x
    const d = Math.max(0.05, dist + z2);
    return [w / 2 + f * x1 / d, h / 2 - f * y2 / d, d];
  };
}

function bones() {
  const m = currentModel();
  return m && m.skeleton && m.skeleton.bones ? m.skeleton.bones : [];
}

function draw() {
  const cv = $("view"), g = cv.getContext("2d");
  const w = cv.width, h = cv.height;
  g.clearRect(0, 0, w, h);
  const P = projector(w, h);
  // floor grid
  g.lineWidth = 1;
  g.strokeStyle = "rgba(60, 70, 90, 0.13)";
  const step = 0.25, n = Math.ceil(radius * 1.1 / step);
  for (let i = -n; i <= n; i++) {
    for (const [a, b] of [[[center[0] + i * step, floorY, center[2] - n * step], [center[0] + i * step, floorY, center[2] + n * step]],
                         [[center[0] - n * step, floorY, center[2] + i * step], [center[0] + n * step, floorY, center[2] + i * step]]]) {
      const pa = P(a), pb = P(b);
      g.beginPath(); g.moveTo(pa[0], pa[1]); g.lineTo(pb[0], pb[1]); g.stroke();
    }
  }
  const t = state.currentFrame, segs = [], dots = [];
  const figures = [[state.actor[t], ACTOR], [state.reaction[t], REACTOR]];
  for (const [pose, colour] of figures) {
    if (!pose) continue;
    const q = pose.map(P);
    for (const [a, b] of bones()) if (q[a] && q[b]) segs.push([q[a], q[b], colour, (q[a][2] + q[b][2]) / 2]);
    for (const p of q) dots.push([p, colour, p[2]]);
    // shadow on the floor
    g.fillStyle = "rgba(0, 0, 0, 0.06)";
    for (const p of pose) {
      const s = P([p[0], floorY, p[2]]);
      g.beginPath(); g.arc(s[0], s[1], 5, 0, 2 * Math.PI); g.fill();
    }
  }
  segs.sort((a, b) => b[3] - a[3]);
  g.lineCap = "round";
  for (const [a, b, colour, d] of segs) {
    g.strokeStyle = colour;
    g.lineWidth = Math.max(2, 14 / d);
    g.beginPath(); g.moveTo(a[0], a[1]); g.lineTo(b[0], b[1]); g.stroke();
  }
  dots.sort((a, b) => b[2] - a[2]);
  for (const [p, colour] of dots) {
    g.fillStyle = colour;
    g.beginPath(); g.arc(p[0], p[1], Math.max(3, 20 / p[2]), 0, 2 * Math.PI); g.fill();
  }
  g.fillStyle = "#6b7280";
  g.font = "12px system-ui, sans-serif";
  const what = state.mode === "live" ? "live · " + state.liveFramesReceived + " / " + state.frames + " frames answered"
    : state.reaction.length ? "offline reaction" : state.frames ? "actor only: press React" : "pick an example";
  g.fillText(what, 12, h - 12);
  $("scrub").value = t;
  $("frame-label").textContent = (state.frames ? t + 1 : 0) + " / " + state.frames;
}

/* ---- attention heatmap ----------------------------------------------------- */

function colour(v) { // 0..1 -> a blue-to-yellow ramp (viridis-like)
  const stops = [[68, 1, 84], [59, 82, 139], [33, 145, 140], [94, 201, 98], [253, 231, 37]];
  const x = Math.max(0, Math.min(1, v)) * (stops.length - 1), i = Math.min(stops.length - 2, Math.floor(x)), f = x - i;
  return stops[i].map((c, k) => Math.round(c + (stops[i + 1][k] - c) * f));
}

let heat = null; // an offscreen canvas of T x T pixels

function drawAttention() {
  const cv = $("attention"), g = cv.getContext("2d");
  g.clearRect(0, 0, cv.width, cv.height);
  const A = state.attention, T = state.frames;
  if (!A || !T) {
    g.fillStyle = "#adb5bd";
    g.font = "13px system-ui, sans-serif";
    g.textAlign = "center";
    g.fillText(state.mode === "live" ? "waiting for frames…" : "no attention yet", cv.width / 2, cv.height / 2);
    g.textAlign = "start";
    return;
  }
  if (!heat || heat.width !== T) { heat = document.createElement("canvas"); heat.width = heat.height = T; }
  const hg = heat.getContext("2d"), img = hg.createImageData(T, T);
  for (let t = 0; t < T; t++) {
    const row = A[t], n = row ? row.length : 0, ln = Math.log(Math.max(2, n));
    for (let s = 0; s < T; s++) {
      const o = 4 * (t * T + s);
      if (!row || s >= n) { img.data[o + 3] = 0; continue; }
      // log scale around the uniform weight 1/n: 1/n^2 -> 0, 1/n -> 0.5, 1 -> 1
      const c = colour(row[s] > 0 ? 0.5 + 0.5 * Math.log(row[s] * n) / ln : 0);
      img.data[o] = c[0]; img.data[o + 1] = c[1]; img.data[o + 2] = c[2]; img.data[o + 3] = 255;
    }
  }
  hg.putImageData(img, 0, 0);
  g.imageSmoothingEnabled = false;
  g.drawImage(heat, 0, 0, cv.width, cv.height);
  // the current frame's row
  const rh = cv.height / T, y = state.currentFrame * rh;
  g.strokeStyle = "#ff3b30";
  g.lineWidth = 2;
  g.strokeRect(1, y - 1, cv.width - 2, Math.max(2, rh) + 2);
  state.attentionRow = state.currentFrame;
}

/* ---- class bars ------------------------------------------------------------ */

function drawClasses() {
  const box = $("classes");
  box.innerHTML = "";
  if (!state.probabilities) {
    box.innerHTML = '<div class="hint">' + (state.mode === "live" ? "after the stream ends" : "no classes yet") + "</div>";
    $("realism").textContent = "";
    return;
  }
  state.labels.forEach((name, k) => {
    const p = state.probabilities[k];
    const row = document.createElement("div");
    row.className = "bar" + (name === state.predicted ? " predicted" : "") + (k === state.labels.length - 1 ? " synth" : "");
    row.dataset.label = name;
    row.dataset.p = p;
    row.innerHTML = '<span class="name"></span><span class="track"><span class="fill"></span></span><span class="value"></span>';
    row.querySelector(".name").textContent = name;
    row.querySelector(".fill").style.width = (100 * p).toFixed(1) + "%";
    row.querySelector(".value").textContent = (100 * p).toFixed(1) + "%";
    box.appendChild(row);
  });
  $("realism").textContent = state.realism === null ? "" : "realism (D_b): " + state.realism.toFixed(3);
}

/* ---- camera drag, wheel, keys ---------------------------------------------- */

function orbitControls() {
  const cv = $("view");
  let drag = null;
  cv.addEventListener("pointerdown", (e) => { drag = [e.clientX, e.clientY]; cv.setPointerCapture(e.pointerId); cv.classList.add("dragging"); });
  cv.addEventListener("pointermove", (e) => {
    if (!drag) return;
    state.camera.yaw += (e.clientX - drag[0]) * 0.01;
    state.camera.pitch = Math.max(-1.4, Math.min(1.4, state.camera.pitch + (e.clientY - drag[1]) * 0.01));
    drag = [e.clientX, e.clientY];
    draw();
  });
  const up = () => { drag = null; cv.classList.remove("dragging"); };
  cv.addEventListener("pointerup", up);
  cv.addEventListener("pointercancel", up);
  cv.addEventListener("wheel", (e) => {
    e.preventDefault();
    state.camera.zoom = Math.max(0.3, Math.min(5, state.camera.zoom * Math.exp(-e.deltaY * 0.001)));
    draw();
  }, { passive: false });
  document.addEventListener("keydown", (e) => {
    if (e.target.tagName === "INPUT" || e.target.tagName === "SELECT") return;
    if (e.key === " ") { e.preventDefault(); play(); }
    else if (e.key === "ArrowRight") setFrame(state.currentFrame + 1);
    else if (e.key === "ArrowLeft") setFrame(state.currentFrame - 1);
  });
}

/* ---- start ----------------------------------------------------------------- */

async function health() {
  const b = $("health");
  try {
    const r = await fetch("/healthz");
    const j = await r.json();
    b.textContent = j.status;
    b.className = "badge " + (r.ok ? "ok" : "bad");
  } catch (e) {
    b.textContent = "unreachable";
    b.className = "badge bad";
  }
}

async function init() {
  $("model").addEventListener("change", async (e) => {
    state.model = e.target.value;
    fillExamples();
    try { await loadExample($("example").value); } catch (err) { message(err.message, "error"); }
  });
  $("example").addEventListener("change", async (e) => {
    try { await loadExample(e.target.value); } catch (err) { message(err.message, "error"); }
  });
  $("react").addEventListener("click", react);
  $("live").addEventListener("click", live);
  $("play").addEventListener("click", () => play());
  $("scrub").addEventListener("input", (e) => { pause(); setFrame(+e.target.value); });
  $("speed").addEventListener("change", (e) => { state.speed = +e.target.value; });
  $("file").addEventListener("change", (e) => { if (e.target.files[0]) loadFile(e.target.files[0]); });
  const drop = $("drop");
  drop.addEventListener("dragover", (e) => { e.preventDefault(); drop.classList.add("over"); });
  drop.addEventListener("dragleave", () => drop.classList.remove("over"));
  drop.addEventListener("drop", (e) => {
    e.preventDefault();
    drop.classList.remove("over");
    if (e.dataTransfer.files[0]) loadFile(e.dataTransfer.files[0]);
  });
  orbitControls();
  drawAttention();
  drawClasses();
  draw();
  requestAnimationFrame(tick);
  health();
  try {
    const [ms, ex] = await Promise.all([api("/v1/models"), api("/v1/examples")]);
    state.models = ms.models;
    state.examples = ex.examples;
    state.model = ms.default || (ms.models[0] && ms.models[0].name);
    fillModels();
    fillExamples();
    await loadExample($("example").value);
    state.ready = true;
    message("ready: " + state.models.length + " models, " + state.examples.length + " examples", "info");
  } catch (e) {
    message(e.message, "error");
  }
}

// the page's functions, for tests and the console
window.viewer = { react, live, play, pause, setFrame, loadExample, parseMotion };
init();
