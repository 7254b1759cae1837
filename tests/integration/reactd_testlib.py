"""What the reactd tests share: small models made by `reactgan init`, and
daemons started on --port 0 whose port is read from the startup line.

REACTD_BIN picks the daemon (default build/reactd; build-asan/reactd for the
sanitizer run).  A daemon's stderr goes to a file; when the daemon stops, it
is checked to have exited 0 with no sanitizer report in its log.

Not a conftest.py so that test modules can import it by a name of its own
(tests/deploy loads it too, under another module name)."""
import os
import random
import re
import shutil
import signal
import subprocess
import time

import pytest
import requests

REPO = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
# The real recordings (docs/data.md) are read in place, outside the repository.
DATA = os.path.join(os.path.dirname(REPO), "shared", "data")
REACTGAN = os.path.join(REPO, "build", "reactgan")  # makes the test models
SANITIZER_MARKS = ("ERROR: AddressSanitizer", "LeakSanitizer", "runtime error:",
                   # valgrind (tests/valgrind/reactd)
                   "Invalid read", "Invalid write", "uninitialised value", "definitely lost")
SMALL = ["--he", "8", "--ha", "8", "--hd", "8", "--hdisc", "4"]

# The environments the signal, reload and drain tests run in: the one the
# deployment files set (one OpenBLAS thread), and the one a user has, where
# OpenBLAS starts its pool thread before main() with no signal blocked.
# Daemon(env=...) removes a variable whose value is None.
BLAS_ENVS = {"blas1": {"OPENBLAS_NUM_THREADS": "1"},
             "user-env": {"OPENBLAS_NUM_THREADS": None, "OMP_NUM_THREADS": None,
                          "GOTO_NUM_THREADS": None}}


def real_data(*parts):
    """The path of a file or directory of the real recordings, for a test
    whose name says it needs them (test_*real*).  Missing, the test is
    skipped with where the data comes from -- or fails when
    REACTD_REQUIRE_DATA=1, which CI sets where the data is present, so that a
    broken setup cannot pass as a skip."""
    path = os.path.join(DATA, *parts)
    if os.path.exists(path):
        return path
    if os.environ.get("REACTD_REQUIRE_DATA") == "1":
        pytest.fail(f"{path} is missing, and REACTD_REQUIRE_DATA=1 says the real data must be there")
    pytest.skip(f"{path} is missing: this test reads the real recordings from {DATA} (the hh "
                "interactions of Buetepage et al. 2020, an SBU Kinect Interaction file); "
                "docs/data.md says where to obtain them")


def actor(T, joints=8, seed=0):
    """A plausible actor: a standing skeleton that drifts, so the first frame
    is never degenerate."""
    rnd = random.Random(seed)
    base = [[rnd.uniform(-0.4, 0.4), rnd.uniform(0.2, 1.8), rnd.uniform(-0.3, 0.3)]
            for _ in range(joints)]
    return [[[x + 0.01 * t + rnd.uniform(-0.02, 0.02), y, z + rnd.uniform(-0.02, 0.02)]
             for x, y, z in base] for t in range(T)]


def pose(joints=8, seed=5):
    return actor(1, joints, seed)[0]


def reactd_bin():
    b = os.environ.get("REACTD_BIN") or os.path.join("build", "reactd")
    return b if os.path.isabs(b) else os.path.join(REPO, b)


def reactgan_for_daemon():
    """The reactgan of the daemon's build: parity is exact only within one
    build (the sanitizer build's compiler rounds differently)."""
    p = os.path.join(os.path.dirname(reactd_bin()), "reactgan")
    return p if os.access(p, os.X_OK) else REACTGAN


def make_model(path, *args, seed=1):
    """`reactgan init` a model file (small sizes unless args give others)."""
    sizes = [] if "--he" in args else SMALL
    cmd = [REACTGAN, "init", *args, *sizes, "--seed", str(seed), "-o", str(path)]
    p = subprocess.run(cmd, capture_output=True, text=True, timeout=120)
    assert p.returncode == 0, f"{' '.join(cmd)}: {p.stderr}"
    return str(path)


def make_models(d):
    """The three test models: offline zero hh8, causal seeded hh8, sbu15."""
    os.makedirs(d, exist_ok=True)
    make_model(os.path.join(d, "hh8.safetensors"), "--skeleton", "hh8", seed=1)
    make_model(os.path.join(d, "hh8-online.safetensors"), "--skeleton", "hh8", "--causal",
               "--start", "seeded", seed=2)
    make_model(os.path.join(d, "sbu15-synth.safetensors"), "--skeleton", "sbu15", seed=3)
    return str(d)


class Daemon:
    """One reactd process.  env: variables to set on top of the test's own
    environment (OPENBLAS_NUM_THREADS=1 unless it says otherwise); a value of
    None removes the variable (BLAS_ENVS)."""

    def __init__(self, args, log_path, env=None, cwd=None, port="0"):
        self.log_path = str(log_path)
        self.args = [reactd_bin(), "--port", str(port), *args]
        e = dict(os.environ)
        e.setdefault("ASAN_OPTIONS", "detect_leaks=1")
        e.setdefault("OPENBLAS_NUM_THREADS", "1")
        for k, v in (env or {}).items():
            if v is None:
                e.pop(k, None)
            else:
                e[k] = v
        self.logf = open(self.log_path, "wb")
        self.proc = subprocess.Popen(self.args, stdout=subprocess.DEVNULL, stderr=self.logf,
                                     env=e, cwd=cwd or REPO)
        self.port = None
        self.rc = None

    def wait_ready(self, timeout=60):
        deadline = time.time() + timeout
        while time.time() < deadline:
            m = re.search(r"reactd listening on http://(\S+):(\d+) \((\d+) models, default (\S+)\)",
                          self.log())
            if m:
                self.port = int(m.group(2))
                self.n_models, self.default = int(m.group(3)), m.group(4)
                return self
            if self.proc.poll() is not None:
                raise AssertionError(f"reactd exited with {self.proc.returncode}:\n{self.log()}")
            time.sleep(0.02)
        raise AssertionError(f"reactd did not start:\n{self.log()}")

    def url(self, path):
        return f"http://127.0.0.1:{self.port}{path}"

    def log(self):
        with open(self.log_path, "rb") as f:
            return f.read().decode("utf-8", "replace")

    def wait_log(self, pattern, timeout=30):
        """The log, once `pattern` (a regex) shows in it: lines such as the
        access log are written after the answer has gone out."""
        deadline = time.time() + timeout
        while True:
            log = self.log()
            if re.search(pattern, log, re.M):
                return log
            assert time.time() < deadline, f"no {pattern!r} in the reactd log:\n{log[-3000:]}"
            time.sleep(0.02)

    def wait_inflight(self, timeout=30):
        """Until some request other than the probe is in flight.  Each probe
        opens a fresh connection and gives up after a moment: a worker thread
        that accepted it together with a request it is now busy with would
        answer it only when that request is done, never seeing it in flight."""
        deadline = time.time() + timeout
        t = ""
        while True:
            try:
                t = requests.get(self.url("/metrics"), timeout=0.25).text
            except requests.Timeout:
                t = ""
            # the probe counts itself: 2 and up means others are in
            if re.search(r"^reactd_inflight_requests [2-9]\d*$", t, re.M):
                return
            assert time.time() < deadline, f"nothing in flight after {timeout} s:\n{t}"
            time.sleep(0.005)

    def signal(self, sig):
        self.proc.send_signal(sig)

    def wait(self, timeout=60):
        try:
            self.rc = self.proc.wait(timeout=timeout)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            self.rc = self.proc.wait()
            raise AssertionError(f"reactd did not exit in {timeout} s:\n{self.log()[-4000:]}")
        finally:
            self.logf.close()
        return self.rc

    def stop(self, timeout=60):
        """SIGTERM; the exit status must be 0 and the log free of sanitizer reports."""
        if self.rc is None:
            if self.proc.poll() is None:
                self.signal(signal.SIGTERM)
            self.wait(timeout)
        self.check()
        return self.rc

    def check(self):
        log = self.log()
        for mark in SANITIZER_MARKS:
            assert mark not in log, f"sanitizer report in the reactd log:\n{log[-8000:]}"
        assert self.rc == 0, f"reactd exited with {self.rc}:\n{log[-4000:]}"


def copy_models(src, dst):
    os.makedirs(dst, exist_ok=True)
    for n in os.listdir(src):
        shutil.copy(os.path.join(src, n), os.path.join(dst, n))
    return str(dst)
