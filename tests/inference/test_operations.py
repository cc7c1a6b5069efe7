"""The service as its operator runs it (issue 14), on real uvicorn servers on 127.0.0.1: the
query and admin tokens kept apart, /metrics counting what happened, the docs served offline,
the access log, and every tunable setting a ``serve`` flag.
"""
import json
import os
import re
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import httpx
import pytest

from grainheat.services.inference.flags import TUNABLE
from grainheat.services.inference.launch import start_service, stop_service
from grainheat.services.inference.registry import default_model_path
from grainheat.services.inference.settings import ServiceSettings

from .conftest import free_port, running_server
from .helpers import GOOD

# 1. tokens: admin apart from query -----------------------------------------------------------

def test_admin_and_query_tokens_are_apart():
    env = {"GRAINHEAT_API_TOKEN": "query-token", "GRAINHEAT_ADMIN_TOKEN": "admin-token"}
    query, admin = ({"authorization": f"Bearer {t}"} for t in ("query-token", "admin-token"))
    with running_server(env=env) as url:
        assert httpx.post(url + "/v1/admin/reload", headers=query).status_code == 401
        assert httpx.post(url + "/v1/admin/reload").status_code == 401
        assert httpx.post(url + "/v1/admin/reload", headers=admin).status_code == 200
        body = {"porosity": [0.13], "fabric": [0.0], "conductivity": 100}
        assert httpx.post(url + "/v1/conductivity", json=body, headers=admin).status_code == 401
        assert httpx.post(url + "/v1/conductivity", json=body, headers=query).status_code == 200
        for path in ("/docs", "/openapi.json", "/v1/model"):
            assert httpx.get(url + path).status_code == 401
            assert httpx.get(url + path, headers=query).status_code == 200
        assert httpx.get(url + "/healthz").status_code == 200
    with running_server(env={"GRAINHEAT_API_TOKEN": "query-token"}) as url:
        r = httpx.post(url + "/v1/admin/reload", headers=query)
        assert r.status_code == 403 and "GRAINHEAT_ADMIN_TOKEN" in r.json()["detail"]


def test_one_token_for_both_is_refused_at_start():
    env = {**os.environ, "GRAINHEAT_API_TOKEN": "same", "GRAINHEAT_ADMIN_TOKEN": "same"}
    out = subprocess.run([sys.executable, "-m", "grainheat.clients.cli", "serve", "--port",
                          "1"], capture_output=True, text=True, timeout=60, env=env)
    assert out.returncode == 2 and "must differ" in out.stderr


# 2. /metrics, the offline docs, the access log, the flags ------------------------------------

def _metric(text: str, name: str, **labels) -> float:
    want = ",".join(f'{k}="{v}"' for k, v in labels.items())
    labelled = r"\{" + re.escape(want) + r"\}" if want else ""
    pattern = "^" + re.escape(name) + labelled + r" (\S+)"
    found = re.search(pattern, text, re.MULTILINE)
    return float(found.group(1)) if found else 0.0


def test_metrics_count_what_happened():
    with running_server() as url:
        for _ in range(3):
            httpx.post(url + "/v1/conductivity", json={"porosity": [0.13, 0.4],
                                                       "fabric": [0.0, 0.0],
                                                       "conductivity": 100})
        httpx.post(url + "/v1/conductivity", json={"porosity": [0.13, 0.4], "fabric": [0, 0],
                                                   "conductivity": 100, "outside": "reject"})
        httpx.post(url + "/v1/admin/reload")
        text = httpx.get(url + "/metrics").text
        sha = httpx.get(url + "/readyz").json()["model_sha256"]
    assert _metric(text, "grainheat_requests_total", route="/v1/conductivity",
                   status="200") == 3
    assert _metric(text, "grainheat_requests_total", route="/v1/conductivity",
                   status="422") == 1
    assert _metric(text, "grainheat_outside_validity_items_total", policy="clamp") == 3
    assert _metric(text, "grainheat_rejected_items_total", reason="OutsideValidityError") == 2
    assert _metric(text, "grainheat_items_per_request_count") == 3
    assert _metric(text, "grainheat_items_per_request_sum") == 6
    assert _metric(text, "grainheat_model_swaps_total") == 1
    assert _metric(text, "grainheat_model_info", sha256=sha) == 1
    assert _metric(text, "grainheat_request_seconds_count", route="/v1/conductivity") == 4
    assert _metric(text, "grainheat_event_loop_lag_seconds_count") > 0  # sampled every 20 ms


def test_docs_reference_nothing_outside(server):
    page = httpx.get(server + "/docs").text
    assert "swagger-ui-bundle.js" in page
    assert not re.findall(r"(?:src|href|url)\s*[:=]\s*['\"]?(?:https?:)?//", page), page
    for asset in re.findall(r"(?:src|href)=\"(/docs/assets/[^\"]+)\"", page):
        assert httpx.get(server + asset).status_code == 200, asset


def test_docs_render_in_a_browser_without_network(server):
    """Headless Chromium with every outside address sent to a dead proxy: Swagger UI runs
    from the package's files and renders the API's title from /openapi.json."""
    chromium = shutil.which("chromium") or shutil.which("chromium-browser")
    if chromium is None:
        pytest.skip("chromium is not installed (Debian: apt-get install chromium)")
    out = subprocess.run([chromium, "--headless", "--no-sandbox", "--disable-gpu",
                          "--proxy-server=http://127.0.0.1:9", "--virtual-time-budget=8000",
                          "--dump-dom", server + "/docs"], capture_output=True, text=True,
                         timeout=120)
    assert 'class="title">grainheat inference' in out.stdout, out.stderr[-2000:]
    assert "/v1/conductivity" in out.stdout


def test_access_log_is_off_by_default_and_one_json_line_with_the_flag():
    for args, expect in (((), 0), (("--access-log",), 2)):
        proc, url = start_service(default_model_path(), *args)
        try:
            for _ in range(2):
                httpx.post(url + "/v1/conductivity", content=GOOD,
                           headers={"content-type": "application/json"})
        finally:
            stop_service(proc)
        lines = [json.loads(line) for line in proc.stderr.read().splitlines()
                 if line.startswith("{")]
        assert len(lines) == expect
        for line in lines:
            assert line["route"] == "/v1/conductivity" and line["status"] == 200
            assert line["items"] == 1 and line["ms"] > 0


def test_every_tunable_setting_is_a_serve_flag_with_the_models_default():
    """The flags come from plain data (fast --help); the settings model takes its defaults
    and descriptions from the same table, and every other field is special (model, db) or
    secret (tokens, environment only)."""
    fields = ServiceSettings.model_fields
    assert set(fields) - set(TUNABLE) == {"model_path", "db_path", "token", "admin_token"}
    for name, (kind, default, text) in TUNABLE.items():
        assert fields[name].default == default and fields[name].description == text
        assert fields[name].annotation is kind
    out = subprocess.run([sys.executable, "-m", "grainheat.clients.cli", "serve", "--help"],
                         capture_output=True, text=True, timeout=60)
    for name in TUNABLE:
        assert "--" + name.replace("_", "-") in out.stdout


# 3. tokens, settings and start-up (issue 25, case 6) ------------------------------------------

def _serve(env_extra: dict, *args: str) -> subprocess.CompletedProcess:
    env = {k: v for k, v in os.environ.items()
           if k not in ("GRAINHEAT_API_TOKEN", "GRAINHEAT_ADMIN_TOKEN", "TOKEN")}
    return subprocess.run([sys.executable, "-m", "grainheat.clients.cli", "serve", "--port",
                           "1", *args], capture_output=True, text=True, timeout=60,
                          env={**env, **env_extra})


@pytest.mark.parametrize("token", ["tökén-ünïcode", "trailing-space ", " leading", "a b",
                                   "tab\there"])
def test_a_token_no_header_can_carry_is_refused_at_start(token):
    """A non-ASCII token worked on /v1/conductivity only (the hot route compares UTF-8,
    FastAPI Latin-1) and one with a space at an end could never match (uvicorn strips it from
    the header); both are exit 2 now, naming the variable and not showing the token."""
    out = _serve({"GRAINHEAT_API_TOKEN": token})
    assert out.returncode == 2, out.stderr[-2000:]
    assert "GRAINHEAT_API_TOKEN" in out.stderr and token.strip() not in out.stderr


def test_equal_tokens_are_refused_without_printing_them():
    out = _serve({"GRAINHEAT_API_TOKEN": "twin-secret-42", "GRAINHEAT_ADMIN_TOKEN":
                  "twin-secret-42"})
    assert out.returncode == 2 and "must differ" in out.stderr
    assert "twin-secret-42" not in out.stderr


def test_a_variable_named_plainly_token_is_not_the_api_token():
    """``TOKEN`` (or ``token``) in the environment became the API token; only
    GRAINHEAT_API_TOKEN is read now."""
    with running_server(env={"TOKEN": "not-mine", "token": "nor-this"}) as url:
        assert httpx.get(url + "/v1/model").status_code == 200
        assert httpx.post(url + "/v1/conductivity", content=GOOD,
                          headers={"content-type": "application/json"}).status_code == 200


def test_the_tokenless_admin_route_answers_only_local_clients(server):
    """A server without tokens (loopback only) accepted a reload POSTed as text/plain from
    any Origin and for any Host: a web page could reach it (DNS rebinding, a cross-site
    form). Such requests are refused now; a local client's reload works."""
    reload = server + "/v1/admin/reload"
    assert httpx.post(reload, content=b"{}", headers={"content-type": "text/plain"}
                      ).status_code == 415
    r = httpx.post(reload, headers={"origin": "http://evil.example"})
    assert r.status_code == 403 and "Origin" in r.json()["detail"]
    r = httpx.post(reload, headers={"host": "evil.example:8000"})
    assert r.status_code == 403 and "DNS rebinding" in r.json()["detail"]
    assert httpx.post(reload, headers={"host": "localhost:8000"}).status_code == 200
    assert httpx.post(reload, json={}).status_code == 200


def _maps(pid: int) -> str:
    try:
        return Path(f"/proc/{pid}/maps").read_text()
    except OSError:
        return ""


@pytest.mark.parametrize("mapped", ["pydantic_core", "onnxruntime"])
def test_sighup_during_start_up_is_a_reload_not_the_end(mapped):
    """A SIGHUP during start-up ended the process; now it is one reload once the server
    serves. Sent once ``mapped``'s compiled library is in the process: pydantic's while the
    dispatcher imports its commands (before any command code runs), onnxruntime's while
    ``serve`` loads its model (the port not yet bound)."""
    if not Path("/proc/self/maps").exists():
        pytest.skip("needs Linux /proc")
    port = free_port()
    env = {k: v for k, v in os.environ.items() if k != "GRAINHEAT_API_TOKEN"}
    proc = subprocess.Popen([sys.executable, "-m", "grainheat.clients.cli", "serve", "--port",
                             str(port), "--model", str(default_model_path())], env=env,
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    try:
        deadline = time.time() + 60
        while mapped not in _maps(proc.pid):
            assert proc.poll() is None and time.time() < deadline, proc.stderr.read()[-2000:]
            time.sleep(0.005)
        proc.send_signal(signal.SIGHUP)
        url = f"http://127.0.0.1:{port}"
        while True:
            assert proc.poll() is None, f"SIGHUP ended serve: rc {proc.returncode}"
            assert time.time() < deadline
            try:
                if httpx.get(url + "/readyz", timeout=1).status_code == 200:
                    break
            except httpx.HTTPError:
                time.sleep(0.05)
        while httpx.get(url + "/readyz", timeout=5).json()["swaps"] < 1:  # the folded reload
            assert time.time() < deadline
            time.sleep(0.05)
        assert proc.poll() is None
    finally:
        stop_service(proc)


def test_a_port_in_use_is_exit_1_with_a_clear_message(server):
    """uvicorn's own exit (3) became ``grainheat: failed: …``, exit 1, never a traceback."""
    port = server.rsplit(":", 1)[1]
    out = _serve({}, "--port", port)
    assert out.returncode == 1, out.stderr[-2000:]
    assert "grainheat: failed: the server could not start" in out.stderr
    assert "internal error" not in out.stderr and "Traceback" not in out.stderr
