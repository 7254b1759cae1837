// ApiCheck.cs -- is an assembly written against .NET Standard 2.1 only?
//
//   mono ApiCheck.exe Reactd.dll /usr/lib/mono/4.5/Facades/netstandard.dll
//
// Every type the assembly refers to outside itself must be one that
// netstandard.dll 2.1 exposes (Mono's facade: the list of the standard's
// types, each forwarded to where Mono implements it).  So a type that is in
// Mono but not in the standard (System.Web, System.Text.Json, Mono.*,
// UnityEngine.Networking, ...) is caught.  What is checked is types, not
// members: a member that Mono's type has beyond the standard's would pass
// (the facade holds no member lists).  Read with Mono.Cecil from Mono's GAC.
using System;
using System.Collections.Generic;
using System.Linq;
using Mono.Cecil;

static class ApiCheck
{
    static int Main(string[] args)
    {
        var std = ModuleDefinition.ReadModule(args[1]);
        var version = std.Assembly.Name.Version;
        if (version < new Version(2, 1))
        {
            Console.WriteLine("apicheck: " + args[1] + " is netstandard " + version + ", not 2.1");
            return 2;
        }
        var exported = new HashSet<string>(std.ExportedTypes.Select(t => t.FullName));
        foreach (var t in std.Types) exported.Add(t.FullName);
        var m = ModuleDefinition.ReadModule(args[0]);
        var bad = new SortedSet<string>();
        int n = 0;
        foreach (TypeReference r in m.GetTypeReferences())
        {
            TypeReference top = r;
            while (top.DeclaringType != null) top = top.DeclaringType;
            if (!(top.Scope is AssemblyNameReference)) continue;
            n++;
            if (!exported.Contains(top.FullName)) bad.Add(top.FullName + " (" + top.Scope.Name + ")");
        }
        foreach (string b in bad) Console.WriteLine("apicheck: not in .NET Standard " + version + ": " + b);
        Console.WriteLine("apicheck: " + n + " type references of " + m.Name + ", " + bad.Count +
                          " outside .NET Standard " + version + " (" + exported.Count + " types)");
        return bad.Count == 0 ? 0 : 1;
    }
}
