// UnityEngineStub.cs -- the few UnityEngine types that
// clients/unity/Samples/ReactdStreamer.cs uses, with Unity's names and
// signatures, so that mcs can compile the sample here (no Unity on this
// machine).  It checks the sample's C# and its use of the Reactd client;
// it cannot check Unity's behaviour, and a signature of Unity's that changed
// would not show here.
namespace UnityEngine
{
    public class Object { public static implicit operator bool(Object o) { return o != null; } }
    public class Component : Object { public Transform transform; public GameObject gameObject; }
    public class Behaviour : Component { public bool enabled = true; }
    public class MonoBehaviour : Behaviour { }
    public class GameObject : Object { }
    public class Transform : Component { public Vector3 position; public Quaternion rotation; }
    public struct Quaternion { public float x, y, z, w; }
    public struct Vector3
    {
        public float x, y, z;
        public Vector3(float x, float y, float z) { this.x = x; this.y = y; this.z = z; }
    }
    public static class Debug
    {
        public static void Log(object message) { System.Console.WriteLine(message); }
        public static void LogError(object message) { System.Console.Error.WriteLine(message); }
    }
    public static class Time { public static float realtimeSinceStartup { get { return 0f; } } }
    [System.AttributeUsage(System.AttributeTargets.Field)]
    public class TooltipAttribute : System.Attribute { public TooltipAttribute(string tooltip) { } }
}
