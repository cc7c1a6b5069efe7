"""Start ``grainheat serve`` on a free loopback port and wait until it is ready."""
from __future__ import annotations

import os
import socket
import subprocess
import sys
import time
from pathlib import Path

import httpx


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def start_service(model: Path | None = None, *args: str, env: dict | None = None,
                  timeout: float = 60.0) -> tuple[subprocess.Popen, str]:
    """(process, base URL) once ``/readyz`` answers 200; extra ``args`` go to ``serve``.

    Without ``env`` the child inherits this environment less ``GRAINHEAT_API_TOKEN``.
    """
    port = free_port()
    cmd = [sys.executable, "-m", "grainheat.clients.cli", "serve", "--host", "127.0.0.1",
           "--port", str(port), *(["--model", str(model)] if model else []), *args]
    if env is None:
        env = {k: v for k, v in os.environ.items() if k != "GRAINHEAT_API_TOKEN"}
    else:
        env = {**os.environ, **env}
    proc = subprocess.Popen(cmd, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                            text=True)
    url = f"http://127.0.0.1:{port}"
    deadline = time.time() + timeout
    while time.time() < deadline:
        if proc.poll() is not None:
            log = proc.stderr.read() if proc.stderr is not None else ""
            raise RuntimeError(f"the service did not start: {log[-2000:]}")
        try:
            if httpx.get(url + "/readyz", timeout=1.0).status_code == 200:
                return proc, url
        except httpx.HTTPError:
            time.sleep(0.1)
    proc.kill()
    raise RuntimeError(f"the service did not become ready in {timeout:.0f} s")


def stop_service(proc: subprocess.Popen) -> None:
    proc.terminate()
    try:
        proc.wait(timeout=10)
    except subprocess.TimeoutExpired:
        proc.kill()
