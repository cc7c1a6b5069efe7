"""Record ``grainheat bench serve`` in BENCHMARKS.md.

    python benchmarks/suite.py serve --write
"""
from __future__ import annotations

import json
import subprocess
import sys


def measure(repeats: int = 200, seconds: float = 5.0) -> str:
    out = subprocess.run([sys.executable, "-m", "grainheat.clients.cli", "bench", "serve",
                          "--repeats", str(repeats), "--seconds", str(seconds), "--json"],
                         capture_output=True, text=True, check=True)
    return "\n".join(table(json.loads(out.stdout)))


GOALS = [("binary 1 280 items / echo", "binary_1280_over_echo", "≤ 1.3×", "{:.2f}×"),
         ("binary 1 item / echo", "one_item_over_echo", "≤ 1.3×", "{:.2f}×"),
         ("JSON 1 item / echo", "one_item_json_over_echo", "—", "{:.2f}×"),
         ("JSON 1 280 items / echo", "json_1280_over_echo", "≤ 3×", "{:.2f}×"),
         ("JSON 10⁵ items", "json_100000_s", "≤ 60 ms", "ms"),
         ("in-process 1 280 / bare onnxruntime", "in_process_over_bare_onnxruntime", "≤ 2×",
          "{:.2f}×"),
         ("4 clients × 1 280 binary", "concurrent_items_per_s", "≥ 2·10⁶ items/s", "items")]


def table(result: dict) -> list[str]:
    lines = ["Loopback, one run. Round trips by one raw httpx client, the service and a bare "
             "uvicorn echo of the same body alternated request by request (the echo is the "
             "transport floor); the model floor is the surrogate in-process against bare "
             "onnxruntime on the same inputs. 2 cores shared by the server, the clients and "
             "whatever else runs.", "",
             "| goal | measured | target |", "|---|---|---|"]
    for label, key, target, fmt in GOALS:
        value = result["goals"][key]
        shown = (f"{value * 1e3:.1f} ms" if fmt == "ms" else
                 f"{value:.3g} items/s" if fmt == "items" else fmt.format(value))
        lines.append(f"| {label} | {shown} | {target} |")
    lines += ["", "| items | JSON median / p99 | echo | ratio | binary median / p99 | echo | "
              "ratio |", "|---|---|---|---|---|---|---|"]
    for r in result["batches"]:
        j, b = r["json"], r["binary"]
        lines.append(f"| {r['items']} | {j['median_s'] * 1e3:.2f} / {j['p99_s'] * 1e3:.2f} ms "
                     f"| {j['echo_median_s'] * 1e3:.2f} ms | {j['ratio_to_echo']:.2f}× | "
                     f"{b['median_s'] * 1e3:.2f} / {b['p99_s'] * 1e3:.2f} ms | "
                     f"{b['echo_median_s'] * 1e3:.2f} ms | {b['ratio_to_echo']:.2f}× |")
    p = result["in_process_1280"]
    c = result["concurrent"]
    lines += ["", f"In-process, 1 280 items: bare onnxruntime {p['bare_onnxruntime_s'] * 1e6:.0f} "
              f"µs, `Surrogate.conductivity` {p['surrogate_s'] * 1e6:.0f} µs. Our typed client "
              f"(httpx + retries + decoding), 1 280 binary: "
              f"{result['typed_client_1280_binary_s'] * 1e3:.2f} ms.",
              "", f"{c['clients']} client processes (raw keep-alive sockets), "
              f"{c['items_per_request']} items per binary request, {c['requests']} requests in "
              f"{c['seconds']:.1f} s: **{c['items_per_s']:.3g} items/s** (one in-process "
              f"caller: {c['in_process_items_per_s']:.3g} items/s)."]
    return lines


if __name__ == "__main__":
    from suite import script_main

    script_main("serve")
