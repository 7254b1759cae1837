// ClientTest.cs -- the Unity client (clients/unity/Runtime) against a live
// reactd, built by mcs and run by mono (tests/clients/test_unity_client.py):
//
//   mono ClientTest.exe URL KEYED_URL KEY OUT_DIR
//
// Prints "ok - NAME" / "not ok - NAME: why" per test and a last line
// "N passed, M failed".  Writes OUT_DIR/react.json (the offline reaction it
// read, written back by the client's JSON writer) and OUT_DIR/stream.json
// (the streamed poses) for the driver to compare with its own requests.
using System;
using System.Collections.Generic;
using System.Globalization;
using System.IO;
using System.Threading;
using System.Threading.Tasks;
using Reactd;

static class ClientTest
{
    static int passed, failed;

    static void Check(bool cond, string what)
    {
        if (!cond) throw new Exception(what);
    }

    static async Task Test(string name, Func<Task> body)
    {
        try
        {
            await body();
            passed++;
            Console.WriteLine("ok - " + name);
        }
        catch (Exception e)
        {
            failed++;
            Console.WriteLine("not ok - " + name + ": " + e.GetType().Name + ": " + e.Message);
            Console.WriteLine("    " + e.StackTrace?.Replace("\n", "\n    "));
        }
    }

    static async Task<T> Throws<T>(Func<Task> body) where T : Exception
    {
        try { await body(); }
        catch (T e) { return e; }
        throw new Exception("expected a " + typeof(T).Name);
    }

    static double MaxDiff(float[][][] a, float[][][] b)
    {
        double m = 0;
        for (int t = 0; t < a.Length; t++)
            for (int j = 0; j < a[t].Length; j++)
                for (int c = 0; c < 3; c++) m = Math.Max(m, Math.Abs(a[t][j][c] - b[t][j][c]));
        return m;
    }

    static void Main(string[] args)
    {
        // numbers must not follow the machine's locale (a comma decimal separator)
        Thread.CurrentThread.CurrentCulture = new CultureInfo("de-DE");
        Run(args[0], args[1], args[2], args[3]).GetAwaiter().GetResult();
        Console.WriteLine(passed + " passed, " + failed + " failed");
        Environment.Exit(failed == 0 ? 0 : 1);
    }

    static async Task Run(string url, string keyedUrl, string key, string outDir)
    {
        var c = new ReactdClient(url);
        Example ex = null;
        ReactResult off = null;

        await Test("health and models", async () =>
        {
            Check(await c.HealthAsync() == "ok", "health");
            ModelInfo[] ms = await c.ModelsAsync();
            Check(ms.Length == 3 && ms[0].Name == "hh8" && ms[0].Default && !ms[1].Default, "models");
            Check(ms[1].Name == "hh8-online" && ms[1].Start == "seeded" && ms[1].Attention == "causal", "hh8-online");
            Check(ms[2].Joints == 15 && ms[2].Skeleton == "sbu15" && ms[2].Bones.Length > 10, "sbu15");
            Check(ms[0].JointNames[1] == "head" && ms[0].Labels[ms[0].Labels.Length - 1] == "synthesized", "names");
            ModelInfo one = await c.ModelAsync("hh8-online");
            Check(one.Fps == 30 && one.Joints == 8, "one model");
            var e = await Throws<ReactdException>(() => c.ModelAsync("nope"));
            Check(e.Status == 404 && e.Type == "not_found" && e.Message == "model: unknown model \"nope\"", e.ToString());
        });

        await Test("an example and its offline reaction", async () =>
        {
            ex = await c.ExampleAsync("hh8", "waving", "hh8-online", 20);
            Check(ex.Model == "hh8-online" && ex.Actor.Length == 20 && ex.Actor[0].Length == 8, "example");
            Check(ex.ReactorStart != null && ex.ReactorStart.Length == 8, "reactor_start");
            off = await c.ReactAsync(ex.Actor, ex.Model, ex.ReactorStart, classes: true, attention: true);
            Check(off.Frames == 20 && off.Joints == 8 && off.Reaction.Length == 20, "shape");
            Check(off.Classes.Labels.Length == off.Classes.Probabilities.Length, "classes");
            float sum = 0;
            foreach (float p in off.Classes.Probabilities) sum += p;
            Check(Math.Abs(sum - 1) < 1e-4, "probabilities sum to " + sum);
            Check(off.Attention.Length == 20 && off.Attention[19].Length == 20, "attention");
            Check(off.Realism.HasValue && off.Realism > 0 && off.Realism < 1, "realism");
            File.WriteAllText(Path.Combine(outDir, "react.json"), Json.Write(new Dictionary<string, object> {
                { "actor", ex.Actor }, { "reactor_start", ex.ReactorStart }, { "reaction", off.Reaction } }));
            var zero = await c.ReactAsync(ex.Actor, "hh8");
            Check(zero.Model == "hh8" && zero.Classes == null && zero.Attention == null && zero.Realism == null, "no extras");
        });

        await Test("error answers", async () =>
        {
            var e = await Throws<ReactdException>(() => c.ReactAsync(ex.Actor, "hh8-online"));
            Check(e.Status == 400 && e.Message.StartsWith("reactor_start: required by this model"), e.ToString());
            e = await Throws<ReactdException>(() => c.ReactAsync(new[] { new[] { new[] { 0f, 1f } } }, "hh8"));
            Check(e.Status == 400 && e.Type == "invalid_request", e.ToString());
            e = await Throws<ReactdException>(() => c.ExampleAsync("hh8", "dancing"));
            Check(e.Status == 404, e.ToString());
            var none = new ReactdClient("http://127.0.0.1:9");
            await Throws<System.Net.Http.HttpRequestException>(() => none.HealthAsync());
        });

        await Test("JSON: escapes, nesting, numbers, refusals", async () =>
        {
            var v = (Dictionary<string, object>)Json.Parse("{\"a\":[1,-2.5e-3,true,false,null],\"s\":\"q\\\"\\\\\\n\\u00e9\"}");
            var a = (List<object>)v["a"];
            Check((double)a[0] == 1 && (double)a[1] == -0.0025 && (bool)a[2] && !(bool)a[3] && a[4] == null, "values");
            Check((string)v["s"] == "q\"\\\n\u00e9", "string");
            Check(Json.Write(new Dictionary<string, object> { { "x", 1.5f }, { "s", "a\"b" } }) == "{\"x\":1.5,\"s\":\"a\\\"b\"}",
                  Json.Write(new Dictionary<string, object> { { "x", 1.5f } }));
            Check(Json.Write(new[] { 0.1f, 1e-7f, -3f }) == "[0.1,1E-07,-3]", Json.Write(new[] { 0.1f, 1e-7f, -3f }));
            foreach (string bad in new[] { "{", "[1,]", "{\"a\" 1}", "tru", "[1] 2", "\"x" })
                await Throws<FormatException>(() => { Json.Parse(bad); return Task.FromResult(0); });
            await Throws<ArgumentException>(() => { Json.Write(new[] { float.NaN }); return Task.FromResult(0); });
        });

        await Test("stream: JSON frames with attention are the offline causal reaction", async () =>
        {
            using (ReactdStream s = await c.StreamAsync("hh8-online", ex.ReactorStart, attention: true))
            {
                Check(s.Ready.Joints == 8 && s.Ready.Fps == 30 && s.Ready.MaxFrames == 1024 && s.Ready.Session.Length == 16, "ready");
                var poses = new float[ex.Actor.Length][][];
                for (int t = 0; t < ex.Actor.Length; t++)
                {
                    Reaction r = await s.StepAsync(ex.Actor[t]);
                    Check(r.T == t && r.Attention.Length == t + 1, "frame " + t);
                    poses[t] = r.Pose;
                }
                Check(MaxDiff(poses, off.Reaction) < 1e-4, "stream vs offline: " + MaxDiff(poses, off.Reaction));
                File.WriteAllText(Path.Combine(outDir, "stream.json"), Json.Write(poses));
                Summary sum = await s.EndAsync();
                Check(sum.Frames == 20 && sum.Classes.Predicted != null && sum.Realism > 0, "summary");
                Check(s.CloseCode == 1000, "closed with " + s.CloseCode);
                var e = await Throws<StreamClosedException>(() => s.StepAsync(ex.Actor[0]));
                Check(e.Code == 1000, "closed");
            }
        });

        await Test("stream: f32 binary frames", async () =>
        {
            using (ReactdStream s = await c.StreamAsync("hh8-online", ex.ReactorStart, f32: true))
            {
                Check(s.F32, "f32 mode");
                var poses = new float[5][][];
                for (int t = 0; t < 5; t++) poses[t] = (await s.StepAsync(ex.Actor[t])).Pose;
                var head = new float[5][][];
                Array.Copy(off.Reaction, head, 5);
                Check(poses[0].Length == 8 && MaxDiff(poses, head) < 1e-4, "f32 vs offline");
                Check((await s.EndAsync()).Frames == 5, "summary");
            }
        });

        await Test("stream: refused start, a bad frame leaves the session as it was", async () =>
        {
            var e = await Throws<ReactdException>(() => c.StreamAsync("hh8-online"));
            Check(e.Status == 400 && e.Message == "reactor_start: required by this model", e.ToString());
            e = await Throws<ReactdException>(() => c.StreamAsync("nope"));
            Check(e.Status == 404, e.ToString());
            e = await Throws<ReactdException>(() => c.StreamAsync("hh8-online", ex.ReactorStart, attention: true, f32: true));
            Check(e.Status == 400, e.ToString());
            using (ReactdStream s = await c.StreamAsync("hh8"))
            {
                e = await Throws<ReactdException>(() => s.StepAsync(new[] { new[] { 0f, 1.1f, 0f } }));
                Check(e.Message == "pose: expected 8 joints, got 1", e.Message);
                Check((await s.StepAsync(ex.Actor[0])).T == 0, "after the error");
                await s.CloseAsync();
            }
        });

        await Test("API key: HTTP and the WebSocket handshake", async () =>
        {
            var e = await Throws<ReactdException>(() => new ReactdClient(keyedUrl).ModelsAsync());
            Check(e.Status == 401, e.ToString());
            var e2 = await Throws<ReactdException>(() => new ReactdClient(keyedUrl).StreamAsync("hh8"));
            Check(e2.Status == 401 && e2.Type == "unauthorized", e2.ToString());
            var k = new ReactdClient(keyedUrl, key);
            Check((await k.ModelsAsync()).Length == 3, "models with the key");
            using (ReactdStream s = await k.StreamAsync("hh8"))
            {
                await s.StepAsync(ex.Actor[0]);
                Check((await s.EndAsync()).Frames == 1, "summary");
            }
        });
    }
}
