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

  /** POST /v1/react.  opts: model, want (["classes", "attention"]), reactorStart. */
  react(actor, opts = {}) {
    const body = { actor };
    if (opts.model != null) body.model = opts.model;
    if (opts.want && opts.want.length) body.return = Array.from(opts.want);
    const rs = opts.reactorStart !== undefined ? opts.reactorStart : opts.reactor_start;
    if (rs != null) body.reactor_start = rs;
    return this.request("POST", "/v1/react", body);
  }

  /** The ws:// URL of /v1/stream (with ?api_key= when a key is set). */
  streamURL() {
    return this.url.replace(/^http/, "ws") + "/v1/stream" +
      (this.apiKey ? "?api_key=" + encodeURIComponent(this.apiKey) : "");
  }

  /** A started streaming session: opts model, want (["attention"]),
   * reactorStart, encoding ("json" or "f32").  Stream.ready is the ready message. */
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
 * people, opts.person 1 or 2).  opts.joints checks the joint count. */
export function parseMotion(text, opts = {}) {
  const name = opts.name || "motion";
  const t = String(text).replace(/^\ufeff/, "").trim();
  let body;
  if (t[0] === "{" || t[0] === "[") {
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
