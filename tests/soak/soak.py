#!/usr/bin/env python3
"""Soak and fault load against a running ``shapecomplete serve`` (scripts/soak.sh runs it).

CLIENTS threads for DURATION seconds, each drawing one request after another from a
fixed mix:

* ``tsdf``: a bundled sample scan (``GET /v1/samples``) posted as a ``.sdf``, 64³ answer;
* ``frames``: four depth frames of the client tests' table (clients/python/tests/scene.py)
  posted as JSON, 64³ answer;
* ``grpc``: the same frames streamed over gRPC ``CompleteFrames``;
* ``bad``: a malformed request of a few kinds (truncated ``.sdf``, bad JSON, a bad
  option, a non-rigid pose); it must get a 4xx / INVALID_ARGUMENT;
* ``disconnect``: a raw socket that sends a complete request, or half of its body, and
  hangs up without reading the answer.

While the load runs the server's RSS is read from ``/proc/PID/status`` once a second.
The verdict (exit status 1 when any check fails, with a JSON report on stdout):

* no 5xx (HTTP) and no UNAVAILABLE / INTERNAL / DEADLINE_EXCEEDED (gRPC), no transport
  errors on the good requests;
* every bad request refused with a 4xx / INVALID_ARGUMENT;
* for each good kind p99 <= 3 x p50 of its latency;
* RSS flat: the mean of the last 15 s is within RSS_SLACK_MB of the mean of the 15 s
  before it;
* after the load, ``shapecomplete_in_flight`` and ``shapecomplete_queued`` are back to 0
  (no leaked counters: in-flight gauges are read from /metrics).

    python3 tests/soak/soak.py --addr 127.0.0.1:8080 --pid PID --duration 60 --clients 8
"""

import argparse
import json
import os
import random
import socket
import statistics
import sys
import threading
import time
import urllib.request

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.join(HERE, "..", "..", "clients", "python", "tests"))
import scene  # noqa: E402

import shapecomplete_client as sc  # noqa: E402
from shapecomplete_client import errors  # noqa: E402

MIX = [("tsdf", 4), ("frames", 2), ("grpc", 2), ("bad", 1), ("disconnect", 1)]
GOOD = ("tsdf", "frames", "grpc")


def percentile(xs, q):
    xs = sorted(xs)
    if not xs:
        return float("nan")
    i = min(len(xs) - 1, max(0, int(round(q * (len(xs) - 1)))))
    return xs[i]


def rss_mb(pid):
    with open(f"/proc/{pid}/status") as f:
        for line in f:
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1024.0
    raise RuntimeError(f"no VmRSS for pid {pid}")


def metric(addr, name):
    body = urllib.request.urlopen(f"http://{addr}/metrics", timeout=10).read().decode()
    total = 0.0
    seen = False
    for line in body.splitlines():
        if line.startswith(name) and (line[len(name)] in " {"):
            total += float(line.rsplit(" ", 1)[1])
            seen = True
    return total if seen else None


class Load:
    def __init__(self, args):
        self.args = args
        self.addr = args.addr
        self.http = sc.Client(f"http://{args.addr}", timeout=120)
        self.grpc = sc.GrpcClient(args.addr, timeout=120)
        samples = json.loads(urllib.request.urlopen(f"http://{args.addr}/v1/samples", timeout=10).read())
        items = samples["samples"] if isinstance(samples, dict) else samples
        self.sdfs = [urllib.request.urlopen(f"http://{args.addr}{s['url']}", timeout=10).read()
                     for s in items[:4]]
        poses = scene.poses()
        depths = [scene.render(p) for p in poses]
        self.frames = sc.Frames(
            intrinsics=sc.Intrinsics(scene.W, scene.H, scene.FX, scene.FY, scene.CX, scene.CY),
            frames=[sc.DepthFrame(pose=p, depth_png=scene.png16(d)) for p, d in zip(poses, depths)],
            depth_scale=scene.DEPTH_SCALE, depth_max=scene.DEPTH_MAX,
            box=sc.Box(scene.BOX_ORIGIN, scene.BOX_SIZE), empty_pixels="free")
        self.frames_json = json.dumps(self.frames.to_json()).encode()
        self.lock = threading.Lock()
        self.latency = {k: [] for k in GOOD}
        self.counts = {}
        self.failures = []

    def count(self, key):
        with self.lock:
            self.counts[key] = self.counts.get(key, 0) + 1

    def fail(self, what):
        with self.lock:
            if len(self.failures) < 50:
                self.failures.append(what)
        self.count("failures")

    # --- the request kinds -------------------------------------------------------------
    def tsdf(self, rng):
        self.http.complete(sdf=rng.choice(self.sdfs), resolution=64, format="ply")

    def frames_http(self, rng):
        self.http.complete(frames=self.frames, resolution=64, format="ply")

    def grpc_frames(self, rng):
        self.grpc.complete_frames(self.frames, resolution=64, format="ply")

    def bad(self, rng):
        kind = rng.randrange(4)
        try:
            if kind == 0:
                self.http.complete(sdf=rng.choice(self.sdfs)[:1000], resolution=64)
            elif kind == 1:
                self._raw_post("/v1/complete", b'{"tsdf": [1, 2,', "application/json", read=True,
                               expect_4xx=True)
                return
            elif kind == 2:
                self.http.complete(sdf=rng.choice(self.sdfs), resolution=48)
            else:
                doc = self.frames.to_json()
                doc["frames"][0]["pose"] = [2.0] + doc["frames"][0]["pose"][1:]
                self.http.complete(frames=doc, resolution=32)
        except errors.InvalidRequest:
            self.count("bad_refused")
            return
        except errors.ShapecompleteError as e:
            self.fail(f"bad request {kind}: {type(e).__name__}: {e}")
            return
        self.fail(f"bad request {kind} was accepted")

    def _raw_post(self, path, body, ctype, read, expect_4xx=False, cut=None):
        host, port = self.addr.rsplit(":", 1)
        s = socket.create_connection((host, int(port)), timeout=60)
        try:
            head = (f"POST {path} HTTP/1.1\r\nHost: {self.addr}\r\nContent-Type: {ctype}\r\n"
                    f"Content-Length: {len(body)}\r\nConnection: close\r\n\r\n").encode()
            s.sendall(head + (body if cut is None else body[:cut]))
            if not read:
                return
            answer = b""
            while True:
                chunk = s.recv(65536)
                if not chunk:
                    break
                answer += chunk
            status = int(answer.split(b" ", 2)[1]) if answer.startswith(b"HTTP/") else 0
            if expect_4xx and not 400 <= status < 500:
                self.fail(f"raw bad post got status {status}")
            elif expect_4xx:
                self.count("bad_refused")
        finally:
            s.close()

    def disconnect(self, rng):
        if rng.random() < 0.5:
            # The whole request, then hang up while the server computes.
            self._raw_post("/v1/complete?resolution=64", rng.choice(self.sdfs),
                           "application/octet-stream", read=False)
        else:
            # Half of the body, then hang up.
            sdf = rng.choice(self.sdfs)
            self._raw_post("/v1/complete?resolution=64", sdf, "application/octet-stream",
                           read=False, cut=len(sdf) // 2)
        self.count("disconnects")

    # --- the driver --------------------------------------------------------------------
    def client(self, idx, until):
        rng = random.Random(idx)
        kinds = [k for k, w in MIX for _ in range(w)]
        run = {"tsdf": self.tsdf, "frames": self.frames_http, "grpc": self.grpc_frames,
               "bad": self.bad, "disconnect": self.disconnect}
        while time.monotonic() < until:
            kind = rng.choice(kinds)
            t0 = time.monotonic()
            try:
                run[kind](rng)
            except errors.ShapecompleteError as e:
                self.fail(f"{kind}: {type(e).__name__} (status {e.status}): {e}")
                continue
            except OSError as e:
                self.fail(f"{kind}: transport: {e}")
                continue
            dt = time.monotonic() - t0
            if kind in GOOD:
                with self.lock:
                    self.latency[kind].append(dt)
            self.count(kind)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--addr", required=True)
    ap.add_argument("--pid", type=int, required=True, help="the server's process id (RSS)")
    ap.add_argument("--duration", type=float, default=60.0)
    ap.add_argument("--clients", type=int, default=8)
    ap.add_argument("--rss-slack-mb", type=float, default=16.0)
    ap.add_argument("--no-verdict", action="store_true",
                    help="just load the server (for the SIGTERM-under-load check)")
    args = ap.parse_args()

    load = Load(args)
    start = time.monotonic()
    until = start + args.duration
    threads = [threading.Thread(target=load.client, args=(i, until), daemon=True)
               for i in range(args.clients)]
    for t in threads:
        t.start()
    rss = []
    while any(t.is_alive() for t in threads):
        try:
            rss.append((time.monotonic() - start, rss_mb(args.pid)))
        except (OSError, RuntimeError):
            if args.no_verdict:
                break
            raise
        time.sleep(1.0)
    for t in threads:
        t.join(timeout=130)
    if args.no_verdict:
        return 0

    time.sleep(0.5)
    in_flight = metric(args.addr, "shapecomplete_in_flight")
    queued = metric(args.addr, "shapecomplete_queued")
    checks = {}
    checks["no_failures"] = load.counts.get("failures", 0) == 0
    report = {"duration_s": args.duration, "clients": args.clients, "counts": load.counts,
              "failures": load.failures, "latency_s": {}}
    for k in GOOD:
        xs = load.latency[k]
        p50, p99 = percentile(xs, 0.5), percentile(xs, 0.99)
        report["latency_s"][k] = {"n": len(xs), "p50": round(p50, 3), "p99": round(p99, 3),
                                  "max": round(max(xs), 3) if xs else None}
        checks[f"{k}_p99_within_3x_p50"] = bool(xs) and p99 <= 3.0 * p50
    last = [m for t, m in rss if t >= args.duration - 15]
    before = [m for t, m in rss if args.duration - 30 <= t < args.duration - 15]
    report["rss_mb"] = {"first": round(rss[0][1], 1), "max": round(max(m for _, m in rss), 1),
                        "mean_last_15s": round(statistics.mean(last), 1) if last else None,
                        "mean_15s_before": round(statistics.mean(before), 1) if before else None}
    checks["rss_flat"] = bool(last and before) and \
        statistics.mean(last) - statistics.mean(before) <= args.rss_slack_mb
    report["after"] = {"in_flight": in_flight, "queued": queued}
    checks["no_leaked_in_flight"] = in_flight == 0 and (queued or 0) == 0
    report["checks"] = checks
    print(json.dumps(report, indent=2))
    return 0 if all(checks.values()) else 1


if __name__ == "__main__":
    sys.exit(main())
