"""Screenshot of the service's /docs in headless Chromium with no network beyond loopback
(every other address goes to a dead proxy), written to docs/figures/service_docs_offline.png.

    python benchmarks/docs_offline.py
"""
from __future__ import annotations

import shutil
import subprocess
import sys
from pathlib import Path

from grainheat.services.inference.launch import start_service, stop_service
from grainheat.services.inference.registry import default_model_path

ROOT = Path(__file__).resolve().parents[1]
OUT = ROOT / "docs" / "figures" / "service_docs_offline.png"


def main() -> None:
    chromium = shutil.which("chromium") or shutil.which("chromium-browser")
    if chromium is None:
        sys.exit("chromium is not installed (Debian: apt-get install chromium)")
    proc, url = start_service(default_model_path())
    try:
        subprocess.run([chromium, "--headless", "--no-sandbox", "--disable-gpu",
                        "--proxy-server=http://127.0.0.1:9", "--virtual-time-budget=8000",
                        "--window-size=1280,1000", f"--screenshot={OUT}", url + "/docs"],
                       check=True, capture_output=True, timeout=120)
    finally:
        stop_service(proc)
    print(OUT)


if __name__ == "__main__":
    main()
