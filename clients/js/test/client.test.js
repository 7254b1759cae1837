// The JavaScript client against a live reactd, with Node's test runner:
//
//   REACTD_URL=http://127.0.0.1:PORT node --test test/client.test.js
//
// tests/clients/test_js_client.py starts the daemons (the three small test
// models) and runs this.  Optional: REACTD_KEYED_URL and REACTD_KEY (a daemon
// with --api-key), REACTD_DATA (../shared/data, the real dataset files).
// The WebSocket is the ws package's and, when this Node has one (Node 22, or
// Node 20 with --experimental-websocket), the global one.
import { test, describe, before } from "node:test";
import assert from "node:assert/strict";
import { readFileSync, existsSync } from "node:fs";
import { spawnSync } from "node:child_process";
import { join, dirname } from "node:path";
import { fileURLToPath } from "node:url";
import { WebSocket as WsWebSocket } from "ws";
import * as rc from "../reactd-client.js";

const { Client, ReactdError, StreamClosedError, parseMotion, toCSV } = rc;
const HERE = dirname(fileURLToPath(import.meta.url));
const URL_ = process.env.REACTD_URL;
assert.ok(URL_, "REACTD_URL is not set (tests/clients/test_js_client.py sets it)");

const maxdiff = (a, b) => {
  let m = 0;
  a.forEach((p, t) => p.forEach((j, k) => j.forEach((x, c) => { m = Math.max(m, Math.abs(x - b[t][k][c])); })));
  return m;
};

test("health, models, examples", async () => {
  const c = new Client({ url: URL_ });
  assert.deepEqual(await c.health(), { status: "ok" });
  const m = await c.models();
  assert.equal(m.default, "hh8");
  assert.deepEqual(m.models.map((x) => x.name), ["hh8", "hh8-online", "sbu15-synth"]);
  assert.equal((await c.model("hh8-online")).start, "seeded");
  const ex = await c.examples();
  assert.equal(ex.examples.length, 12);
  const b = await c.example("hh8", "waving", { model: "hh8-online", frames: 9 });
  assert.equal(b.actor.length, 9);
  assert.equal(b.reactor_start.length, 8);
  await assert.rejects(c.model("nope"), (e) => e instanceof ReactdError && e.status === 404 &&
    e.type === "not_found" && e.message === 'model: unknown model "nope"');
  await assert.rejects(c.example("hh8", "dancing"), (e) => e.status === 404);
});

test("react is the raw POST /v1/react", async () => {
  const c = new Client(URL_);
  const b = await c.example("hh8", "rocket", { model: "hh8-online", frames: 20 });
  const r = await c.react(b.actor, { model: "hh8-online", want: ["classes", "attention"], reactorStart: b.reactor_start });
  const raw = await (await fetch(URL_ + "/v1/react", {
    method: "POST", headers: { "Content-Type": "application/json" },
    body: JSON.stringify({ model: "hh8-online", actor: b.actor, reactor_start: b.reactor_start, return: ["classes", "attention"] }),
  })).json();
  assert.deepEqual(r, raw);
  assert.equal(r.attention.length, 20);
  await assert.rejects(c.react(b.actor, { model: "hh8-online" }), (e) =>
    e instanceof ReactdError && e.status === 400 && e.message.startsWith("reactor_start: required by this model"));
  await assert.rejects(new Client("http://127.0.0.1:9").health(), TypeError); // no server
});

test("seed: sent on react and in the stream's start message", async () => {
  // the test daemons' models have no noise input, which ignores a seed
  // (docs/api.md): what is checked is what the client sends, through a
  // fetch and a WebSocket that record it, to the real daemon
  const bodies = [], sent = [];
  const recFetch = (url, init) => { if (init && init.body) bodies.push(JSON.parse(init.body)); return fetch(url, init); };
  class RecWS extends WsWebSocket { send(d) { sent.push(d); super.send(d); } }
  const c = new Client({ url: URL_, fetch: recFetch, WebSocket: RecWS });
  const b = await c.example("hh8", "waving", { frames: 6 });
  const r7 = await c.react(b.actor, { model: "hh8", seed: 7 });
  assert.equal(bodies.at(-1).seed, 7);
  const r = await c.react(b.actor, { model: "hh8" });
  assert.equal("seed" in bodies.at(-1), false);
  assert.deepEqual(r7.reaction, r.reaction);
  const s = await c.stream({ model: "hh8", seed: 9 });
  assert.equal(JSON.parse(sent[0]).seed, 9);
  assert.equal(s.ready.type, "ready");
  s.close();
  const s2 = await c.stream({ model: "hh8" });
  assert.equal("seed" in JSON.parse(sent.at(-1)), false);
  s2.close();
  await assert.rejects(c.react(b.actor, { model: "hh8", seed: -1 }), (e) =>
    e instanceof ReactdError && e.status === 400 && /seed/.test(e.message));
});

test("no WebSocket: a TypeError that says what to pass", async (t) => {
  const c = new Client({ url: URL_ });
  c._WebSocket = null;
  await assert.rejects(c.stream(), (e) => e instanceof TypeError && /pass \{ WebSocket \}/.test(e.message));
});

const impls = [["ws package", WsWebSocket]];
if (typeof globalThis.WebSocket === "function") impls.push(["global WebSocket", globalThis.WebSocket]);

for (const [label, WS] of impls) {
  describe("stream with the " + label, () => {
    let c, b, off;
    before(async () => {
      c = new Client({ url: URL_, WebSocket: WS });
      b = await c.example("hh8", "waving", { model: "hh8-online", frames: 12 });
      off = await c.react(b.actor, { model: "hh8-online", reactorStart: b.reactor_start });
    });

    test("json frames with attention are the causal model's offline reaction", async () => {
      const s = await c.stream({ model: "hh8-online", want: ["attention"], reactorStart: b.reactor_start });
      assert.equal(s.ready.type, "ready");
      assert.equal(s.ready.joints, 8);
      assert.match(s.ready.session, /^[0-9a-f]{16}$/);
      const answers = [];
      for (const p of b.actor) answers.push(await s.step(p));
      assert.deepEqual(answers.map((a) => a.t), [...Array(12).keys()]);
      assert.ok(answers.every((a) => a.attention.length === a.t + 1));
      assert.ok(maxdiff(answers.map((a) => a.pose), off.reaction) < 1e-4);
      const summary = await s.end();
      assert.equal(summary.type, "summary");
      assert.equal(summary.frames, 12);
      assert.equal(summary.classes.labels.at(-1), "synthesized");
      await assert.rejects(s.step(b.actor[0]), StreamClosedError); // closed with 1000 after the summary
      assert.equal(s.closed.code, 1000);
    });

    test("f32 binary frames", async () => {
      const s = await c.stream({ model: "hh8-online", reactorStart: b.reactor_start, encoding: "f32" });
      assert.equal(s.encoding, "f32");
      const poses = [];
      for (const p of b.actor.slice(0, 4)) poses.push(await s.step(p));
      assert.equal(poses[0].length, 8);
      assert.ok(maxdiff(poses, off.reaction.slice(0, 4)) < 1e-4);
      assert.equal((await s.stepPose(b.actor[4])).length, 8);
      assert.equal((await s.end()).frames, 5);
    });

    test("pipelined frames are answered in order", async () => {
      const s = await c.stream({ model: "hh8-online", reactorStart: b.reactor_start });
      const answers = await Promise.all(b.actor.map((p) => s.step(p)));
      assert.deepEqual(answers.map((a) => a.t), [...Array(12).keys()]);
      assert.ok(maxdiff(answers.map((a) => a.pose), off.reaction) < 1e-4);
      await s.end();
    });

    test("errors: refused start, a bad frame leaves the session as it was", async () => {
      await assert.rejects(c.stream({ model: "hh8-online" }), (e) =>
        e instanceof ReactdError && e.status === 400 && e.message === "reactor_start: required by this model");
      await assert.rejects(c.stream({ model: "nope" }), (e) => e.status === 404);
      const s = await c.stream({ model: "hh8" });
      await assert.rejects(s.step([[0, 1.1, 0]]), (e) => e.status === 400 && e.message === "pose: expected 8 joints, got 1");
      assert.equal((await s.step(b.actor[0])).t, 0);
      s.close();
    });
  });
}

test("API key: HTTP header and ?api_key= on the stream", { skip: !process.env.REACTD_KEYED_URL }, async () => {
  const url = process.env.REACTD_KEYED_URL, key = process.env.REACTD_KEY;
  await assert.rejects(new Client(url).models(), (e) => e.status === 401);
  const c = new Client({ url, apiKey: key, WebSocket: WsWebSocket });
  assert.equal((await c.models()).default, "hh8");
  assert.match(c.streamURL(), /\/v1\/stream\?api_key=/);
  const b = await c.example("hh8", "waving", { frames: 3 });
  const s = await c.stream({});
  for (const p of b.actor) await s.step(p);
  assert.equal((await s.end()).frames, 3);
  // refused at the handshake: the probe tells why
  await assert.rejects(new Client({ url, WebSocket: WsWebSocket }).stream(), (e) =>
    e instanceof ReactdError && e.status === 401);
});

/* ---- motion files ---------------------------------------------------------------- */

test("parseMotion: JSON, CSV variants, units", () => {
  const frames = [[[0.1, 1.2, 0.3], [0.4, 1.5, -0.6]], [[0.2, 1.25, 0.3], [0.45, 1.5, -0.6]]];
  const flat = frames.map((f) => f.flat());
  assert.deepEqual(parseMotion(JSON.stringify(frames)).actor, frames);
  assert.deepEqual(parseMotion(JSON.stringify({ actor: frames, model: "m" })).model, "m");
  assert.deepEqual(parseMotion(JSON.stringify({ reaction: frames })).actor, frames);
  assert.deepEqual(parseMotion(toCSV(frames)).actor, frames);
  for (const text of [
    "x0,y0,z0,x1,y1,z1\n" + flat.map((r) => r.join(",")).join("\n"),
    flat.map((r) => r.join(";")).join("\r\n"),
    "\ufeff" + flat.map((r) => r.join("\t")).join("\n"),
    "# comment\n\n" + flat.map((r) => r.join(" ")).join("\n") + "\n",
  ]) assert.ok(maxdiff(parseMotion(text).actor, frames) < 1e-12, JSON.stringify(text));
  const mm = flat.map((r) => r.map((x) => 1000 * x).join(",")).join("\n");
  assert.ok(maxdiff(parseMotion(mm, { units: "mm" }).actor, frames) < 1e-12);
  for (const [text, msg] of [["1,2,3\n1,x,3", 'm.csv:2: not a number: "x"'], ["1,2,3,4", "m.csv:1: 4 values: expected J*3"],
    ["# nothing", "m.csv: no frames"], ["1,2,3\n1,2", "m.csv:2: 2 values, expected 3 (as line 1)"],
    ["1,2,3", "m.csv: 1 joints a frame, the model has 8"], ["{\"x\":1}", "m.csv: expected a request body"]])
    assert.throws(() => parseMotion(text, { name: "m.csv", joints: 8 }), (e) => e.message.startsWith(msg), msg);
});

test("parseMotion: the hh dataset's lines (millimetres) and SBU's skeleton_pos.txt", () => {
  const line = (dt, pose) => dt + " 8 " + pose.flat().map((x) => x * 1000).join(" ");
  const pose = [...Array(8).keys()].map((k) => [0.1 * k, 1 + 0.05 * k, 2 - 0.1 * k]);
  const body = parseMotion([line(0.03, pose), line(0.033, pose)].join("\n"));
  assert.equal(body.actor.length, 2);
  assert.ok(maxdiff(body.actor, [pose, pose]) < 1e-12);
  assert.throws(() => parseMotion(line(0.03, pose) + "\n0.03 7 " + "1 ".repeat(24)), /:2: joint count 7, expected 8/);
  const v = [566, ...[...Array(90).keys()].map((i) => (i % 3 === 2 ? 2 : 0.01 * (i % 50)))];
  const s1 = parseMotion(v.join(","), { joints: 15 }).actor, s2 = parseMotion(v.join(","), { person: 2 }).actor;
  assert.equal(s1[0].length, 15);
  assert.ok(Math.abs(s1[0][0][0] - (1280 - 2560 * v[1]) / 1000) < 1e-12);
  assert.ok(Math.abs(s2[0][0][1] - (960 - 1920 * v[47]) / 1000) < 1e-12);
  assert.ok(Math.abs(s2[0][0][2] - v[48] * 10000 / 7.8125 / 1000) < 1e-12);
});

test("the real dataset files of ../shared/data", { skip: !process.env.REACTD_DATA }, async () => {
  const hh = join(process.env.REACTD_DATA, "hh", "shaking", "pair_2_rec_1_user_1.txt");
  const sbu = join(process.env.REACTD_DATA, "sbu-sample", "skeleton_pos.txt");
  assert.ok(existsSync(hh) && existsSync(sbu), process.env.REACTD_DATA + " lacks the files");
  const a = parseMotion(readFileSync(hh, "utf8"), { name: hh, joints: 8 }).actor;
  assert.ok(a.length > 100);
  assert.ok(a[0][1][1] - a[0][0][1] > 0.1 && a[0][1][1] - a[0][0][1] < 0.8, "head above torso, metres");
  const start = parseMotion(readFileSync(hh.replace("user_1", "user_2"), "utf8")).actor[0];
  const c = new Client(URL_);
  assert.equal((await c.react(a.slice(0, 50), { model: "hh8-online", reactorStart: start })).frames, 50);
  const s = parseMotion(readFileSync(sbu, "utf8"), { joints: 15 }).actor;
  assert.equal((await c.react(s, { model: "sbu15-synth" })).frames, s.length);
});

/* ---- BVH ---------------------------------------------------------------------------- */

const REPO = join(HERE, "..", "..", "..");
const REACTGAN = join(REPO, "build", "reactgan");
const FIX = join(REPO, "tests", "fixtures", "bvh");
const reactgan = (args, input) => {
  const p = spawnSync(REACTGAN, args.map(String), { input, encoding: "utf8", timeout: 60000 });
  assert.equal(p.status, 0, p.stderr);
  return p.stdout;
};

test("BVH: a CMU-named and a Mixamo-named take map as reactgan maps them", () => {
  for (const [file, sk, units] of [["cmu_wave.bvh", "hh8", "cmu"], ["mixamo_wave.bvh", "sbu15", "cm"]]) {
    const text = readFileSync(join(FIX, file), "utf8"), b = rc.parseBVH(text, file);
    assert.equal(rc.bvhDetectUnits(b, sk), units);
    for (const fps of [30, 0]) {
      const ours = rc.bvhToPoses(b, sk, { fps });
      const theirs = JSON.parse(reactgan(["bvh", "import", join(FIX, file), "--skeleton", sk, "--fps", fps, "-o", "-"])).actor;
      assert.equal(ours.length, theirs.length);
      assert.ok(maxdiff(ours, theirs) < 1e-6, file + " at " + fps + " fps: " + maxdiff(ours, theirs));
    }
    const body = parseMotion(text, { name: file, skeleton: sk, joints: sk === "hh8" ? 8 : 15 });
    assert.deepEqual(body.actor, rc.bvhToPoses(b, sk));
  }
});

test("BVH: broken files say file:line as reactgan does", () => {
  for (const [text, want] of [
    ["HIERARCHY\nROOT r\n{\nOFFSET 0 0\n}", 't.bvh:5: OFFSET: expected a number, got "}"'],
    ["HIERARCHY\nROOT r\n{\nOFFSET 0 0 0\nCHANNELS 7", "t.bvh:5: CHANNELS: 7 channels, expected 0..6"],
    ["HIERARCHY\nROOT r\n{\n  OFFSET 0 0 0\n  CHANNELS 3 Xrotation Yrotation Zrotation\n}\nMOTION\nFrames: 2\nFrame Time: 0.1\n0 0 0\n0 0 zz\n",
      't.bvh:11: frame 1, r Zrotation: expected a number, got "zz"'],
    ["\n\nHIERARCHY\nROOT r\n{\nOFFSET 0 0 0\n}\nMOTION", "t.bvh:8: no joint has CHANNELS"],
  ]) {
    assert.throws(() => parseMotion(text, { name: "t.bvh" }), (e) => e.message.includes(want), want);
    const p = spawnSync(REACTGAN, ["bvh", "map", "-"], { input: text, encoding: "utf8" });
    assert.equal(p.status, 1);
    assert.ok(p.stderr.includes(want.replace("t.bvh", "stdin")), p.stderr);
  }
});

test("BVH: bvhFromPoses writes reactgan's file, and stretch keeps every frame", () => {
  const actor = rc.bvhToPoses(rc.parseBVH(readFileSync(join(FIX, "mixamo_wave.bvh"), "utf8")), "hh8");
  const ours = rc.bvhFromPoses(actor, "hh8");
  const theirs = reactgan(["bvh", "export", "-", "-o", "-"], JSON.stringify({ actor }));
  const a = ours.split(/\s+/), b = theirs.split(/\s+/);
  assert.equal(a.length, b.length);
  a.forEach((w, k) => assert.ok(w === b[k] || Math.abs(Number(w) - Number(b[k])) < 1e-3, w + " vs " + b[k]));
  const grown = actor.map((p, t) => p.map((j, k) => (k >= 6 ? j.map((x, c) => x + 0.001 * t * (x - p[k - 2][c])) : j)));
  const back = JSON.parse(reactgan(["bvh", "import", "-", "--units", "cm", "--fps", "0", "-o", "-"],
    rc.bvhFromPoses(grown, "hh8", { stretch: true }))).actor;
  assert.ok(maxdiff(back, grown) < 1e-5, "stretch " + maxdiff(back, grown));
  // the skeleton of a model from /v1/models works as a built-in one does
  assert.throws(() => rc.bvhFromPoses(actor, "ntu25"), /expected hh8 or sbu15/);
});

test("BVH: a take onto the skeleton /v1/models gives, reacted to", async () => {
  const c = new Client(URL_);
  const m = await c.model("sbu15-synth");
  const actor = parseMotion(readFileSync(join(FIX, "cmu_wave.bvh"), "utf8"), { skeleton: m.skeleton, fps: m.fps, joints: m.joints }).actor;
  assert.equal(actor.length, Math.floor(1 * m.fps) + 1); // 1 s at the model's rate (SBU's 15 fps)
  const r = await c.react(actor, { model: "sbu15-synth" });
  assert.equal(r.reaction[0].length, 15);
});

/* ---- the package ------------------------------------------------------------------- */

test("the .d.ts declares every export, and the versions agree", () => {
  const dts = readFileSync(join(HERE, "..", "reactd-client.d.ts"), "utf8");
  const declared = new Set([...dts.matchAll(/^export declare (?:const|class|function) (\w+)/gm)].map((m) => m[1]));
  assert.deepEqual([...declared].sort(), Object.keys(rc).sort());
  const pkg = JSON.parse(readFileSync(join(HERE, "..", "package.json"), "utf8"));
  assert.equal(rc.VERSION, pkg.version);
  assert.deepEqual(Object.keys(pkg.dependencies || {}), []); // no runtime dependencies
  assert.equal(pkg.type, "module");
});
