#!/usr/bin/env python3
"""USDZ answers read by an independent reader: Pixar's USD (`usd-core` from PyPI).

* HTTP: the same `.sdf` completed as `format=usdz` and as `format=ply` (and the JSON
  answer's `mesh.format`); gRPC: depth frames of a table (rendered as in grpc_client.py,
  world box in metres, y up) completed as MESH_FORMAT_USDZ and MESH_FORMAT_PLY;
* each USDZ is opened with `pxr.Usd.Stage.Open`: stage metadata (metersPerUnit 1, upAxis
  Y, defaultPrim), one Mesh whose points and faces equal the PLY's counts (and, for the
  frames, lie in the world box), all faces triangles, indices in range, unit normals per
  vertex, the extent the points' bounds, a UsdPreviewSurface material bound to it;
* the package checks of USD's validation framework (what `usdchecker` runs; usd-core
  26.x ships no `UsdUtils.ComplianceChecker` any more, and the 25.x wheels lack the
  UsdPreviewSurface shader definitions its shader check needs): every registered
  validator, among them the usdz ones (stored, 64-byte aligned, file types, package
  encapsulation), must report no error; controls re-pack the same layer unaligned (the
  validators must flag it) and compressed (USD must refuse to open it), so the checks
  can fail;
* colour: depth frames sent with a colour image each (one flat colour) come back with a
  `vertex` displayColor primvar, one linear colour per point, most of them the frames'
  colour; without colour the primvar is the constant grey;
* ARKit's rules of the old checker that still matter to AR Quick Look, checked here:
  the first file of the package is a .usda/.usdc layer, prim types are among ARKit's,
  shaders are UsdPreviewSurface.

Usage: usdz_test.py --addr HOST:PORT --sdf SCAN.sdf --work DIR
"""

import argparse
import base64
import json
import math
import os
import struct
import sys
import urllib.request
import zipfile
import zlib

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
sys.path.insert(0, os.path.join(ROOT, "tests", "python"))
import grpc_client as gc  # noqa: E402

import grpc  # noqa: E402
from pxr import Gf, Tf, Usd, UsdGeom, UsdShade, UsdValidation  # noqa: E402

# The prim types ARKit accepted (the old ComplianceChecker's ARKitPrimTypeChecker).
ARKIT_PRIM_TYPES = {"", "Scope", "Xform", "Camera", "Shader", "Material", "Mesh", "Sphere",
                    "Cube", "Cylinder", "Cone", "Capsule", "GeomSubset", "Points",
                    "SkelRoot", "Skeleton", "SkelAnimation", "BlendShape", "SpatialAudio"}
USDZ_VALIDATORS = {"usdUtilsValidators:RootPackageValidator",
                   "usdUtilsValidators:UsdzPackageValidator",
                   "usdUtilsValidators:FileExtensionValidator",
                   "usdUtilsValidators:PackageEncapsulationValidator"}


def post(addr, path, body, content_type, accept=None):
    req = urllib.request.Request(f"http://{addr}{path}", data=body, method="POST",
                                 headers={"Content-Type": content_type})
    if accept:
        req.add_header("Accept", accept)
    with urllib.request.urlopen(req, timeout=300) as r:
        return r.status, r.headers, r.read()


def validation_errors(stage):
    """(errors, names of the validators run) of every registered validator."""
    validators = UsdValidation.ValidationRegistry().GetOrLoadAllValidators()
    names = {v.GetMetadata().name for v in validators}
    errors = [e for e in UsdValidation.ValidationContext(validators).Validate(stage)
              if e.GetType() == UsdValidation.ValidationErrorType.Error]
    return errors, names


def png_rgb(w, h, rgb):
    """An 8-bit RGB PNG of one flat colour."""
    def chunk(kind, data):
        return (struct.pack(">I", len(data)) + kind + data
                + struct.pack(">I", zlib.crc32(kind + data) & 0xFFFFFFFF))
    rows = b"".join(b"\x00" + bytes(rgb) * w for _ in range(h))
    return (b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", struct.pack(">IIBBBBB", w, h, 8, 2, 0, 0, 0))
            + chunk(b"IDAT", zlib.compress(rows)) + chunk(b"IEND", b""))


def srgb_to_linear(v):
    s = v / 255.0
    return s / 12.92 if s <= 0.04045 else ((s + 0.055) / 1.055) ** 2.4


def check_usdz(path, vertices, faces, box=None, colour=None):
    """Opens the package with USD and checks the stage against the PLY's counts."""
    with zipfile.ZipFile(path) as z:
        infos = z.infolist()
        assert infos and infos[0].filename.endswith((".usda", ".usdc")), infos[0].filename
        assert all(i.compress_type == zipfile.ZIP_STORED for i in infos), infos
    stage = Usd.Stage.Open(path)
    assert stage, path
    assert UsdGeom.GetStageMetersPerUnit(stage) == 1.0
    assert UsdGeom.GetStageUpAxis(stage) == UsdGeom.Tokens.y
    root = stage.GetDefaultPrim()
    assert root and root.GetName() == "shapecomplete", root
    meshes = [p for p in stage.Traverse() if p.IsA(UsdGeom.Mesh)]
    assert len(meshes) == 1, meshes
    mesh = UsdGeom.Mesh(meshes[0])
    points = mesh.GetPointsAttr().Get()
    counts = mesh.GetFaceVertexCountsAttr().Get()
    indices = mesh.GetFaceVertexIndicesAttr().Get()
    assert (len(points), len(counts)) == (vertices, faces), (len(points), len(counts), vertices, faces)
    assert set(counts) == {3} and len(indices) == 3 * faces
    assert min(indices) >= 0 and max(indices) < vertices
    assert mesh.GetOrientationAttr().Get() == UsdGeom.Tokens.rightHanded
    normals = mesh.GetNormalsAttr().Get()
    assert len(normals) == vertices and mesh.GetNormalsInterpolation() == UsdGeom.Tokens.vertex
    assert all(abs(n.GetLength() - 1.0) < 1e-4 for n in normals)
    lo = [min(p[a] for p in points) for a in range(3)]
    hi = [max(p[a] for p in points) for a in range(3)]
    extent = mesh.GetExtentAttr().Get()
    assert list(extent[0]) == lo and list(extent[1]) == hi, (extent, lo, hi)
    computed = UsdGeom.Boundable.ComputeExtentFromPlugins(mesh, Usd.TimeCode.Default())
    assert [list(v) for v in computed] == [lo, hi], computed
    if box is not None:
        for p in points:
            assert all(box[0] - 1e-3 <= c <= box[1] + 1e-3 for c in p), p
    material, _ = UsdShade.MaterialBindingAPI(meshes[0]).ComputeBoundMaterial()
    assert material, "no material bound to the mesh"
    shader = material.ComputeSurfaceSource()[0]
    assert shader and shader.GetShaderId() == "UsdPreviewSurface", shader
    display = UsdGeom.PrimvarsAPI(meshes[0]).GetPrimvar("displayColor")
    if colour is None:
        assert display.GetInterpolation() == UsdGeom.Tokens.constant, display.GetInterpolation()
    else:
        assert display.GetInterpolation() == UsdGeom.Tokens.vertex, display.GetInterpolation()
        values = display.Get()
        assert len(values) == vertices, (len(values), vertices)
        want = [srgb_to_linear(c) for c in colour]
        near = sum(1 for c in values if all(abs(c[a] - want[a]) < 0.01 for a in range(3)))
        assert near * 2 > vertices, (near, vertices, values[0], want)
        print(f"{os.path.basename(path)}: {near} of {vertices} vertex colours are the frames'")
    for prim in stage.Traverse():
        assert prim.GetTypeName() in ARKIT_PRIM_TYPES, prim
        if prim.IsA(UsdShade.Shader):
            assert UsdShade.Shader(prim).GetShaderId() == "UsdPreviewSurface", prim

    errors, names = validation_errors(stage)
    assert USDZ_VALIDATORS <= names, USDZ_VALIDATORS - names
    assert not errors, "\n".join(f"{e.GetName()}: {e.GetMessage()}" for e in errors)
    print(f"{os.path.basename(path)}: {len(points)} points, {len(counts)} triangles, "
          f"extent {[round(v, 3) for v in lo]}..{[round(v, 3) for v in hi]}; "
          f"{len(names)} validators, no errors")
    return stage


def control_is_refused(path, work):
    """The same layer re-packed unaligned, or compressed, must be refused: the checks
    can fail."""
    def repack(name, method):
        bad = os.path.join(work, name)
        with zipfile.ZipFile(path) as z, zipfile.ZipFile(bad, "w", method) as out:
            for info in z.infolist():
                out.writestr("x" + info.filename, z.read(info.filename))
        return bad
    with zipfile.ZipFile(repack("control_unaligned.usdz", zipfile.ZIP_STORED)) as z:
        first = z.infolist()[0]
        assert (first.header_offset + 30 + len(first.filename) + len(first.extra)) % 64 != 0
    errors, _ = validation_errors(Usd.Stage.Open(os.path.join(work, "control_unaligned.usdz")))
    names = {e.GetValidator().GetMetadata().name for e in errors if e.GetValidator()}
    assert "usdUtilsValidators:RootPackageValidator" in names, [e.GetMessage() for e in errors]
    try:
        Usd.Stage.Open(repack("control_deflated.usdz", zipfile.ZIP_DEFLATED))
        raise SystemExit("USD opened a compressed package")
    except Tf.ErrorException as e:
        assert "compressed" in str(e), e
    print(f"controls: unaligned refused by {sorted(names)}; compressed not opened")


def http_requests(addr, sdf, work):
    body = open(sdf, "rb").read()
    _, ph, ply = post(addr, "/v1/complete?format=ply&resolution=64", body, "application/octet-stream")
    st, uh, usdz = post(addr, "/v1/complete?format=usdz&resolution=64", body, "application/octet-stream")
    assert st == 200 and uh["Content-Type"] == "model/vnd.usdz+zip", uh
    assert uh["Content-Disposition"].endswith('.usdz"'), uh["Content-Disposition"]
    v, f = gc.ply_counts(ply)
    assert (v, f) == (int(uh["X-Shapecomplete-Vertices"]), int(uh["X-Shapecomplete-Triangles"]))
    assert (v, f) == (int(ph["X-Shapecomplete-Vertices"]), int(ph["X-Shapecomplete-Triangles"]))
    path = os.path.join(work, "http.usdz")
    open(path, "wb").write(usdz)
    stage = check_usdz(path, v, f)
    # The PLY's own positions are the stage's points (both written from one mesh).
    first = gc.ply_positions(ply, 1)[0]
    p0 = UsdGeom.Mesh(stage.GetPrimAtPath("/shapecomplete/mesh")).GetPointsAttr().Get()[0]
    assert Gf.Vec3f(*first) == p0, (first, p0)
    control_is_refused(path, work)

    doc = {"tsdf": {"dims": [32, 32, 32], "data_base64": base64.b64encode(body[24:]).decode()},
           "options": {"format": "usdz", "resolution": 32}}
    _, _, answer = post(addr, "/v1/complete", json.dumps(doc).encode(), "application/json",
                        accept="application/json")
    m = json.loads(answer)["mesh"]
    assert (m["format"], m["content_type"]) == ("usdz", "model/vnd.usdz+zip"), m
    path = os.path.join(work, "json.usdz")
    open(path, "wb").write(base64.b64decode(m["data_base64"]))
    check_usdz(path, m["vertices"], m["triangles"])


def grpc_frames(addr, work):
    os.makedirs(os.path.join(work, "stubs"), exist_ok=True)
    pb, pb_grpc = gc.generate_stubs(os.path.join(work, "stubs"))
    poses = [gc.look_at((1.3 * math.sin(a), 0.7, 1.3 * math.cos(a))) for a in (0.3, 1.5, 2.7)]
    header = pb.FramesHeader(
        intrinsics=pb.Intrinsics(width=gc.W, height=gc.H, fx=gc.FX, fy=gc.FY, cx=gc.CX, cy=gc.CY),
        depth_scale=gc.DEPTH_SCALE, depth_max=gc.DEPTH_MAX,
        box=pb.WorldBox(origin=[-0.5, -0.5, -0.5], size=[1.0, 1.0, 1.0]),
        empty_pixels=pb.EMPTY_PIXELS_FREE)
    frames = pb.Frames(header=header, frames=[pb.DepthFrame(depth_png=gc.png16(gc.render(p)), pose=p)
                                              for p in poses])
    options = [("grpc.max_receive_message_length", -1)]
    with grpc.insecure_channel(addr, options=options) as channel:
        stub = pb_grpc.ShapeCompletionStub(channel)
        answers = {}
        for name, fmt in (("ply", pb.MESH_FORMAT_PLY), ("usdz", pb.MESH_FORMAT_USDZ)):
            req = pb.CompleteRequest(frames=frames, options=pb.Options(resolution=64, format=fmt))
            answers[name] = stub.Complete(req, timeout=120).mesh
    ply, usdz = answers["ply"], answers["usdz"]
    assert usdz.format == pb.MESH_FORMAT_USDZ and usdz.content_type == "model/vnd.usdz+zip", usdz.format
    v, f = gc.ply_counts(ply.data)
    assert (v, f) == (usdz.vertices, usdz.triangles), (v, f, usdz.vertices, usdz.triangles)
    path = os.path.join(work, "grpc_frames.usdz")
    open(path, "wb").write(usdz.data)
    check_usdz(path, v, f, box=(-0.5, 0.5))
    # The same frames with a colour image each: a vertex displayColor.
    rgb = (200, 40, 10)
    coloured = pb.Frames(header=header, frames=[
        pb.DepthFrame(depth_png=gc.png16(gc.render(p)), pose=p, color=png_rgb(gc.W, gc.H, rgb))
        for p in poses])
    with grpc.insecure_channel(addr, options=options) as channel:
        stub = pb_grpc.ShapeCompletionStub(channel)
        req = pb.CompleteRequest(frames=coloured,
                                 options=pb.Options(resolution=64, format=pb.MESH_FORMAT_USDZ))
        answer = stub.Complete(req, timeout=120)
    assert answer.color.seen_vertices > 0, answer.color
    path = os.path.join(work, "grpc_frames_colour.usdz")
    open(path, "wb").write(answer.mesh.data)
    check_usdz(path, answer.mesh.vertices, answer.mesh.triangles, box=(-0.5, 0.5), colour=rgb)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--addr", required=True)
    ap.add_argument("--sdf", required=True)
    ap.add_argument("--work", required=True)
    args = ap.parse_args()
    os.makedirs(args.work, exist_ok=True)
    http_requests(args.addr, args.sdf, args.work)
    grpc_frames(args.addr, args.work)
    print("usdz: all checks passed")


if __name__ == "__main__":
    main()
