#!/usr/bin/env python3
"""Complete a partial scan over HTTP with nothing but Python's standard library.

    python3 examples/python/http_complete.py chair.sdf --out chair.ply [--addr 127.0.0.1:8080]

1. GET /v1/models: what the server offers (classes, resolutions, limits).
2. POST /v1/complete with the raw .sdf file: the mesh comes back as the body (PLY here);
   the class and the stage timings come in X-Shapecomplete-* / Server-Timing headers.
3. POST /v1/complete with the same scan as JSON ({"tsdf": {"dims", "data_base64"}}) and
   Accept: application/json: one JSON document with the mesh (base64), the class
   probabilities, the retrieved neighbours and the timings.
An error answer is JSON {"error": "<field>: <what is wrong>"} with a 4xx/5xx status.
"""

import argparse
import base64
import json
import struct
import sys
import urllib.error
import urllib.request


def request(url, body=None, headers=None):
    req = urllib.request.Request(url, data=body, headers=headers or {})
    try:
        with urllib.request.urlopen(req, timeout=60) as r:
            return r.status, dict(r.headers), r.read()
    except urllib.error.HTTPError as e:
        sys.exit(f"{url}: HTTP {e.code}: {json.loads(e.read())['error']}")


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("sdf", help="partial scan (.sdf: 3 LE u64 dims, then LE f32, x fastest)")
    ap.add_argument("--out", required=True, help="where to write the PLY mesh")
    ap.add_argument("--addr", default="127.0.0.1:8080")
    args = ap.parse_args()
    base = f"http://{args.addr}"

    _, _, body = request(f"{base}/v1/models")
    info = json.loads(body)
    print("classes:", ", ".join(info["classes"]), "| database shapes:", info["database_shapes"])

    raw = open(args.sdf, "rb").read()
    _, headers, mesh = request(
        f"{base}/v1/complete?format=ply&resolution=128",
        raw,
        {"Content-Type": "application/octet-stream"},
    )
    with open(args.out, "wb") as f:
        f.write(mesh)
    h = {k.lower(): v for k, v in headers.items()}
    print(f"wrote {args.out} ({len(mesh)} bytes); class {h.get('x-shapecomplete-class')}; "
          f"server-timing: {h.get('server-timing')}")

    dims = struct.unpack_from("<3Q", raw)
    doc = {
        "tsdf": {"dims": list(dims), "data_base64": base64.b64encode(raw[24:]).decode()},
        "options": {"resolution": 32, "format": "obj"},
    }
    _, _, body = request(
        f"{base}/v1/complete",
        json.dumps(doc).encode(),
        {"Content-Type": "application/json", "Accept": "application/json"},
    )
    r = json.loads(body)
    top = sorted(r["class_probabilities"].items(), key=lambda kv: -kv[1])[:3]
    timings = {k: round(v, 1) for k, v in r["timings_ms"].items() if v is not None}
    print("JSON answer at 32³:", r["class"], [(c, round(p, 3)) for c, p in top],
          "timings (ms):", timings)


if __name__ == "__main__":
    main()
