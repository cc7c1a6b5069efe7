"""The two commands that run until stopped: ``serve`` logs the URL it listens on and with
``--json`` prints one object at exit; ``worker --json`` prints one as its workers start."""
import json
import os
import signal
import subprocess
import sys
import time

import httpx
import pytest

CLI = [sys.executable, "-m", "grainheat.clients.cli"]


def _env():
    return {k: v for k, v in os.environ.items()
            if k not in ("GRAINHEAT_API_TOKEN", "GRAINHEAT_ADMIN_TOKEN")}


def test_serve_logs_its_url_and_prints_json_at_exit():
    proc = subprocess.Popen([*CLI, "serve", "--host", "127.0.0.1", "--port", "0", "--json"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            env=_env())
    try:
        deadline = time.time() + 90
        url = None
        while url is None:
            line = proc.stderr.readline()
            assert line or proc.poll() is None, "serve ended before it listened"
            assert time.time() < deadline, "no URL logged"
            if "listening on " in line:
                url = line.split("listening on ")[1].split()[0]
        assert url.startswith("http://127.0.0.1:") and not url.endswith(":0")
        assert httpx.get(url + "/readyz", timeout=5).status_code == 200
    finally:
        proc.send_signal(signal.SIGINT)
        out, err = proc.communicate(timeout=60)
    assert proc.returncode == 0, err[-2000:]
    result = json.loads(out)
    assert result["url"] == url and result["model"].endswith(".onnx")
    assert len(result["sha256"]) == 64 and result["served_s"] > 0


def test_worker_json_is_printed_as_the_workers_start():
    pytest.importorskip("distributed")
    proc = subprocess.Popen([*CLI, "worker", "--scheduler", "tcp://127.0.0.1:9", "--nworkers",
                             "1", "--json"], stdout=subprocess.PIPE, stderr=subprocess.DEVNULL,
                            text=True, env=_env())
    try:
        line = proc.stdout.readline()
    finally:  # SIGTERM: dask worker stops its nanny and worker processes with it
        proc.terminate()
        try:
            proc.wait(timeout=30)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait(timeout=30)
    result = json.loads(line)
    assert result["scheduler"] == "tcp://127.0.0.1:9" and result["nworkers"] == 1
    assert result["command"][1:3] == ["-m", "distributed.cli.dask_worker"]
