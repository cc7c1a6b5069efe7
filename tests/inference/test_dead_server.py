"""The client on a dead server (issue 24): a named error with the URL, after a brief retry
only — not ~9 s of backoff and a raw httpx.ConnectError."""
import asyncio
import subprocess
import sys

import pytest

from grainheat.clients.api.client import (
    AsyncConductivityClient,
    ConductivityClient,
    ServiceUnreachable,
)
from grainheat.services.inference.launch import free_port


def _dead_url() -> str:
    return f"http://127.0.0.1:{free_port()}"  # a free port: nothing listens there


def test_a_dead_server_is_a_named_error_with_its_url_after_three_tries(monkeypatch):
    url = _dead_url()
    tries = []
    with ConductivityClient(url, retries=4, backoff=0.01) as client:
        real = client.http.request

        def counted(*args, **kwargs):
            tries.append(1)
            return real(*args, **kwargs)

        monkeypatch.setattr(client.http, "request", counted)
        with pytest.raises(ServiceUnreachable, match=f"no grainheat service at {url}"):
            client.conductivity([0.13], [0.0], 100.0)
    # a refused connection: CONNECT_RETRIES + 1 tries, not retries + 1
    assert len(tries) == 3


def test_the_async_client_names_the_dead_server_too():
    url = _dead_url()

    async def ask():
        async with AsyncConductivityClient(url, backoff=0.01) as client:
            await client.conductivity([0.13], [0.0], 100.0)

    with pytest.raises(ServiceUnreachable, match=url):
        asyncio.run(ask())


def test_a_scene_through_a_dead_service_names_its_url_in_one_line(tmp_path):
    scene = tmp_path / "s.toml"
    scene.write_text(f"""
[domain]
lx = 1.0
ly = 0.2
[grid]
nx = 10
ny = 2
[material]
density = 2650.0
heat_capacity = 100.0
conductivity = 100.0
[microstructure]
kind = "uniform"
porosity = 0.13
fabric = 0.0
[conductivity]
provider = "http"
url = "{_dead_url()}"
[time]
dt = 1.0
end = 2.0
[boundary.bottom]
kind = "temperature"
value = 100.0
""")
    out = subprocess.run([sys.executable, "-m", "grainheat.clients.cli", "fvm", "run",
                          str(scene)], capture_output=True, text=True, timeout=120)
    assert out.returncode == 2, out.stderr  # the scene's URL: bad input, named
    assert "conductivity.url: no grainheat service at http://127.0.0.1:" in out.stderr
    assert "Traceback" not in out.stderr
