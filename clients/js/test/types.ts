// A TypeScript user of the client, type-checked by `tsc -p test/tsconfig.json`
// (strict) in tests/clients/test_js_client.py: the .d.ts must describe the
// module as it is used.  Never run, only checked.
import {
  Client, Stream, ReactdError, StreamClosedError, parseMotion, toCSV, VERSION,
  parseBVH, bvhToPoses, bvhFromPoses, bvhDetectUnits, bvhFK, SKELETONS,
  type Motion, type Pose, type ReactResponse, type ReactionMessage, type SummaryMessage,
  type ModelInfo, type WebSocketConstructor, type Bvh, type BvhUnits,
} from "../reactd-client.js";

declare const WS: WebSocketConstructor;

async function offline(): Promise<number> {
  const c = new Client({ url: "http://127.0.0.1:8080", apiKey: null, timeoutMs: 5000 });
  const models = await c.models();
  const m: ModelInfo | undefined = models.models.find((x) => x.start === "seeded" && x.noise >= 0 && x.preroll >= 0);
  const ex = await c.example("hh8", "waving", { model: m?.name, frames: 40 });
  const r: ReactResponse = await c.react(ex.actor, { model: ex.model, want: ["classes", "attention"],
    reactorStart: ex.reactor_start as Pose | undefined, seed: 7 });
  const p: number = r.classes ? r.classes.probabilities[0] : 0;
  const a: number[][] | undefined = r.attention;
  return p + (a ? a.length : 0) + r.reaction[0][0][0] + VERSION.length;
}

async function streaming(actor: Motion, start: Pose): Promise<SummaryMessage> {
  const c = new Client({ WebSocket: WS });
  const s: Stream = await c.stream({ model: "hh8-online", want: ["attention"], reactorStart: start, seed: 3 });
  const fps: number = s.ready ? s.ready.fps : 30;
  for (const pose of actor) {
    const m = (await s.step(pose)) as ReactionMessage;
    const w: number = m.attention ? m.attention[m.t] : 0;
    const q: Pose = await s.stepPose(pose);
    void (w + q.length + fps);
  }
  return s.end();
}

function files(text: string): string {
  try {
    const body = parseMotion(text, { name: "a.txt", units: "mm", person: 2, joints: 8 });
    return toCSV(body.actor);
  } catch (e) {
    if (e instanceof ReactdError) return e.type + e.status;
    if (e instanceof StreamClosedError) return e.reason + e.code;
    throw e;
  }
}

async function bvh(text: string, c: Client): Promise<string> {
  const b: Bvh = parseBVH(text, "take.bvh");
  const u: BvhUnits = bvhDetectUnits(b, "hh8");
  const m = await c.model("hh8");
  const actor: Motion = bvhToPoses(b, m.skeleton,
    { units: u, fps: m.fps });
  const rest: number = bvhFK(b, -1).pos.length + SKELETONS.sbu15.joints.length;
  const r = await c.react(actor, { model: "hh8" });
  const body = parseMotion(text, { name: "take.bvh", skeleton: "sbu15", fps: 0, units: "cm" });
  void (rest + body.actor.length);
  return bvhFromPoses(r.reaction, "hh8", { fps: m.fps, units: "cm", stretch: true, boneLengths: [0.3] });
}

void offline; void streaming; void files; void bvh;
