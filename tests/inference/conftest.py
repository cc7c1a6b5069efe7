"""A real uvicorn server on a free 127.0.0.1 port."""
import contextlib

import pytest

from grainheat.services.inference.launch import free_port, start_service, stop_service
from grainheat.services.inference.registry import default_model_path

__all__ = ["free_port", "running_server"]


@contextlib.contextmanager
def running_server(*args, env=None, model=None):
    proc, url = start_service(model or default_model_path(), *args, env=env)
    try:
        yield url
    finally:
        stop_service(proc)


@pytest.fixture(scope="module")
def server():
    assert default_model_path().exists(), "the shipped model is missing: remake it (README)"
    with running_server("--max-items", "5000") as url:
        yield url
