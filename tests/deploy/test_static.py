"""Static checks of deploy/: the Dockerfile (no Docker engine here), the
Kubernetes manifests (a schema check with kubernetes-models from npm when it
can be installed, and a structural check that always runs), the systemd
units (systemd-analyze), the nginx config (nginx -t)."""
import hashlib
import json
import os
import re
import shutil
import subprocess

import pytest
import yaml

from deploy_testlib import DEPLOY, HERE, REPO, itest, nginx_bin, reactd_env_vars, reactd_routes
from deploy_testlib import render_nginx_conf

DOCKERFILE = os.path.join(DEPLOY, "docker", "Dockerfile")
K8S = os.path.join(DEPLOY, "k8s")
SYSTEMD = os.path.join(DEPLOY, "systemd")
OTHER_ENV = {"OPENBLAS_NUM_THREADS"}  # environment that is not a reactd flag


# ---- Dockerfile ---------------------------------------------------------------

def dockerfile(path=DOCKERFILE):
    """[(INSTRUCTION, text)] with continuations joined, comments dropped."""
    out, cur = [], ""
    with open(path) as f:
        for raw in f:
            line = raw.rstrip("\n")
            if line.strip().startswith("#"):
                continue
            if line.endswith("\\"):
                cur += line[:-1] + " "
                continue
            cur += line
            if cur.strip():
                word, _, rest = cur.strip().partition(" ")
                out.append((word.upper(), rest.strip()))
            cur = ""
    assert not cur.strip(), "Dockerfile ends inside a continuation"
    return out


def stages():
    """[{from, name, instrs}] per FROM."""
    st = []
    for ins, arg in dockerfile():
        if ins == "FROM":
            parts = arg.split()
            st.append({"from": parts[0], "name": parts[2] if len(parts) > 2 else None,
                       "instrs": []})
        else:
            assert st, f"{ins} before FROM"
            st[-1]["instrs"].append((ins, arg))
    return st


def apt_packages(stage):
    pk = []
    for ins, arg in stage["instrs"]:
        if ins != "RUN":
            continue
        for cmd in re.split(r"&&|;", arg):
            m = re.search(r"apt-get\s+install\s+(.*)", cmd)
            if m:
                pk += [w for w in m.group(1).split() if not w.startswith("-")]
    return pk


def env_of(stage):
    env = {}
    for ins, arg in stage["instrs"]:
        if ins == "ENV":
            for k, v in re.findall(r"(\w+)=(\S+)", arg):
                env[k] = v
    return env


def one(stage, ins):
    v = [a for i, a in stage["instrs"] if i == ins]
    assert len(v) == 1, f"expected one {ins}, got {v}"
    return v[0]


def test_dockerfile_stages_are_bookworm():
    st = stages()
    assert len(st) == 2, "a build stage and a runtime stage"
    assert st[0]["from"] == "debian:12" and st[0]["name"] == "build"
    assert st[1]["from"] in ("debian:12", "debian:12-slim", "debian:bookworm-slim")


def test_dockerfile_build_deps_are_the_readmes():
    """The build stage installs the README's build packages (no test-only ones)."""
    with open(os.path.join(REPO, "README.md")) as f:
        readme = f.read()
    m = re.search(r"apt-get install -y (.*?)\n(?!\s)", readme, re.S)
    assert m, "no apt-get install line in README.md"
    readme_pk = set(re.sub(r"\\\n", " ", m.group(1)).split())
    build_pk = set(apt_packages(stages()[0]))
    assert build_pk <= readme_pk, f"not in the README: {build_pk - readme_pk}"
    for need in ("build-essential", "libcjson-dev", "libopenblas-dev", "libmicrohttpd-dev",
                 "libpng-dev", "nettle-dev"):
        assert need in build_pk, need


def apt_cache_ok():
    if not shutil.which("apt-cache"):
        return False
    p = subprocess.run(["apt-cache", "show", "--no-all-versions", "libc6"], capture_output=True,
                       timeout=60)
    return p.returncode == 0


def test_dockerfile_packages_exist_in_debian():
    if not apt_cache_ok():
        pytest.skip("apt-cache has no package lists here (apt-get update first)")
    want = {p for stage in stages() for p in apt_packages(stage)}
    p = subprocess.run(["apt-cache", "show", "--no-all-versions", *sorted(want)],
                       capture_output=True, text=True, timeout=120)
    found = set(re.findall(r"^Package: (\S+)", p.stdout, re.M))
    # a virtual package with one provider would show that provider: none here
    assert want <= found, f"not in Debian: {sorted(want - found)}\n{p.stderr}"


def test_dockerfile_runtime_has_every_linked_library():
    """Each shared library the built binaries load comes from a package the
    runtime stage installs, or from one of their dependencies, or from the
    base image's essential packages."""
    if not apt_cache_ok() or not shutil.which("ldd") or not shutil.which("dpkg"):
        pytest.skip("needs ldd, dpkg and apt-cache package lists")
    runtime = apt_packages(stages()[1])
    p = subprocess.run(["apt-cache", "depends", "--recurse", "--no-recommends", "--no-suggests",
                        "--no-conflicts", "--no-breaks", "--no-replaces", "--no-enhances",
                        *runtime], capture_output=True, text=True, timeout=120)
    assert p.returncode == 0, p.stderr
    closure = {ln.strip().split(":")[0] for ln in p.stdout.splitlines() if not ln.startswith(" ")}
    closure |= {ln.split(":", 1)[1].strip().strip("<>").split(":")[0]
                for ln in p.stdout.splitlines() if "Depends:" in ln}
    base = {"libc6", "libgcc-s1", "libstdc++6", "zlib1g"}  # essential in debian:12-slim
    bins = [itest.reactd_bin(), os.path.join(os.path.dirname(itest.reactd_bin()), "reactgan")]
    libs = {}
    for b in bins:
        out = subprocess.run(["ldd", b], capture_output=True, text=True, timeout=30).stdout
        for lib in re.findall(r"=>\s+(/\S+)", out):
            libs.setdefault(lib, os.path.basename(b))
    # dpkg knows a library by the path its package installed (merged /usr:
    # /lib/x86_64-linux-gnu or /usr/lib/x86_64-linux-gnu): ask by base name
    q = subprocess.run(["dpkg", "-S", *sorted({"*/" + os.path.basename(x) for l in libs
                                                 for x in (l, os.path.realpath(l))})],
                       capture_output=True, text=True, timeout=60)
    owner = {}
    for ln in q.stdout.splitlines():
        pkgs, _, path = ln.partition(": ")
        owner[path.strip()] = pkgs.split(",")[0].split(":")[0].strip()

    def owner_of(lib):
        for path in (lib, os.path.realpath(lib)):
            for cand in (path, "/usr" + path, path.removeprefix("/usr")):
                if cand in owner:
                    return owner[cand]
        return None

    for lib, b in sorted(libs.items()):
        o = owner_of(lib)
        assert o, f"{b}: {lib} belongs to no package"
        assert o in closure or o in base, \
            f"{b} needs {lib} from {o}, which the runtime stage lacks"


def test_dockerfile_copies_build_with_the_makefile():
    """The build stage copies what `make build/reactd build/reactgan` needs
    (a dry run in a tree of just those paths finds every prerequisite), and
    the runtime stage copies the Makefile's outputs to the ENTRYPOINT path."""
    build, run = stages()
    with open(os.path.join(REPO, "Makefile")) as f:
        mk = f.read()
    bdir = re.search(r"^B\s*\?=\s*(\S+)", mk, re.M).group(1)
    assert re.search(r"^\$\(B\)/reactd:", mk, re.M) and re.search(r"^\$\(B\)/reactgan:", mk, re.M)
    workdir = one(build, "WORKDIR")
    make = [a for i, a in build["instrs"] if i == "RUN" and "make" in a.split()]
    assert make, "no make in the build stage"
    targets = re.findall(r"\S+/\S+", make[0].split("make", 1)[1])
    assert set(targets) == {f"{bdir}/reactd", f"{bdir}/reactgan"}, make[0]

    copied = []
    for ins, arg in build["instrs"]:
        if ins == "COPY":
            *srcs, _dst = arg.split()
            copied += [s.rstrip("/") for s in srcs]
    import tempfile
    with tempfile.TemporaryDirectory() as t:
        for s in copied:
            src = os.path.join(REPO, s)
            assert os.path.exists(src), f"COPY {s}: not in the repository"
            # symlinks stay links, as COPY keeps them: one whose target is not
            # copied too is dangling in the image, and make -n says so
            if os.path.isdir(src):
                shutil.copytree(src, os.path.join(t, s), symlinks=True,
                                ignore=shutil.ignore_patterns("weights", "*.o", "*.safetensors"))
            else:
                os.makedirs(os.path.dirname(os.path.join(t, s)), exist_ok=True)
                shutil.copy(src, os.path.join(t, s), follow_symlinks=False)
        p = subprocess.run(["make", "-n", *targets], cwd=t, capture_output=True, text=True,
                           timeout=60)
        assert p.returncode == 0, f"make -n in the build stage's tree:\n{p.stderr}"

    cp = [a for i, a in run["instrs"] if i == "COPY" and "--from=build" in a]
    assert cp, "the runtime stage copies nothing from the build stage"
    parts = cp[0].split()
    srcs, dst = [s for s in parts[:-1] if not s.startswith("--")], parts[-1]
    assert f"{workdir.rstrip('/')}/{bdir}/reactd" in srcs, srcs
    entry = json.loads(one(run, "ENTRYPOINT"))
    want = dst + "reactd" if dst.endswith("/") else dst
    assert entry[0] == want, f"ENTRYPOINT {entry[0]} but the binary goes to {want}"


def test_dockerfile_runtime_settings():
    run = stages()[1]
    env = env_of(run)
    assert env.get("REACTD_HOST") == "0.0.0.0"
    assert one(run, "EXPOSE") == env.get("REACTD_PORT", "8080") == "8080"
    assert set(env) - OTHER_ENV <= reactd_env_vars(), "ENV names an unknown flag variable"
    vol = one(run, "VOLUME").strip('[]" ')
    assert vol == env.get("REACTD_MODELS") == "/models"
    user = one(run, "USER").split(":")[0]
    assert user not in ("root", "0"), "runs as root"
    assert user.isdigit(), "a numeric USER lets Kubernetes' runAsNonRoot check it"
    hc = one(run, "HEALTHCHECK")
    assert "/v2/health/ready" in hc and "/v2/health/ready" in reactd_routes()
    assert one(run, "STOPSIGNAL") == "SIGTERM"


def healthcheck_argv():
    hc = one(stages()[1], "HEALTHCHECK")
    return json.loads(hc.split("CMD", 1)[1].strip())


def test_dockerfile_healthcheck_command(models_dir, tmp_path):
    """The HEALTHCHECK command, run as is: 0 against a ready reactd, not 0
    when nothing listens."""
    if not shutil.which("bash"):
        pytest.skip("no bash")
    argv = healthcheck_argv()
    d = itest.Daemon(["--models", models_dir, "--threads", "1"], tmp_path / "stderr.log")
    try:
        d.wait_ready()
        env = dict(os.environ, REACTD_PORT=str(d.port))
        p = subprocess.run(argv, env=env, capture_output=True, text=True, timeout=10)
        assert p.returncode == 0, p.stderr
    finally:
        d.stop()
    env = dict(os.environ, REACTD_PORT=str(d.port))
    p = subprocess.run(argv, env=env, capture_output=True, text=True, timeout=10)
    assert p.returncode != 0


def test_dockerignore_sends_only_the_sources():
    """BuildKit reads deploy/docker/Dockerfile.dockerignore for this
    Dockerfile: the host's build outputs and models stay out of the context."""
    with open(os.path.join(DEPLOY, "docker", "Dockerfile.dockerignore")) as f:
        rules = [ln.strip() for ln in f if ln.strip() and not ln.startswith("#")]
    assert rules[0] == "*", "exclude everything, then allow the sources"
    allowed = {r[1:].rstrip("/") for r in rules if r.startswith("!")}
    copied = set()
    for ins, arg in stages()[0]["instrs"]:
        if ins == "COPY":
            copied |= {s.rstrip("/").rstrip("./") or "." for s in arg.split()[:-1]}
    assert copied <= allowed, f"COPY of paths the context lacks: {copied - allowed}"
    assert "build" not in allowed and "model/weights/" in rules


# ---- Kubernetes -----------------------------------------------------------------

def k8s_docs():
    docs = []
    for name in sorted(os.listdir(K8S)):
        if name.endswith((".yaml", ".yml")):
            with open(os.path.join(K8S, name)) as f:
                for d in yaml.safe_load_all(f):
                    if d:
                        docs.append((name, d))
    return docs


KNOWN = {("v1", "ConfigMap"), ("v1", "Service"), ("v1", "PersistentVolumeClaim"),
         ("apps/v1", "Deployment"), ("autoscaling/v2", "HorizontalPodAutoscaler"),
         ("policy/v1", "PodDisruptionBudget"),
         ("kustomize.config.k8s.io/v1beta1", "Kustomization")}
QUANTITY = re.compile(r"^[0-9]+(\.[0-9]+)?(m|k|M|G|T|P|E|Ki|Mi|Gi|Ti|Pi|Ei)?$")
CONTAINER_KEYS = {"name", "image", "imagePullPolicy", "ports", "env", "envFrom", "readinessProbe",
                  "livenessProbe", "startupProbe", "lifecycle", "resources", "securityContext",
                  "volumeMounts", "args", "command", "workingDir"}
PROBE_KEYS = {"httpGet", "initialDelaySeconds", "periodSeconds", "timeoutSeconds",
              "failureThreshold", "successThreshold"}


def quantity(q, cpu):
    q = str(q)
    assert QUANTITY.match(q), f"resource quantity {q!r}"
    num = float(re.match(r"[0-9.]+", q).group())
    unit = q[len(re.match(r"[0-9.]+", q).group()):]
    mul = {"": 1, "m": 1e-3, "k": 1e3, "M": 1e6, "G": 1e9, "T": 1e12, "Ki": 1024,
           "Mi": 1024 ** 2, "Gi": 1024 ** 3, "Ti": 1024 ** 4}[unit]
    if cpu:
        assert unit in ("", "m"), f"cpu {q!r}"
    return num * mul


def by_kind(docs):
    out = {}
    for _, d in docs:
        out.setdefault(d["kind"], []).append(d)
    return out


def test_k8s_structure():
    """What a schema cannot see: references between the objects, the probes'
    paths in the daemon's API, ports, the drain timing, the flag names."""
    docs = k8s_docs()
    for name, d in docs:
        assert (d.get("apiVersion"), d.get("kind")) in KNOWN, f"{name}: {d.get('apiVersion')} {d.get('kind')}"
        if d["kind"] != "Kustomization":
            assert d.get("metadata", {}).get("name"), f"{name}: no metadata.name"
    k = by_kind(docs)
    kust = k["Kustomization"][0]
    assert sorted(kust["resources"]) == sorted(n for n, d in docs if d["kind"] != "Kustomization")

    (cm,), (dep,), (svc,), (hpa,) = k["ConfigMap"], k["Deployment"], k["Service"], \
        k["HorizontalPodAutoscaler"]
    flags = reactd_env_vars()
    assert set(cm["data"]) <= flags, f"unknown variables: {set(cm['data']) - flags}"
    assert all(isinstance(v, str) for v in cm["data"].values()), "ConfigMap values are strings"
    assert cm["data"]["REACTD_HOST"] == "0.0.0.0"

    spec = dep["spec"]
    labels = spec["template"]["metadata"]["labels"]
    assert spec["selector"]["matchLabels"].items() <= labels.items()
    assert svc["spec"]["selector"].items() <= labels.items()
    pdb = k["PodDisruptionBudget"][0]
    assert pdb["spec"]["selector"]["matchLabels"].items() <= labels.items()
    pod = spec["template"]["spec"]
    (c,) = pod["containers"]
    assert set(c) <= CONTAINER_KEYS, f"unknown container fields {set(c) - CONTAINER_KEYS}"
    ports = {p["name"]: p["containerPort"] for p in c["ports"]}
    assert str(ports["http"]) == cm["data"].get("REACTD_PORT", "8080")
    assert [e["configMapRef"]["name"] for e in c["envFrom"]] == [cm["metadata"]["name"]]
    assert {e["name"] for e in c.get("env", [])} <= flags | OTHER_ENV

    routes = reactd_routes()
    for probe, path in (("readinessProbe", "/v2/health/ready"), ("livenessProbe", "/v2/health/live")):
        p = c[probe]
        assert set(p) <= PROBE_KEYS, f"{probe}: unknown fields {set(p) - PROBE_KEYS}"
        assert p["httpGet"]["path"] == path and path in routes
        assert p["httpGet"]["port"] in ports or p["httpGet"]["port"] in ports.values()
    for sp in svc["spec"]["ports"]:
        assert sp["targetPort"] in ports or sp["targetPort"] in ports.values()

    for part in ("requests", "limits"):
        assert {"cpu", "memory"} <= set(c["resources"][part])
    for res in ("cpu", "memory"):
        assert quantity(c["resources"]["requests"][res], res == "cpu") <= \
            quantity(c["resources"]["limits"][res], res == "cpu")

    pre = c["lifecycle"]["preStop"]["exec"]["command"]
    assert pre[0] == "sleep" and float(pre[1]) > 0
    drain = int(cm["data"].get("REACTD_DRAIN_TIMEOUT", "10"))
    assert pod["terminationGracePeriodSeconds"] > float(pre[1]) + drain

    vols = {v["name"]: v for v in pod["volumes"]}
    for m in c["volumeMounts"]:
        assert m["name"] in vols
    mount = {m["mountPath"]: m for m in c["volumeMounts"]}
    assert cm["data"]["REACTD_MODELS"] in mount and mount[cm["data"]["REACTD_MODELS"]]["readOnly"]
    claims = {d["metadata"]["name"] for d in k["PersistentVolumeClaim"]}
    for v in vols.values():
        if "persistentVolumeClaim" in v:
            assert v["persistentVolumeClaim"]["claimName"] in claims

    sc = pod["securityContext"]
    assert sc["runAsNonRoot"] and sc["runAsUser"] != 0

    ref = hpa["spec"]["scaleTargetRef"]
    assert (ref["apiVersion"], ref["kind"], ref["name"]) == \
        (dep["apiVersion"], dep["kind"], dep["metadata"]["name"])
    assert hpa["spec"]["minReplicas"] <= hpa["spec"]["maxReplicas"]
    assert hpa["spec"]["minReplicas"] > pdb["spec"]["minAvailable"]
    cpu = [m for m in hpa["spec"]["metrics"] if m["type"] == "Resource"
           and m["resource"]["name"] == "cpu"]
    assert cpu and 0 < cpu[0]["resource"]["target"]["averageUtilization"] <= 100
    assert "cpu" in c["resources"]["requests"], "CPU utilization needs requests.cpu"


def schema_tool():
    """kubernetes-models (and yaml) from npm, installed once per lock file
    into a cache directory with `npm ci`; None with a reason if impossible."""
    node, npm = shutil.which("node"), shutil.which("npm")
    if not node or not npm:
        return None, "node and npm are not installed"
    src = os.path.join(HERE, "k8s-schema")
    with open(os.path.join(src, "package-lock.json"), "rb") as f:
        key = hashlib.sha256(f.read()).hexdigest()[:16]
    cache = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    dest = os.path.join(cache, "reactd-k8s-schema", key)
    if not os.path.isdir(os.path.join(dest, "node_modules", "kubernetes-models")):
        os.makedirs(dest, exist_ok=True)
        for f in ("package.json", "package-lock.json"):
            shutil.copy(os.path.join(src, f), dest)
        try:
            p = subprocess.run([npm, "ci", "--no-audit", "--no-fund", "--ignore-scripts",
                                "--loglevel=error"], cwd=dest, capture_output=True, text=True,
                               timeout=300)
        except subprocess.TimeoutExpired:
            return None, "npm ci timed out"
        if p.returncode != 0:
            return None, f"npm ci failed: {p.stderr.strip()[-500:]}"
    shutil.copy(os.path.join(src, "validate.mjs"), dest)
    return [node, os.path.join(dest, "validate.mjs")], None


def test_k8s_schema(tmp_path):
    """Every manifest against the Kubernetes API schema (kubernetes-models,
    offline), and a broken copy is caught."""
    tool, why = schema_tool()
    if not tool:
        pytest.skip(f"no offline Kubernetes schema check: {why}")
    files = sorted(os.path.join(K8S, n) for n in os.listdir(K8S) if n.endswith(".yaml"))
    p = subprocess.run([*tool, *files], capture_output=True, text=True, timeout=120)
    assert p.returncode == 0, p.stdout + p.stderr
    assert p.stdout.count("\nok ") + p.stdout.startswith("ok ") == len(files) - 1, p.stdout

    with open(os.path.join(K8S, "deployment.yaml")) as f:
        dep = yaml.safe_load(f)
    c = dep["spec"]["template"]["spec"]["containers"][0]
    c["ports"][0]["containerPort"] = "eighty"
    c["resources"]["limits"]["cpu"] = "two"
    bad = tmp_path / "bad.yaml"
    bad.write_text(yaml.safe_dump(dep) + "---\napiVersion: apps/v1\nkind: Service\n"
                   "metadata: {name: x}\n")
    p = subprocess.run([*tool, str(bad)], capture_output=True, text=True, timeout=120)
    assert p.returncode == 1, p.stdout
    assert "containerPort must be integer" in p.stdout and "limits/cpu" in p.stdout
    assert "no such apiVersion/kind apps/v1 Service" in p.stdout


# ---- systemd ----------------------------------------------------------------------

UNITS = ["reactd.service", "reactd@.service"]


def unit_lines(name):
    with open(os.path.join(SYSTEMD, name)) as f:
        return [ln.strip() for ln in f if ln.strip() and not ln.lstrip().startswith("#")]


def unit_settings(name):
    out = {}
    for ln in unit_lines(name):
        if "=" in ln and not ln.startswith("["):
            k, v = ln.split("=", 1)
            out.setdefault(k, []).append(v)
    return out


@pytest.mark.parametrize("name", UNITS)
def test_systemd_unit_settings(name):
    s = unit_settings(name)
    for k, v in {"DynamicUser": "yes", "ProtectSystem": "strict", "PrivateTmp": "yes",
                 "NoNewPrivileges": "yes", "Restart": "on-failure", "KillSignal": "SIGTERM",
                 "ProtectHome": "yes", "PrivateDevices": "yes", "MemoryDenyWriteExecute": "yes",
                 "RestrictAddressFamilies": "AF_INET AF_INET6 AF_UNIX",
                 "ExecReload": "/bin/kill -HUP $MAINPID", "CapabilityBoundingSet": ""}.items():
        assert v in s.get(k, []), f"{name}: {k}={v}"
    assert "@system-service" in s["SystemCallFilter"]
    assert any(e.lstrip("-").startswith("/etc/reactd/") for e in s["EnvironmentFile"])
    env = dict(e.split("=", 1) for e in s["Environment"])
    assert set(env) <= reactd_env_vars() | OTHER_ENV
    stop = int(s["TimeoutStopSec"][0].rstrip("s"))
    assert stop > int(env.get("REACTD_DRAIN_TIMEOUT", "10")) + 5
    assert env["REACTD_MODELS"] in ("/var/lib/reactd/models", "/usr/share/reactd/models")
    if env["REACTD_MODELS"].startswith("/var/lib/reactd"):
        assert s["StateDirectory"] == ["reactd"]


def test_systemd_env_file_names_real_flags():
    flags = reactd_env_vars()
    with open(os.path.join(SYSTEMD, "reactd.env")) as f:
        names = re.findall(r"^#?(REACTD_[A-Z_]+)=", f.read(), re.M)
    assert set(names) <= flags, set(names) - flags
    assert set(names) == flags, f"not documented: {flags - set(names)}"


def test_systemd_template_matches_the_unit():
    """reactd@.service has the same hardening as reactd.service."""
    a, b = unit_settings(UNITS[0]), unit_settings(UNITS[1])
    differ = {"Description", "Environment", "EnvironmentFile", "StateDirectory",
              "StateDirectoryMode", "WorkingDirectory"}
    for k in set(a) | set(b):
        if k not in differ:
            assert a.get(k) == b.get(k), k


@pytest.mark.parametrize("name", UNITS)
def test_systemd_analyze_verify(name, tmp_path):
    exe = shutil.which("systemd-analyze")
    if not exe:
        pytest.skip("systemd-analyze is not installed (no systemd here)")
    # verify wants ExecStart's binary to exist: point it at the built one
    with open(os.path.join(SYSTEMD, name)) as f:
        text = f.read()
    text = re.sub(r"^ExecStart=\S+", f"ExecStart={itest.reactd_bin()}", text, flags=re.M)
    unit = tmp_path / name
    unit.write_text(text)
    target = tmp_path / "reactd@8081.service" if "@" in name else unit
    p = subprocess.run([exe, "verify", str(target)], capture_output=True, text=True, timeout=60,
                       cwd=tmp_path)
    assert p.returncode == 0 and not p.stderr.strip(), p.stderr
    # the exposure score, offline (systemd 252+): "OK" is below 2.0
    p = subprocess.run([exe, "security", "--offline=yes", "--threshold=20", str(unit)],
                       capture_output=True, text=True, timeout=60, cwd=tmp_path)
    if "offline" in p.stderr and "unrecognized" in p.stderr:
        return
    assert p.returncode == 0, p.stdout[-3000:] + p.stderr


# ---- nginx --------------------------------------------------------------------------

def test_nginx_conf_as_shipped(tmp_path):
    """The shipped file passes nginx -t with its own upstreams, and sets what
    the issue asks of it."""
    exe = nginx_bin()
    if not exe:
        pytest.skip("nginx is not installed (apt-get install nginx; .ci/run installs it)")
    with open(os.path.join(DEPLOY, "nginx", "reactd.conf")) as f:
        site = f.read()
    shipped = re.findall(r"^\s*server\s+(\d+\.\d+\.\d+\.\d+:\d+)", site, re.M)
    conf = tmp_path / "nginx.conf"
    conf.write_text(render_nginx_conf(sorted(set(shipped)), 18080, str(tmp_path)))
    p = subprocess.run([exe, "-t", "-p", str(tmp_path), "-c", str(conf), "-e",
                        str(tmp_path / "error.log")], capture_output=True, text=True, timeout=30)
    assert p.returncode == 0, p.stderr
    body = re.sub(r"#.*", "", site)
    assert "client_max_body_size 8m;" in body and 8 << 20 == 8388608
    assert re.search(r"proxy_next_upstream error timeout http_502 http_503 non_idempotent;", body)
    assert re.search(r"hash \$\w+ consistent;", body)
    stream = re.search(r"location = /v1/stream \{(.*?)\n    \}", body, re.S).group(1)
    for need in ("proxy_set_header Upgrade $http_upgrade;", "proxy_set_header Connection",
                 "proxy_read_timeout 1h;"):
        assert need in stream, need
    assert re.search(r"^\s*proxy_http_version 1\.1;", body, re.M)
