// ReactdJson.cs -- the small JSON reader and writer of the reactd client.
//
// Why not a serializer: System.Text.Json is not part of .NET Standard 2.1
// (it is a NuGet package, and Unity ships none), Unity's JsonUtility cannot
// read nested arrays (a pose list is float[T][J][3]) nor a message whose
// shape depends on its "type", and DataContractJsonSerializer needs a
// contract class per message, works by reflection (which IL2CPP's code
// stripping breaks unless a link.xml keeps the types) and cannot read a
// {"error": ...} answer and a reaction with one contract.  The API's JSON is
// small and regular, so reading it into Dictionary / List / double / string
// / bool / null and writing it by hand is about 200 lines with no
// dependency, culture-invariant (a German locale must not write 1,5).
using System;
using System.Collections;
using System.Collections.Generic;
using System.Globalization;
using System.Text;

namespace Reactd
{
    /// <summary>Parse and write JSON: objects are Dictionary&lt;string, object&gt;,
    /// arrays List&lt;object&gt;, numbers double, and strings, bools and null as such.</summary>
    public static class Json
    {
        public static object Parse(string text)
        {
            var p = new Parser(text);
            p.Space();
            object v = p.Value(0);
            p.Space();
            if (p.Pos != text.Length) throw p.Error("trailing characters");
            return v;
        }

        public static string Write(object value)
        {
            var sb = new StringBuilder();
            WriteValue(sb, value);
            return sb.ToString();
        }

        static void WriteValue(StringBuilder sb, object v)
        {
            if (v == null) { sb.Append("null"); return; }
            if (v is string) { WriteString(sb, (string)v); return; }
            if (v is bool) { sb.Append((bool)v ? "true" : "false"); return; }
            if (v is float) { WriteNumber(sb, (float)v); return; }
            if (v is double) { WriteNumber(sb, (double)v); return; }
            if (v is int || v is long || v is short || v is byte || v is uint || v is ulong)
            {
                sb.Append(Convert.ToString(v, CultureInfo.InvariantCulture));
                return;
            }
            var dict = v as IDictionary;
            if (dict != null)
            {
                sb.Append('{');
                bool first = true;
                foreach (DictionaryEntry e in dict)
                {
                    if (!first) sb.Append(',');
                    first = false;
                    WriteString(sb, (string)e.Key);
                    sb.Append(':');
                    WriteValue(sb, e.Value);
                }
                sb.Append('}');
                return;
            }
            var list = v as IEnumerable;
            if (list != null)
            {
                sb.Append('[');
                bool first = true;
                foreach (object x in list)
                {
                    if (!first) sb.Append(',');
                    first = false;
                    WriteValue(sb, x);
                }
                sb.Append(']');
                return;
            }
            throw new ArgumentException("Json.Write: cannot write a " + v.GetType().Name);
        }

        static void WriteNumber(StringBuilder sb, double d)
        {
            if (double.IsNaN(d) || double.IsInfinity(d))
                throw new ArgumentException("Json.Write: " + d + " is not a finite number (JSON has no NaN or infinity)");
            sb.Append(d.ToString("R", CultureInfo.InvariantCulture));
        }

        static void WriteNumber(StringBuilder sb, float f)
        {
            if (float.IsNaN(f) || float.IsInfinity(f))
                throw new ArgumentException("Json.Write: " + f + " is not a finite number (JSON has no NaN or infinity)");
            sb.Append(f.ToString("R", CultureInfo.InvariantCulture));
        }

        static void WriteString(StringBuilder sb, string s)
        {
            sb.Append('"');
            foreach (char c in s)
            {
                switch (c)
                {
                    case '"': sb.Append("\\\""); break;
                    case '\\': sb.Append("\\\\"); break;
                    case '\n': sb.Append("\\n"); break;
                    case '\r': sb.Append("\\r"); break;
                    case '\t': sb.Append("\\t"); break;
                    default:
                        if (c < 0x20) sb.Append("\\u").Append(((int)c).ToString("x4"));
                        else sb.Append(c);
                        break;
                }
            }
            sb.Append('"');
        }

        sealed class Parser
        {
            readonly string s;
            public int Pos;
            public Parser(string text) { s = text ?? ""; }

            public FormatException Error(string what)
            {
                return new FormatException("JSON: " + what + " at character " + Pos);
            }

            public void Space()
            {
                while (Pos < s.Length && (s[Pos] == ' ' || s[Pos] == '\t' || s[Pos] == '\n' || s[Pos] == '\r')) Pos++;
            }

            public object Value(int depth)
            {
                if (depth > 64) throw Error("nested too deeply");
                if (Pos >= s.Length) throw Error("unexpected end");
                char c = s[Pos];
                if (c == '{') return Object(depth);
                if (c == '[') return Array(depth);
                if (c == '"') return String();
                if (c == '-' || (c >= '0' && c <= '9')) return Number();
                if (Word("true")) return true;
                if (Word("false")) return false;
                if (Word("null")) return null;
                throw Error("unexpected '" + c + "'");
            }

            bool Word(string w)
            {
                if (string.CompareOrdinal(s, Pos, w, 0, w.Length) != 0) return false;
                Pos += w.Length;
                return true;
            }

            Dictionary<string, object> Object(int depth)
            {
                var d = new Dictionary<string, object>();
                Pos++;
                Space();
                if (Pos < s.Length && s[Pos] == '}') { Pos++; return d; }
                while (true)
                {
                    Space();
                    if (Pos >= s.Length || s[Pos] != '"') throw Error("expected a key");
                    string k = String();
                    Space();
                    if (Pos >= s.Length || s[Pos] != ':') throw Error("expected ':'");
                    Pos++;
                    Space();
                    d[k] = Value(depth + 1);
                    Space();
                    if (Pos < s.Length && s[Pos] == ',') { Pos++; continue; }
                    if (Pos < s.Length && s[Pos] == '}') { Pos++; return d; }
                    throw Error("expected ',' or '}'");
                }
            }

            List<object> Array(int depth)
            {
                var a = new List<object>();
                Pos++;
                Space();
                if (Pos < s.Length && s[Pos] == ']') { Pos++; return a; }
                while (true)
                {
                    Space();
                    a.Add(Value(depth + 1));
                    Space();
                    if (Pos < s.Length && s[Pos] == ',') { Pos++; continue; }
                    if (Pos < s.Length && s[Pos] == ']') { Pos++; return a; }
                    throw Error("expected ',' or ']'");
                }
            }

            string String()
            {
                var sb = new StringBuilder();
                Pos++;
                while (true)
                {
                    if (Pos >= s.Length) throw Error("unterminated string");
                    char c = s[Pos++];
                    if (c == '"') return sb.ToString();
                    if (c != '\\') { sb.Append(c); continue; }
                    if (Pos >= s.Length) throw Error("unterminated string");
                    char e = s[Pos++];
                    switch (e)
                    {
                        case '"': sb.Append('"'); break;
                        case '\\': sb.Append('\\'); break;
                        case '/': sb.Append('/'); break;
                        case 'b': sb.Append('\b'); break;
                        case 'f': sb.Append('\f'); break;
                        case 'n': sb.Append('\n'); break;
                        case 'r': sb.Append('\r'); break;
                        case 't': sb.Append('\t'); break;
                        case 'u':
                            if (Pos + 4 > s.Length) throw Error("bad \\u escape");
                            sb.Append((char)int.Parse(s.Substring(Pos, 4), NumberStyles.HexNumber, CultureInfo.InvariantCulture));
                            Pos += 4;
                            break;
                        default: throw Error("bad escape \\" + e);
                    }
                }
            }

            double Number()
            {
                int start = Pos;
                if (s[Pos] == '-') Pos++;
                while (Pos < s.Length && "0123456789+-.eE".IndexOf(s[Pos]) >= 0) Pos++;
                double d;
                if (!double.TryParse(s.Substring(start, Pos - start), NumberStyles.Float, CultureInfo.InvariantCulture, out d))
                    throw Error("bad number");
                return d;
            }
        }

        // ---- reading helpers for the API's shapes ----------------------------------

        internal static Dictionary<string, object> Obj(object v, string what)
        {
            var d = v as Dictionary<string, object>;
            if (d == null) throw new FormatException(what + ": expected a JSON object");
            return d;
        }

        internal static object Get(Dictionary<string, object> d, string key)
        {
            object v;
            return d != null && d.TryGetValue(key, out v) ? v : null;
        }

        internal static string Str(Dictionary<string, object> d, string key)
        {
            return Get(d, key) as string;
        }

        internal static double Num(Dictionary<string, object> d, string key, double dflt)
        {
            object v = Get(d, key);
            return v is double ? (double)v : dflt;
        }

        internal static List<object> Arr(object v, string what)
        {
            var a = v as List<object>;
            if (a == null) throw new FormatException(what + ": expected a JSON array");
            return a;
        }

        internal static float[] Floats(object v, string what)
        {
            var a = Arr(v, what);
            var f = new float[a.Count];
            for (int i = 0; i < f.Length; i++)
            {
                if (!(a[i] is double)) throw new FormatException(what + "[" + i + "]: expected a number");
                f[i] = (float)(double)a[i];
            }
            return f;
        }

        internal static float[][] Pose(object v, string what)
        {
            var a = Arr(v, what);
            var p = new float[a.Count][];
            for (int j = 0; j < p.Length; j++) p[j] = Floats(a[j], what + "[" + j + "]");
            return p;
        }

        internal static float[][][] Motion(object v, string what)
        {
            var a = Arr(v, what);
            var m = new float[a.Count][][];
            for (int t = 0; t < m.Length; t++) m[t] = Pose(a[t], what + "[" + t + "]");
            return m;
        }

        internal static string[] Strings(object v)
        {
            var a = v as List<object>;
            if (a == null) return new string[0];
            var r = new string[a.Count];
            for (int i = 0; i < r.Length; i++) r[i] = a[i] as string;
            return r;
        }
    }
}
