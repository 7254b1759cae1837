// ConsoleDemo.cs -- the Unity client outside Unity (mono, dotnet): an offline
// reaction, then the same actor streamed frame by frame.
//   mcs -out:demo.exe -r:System.Net.Http clients/unity/Runtime/*.cs "clients/unity/Samples~/Console/ConsoleDemo.cs"
//   mono demo.exe http://127.0.0.1:8080
using System;
using System.Threading.Tasks;
using Reactd;

static class ConsoleDemo
{
    static void Main(string[] args) { Run(args).GetAwaiter().GetResult(); }

    static async Task Run(string[] args)
    {
        using (var c = new ReactdClient(args.Length > 0 ? args[0] : "http://127.0.0.1:8080"))
        {
            Example ex = await c.ExampleAsync("hh8", "waving", "hh8-online", 40);
            ReactResult r = await c.ReactAsync(ex.Actor, ex.Model, ex.ReactorStart, classes: true);
            Console.WriteLine("offline: " + r.Frames + " frames, predicted " + r.Classes.Predicted);
            using (ReactdStream s = await c.StreamAsync("hh8-online", ex.ReactorStart))
            {
                foreach (float[][] pose in ex.Actor)
                {
                    Reaction a = await s.StepAsync(pose);
                    if (a.T % 10 == 0) Console.WriteLine("t=" + a.T + " head y " + a.Pose[1][1]);
                }
                Summary sum = await s.EndAsync();
                Console.WriteLine("stream: " + sum.Frames + " frames, predicted " + sum.Classes.Predicted);
            }
        }
    }
}
