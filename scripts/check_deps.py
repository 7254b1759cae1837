#!/usr/bin/env python3
"""check_deps.py -- the module dependencies of docs/architecture.md, checked
against the #include lines of the tree.

docs/architecture.md holds a block

    ```deps
    MODULE: WHAT IT MAY INCLUDE ...
    ```

where each entry on the right is a module (all its headers) or one header
given by path (model/core/react.h).  A module is a set of files by
directory (MODULES below).  The check resolves every `#include "x.h"` the way
the Makefile's -I flags do (the file's own directory first, then the
folders of model/, then proto/), and fails when

  - a file includes a header of a module its line does not allow,
  - an include resolves to no file of the tree,
  - files of two different modules are on one include cycle,
  - units of one module are on one include cycle (a unit is x.c with x.h:
    x.c including y.h and y.c including x.h make the two one unit in all
    but name, which is what struct server in http.h did to http, routes and
    stream, and rg_fail in model.h to model and params).

    scripts/check_deps.py            prints the module graph and the verdict,
                                     "N passed, M failed" last (tests/run)
    scripts/check_deps.py --root D   the same for the tree at D
"""
import os
import re
import sys

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
if len(sys.argv) == 3 and sys.argv[1] == "--root":  # another tree (tests/integration/test_deps.py)
    REPO = os.path.abspath(sys.argv[2])
# module name -> directory whose *.c / *.h belong to it (not recursive)
MODULES = {
    "core": "model/core",
    "nn": "model/nn",
    "infer": "model/infer",
    "train": "model/train",
    "data": "model/data",
    "eval": "model/eval",
    "proto": "proto",
    "tools": "tools/reactgan",
    "server": "server",
    "clients": "clients/c",
}
# the Makefile's -Imodel/core ... -Imodel/eval -Iproto, after the file's own dir
SEARCH = ["model/core", "model/nn", "model/infer", "model/train", "model/data", "model/eval",
          "proto"]
PUBLIC = "model/core/react.h"
INCLUDE = re.compile(r'^\s*#\s*include\s+"([^"]+)"', re.M)


def read_rules():
    with open(os.path.join(REPO, "docs", "architecture.md"), encoding="utf-8") as f:
        text = f.read()
    m = re.search(r"^```deps\n(.*?)^```", text, re.M | re.S)
    if not m:
        sys.exit("docs/architecture.md: no ```deps block")
    rules = {}
    for line in m.group(1).splitlines():
        line = line.split("#", 1)[0].strip()
        if not line:
            continue
        name, _, allowed = line.partition(":")
        rules[name.strip()] = allowed.split()
    unknown = set(rules) - set(MODULES)
    if unknown or set(MODULES) - set(rules):
        sys.exit(f"docs/architecture.md deps block: modules {sorted(unknown)} unknown, "
                 f"{sorted(set(MODULES) - set(rules))} missing")
    return rules


def files():
    out = {}
    for mod, d in MODULES.items():
        for n in sorted(os.listdir(os.path.join(REPO, d))):
            if n.endswith((".c", ".h")):
                out[f"{d}/{n}"] = mod
    return out


def resolve(src, name, known):
    for d in [os.path.dirname(src)] + SEARCH:
        p = os.path.normpath(f"{d}/{name}")
        if p in known:
            return p
    return None


def allowed(rule, target, target_mod):
    return any(r == target_mod or r == target for r in rule)


def sccs(graph):
    """Tarjan's strongly connected components (iterative), those of size > 1."""
    index, low, on, stack, out, counter = {}, {}, set(), [], [], [0]
    for root in graph:
        if root in index:
            continue
        work = [(root, iter(graph[root]))]
        index[root] = low[root] = counter[0]
        counter[0] += 1
        stack.append(root)
        on.add(root)
        while work:
            v, it = work[-1]
            for w in it:
                if w not in index:
                    index[w] = low[w] = counter[0]
                    counter[0] += 1
                    stack.append(w)
                    on.add(w)
                    work.append((w, iter(graph[w])))
                    break
                if w in on:
                    low[v] = min(low[v], index[w])
            else:
                work.pop()
                if work:
                    low[work[-1][0]] = min(low[work[-1][0]], low[v])
                if low[v] == index[v]:
                    comp = []
                    while True:
                        w = stack.pop()
                        on.discard(w)
                        comp.append(w)
                        if w == v:
                            break
                    if len(comp) > 1:
                        out.append(sorted(comp))
    return out


def main():
    rules = read_rules()
    known = files()
    edges = {f: set() for f in known}
    problems, mod_edges = [], set()
    for f, mod in known.items():
        with open(os.path.join(REPO, f), encoding="utf-8") as fh:
            text = fh.read()
        for name in INCLUDE.findall(text):
            t = resolve(f, name, known)
            if t is None:
                problems.append(f'{f}: #include "{name}" is no file of the tree')
                continue
            edges[f].add(t)
            tm = known[t]
            if tm != mod:
                # a header the rule names by path is shown by path
                mod_edges.add((mod, t if t in rules[mod] else tm))
            if not allowed(rules[mod] + [mod], t, tm):
                problems.append(f'{f} ({mod}) includes {t} ({tm}): not in "{mod}: '
                                f'{" ".join(rules[mod])}"')
    checks = []
    checks.append(("every include follows docs/architecture.md's deps block", not problems))

    # Units: x.c and x.h of one directory are one unit; any cycle of units
    # fails, one across modules and one within a module alike.
    # (the public header is a unit of its own: react.c is one implementation
    # behind it among several, not its owner)
    unit = {f: f if f == PUBLIC else f.rsplit(".", 1)[0] for f in known}
    ugraph = {}
    for f, ts in edges.items():
        ugraph.setdefault(unit[f], set()).update(unit[t] for t in ts if unit[t] != unit[f])
    for u in list(ugraph):
        for t in ugraph[u]:
            ugraph.setdefault(t, set())
    cross, within = [], []
    for comp in sccs(ugraph):
        mods = {known.get(u, known.get(u + ".h", known.get(u + ".c"))) for u in comp}
        (cross if len(mods) > 1 else within).append(comp)
    checks.append(("no include cycle between files of different modules", not cross))
    checks.append(("no include cycle between the units of one module", not within))

    print("module dependencies found (module -> what it includes):")
    for mod in MODULES:
        outs = sorted(t for m, t in mod_edges if m == mod)
        print(f"  {mod:8s} -> {' '.join(outs) if outs else '(nothing outside itself)'}")
    for p in problems:
        print("  !! " + p)
    for comp in cross:
        print("  !! cycle across modules: " + " -> ".join(comp))
    for comp in within:
        print("  !! cycle of units inside one module: " + " -> ".join(comp))
    for name, ok in checks:
        print(("ok   " if ok else "FAIL ") + name)
    failed = sum(not ok for _, ok in checks)
    print(f"{len(checks) - failed} passed, {failed} failed")
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
