/* viewer.js -- the reactd web viewer: pick a model and an example (or drop a
 * motion file anywhere on the page: JSON, CSV, an hh dataset .txt, an SBU
 * skeleton_pos.txt or a BVH),
 * POST /v1/react with classes and attention, and watch actor and reactor as
 * 3D stick figures; or stream the actor frame by frame over the /v1/stream
 * WebSocket ("Live").  An ES module on the JavaScript client
 * (reactd-client.js, the package of clients/js, served at
 * /web/reactd-client.js); no build step, nothing loaded from outside the
 * daemon.
 *
 * window.viewerState is a read-only view of what is shown, for tests. */
import { Client, Stream, ReactdError, StreamClosedError, parseMotion as parseMotionText, bvhFromPoses } from "./reactd-client.js";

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
  inputName: null,       // what the input is called (an example's class, a file's name)
  fileStart: null,       // the reactor start a dropped file carries, or null
  start: null,           // what a seeded model starts from: "file" | "facing" | "partner" | an example url
  partnerStart: null,    // the first pose of a partner file
  startChosen: false,    // the person picked the start in its select
  screen: [],            // per figure drawn: {who, joints: [[x, y, depth]], head: [x, y, r], trunk: [[x, y]...]}
  heatRect: null,        // where the heatmap is on its canvas {x, y, w, h}
  colorbarRect: null,    // and its colour bar
  attentionTicks: null,  // {x: [{frame, px}], y: [{frame, px}]}
  lastRequest: null,     // the last /v1/react body sent
  cameraTouched: false,  // the person orbited or zoomed since the input came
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
  state.lastError = kind === "error" ? text : null; // an error stays until something else is said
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
    o.dataset.class = e.class;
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
  fillStarts();
  fillSeed();
}

/* ---- the sample, for noise models -------------------------------------------- */

/* A model with a noise input ("noise" > 0 in /v1/models) gives one reaction
 * per seed; the box shows only for those, and a model without one is sent
 * no seed.  The seed stays when the model changes, as the start does. */
function fillSeed() {
  const m = currentModel();
  $("seed-box").hidden = !(m && m.noise > 0);
}

/* The seed in the box, or an error naming what is wrong with it (the API
 * takes integers 0 .. 2^53 - 1). */
function seedValue() {
  const box = $("seed"), text = box.value.trim(), v = Number(text);
  if (text === "" || !Number.isSafeInteger(v) || v < 0) {
    // a number input reports "" for what it cannot read as a number
    const what = box.validity && box.validity.badInput ? "not a number" : text === "" ? "empty" : "'" + text + "'";
    throw new Error("sample: the seed must be a whole number from 0 to " + Number.MAX_SAFE_INTEGER + ", not " + what);
  }
  return v;
}

/* The example select names what is shown: a dropped file gets an option of
 * its own, selected, so the select never names an example the view is not. */
function showFileInSelect(name) {
  const sel = $("example");
  let o = sel.querySelector("option[data-file]");
  if (!o) {
    o = document.createElement("option");
    o.dataset.file = "1";
    o.value = "";
    sel.insertBefore(o, sel.firstChild);
  }
  o.textContent = "file: " + name;
  sel.value = "";
  o.selected = true;
}

let exampleToken = 0; // the loadExample in force: a slower, older answer is dropped

async function loadExample(url) {
  if (!url) return;
  const token = ++exampleToken, model = state.model;
  const body = await api(url + "?model=" + encodeURIComponent(model));
  if (token !== exampleToken || model !== state.model) return; // another choice came since
  state.example = url;
  const f = $("example").querySelector("option[data-file]");
  if (f) f.remove();
  $("example").value = url;
  setInput(body, body.example.class, " (synthetic, seed " + body.example.seed + ")");
}

function setInput(body, name, detail) {
  stopLive();
  state.request = body;
  state.inputName = name;
  state.actor = body.actor;
  state.frames = body.actor.length;
  state.fileStart = state.example ? null : body.reactor_start || null;
  // an input that brings its own reactor start (an example, a file with both
  // people) starts from it; one that does not keeps a start the person chose
  // in the select, else faces the actor
  if (state.example || state.fileStart || !state.startChosen) {
    state.start = null;
    state.startChosen = false;
  }
  state.reaction = [];
  state.attention = null;
  state.probabilities = state.labels = state.predicted = state.realism = null;
  state.mode = "idle";
  state.currentFrame = 0;
  $("scrub").max = Math.max(0, state.frames - 1);
  $("input-info").textContent = name + (detail || "") + ": " + state.frames + " frames";
  $("save-bvh").disabled = true;
  state.cameraTouched = false;
  fitCamera();
  defaultView(state.request.reactor_start);
  fillStarts();
  drawClasses();
  drawAttention();
  draw();
}

/* ---- files: JSON, CSV, the datasets' own lines, BVH (reactd-client.js reads them) ---- */

function parseMotion(text, name) {
  const m = currentModel();
  // no joint check yet: a CSV of 2J joints a frame is the actor and the reactor
  const body = parseMotionText(text, { name, skeleton: m ? m.skeleton : "hh8", fps: m ? m.fps : 30 });
  const J = m ? m.joints : 0, got = body.actor.length ? body.actor[0].length : 0;
  if (J && got === 2 * J && !body.reactor_start) {
    body.reactor_start = body.actor[0].slice(J);
    body.actor = body.actor.map((p) => p.slice(0, J));
  } else if (J && got !== J) {
    throw new Error(name + ": " + got + " joints a frame, the model has " + J +
      (got === 2 * J ? "" : " (or " + 2 * J + ": the actor's then the reactor's)"));
  }
  return body;
}

async function loadFile(file) {
  try {
    const body = parseMotion(await file.text(), file.name);
    body.model = state.model;
    exampleToken++; // an example still loading does not replace the file
    state.example = null;
    showFileInSelect(file.name);
    setInput(body, file.name);
    message("loaded " + file.name + (/\.bvh$/i.test(file.name) ? " (BVH mapped onto " + currentModel().skeleton.name + ")" : ""), "info");
  } catch (e) {
    message(e.message, "error");
  }
}

/* ---- the reactor's start, for seeded models ---------------------------------- */

/* A person standing 1.2 m in front of the actor's first pose, facing it:
 * the actor's pose turned half a circle about the vertical through the
 * point between them. */
function facingStart() {
  const m = currentModel(), p = state.actor[0];
  if (!m || !p) return null;
  const [l, r] = m.skeleton.facing || [0, 1], root = m.skeleton.root || 0;
  const fx = p[l][0] - p[r][0], fz = p[l][2] - p[r][2], n = Math.hypot(fx, fz) || 1;
  const fwd = [-fz / n, fx / n]; // (left - right) x up
  const c = [p[root][0] + 0.6 * fwd[0], p[root][2] + 0.6 * fwd[1]];
  return p.map((j) => [2 * c[0] - j[0], j[1], 2 * c[1] - j[2]]);
}

function fillStarts() {
  const m = currentModel(), box = $("start-box"), sel = $("start");
  const seeded = !!(m && m.start === "seeded");
  box.hidden = !seeded;
  if (!seeded) { state.start = null; return; }
  const keep = state.start;
  sel.innerHTML = "";
  const add = (value, text) => {
    const o = document.createElement("option");
    o.value = value;
    o.textContent = text;
    sel.appendChild(o);
  };
  if (state.example) add("example:" + state.example, "the example's own");
  if (state.fileStart) add("file", "from the file");
  add("facing", "facing the actor (1.2 m in front)");
  for (const e of state.examples.filter((x) => x.models.indexOf(state.model) >= 0 && x.url !== state.example))
    add("example:" + e.url, "the " + e.class + " example's");
  add("partner", state.partnerStart ? "the partner file's first frame" : "a partner file's first frame…");
  const values = [...sel.options].map((o) => o.value);
  state.start = values.includes(keep) && keep !== "partner" ? keep
    : state.example ? "example:" + state.example : state.fileStart ? "file" : "facing";
  if (keep === "partner" && state.partnerStart) state.start = "partner";
  sel.value = state.start;
}

async function reactorStart() {
  const s = state.start || "facing";
  if (s === "file") return state.fileStart;
  if (s === "partner") {
    if (!state.partnerStart) throw new Error("choose the partner file (its first frame is the reactor's start)");
    return state.partnerStart;
  }
  if (s.startsWith("example:")) {
    const url = s.slice(8);
    if (url === state.example && state.request.reactor_start) return state.request.reactor_start;
    return (await api(url + "?model=" + encodeURIComponent(state.model))).reactor_start;
  }
  return facingStart();
}

async function requestBody(want) {
  const m = currentModel();
  const b = { model: state.model, actor: state.request.actor, return: want };
  if (m && m.start === "seeded") b.reactor_start = await reactorStart();
  if (m && m.noise > 0) b.seed = seedValue();
  return b;
}

/* ---- offline reaction ------------------------------------------------------ */

async function react() {
  if (!state.request) return;
  stopLive();
  message("reacting…", "info");
  try {
    const b0 = await requestBody(["classes", "attention"]);
    const r = await api("/v1/react", b0);
    state.mode = "offline";
    state.reaction = r.reaction;
    state.attention = r.attention || null;
    setClasses(r.classes, r.realism);
    state.reactCount++;
    state.lastRequest = b0;
    $("save-bvh").disabled = false;
    state.currentFrame = 0;
    message("reaction: " + r.frames + " frames" + (b0.seed !== undefined ? " · seed " + b0.seed : "") +
      " · predicted " + (r.classes ? r.classes.predicted : "?"), "info");
    fitCamera();
    defaultView(r.reaction[0]);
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
    const b = await requestBody([]);
    start = { model: state.model, want: ["attention"], reactorStart: b.reactor_start, seed: b.seed };
  } catch (e) { message(e.message, "error"); return; }
  const token = {};
  liveToken = token;
  if (start.reactorStart) {
    fitCamera(start.reactorStart); // the reactor stands there: in view from the start
    defaultView(start.reactorStart);
  }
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
      // keep a reactor that walks off in view (never while the person steers the camera)
      if (m.t % 10 === 9 && !state.cameraTouched) fitCamera(start.reactorStart);
      draw();
      drawAttention();
      // pace the actor at the model's fps (times the speed), as a camera would
      await pace(1000 / (fps * state.speed));
      if (liveToken !== token) return;
    }
    const sum = await s.end();
    if (liveToken !== token) return;
    state.liveStatus = "done";
    $("save-bvh").disabled = false;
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

function fitCamera(extra) {
  const lo = [Infinity, Infinity, Infinity], hi = [-Infinity, -Infinity, -Infinity];
  for (const seq of [state.actor, state.reaction, extra ? [extra] : []])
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

/* The default view, chosen so that each figure reads as a person: of the
 * yaws every 5 degrees, the one that best shows both figures' shoulder
 * lines across the view (not edge-on, in profile) and the two figures
 * apart (not one behind the other), the actor's front rather than its
 * back on a tie; a little from above.  Without a reactor, the actor from
 * 35 degrees off its front (its shoulders at 80 % of their width).  Kept
 * once the person orbits or zooms. */
function defaultView(reactorPose) {
  const m = currentModel(), a = state.actor[0];
  if (!m || !a || state.cameraTouched) return;
  state.camera.pitch = 0.3;
  state.camera.zoom = 1;
  const [l, r] = m.skeleton.facing || [0, 1], root = m.skeleton.root || 0;
  const across = (p) => { const x = p[l][0] - p[r][0], z = p[l][2] - p[r][2], n = Math.hypot(x, z); return n > 1e-6 ? [x / n, z / n] : null; };
  const fa = across(a);
  if (!fa) return;
  const fwd = [-fa[1], fa[0]]; // (left - right) x up: where the actor faces
  const b = reactorPose || null, fb = b && across(b);
  let best = -Infinity, view = null;
  for (let deg = 0; deg < 360; deg += 5) {
    const t = deg * Math.PI / 180, c = [Math.sin(t), Math.cos(t)]; // the view direction, horizontal
    const side = (f) => Math.abs(f[0] * c[1] - f[1] * c[0]); // 1: the shoulders across the view
    const front = -(fwd[0] * c[0] + fwd[1] * c[1]); // > 0: the actor's front towards the camera
    let score;
    if (fb) {
      const d = [b[root][0] - a[root][0], b[root][2] - a[root][2]], n = Math.hypot(d[0], d[1]);
      const apart = n > 1e-6 ? Math.abs(d[0] * c[1] - d[1] * c[0]) / n : 1;
      score = Math.min(side(fa), side(fb), apart) + 0.05 * front;
    } else {
      score = -Math.abs(Math.acos(Math.max(-1, Math.min(1, front))) - 35 * Math.PI / 180);
    }
    if (score > best + 1e-9) { best = score; view = c; }
  }
  state.camera.yaw = Math.atan2(-view[0], view[1]);
}

const index = (names) => Object.fromEntries(names.map((n, i) => [n, i]));

/* One figure as a person: a trunk (shoulders to hips, or for an upper body
 * to a waist below its torso joint), a head, limbs, and a marker at every
 * joint.  Returns what was drawn, in screen pixels, for tests. */
function drawFigure(g, P, pose, colour, who, f) {
  const m = currentModel(), names = m ? m.skeleton.joints : [], ix = index(names);
  const q = pose.map(P), at = (n) => (n in ix ? pose[ix[n]] : null);
  const sl = at("shoulder_l"), sr = at("shoulder_r"), torso = at("torso"), hl = at("hip_l"), hr = at("hip_r");
  let trunk = null;
  if (sl && sr && hl && hr) {
    trunk = [sl, sr, hr, hl];
  } else if (sl && sr && torso) { // hh8: a waist as far below the torso joint as two of it below the shoulders
    const sm = sl.map((x, k) => (x + sr[k]) / 2), w = sm.map((x, k) => x + 3 * (torso[k] - x));
    const half = sl.map((x, k) => 0.35 * (x - sr[k]));
    trunk = [sl, sr, w.map((x, k) => x - half[k]), w.map((x, k) => x + half[k])];
  }
  const out = { who, joints: q.map((p) => [p[0], p[1], p[2]]), trunk: null, head: null };
  g.lineCap = g.lineJoin = "round";
  if (trunk) {
    const t = trunk.map(P);
    g.fillStyle = colour + "55";
    g.strokeStyle = colour;
    g.lineWidth = Math.max(2, 10 / t[0][2]);
    g.beginPath();
    t.forEach((p, k) => (k ? g.lineTo(p[0], p[1]) : g.moveTo(p[0], p[1])));
    g.closePath();
    g.fill();
    g.stroke();
    out.trunk = t.map((p) => [p[0], p[1]]);
  }
  // limbs and the rest of the bones, far ones first; the bone into the head is the neck
  const segs = bones().filter(([a, b]) => q[a] && q[b]).map(([a, b]) => [a, b, (q[a][2] + q[b][2]) / 2]);
  segs.sort((x, y) => y[2] - x[2]);
  g.strokeStyle = colour;
  for (const [a, b, d] of segs) {
    g.lineWidth = Math.max(3, 18 / d);
    g.beginPath(); g.moveTo(q[a][0], q[a][1]); g.lineTo(q[b][0], q[b][1]); g.stroke();
  }
  const head = at("head");
  if (head) {
    const h = P(head), r = Math.max(6, f * 0.1 / h[2]);
    g.fillStyle = "#ffffff";
    g.beginPath(); g.arc(h[0], h[1], r, 0, 2 * Math.PI); g.fill();
    g.fillStyle = colour + "aa";
    g.strokeStyle = colour;
    g.lineWidth = Math.max(2, 8 / h[2]);
    g.beginPath(); g.arc(h[0], h[1], r, 0, 2 * Math.PI); g.fill(); g.stroke();
    out.head = [h[0], h[1], r];
  }
  // joint markers: white with the figure's colour around
  q.forEach((p, j) => {
    if (names[j] === "head") return;
    const r = Math.max(3.5, 22 / p[2]);
    g.fillStyle = "#ffffff";
    g.strokeStyle = colour;
    g.lineWidth = Math.max(2, r * 0.45);
    g.beginPath(); g.arc(p[0], p[1], r, 0, 2 * Math.PI); g.fill(); g.stroke();
  });
  return out;
}

function draw() {
  const cv = $("view"), g = cv.getContext("2d");
  const w = cv.width, h = cv.height;
  g.clearRect(0, 0, w, h);
  const P = projector(w, h), f = Math.min(w, h) * 1.25;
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
  const t = state.currentFrame;
  const figures = [[state.actor[t], ACTOR, "actor"], [state.reaction[t], REACTOR, "reactor"]].filter(([p]) => p);
  // shadows on the floor
  g.fillStyle = "rgba(0, 0, 0, 0.06)";
  for (const [pose] of figures)
    for (const p of pose) {
      const s = P([p[0], floorY, p[2]]);
      g.beginPath(); g.arc(s[0], s[1], 5, 0, 2 * Math.PI); g.fill();
    }
  // the farther figure first
  const depth = (pose) => pose.reduce((s, p) => s + P(p)[2], 0) / pose.length;
  figures.sort((a, b) => depth(b[0]) - depth(a[0]));
  state.screen = figures.map(([pose, colour, who]) => drawFigure(g, P, pose, colour, who, f));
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

/* The heatmap's layout on its canvas: the map, its frame axes (reaction
 * frame t down the left, actor frame s along the bottom, 1-based like the
 * frame counter) and a colour bar on the right. */
function attentionLayout(cv) {
  const left = 36, top = 8, right = 70, bottom = 42;
  const size = Math.min(cv.width - left - right, cv.height - top - bottom);
  return { heat: { x: left, y: top, w: size, h: size }, bar: { x: left + size + 12, y: top, w: 11, h: size } };
}

/* 1, T and two round numbers between, as 1-based frames. */
function frameTicks(T) {
  if (T <= 1) return [1];
  const step = [1, 2, 5, 10, 20, 25, 50, 100, 200, 250, 500, 1000].find((s) => T / s <= 4) || Math.ceil(T / 4);
  const ticks = [1];
  for (let k = step; k < T - step / 2; k += step) ticks.push(k);
  ticks.push(T);
  return ticks;
}

function drawAttention() {
  const cv = $("attention"), g = cv.getContext("2d");
  g.clearRect(0, 0, cv.width, cv.height);
  const A = state.attention, T = state.frames, L = attentionLayout(cv), H = L.heat, B = L.bar;
  state.heatRect = H;
  state.colorbarRect = B;
  // the frame of the map, always there
  g.strokeStyle = "#ced4da";
  g.lineWidth = 1;
  g.strokeRect(H.x - 0.5, H.y - 0.5, H.w + 1, H.h + 1);
  if (!A || !T) {
    state.attentionTicks = null;
    g.fillStyle = "#adb5bd";
    g.font = "13px system-ui, sans-serif";
    g.textAlign = "center";
    g.fillText(state.mode === "live" ? "waiting for frames…" : "no attention yet", H.x + H.w / 2, H.y + H.h / 2);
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
  g.drawImage(heat, H.x, H.y, H.w, H.h);
  // the current frame's row
  const rh = H.h / T, y = H.y + state.currentFrame * rh;
  g.strokeStyle = "#ff3b30";
  g.lineWidth = 2;
  g.strokeRect(H.x + 1, y - 1, H.w - 2, Math.max(2, rh) + 2);
  state.attentionRow = state.currentFrame;
  // frame axes: ticks at the centres of 1-based frames
  g.fillStyle = g.strokeStyle = "#495057";
  g.lineWidth = 1;
  g.font = "11px system-ui, sans-serif";
  const ticks = { x: [], y: [] };
  for (const k of frameTicks(T)) {
    const px = H.x + (k - 0.5) * H.w / T, py = H.y + (k - 0.5) * H.h / T;
    g.beginPath(); g.moveTo(px, H.y + H.h + 1); g.lineTo(px, H.y + H.h + 6); g.stroke();
    g.beginPath(); g.moveTo(H.x - 1, py); g.lineTo(H.x - 6, py); g.stroke();
    g.textAlign = "center";
    g.fillText(String(k), px, H.y + H.h + 17);
    g.textAlign = "right";
    g.fillText(String(k), H.x - 8, py + 4);
    ticks.x.push({ frame: k, px });
    ticks.y.push({ frame: k, px: py });
  }
  g.textAlign = "center";
  g.fillText("actor frame s", H.x + H.w / 2, H.y + H.h + 33);
  g.save();
  g.translate(9, H.y + H.h / 2);
  g.rotate(-Math.PI / 2);
  g.fillText("reaction frame t", 0, 0);
  g.restore();
  // the colour bar: the ramp bottom (1/n^2 and less) to top (1)
  for (let k = 0; k < B.h; k++) {
    const c = colour(1 - k / (B.h - 1));
    g.fillStyle = "rgb(" + c.join(",") + ")";
    g.fillRect(B.x, B.y + k, B.w, 1);
  }
  g.strokeStyle = "#495057";
  g.strokeRect(B.x - 0.5, B.y - 0.5, B.w + 1, B.h + 1);
  g.fillStyle = "#495057";
  g.textAlign = "left";
  // offline every row weighs T frames; live, row t weighs t + 1 (n)
  const n = A.every((r) => r && r.length === T) ? String(T) : "n";
  for (const [v, label] of [[1, "1"], [0.5, "1/" + n], [0, "≤1/" + n + "²"]]) {
    const py = B.y + (1 - v) * (B.h - 1);
    g.beginPath(); g.moveTo(B.x + B.w, py); g.lineTo(B.x + B.w + 4, py); g.stroke();
    g.fillText(label, B.x + B.w + 6, Math.min(B.y + B.h, Math.max(B.y + 9, py + 4)));
  }
  g.textAlign = "start";
  state.attentionTicks = ticks;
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
  box.prepend(classSummary());
}

/* The API's predicted class is the most probable of the real classes, while
 * the last label, "synthesized", is D_m's verdict that the reaction was
 * generated and often takes nearly all the mass: without this line the
 * highlighted bar can read 0.0% beside a full "synthesized" bar. */
function classSummary() {
  const n = state.labels.length - 1, p = state.probabilities;
  let real = 0;
  for (let k = 0; k < n; k++) real += p[k];
  const k = state.labels.indexOf(state.predicted);
  const div = document.createElement("div");
  div.id = "class-summary";
  div.className = "hint";
  const share = k < 0 || k >= n ? "not one of the real classes"
    : real > 0 ? (100 * p[k] / real).toFixed(1) + "% of the " + n + " real classes' mass" : "no mass on the real classes";
  div.textContent = "predicted: " + state.predicted + " (" + share + ")" +
    (p[n] > real ? " · D_m puts " + (100 * p[n]).toFixed(1) + "% on \"synthesized\": it tells this reaction from a recorded one" : "");
  return div;
}

/* ---- camera drag, wheel, keys ---------------------------------------------- */

function orbitControls() {
  const cv = $("view");
  let drag = null;
  cv.addEventListener("pointerdown", (e) => { drag = [e.clientX, e.clientY]; cv.setPointerCapture(e.pointerId); cv.classList.add("dragging"); });
  cv.addEventListener("pointermove", (e) => {
    if (!drag) return;
    state.cameraTouched = true;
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
    state.cameraTouched = true;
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

/* The reaction as a BVH file (the model's skeleton at the reaction's mean
 * bone lengths, rotations solved per bone: reactd-client.js's bvhFromPoses,
 * the same file `reactgan bvh export` writes). */
function saveBVH() {
  const m = currentModel();
  if (!m || !state.reaction.length) return;
  const text = bvhFromPoses(state.reaction, m.skeleton, { fps: m.fps });
  const a = document.createElement("a");
  a.href = URL.createObjectURL(new Blob([text], { type: "application/octet-stream" }));
  a.download = (state.inputName || "reaction").replace(/\.[^.]*$/, "").replace(/[^\w.-]+/g, "_") + "-" + m.name + ".bvh";
  document.body.appendChild(a);
  a.click();
  a.remove();
  setTimeout(() => URL.revokeObjectURL(a.href), 1000);
}

function dropTarget(el) {
  el.addEventListener("dragover", (e) => { e.preventDefault(); $("drop").classList.add("over"); });
  el.addEventListener("dragleave", (e) => { if (e.target === el) $("drop").classList.remove("over"); });
  el.addEventListener("drop", (e) => {
    e.preventDefault();
    $("drop").classList.remove("over");
    const f = e.dataTransfer && e.dataTransfer.files[0];
    if (!f) return;
    if (e.target && e.target.closest && e.target.closest("#start-box")) loadPartner(f);
    else loadFile(f);
  });
}

async function loadPartner(file) {
  try {
    const body = parseMotion(await file.text(), file.name);
    state.partnerStart = body.actor[0];
    state.start = "partner";
    state.startChosen = true;
    fillStarts();
    message("reactor start: the first frame of " + file.name, "info");
  } catch (e) {
    message(e.message, "error");
  }
}

async function init() {
  $("model").addEventListener("change", async (e) => {
    state.model = e.target.value;
    message("model " + state.model, "info"); // an error about the last model is gone
    fillExamples();
    try { await loadExample($("example").value); } catch (err) { message(err.message, "error"); }
  });
  $("example").addEventListener("change", async (e) => {
    if (!e.target.value) return; // the dropped file's own option
    try { await loadExample(e.target.value); } catch (err) { message(err.message, "error"); }
  });
  $("start").addEventListener("change", (e) => {
    state.start = e.target.value;
    state.startChosen = true;
    if (state.start === "partner" && !state.partnerStart) $("start-file").click();
  });
  $("start-file").addEventListener("change", (e) => { if (e.target.files[0]) loadPartner(e.target.files[0]); });
  $("seed-next").addEventListener("click", () => {
    let v;
    try { v = seedValue(); } catch (e) { message(e.message, "error"); return; }
    if (v === Number.MAX_SAFE_INTEGER) { message("sample: " + v + " is the last seed; choose a smaller one", "error"); return; }
    $("seed").value = String(v + 1);
    if (state.mode === "live") { stopLive(); live(); } else react();
  });
  $("save-bvh").addEventListener("click", saveBVH);
  $("react").addEventListener("click", react);
  $("live").addEventListener("click", live);
  $("play").addEventListener("click", () => play());
  $("scrub").addEventListener("input", (e) => { pause(); setFrame(+e.target.value); });
  $("speed").addEventListener("change", (e) => { state.speed = +e.target.value; });
  $("file").addEventListener("change", (e) => { if (e.target.files[0]) loadFile(e.target.files[0]); });
  dropTarget(document.body); // a file dropped anywhere on the page (on the start box: a partner)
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
window.viewer = { react, live, play, pause, setFrame, loadExample, parseMotion, facingStart, saveBVH };
init();
