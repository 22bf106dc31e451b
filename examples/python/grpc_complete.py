#!/usr/bin/env python3
"""Complete a partial scan over gRPC (grpcio), written only against the .proto file.

    pip install grpcio grpcio-tools grpcio-health-checking
    python3 examples/python/grpc_complete.py chair.sdf --out chair.ply [--addr 127.0.0.1:8080]

Generates the stubs from proto/ (grpc_tools.protoc, into a temporary folder), waits for
grpc.health.v1 to report SERVING, asks GetInfo, completes the .sdf with Complete (the
file's bytes go in `sdf_file`), writes the PLY, then runs the same scan through
CompleteWithProgress and prints one line per event (stages, then the result). A bad
request fails with INVALID_ARGUMENT and a message naming the field; see
tests/python/grpc_client.py for depth frames streamed with CompleteFrames.
"""

import argparse
import os
import subprocess
import sys
import tempfile
import time

import grpc
from grpc_health.v1 import health_pb2, health_pb2_grpc

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
PROTO = "shapecomplete/v1/shapecomplete.proto"


def stubs(out_dir):
    subprocess.run(
        [sys.executable, "-m", "grpc_tools.protoc", "-I", os.path.join(ROOT, "proto"),
         "--python_out", out_dir, "--grpc_python_out", out_dir, PROTO],
        check=True,
    )
    sys.path.insert(0, out_dir)
    from shapecomplete.v1 import shapecomplete_pb2, shapecomplete_pb2_grpc
    return shapecomplete_pb2, shapecomplete_pb2_grpc


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("sdf", help="partial scan (.sdf)")
    ap.add_argument("--out", required=True, help="where to write the PLY mesh")
    ap.add_argument("--addr", default="127.0.0.1:8080")
    args = ap.parse_args()

    with tempfile.TemporaryDirectory() as tmp:
        pb, pb_grpc = stubs(tmp)
        # Completions answer with meshes of a few MB: raise grpcio's 4 MiB default.
        channel = grpc.insecure_channel(
            args.addr, options=[("grpc.max_receive_message_length", 64 << 20)])
        health = health_pb2_grpc.HealthStub(channel)
        for _ in range(120):
            try:
                if health.Check(health_pb2.HealthCheckRequest(), timeout=2).status == \
                        health_pb2.HealthCheckResponse.SERVING:
                    break
            except grpc.RpcError:
                pass
            time.sleep(0.5)
        else:
            sys.exit(f"{args.addr} did not report SERVING")

        api = pb_grpc.ShapeCompletionStub(channel)
        info = api.GetInfo(pb.GetInfoRequest(), timeout=10)
        print("classes:", ", ".join(info.classes), "| database shapes:", info.database_shapes)

        request = pb.CompleteRequest(
            sdf_file=open(args.sdf, "rb").read(),
            options=pb.Options(resolution=128, format=pb.MESH_FORMAT_PLY, k=3),
        )
        try:
            r = api.Complete(request, timeout=60)
        except grpc.RpcError as e:
            sys.exit(f"Complete: {e.code().name}: {e.details()}")
        with open(args.out, "wb") as f:
            f.write(r.mesh.data)
        print(f"wrote {args.out} ({r.mesh.vertices} vertices, {r.mesh.triangles} triangles); "
              f"class {r.class_name}; neighbours {[n.id for n in r.neighbours]}; "
              f"{r.total_millis:.0f} ms")

        for event in api.CompleteWithProgress(request, timeout=60):
            kind = event.WhichOneof("event")
            if kind == "stage":
                print(f"  stage {event.stage.stage}: {event.stage.millis:.1f} ms")
            elif kind == "result":
                print(f"  result: {event.result.mesh.triangles} triangles")
        channel.close()


if __name__ == "__main__":
    main()
