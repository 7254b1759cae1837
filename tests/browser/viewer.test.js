// viewer.test.js -- the web viewer (clients/web) in headless Chromium, driven
// by playwright-core, against a live reactd:
//
//     node tests/browser/viewer.test.js http://127.0.0.1:PORT [ARTIFACT_DIR]
//
// tests/browser/run.sh starts the daemon and runs this.  Prints "ok - NAME" /
// "not ok - NAME" per test and a last line "N passed, M failed".
"use strict";
const fs = require("fs");
const path = require("path");
const { chromium } = require("playwright-core");

const BASE = (process.argv[2] || "http://127.0.0.1:8080").replace(/\/$/, "");
const ART = process.argv[3] || path.join(__dirname, "..", "..", "build", "artifacts");
const CHROMIUM = process.env.CHROMIUM || "/usr/bin/chromium";
const ACTOR = [0x1f, 0x77, 0xb4], REACTOR = [0xd6, 0x27, 0x28];

let passed = 0, failed = 0;
const consoleErrors = [];

function assert(cond, msg) { if (!cond) throw new Error(msg); }
function close(a, b, eps, what) {
  assert(Math.abs(a - b) <= eps, `${what}: ${a} vs ${b}`);
}

async function test(name, fn) {
  try {
    await fn();
    passed++;
    console.log(`ok - ${name}`);
  } catch (e) {
    failed++;
    console.log(`not ok - ${name}\n    ${String(e && e.stack || e).split("\n").slice(0, 4).join("\n    ")}`);
  }
}

async function api(p, body) {
  const r = await fetch(BASE + p, body === undefined ? {} :
    { method: "POST", headers: { "Content-Type": "application/json" }, body: JSON.stringify(body) });
  return { status: r.status, json: await r.json().catch(() => null) };
}

// Pixels of the canvas #id close to an RGB colour.
async function colourCount(page, id, rgb, tol = 40) {
  return page.evaluate(([id, rgb, tol]) => {
    const c = document.getElementById(id), d = c.getContext("2d").getImageData(0, 0, c.width, c.height).data;
    let n = 0;
    for (let i = 0; i < d.length; i += 4)
      if (d[i + 3] > 200 && Math.abs(d[i] - rgb[0]) < tol && Math.abs(d[i + 1] - rgb[1]) < tol && Math.abs(d[i + 2] - rgb[2]) < tol) n++;
    return n;
  }, [id, rgb, tol]);
}

// A real drop of a file on an element (a DataTransfer with a File, as a
// browser builds one when a file is dragged from the desktop).
async function dropFile(page, selector, name, text) {
  const dt = await page.evaluateHandle(([name, text]) => {
    const dt = new DataTransfer();
    dt.items.add(new File([text], name, { type: "" }));
    return dt;
  }, [name, text]);
  await page.dispatchEvent(selector, "drop", { dataTransfer: dt });
}

const REPO = path.join(__dirname, "..", "..");
function reactgan(args, input) {
  const p = require("child_process").spawnSync(path.join(REPO, "build", "reactgan"), args.map(String),
    { input, encoding: "utf8", timeout: 60000 });
  if (p.status !== 0) throw new Error("reactgan " + args.join(" ") + ": " + p.stderr);
  return p.stdout;
}
const maxdiff = (a, b) => Math.max(...a.flatMap((p, t) => p.flatMap((j, k) => j.map((x, c) => Math.abs(x - b[t][k][c])))));

// The screen path (px) of both figures' hands over frames 0..frames-1,
// drawn frame by frame as playback draws them; and a function that reads
// the hands' positions on screen now.
async function handPaths(page, frames) {
  const ix = await page.evaluate(() => {
    const j = viewerState.models.find((m) => m.name === viewerState.model).skeleton.joints;
    return [j.indexOf("hand_l"), j.indexOf("hand_r")];
  });
  const hands = () => page.evaluate((ix) => Object.fromEntries(viewerState.screen.map((f) =>
    [f.who, ix.map((j) => f.joints[j].slice(0, 2))])), ix);
  const path = { actor: 0, reactor: 0 };
  let prev = null;
  for (let t = 0; t < frames; t++) {
    await page.evaluate((t) => viewer.setFrame(t), t);
    const h = await hands();
    if (prev)
      for (const who of ["actor", "reactor"])
        for (let k = 0; k < 2; k++)
          path[who] += Math.hypot(h[who][k][0] - prev[who][k][0], h[who][k][1] - prev[who][k][1]);
    prev = h;
  }
  return { hands, path };
}

async function shot(page, name) {
  fs.mkdirSync(ART, { recursive: true });
  await page.screenshot({ path: path.join(ART, `viewer-${name}.png`) });
}

(async () => {
  let browser;
  try {
    browser = await chromium.launch({
      executablePath: CHROMIUM,
      args: ["--headless", "--no-sandbox", "--disable-gpu", "--disable-background-networking",
             "--disable-component-update", "--disable-sync", "--no-first-run"],
    });
  } catch (e) {
    console.log(`not ok - launch ${CHROMIUM}\n    ${e.message.split("\n")[0]}`);
    console.log("0 passed, 1 failed");
    process.exit(1);
  }
  const page = await browser.newPage({ viewport: { width: 1400, height: 820 } });
  const outside = [];
  page.on("console", (m) => { if (m.type() === "error") consoleErrors.push(m.text()); });
  page.on("pageerror", (e) => consoleErrors.push("pageerror: " + e.message));
  const modules = [];
  page.on("request", (r) => { if (r.url().endsWith(".js")) modules.push(r.url()); });
  page.on("request", (r) => { if (!r.url().startsWith(BASE) && !r.url().startsWith(BASE.replace("http", "ws")) && !r.url().startsWith("data:")) outside.push(r.url()); });

  const models = (await api("/v1/models")).json;
  const streaming = (await fetch(BASE + "/v1/stream")).status !== 404;

  await test("the page loads with no console errors and nothing from outside", async () => {
    const r = await page.goto(BASE + "/");
    assert(r.status() === 200, `GET / -> ${r.status()}`);
    await page.waitForFunction(() => window.viewerState && window.viewerState.ready, null, { timeout: 15000 });
    assert(consoleErrors.length === 0, "console errors: " + consoleErrors.join(" | "));
    assert(outside.length === 0, "requests outside reactd: " + outside.join(", "));
    await shot(page, "loaded");
  });

  await test("lists the models of /v1/models and the examples of the default one", async () => {
    const names = await page.$$eval("#model option", (o) => o.map((x) => x.value));
    assert(JSON.stringify(names) === JSON.stringify(models.models.map((m) => m.name)), "models: " + names);
    assert(await page.inputValue("#model") === models.default, "default model not selected");
    const ex = (await api("/v1/examples")).json.examples.filter((e) => e.models.includes(models.default));
    const urls = await page.$$eval("#example option", (o) => o.map((x) => x.value));
    assert(JSON.stringify(urls) === JSON.stringify(ex.map((e) => e.url)), "examples: " + urls);
    const st = await page.evaluate(() => viewerState);
    assert(st.frames === ex[0].frames && st.actor.length === ex[0].frames, `frames ${st.frames} vs ${ex[0].frames}`);
  });

  let direct, st;
  await test("React: the reaction, attention and classes are those of a direct /v1/react call", async () => {
    await page.selectOption("#example", { index: 1 });
    await page.waitForFunction(() => viewerState.example && viewerState.example.includes("/shaking"));
    await page.click("#react");
    await page.waitForFunction(() => viewerState.reactCount === 1, null, { timeout: 20000 });
    st = await page.evaluate(() => viewerState);
    const body = (await api(st.example + "?model=" + st.model)).json;
    const r = await api("/v1/react", { model: body.model, actor: body.actor, return: ["classes", "attention"] });
    assert(r.status === 200, "direct call " + r.status);
    direct = r.json;
    assert(JSON.stringify(st.reaction) === JSON.stringify(direct.reaction), "reaction differs");
    assert(JSON.stringify(st.attention) === JSON.stringify(direct.attention), "attention differs");
    assert(JSON.stringify(st.probabilities) === JSON.stringify(direct.classes.probabilities), "probabilities differ");
    assert(st.predicted === direct.classes.predicted, "predicted differs");
  });

  // What a game developer sees first: the reactor's hands move on screen
  // while the reaction plays, about as far as the actor's do (the shipped
  // models of the first round extended an arm and froze: their hands moved
  // a fifth as far as a real reactor's).
  await test("during playback the reactor's hands move on screen, as the actor's do", async () => {
    const { hands, path } = await handPaths(page, st.frames);
    console.log(`  the reactor's hands travel ${path.reactor.toFixed(0)} px, the actor's ${path.actor.toFixed(0)} px`);
    assert(path.reactor > 0.5 * path.actor,
      `the reactor's hands travel ${path.reactor.toFixed(0)} px, the actor's ${path.actor.toFixed(0)} px`);
    // and playback itself advances the frames and moves them
    await page.evaluate(() => { viewer.setFrame(0); viewer.play(true); });
    const seen = [];
    for (let i = 0; i < 12; i++) {
      await page.waitForTimeout(120);
      seen.push({ frame: await page.evaluate(() => viewerState.currentFrame), h: await hands() });
    }
    await page.evaluate(() => viewer.pause());
    const frames = new Set(seen.map((s) => s.frame));
    assert(frames.size >= 4, `playback showed ${frames.size} distinct frames`);
    let moved = 0;
    for (let i = 1; i < seen.length; i++)
      for (let k = 0; k < 2; k++)
        moved += Math.hypot(seen[i].h.reactor[k][0] - seen[i - 1].h.reactor[k][0], seen[i].h.reactor[k][1] - seen[i - 1].h.reactor[k][1]);
    assert(moved > 10, `the reactor's hands moved ${moved.toFixed(1)} px during playback`);
    console.log(`    hands' paths over the example: reactor ${path.reactor.toFixed(0)} px, actor ${path.actor.toFixed(0)} px`);
  });

  await test("the canvas shows both figures: actor blue and reactor red pixels", async () => {
    await page.evaluate(() => { viewer.pause(); viewer.setFrame(5); });
    const a = await colourCount(page, "view", ACTOR), b = await colourCount(page, "view", REACTOR);
    assert(a > 150, `actor pixels: ${a}`);
    assert(b > 150, `reactor pixels: ${b}`);
    await shot(page, "offline");
  });

  // Each figure drawn as a person: a head above a trunk from the shoulders
  // down, the shoulders apart on screen (the default camera does not see
  // a figure edge-on), the two figures apart, a marker at every joint.
  async function checkPeople(label) {
    const s = await page.evaluate(() => ({ screen: viewerState.screen, joints: viewerState.models
      .find((m) => m.name === viewerState.model).skeleton.joints }));
    assert(s.screen.length === 2, `${label}: ${s.screen.length} figures drawn`);
    const ix = Object.fromEntries(s.joints.map((n, i) => [n, i]));
    const boxes = [];
    for (const f of s.screen) {
      assert(f.head && f.trunk && f.trunk.length === 4, `${label} ${f.who}: head ${!!f.head}, trunk ${f.trunk && f.trunk.length}`);
      const sl = f.joints[ix.shoulder_l], sr = f.joints[ix.shoulder_r];
      const waistY = (f.trunk[2][1] + f.trunk[3][1]) / 2, shoulderY = (sl[1] + sr[1]) / 2;
      assert(f.head[1] < shoulderY && shoulderY < waistY, `${label} ${f.who}: head ${f.head[1]}, shoulders ${shoulderY}, waist ${waistY} (y down)`);
      const width = Math.hypot(sl[0] - sr[0], sl[1] - sr[1]), height = waistY - f.head[1];
      // 0.2: a reactor who turns 15-20 degrees towards the actor's hand (the
      // retrained hh8 does, as the recorded reactors do) narrows its shoulders
      // to about 0.3 of its height from this camera; edge-on is below 0.1
      assert(width > 0.2 * height, `${label} ${f.who}: shoulders ${width.toFixed(1)} px apart for a ${height.toFixed(1)} px body: edge-on`);
      const area = Math.abs(f.trunk.reduce((a, p, k) => { const q = f.trunk[(k + 1) % 4]; return a + p[0] * q[1] - q[0] * p[1]; }, 0)) / 2;
      assert(area > 0.1 * height * height, `${label} ${f.who}: a trunk of ${area.toFixed(0)} px²`);
      if ("hip_l" in ix) // sbu15: the trunk is shoulders and hips
        for (const [k, n] of [[2, "hip_r"], [3, "hip_l"]])
          close(Math.hypot(f.trunk[k][0] - f.joints[ix[n]][0], f.trunk[k][1] - f.joints[ix[n]][1]), 0, 0.01, `${f.who} trunk at ${n}`);
      const xs = f.joints.map((p) => p[0]);
      boxes.push([Math.min(...xs), Math.max(...xs)]);
    }
    const overlap = Math.max(0, Math.min(boxes[0][1], boxes[1][1]) - Math.max(boxes[0][0], boxes[1][0]));
    const narrow = Math.min(boxes[0][1] - boxes[0][0], boxes[1][1] - boxes[1][0]);
    assert(overlap < 0.5 * narrow, `${label}: the figures overlap by ${overlap.toFixed(0)} of ${narrow.toFixed(0)} px`);
    // joint markers: white centres; the nearer figure (drawn last) shows every one
    const seen = await page.evaluate((screen) => {
      const g = document.getElementById("view").getContext("2d");
      return screen.map((f) => f.joints.map((p) => Array.from(g.getImageData(Math.round(p[0]), Math.round(p[1]), 1, 1).data.slice(0, 3))));
    }, s.screen);
    const white = (c) => c.every((v) => v > 235);
    // a marker drawn later on the same figure covers one whose joint falls
    // inside its ring on screen (a hand in front of its elbow): that joint is
    // shown too (the viewer's marker radius, max(3.5, 22 / depth), and half
    // its ring)
    const covered = (f, j) => f.joints.some((p, k) => k > j && k !== ix.head &&
      Math.hypot(p[0] - f.joints[j][0], p[1] - f.joints[j][1]) < 1.25 * Math.max(3.5, 22 / p[2]));
    const near = seen[1].filter((c, j) => j !== ix.head && (white(c) || covered(s.screen[1], j))).length;
    const far = seen[0].filter((c, j) => j !== ix.head && white(c)).length;
    const J = s.joints.length - 1;
    const hidden = seen[1].map((c, j) => [j, c]).filter(([j, c]) => j !== ix.head && !white(c) && !covered(s.screen[1], j))
      .map(([j, c]) => `${s.joints[j]} at (${s.screen[1].joints[j].map((v) => v.toFixed(0))}) is rgb(${c})`);
    assert(near === J, `${label}: ${near} of ${J} joint markers of the nearer figure (hidden: ${hidden.join("; ")})`);
    assert(far >= 0.7 * J, `${label}: ${far} of ${J} joint markers of the farther figure`);
  }

  await test("the figures read as people from the default camera (head, shoulders, trunk, joint markers)", async () => {
    for (const t of [0, Math.floor(st.frames / 2)]) {
      await page.evaluate((t) => viewer.setFrame(t), t);
      await checkPeople(`hh8 frame ${t}`);
    }
    await page.evaluate(() => viewer.setFrame(5));
    await shot(page, "people");
  });

  await test("the heatmap is drawn and its highlighted row follows the current frame", async () => {
    const R = await page.evaluate(() => viewerState.heatRect);
    const rowY = (t) => page.evaluate(([t, R]) => { viewer.setFrame(t); const c = document.getElementById("attention");
      const d = c.getContext("2d").getImageData(0, 0, c.width, c.height).data, T = viewerState.frames;
      // the red outline's top edge: the first row of the map's columns that is mostly red
      for (let y = R.y; y < R.y + R.h + 2; y++) {
        let red = 0;
        for (let x = R.x; x < R.x + R.w; x++) { const i = 4 * (y * c.width + x); if (d[i] > 220 && d[i + 1] < 90 && d[i + 2] < 80) red++; }
        if (red > R.w * 0.8) return { y, expect: R.y + t * R.h / T, rowAt: viewerState.attentionRow };
      }
      return null; }, [t, R]);
    const coloured = await page.evaluate((R) => { const c = document.getElementById("attention");
      const d = c.getContext("2d").getImageData(R.x, R.y, R.w, R.h).data; let n = 0;
      for (let i = 0; i < d.length; i += 4) if (d[i + 3] === 255) n++; return n / (d.length / 4); }, R);
    assert(coloured > 0.9, `heatmap covers ${coloured} of its square`);
    for (const t of [0, Math.floor(st.frames / 2), st.frames - 1]) {
      const r = await rowY(t);
      assert(r && r.rowAt === t, `row for frame ${t}: ${JSON.stringify(r)}`);
      assert(Math.abs(r.y - r.expect) <= 3, `outline at y=${r.y}, expected ${r.expect}`);
    }
  });

  await test("the heatmap has frame axes (1..T both ways) and a colour bar of its ramp", async () => {
    const s = await page.evaluate(() => ({ ticks: viewerState.attentionTicks, R: viewerState.heatRect,
      B: viewerState.colorbarRect, T: viewerState.frames }));
    const { ticks, R, B, T } = s;
    for (const axis of ["x", "y"]) {
      const tk = ticks[axis];
      assert(tk.length >= 3 && tk[0].frame === 1 && tk[tk.length - 1].frame === T, `${axis} ticks ${JSON.stringify(tk)}`);
      const lo = axis === "x" ? R.x : R.y, size = axis === "x" ? R.w : R.h;
      tk.forEach((k, i) => {
        close(k.px, lo + (k.frame - 0.5) * size / T, 0.01, `${axis} tick ${k.frame}`);
        if (i) assert(k.px > tk[i - 1].px, `${axis} ticks in order`);
      });
    }
    const px = await page.evaluate(([R, B, ticks]) => {
      const c = document.getElementById("attention"), g = c.getContext("2d");
      const at = (x, y) => Array.from(g.getImageData(Math.round(x), Math.round(y), 1, 1).data.slice(0, 3));
      return { top: at(B.x + B.w / 2, B.y + 1), mid: at(B.x + B.w / 2, B.y + B.h / 2), bottom: at(B.x + B.w / 2, B.y + B.h - 2),
        xtick: at(ticks.x[1].px, R.y + R.h + 4), ytick: at(R.x - 4, ticks.y[1].px),
        // the axis titles are ink: dark pixels left of the map and below its ticks
        ink: (() => { let n = 0; const d = g.getImageData(0, R.y, R.x - 22, R.h).data;
          for (let i = 0; i < d.length; i += 4) if (d[i + 3] > 100) n++; return n; })() };
    }, [R, B, ticks]);
    const near = (a, b, tol) => a.every((v, k) => Math.abs(v - b[k]) <= tol);
    assert(near(px.top, [253, 231, 37], 12), "bar top (weight 1): " + px.top);
    assert(near(px.mid, [33, 145, 140], 20), "bar middle (1/n): " + px.mid);
    assert(near(px.bottom, [68, 1, 84], 12), "bar bottom (1/n^2): " + px.bottom);
    assert(near(px.xtick, [73, 80, 87], 60) && near(px.ytick, [73, 80, 87], 60), `tick marks ${px.xtick} ${px.ytick}`);
    assert(px.ink > 50, "no y-axis title drawn");
  });

  await test("the class bars match the API's probabilities", async () => {
    const bars = await page.$$eval("#classes .bar", (b) => b.map((x) => ({
      label: x.dataset.label, p: +x.dataset.p, width: x.querySelector(".fill").getBoundingClientRect().width,
      track: x.querySelector(".track").getBoundingClientRect().width, predicted: x.classList.contains("predicted") })));
    assert(bars.length === direct.classes.labels.length, `${bars.length} bars`);
    bars.forEach((b, k) => {
      assert(b.label === direct.classes.labels[k], `bar ${k}: ${b.label}`);
      close(b.p, direct.classes.probabilities[k], 1e-12, `bar ${k} p`);
      close(b.width / b.track, direct.classes.probabilities[k], 0.01, `bar ${k} width`);
      assert(b.predicted === (b.label === direct.classes.predicted), `bar ${k} highlight`);
    });
  });

  await test("the classes panel says which class is predicted and what the synthesized bar means", async () => {
    const text = await page.$eval("#class-summary", (d) => d.textContent);
    const p = direct.classes.probabilities, n = p.length - 1, k = direct.classes.labels.indexOf(direct.classes.predicted);
    const real = p.slice(0, n).reduce((a, b) => a + b, 0);
    assert(text.startsWith("predicted: " + direct.classes.predicted + " ("), text);
    assert(text.includes((100 * p[k] / real).toFixed(1) + "% of the " + n + " real classes"), text);
    assert(text.includes("synthesized") === (p[n] > real), `synthesized ${p[n]} against ${real}: ${text}`);
  });

  await test("play, pause, scrub and speed", async () => {
    await page.evaluate(() => viewer.setFrame(0));
    await page.selectOption("#speed", "2");
    await page.click("#play");
    assert(await page.evaluate(() => viewerState.playing), "not playing");
    // at 2x and 30 fps, 10 frames take 1/6 s (a loaded machine may take longer)
    await page.waitForFunction(() => viewerState.currentFrame >= 10, null, { timeout: 10000 });
    await page.click("#play");
    assert(!(await page.evaluate(() => viewerState.playing)), "still playing");
    const t2 = await page.evaluate(() => viewerState.currentFrame);
    await page.waitForTimeout(300);
    assert(await page.evaluate(() => viewerState.currentFrame) === t2, "still moving after pause");
    await page.fill("#scrub", "12");
    await page.dispatchEvent("#scrub", "input");
    assert(await page.evaluate(() => viewerState.currentFrame) === 12, "scrub");
    assert(await page.textContent("#frame-label") === `13 / ${st.frames}`, "frame label");
  });

  await test("dragging orbits the camera", async () => {
    const yaw0 = await page.evaluate(() => viewerState.camera.yaw);
    const box = await page.locator("#view").boundingBox();
    await page.mouse.move(box.x + box.width / 2, box.y + box.height / 2);
    await page.mouse.down();
    await page.mouse.move(box.x + box.width / 2 + 120, box.y + box.height / 2 + 30, { steps: 6 });
    await page.mouse.up();
    const yaw1 = await page.evaluate(() => viewerState.camera.yaw);
    assert(Math.abs(yaw1 - yaw0 - 1.2) < 0.05, `yaw ${yaw0} -> ${yaw1}`);
    assert(await colourCount(page, "view", ACTOR) > 150, "actor gone after orbit");
    await shot(page, "orbited");
  });

  await test("a dropped CSV file is played and reacted to", async () => {
    const T = 12, J = models.models.find((m) => m.name === models.default).joints;
    const csv = direct.reaction.slice(0, T).map((p) => p.flat().join(",")).join("\n") + "\n";
    await page.setInputFiles("#file", { name: "motion.csv", mimeType: "text/csv", buffer: Buffer.from(csv) });
    await page.waitForFunction((T) => viewerState.frames === T && viewerState.example === null, T);
    const n0 = await page.evaluate(() => viewerState.reactCount);
    await page.click("#react");
    await page.waitForFunction((n0) => viewerState.reactCount === n0 + 1, n0, { timeout: 20000 });
    const s = await page.evaluate(() => viewerState);
    assert(s.reaction.length === T && s.reaction[0].length === J, "reaction shape");
    assert(s.attention.length === T, "attention rows");
  });

  await test("the page runs on the JavaScript client module (/web/reactd-client.js)", async () => {
    assert(modules.some((u) => u === BASE + "/web/reactd-client.js"), "not loaded: " + modules.join(", "));
    const served = await (await fetch(BASE + "/web/reactd-client.js")).text();
    const pkg = fs.readFileSync(path.join(__dirname, "..", "..", "clients", "js", "reactd-client.js"), "utf8");
    assert(served === pkg, "the served module is not clients/js/reactd-client.js");
  });

  await test("a dropped hh dataset file (<dt> 8 x0 y0 z0 ... in millimetres) is read in metres", async () => {
    const T = 10;
    const real = path.join(__dirname, "..", "..", "..", "shared", "data", "hh", "shaking", "pair_2_rec_1_user_1.txt");
    const lines = fs.existsSync(real) ? fs.readFileSync(real, "utf8").split("\n").filter((l) => l.trim()).slice(0, T)
      : direct.reaction.slice(0, T).map((p) => "0.033 8 " + p.flat().map((x) => (1000 * x).toFixed(3)).join(" "));
    const name = fs.existsSync(real) ? "pair_2_rec_1_user_1.txt" : "pair_9_rec_0_user_1.txt";
    await page.setInputFiles("#file", { name, mimeType: "text/plain", buffer: Buffer.from(lines.join("\n") + "\n") });
    await page.waitForFunction((T) => viewerState.frames === T && viewerState.example === null, T);
    const s0 = await page.evaluate(() => viewerState);
    assert(s0.lastError === null || !/not a number/.test(s0.lastError), "refused: " + s0.lastError);
    const v = lines[0].trim().split(/\s+/).map(Number);
    close(s0.actor[0][1][1], v[2 + 3 + 1] / 1000, 1e-9, "head y in metres");
    const n0 = s0.reactCount;
    await page.click("#react");
    await page.waitForFunction((n0) => viewerState.reactCount === n0 + 1, n0, { timeout: 20000 });
    const s = await page.evaluate(() => viewerState);
    assert(s.reaction.length === T && s.reaction[0].length === 8, "reaction shape");
    assert(/: 10 frames/.test(await page.textContent("#input-info")), "input info");
  });

  await test("another skeleton: sbu15 example, 15-joint figures", async () => {
    const sbu = models.models.find((m) => m.skeleton.name === "sbu15");
    assert(sbu, "no sbu15 model loaded");
    await page.selectOption("#model", sbu.name);
    await page.waitForFunction(() => viewerState.example && viewerState.example.includes("sbu15"));
    const n0 = await page.evaluate(() => viewerState.reactCount);
    await page.click("#react");
    await page.waitForFunction((n0) => viewerState.reactCount === n0 + 1, n0, { timeout: 20000 });
    await page.evaluate(() => { viewer.pause(); viewer.setFrame(10); });
    const s = await page.evaluate(() => viewerState);
    assert(s.reaction[0].length === 15, "sbu15 joints");
    assert(await colourCount(page, "view", ACTOR) > 100 && await colourCount(page, "view", REACTOR) > 100, "figures");
    await checkPeople("sbu15 frame 10");
    await shot(page, "sbu15");
  });

  await test("drag and drop: a BVH take, mapped onto the model's skeleton as reactgan maps it, reacted to", async () => {
    await page.selectOption("#model", models.default);
    await page.waitForFunction((m) => viewerState.model === m && viewerState.example, models.default);
    const file = path.join(REPO, "tests", "fixtures", "bvh", "cmu_wave.bvh");
    await dropFile(page, "#view", "cmu_wave.bvh", fs.readFileSync(file, "utf8"));
    await page.waitForFunction(() => viewerState.example === null && viewerState.inputName === "cmu_wave.bvh");
    const s = await page.evaluate(() => viewerState);
    const want = JSON.parse(reactgan(["bvh", "import", file, "--skeleton", "hh8", "-o", "-"])).actor;
    assert(s.frames === want.length && s.frames === 31, `${s.frames} frames (120 fps to 30)`);
    assert(maxdiff(s.actor, want) < 1e-6, "not reactgan's mapping: " + maxdiff(s.actor, want));
    assert(/BVH mapped onto hh8/.test(await page.textContent("#message")), "message");
    assert((await page.$eval("#example", (e) => e.selectedOptions[0].textContent)) === "file: cmu_wave.bvh",
      "the example select does not name the file");
    const n0 = s.reactCount;
    await page.click("#react");
    await page.waitForFunction((n0) => viewerState.reactCount === n0 + 1, n0, { timeout: 20000 });
    await page.evaluate(() => { viewer.pause(); viewer.setFrame(15); });
    await checkPeople("the BVH take's reaction");
    await shot(page, "bvh");
  });

  await test("the reaction downloads as a BVH that reactgan reads back", async () => {
    const [dl] = await Promise.all([page.waitForEvent("download"), page.click("#save-bvh")]);
    assert(dl.suggestedFilename() === "cmu_wave-hh8.bvh", dl.suggestedFilename());
    const text = fs.readFileSync(await dl.path(), "utf8");
    const back = JSON.parse(reactgan(["bvh", "import", "-", "--units", "cm", "--fps", "0", "-o", "-"], text)).actor;
    const s = await page.evaluate(() => viewerState);
    assert(back.length === s.reaction.length, `${back.length} frames`);
    // the root (torso) is placed exactly; the rest within the reaction's bone-length changes
    close(maxdiff(back.map((p) => [p[0]]), s.reaction.map((p) => [p[0]])), 0, 1e-5, "torso");
    assert(text.startsWith("HIERARCHY\nROOT torso"), text.slice(0, 40));
  });

  await test("drag and drop: the datasets' .txt and a CSV, dropped on the page", async () => {
    const T = 12;
    const real = path.join(REPO, "..", "shared", "data", "hh", "waving", "pair_1_rec_0_user_1.txt");
    const lines = fs.existsSync(real) ? fs.readFileSync(real, "utf8").split("\n").filter((l) => l.trim()).slice(0, T)
      : direct.reaction.slice(0, T).map((p) => "0.033 8 " + p.flat().map((x) => (1000 * x).toFixed(3)).join(" "));
    await dropFile(page, "#drop", "pair_1_rec_0_user_1.txt", lines.join("\n") + "\n");
    await page.waitForFunction((T) => viewerState.frames === T && viewerState.inputName === "pair_1_rec_0_user_1.txt", T);
    const v = lines[0].trim().split(/\s+/).map(Number);
    close(await page.evaluate(() => viewerState.actor[0][0][0]), v[2] / 1000, 1e-9, "torso x in metres");
    const csv = direct.reaction.slice(0, 9).map((p) => p.flat().join(",")).join("\n") + "\n";
    await dropFile(page, "header", "motion.csv", csv);
    await page.waitForFunction(() => viewerState.frames === 9 && viewerState.inputName === "motion.csv");
    assert(await page.evaluate(() => viewerState.lastError === null), "an error after the drops");
  });

  await test("a CSV with a seeded model: the reactor start from the file, an example, facing the actor, a partner file", async () => {
    const seeded = models.models.find((m) => m.start === "seeded" && m.skeleton.name === "hh8");
    assert(seeded, "no seeded hh8 model");
    await page.selectOption("#model", seeded.name);
    await page.waitForFunction((m) => viewerState.model === m && viewerState.example, seeded.name);
    assert(await page.isVisible("#start-box"), "no reactor start choice for a seeded model");
    const J = 8, T = 10, actor = direct.reaction.slice(0, T);
    const reactWith = async (choice) => {
      if (choice) await page.selectOption("#start", choice);
      const n0 = await page.evaluate(() => viewerState.reactCount);
      await page.click("#react");
      await page.waitForFunction((n0) => viewerState.reactCount === n0 + 1 || viewerState.lastError, n0, { timeout: 20000 });
      const s = await page.evaluate(() => viewerState);
      assert(s.reactCount === n0 + 1, "React failed: " + s.lastError);
      return s;
    };
    // a CSV of the actor alone: the start defaults to a person facing the actor
    await page.setInputFiles("#file", { name: "a.csv", mimeType: "text/csv", buffer: Buffer.from(actor.map((p) => p.flat().join(",")).join("\n")) });
    await page.waitForFunction(() => viewerState.inputName === "a.csv");
    assert(await page.inputValue("#start") === "facing", "default start " + await page.inputValue("#start"));
    let s = await reactWith(null);
    const facing = await page.evaluate(() => viewer.facingStart());
    assert(JSON.stringify(s.lastRequest.reactor_start) === JSON.stringify(facing), "not the facing start");
    assert(s.reaction.length === T, "reaction frames");
    // the facing start is a person 1.2 m in front, turned to the actor
    const a0 = actor[0], f0 = facing;
    close(Math.hypot(f0[0][0] - a0[0][0], f0[0][2] - a0[0][2]), 1.2, 1e-6, "facing distance");
    // an example's start
    s = await reactWith("example:/v1/examples/hh8/rocket");
    const ex = (await api("/v1/examples/hh8/rocket?model=" + seeded.name)).json;
    assert(JSON.stringify(s.lastRequest.reactor_start) === JSON.stringify(ex.reactor_start), "not the rocket example's start");
    const viaApi = (await api("/v1/react", { model: seeded.name, actor, reactor_start: ex.reactor_start })).json;
    assert(JSON.stringify(s.reaction) === JSON.stringify(viaApi.reaction), "not the API's reaction");
    // a CSV of both people, 2J joints a line: the start from the file
    const both = actor.map((p, t) => p.concat(direct.reaction[T + t]).flat().join(",")).join("\n");
    await page.setInputFiles("#file", { name: "ab.csv", mimeType: "text/csv", buffer: Buffer.from(both) });
    await page.waitForFunction(() => viewerState.inputName === "ab.csv");
    assert(await page.inputValue("#start") === "file", "a file with the reactor: start " + await page.inputValue("#start"));
    s = await reactWith(null);
    assert(JSON.stringify(s.lastRequest.reactor_start) === JSON.stringify(direct.reaction[T]), "not the file's reactor");
    assert(s.actor[0].length === J, "the actor keeps J joints");
    // a partner file, its first frame
    await page.setInputFiles("#start-file", { name: "b.csv", mimeType: "text/csv", buffer: Buffer.from(direct.reaction.slice(20, 22).map((p) => p.flat().join(",")).join("\n")) });
    await page.waitForFunction(() => viewerState.start === "partner");
    s = await reactWith(null);
    assert(JSON.stringify(s.lastRequest.reactor_start) === JSON.stringify(direct.reaction[20]), "not the partner's first frame");
    await shot(page, "seeded-csv");
  });

  await test("an error clears when the model changes", async () => {
    await page.setInputFiles("#file", { name: "bad.txt", mimeType: "text/plain", buffer: Buffer.from("1 2 oops\n") });
    await page.waitForFunction(() => viewerState.lastError !== null);
    assert(await page.getAttribute("#message", "class") === "error", "no error shown");
    await page.selectOption("#model", models.default);
    await page.waitForFunction((m) => viewerState.model === m && viewerState.example, models.default);
    assert(await page.evaluate(() => viewerState.lastError) === null, "the error stayed");
    assert(await page.getAttribute("#message", "class") !== "error", "the error is still shown");
    assert(!/oops/.test(await page.textContent("#message")), "the old message is still shown");
  });

  await test("the chosen example's name is what is shown, also after fast changes and a dropped file", async () => {
    const opts = await page.$$eval("#example option", (o) => o.map((x) => ({ value: x.value, text: x.textContent })));
    const cls = (text) => text.split(" · ")[0];
    for (const o of [opts[2], opts[0]]) {
      await page.selectOption("#example", o.value);
      await page.waitForFunction((u) => viewerState.example === u, o.value);
      const info = await page.textContent("#input-info");
      assert(info.startsWith(cls(o.text) + " "), `chose ${o.text}, shown ${info}`);
      assert(await page.evaluate(() => viewerState.inputName) === cls(o.text), "inputName");
    }
    // three choices in a row, without waiting: the last one is what is shown
    await page.evaluate((v) => { const s = document.getElementById("example");
      for (const x of v) { s.value = x; s.dispatchEvent(new Event("change")); } }, [opts[1].value, opts[3].value, opts[2].value]);
    await page.waitForTimeout(800);
    const s = await page.evaluate(() => ({ example: viewerState.example, info: document.getElementById("input-info").textContent,
      value: document.getElementById("example").value }));
    assert(s.example === opts[2].value && s.value === opts[2].value && s.info.startsWith(cls(opts[2].text) + " "),
      "after fast changes: " + JSON.stringify(s));
    // a dropped file is named by the select; an example again removes that name
    await dropFile(page, "#view", "mine.csv", direct.reaction.slice(0, 5).map((p) => p.flat().join(",")).join("\n"));
    await page.waitForFunction(() => viewerState.inputName === "mine.csv");
    assert((await page.$eval("#example", (e) => e.selectedOptions[0].textContent)) === "file: mine.csv", "select after a drop");
    await page.selectOption("#example", opts[1].value);
    await page.waitForFunction((u) => viewerState.example === u, opts[1].value);
    assert(!(await page.$$eval("#example option", (o) => o.some((x) => x.textContent.startsWith("file:")))), "the file's option stayed");
  });

  // A noise model gives one reaction per seed (docs/api.md): the Sample box
  // shows for those models only, and what it sends is the API's answer for
  // that seed, offline and live.
  await test("a noise model: the Sample box chooses the seed, each seed's reaction is the API's", async () => {
    await page.selectOption("#model", models.default);
    await page.waitForFunction((m) => viewerState.model === m && viewerState.example, models.default);
    const plain = models.models.find((m) => m.name === models.default);
    assert(await page.isHidden("#seed-box") === !(plain.noise > 0), "the box for " + plain.name);
    const noisy = models.models.find((m) => m.noise > 0 && m.start === "zero");
    assert(noisy, "no zero-start noise model served (model/weights has hh8-sampled)");
    await page.selectOption("#model", noisy.name);
    await page.waitForFunction((m) => viewerState.model === m && viewerState.example, noisy.name);
    assert(await page.isVisible("#seed-box"), "no Sample box for " + noisy.name);
    const body = (await api((await page.evaluate(() => viewerState.example)) + "?model=" + noisy.name)).json;
    const direct = async (seed) => (await api("/v1/react", { model: noisy.name, actor: body.actor, seed })).json.reaction;
    const reactOnce = async () => {
      const n = await page.evaluate(() => viewerState.reactCount);
      await page.click("#react");
      await page.waitForFunction((n) => viewerState.reactCount === n + 1, n, { timeout: 20000 });
      return page.evaluate(() => viewerState.reaction);
    };
    await page.fill("#seed", "0");
    const r0 = await reactOnce();
    assert(JSON.stringify(r0) === JSON.stringify(await direct(0)), "seed 0: not the API's");
    await page.fill("#seed", "5");
    const r5 = await reactOnce();
    assert(JSON.stringify(r5) === JSON.stringify(await direct(5)), "seed 5: not the API's");
    assert(maxdiff(r0, r5) > 0.01, "seeds 0 and 5 gave the same reaction");
    assert(/seed 5/.test(await page.textContent("#message")), "the message does not name the seed");
    await shot(page, "sample");
    // "another": the next seed, reacted to at once
    const n = await page.evaluate(() => viewerState.reactCount);
    await page.click("#seed-next");
    await page.waitForFunction((n) => viewerState.reactCount === n + 1, n, { timeout: 20000 });
    assert(await page.inputValue("#seed") === "6", "another: seed " + await page.inputValue("#seed"));
    assert(JSON.stringify(await page.evaluate(() => viewerState.reaction)) === JSON.stringify(await direct(6)), "seed 6");
    // a seed the API would refuse is refused here, naming it
    await page.fill("#seed", "-1");
    await page.click("#react");
    await page.waitForFunction(() => viewerState.lastError !== null);
    assert(/sample: the seed must be a whole number/.test(await page.textContent("#message")), "bad seed message");
    await page.fill("#seed", "");
    await page.click("#react");
    await page.waitForFunction(() => /not empty/.test(viewerState.lastError || ""));
    await page.fill("#seed", "2.5");
    await page.click("#react");
    await page.waitForFunction(() => /not '2\.5'/.test(viewerState.lastError || ""));
    // typed text the number box cannot read: it reports "" and badInput
    await page.fill("#seed", "");
    await page.focus("#seed");
    await page.keyboard.type("1e");
    assert(await page.$eval("#seed", (b) => b.validity.badInput), "'1e' is not bad input to Chromium");
    await page.click("#react");
    await page.waitForFunction(() => /not a number/.test(viewerState.lastError || ""));
    await page.fill("#seed", "9007199254740991"); // 2^53 - 1: the last seed, no next one
    await page.click("#seed-next");
    await page.waitForFunction(() => /is the last seed/.test(viewerState.lastError || ""));
    assert(await page.inputValue("#seed") === "9007199254740991", "the last seed changed");
    if (streaming) { // live: the start message carries the seed
      const liveOnce = async (seed) => {
        await page.fill("#seed", String(seed));
        await page.selectOption("#speed", "4");
        await page.click("#live");
        await page.waitForFunction(() => viewerState.liveStatus === "done" || viewerState.liveStatus === "error",
          null, { timeout: 60000 });
        const s = await page.evaluate(() => viewerState);
        assert(s.liveStatus === "done", "live seed " + seed + ": " + s.liveStatus + " " + s.lastError);
        return s.reaction;
      };
      const l0 = await liveOnce(0), l5 = await liveOnce(5);
      assert(maxdiff(l0, l5) > 0.01, "live: seeds 0 and 5 gave the same reaction");
      assert(JSON.stringify(l0) === JSON.stringify(await liveOnce(0)), "live: seed 0 twice differs");
    }
    await page.fill("#seed", "0");
    await page.selectOption("#model", models.default);
    await page.waitForFunction((m) => viewerState.model === m && viewerState.example, models.default);
  });

  if (streaming) {
    await test("live mode streams every frame over /v1/stream and draws the answers", async () => {
      const online = models.models.find((m) => m.attention === "causal") || models.models[0];
      await page.selectOption("#model", online.name);
      await page.waitForFunction((m) => viewerState.model === m && viewerState.example, online.name);
      await page.selectOption("#speed", "4");
      await page.click("#live");
      await page.waitForFunction(() => viewerState.liveStatus === "done" || viewerState.liveStatus === "error",
        null, { timeout: 60000 });
      const s = await page.evaluate(() => viewerState);
      assert(s.liveStatus === "done", "live status " + s.liveStatus + " " + s.lastError);
      assert(s.liveFramesReceived === s.frames && s.reaction.length === s.frames, `${s.liveFramesReceived} of ${s.frames} frames`);
      assert(s.attention.every((row, t) => row.length === t + 1), "causal attention rows");
      assert(s.probabilities && s.probabilities.length === online.labels.length, "summary classes");
      assert(await colourCount(page, "view", REACTOR) > 100, "reactor not drawn");
      await shot(page, "live");
      // the streamed reactor moves too: its hands travel at least half as
      // far on screen as the actor's, as in the playback test (measured in
      // the waving example: the online model of the seventh session 1.5x
      // the actor's path, the one before it 0.7x; a frozen reactor ~0.2x)
      const { path } = await handPaths(page, s.frames);
      console.log(`    ${online.name} live (${s.example}, ${s.frames} frames): the reactor's hands travel ${path.reactor.toFixed(0)} px, the actor's ${path.actor.toFixed(0)} px`);
      assert(path.reactor > 0.5 * path.actor,
        `live: the reactor's hands travel ${path.reactor.toFixed(0)} px, the actor's ${path.actor.toFixed(0)} px`);
    });
  } else {
    await test("live mode says clearly that this reactd has no /v1/stream", async () => {
      await page.click("#live");
      await page.waitForFunction(() => viewerState.liveStatus === "unavailable", null, { timeout: 10000 });
      const msg = await page.textContent("#message");
      assert(/\/v1\/stream/.test(msg), "message: " + msg);
      await shot(page, "live-unavailable");
    });
  }

  await test("no console errors during the whole session", async () => {
    // without /v1/stream, Chromium itself logs the refused WebSocket and the
    // 404 of the probe that explains it: those two lines are expected
    const real = consoleErrors.filter((e) => streaming ||
      !(/\/v1\/stream.*404/.test(e) || /status of 404 \(Not Found\)/.test(e)));
    assert(real.length === 0, "console errors: " + real.join(" | "));
  });

  await browser.close();
  console.log(`${passed} passed, ${failed} failed`);
  process.exit(failed ? 1 : 0);
})().catch((e) => {
  console.log(`not ok - the test script\n    ${e.stack}`);
  console.log(`${passed} passed, ${failed + 1} failed`);
  process.exit(1);
});
