"""The service's /docs without the internet: every file the page loads comes from the service
itself, and (with Chromium) a screenshot of the page in headless Chromium with no network
beyond loopback (every other address goes to a dead proxy),
``docs/figures/service_docs_offline.png``.

Without ``chromium`` (Debian: ``apt-get install chromium``) the screenshot is left out and the
section says so; the check of the page's files runs all the same.

    python benchmarks/suite.py docs-offline --write
"""
from __future__ import annotations

import re
import shutil
import subprocess
from pathlib import Path

from grainheat.services.inference.launch import start_service, stop_service
from grainheat.services.inference.registry import default_model_path

FIGURE = "service_docs_offline.png"


def measure(figures: Path | None = None, budget_ms: int = 8000) -> str:
    import httpx

    chromium = shutil.which("chromium") or shutil.which("chromium-browser")
    proc, url = start_service(default_model_path())
    try:
        page = httpx.get(url + "/docs", timeout=10)
        page.raise_for_status()
        links = sorted(set(re.findall(r"""(?:src|href)\s*=\s*['"]([^'"]+)['"]""", page.text))
                       | set(re.findall(r"""url:\s*['"]([^'"]+)['"]""", page.text)))
        rows = []
        for link in links:
            local = link.startswith("/")
            answer = httpx.get(url + link, timeout=10) if local else None
            rows.append((link, "the service" if local else "**elsewhere**",
                         answer.status_code if answer is not None else "—",
                         len(answer.content) if answer is not None else "—"))
        shot = None
        if chromium is not None and figures is not None:
            figures.mkdir(parents=True, exist_ok=True)
            shot = figures / FIGURE
            subprocess.run([chromium, "--headless", "--no-sandbox", "--disable-gpu",
                            "--proxy-server=http://127.0.0.1:9",
                            f"--virtual-time-budget={budget_ms}", "--window-size=1280,1000",
                            f"--screenshot={shot}", url + "/docs"],
                           check=True, capture_output=True, timeout=120)
    finally:
        stop_service(proc)
    offline = all(where == "the service" and status == 200 for _, where, status, _ in rows)
    lines = [f"`GET /docs` of `grainheat serve` (the shipped model): {len(page.content)} bytes "
             f"of HTML loading {len(rows)} files:", "",
             "| file | served by | status | bytes |", "|---|---|---|---|"]
    lines += [f"| `{link}` | {where} | {status} | {size} |" for link, where, status, size in rows]
    lines += ["", "**Offline:** " + ("every file the page loads comes from the service."
                                     if offline else "**no**: a file comes from elsewhere or "
                                     "fails.")]
    if shot is not None:
        version = subprocess.run([str(chromium), "--version"], capture_output=True,
                                 text=True).stdout.strip()
        lines += ["", f"Screenshot in headless {version or 'Chromium'}, every address but "
                  "loopback sent to a dead proxy:", "",
                  f"![/docs offline](docs/figures/{FIGURE})"]
    else:
        lines += ["", "No screenshot this run (`chromium` is not installed here)."
                  if chromium is None else "No screenshot this run (no figure folder)."]
    return "\n".join(lines)


if __name__ == "__main__":
    from suite import script_main

    script_main("docs-offline")
