// Types of reactd-client.js (the reactd API: ../../proto/openapi.yaml,
// the stream: ../../proto/streaming.md).

export declare const VERSION: string;
export declare const DEFAULT_URL: string;

/** [x, y, z] in metres, y up. */
export type Joint = [number, number, number] | number[];
/** J joints in the model's joint order. */
export type Pose = Joint[];
/** T frames. */
export type Motion = Pose[];

export interface Classes {
  labels: string[];
  probabilities: number[];
  predicted: string;
}

export interface ReactRequest {
  actor: Motion;
  model?: string;
  return?: Array<"classes" | "attention">;
  reactor_start?: Pose;
  [key: string]: unknown;
}

export interface ReactResponse {
  model: string;
  frames: number;
  joints: number;
  reaction: Motion;
  classes?: Classes;
  realism?: number;
  attention?: number[][];
}

export interface Skeleton {
  name: string;
  joints: string[];
  bones: Array<[number, number]>;
  [key: string]: unknown;
}

export interface ModelInfo {
  name: string;
  skeleton: Skeleton;
  joints: number;
  labels: string[];
  attention: "offline" | "causal";
  start: "zero" | "seeded";
  fps: number;
  /** the size of the noise input; 0: one reaction per actor (a seed is ignored) */
  noise: number;
  /** frames of the first actor pose a zero-start model runs before frame 0, unshown */
  preroll: number;
  default?: boolean;
  [key: string]: unknown;
}

export interface ModelList {
  default: string;
  models: ModelInfo[];
}

export interface ExampleInfo {
  skeleton: string;
  class: string;
  frames: number;
  models: string[];
  url: string;
}

export interface ExampleList {
  seed: number;
  examples: ExampleInfo[];
}

export interface ExampleBody extends ReactRequest {
  model: string;
  example: { skeleton: string; class: string; seed: number; frames: number };
}

export interface ReadyMessage {
  type: "ready";
  session: string;
  model: string;
  joints: number;
  fps: number;
  max_frames: number;
  encoding: "json" | "f32";
}

export interface ReactionMessage {
  type: "reaction";
  t: number;
  pose: Pose;
  /** the t + 1 weights of this frame over actor frames 0..t, when asked for */
  attention?: number[];
}

export interface SummaryMessage {
  type: "summary";
  frames: number;
  classes: Classes;
  realism: number;
}

export interface ErrorMessage {
  type: "error";
  error: { code: number; type: string; message: string };
}

export type StreamMessage = ReadyMessage | ReactionMessage | SummaryMessage | ErrorMessage;

/** What Stream needs of a WebSocket: the browser's, Node 22's, or the ws package's. */
export interface WebSocketLike {
  binaryType: string;
  onopen: ((ev: any) => void) | null;
  onmessage: ((ev: { data: any }) => void) | null;
  onerror: ((ev: any) => void) | null;
  onclose: ((ev: { code: number; reason: string }) => void) | null;
  send(data: string | ArrayBuffer): void;
  close(code?: number, reason?: string): void;
}

export type WebSocketConstructor = new (url: string) => WebSocketLike;
export type FetchLike = (url: string, init?: any) => Promise<{
  ok: boolean; status: number; statusText: string; text(): Promise<string>;
}>;

export interface ClientOptions {
  /** default: the page's origin in a browser, else DEFAULT_URL */
  url?: string;
  apiKey?: string | null;
  timeoutMs?: number;
  fetch?: FetchLike;
  WebSocket?: WebSocketConstructor;
}

export interface ReactOptions {
  model?: string;
  want?: Iterable<"classes" | "attention">;
  reactorStart?: Pose | null;
  /** a noise model's draw, 0 .. 2^53 - 1; 0 (the default) is its mean reaction; other models ignore it */
  seed?: number;
}

export interface StreamOptions {
  model?: string;
  want?: Iterable<"attention" | "classes">;
  reactorStart?: Pose | null;
  /** as ReactOptions.seed, for the whole session */
  seed?: number;
  encoding?: "json" | "f32";
}

/** An error answer of reactd; message is the daemon's (e.g. "reactor_start: required by this model"). */
export declare class ReactdError extends Error {
  constructor(status: number, type: string, message: string);
  status: number;
  type: string;
}

export declare class StreamClosedError extends Error {
  constructor(code: number, reason: string);
  code: number;
  reason: string;
}

export declare class Client {
  constructor(opts?: ClientOptions | string);
  url: string;
  apiKey: string | null;
  timeoutMs: number;
  headers(extra?: Record<string, string>): Record<string, string>;
  request<T = unknown>(method: string, path: string, body?: unknown): Promise<T>;
  health(): Promise<{ status: string }>;
  models(): Promise<ModelList>;
  model(name: string): Promise<ModelInfo>;
  examples(): Promise<ExampleList>;
  example(skeleton: string, cls: string, opts?: { model?: string; frames?: number }): Promise<ExampleBody>;
  react(actor: Motion, opts?: ReactOptions): Promise<ReactResponse>;
  streamURL(): string;
  stream(opts?: StreamOptions): Promise<Stream>;
}

export declare class Stream {
  static connect(client: Client): Promise<Stream>;
  ws: WebSocketLike;
  ready: ReadyMessage | null;
  encoding: "json" | "f32";
  joints: number;
  closed: { code: number; reason: string } | null;
  /** every text message as it arrives, answered or not */
  onmessage?: (m: StreamMessage) => void;
  start(opts?: StreamOptions): Promise<ReadyMessage>;
  /** the reaction message (json encoding) or the reactor's pose (f32) */
  step(pose: Pose): Promise<ReactionMessage | Pose>;
  /** the reactor's pose, whatever the encoding */
  stepPose(pose: Pose): Promise<Pose>;
  end(): Promise<SummaryMessage>;
  close(code?: number): void;
}

export type BvhUnits = "m" | "cm" | "mm" | "in" | "cmu";

export interface MotionOptions {
  /** the file's name, for messages */
  name?: string;
  /** CSV units (hh files are millimetres whatever this says); a BVH's own units (default: told from its bones) */
  units?: "m" | "mm" | BvhUnits;
  /** which person of an SBU skeleton_pos.txt is the actor */
  person?: 1 | 2;
  /** the model's joint count, checked */
  joints?: number;
  /** the skeleton a BVH's joints are mapped onto (default "hh8") */
  skeleton?: SkeletonName | BvhSkeleton;
  /** a BVH is resampled to this frame rate (default 30; 0 keeps its frames) */
  fps?: number;
}

export declare function parseMotion(text: string, opts?: MotionOptions): ReactRequest;
export declare function toCSV(frames: Motion): string;

/* ---- BVH (model/data/bvh.h's rules) ---- */

export type SkeletonName = "hh8" | "sbu15";

/** What BVH needs of a skeleton: a model's from GET /v1/models/NAME has it. */
export interface BvhSkeleton {
  name: string;
  joints: string[];
  bones: Array<[number, number]> | number[][];
  root?: number;
  facing?: [number, number] | number[];
}

export interface BvhJoint {
  name: string;
  /** index of the parent joint, -1 for the root */
  parent: number;
  offset: number[];
  /** 0..5: Xposition, Yposition, Zposition, Xrotation, Yrotation, Zrotation, in file order */
  channels: number[];
  /** index of its first channel within a frame */
  first: number;
  /** the End Site's OFFSET, or null */
  end: number[] | null;
}

export interface Bvh {
  joints: BvhJoint[];
  /** values a frame */
  channels: number;
  /** seconds a frame */
  frameTime: number;
  /** [frames][channels], degrees and file units */
  motion: number[][];
}

export interface BvhPoseOptions {
  units?: BvhUnits;
  /** resample to this rate (default 30); 0 keeps the file's frames */
  fps?: number;
  maxFrames?: number;
}

export interface BvhWriteOptions {
  /** Frame Time 1/fps (default 30) */
  fps?: number;
  /** the file's units (default "cm") */
  units?: BvhUnits;
  /** metres in the skeleton's bone order (default: each bone's mean) */
  boneLengths?: number[];
  /** position channels on every joint: each frame's own bone lengths */
  stretch?: boolean;
}

export declare const SKELETONS: Record<SkeletonName, BvhSkeleton>;
export declare const BVH_UNITS: Record<BvhUnits, number>;
/** Parse a BVH file's text; errors are "name:line: what". */
export declare function parseBVH(text: string, name?: string): Bvh;
/** Joint and End Site positions (file units) of a frame; -1 is the rest pose. */
export declare function bvhFK(b: Bvh, frame: number): { pos: number[][]; end: number[][] };
/** For each skeleton joint, [BVH joint, weight, End Site?] triples. */
export declare function bvhMap(b: Bvh, skeleton?: SkeletonName | BvhSkeleton): Array<Array<[number, number, boolean]>>;
export declare function bvhDetectUnits(b: Bvh, skeleton?: SkeletonName | BvhSkeleton): BvhUnits;
export declare function bvhToPoses(b: Bvh, skeleton?: SkeletonName | BvhSkeleton, opts?: BvhPoseOptions): Motion;
/** A BVH's text of poses (metres) on a skeleton, rotations solved per bone. */
export declare function bvhFromPoses(frames: Motion, skeleton?: SkeletonName | BvhSkeleton, opts?: BvhWriteOptions): string;
