#!/usr/bin/env python3
"""A gRPC client of `shapecomplete serve`, written only against the .proto file.

It generates the Python stubs from proto/ with grpc_tools.protoc into a temporary
directory, waits for the gRPC health service to report SERVING, renders depth frames of a
small table (boxes, ray-cast in pure Python) from a few cameras, and then:

* streams them with CompleteFrames (some frames as 16-bit PNG, some as raw u16) and checks
  the PLY it gets back (header counts > 0 and equal to the response's counts, vertices
  inside the world box);
* sends the same frames in one Complete call and with CompleteWithProgress (events:
  fused, the stages, the result);
* checks that a non-rigid pose is INVALID_ARGUMENT naming the field.

Exit status 0 when every check passes. Usage: grpc_client.py --addr 127.0.0.1:8080
"""

import argparse
import math
import os
import struct
import subprocess
import sys
import tempfile
import time
import zlib

import grpc
from grpc_health.v1 import health_pb2, health_pb2_grpc

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
PROTO_DIR = os.path.join(ROOT, "proto")
PROTO = "shapecomplete/v1/shapecomplete.proto"

# Camera: 96×72 pixels, pinhole (OpenCV convention: x right, y down, z forward).
W, H, FX, FY, CX, CY = 96, 72, 84.0, 84.0, 47.5, 35.5
DEPTH_SCALE, DEPTH_MAX = 1000.0, 4.0

# A table in the world box [-0.5, 0.5]³ (metres, y up): a top and four legs.
BOXES = [((-0.40, 0.05, -0.25), (0.40, 0.12, 0.25))] + [
    ((x - 0.04, -0.40, z - 0.04), (x + 0.04, 0.05, z + 0.04))
    for x in (-0.34, 0.34)
    for z in (-0.19, 0.19)
]


def generate_stubs(out_dir):
    """Runs grpc_tools.protoc on the API and makes the modules importable."""
    subprocess.run(
        [sys.executable, "-m", "grpc_tools.protoc", "-I", PROTO_DIR,
         "--python_out", out_dir, "--grpc_python_out", out_dir, PROTO],
        check=True,
    )
    sys.path.insert(0, out_dir)
    from shapecomplete.v1 import shapecomplete_pb2, shapecomplete_pb2_grpc  # noqa: E402
    return shapecomplete_pb2, shapecomplete_pb2_grpc


def sub(a, b):
    return (a[0] - b[0], a[1] - b[1], a[2] - b[2])


def cross(a, b):
    return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


def dot(a, b):
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


def normalize(a):
    n = math.sqrt(dot(a, a))
    return (a[0] / n, a[1] / n, a[2] / n)


def look_at(eye, target=(0.0, 0.0, 0.0), up=(0.0, 1.0, 0.0)):
    """Camera-to-world pose (row-major 4×4): columns right, down, forward, eye."""
    f = normalize(sub(target, eye))
    d = normalize(tuple(-u + dot(up, f) * fi for u, fi in zip(up, f)))
    r = cross(d, f)
    return [r[0], d[0], f[0], eye[0],
            r[1], d[1], f[1], eye[1],
            r[2], d[2], f[2], eye[2],
            0.0, 0.0, 0.0, 1.0]


def ray_box(o, d, lo, hi):
    """Entry distance of the ray o + t·d into the box, or None."""
    t0, t1 = 0.0, math.inf
    for a in range(3):
        if abs(d[a]) < 1e-12:
            if o[a] < lo[a] or o[a] > hi[a]:
                return None
            continue
        ta, tb = (lo[a] - o[a]) / d[a], (hi[a] - o[a]) / d[a]
        if ta > tb:
            ta, tb = tb, ta
        t0, t1 = max(t0, ta), min(t1, tb)
        if t0 > t1:
            return None
    return t0


def render(pose):
    """Raw u16 depths (row-major) of the table seen from `pose`; 0 = no reading."""
    eye = (pose[3], pose[7], pose[11])
    depth = []
    for v in range(H):
        for u in range(W):
            c = ((u - CX) / FX, (v - CY) / FY, 1.0)  # camera-space ray with z = 1
            d = (pose[0] * c[0] + pose[1] * c[1] + pose[2] * c[2],
                 pose[4] * c[0] + pose[5] * c[1] + pose[6] * c[2],
                 pose[8] * c[0] + pose[9] * c[1] + pose[10] * c[2])
            hits = [t for t in (ray_box(eye, d, lo, hi) for lo, hi in BOXES) if t is not None]
            z = min(hits) if hits else None  # t is the depth because c has z = 1
            depth.append(int(round(z * DEPTH_SCALE)) if z is not None and z <= DEPTH_MAX else 0)
    return depth


def png16(depth):
    """A 16-bit grayscale PNG of W × H depths."""
    rows = b"".join(b"\x00" + struct.pack(">%dH" % W, *depth[v * W:(v + 1) * W]) for v in range(H))

    def chunk(kind, data):
        body = kind + data
        return struct.pack(">I", len(data)) + body + struct.pack(">I", zlib.crc32(body) & 0xFFFFFFFF)

    ihdr = struct.pack(">IIBBBBB", W, H, 16, 0, 0, 0, 0)
    return b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", ihdr) + chunk(b"IDAT", zlib.compress(rows)) + chunk(b"IEND", b"")


def ply_counts(data):
    """(vertices, faces) from a PLY header."""
    end = data.index(b"end_header")
    header = data[:end].decode("ascii").splitlines()
    assert header[0] == "ply", header[0]
    counts = {}
    for line in header:
        parts = line.split()
        if len(parts) == 3 and parts[0] == "element":
            counts[parts[1]] = int(parts[2])
    return counts.get("vertex", 0), counts.get("face", 0)


def ply_positions(data, n):
    """The first three float properties of each vertex of a binary little-endian PLY."""
    end = data.index(b"end_header\n") + len(b"end_header\n")
    header = data[:end].decode("ascii").splitlines()
    assert "format binary_little_endian 1.0" in header, header
    props = []
    in_vertex = False
    for line in header:
        p = line.split()
        if p[:1] == ["element"]:
            in_vertex = p[1] == "vertex"
        elif p[:1] == ["property"] and in_vertex:
            props.append(p[1])
    sizes = {"float": 4, "float32": 4, "double": 8, "uchar": 1, "uint8": 1, "int": 4, "uint": 4}
    stride = sum(sizes[t] for t in props)
    assert props[:3] in (["float"] * 3, ["float32"] * 3), props
    return [struct.unpack_from("<3f", data, end + i * stride) for i in range(n)]


def check_mesh(pb, mesh, what):
    assert mesh.format == pb.MESH_FORMAT_PLY, (what, mesh.format)
    v, f = ply_counts(mesh.data)
    assert v > 0 and f > 0, (what, v, f)
    assert (v, f) == (mesh.vertices, mesh.triangles), (what, v, f, mesh.vertices, mesh.triangles)
    for p in ply_positions(mesh.data, v):
        assert all(-0.5 - 1e-3 <= c <= 0.5 + 1e-3 for c in p), (what, p)
    print(f"{what}: PLY with {v} vertices and {f} faces, inside the world box")


def wait_serving(channel, timeout_s):
    stub = health_pb2_grpc.HealthStub(channel)
    t0 = time.time()
    while True:
        try:
            r = stub.Check(health_pb2.HealthCheckRequest(service=""), timeout=5)
            if r.status == health_pb2.HealthCheckResponse.SERVING:
                r = stub.Check(health_pb2.HealthCheckRequest(service="shapecomplete.v1.ShapeCompletion"), timeout=5)
                assert r.status == health_pb2.HealthCheckResponse.SERVING, r
                print(f"health: SERVING after {time.time() - t0:.1f} s")
                return
        except grpc.RpcError as e:
            if e.code() != grpc.StatusCode.UNAVAILABLE:
                raise
        if time.time() - t0 > timeout_s:
            raise SystemExit("the server did not become SERVING in time")
        time.sleep(0.5)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--addr", default="127.0.0.1:8080")
    ap.add_argument("--ready-timeout", type=float, default=300.0)
    args = ap.parse_args()

    with tempfile.TemporaryDirectory() as stubs:
        pb, pb_grpc = generate_stubs(stubs)
        options = [("grpc.max_receive_message_length", -1), ("grpc.max_send_message_length", -1)]
        with grpc.insecure_channel(args.addr, options=options) as channel:
            wait_serving(channel, args.ready_timeout)
            stub = pb_grpc.ShapeCompletionStub(channel)

            info = stub.GetInfo(pb.GetInfoRequest(), timeout=30)
            assert len(info.classes) == 8 and "table" in info.classes, info.classes
            print(f"info: classes {list(info.classes)}, max_frames {info.max_frames}")

            t0 = time.time()
            poses = [look_at((1.3 * math.sin(a), 0.7, 1.3 * math.cos(a))) for a in (0.3, 1.2, 2.1, 3.0)]
            depths = [render(p) for p in poses]
            readings = sum(1 for d in depths for x in d if x)
            assert readings > 1000, readings
            print(f"rendered {len(depths)} frames of {W}×{H} ({readings} readings) in {time.time() - t0:.1f} s")

            header = pb.FramesHeader(
                intrinsics=pb.Intrinsics(width=W, height=H, fx=FX, fy=FY, cx=CX, cy=CY),
                depth_scale=DEPTH_SCALE, depth_max=DEPTH_MAX,
                box=pb.WorldBox(origin=[-0.5, -0.5, -0.5], size=[1.0, 1.0, 1.0]),
                empty_pixels=pb.EMPTY_PIXELS_FREE,
            )
            opts = pb.Options(resolution=64, include_input=True, format=pb.MESH_FORMAT_PLY)

            def frame(i):
                if i % 2 == 0:
                    return pb.DepthFrame(depth_png=png16(depths[i]), pose=poses[i])
                return pb.DepthFrame(depth_u16=struct.pack("<%dH" % len(depths[i]), *depths[i]), pose=poses[i])

            def messages():
                yield pb.FramesMessage(start=pb.FramesStart(header=header, options=opts))
                for i in range(len(depths)):
                    yield pb.FramesMessage(frame=frame(i))

            r = stub.CompleteFrames(messages(), timeout=120)
            assert r.frames == len(depths) and r.known_voxels > 0, (r.frames, r.known_voxels)
            assert r.resolution == 64 and r.timings[0].stage == "fuse", r.timings
            print(f"CompleteFrames: class {r.class_name}, {r.known_voxels} known voxels, "
                  f"{r.total_millis:.0f} ms on the server")
            check_mesh(pb, r.mesh, "CompleteFrames mesh")
            check_mesh(pb, r.input_mesh, "CompleteFrames input surface")

            req = pb.CompleteRequest(
                frames=pb.Frames(header=header, frames=[frame(i) for i in range(len(depths))]),
                options=pb.Options(resolution=32),
            )
            u = stub.Complete(req, timeout=120)
            assert u.known_voxels == r.known_voxels, (u.known_voxels, r.known_voxels)
            check_mesh(pb, u.mesh, "Complete mesh")

            events = list(stub.CompleteWithProgress(req, timeout=120))
            kinds = [e.WhichOneof("event") for e in events]
            assert kinds[0] == "fused" and kinds[-1] == "result", kinds
            stages = [e.stage.stage for e in events if e.WhichOneof("event") == "stage"]
            # ... mesh, then its GPU ordering (and simplification when asked for).
            assert stages[0] == "heading" and stages[-2:] == ["mesh", "optimize"], stages
            check_mesh(pb, events[-1].result.mesh, "CompleteWithProgress result")
            print(f"CompleteWithProgress: {kinds[0]}, then stages {stages}, then {kinds[-1]}")

            bad = pb.CompleteRequest()
            bad.CopyFrom(req)
            bad.frames.frames[1].pose[0] = 2.0
            try:
                stub.Complete(bad, timeout=60)
                raise SystemExit("a non-rigid pose was accepted")
            except grpc.RpcError as e:
                assert e.code() == grpc.StatusCode.INVALID_ARGUMENT, e.code()
                assert "frames.frames[1].pose" in e.details(), e.details()
                print(f"bad pose: INVALID_ARGUMENT: {e.details()[:80]}…")
    print("python gRPC client: all checks passed")


if __name__ == "__main__":
    main()
