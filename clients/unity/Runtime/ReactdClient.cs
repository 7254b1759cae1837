// ReactdClient.cs -- a client of reactd for Unity and any .NET Standard 2.1
// runtime: offline reactions over HTTP (System.Net.Http.HttpClient) and the
// /v1/stream WebSocket session (System.Net.WebSockets.ClientWebSocket),
// with no third-party package (JSON: ReactdJson.cs says why it is by hand).
//
//   var c = new Reactd.ReactdClient("http://127.0.0.1:8080");
//   var ex = await c.ExampleAsync("hh8", "waving", "hh8-online", 40);
//   ReactResult r = await c.ReactAsync(ex.Actor, "hh8-online", ex.ReactorStart, classes: true);
//   using (var s = await c.StreamAsync("hh8-online", ex.ReactorStart))
//       foreach (var pose in ex.Actor) { Reaction a = await s.StepAsync(pose); a.Pose... }
//
// Poses are float[J][3] in metres, y up, right-handed, in the model's joint
// order (hh8: torso, head, shoulder_l, shoulder_r, elbow_l, elbow_r,
// hand_l, hand_r).  Unity's world is left-handed: negate z both ways
// (Samples~/Streamer/ReactdStreamer.cs does).  A stream's calls are sequential: await
// each before the next.
using System;
using System.Collections.Generic;
using System.IO;
using System.Net.Http;
using System.Net.WebSockets;
using System.Text;
using System.Threading;
using System.Threading.Tasks;

namespace Reactd
{
    /// <summary>An error answer of reactd: {"error": {"code", "type", "message"}}.</summary>
    public class ReactdException : Exception
    {
        public readonly int Status;
        public readonly string Type;
        public ReactdException(int status, string type, string message) : base(message)
        {
            Status = status;
            Type = type;
        }
        public override string ToString() { return Status + " " + Type + ": " + Message; }

        internal static ReactdException From(int status, string body)
        {
            try
            {
                var e = Json.Obj(Json.Get(Json.Obj(Json.Parse(body), "answer"), "error"), "error");
                return new ReactdException((int)Json.Num(e, "code", status), Json.Str(e, "type") ?? "error",
                                           Json.Str(e, "message") ?? "");
            }
            catch (FormatException)
            {
                string t = (body ?? "").Trim();
                return new ReactdException(status, "http_error", t.Length > 200 ? t.Substring(0, 200) : t);
            }
        }
    }

    /// <summary>The stream's WebSocket closed (1000 after the summary, 1008 a limit, ...).</summary>
    public class StreamClosedException : Exception
    {
        public readonly int Code;
        public readonly string Reason;
        public StreamClosedException(int code, string reason)
            : base("WebSocket closed: " + code + (string.IsNullOrEmpty(reason) ? "" : " " + reason))
        {
            Code = code;
            Reason = reason ?? "";
        }
    }

    public class Classes
    {
        public string[] Labels;
        public float[] Probabilities;
        public string Predicted;

        internal static Classes From(object v)
        {
            var d = v as Dictionary<string, object>;
            if (d == null) return null;
            return new Classes
            {
                Labels = Json.Strings(Json.Get(d, "labels")),
                Probabilities = Json.Floats(Json.Get(d, "probabilities"), "classes.probabilities"),
                Predicted = Json.Str(d, "predicted"),
            };
        }
    }

    /// <summary>The answer of POST /v1/react.</summary>
    public class ReactResult
    {
        public string Model;
        public int Frames;
        public int Joints;
        public float[][][] Reaction;   // [T][J][3]
        public Classes Classes;        // when asked for
        public float? Realism;
        public float[][] Attention;    // [T][T] when asked for
        public Dictionary<string, object> Raw;
    }

    public class ModelInfo
    {
        public string Name;
        public string Skeleton;
        public string[] JointNames;
        public int[][] Bones;
        public int Joints;
        public string Attention;       // offline | causal
        public string Start;           // zero | seeded
        public int Fps;
        public string[] Labels;
        public bool Default;
        public Dictionary<string, object> Raw;

        internal static ModelInfo From(object v)
        {
            var d = Json.Obj(v, "model");
            var sk = Json.Get(d, "skeleton") as Dictionary<string, object>;
            var bones = new List<int[]>();
            var b = Json.Get(sk, "bones") as List<object>;
            if (b != null)
                foreach (object x in b)
                {
                    var f = Json.Floats(x, "bones");
                    bones.Add(new[] { (int)f[0], (int)f[1] });
                }
            object def = Json.Get(d, "default");
            return new ModelInfo
            {
                Name = Json.Str(d, "name"),
                Skeleton = Json.Str(sk, "name"),
                JointNames = Json.Strings(Json.Get(sk, "joints")),
                Bones = bones.ToArray(),
                Joints = (int)Json.Num(d, "joints", 0),
                Attention = Json.Str(d, "attention"),
                Start = Json.Str(d, "start"),
                Fps = (int)Json.Num(d, "fps", 30),
                Labels = Json.Strings(Json.Get(d, "labels")),
                Default = def is bool && (bool)def,
                Raw = d,
            };
        }
    }

    /// <summary>A ready-to-post example body of GET /v1/examples/{skeleton}/{class}.</summary>
    public class Example
    {
        public string Model;
        public float[][][] Actor;
        public float[][] ReactorStart;  // for seeded models, else null
        public Dictionary<string, object> Raw;
    }

    /// <summary>One answer of the stream: the reactor's pose for frame T.</summary>
    public class Reaction
    {
        public int T;
        public float[][] Pose;
        public float[] Attention;      // T + 1 weights, when asked for
    }

    public class Ready
    {
        public string Session;
        public string Model;
        public int Joints;
        public int Fps;
        public int MaxFrames;
        public string Encoding;
    }

    public class Summary
    {
        public int Frames;
        public Classes Classes;
        public float Realism;
    }

    /// <summary>One reactd server.  Methods throw ReactdException for an error
    /// answer and HttpRequestException when there is no connection.</summary>
    public class ReactdClient : IDisposable
    {
        public const string Version = "0.1.0";
        public readonly Uri BaseUri;
        public readonly string ApiKey;
        readonly HttpClient http;

        public ReactdClient(string url = "http://127.0.0.1:8080", string apiKey = null, TimeSpan? timeout = null)
        {
            BaseUri = new Uri(url.TrimEnd('/') + "/");
            ApiKey = string.IsNullOrEmpty(apiKey) ? null : apiKey;
            http = new HttpClient { Timeout = timeout ?? TimeSpan.FromSeconds(120) };
            http.DefaultRequestHeaders.Add("Accept", "application/json");
            http.DefaultRequestHeaders.Add("User-Agent", "reactd-client-csharp/" + Version);
            if (ApiKey != null) http.DefaultRequestHeaders.Add("Authorization", "Bearer " + ApiKey);
        }

        public void Dispose() { http.Dispose(); }

        /// <summary>Any route: the decoded JSON answer.</summary>
        public async Task<object> RequestAsync(string method, string path, object body = null,
                                               CancellationToken ct = default(CancellationToken))
        {
            var rq = new HttpRequestMessage(new HttpMethod(method), new Uri(BaseUri, path.TrimStart('/')));
            if (body != null) rq.Content = new StringContent(Json.Write(body), Encoding.UTF8, "application/json");
            using (rq)
            using (var r = await http.SendAsync(rq, ct).ConfigureAwait(false))
            {
                string text = await r.Content.ReadAsStringAsync().ConfigureAwait(false);
                if (!r.IsSuccessStatusCode) throw ReactdException.From((int)r.StatusCode, text);
                return Json.Parse(text);
            }
        }

        public async Task<string> HealthAsync(CancellationToken ct = default(CancellationToken))
        {
            try
            {
                return Json.Str(Json.Obj(await RequestAsync("GET", "healthz", null, ct).ConfigureAwait(false), "health"), "status");
            }
            catch (ReactdException e)
            {
                if (e.Status == 503) return "draining";
                throw;
            }
        }

        /// <summary>GET /v1/models: the models (ModelInfo.Default marks the default one).</summary>
        public async Task<ModelInfo[]> ModelsAsync(CancellationToken ct = default(CancellationToken))
        {
            var d = Json.Obj(await RequestAsync("GET", "v1/models", null, ct).ConfigureAwait(false), "models");
            var list = Json.Arr(Json.Get(d, "models"), "models");
            string dflt = Json.Str(d, "default");
            var r = new ModelInfo[list.Count];
            for (int i = 0; i < r.Length; i++)
            {
                r[i] = ModelInfo.From(list[i]);
                if (r[i].Name == dflt) r[i].Default = true;
            }
            return r;
        }

        public async Task<ModelInfo> ModelAsync(string name, CancellationToken ct = default(CancellationToken))
        {
            return ModelInfo.From(await RequestAsync("GET", "v1/models/" + Uri.EscapeDataString(name), null, ct).ConfigureAwait(false));
        }

        public async Task<Example> ExampleAsync(string skeleton, string cls, string model = null, int frames = 0,
                                                CancellationToken ct = default(CancellationToken))
        {
            var q = new List<string>();
            if (model != null) q.Add("model=" + Uri.EscapeDataString(model));
            if (frames > 0) q.Add("frames=" + frames);
            string path = "v1/examples/" + Uri.EscapeDataString(skeleton) + "/" + Uri.EscapeDataString(cls) +
                          (q.Count > 0 ? "?" + string.Join("&", q.ToArray()) : "");
            var d = Json.Obj(await RequestAsync("GET", path, null, ct).ConfigureAwait(false), "example");
            object rs = Json.Get(d, "reactor_start");
            return new Example
            {
                Model = Json.Str(d, "model"),
                Actor = Json.Motion(Json.Get(d, "actor"), "actor"),
                ReactorStart = rs == null ? null : Json.Pose(rs, "reactor_start"),
                Raw = d,
            };
        }

        /// <summary>POST /v1/react: the reaction to a whole actor sequence [T][J][3].</summary>
        public async Task<ReactResult> ReactAsync(float[][][] actor, string model = null, float[][] reactorStart = null,
                                                  bool classes = false, bool attention = false,
                                                  CancellationToken ct = default(CancellationToken))
        {
            var body = new Dictionary<string, object> { { "actor", actor } };
            if (model != null) body["model"] = model;
            var want = new List<object>();
            if (classes) want.Add("classes");
            if (attention) want.Add("attention");
            if (want.Count > 0) body["return"] = want;
            if (reactorStart != null) body["reactor_start"] = reactorStart;
            var d = Json.Obj(await RequestAsync("POST", "v1/react", body, ct).ConfigureAwait(false), "reaction");
            object att = Json.Get(d, "attention");
            object realism = Json.Get(d, "realism");
            float[][] attRows = null;
            if (att != null)
            {
                var rows = Json.Arr(att, "attention");
                attRows = new float[rows.Count][];
                for (int t = 0; t < rows.Count; t++) attRows[t] = Json.Floats(rows[t], "attention");
            }
            return new ReactResult
            {
                Model = Json.Str(d, "model"),
                Frames = (int)Json.Num(d, "frames", 0),
                Joints = (int)Json.Num(d, "joints", 0),
                Reaction = Json.Motion(Json.Get(d, "reaction"), "reaction"),
                Classes = Classes.From(Json.Get(d, "classes")),
                Realism = realism is double ? (float?)(float)(double)realism : null,
                Attention = attRows,
                Raw = d,
            };
        }

        /// <summary>The ws:// URI of /v1/stream.</summary>
        public Uri StreamUri()
        {
            var b = new UriBuilder(new Uri(BaseUri, "v1/stream"));
            b.Scheme = BaseUri.Scheme == "https" ? "wss" : "ws";
            return b.Uri;
        }

        /// <summary>A started streaming session (ReactdStream.Ready is the ready message).</summary>
        public async Task<ReactdStream> StreamAsync(string model = null, float[][] reactorStart = null,
                                                    bool attention = false, bool f32 = false,
                                                    CancellationToken ct = default(CancellationToken))
        {
            var s = new ReactdStream();
            try
            {
                await s.ConnectAsync(StreamUri(), ApiKey, ct).ConfigureAwait(false);
                await s.StartAsync(model, reactorStart, attention, f32, ct).ConfigureAwait(false);
            }
            catch
            {
                s.Dispose();
                throw;
            }
            return s;
        }
    }

    /// <summary>One session on GET /v1/stream (proto/streaming.md): every
    /// message sent is answered by one message, in order.</summary>
    public class ReactdStream : IDisposable
    {
        readonly ClientWebSocket ws = new ClientWebSocket();
        public Ready Ready;
        public bool F32;
        public int Joints;
        public int? CloseCode;

        public async Task ConnectAsync(Uri uri, string apiKey = null, CancellationToken ct = default(CancellationToken))
        {
            if (apiKey != null) ws.Options.SetRequestHeader("Authorization", "Bearer " + apiKey);
            try
            {
                await ws.ConnectAsync(uri, ct).ConfigureAwait(false);
            }
            catch (WebSocketException e)
            {
                // the handshake's refusal carries the daemon's JSON error, which
                // ClientWebSocket does not show: a plain GET of the route gets it
                // (a bare GET without the upgrade headers is 400, which says nothing)
                var b = new UriBuilder(uri);
                b.Scheme = uri.Scheme == "wss" ? "https" : "http";
                using (var probe = new ReactdClient(b.Uri.GetLeftPart(UriPartial.Authority), apiKey))
                {
                    try { await probe.RequestAsync("GET", b.Path, null, ct).ConfigureAwait(false); }
                    catch (ReactdException r) { if (r.Status != 400) throw r; }
                    catch (HttpRequestException) { }
                }
                throw new WebSocketException("WebSocket: the connection to " + uri + " failed: " + e.Message);
            }
        }

        void ThrowIfClosed()
        {
            if (CloseCode != null) throw new StreamClosedException(CloseCode.Value, "");
        }

        async Task SendTextAsync(string text, CancellationToken ct)
        {
            ThrowIfClosed();
            var bytes = Encoding.UTF8.GetBytes(text);
            await ws.SendAsync(new ArraySegment<byte>(bytes), WebSocketMessageType.Text, true, ct).ConfigureAwait(false);
        }

        /// <summary>The next message: a string (text) or a byte[] (binary).</summary>
        async Task<object> ReceiveAsync(CancellationToken ct)
        {
            var buf = new byte[8192];
            using (var ms = new MemoryStream())
            {
                while (true)
                {
                    WebSocketReceiveResult r;
                    try
                    {
                        r = await ws.ReceiveAsync(new ArraySegment<byte>(buf), ct).ConfigureAwait(false);
                    }
                    catch (WebSocketException)
                    {
                        CloseCode = 1006;
                        throw new StreamClosedException(1006, "connection dropped");
                    }
                    if (r.MessageType == WebSocketMessageType.Close)
                    {
                        CloseCode = (int?)r.CloseStatus ?? 1005;
                        string reason = r.CloseStatusDescription ?? "";
                        try
                        {
                            await ws.CloseOutputAsync(WebSocketCloseStatus.NormalClosure, "", ct).ConfigureAwait(false);
                        }
                        catch (WebSocketException) { }
                        throw new StreamClosedException(CloseCode.Value, reason);
                    }
                    ms.Write(buf, 0, r.Count);
                    if (r.EndOfMessage)
                        return r.MessageType == WebSocketMessageType.Text
                            ? (object)Encoding.UTF8.GetString(ms.ToArray()) : ms.ToArray();
                }
            }
        }

        /// <summary>The next JSON message; an error message throws ReactdException.</summary>
        async Task<object> AnswerAsync(CancellationToken ct)
        {
            ThrowIfClosed();
            object m = await ReceiveAsync(ct).ConfigureAwait(false);
            if (m is byte[]) return m;
            var d = Json.Obj(Json.Parse((string)m), "message");
            if (Json.Str(d, "type") == "error")
            {
                var e = Json.Get(d, "error") as Dictionary<string, object>;
                throw new ReactdException((int)Json.Num(e, "code", 0), Json.Str(e, "type") ?? "error",
                                          Json.Str(e, "message") ?? "");
            }
            return d;
        }

        public async Task<Ready> StartAsync(string model = null, float[][] reactorStart = null, bool attention = false,
                                            bool f32 = false, CancellationToken ct = default(CancellationToken))
        {
            var msg = new Dictionary<string, object> { { "type", "start" } };
            if (model != null) msg["model"] = model;
            if (attention) msg["return"] = new List<object> { "attention" };
            if (reactorStart != null) msg["reactor_start"] = reactorStart;
            if (f32) msg["encoding"] = "f32";
            await SendTextAsync(Json.Write(msg), ct).ConfigureAwait(false);
            var d = (Dictionary<string, object>)await AnswerAsync(ct).ConfigureAwait(false);
            Ready = new Ready
            {
                Session = Json.Str(d, "session"),
                Model = Json.Str(d, "model"),
                Joints = (int)Json.Num(d, "joints", 0),
                Fps = (int)Json.Num(d, "fps", 30),
                MaxFrames = (int)Json.Num(d, "max_frames", 0),
                Encoding = Json.Str(d, "encoding") ?? "json",
            };
            F32 = Ready.Encoding == "f32";
            Joints = Ready.Joints;
            return Ready;
        }

        /// <summary>One actor pose [J][3]; the reactor's pose for the same frame
        /// (T counts frames from 0; Attention when asked for at start, json only).</summary>
        public async Task<Reaction> StepAsync(float[][] pose, CancellationToken ct = default(CancellationToken))
        {
            if (F32)
            {
                ThrowIfClosed();
                var bytes = new byte[pose.Length * 12];
                for (int j = 0; j < pose.Length; j++)
                    for (int c = 0; c < 3; c++)
                        PutFloat(bytes, 4 * (3 * j + c), pose[j][c]);
                await ws.SendAsync(new ArraySegment<byte>(bytes), WebSocketMessageType.Binary, true, ct).ConfigureAwait(false);
                var b = await AnswerAsync(ct).ConfigureAwait(false) as byte[];
                if (b == null) throw new FormatException("stream: expected a binary pose");
                var p = new float[b.Length / 12][];
                for (int j = 0; j < p.Length; j++)
                    p[j] = new[] { GetFloat(b, 12 * j), GetFloat(b, 12 * j + 4), GetFloat(b, 12 * j + 8) };
                return new Reaction { T = -1, Pose = p };
            }
            await SendTextAsync(Json.Write(new Dictionary<string, object> { { "type", "frame" }, { "pose", pose } }), ct)
                .ConfigureAwait(false);
            var d = (Dictionary<string, object>)await AnswerAsync(ct).ConfigureAwait(false);
            object att = Json.Get(d, "attention");
            return new Reaction
            {
                T = (int)Json.Num(d, "t", -1),
                Pose = Json.Pose(Json.Get(d, "pose"), "pose"),
                Attention = att == null ? null : Json.Floats(att, "attention"),
            };
        }

        /// <summary>The summary; the daemon then closes the connection (1000).</summary>
        public async Task<Summary> EndAsync(CancellationToken ct = default(CancellationToken))
        {
            await SendTextAsync("{\"type\":\"end\"}", ct).ConfigureAwait(false);
            var d = (Dictionary<string, object>)await AnswerAsync(ct).ConfigureAwait(false);
            try { await ReceiveAsync(ct).ConfigureAwait(false); }
            catch (StreamClosedException) { }
            return new Summary
            {
                Frames = (int)Json.Num(d, "frames", 0),
                Classes = Classes.From(Json.Get(d, "classes")),
                Realism = (float)Json.Num(d, "realism", double.NaN),
            };
        }

        public async Task CloseAsync(CancellationToken ct = default(CancellationToken))
        {
            if (ws.State == WebSocketState.Open)
            {
                try
                {
                    await ws.CloseAsync(WebSocketCloseStatus.NormalClosure, "", ct).ConfigureAwait(false);
                }
                catch (WebSocketException) { }
            }
        }

        public void Dispose() { ws.Dispose(); }

        static void PutFloat(byte[] b, int at, float f)
        {
            var x = BitConverter.GetBytes(f);
            if (!BitConverter.IsLittleEndian) Array.Reverse(x);
            Buffer.BlockCopy(x, 0, b, at, 4);
        }

        static float GetFloat(byte[] b, int at)
        {
            if (BitConverter.IsLittleEndian) return BitConverter.ToSingle(b, at);
            var x = new byte[4];
            Buffer.BlockCopy(b, at, x, 0, 4);
            Array.Reverse(x);
            return BitConverter.ToSingle(x, 0);
        }
    }
}
