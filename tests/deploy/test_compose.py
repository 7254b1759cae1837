"""deploy/compose: three reactd replicas behind nginx with Docker Compose,
checked without a Docker engine: Debian's docker-compose (1.29) validates
the file against the Compose schema and resolves it (`docker-compose
config`); what it says is then checked against the Dockerfile, the
daemon's flags and routes, and the nginx configuration, which must be
deploy/nginx/reactd.conf with only its upstream servers changed and passes
`nginx -t`."""
import os
import re
import shutil
import subprocess

import pytest
import yaml

import deploy_testlib
from deploy_testlib import DEPLOY, REPO, nginx_bin, reactd_env_vars, reactd_routes
from test_static import env_of, healthcheck_argv, one, stages

COMPOSE_DIR = os.path.join(DEPLOY, "compose")
COMPOSE = os.path.join(COMPOSE_DIR, "docker-compose.yml")
COMPOSE_NGINX = os.path.join(COMPOSE_DIR, "nginx.conf")
REPLICAS = ["reactd-1", "reactd-2", "reactd-3"]


def compose_bin():
    exe = shutil.which("docker-compose")
    assert exe, "docker-compose is not installed (apt-get install docker-compose; .ci/run does)"
    return exe


def compose_config(path=COMPOSE):
    """`docker-compose config` of a file: (exit status, its resolved YAML or the error)."""
    p = subprocess.run([compose_bin(), "-f", str(path), "config"], capture_output=True, text=True,
                       timeout=60, cwd=os.path.dirname(str(path)),
                       env=dict(os.environ, COMPOSE_PROJECT_NAME="reactd"))
    return p.returncode, (yaml.safe_load(p.stdout) if p.returncode == 0 else p.stderr)


@pytest.fixture(scope="module")
def config():
    rc, cfg = compose_config()
    assert rc == 0, f"docker-compose config: {cfg}"
    return cfg


def test_compose_schema_catches_a_broken_copy(tmp_path):
    """The validator is real: a wrong type and an unknown key are refused."""
    with open(COMPOSE) as f:
        doc = yaml.safe_load(f)
    doc["services"]["nginx"]["ports"] = [{"target": "eighty"}]
    bad = tmp_path / "docker-compose.yml"
    bad.write_text(yaml.safe_dump(doc))
    rc, err = compose_config(bad)
    assert rc != 0 and "ports" in err, err
    doc["services"]["nginx"]["ports"] = ["8080:80"]
    doc["services"]["reactd-2"]["replicaz"] = 3
    bad.write_text(yaml.safe_dump(doc))
    rc, err = compose_config(bad)
    assert rc != 0 and "replicaz" in err, err


def test_three_replicas_of_one_image(config):
    s = config["services"]
    assert sorted(s) == sorted(REPLICAS + ["nginx"])
    strip = lambda d: {k: v for k, v in d.items() if k not in ("build", "depends_on")}  # noqa: E731
    first = strip(s[REPLICAS[0]])
    for r in REPLICAS[1:]:
        assert strip(s[r]) == first, f"{r} differs from {REPLICAS[0]}"
    assert first["image"] == "reactd:latest"
    builds = [r for r in REPLICAS if "build" in s[r]]
    assert builds == [REPLICAS[0]], "one replica builds the image, the others run it"
    b = s[REPLICAS[0]]["build"]
    assert os.path.realpath(b["context"]) == os.path.realpath(REPO)
    assert os.path.isfile(os.path.join(b["context"], b["dockerfile"]))
    assert b["dockerfile"] == "deploy/docker/Dockerfile"


def test_replica_settings_match_the_image_and_the_daemon(config):
    run = stages()[1]
    env = env_of(run)
    r = config["services"][REPLICAS[0]]
    # flags the daemon has
    assert set(r.get("environment", {})) <= reactd_env_vars(), r.get("environment")
    # the models: an existing directory of models, read-only, where the image looks
    (vol,) = r["volumes"]
    assert vol["type"] == "bind" and vol["read_only"] is True
    assert vol["target"] == env["REACTD_MODELS"] == one(run, "VOLUME").strip('[]" ')
    src = vol["source"]
    assert os.path.isdir(src) and any(n.endswith(".safetensors") for n in os.listdir(src)), src
    # the port the image serves
    port = env.get("REACTD_PORT", "8080")
    assert [str(p) for p in r["expose"]] == [port] == [one(run, "EXPOSE")]
    # stopping waits longer than the drain
    drain = int(r.get("environment", {}).get("REACTD_DRAIN_TIMEOUT", env["REACTD_DRAIN_TIMEOUT"]))
    grace = r["stop_grace_period"]
    m = re.fullmatch(r"(\d+)s", grace)
    assert m and int(m.group(1)) > drain, f"stop_grace_period {grace} <= drain {drain} s"
    assert r["stop_signal"] == one(run, "STOPSIGNAL") == "SIGTERM"
    # the health check is the image's (its port variable at the image's port)
    hc = r["healthcheck"]["test"]
    want = healthcheck_argv()
    assert hc[0] == "CMD" and hc[1:3] == want[:2]
    norm = lambda t: t.replace("$$", "$").replace("${REACTD_PORT:-8080}", port)  # noqa: E731
    assert norm(hc[3]) == norm(want[2]), (hc[3], want[2])
    assert "/v2/health/ready" in hc[3] and "/v2/health/ready" in reactd_routes()
    # locked down: the image's non-root user, nothing writable, no capabilities
    assert r["read_only"] is True and r["cap_drop"] == ["ALL"]
    assert "no-new-privileges:true" in r["security_opt"]
    assert "user" not in r, "the image's USER (10001) is the one to run as"


def test_nginx_service(config):
    s = config["services"]
    n = s["nginx"]
    assert re.fullmatch(r"nginx:1\.\d+(\.\d+)?-bookworm", n["image"]), n["image"]
    for r in REPLICAS:
        assert n["depends_on"][r]["condition"] == "service_healthy", r
    (vol,) = n["volumes"]
    assert os.path.realpath(vol["source"]) == os.path.realpath(COMPOSE_NGINX)
    assert vol["target"].startswith("/etc/nginx/conf.d/") and vol["target"].endswith(".conf")
    assert vol["read_only"] is True
    listen = re.findall(r"^\s*listen\s+(\d+);", open(COMPOSE_NGINX).read(), re.M)
    (port,) = n["ports"]
    assert str(port["target"]) in listen, (port, listen)
    assert "/nginx/health" in n["healthcheck"]["test"][-1]
    assert "/nginx/health" in open(COMPOSE_NGINX).read()


def site_without_servers(text):
    """An nginx site file without comments, blank lines and upstream server lines."""
    out = []
    for ln in text.split("\n"):
        ln = re.sub(r"#.*", "", ln).rstrip()
        if ln.strip() and not re.match(r"^\s*server\s+\S+:\d+", ln):
            out.append(ln)
    return out


def test_nginx_conf_is_the_shipped_one_with_the_replicas():
    with open(COMPOSE_NGINX) as f:
        mine = f.read()
    with open(deploy_testlib.NGINX_CONF) as f:
        shipped = f.read()
    assert site_without_servers(mine) == site_without_servers(shipped), \
        "deploy/compose/nginx.conf drifted from deploy/nginx/reactd.conf"
    ups = re.findall(r"upstream\s+(\w+)\s*\{(.*?)\}", mine, re.S)
    assert len(ups) == 2
    port = env_of(stages()[1]).get("REACTD_PORT", "8080")
    for name, body in ups:
        servers = re.findall(r"^\s*server\s+(\S+?)(?:\s[^;]*)?;", body, re.M)
        assert servers == [f"{r}:{port}" for r in REPLICAS], (name, servers)
        # each server line keeps the shipped parameters
        shipped_params = re.findall(r"^\s*server\s+\S+(\s[^;]*)?;",
                                    re.search(name + r"\s*\{(.*?)\}", shipped, re.S).group(1), re.M)
        assert re.findall(r"^\s*server\s+\S+(\s[^;]*)?;", body, re.M) == shipped_params


def test_nginx_conf_passes_nginx_t(tmp_path, monkeypatch):
    """nginx -t on the compose file, its replica names (which only Docker's
    DNS knows) given loopback addresses."""
    exe = nginx_bin()
    if not exe:
        pytest.skip("nginx is not installed (.ci/run installs it)")
    monkeypatch.setattr(deploy_testlib, "NGINX_CONF", COMPOSE_NGINX)
    conf = tmp_path / "nginx.conf"
    conf.write_text(deploy_testlib.render_nginx_conf(["127.0.0.1:18081", "127.0.0.1:18082",
                                                      "127.0.0.1:18083"], 18090, str(tmp_path)))
    p = subprocess.run([exe, "-t", "-p", str(tmp_path), "-c", str(conf), "-e",
                        str(tmp_path / "error.log")], capture_output=True, text=True, timeout=30)
    assert p.returncode == 0, p.stderr
