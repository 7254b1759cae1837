// ReactdStreamer.cs -- a Unity MonoBehaviour that streams the player's joints
// to reactd (/v1/stream) at the model's frame rate and poses a reactor
// character with each answer.
//
// Setup: add clients/unity as a package (Package Manager: "Add package from
// disk" on its package.json, or a git URL with ?path=clients/unity) and import
// this sample from its Samples tab, or copy Runtime/*.cs and this file into
// Assets/ (Player Settings: Api Compatibility Level .NET Standard 2.1).  Put
// the component on any GameObject, drag the player's 8 joint transforms into
// Actor Joints in hh8 order (torso, head, shoulder_l, shoulder_r, elbow_l,
// elbow_r, hand_l, hand_r) and the reactor's into Reactor Joints (IK targets or
// markers that follow these positions).  A seeded model (hh8-online, the
// default) starts the reactor where it stands now.
//
// Unity's world is left-handed, y up, metres; reactd's is right-handed, y
// up, metres: z is negated both ways.  The await continuations run on
// Unity's main thread (UnitySynchronizationContext), so transforms are read
// and written there.
using System;
using System.Threading.Tasks;
using UnityEngine;

namespace Reactd.Samples
{
    public class ReactdStreamer : MonoBehaviour
    {
        [Tooltip("reactd's base URL")] public string url = "http://127.0.0.1:8080";
        [Tooltip("an API key when reactd runs with --api-key")] public string apiKey = "";
        [Tooltip("a causal model; hh8-online is seeded, so the reactor starts where it stands")]
        public string model = "hh8-online";
        public Transform[] actorJoints = new Transform[8];
        public Transform[] reactorJoints = new Transform[8];

        ReactdClient client;
        ReactdStream stream;
        bool running;

        static float[] ToReactd(Vector3 v) { return new[] { v.x, v.y, -v.z }; }
        static Vector3 FromReactd(float[] p) { return new Vector3(p[0], p[1], -p[2]); }

        static float[][] Read(Transform[] joints)
        {
            var pose = new float[joints.Length][];
            for (int j = 0; j < joints.Length; j++) pose[j] = ToReactd(joints[j].position);
            return pose;
        }

        async void Start()
        {
            client = new ReactdClient(url, apiKey);
            try
            {
                ModelInfo info = await client.ModelAsync(model);
                float[][] start = info.Start == "seeded" ? Read(reactorJoints) : null;
                stream = await client.StreamAsync(model, start);
                Debug.Log("reactd: session " + stream.Ready.Session + ", " + stream.Ready.Fps + " fps");
                running = true;
                float period = 1f / stream.Ready.Fps;
                int frames = 0;
                while (running && this != null && frames < stream.Ready.MaxFrames)
                {
                    float t0 = Time.realtimeSinceStartup;
                    Reaction r = await stream.StepAsync(Read(actorJoints));
                    for (int j = 0; j < reactorJoints.Length && j < r.Pose.Length; j++)
                        reactorJoints[j].position = FromReactd(r.Pose[j]);
                    frames++;
                    float wait = period - (Time.realtimeSinceStartup - t0);
                    if (wait > 0) await Task.Delay(TimeSpan.FromSeconds(wait));
                }
                if (running)
                {
                    Summary s = await stream.EndAsync();
                    Debug.Log("reactd: " + s.Frames + " frames, predicted " + s.Classes.Predicted);
                }
            }
            catch (Exception e)
            {
                Debug.LogError("reactd: " + e.Message);
            }
        }

        void OnDestroy()
        {
            running = false;
            if (stream != null) stream.Dispose();
            if (client != null) client.Dispose();
        }
    }
}
