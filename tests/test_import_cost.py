"""The API client stays light: importing it pulls in none of the heavy numerical stacks."""
import json
import subprocess
import sys

import pytest

HEAVY = ("numba", "onnxruntime", "torch", "scipy", "fastapi")


@pytest.mark.parametrize("module", ["grainheat.clients.api.client"])
def test_importing_the_client_loads_no_heavy_package(module):
    """Checked in a fresh interpreter, by what lands in ``sys.modules`` (never by time)."""
    code = (f"import json, sys; import {module}; "
            f"print(json.dumps(sorted({{m.split('.')[0] for m in sys.modules}} & {set(HEAVY)!r})))")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          timeout=120)
    assert done.returncode == 0, done.stderr
    loaded = json.loads(done.stdout.strip().splitlines()[-1])
    assert not loaded, (f"import {module} loads {loaded}; see who imports them with "
                        f"python -X importtime -c 'import {module}'")
