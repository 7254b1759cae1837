"""clients/python as a package: `pip install ./clients/python` into a fresh
venv, offline (--no-index, --no-build-isolation: the build uses Debian's
setuptools and wheel through --system-site-packages), then what got
installed: the module, its version, the `reactd-client` entry point, the
wheel's metadata.  The client's behaviour is tests/clients/test_python_client.py,
which tests/run runs under this kind of venv's python."""
import os
import re
import shutil
import subprocess
import sys
import zipfile

import pytest

HERE = os.path.dirname(os.path.abspath(__file__))
REPO = os.path.dirname(os.path.dirname(HERE))
PKG = os.path.join(REPO, "clients", "python")
PY = "/usr/bin/python3" if os.access("/usr/bin/python3", os.X_OK) else sys.executable


def run(cmd, **kw):
    p = subprocess.run(cmd, capture_output=True, text=True, timeout=300, **kw)
    return p


def source_version():
    with open(os.path.join(PKG, "reactd_client.py")) as f:
        return re.search(r'^__version__ = "([^"]+)"', f.read(), re.M).group(1)


@pytest.fixture(scope="module")
def venv(tmp_path_factory):
    d = tmp_path_factory.mktemp("venv") / "v"
    p = run([PY, "-m", "venv", "--system-site-packages", str(d)])
    assert p.returncode == 0, f"python3 -m venv: {p.stderr} (Debian: apt-get install python3-venv)"
    # a copy of the package directory, so that the build's files stay out of the tree
    src = tmp_path_factory.mktemp("src") / "python"
    shutil.copytree(PKG, src, ignore=shutil.ignore_patterns("build", "*.egg-info", "__pycache__"))
    p = run([str(d / "bin" / "pip"), "install", "--no-index", "--no-build-isolation",
             "--disable-pip-version-check", str(src)])
    assert p.returncode == 0, p.stdout + p.stderr
    return d


def test_installed_module(venv, tmp_path):
    p = run([str(venv / "bin" / "python"), "-c",
             "import reactd_client as rc, sys; print(rc.__version__); print(rc.__file__)"],
            cwd=str(tmp_path))
    assert p.returncode == 0, p.stderr
    version, path = p.stdout.split()
    assert version == source_version()
    assert path.startswith(str(venv)) and "site-packages" in path


def test_pip_metadata(venv):
    p = run([str(venv / "bin" / "pip"), "show", "-f", "reactd-client"])
    assert p.returncode == 0, p.stderr
    meta = dict(ln.split(": ", 1) for ln in p.stdout.splitlines() if ": " in ln)
    assert meta["Name"] == "reactd-client" and meta["Version"] == source_version()
    assert meta["Requires"] == ""  # the standard library only
    assert "reactd_client.py" in p.stdout


def test_entry_point(venv):
    exe = venv / "bin" / "reactd-client"
    assert os.access(exe, os.X_OK)
    p = run([str(exe), "--version"])
    assert p.returncode == 0 and p.stdout.strip() == "reactd-client " + source_version()
    p = run([str(exe), "--help"])
    assert p.returncode == 0
    for cmd in ("health", "models", "examples", "react", "stream", "--url"):
        assert cmd in p.stdout
    p = run([str(exe), "health", "--url", "http://127.0.0.1:9"])
    assert p.returncode == 2 and "reactd_client:" in p.stderr


def test_wheel(tmp_path):
    src = tmp_path / "python"
    shutil.copytree(PKG, src, ignore=shutil.ignore_patterns("build", "*.egg-info", "__pycache__"))
    p = run([PY, "-m", "pip", "wheel", "--no-index", "--no-build-isolation", "--no-deps",
             "--disable-pip-version-check", "-w", str(tmp_path / "dist"), str(src)])
    assert p.returncode == 0, p.stdout + p.stderr
    (whl,) = (tmp_path / "dist").glob("*.whl")
    assert whl.name == f"reactd_client-{source_version()}-py3-none-any.whl"
    with zipfile.ZipFile(whl) as z:
        names = z.namelist()
        info = next(n for n in names if n.endswith(".dist-info/entry_points.txt"))
        assert "reactd-client = reactd_client:main" in z.read(info).decode()
        meta = z.read(next(n for n in names if n.endswith(".dist-info/METADATA"))).decode()
    assert "reactd_client.py" in names
    assert "Requires-Python: >=3.8" in meta and "Requires-Dist" not in meta


def test_uninstall(venv):
    p = run([str(venv / "bin" / "pip"), "uninstall", "-y", "reactd-client"])
    assert p.returncode == 0, p.stderr
    assert not (venv / "bin" / "reactd-client").exists()
