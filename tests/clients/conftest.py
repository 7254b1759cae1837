"""Fixtures for the client tests (tests/clients): a reactd with the
integration tests' three small models (tests/integration/reactd_testlib.py),
and its URL.  Each test module gets a daemon of its own."""
import os
import sys

import pytest

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.join(os.path.dirname(HERE), "integration"))
from reactd_testlib import REACTGAN, REPO, Daemon, make_models  # noqa: E402


@pytest.fixture(scope="session")
def models_dir(tmp_path_factory):
    assert os.access(REACTGAN, os.X_OK), f"{REACTGAN} not built (make)"
    return make_models(tmp_path_factory.mktemp("models"))


@pytest.fixture(scope="module")
def start_daemon(tmp_path_factory):
    """start_daemon(args) -> a ready Daemon, stopped and checked (exit 0, no
    sanitizer report) at the end of the module."""
    started = []

    def start(args, env=None):
        d = Daemon(args, tmp_path_factory.mktemp("reactd") / "stderr.log", env=env)
        started.append(d)
        return d.wait_ready()

    yield start
    errors = []
    for d in started:
        try:
            d.stop()
        except AssertionError as e:
            errors.append(str(e))
    assert not errors, "\n".join(errors)


@pytest.fixture(scope="module")
def daemon(start_daemon, models_dir):
    return start_daemon(["--models", models_dir, "--threads", "2"])


@pytest.fixture(scope="module")
def url(daemon):
    return f"http://127.0.0.1:{daemon.port}"


@pytest.fixture(scope="session")
def repo():
    return REPO
