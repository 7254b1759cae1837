"""Control signals in the environment a user has (issue #12, defects 1 and 2).

OpenBLAS starts its pool thread in a constructor, before main(), with no
signal blocked; unless OPENBLAS_NUM_THREADS=1 is set (as the deployment
files and the other tests do) the kernel may deliver SIGHUP, SIGINT and
SIGTERM to that thread.  Every test here runs in both environments
(reactd_testlib.BLAS_ENVS), and so do the reload and drain tests of
test_server.py, test_stream.py and test_batching.py.

Also: the shutdown order (nothing freed while a connection can still reach
it) and `reactgan train` interrupted by Ctrl-C leaving a loadable
checkpoint."""
import json
import os
import signal
import socket
import subprocess
import time

import pytest
import requests

from reactd_testlib import BLAS_ENVS, REACTGAN, Daemon, actor

TIMEOUT = 30
SIG_BIT = {signal.SIGHUP: 1 << (signal.SIGHUP - 1), signal.SIGINT: 1 << (signal.SIGINT - 1),
           signal.SIGTERM: 1 << (signal.SIGTERM - 1)}


def thread_masks(pid):
    """{tid: (name, SigBlk)} of every thread of pid."""
    out = {}
    for tid in os.listdir(f"/proc/{pid}/task"):
        try:
            with open(f"/proc/{pid}/task/{tid}/status") as f:
                st = dict(line.rstrip("\n").split(":\t", 1) for line in f if ":\t" in line)
        except OSError:
            continue
        out[int(tid)] = (st.get("Name", "?"), int(st.get("SigBlk", "0"), 16))
    return out


def wait_count(d, text, n, timeout=TIMEOUT):
    deadline = time.time() + timeout
    while d.log().count(text) < n:
        assert time.time() < deadline, f"{n} x {text!r} expected:\n{d.log()[-3000:]}"
        assert d.proc.poll() is None, f"reactd exited with {d.proc.returncode}:\n{d.log()[-3000:]}"
        time.sleep(0.02)


@pytest.mark.parametrize("blas", list(BLAS_ENVS))
def test_sighup_reloads_and_keeps_serving(start_daemon, models_dir, blas):
    d = start_daemon(["--models", models_dir], env=BLAS_ENVS[blas])
    if blas == "user-env" and (os.cpu_count() or 1) > 1 and "valgrind" not in d.args[0]:
        # the case this test is about: a thread that takes the signals
        # (OpenBLAS's, started before main) besides the main thread
        masks = thread_masks(d.proc.pid)
        open_ = [t for t, (_, m) in masks.items()
                 if t != d.proc.pid and not m & SIG_BIT[signal.SIGHUP]]
        assert open_, f"no thread but main takes SIGHUP: {masks}"
    for i in range(1, 6):
        d.signal(signal.SIGHUP)
        wait_count(d, "SIGHUP: reloading", i)
        wait_count(d, "reactd: info: reload: ", i)
        assert requests.get(d.url("/healthz"), timeout=TIMEOUT).status_code == 200
    assert d.proc.poll() is None


@pytest.mark.parametrize("blas", list(BLAS_ENVS))
@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
def test_sigint_sigterm_drain_and_exit_0(start_daemon, models_dir, blas, sig):
    d = start_daemon(["--models", models_dir], env=BLAS_ENVS[blas])
    s = requests.Session()
    assert s.post(d.url("/v1/react"), json={"actor": actor(4)}, timeout=TIMEOUT).status_code == 200
    d.signal(sig)
    assert d.wait(60) == 0, d.log()[-3000:]
    d.check()
    log = d.log()
    assert f"{signal.Signals(sig).name}: shutting down" in log and "reactd: info: stopped" in log


@pytest.mark.parametrize("blas", list(BLAS_ENVS))
def test_sigterm_with_upgrades_waiting_for_a_body(start_daemon, models_dir, blas):
    """Two GET /v1/stream upgrade requests that announce a body and send part
    of it, then SIGTERM with a short drain: the daemon exits 0 (it used to
    free the session table before libmicrohttpd let go of them: SIGSEGV)."""
    d = start_daemon(["--models", models_dir, "--drain-timeout", "2"], env=BLAS_ENVS[blas])
    socks = []
    for _ in range(2):
        s = socket.create_connection(("127.0.0.1", d.port), timeout=TIMEOUT)
        s.sendall(b"GET /v1/stream HTTP/1.1\r\nHost: x\r\nUpgrade: websocket\r\n"
                  b"Connection: Upgrade\r\nSec-WebSocket-Version: 13\r\n"
                  b"Sec-WebSocket-Key: MDEyMzQ1Njc4OWFiY2RlZg==\r\n"
                  b"Content-Length: 1000\r\n\r\n" + b"x" * 10)
        socks.append(s)
    time.sleep(0.3)
    d.signal(signal.SIGTERM)
    try:
        assert d.wait(60) == 0, d.log()[-3000:]
        d.check()
    finally:
        for s in socks:
            s.close()


def test_train_ctrl_c_leaves_a_loadable_checkpoint(tmp_path):
    """`reactgan train` interrupted by SIGINT (Ctrl-C) in the user's
    environment (no OPENBLAS_NUM_THREADS): the checkpoint on disk is whole,
    loads as a model and resumes."""
    env = dict(os.environ)
    for k, v in BLAS_ENVS["user-env"].items():
        env.pop(k, None)
    syn = tmp_path / "syn"
    p = subprocess.run([REACTGAN, "synth", "--skeleton", "hh8", "--out", str(syn),
                        "--per-class", "6", "--seed", "2"], capture_output=True, text=True,
                       timeout=120, env=env)
    assert p.returncode == 0, p.stderr
    out = tmp_path / "m.safetensors"
    ckpt = str(out) + ".ckpt"
    args = ["--data", str(syn), "--format", "hh", "--skeleton", "hh8", "--he", "8", "--ha", "8",
            "--hd", "16", "--hdisc", "8", "--stride", "10", "--threads", "2", "--seed", "1"]
    tr = subprocess.Popen([REACTGAN, "train", *args, "--epochs", "100000",
                           "--checkpoint-every", "1", "--out", str(out)],
                          stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, env=env)
    try:
        deadline = time.time() + 120
        while not os.path.exists(ckpt):
            assert tr.poll() is None, tr.stderr.read().decode()
            assert time.time() < deadline, "no checkpoint after 120 s"
            time.sleep(0.05)
        time.sleep(0.7)  # a few more epochs and checkpoints: interrupt one mid-way
        tr.send_signal(signal.SIGINT)
        rc = tr.wait(60)
    finally:
        if tr.poll() is None:
            tr.kill()
            tr.wait()
    assert rc in (-signal.SIGINT, 130), rc
    info = subprocess.run([REACTGAN, "info", ckpt], capture_output=True, text=True, timeout=60,
                          env=env)
    assert info.returncode == 0 and "hh8" in info.stdout, info.stderr
    with open(ckpt, "rb") as f:
        n = int.from_bytes(f.read(8), "little")
        meta = json.loads(f.read(n))["__metadata__"]
    done = int(meta["train.epoch"])
    assert done >= 1
    res = subprocess.run([REACTGAN, "train", *args, "--resume", ckpt, "--epochs", str(done + 1),
                          "--out", str(tmp_path / "r.safetensors")], capture_output=True,
                         text=True, timeout=120, env=env)
    assert res.returncode == 0, res.stderr
    assert f"epoch {done + 1}/{done + 1}" in res.stderr, res.stderr
