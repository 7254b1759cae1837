"""scripts/check_deps.py against trees made to break its rules: the check
that tests/run runs on the real tree must fail on an include cycle between
the units of one module (the http <-> stream kind the struct server of
server/server.h removed) and on an include the deps block does not allow."""
import os
import shutil
import subprocess
import sys

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
DIRS = ["model/core", "model/nn", "model/infer", "model/train", "model/data", "model/eval",
        "tools/reactgan", "proto", "server", "clients/c"]


def copy_tree(dst):
    for d in DIRS:
        os.makedirs(os.path.join(dst, d), exist_ok=True)
        for n in os.listdir(os.path.join(ROOT, d)):
            if n.endswith((".c", ".h")):
                shutil.copy(os.path.join(ROOT, d, n), os.path.join(dst, d, n))
    os.makedirs(os.path.join(dst, "docs"))
    shutil.copy(os.path.join(ROOT, "docs", "architecture.md"), os.path.join(dst, "docs"))


def check(tree):
    p = subprocess.run([sys.executable, os.path.join(ROOT, "scripts", "check_deps.py"),
                        "--root", str(tree)], capture_output=True, text=True, timeout=120)
    return p.returncode, p.stdout


def prepend(path, line):
    with open(path) as f:
        text = f.read()
    with open(path, "w") as f:
        f.write(line + "\n" + text)


def test_the_tree_passes(tmp_path):
    copy_tree(tmp_path)
    rc, out = check(tmp_path)
    assert rc == 0 and out.rstrip().endswith("3 passed, 0 failed"), out


def test_a_cycle_of_units_fails(tmp_path):
    copy_tree(tmp_path)
    prepend(tmp_path / "server" / "stream.h", '#include "http.h"')  # http.c includes stream.h
    rc, out = check(tmp_path)
    assert rc == 1, out
    assert "FAIL no include cycle between the units of one module" in out, out
    assert "server/http -> server/stream" in out, out


def test_an_include_outside_the_rules_fails(tmp_path):
    copy_tree(tmp_path)
    prepend(tmp_path / "server" / "routes_v1.c", '#include "model.h"')
    rc, out = check(tmp_path)
    assert rc == 1 and "server/routes_v1.c (server) includes model/core/model.h (core)" in out, out
