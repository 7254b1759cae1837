"""Fixtures for the reactd tests (the helpers are in reactd_testlib.py)."""
import os

import pytest

from reactd_testlib import REACTGAN, Daemon, make_models


@pytest.fixture(scope="session")
def models_dir(tmp_path_factory):
    return make_models(tmp_path_factory.mktemp("models"))


@pytest.fixture(scope="module")
def start_daemon(tmp_path_factory):
    """A factory: start_daemon(args, env=None) -> a ready Daemon, stopped (and
    checked) at the end of the module unless the test stopped it itself."""
    started = []

    def start(args, env=None, ready=True, port="0"):
        d = Daemon(args, tmp_path_factory.mktemp("reactd") / "stderr.log", env=env, port=port)
        started.append(d)
        return d.wait_ready() if ready else d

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
    """The shared daemon of a test module: the three small models."""
    return start_daemon(["--models", models_dir, "--threads", "4"])


@pytest.fixture(scope="session")
def reactgan():
    assert os.access(REACTGAN, os.X_OK), f"{REACTGAN} not built"
    return REACTGAN
