#!/usr/bin/env python3
"""Checks that the README's API examples work against a running server.

* runs examples/python/http_complete.py and examples/python/grpc_complete.py on a scan
  and checks the PLY files they write;
* grpcurl is not installable on the build machines, so the README's grpcurl requests
  are checked through the same JSON mapping grpcurl uses (proto3 JSON): the request
  documents below are the README's, parsed with google.protobuf.json_format into the
  request messages and sent with grpcio; the answers, printed as grpcurl prints them
  (MessageToJson, lowerCamelCase names), must have the fields the README's one-liners
  read (mesh.data, className, totalMillis). Keep these documents in step with the
  README's "grpcurl" block.

Usage: examples_test.py --addr HOST:PORT --sdf SCAN.sdf --work DIR
"""

import argparse
import base64
import json
import os
import subprocess
import sys

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
sys.path.insert(0, os.path.join(ROOT, "tests", "python"))
from grpc_client import generate_stubs  # noqa: E402

import grpc  # noqa: E402
from google.protobuf import json_format  # noqa: E402


def check_ply(path):
    data = open(path, "rb").read()
    assert data.startswith(b"ply\n"), f"{path} is not a PLY file"
    header = data.split(b"end_header\n", 1)[0].decode()
    counts = {l.split()[1]: int(l.split()[2]) for l in header.splitlines()
              if l.startswith("element")}
    assert counts.get("vertex", 0) > 0 and counts.get("face", 0) > 0, header
    return counts


def run_example(script, args):
    out = subprocess.run([sys.executable, os.path.join(ROOT, "examples", "python", script)]
                         + args, capture_output=True, text=True, timeout=300)
    if out.returncode != 0:
        sys.exit(f"{script} failed ({out.returncode}):\n{out.stdout}\n{out.stderr}")
    print(out.stdout.strip())
    return out.stdout


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--addr", required=True)
    ap.add_argument("--sdf", required=True)
    ap.add_argument("--work", required=True)
    args = ap.parse_args()

    http_ply = os.path.join(args.work, "http.ply")
    stdout = run_example("http_complete.py", [args.sdf, "--out", http_ply, "--addr", args.addr])
    assert "JSON answer at 32³" in stdout, stdout
    print("http_complete.py:", check_ply(http_ply))

    grpc_ply = os.path.join(args.work, "grpc.ply")
    stdout = run_example("grpc_complete.py", [args.sdf, "--out", grpc_ply, "--addr", args.addr])
    assert "stage synthesize_128" in stdout and "result:" in stdout, stdout
    print("grpc_complete.py:", check_ply(grpc_ply))

    # The README's grpcurl requests, as grpcurl would send them.
    os.makedirs(os.path.join(args.work, "stubs"), exist_ok=True)
    pb, pb_grpc = generate_stubs(os.path.join(args.work, "stubs"))
    channel = grpc.insecure_channel(
        args.addr, options=[("grpc.max_receive_message_length", 64 << 20)])
    api = pb_grpc.ShapeCompletionStub(channel)
    info = api.GetInfo(json_format.Parse("{}", pb.GetInfoRequest()), timeout=10)
    info_json = json.loads(json_format.MessageToJson(info))
    assert info_json["databaseShapes"] > 0 and "chair" in info_json["classes"], info_json
    sdf_b64 = base64.b64encode(open(args.sdf, "rb").read()).decode()
    doc = ('{"sdfFile": "' + sdf_b64 +
           '", "options": {"resolution": 128, "format": "MESH_FORMAT_PLY"}}')
    req = json_format.Parse(doc, pb.CompleteRequest())
    answer = json.loads(json_format.MessageToJson(api.Complete(req, timeout=60)))
    mesh = base64.b64decode(answer["mesh"]["data"])
    path = os.path.join(args.work, "grpcurl.ply")
    open(path, "wb").write(mesh)
    print("grpcurl Complete:", answer["className"], round(answer["totalMillis"]), "ms",
          check_ply(path))
    events = [json.loads(json_format.MessageToJson(e))
              for e in api.CompleteWithProgress(req, timeout=60)]
    kinds = [next(iter(e)) for e in events]
    assert kinds[-1] == "result" and "stage" in kinds, kinds
    print("grpcurl CompleteWithProgress:", len(events), "events")
    channel.close()
    print("examples passed")


if __name__ == "__main__":
    main()
