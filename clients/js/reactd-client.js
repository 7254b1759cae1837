// reactd-client.js -- an ES-module client of reactd for browsers and Node:
// POST /v1/react and the other HTTP routes (fetch), the /v1/stream WebSocket
// session (proto/streaming.md), and the motion files the other clients read
// (JSON, CSV, the hh dataset's .txt lines, SBU's skeleton_pos.txt).  No
// dependencies; types in reactd-client.d.ts.
//
//   import { Client } from "reactd-client";          // or "/web/reactd-client.js" in reactd's page
//   const c = new Client({ url: "http://127.0.0.1:8080" });
//   const ex = await c.example("hh8", "waving", { frames: 40 });
//   const r = await c.react(ex.actor, { model: ex.model, want: ["classes"] });
//   const s = await c.stream({ model: "hh8-online", reactorStart: pose });
//   for (const p of ex.actor) (await s.step(p)).pose;
//   const summary = await s.end();
//
// A browser has fetch and WebSocket.  Node 20 has fetch but no WebSocket
// unless started with --experimental-websocket (Node 22 has one): pass a
// constructor, e.g. `new Client({ WebSocket: (await import("ws")).WebSocket })`.
// A browser cannot set headers on a WebSocket, so the API key goes as
// ?api_key=KEY on /v1/stream (the daemon accepts it there only).

export const VERSION = "0.1.0";
export const DEFAULT_URL = "http://127.0.0.1:8080";

/** An error answer of reactd: {"error": {"code", "type", "message"}}. */
export class ReactdError extends Error {
  constructor(status, type, message) {
    super(message);
    this.name = "ReactdError";
    this.status = status;
    this.type = type;
  }

  toString() { return `${this.name}: ${this.status} ${this.type}: ${this.message}`; }
}

/** The stream's WebSocket closed (code 1000 after a summary, 1008 limits, ...). */
export class StreamClosedError extends Error {
  constructor(code, reason) {
    super(`WebSocket closed: ${code}${reason ? " " + reason : ""}`);
    this.name = "StreamClosedError";
    this.code = code;
    this.reason = reason || "";
  }
}

function errorFrom(status, j, text) {
  if (j && j.error && typeof j.error === "object")
    return new ReactdError(j.error.code || status, j.error.type || "error", j.error.message || "");
  return new ReactdError(status, "http_error", String(text || "").trim().slice(0, 200));
}

function defaultURL() {
  const loc = globalThis.location;
  return loc && /^https?:$/.test(loc.protocol) ? loc.origin : DEFAULT_URL;
}

/** One reactd server.  Every method resolves to the decoded JSON answer or
 * rejects with a ReactdError (an error answer) or a TypeError (no connection). */
export class Client {
  constructor(opts = {}) {
    if (typeof opts === "string") opts = { url: opts };
    this.url = String(opts.url || defaultURL()).replace(/\/+$/, "");
    this.apiKey = opts.apiKey || null;
    this.timeoutMs = opts.timeoutMs || 120000;
    this._fetch = opts.fetch || (typeof globalThis.fetch === "function" ? globalThis.fetch.bind(globalThis) : null);
    this._WebSocket = opts.WebSocket || globalThis.WebSocket || null;
  }

  headers(extra) {
    const h = Object.assign({ Accept: "application/json" }, extra || {});
    if (this.apiKey) h.Authorization = "Bearer " + this.apiKey;
    return h;
  }

  async request(method, path, body) {
    if (!this._fetch) throw new TypeError("no fetch: pass { fetch } to the Client");
    const opts = { method, headers: this.headers() };
    if (body !== undefined) {
      opts.headers["Content-Type"] = "application/json";
      opts.body = JSON.stringify(body);
    }
    const abort = typeof AbortController === "function" ? new AbortController() : null;
    const timer = abort ? setTimeout(() => abort.abort(), this.timeoutMs) : null;
    if (abort) opts.signal = abort.signal;
    try {
      const r = await this._fetch(this.url + path, opts);
      const text = await r.text();
      let j = null;
      try { j = text ? JSON.parse(text) : null; } catch (e) { /* not JSON */ }
      if (!r.ok) throw errorFrom(r.status, j, text || r.statusText);
      return j;
    } finally {
      if (timer) clearTimeout(timer);
    }
  }

  async health() {
    try {
      return await this.request("GET", "/healthz");
    } catch (e) {
      if (e instanceof ReactdError && e.status === 503) return { status: "draining" };
      throw e;
    }
  }

  models() { return this.request("GET", "/v1/models"); }
  model(name) { return this.request("GET", "/v1/models/" + encodeURIComponent(name)); }
  examples() { return this.request("GET", "/v1/examples"); }

  example(skeleton, cls, opts = {}) {
    const q = [];
    if (opts.model != null) q.push("model=" + encodeURIComponent(opts.model));
    if (opts.frames != null) q.push("frames=" + encodeURIComponent(opts.frames));
    return this.request("GET", "/v1/examples/" + encodeURIComponent(skeleton) + "/" +
      encodeURIComponent(cls) + (q.length ? "?" + q.join("&") : ""));
  }

  /** POST /v1/react.  opts: model, want (["classes", "attention"]), reactorStart,
   * seed (a noise model's draw; 0, the default, is its mean reaction). */
  react(actor, opts = {}) {
    const body = { actor };
    if (opts.model != null) body.model = opts.model;
    if (opts.want && opts.want.length) body.return = Array.from(opts.want);
    const rs = opts.reactorStart !== undefined ? opts.reactorStart : opts.reactor_start;
    if (rs != null) body.reactor_start = rs;
    if (opts.seed != null) body.seed = opts.seed;
    return this.request("POST", "/v1/react", body);
  }

  /** The ws:// URL of /v1/stream (with ?api_key= when a key is set). */
  streamURL() {
    return this.url.replace(/^http/, "ws") + "/v1/stream" +
      (this.apiKey ? "?api_key=" + encodeURIComponent(this.apiKey) : "");
  }

  /** A started streaming session: opts model, want (["attention"]),
   * reactorStart, seed, encoding ("json" or "f32").  Stream.ready is the ready message. */
  async stream(opts = {}) {
    const s = await Stream.connect(this);
    try {
      await s.start(opts);
    } catch (e) {
      s.close();
      throw e;
    }
    return s;
  }
}

/** One session on GET /v1/stream.  Every message sent (start, a frame, end)
 * is answered by exactly one message (ready, reaction, summary, or an
 * error), in order: each call returns a promise of its answer. */
export class Stream {
  constructor(ws) {
    this.ws = ws;
    this.ready = null;
    this.encoding = "json";
    this.joints = 0;
    this.closed = null;   // {code, reason} once closed
    this._queue = [];     // {resolve, reject, binary}
    ws.binaryType = "arraybuffer";
    ws.onmessage = (ev) => this._answer(ev.data);
    ws.onclose = (ev) => {
      this.closed = { code: ev.code, reason: ev.reason || "" };
      const q = this._queue.splice(0);
      for (const p of q) p.reject(new StreamClosedError(ev.code, ev.reason));
    };
  }

  /** Open the WebSocket of a Client (no start message yet). */
  static connect(client) {
    const WS = client._WebSocket;
    if (!WS)
      return Promise.reject(new TypeError("no WebSocket: pass { WebSocket } to the Client " +
        "(on Node 20, the ws package's, or run node --experimental-websocket)"));
    return new Promise((resolve, reject) => {
      let ws;
      try {
        ws = new WS(client.streamURL());
      } catch (e) {
        reject(e);
        return;
      }
      let opened = false;
      ws.onopen = () => { opened = true; resolve(new Stream(ws)); };
      ws.onerror = async () => {
        if (opened) return;
        opened = true; // settle once
        // a WebSocket's error says nothing of why: a plain GET of the same
        // route gets the daemon's JSON refusal (401, 403, 404; a bare GET
        // without the upgrade headers is 400, which says nothing more)
        let err = new Error("WebSocket: the connection to " + client.url + "/v1/stream failed");
        try {
          await client.request("GET", "/v1/stream");
        } catch (e) {
          if (e instanceof ReactdError && e.status !== 400) err = e;
        }
        reject(err);
      };
    });
  }

  _send(data, binary) {
    if (this.closed) return Promise.reject(new StreamClosedError(this.closed.code, this.closed.reason));
    return new Promise((resolve, reject) => {
      this._queue.push({ resolve, reject, binary });
      try {
        this.ws.send(data);
      } catch (e) {
        this._queue.pop();
        reject(e);
      }
    });
  }

  _answer(data) {
    const p = this._queue.shift();
    if (typeof data !== "string") {
      const bytes = ArrayBuffer.isView(data) ? data : new Uint8Array(data);
      const dv = new DataView(bytes.buffer, bytes.byteOffset, bytes.byteLength);
      const pose = [];
      for (let i = 0; i + 12 <= dv.byteLength; i += 12)
        pose.push([dv.getFloat32(i, true), dv.getFloat32(i + 4, true), dv.getFloat32(i + 8, true)]);
      if (p) p.resolve(pose);
      return;
    }
    let m;
    try { m = JSON.parse(data); } catch (e) { m = { type: "error", error: { code: 0, type: "protocol_error", message: "not JSON: " + data.slice(0, 80) } }; }
    if (this.onmessage) this.onmessage(m);
    if (!p) return; // nothing asked for it (the daemon's shutdown error)
    if (m.type === "error") {
      const e = m.error || {};
      p.reject(new ReactdError(e.code || 0, e.type || "error", e.message || ""));
    } else {
      p.resolve(m);
    }
  }

  /** The start message; resolves to the ready message. */
  async start(opts = {}) {
    const msg = { type: "start" };
    if (opts.model != null) msg.model = opts.model;
    if (opts.want && opts.want.length) msg.return = Array.from(opts.want);
    const rs = opts.reactorStart !== undefined ? opts.reactorStart : opts.reactor_start;
    if (rs != null) msg.reactor_start = rs;
    if (opts.seed != null) msg.seed = opts.seed;
    if (opts.encoding && opts.encoding !== "json") msg.encoding = opts.encoding;
    const ready = await this._send(JSON.stringify(msg));
    this.ready = ready;
    this.encoding = ready.encoding || "json";
    this.joints = ready.joints || 0;
    return ready;
  }

  /** One actor pose (J [x, y, z]); resolves to the reaction message
   * {type, t, pose, attention?} (json encoding) or to the reactor's pose
   * [[x, y, z], ...] (f32 encoding). */
  step(pose) {
    if (this.encoding === "f32") {
      const n = pose.length * 3, buf = new ArrayBuffer(4 * n), dv = new DataView(buf);
      pose.forEach((j, k) => { for (let c = 0; c < 3; c++) dv.setFloat32(4 * (3 * k + c), +j[c], true); });
      return this._send(buf, true);
    }
    return this._send(JSON.stringify({ type: "frame", pose }));
  }

  /** One actor pose; resolves to the reactor's pose whatever the encoding. */
  async stepPose(pose) {
    const m = await this.step(pose);
    return Array.isArray(m) ? m : m.pose;
  }

  /** Resolves to the summary {type, frames, classes, realism}; the daemon then closes. */
  end() { return this._send(JSON.stringify({ type: "end" })); }

  close(code = 1000) {
    if (this.closed) return;
    try { this.ws.close(code); } catch (e) { /* closed already */ }
  }
}

/* ---- motion files ---------------------------------------------------------------- */

const NUMBER = /^[+-]?(\d+\.?\d*|\.\d+)([eE][+-]?\d+)?$/;
const SBU_JOINTS = 15;

/** SBU's normalized image coordinates to metres, y up: the dataset's own
 * conversion to millimetres (X = 1280 - 2560 x, Y = 960 - 1920 y,
 * Z = z 10000 / 7.8125), as reactgan's loader does. */
function sbuMetres(x, y, z) {
  return [(1280 - 2560 * x) * 0.001, (960 - 1920 * y) * 0.001, z * (10000 / 7.8125) * 0.001];
}

/** A request body ({actor, ...}) from the text of a motion file, told apart
 * by content: JSON (a request body, an answer's "reaction" or a list of
 * frames); CSV, J*3 numbers a line (separated by commas, semicolons, tabs
 * or spaces; a header line skipped; metres, or opts.units "mm"); the hh
 * dataset's lines "<dt> <J> x0 y0 z0 ..." in millimetres; SBU's
 * skeleton_pos.txt lines (a frame number and 15 joints of each of two
 * people, opts.person 1 or 2); a BVH (starting with HIERARCHY), its joints
 * mapped onto opts.skeleton (default hh8; a model's skeleton object from
 * /v1/models works) in metres, resampled to opts.fps (default 30).
 * opts.joints checks the joint count. */
export function parseMotion(text, opts = {}) {
  const name = opts.name || "motion";
  const t = String(text).replace(/^\ufeff/, "").trim();
  let body;
  if (/^HIERARCHY\s/.test(t)) { // a BVH, mapped onto opts.skeleton at opts.fps
    const b = parseBVH(String(text), name); // untrimmed: its line numbers
    body = { actor: bvhToPoses(b, opts.skeleton || "hh8", { units: opts.units && opts.units in BVH_UNITS ? opts.units : undefined, fps: opts.fps }) };
  } else if (t[0] === "{" || t[0] === "[") {
    let j;
    try { j = JSON.parse(t); } catch (e) { throw new Error(name + ": not valid JSON: " + e.message); }
    if (Array.isArray(j)) body = { actor: j };
    else if (j && Array.isArray(j.actor)) body = j;
    else if (j && Array.isArray(j.reaction)) body = { actor: j.reaction };
    else throw new Error(name + ": expected a request body with \"actor\", or a list of frames");
  } else {
    body = { actor: parseNumbers(t, name, opts) };
  }
  const J = opts.joints;
  if (J && body.actor.length && body.actor[0].length !== J)
    throw new Error(name + ": " + body.actor[0].length + " joints a frame, the model has " + J);
  return body;
}

function parseNumbers(t, name, opts) {
  const units = opts.units || "m", person = opts.person || 1;
  if (units !== "m" && units !== "mm") throw new Error("units: expected m or mm, got " + units);
  if (person !== 1 && person !== 2) throw new Error("person: expected 1 or 2, got " + person);
  const rows = [];
  t.split(/\r?\n|\r/).forEach((line, i) => {
    const s = line.trim();
    if (!s || s[0] === "#") return;
    const fields = s.split(/[,;\s]+/).filter((f) => f);
    const bad = fields.find((f) => !NUMBER.test(f));
    if (bad !== undefined) {
      if (!rows.length && !fields.some((f) => NUMBER.test(f))) return; // a header line
      throw new Error(name + ":" + (i + 1) + ": not a number: " + JSON.stringify(bad.slice(0, 40)));
    }
    rows.push([i + 1, fields.map(Number)]);
  });
  if (!rows.length) throw new Error(name + ": no frames");
  const [n0, v0] = rows[0], nv = v0.length;
  let kind;
  if (nv % 3 === 0) kind = "csv";
  else if (nv % 3 === 2 && nv >= 5 && v0[1] === (nv - 2) / 3) kind = "hh";
  else if (nv === 1 + 2 * 3 * SBU_JOINTS) kind = "sbu";
  else throw new Error(name + ":" + n0 + ": " + nv + " values: expected J*3 (CSV x0,y0,z0,...), " +
    "<dt> <J> and J*3 millimetres (the hh dataset's lines), or a frame number and 2 x 15 x 3 (SBU skeleton_pos.txt)");
  const scale = kind === "hh" || units === "mm" ? 0.001 : 1;
  return rows.map(([n, v]) => {
    if (v.length !== nv) throw new Error(name + ":" + n + ": " + v.length + " values, expected " + nv + " (as line " + n0 + ")");
    if (v.some((x) => !isFinite(x))) throw new Error(name + ":" + n + ": not a finite number");
    let xyz;
    if (kind === "hh") {
      if (v[1] !== v0[1]) throw new Error(name + ":" + n + ": joint count " + v[1] + ", expected " + v0[1]);
      xyz = v.slice(2);
    } else if (kind === "sbu") {
      const off = 1 + 3 * SBU_JOINTS * (person - 1);
      xyz = [];
      for (let j = 0; j < SBU_JOINTS; j++) xyz.push(...sbuMetres(v[off + 3 * j], v[off + 3 * j + 1], v[off + 3 * j + 2]));
    } else {
      xyz = v;
    }
    const pose = [];
    for (let k = 0; k < xyz.length; k += 3) pose.push([xyz[k] * scale, xyz[k + 1] * scale, xyz[k + 2] * scale]);
    return pose;
  });
}

/** Frames as CSV: one frame a line, x0,y0,z0,x1,... */
export function toCSV(frames) {
  return frames.map((p) => p.map((j) => j.join(",")).join(",")).join("\n") + "\n";
}

/* ---- BVH (the rules of model/data/bvh.h, in JavaScript) ---------------------------------
 * parseBVH reads a BVH file's text (one ROOT, JOINTs, End Sites, OFFSET,
 * CHANNELS of Xposition..Zrotation in any order, MOTION); bvhToPoses maps
 * its joints onto a skeleton of the model (hh8, sbu15, or any whose joint
 * names the file has) in metres, y up, resampled to the model's frame rate;
 * bvhFromPoses writes poses as a BVH on the skeleton's hierarchy, rotations
 * solved per bone.  reactgan's `bvh` command writes the same files. */

export const SKELETONS = {
  hh8: { name: "hh8", joints: ["torso", "head", "shoulder_l", "shoulder_r", "elbow_l", "elbow_r", "hand_l", "hand_r"],
    bones: [[0, 1], [0, 2], [0, 3], [2, 4], [4, 6], [3, 5], [5, 7]], root: 0, facing: [2, 3] },
  sbu15: { name: "sbu15", joints: ["head", "neck", "torso", "shoulder_l", "elbow_l", "hand_l", "shoulder_r", "elbow_r",
    "hand_r", "hip_l", "knee_l", "foot_l", "hip_r", "knee_r", "foot_r"],
  bones: [[0, 1], [1, 2], [1, 3], [3, 4], [4, 5], [1, 6], [6, 7], [7, 8], [2, 9], [9, 10], [10, 11], [2, 12], [12, 13], [13, 14]],
  root: 2, facing: [3, 6] },
};
export const BVH_UNITS = { m: 1, cm: 100, mm: 1000, in: 1 / 0.0254, cmu: 0.45 / 0.0254 };
const BVH_CHANNELS = ["xposition", "yposition", "zposition", "xrotation", "yrotation", "zrotation"];
const BVH_CHANNEL_NAMES = ["Xposition", "Yposition", "Zposition", "Xrotation", "Yrotation", "Zrotation"];
const BVH_MAX_VALUE = 1e7;
const LANDMARKS = {
  hips: ["hips", "hip", "pelvis"],
  neck: ["neck", "neck1"],
  head: ["head"],
  shoulder_l: ["leftarm", "leftupperarm", "leftuparm", "upperarml", "lupperarm", "lshldr", "larm"],
  elbow_l: ["leftforearm", "leftlowerarm", "leftlowarm", "forearml", "lowerarml", "lforearm", "leftelbow", "lelbow"],
  hand_l: ["lefthand", "handl", "lhand", "leftwrist", "lwrist"],
  hip_l: ["leftupleg", "leftupperleg", "leftthigh", "thighl", "upperlegl", "lthigh", "lefthip", "lhip"],
  knee_l: ["leftleg", "leftlowerleg", "leftlowleg", "shinl", "lowerlegl", "lshin", "leftshin", "leftknee", "lknee", "calfl"],
  foot_l: ["leftfoot", "footl", "lfoot", "leftankle", "lankle"],
  shoulder_r: ["rightarm", "rightupperarm", "rightuparm", "upperarmr", "rupperarm", "rshldr", "rarm"],
  elbow_r: ["rightforearm", "rightlowerarm", "rightlowarm", "forearmr", "lowerarmr", "rforearm", "rightelbow", "relbow"],
  hand_r: ["righthand", "handr", "rhand", "rightwrist", "rwrist"],
  hip_r: ["rightupleg", "rightupperleg", "rightthigh", "thighr", "upperlegr", "rthigh", "righthip", "rhip"],
  knee_r: ["rightleg", "rightlowerleg", "rightlowleg", "shinr", "lowerlegr", "rshin", "rightshin", "rightknee", "rknee", "calfr"],
  foot_r: ["rightfoot", "footr", "rfoot", "rightankle", "rankle"],
};
// a nominal adult: metres, T-pose, facing +z, left +x, y up (model/data/bvh.c's)
const NOMINAL = {
  head: [0, 1.66, 0], neck: [0, 1.45, 0], shoulder_l: [0.14, 1.45, 0], shoulder_r: [-0.14, 1.45, 0],
  elbow_l: [0.43, 1.45, 0], elbow_r: [-0.43, 1.45, 0], hand_l: [0.67, 1.45, 0], hand_r: [-0.67, 1.45, 0],
  hip_l: [0.105, 0.95, 0], hip_r: [-0.105, 0.95, 0], knee_l: [0.105, 0.52, 0], knee_r: [-0.105, 0.52, 0],
  foot_l: [0.105, 0.08, 0], foot_r: [-0.105, 0.08, 0],
};

function skeletonOf(s) {
  if (s && typeof s === "object") return s;
  const k = s || "hh8";
  if (!SKELETONS[k]) throw new Error("skeleton " + JSON.stringify(k) + ": expected hh8 or sbu15 (or a model's skeleton from GET /v1/models/NAME)");
  return SKELETONS[k];
}

/** Parse a BVH file's text: {joints: [{name, parent, offset, channels,
 * first, end}], channels, frameTime, motion: [frames][channels]}.  Errors
 * are "name:line: what", the words of reactgan's reader. */
export function parseBVH(text, name = "bvh") {
  const src = String(text).replace(/^\ufeff/, "");
  const toks = [], lines = [];
  const re = /\S+/g;
  let m, line = 1, pos = 0;
  while ((m = re.exec(src))) {
    for (let k = src.indexOf("\n", pos); k >= 0 && k < m.index; k = src.indexOf("\n", k + 1)) line++;
    pos = m.index;
    toks.push(m[0]);
    lines.push(line);
  }
  for (let k = src.indexOf("\n", pos); k >= 0; k = src.indexOf("\n", k + 1)) line++;
  const lastLine = line;
  let i = 0;
  const fail = (msg, at = i) => new Error(name + ":" + (at < lines.length ? lines[at] : lastLine) + ": " + msg);
  const show = (k) => (k >= toks.length ? "the end of the file" : JSON.stringify(toks[k].slice(0, 24)));
  const word = () => (i < toks.length ? toks[i++] : (i++, ""));
  const expect = (w) => { if (word() !== w) throw fail("expected " + w + ", got " + show(i - 1), i - 1); };
  const number = (what) => {
    const w = word();
    if (!NUMBER.test(w)) throw fail(what + ": expected a number, got " + show(i - 1), i - 1);
    const v = Number(w);
    if (!(Math.abs(v) <= BVH_MAX_VALUE)) throw fail(what + ": " + show(i - 1) + " is out of range (|x| <= 1e+07)", i - 1);
    return v;
  };
  const b = { joints: [], channels: 0, frameTime: 0, motion: [] };
  if (word() !== "HIERARCHY") throw fail("expected HIERARCHY, got " + show(i - 1) + " (not a BVH file?)", i - 1);
  if (word() !== "ROOT") throw fail("expected ROOT, got " + show(i - 1), i - 1);
  const joint = (parent, kind) => {
    const nm = word();
    if (!nm || nm === "{") throw fail(kind + ": expected a name, got " + show(i - 1), i - 1);
    if (new TextEncoder().encode(nm).length >= 64) throw fail(kind + " " + show(i - 1) + ": the name is 64 bytes or more", i - 1);
    if (/[\u0000-\u001f\u007f]/.test(nm)) throw fail(kind + " " + show(i - 1) + ": a control character in the name", i - 1);
    if (b.joints.length >= 256) throw fail(kind + ": more than 256 joints", i - 1);
    const j = { name: nm, parent, offset: null, channels: [], first: b.channels, end: null };
    b.joints.push(j);
    expect("{");
    if (word() !== "OFFSET") throw fail(kind + " " + nm + ": expected OFFSET, got " + show(i - 1), i - 1);
    j.offset = [number("OFFSET"), number("OFFSET"), number("OFFSET")];
    if (toks[i] === "CHANNELS") {
      i++;
      const at = i, w = word();
      if (!/^\d{1,10}$/.test(w)) throw fail("CHANNELS: expected a count, got " + show(at), at);
      if (+w > 6) throw fail("CHANNELS: " + +w + " channels, expected 0..6", at);
      for (let k = 0; k < +w; k++) {
        const c = BVH_CHANNELS.indexOf(word().toLowerCase());
        if (c < 0) throw fail("CHANNELS of " + nm + ": " + show(i - 1) + " is not a channel (Xposition, ..., Zrotation)", i - 1);
        if (j.channels.includes(c)) throw fail("CHANNELS of " + nm + ": " + BVH_CHANNEL_NAMES[c] + " given twice", i - 1);
        j.channels.push(c);
      }
      j.first = b.channels;
      b.channels += j.channels.length;
    }
  };
  joint(-1, "ROOT");
  const stack = [0];
  while (stack.length) {
    const w = word(), top = b.joints[stack[stack.length - 1]];
    if (w === "JOINT") {
      joint(stack[stack.length - 1], "JOINT");
      stack.push(b.joints.length - 1);
    } else if (w === "End") {
      const at = i - 1;
      expect("Site");
      if (top.end) throw fail("End Site: " + top.name + " has one already", at);
      expect("{");
      expect("OFFSET");
      top.end = [number("End Site OFFSET"), number("End Site OFFSET"), number("End Site OFFSET")];
      expect("}");
    } else if (w === "}") {
      stack.pop();
    } else {
      throw fail("in " + top.name + ": expected JOINT, End Site or }, got " + show(i - 1), i - 1);
    }
  }
  let w = word();
  if (w === "ROOT") throw fail("a second ROOT: one skeleton a file is read", i - 1);
  if (w !== "MOTION") throw fail("expected MOTION after the hierarchy, got " + show(i - 1), i - 1);
  if (!b.channels) throw fail("no joint has CHANNELS: nothing moves", i - 1);
  w = word();
  if (w === "Frames") expect(":");
  else if (w !== "Frames:") throw fail("expected Frames:, got " + show(i - 1), i - 1);
  const fat = i, fw = word();
  if (!/^\d{1,10}$/.test(fw)) throw fail("Frames: expected a count, got " + show(fat), fat);
  const frames = +fw;
  if (word() !== "Frame") throw fail("expected Frame Time:, got " + show(i - 1), i - 1);
  w = word();
  if (w === "Time") expect(":");
  else if (w !== "Time:") throw fail("expected Frame Time:, got Frame " + show(i - 1), i - 1);
  b.frameTime = number("Frame Time");
  if (!(b.frameTime > 0 && b.frameTime <= 10)) throw fail("Frame Time: " + b.frameTime + " seconds, expected more than 0 and at most 10", i - 1);
  const n = b.channels;
  if (toks.length - i < frames * n) {
    const got = toks.length - i;
    throw fail("the file ends in frame " + Math.floor(got / n) + " of " + frames + " (after " + got + " values of " + frames * n + ")", toks.length);
  }
  const owner = [];
  for (const j of b.joints) for (const c of j.channels) owner.push(j.name + " " + BVH_CHANNEL_NAMES[c]);
  for (let f = 0; f < frames; f++) {
    const row = new Array(n);
    for (let c = 0; c < n; c++) {
      const v = word();
      if (!NUMBER.test(v)) throw fail("frame " + f + ", " + owner[c] + ": expected a number, got " + show(i - 1), i - 1);
      row[c] = Number(v);
      if (!(Math.abs(row[c]) <= BVH_MAX_VALUE)) throw fail("frame " + f + ", " + owner[c] + ": " + show(i - 1) + " is out of range", i - 1);
    }
    b.motion.push(row);
  }
  if (i < toks.length) throw fail(show(i) + " after the " + frames + " frames that Frames: gives", i);
  return b;
}

const I3 = () => [[1, 0, 0], [0, 1, 0], [0, 0, 1]];
function axisMat(axis, deg) {
  const c = Math.cos(deg * Math.PI / 180), s = Math.sin(deg * Math.PI / 180), m = I3();
  const a = (axis + 1) % 3, b = (axis + 2) % 3;
  m[a][a] = c; m[a][b] = -s; m[b][a] = s; m[b][b] = c;
  return m;
}
const mm = (a, b) => a.map((r) => [0, 1, 2].map((j) => r[0] * b[0][j] + r[1] * b[1][j] + r[2] * b[2][j]));
const mv = (m, v) => m.map((r) => r[0] * v[0] + r[1] * v[1] + r[2] * v[2]);
const mtv = (m, v) => [0, 1, 2].map((i) => m[0][i] * v[0] + m[1][i] * v[1] + m[2][i] * v[2]);
const cross = (a, b) => [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]];
const dot = (a, b) => a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
const dist = (a, b) => Math.hypot(a[0] - b[0], a[1] - b[1], a[2] - b[2]);
const unit = (v) => { const n = Math.hypot(v[0], v[1], v[2]); return n > 1e-9 ? v.map((x) => x / n) : null; };

/** Joint and End Site positions (file units) of a frame, -1 the rest pose. */
export function bvhFK(b, frame) {
  const v = frame >= 0 ? b.motion[frame] : null, pos = [], rot = [], end = [];
  for (const j of b.joints) {
    let r = I3();
    const t = j.offset.slice();
    if (v) j.channels.forEach((c, k) => {
      const x = v[j.first + k];
      if (c < 3) t[c] = x; else r = mm(r, axisMat(c - 3, x));
    });
    if (j.parent < 0) { pos.push(t); rot.push(r); } else {
      const d = mv(rot[j.parent], t), pp = pos[j.parent];
      pos.push([pp[0] + d[0], pp[1] + d[1], pp[2] + d[2]]);
      rot.push(mm(rot[j.parent], r));
    }
  }
  b.joints.forEach((j, k) => {
    const d = j.end ? mv(rot[k], j.end) : [0, 0, 0];
    end.push([pos[k][0] + d[0], pos[k][1] + d[1], pos[k][2] + d[2]]);
  });
  return { pos, end };
}

const normName = (s) => s.split(":").pop().replace(/[_.\- ]/g, "").toLowerCase();

/** For each skeleton joint, [[BVH joint, weight, its End Site?], ...]: the joint map of model/data/bvh.h. */
export function bvhMap(b, skeleton) {
  const sk = skeletonOf(skeleton), lm = {};
  b.joints.forEach((j, idx) => {
    const n = normName(j.name);
    for (const [key, names] of Object.entries(LANDMARKS)) if (!(key in lm) && names.includes(n)) lm[key] = idx;
  });
  return sk.joints.map((name) => {
    const exact = b.joints.findIndex((j) => j.name === name);
    if (exact >= 0) return [[exact, 1, false]];
    if (name === "head" && "head" in lm) {
      const h = lm.head, kid = b.joints.findIndex((j) => j.parent === h);
      if (b.joints[h].end) return [[h, 0.5, false], [h, 0.5, true]];
      return kid >= 0 ? [[h, 0.5, false], [kid, 0.5, false]] : [[h, 1, false]];
    }
    if (name === "neck" && !("neck" in lm) && "shoulder_l" in lm && "shoulder_r" in lm)
      return [[lm.shoulder_l, 0.5, false], [lm.shoulder_r, 0.5, false]];
    if (name === "torso") {
      if (!("shoulder_l" in lm) || !("shoulder_r" in lm))
        throw new Error("skeleton " + sk.name + ": joint torso needs both shoulders; the BVH has no LeftArm/RightArm (or their other names)");
      const f = sk.name === "hh8" ? 0.3 : 0.5;
      const e = [[lm.shoulder_l, (1 - f) / 2, false], [lm.shoulder_r, (1 - f) / 2, false]];
      if ("hip_l" in lm && "hip_r" in lm) e.push([lm.hip_l, f / 2, false], [lm.hip_r, f / 2, false]);
      else e.push([lm.hips !== undefined ? lm.hips : 0, f, false]);
      return e;
    }
    if (name in lm) return [[lm[name], 1, false]];
    if (name in LANDMARKS) throw new Error("skeleton " + sk.name + ": joint " + name + ": the BVH has none of " + LANDMARKS[name].slice(0, 4).join(", "));
    throw new Error("skeleton " + sk.name + ": joint " + name + ": no BVH joint of that name, and not a joint the map knows");
  });
}

const applyMap = (map, { pos, end }) => map.map((src) => [0, 1, 2].map((k) =>
  src.reduce((s, [j, w, e]) => s + w * (e ? end : pos)[j][k], 0)));

function nominalOf(sk, name) {
  if (name === "torso") { const f = sk.name === "hh8" ? 0.3 : 0.5; return [0, 1.45 + f * (0.95 - 1.45), 0]; }
  return NOMINAL[name] || null;
}

/** m, cm, mm, in or cmu, told from the skeleton's bones in the rest pose against a nominal adult's. */
export function bvhDetectUnits(b, skeleton) {
  const sk = skeletonOf(skeleton), q = applyMap(bvhMap(b, sk), bvhFK(b, -1));
  let file = 0, nom = 0;
  for (const [a, c] of sk.bones) {
    const na = nominalOf(sk, sk.joints[a]), nc = nominalOf(sk, sk.joints[c]);
    if (!na || !nc) continue;
    file += dist(q[a], q[c]);
    nom += dist(na, nc);
  }
  if (!(nom > 0)) throw new Error("cannot tell the units: skeleton " + sk.name + " has no bone the nominal adult knows (give the units)");
  const r = file / nom;
  let best = null, bd = Infinity;
  for (const [u, v] of Object.entries(BVH_UNITS)) { const d = Math.abs(Math.log(r / v)); if (d < bd) { bd = d; best = u; } }
  if (!(r > 0) || bd > Math.log(1.4))
    throw new Error("cannot tell the units: the skeleton's bones sum to " + file.toPrecision(4) + " file units, " +
      r.toPrecision(4) + " units a metre of a nominal adult's (give the units)");
  return best;
}

/** The skeleton's poses (metres) from a parsed BVH: opts.units (default:
 * told from the bones), opts.fps (default 30; 0 keeps the file's frames). */
export function bvhToPoses(b, skeleton, opts = {}) {
  const sk = skeletonOf(skeleton);
  if (!b.motion.length) throw new Error("the BVH has no frames");
  const map = bvhMap(b, sk), u = opts.units || bvhDetectUnits(b, sk);
  if (!(u in BVH_UNITS)) throw new Error("units: expected one of " + Object.keys(BVH_UNITS).join(", ") + ", got " + u);
  const scale = 1 / BVH_UNITS[u], fps = opts.fps === undefined ? 30 : opts.fps, F = b.motion.length;
  const n = fps > 0 ? Math.floor((F - 1) * b.frameTime * fps + 1e-3) + 1 : F;
  if (opts.maxFrames && n > opts.maxFrames) throw new Error(n + " frames at " + fps + " fps, more than the limit of " + opts.maxFrames);
  const cache = new Map(), at = (i) => {
    if (!cache.has(i)) { if (cache.size > 2) cache.clear(); cache.set(i, applyMap(map, bvhFK(b, i))); }
    return cache.get(i);
  };
  const out = [];
  for (let t = 0; t < n; t++) {
    const s = fps > 0 ? t / fps / b.frameTime : t;
    let i0 = Math.floor(s + 1e-9), f = 0;
    if (i0 >= F - 1) i0 = F - 1; else f = s - i0 > 1e-9 ? s - i0 : 0;
    const qa = at(i0), qb = f > 0 ? at(i0 + 1) : qa;
    out.push(qa.map((p, j) => p.map((x, k) => (x + f * (qb[j][k] - x)) * scale)));
  }
  return out;
}

function swing(u, v) {
  const c = dot(u, v), k = cross(u, v), s = Math.hypot(k[0], k[1], k[2]);
  if (s < 1e-12) {
    if (c > 0) return I3();
    const a = [0, 1, 2].reduce((m, x) => (Math.abs(u[x]) < Math.abs(u[m]) ? x : m), 0), e = [0, 0, 0];
    e[a] = 1;
    const kk = unit(cross(u, e)) || [1, 0, 0];
    return [0, 1, 2].map((r) => [0, 1, 2].map((q) => 2 * kk[r] * kk[q] - (r === q ? 1 : 0)));
  }
  const n = k.map((x) => x / s), K = [[0, -n[2], n[1]], [n[2], 0, -n[0]], [-n[1], n[0], 0]], K2 = mm(K, K);
  return [0, 1, 2].map((r) => [0, 1, 2].map((q) => (r === q ? 1 : 0) + s * K[r][q] + (1 - c) * K2[r][q]));
}

function frameOf(a, b) {
  const d = dot(a, b), e2 = unit([0, 1, 2].map((i) => b[i] - d * a[i]));
  if (!e2) return null;
  const e3 = cross(a, e2);
  return [0, 1, 2].map((i) => [a[i], e2[i], e3[i]]);
}

function eulerZXY(R, prev) {
  const x = Math.asin(Math.max(-1, Math.min(1, R[2][1])));
  let y, z;
  if (Math.abs(Math.cos(x)) > 1e-9) { y = Math.atan2(-R[2][0], R[2][2]); z = Math.atan2(-R[0][1], R[1][1]); } else { y = 0; z = Math.atan2(R[1][0], R[0][0]); }
  const d = 180 / Math.PI, cands = [[z * d, x * d, y * d], [z * d + 180, 180 - x * d, y * d + 180]];
  let best = Infinity, out = cands[0];
  cands.forEach((c, ci) => {
    const M = mm(mm(axisMat(2, c[0]), axisMat(0, c[1])), axisMat(1, c[2]));
    if (ci && Math.max(...[0, 1, 2].flatMap((i) => [0, 1, 2].map((j) => Math.abs(M[i][j] - R[i][j])))) > 1e-9) return;
    const a = c.map((v, k) => (prev ? v + 360 * Math.round((prev[k] - v) / 360) : v > 180 ? v - 360 : v));
    const dd = a.reduce((s, v, k) => s + Math.abs(v - (prev ? prev[k] : 0)), 0);
    if (dd < best) { best = dd; out = a; }
  });
  return out;
}

/** A BVH (text) of poses [T][J][3] in metres on a skeleton ("hh8", "sbu15"
 * or a model's from GET /v1/models/NAME): opts.fps (30), opts.units ("cm"),
 * opts.boneLengths (metres, the skeleton's bone order; default each bone's
 * mean), opts.stretch (position channels that keep each frame's lengths). */
export function bvhFromPoses(frames, skeleton, opts = {}) {
  const sk = skeletonOf(skeleton), names = sk.joints, bones = sk.bones, root = sk.root || 0, J = names.length;
  const fps = opts.fps || 30, U = BVH_UNITS[opts.units || "cm"], stretch = !!opts.stretch;
  if (!U) throw new Error("units: expected one of " + Object.keys(BVH_UNITS).join(", ") + ", got " + opts.units);
  if (!frames.length) throw new Error("no frames");
  if (bones.length !== J - 1) throw new Error("skeleton " + sk.name + ": " + J + " joints and " + bones.length + " bones, not a tree");
  frames.forEach((p, t) => { if (p.length !== J) throw new Error("frame " + t + ": " + p.length + " joints, the skeleton has " + J); });
  const par = new Map([[root, [-1, -1]]]), order = [root];
  for (let q = 0; q < order.length; q++) {
    const a = order[q];
    bones.forEach(([x, y], k) => {
      if (a !== x && a !== y) return;
      const c = x === a ? y : x;
      if (par.get(a)[0] === c && par.get(a)[1] === k) return;
      if (par.has(c)) throw new Error("skeleton " + sk.name + ": bones form a cycle at " + names[c]);
      par.set(c, [a, k]);
      order.push(c);
    });
  }
  if (order.length !== J) throw new Error("skeleton " + sk.name + ": not every joint is reachable from the root");
  const lens = bones.map(([a, c], k) => {
    const g = opts.boneLengths && opts.boneLengths[k] > 0 ? opts.boneLengths[k]
      : frames.reduce((s, p) => s + dist(p[a], p[c]), 0) / frames.length;
    if (!(g > 1e-6)) throw new Error("bone " + names[a] + "-" + names[c] + " has no length");
    return g;
  });
  const restDir = (a, c) => {
    const na = nominalOf(sk, names[a]), nc = nominalOf(sk, names[c]);
    return (na && nc && unit([0, 1, 2].map((i) => nc[i] - na[i]))) || [0, 1, 0];
  };
  const nodes = [], nodeOf = new Map(), stack = [[root, -1, false]];
  while (stack.length) {
    let [j, pn, via] = stack.pop();
    if (via) { nodes.push({ joint: par.get(j)[0], child: j, parent: pn, branch: true }); pn = nodes.length - 1; }
    const kids = order.filter((c) => c !== root && par.get(c)[0] === j).sort((p, q) => par.get(p)[1] - par.get(q)[1]);
    nodeOf.set(j, nodes.length);
    nodes.push({ joint: j, child: kids.length ? kids[0] : -1, parent: pn, branch: false });
    const me = nodes.length - 1;
    for (let k = kids.length - 1; k >= 0; k--) stack.push([kids[k], me, k > 0]);
  }
  let first = 0;
  for (const n of nodes) {
    const j = n.joint;
    n.name = n.branch ? names[j] + "_to_" + names[n.child] : names[j];
    n.offset = n.branch || par.get(j)[0] < 0 ? [0, 0, 0] : restDir(par.get(j)[0], j).map((x) => x * lens[par.get(j)[1]] * U);
    n.six = n.parent < 0 || (stretch && !n.branch);
    n.first = first;
    first += n.six ? 6 : 3;
  }
  for (const n of nodes) if (n.child >= 0) n.aim = unit(nodes[nodeOf.get(n.child)].offset) || [0, 1, 0];
  const f6 = (v) => v.toFixed(6), out = ["HIERARCHY"];
  const emit = (i, depth) => {
    const n = nodes[i], ind = " ".repeat(depth);
    out.push(ind + (n.parent < 0 ? "ROOT " : "JOINT ") + n.name, ind + "{", ind + " OFFSET " + n.offset.map(f6).join(" "),
      ind + (n.six ? " CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation" : " CHANNELS 3 Zrotation Xrotation Yrotation"));
    nodes.forEach((m, k) => { if (m.parent === i) emit(k, depth + 1); });
    if (n.child < 0) {
      const j = n.joint, e = restDir(par.get(j)[0], j).map((x) => x * 0.4 * lens[par.get(j)[1]] * U);
      out.push(ind + " End Site", ind + " {", ind + "  OFFSET " + e.map(f6).join(" "), ind + " }");
    }
    out.push(ind + "}");
  };
  emit(0, 0);
  out.push("MOTION", "Frames: " + frames.length, "Frame Time: " + Number((1 / fps).toPrecision(10)));
  const [fl, fr] = sk.facing || [0, 1], nl = nominalOf(sk, names[fl]), nr = nominalOf(sk, names[fr]);
  const faceRest = (nl && nr && unit([0, 1, 2].map((i) => nl[i] - nr[i]))) || [1, 0, 0];
  let prev = null;
  for (const p of frames) {
    const G = [], vals = [];
    nodes.forEach((n, i) => {
      const Gp = n.parent >= 0 ? G[n.parent] : I3();
      let R = I3();
      if (n.child >= 0) {
        const d = unit([0, 1, 2].map((k) => p[n.child][k] - p[n.joint][k]));
        if (d) {
          const w = mtv(Gp, d);
          R = null;
          if (i === 0) {
            const f = unit([0, 1, 2].map((k) => p[fl][k] - p[fr][k]));
            const Fr = f && frameOf(n.aim, faceRest), Ft = f && frameOf(w, f);
            if (Fr && Ft) R = [0, 1, 2].map((a) => [0, 1, 2].map((c) => Ft[a][0] * Fr[c][0] + Ft[a][1] * Fr[c][1] + Ft[a][2] * Fr[c][2]));
          }
          if (!R) R = swing(n.aim, w);
        }
      }
      G.push(mm(Gp, R));
      const pv = prev ? prev.slice(n.first, n.first + (n.six ? 6 : 3)) : null;
      if (i === 0) {
        vals.push(...p[n.joint].map((x) => x * U), ...eulerZXY(R, pv && pv.slice(3)));
      } else if (n.six) {
        const L = dist(p[n.joint], p[par.get(n.joint)[0]]);
        vals.push(...(unit(n.offset) || [0, 1, 0]).map((x) => x * L * U), ...eulerZXY(R, pv && pv.slice(3)));
      } else {
        vals.push(...eulerZXY(R, pv));
      }
    });
    prev = vals;
    out.push(vals.map(f6).join(" "));
  }
  return out.join("\n") + "\n";
}
