"""The compose file parses (Debian's docker-compose needs no engine for `config`)."""
import os
import shutil
import subprocess
from pathlib import Path

import pytest

COMPOSE = Path(__file__).resolve().parents[2] / "docker" / "compose.yml"
# CI (.ci/run) installs docker-compose: there a missing one is a failure; elsewhere a skip
pytestmark = pytest.mark.skipif(shutil.which("docker-compose") is None
                                and not os.environ.get("CI"),
                                reason="docker-compose is not installed")


def _config(env):
    return subprocess.run(["docker-compose", "-f", str(COMPOSE), "config"], capture_output=True,
                          text=True, env=env, timeout=60)


def test_compose_config_is_valid_with_a_token():
    out = _config({**os.environ, "GRAINHEAT_API_TOKEN": "t"})
    assert out.returncode == 0, out.stderr
    for service in ("inference", "scheduler", "worker", "campaign", "train"):
        assert f"  {service}:" in out.stdout


def test_compose_refuses_to_start_without_a_token():
    env = {k: v for k, v in os.environ.items() if k != "GRAINHEAT_API_TOKEN"}
    out = _config(env)
    assert out.returncode != 0 and "GRAINHEAT_API_TOKEN" in out.stderr
