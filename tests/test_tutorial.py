"""docs/tutorial.md runs: its python code blocks, in order, as one script in an empty folder
(the service it starts listens on 127.0.0.1)."""
import re
import subprocess
import sys
from pathlib import Path

import pytest

TUTORIAL = Path(__file__).resolve().parents[1] / "docs" / "tutorial.md"


def _blocks() -> list[str]:
    return re.findall(r"^```python\n(.*?)^```", TUTORIAL.read_text(), re.MULTILINE | re.DOTALL)


def test_the_tutorial_has_code():
    assert len(_blocks()) >= 5


def test_the_tutorial_runs(tmp_path):
    pytest.importorskip("httpx")
    pytest.importorskip("meshio")
    script = tmp_path / "tutorial.py"
    script.write_text("\n\n".join(_blocks()))
    out = subprocess.run([sys.executable, str(script)], cwd=tmp_path, capture_output=True,
                         text=True, timeout=300)
    assert out.returncode == 0, out.stderr[-4000:]
    assert "middle: packing's K" in out.stdout
    assert (tmp_path / "my_bed" / "scene.toml").exists()
    assert (tmp_path / "direct" / "temperature.pvd").exists()
