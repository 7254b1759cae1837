"""Fixtures for the deployment tests (the helpers are in deploy_testlib.py)."""
import os

import pytest

from deploy_testlib import Cluster, Nginx, itest, nginx_bin


@pytest.fixture(scope="session")
def models_dir(tmp_path_factory):
    assert os.access(itest.REACTGAN, os.X_OK), f"{itest.REACTGAN} not built (make)"
    assert os.access(itest.reactd_bin(), os.X_OK), f"{itest.reactd_bin()} not built (make)"
    return itest.make_models(tmp_path_factory.mktemp("models"))


@pytest.fixture(scope="module")
def cluster(models_dir, tmp_path_factory):
    c = Cluster(models_dir, tmp_path_factory)
    yield c
    errors = c.stop()
    assert not errors, "\n".join(errors)


@pytest.fixture(scope="module")
def nginx(cluster, tmp_path_factory):
    if not nginx_bin():
        pytest.skip("nginx is not installed (apt-get install nginx; .ci/run installs it)")
    n = Nginx(cluster.urls(), tmp_path_factory.mktemp("nginx"))
    yield n
    n.stop()
