"""The vector kernels chosen at run time (model/core/kern.h), as the programs show
them: `--version`'s second line, REACTD_KERNELS's named errors, and
/metrics' reactd_build_info gauge.  That each variant computes what the
portable one does is tests/unit/test_kernels.c's."""
import os
import re
import subprocess

import requests

from reactd_testlib import REPO, Daemon, make_models, reactd_bin

REACTGAN = os.path.join(REPO, "build", "reactgan")
VARIANTS = ("portable", "avx2", "avx512")


def run(cmd, env=None):
    e = dict(os.environ)
    e.pop("REACTD_KERNELS", None)
    e.update(env or {})
    return subprocess.run(cmd, capture_output=True, text=True, timeout=60, env=e)


def test_version_names_the_kernels():
    for exe, name in ((REACTGAN, "reactgan"), (reactd_bin(), "reactd")):
        p = run([exe, "--version"])
        assert p.returncode == 0, p.stderr
        lines = p.stdout.splitlines()
        assert re.fullmatch(rf"{name} \d+\.\d+\.\d+", lines[0]), lines
        assert lines[1] in [f"kernels {v}" for v in VARIANTS], lines


def test_forced_variants():
    """Every variant the CPU runs can be forced; portable always can."""
    best = run([REACTGAN, "--version"]).stdout.splitlines()[1].split()[1]
    for v in VARIANTS:
        p = run([REACTGAN, "--version"], {"REACTD_KERNELS": v})
        if v == "portable" or VARIANTS.index(v) <= VARIANTS.index(best):
            assert p.returncode == 0 and p.stdout.splitlines()[1] == f"kernels {v}", p.stderr
        else:  # what auto did not pick, the CPU or the build lacks
            assert p.returncode == 2
            assert re.search(rf"REACTD_KERNELS: {v} is not (supported by this CPU|in this build)",
                             p.stderr), p.stderr
    p = run([REACTGAN, "--version"], {"REACTD_KERNELS": "auto"})
    assert p.returncode == 0 and p.stdout.splitlines()[1] == f"kernels {best}"


def test_unknown_variant_is_a_named_error(tmp_path):
    for exe, name in ((REACTGAN, "reactgan"), (reactd_bin(), "reactd")):
        p = run([exe, "--version"], {"REACTD_KERNELS": "sse9"})
        assert p.returncode == 2
        assert f'{name}: REACTD_KERNELS: unknown variant "sse9"' in p.stderr, p.stderr
    p = run([reactd_bin(), "--port", "0", "--models", str(tmp_path)], {"REACTD_KERNELS": "sse9"})
    assert p.returncode == 2 and 'REACTD_KERNELS: unknown variant "sse9"' in p.stderr, p.stderr


def test_metrics_build_info(tmp_path):
    models = make_models(tmp_path / "models")
    d = Daemon(["--models", models], tmp_path / "reactd.log",
               env={"REACTD_KERNELS": "portable"}).wait_ready()
    try:
        text = requests.get(d.url("/metrics"), timeout=30).text
        assert re.search(r'^reactd_build_info\{version="\d+\.\d+\.\d+",kernels="portable"(,[a-z_]+="[^"]*")*\} 1$',
                         text, re.M), text[:2000]
        assert "kernels portable" in d.log()
    finally:
        d.stop()
