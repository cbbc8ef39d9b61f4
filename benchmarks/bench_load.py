"""Load on the REST API: concurrent clients planning the paper case; figures, not a test.

Starts ``hexaplan serve`` on a temporary SQLite file (or targets ``--url``), then
``--clients`` threads each create -> plan (robot schedule) -> poll until done,
``--plans`` times, while one more thread probes ``GET /health`` every 20 ms.
Prints plan latency (submit to done: p50 / p95 / max), throughput, and the
``/health`` latency during the load (target p99 < 50 ms).

    python benchmarks/bench_load.py --clients 8 --plans 3 [--workers 2] [--json OUT.json]
"""

from __future__ import annotations

import argparse
import json
import os
import signal
import socket
import statistics
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path
from typing import Any

import httpx

ROOT = Path(__file__).resolve().parents[1]
TOKEN = "bench-load-token-0123456789"


def _pct(xs: list[float], q: float) -> float:
    if not xs:
        return float("nan")
    s = sorted(xs)
    return s[min(len(s) - 1, max(0, round(q / 100 * (len(s) - 1))))]


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port: int = s.getsockname()[1]
        return port


def _start_server(workers: int, db: Path) -> tuple[subprocess.Popen[bytes], str]:
    port = _free_port()
    env = {
        **os.environ,
        "HEXAPLAN_API_TOKENS": TOKEN,
        "HEXAPLAN_JOB_WORKERS": str(workers),
        "HEXAPLAN_QUEUE_MAX": "1000",
    }
    proc = subprocess.Popen(
        [sys.executable, "-m", "app.cli", "serve", "--port", str(port), "--db", str(db)],
        env=env,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        start_new_session=True,
    )
    url = f"http://127.0.0.1:{port}"
    t0 = time.monotonic()
    while time.monotonic() - t0 < 60:
        try:
            if httpx.get(f"{url}/health", timeout=1).status_code == 200:
                print(f"server up in {time.monotonic() - t0:.2f} s", file=sys.stderr)
                return proc, url
        except httpx.TransportError:
            time.sleep(0.05)
    proc.kill()
    raise SystemExit("server did not start")


def run(url: str, clients: int, plans: int) -> dict[str, Any]:
    headers = {"Authorization": f"Bearer {TOKEN}"}
    case = json.loads((ROOT / "examples" / "paper_case.json").read_text())
    latencies: list[float] = []
    health: list[float] = []
    errors: list[str] = []
    lock = threading.Lock()
    stop = threading.Event()

    def probe() -> None:
        with httpx.Client() as c:
            while not stop.is_set():
                t = time.perf_counter()
                r = c.get(f"{url}/api/v1/health")
                dt = time.perf_counter() - t
                if r.status_code == 200:
                    health.append(dt)
                time.sleep(0.02)

    def client(k: int) -> None:
        with httpx.Client(base_url=f"{url}/api/v1", headers=headers, timeout=30) as c:
            case_id = c.post("/cases", json=case).json()["id"]
            for j in range(plans):
                t = time.perf_counter()
                r = c.post(
                    f"/cases/{case_id}/plans", json={"seed": k * 100 + j, "schedule": "robot"}
                )
                if r.status_code != 202:
                    with lock:
                        errors.append(f"submit {r.status_code}")
                    continue
                plan_url = r.json()["url"].removeprefix("/api/v1")
                while True:
                    body = c.get(plan_url).json()
                    if body["job"]["state"] in ("done", "failed"):
                        break
                    time.sleep(0.05)
                dt = time.perf_counter() - t
                with lock:
                    if body["job"]["state"] == "done" and body.get("ok"):
                        latencies.append(dt)
                    else:
                        errors.append(f"{body['job']['state']}: {body['job']['error']}")

    prober = threading.Thread(target=probe)
    prober.start()
    t0 = time.perf_counter()
    threads = [threading.Thread(target=client, args=(k,)) for k in range(clients)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    wall = time.perf_counter() - t0
    stop.set()
    prober.join()
    return {
        "clients": clients,
        "plans_per_client": plans,
        "plans_done": len(latencies),
        "errors": errors,
        "wall_s": round(wall, 3),
        "throughput_plans_per_s": round(len(latencies) / wall, 4),
        "plan_latency_s": {
            "p50": round(_pct(latencies, 50), 3),
            "p95": round(_pct(latencies, 95), 3),
            "max": round(max(latencies, default=float("nan")), 3),
        },
        "health_latency_ms": {
            "n": len(health),
            "p50": round(1e3 * _pct(health, 50), 2),
            "p99": round(1e3 * _pct(health, 99), 2),
            "max": round(1e3 * max(health, default=float("nan")), 2),
            "mean": round(1e3 * statistics.fmean(health), 2) if health else None,
        },
    }


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--clients", type=int, default=8)
    ap.add_argument("--plans", type=int, default=3, help="plans per client")
    ap.add_argument("--workers", type=int, default=2, help="server job processes")
    ap.add_argument("--url", default=None, help="an already running server (token: see TOKEN)")
    ap.add_argument("--json", default=None, help="also write the figures here")
    args = ap.parse_args()
    proc = None
    with tempfile.TemporaryDirectory() as d:
        url = args.url
        if url is None:
            proc, url = _start_server(args.workers, Path(d) / "load.db")
        try:
            out = run(url, args.clients, args.plans)
        finally:
            if proc is not None:
                proc.send_signal(signal.SIGTERM)
                proc.wait(timeout=30)
    out["server_job_workers"] = args.workers
    print(json.dumps(out, indent=2))
    h = out["health_latency_ms"]
    print(
        f"plans {out['plans_done']}/{args.clients * args.plans} in {out['wall_s']} s "
        f"({out['throughput_plans_per_s']} /s); latency p50 {out['plan_latency_s']['p50']} s, "
        f"p95 {out['plan_latency_s']['p95']} s; /health p50 {h['p50']} ms, p99 {h['p99']} ms "
        f"(target < 50 ms)",
        file=sys.stderr,
    )
    if args.json:
        Path(args.json).write_text(json.dumps(out, indent=2), encoding="utf-8")
    return 0 if not out["errors"] else 1


if __name__ == "__main__":
    sys.exit(main())
