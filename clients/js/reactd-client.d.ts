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
}

export interface StreamOptions {
  model?: string;
  want?: Iterable<"attention" | "classes">;
  reactorStart?: Pose | null;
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

export interface MotionOptions {
  /** the file's name, for messages */
  name?: string;
  /** CSV units (hh files are millimetres whatever this says) */
  units?: "m" | "mm";
  /** which person of an SBU skeleton_pos.txt is the actor */
  person?: 1 | 2;
  /** the model's joint count, checked */
  joints?: number;
}

export declare function parseMotion(text: string, opts?: MotionOptions): ReactRequest;
export declare function toCSV(frames: Motion): string;
