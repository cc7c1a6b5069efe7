"""A real uvicorn server on a free 127.0.0.1 port."""
import contextlib
import os
import socket
import subprocess
import sys
import time

import httpx
import pytest

from grainheat.services.inference.surrogate import default_model_path


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@contextlib.contextmanager
def running_server(*args, env=None, model=None):
    port = free_port()
    cmd = [sys.executable, "-m", "grainheat.clients.cli", "serve", "--host", "127.0.0.1",
           "--port", str(port), "--model", str(model or default_model_path()), *args]
    proc = subprocess.Popen(cmd, env={**os.environ, **(env or {})}, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    url = f"http://127.0.0.1:{port}"
    deadline = time.time() + 60
    while time.time() < deadline:
        if proc.poll() is not None:
            raise RuntimeError(f"server exited: {proc.stderr.read()}")
        try:
            if httpx.get(url + "/readyz", timeout=1.0).status_code == 200:
                break
        except httpx.HTTPError:
            time.sleep(0.1)
    else:
        proc.kill()
        raise RuntimeError("server did not become ready")
    try:
        yield url
    finally:
        proc.terminate()
        try:
            proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            proc.kill()


@pytest.fixture(scope="module")
def server():
    if not default_model_path().exists():
        pytest.skip("no shipped model")
    with running_server("--max-items", "5000") as url:
        yield url
