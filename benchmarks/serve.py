"""Record ``grainheat bench serve`` in BENCHMARKS.md.

    python benchmarks/serve.py --write
"""
from __future__ import annotations

import argparse
import json
import subprocess
import sys
from pathlib import Path

from _tables import replace_section

ROOT = Path(__file__).resolve().parents[1]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--write", action="store_true")
    args = parser.parse_args()
    out = subprocess.run([sys.executable, "-m", "grainheat.clients.cli", "bench", "serve",
                          "--json"], capture_output=True, text=True, check=True)
    result = json.loads(out.stdout)
    print(json.dumps(result, indent=1))
    if args.write:
        lines = ["Loopback, our client; floor = the same model in-process (validity check "
                 "included). 2 cores shared by server and clients.", "",
                 "| items | in-process | JSON median / p99 | ratio | binary median / p99 | ratio |",
                 "|---|---|---|---|---|---|"]
        for r in result["batches"]:
            j, b = r["json"], r["binary"]
            lines.append(f"| {r['items']} | {r['in_process_median_s'] * 1e3:.3f} ms | "
                         f"{j['median_s'] * 1e3:.2f} / {j['p99_s'] * 1e3:.2f} ms | "
                         f"{j['ratio_to_in_process']:.1f}× | {b['median_s'] * 1e3:.2f} / "
                         f"{b['p99_s'] * 1e3:.2f} ms | {b['ratio_to_in_process']:.1f}× |")
        e = result["bare_echo_1280_binary"]
        lines.append(f"\nBare uvicorn echo of the same 1 280-item binary body (no FastAPI, no "
                     f"model), same session: {e['median_s'] * 1e3:.2f} ms median; the service's "
                     f"binary round trip is {e['service_ratio']:.1f}× that.")
        c = result["concurrent"]
        lines.append(f"\n{c['clients']} concurrent clients, {c['items_per_request']} items per "
                     f"binary request: **{c['items_per_s']:.3g} items/s** (in-process "
                     f"{c['in_process_items_per_s']:.3g} items/s, ratio "
                     f"{c['ratio_to_in_process']:.1f}×).")
        replace_section(ROOT / "BENCHMARKS.md", "serve", "\n".join(lines))


if __name__ == "__main__":
    main()
